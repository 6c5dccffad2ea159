//! Error type of the wrapper and the library version check.

use std::path::PathBuf;

/// Everything that can go wrong when loading or querying a model.
#[derive(Debug, thiserror::Error)]
pub enum MjError {
    /// The shared library is not the version the bindings were generated for.
    #[error(
        "MuJoCo library version {library} differs from the header version {compiled} \
         the bindings were generated for"
    )]
    VersionMismatch { compiled: i32, library: i32 },
    /// MuJoCo's parser or compiler rejected the model; `message` is MuJoCo's own text.
    #[error("MuJoCo could not load {path_or_name}: {message}")]
    Load {
        path_or_name: String,
        message: String,
    },
    /// The model file could not be read.
    #[error("cannot read {}: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// No object of this kind has this name.
    #[error("the model has no {kind} named {name:?}")]
    UnknownName { kind: &'static str, name: String },
    /// An object index past the number of such objects in the model.
    #[error("{kind} index {index} is out of range (the model has {count})")]
    IndexOutOfRange {
        kind: &'static str,
        index: usize,
        count: usize,
    },
    /// A string handed to MuJoCo contains a NUL byte (C strings cannot carry it).
    #[error("{what} contains a NUL byte: {value:?}")]
    InteriorNul { what: &'static str, value: String },
    /// A file could not be placed in MuJoCo's virtual file system.
    #[error("virtual file system: {0}")]
    Vfs(String),
    /// A numeric setting that MuJoCo cannot use (non-finite, non-positive, ...).
    #[error("invalid {what}: {value}")]
    InvalidValue { what: &'static str, value: f64 },
    /// The model is shared (cloned, or owned by a `Data`); settings can only change on a unique
    /// handle, i.e. before any `Data` is made from it.
    #[error("the model is shared with other handles or Data; change settings before making Data")]
    ModelShared,
}

/// The version number of the loaded MuJoCo library (`mj_version()`, 222 for 2.2.2).
pub fn library_version() -> i32 {
    // SAFETY: mj_version takes no arguments and only returns a constant.
    unsafe { mujoco_sys::mj_version() }
}

/// Compares a header version with a library version; [`MjError::VersionMismatch`] if they differ.
/// Every load calls it with [`mujoco_sys::MJ_VERSION_HEADER`] and [`library_version`].
pub fn check_version(compiled: i32, library: i32) -> Result<(), MjError> {
    if compiled == library {
        Ok(())
    } else {
        Err(MjError::VersionMismatch { compiled, library })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mismatch_is_reported_with_both_numbers() {
        match check_version(222, 231) {
            Err(MjError::VersionMismatch { compiled, library }) => {
                assert_eq!((compiled, library), (222, 231));
            }
            other => panic!("expected a version mismatch, got {other:?}"),
        }
        assert!(check_version(222, 222).is_ok());
    }

    #[test]
    fn installed_library_matches_the_bindings() {
        assert_eq!(library_version(), mujoco_sys::MJ_VERSION_HEADER);
    }
}
