//! An input file that cannot be read, at the bottom of the crate: [`InputError`] and
//! [`open_regular`], which every layer that reads a file given by the user shares (the robot
//! model of `world`, the files of `config`, `offline` and `study` through [`crate::fsutil`]).
//! It uses nothing else of the crate.

use std::fs::{File, OpenOptions};
use std::os::unix::fs::OpenOptionsExt;
use std::path::{Path, PathBuf};

use nix::fcntl::OFlag;

/// An input file that cannot be read, or that is not what it must be.
#[derive(Debug, thiserror::Error)]
pub enum InputError {
    /// The file could not be opened or read.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file is not an input of its kind: `location` is `file` or `[section].key (line L)`.
    #[error("{path}: {location}: {reason}")]
    InputFile {
        path: PathBuf,
        location: String,
        reason: String,
    },
}

/// Opens the input `path` for reading without blocking, and refuses it unless it is a regular
/// file: a FIFO, a device or a directory under an input's name is an error naming `path`, not
/// a read that waits for a writer.
pub fn open_regular(path: &Path) -> Result<File, InputError> {
    let io = |source| InputError::Io {
        path: path.to_owned(),
        source,
    };
    let file = OpenOptions::new()
        .read(true)
        .custom_flags(OFlag::O_NONBLOCK.bits())
        .open(path)
        .map_err(io)?;
    if !file.metadata().map_err(io)?.is_file() {
        return Err(InputError::InputFile {
            path: path.to_owned(),
            location: "file".into(),
            reason: "not a regular file (a FIFO, a device or a directory), so it is not read"
                .into(),
        });
    }
    Ok(file)
}
