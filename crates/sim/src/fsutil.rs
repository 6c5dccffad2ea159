//! Output files that never appear half-written, and the checks of output paths that every
//! command makes before any simulation: the one atomic-output helper of the crate, used by the
//! walk's outputs (`cmd`), the figures, the pattern runs and the sweep's files (`study`).
//!
//! An [`OutputFile`] is written to a temporary file in the directory of its final path (named
//! `.NAME.XXXXXX.part`, so it is hidden and says what it is) and renamed over the final path by
//! [`OutputFile::commit`] once it is complete and synced to disk. If the command fails or is
//! interrupted before that, the temporary file is removed when the `OutputFile` is dropped, and
//! the final path keeps what it had before (nothing, or the previous complete file). Only a
//! process killed outright (SIGKILL, power loss) can leave a `.part` file behind, never a
//! truncated file under the final name.
//!
//! The file gets the mode a plain `File::create` would give it (0666 less the umask), or keeps
//! the mode of the file it replaces.
//!
//! A final path that exists and is not a regular file (a device such as `/dev/null` or
//! `/dev/stdout`, a FIFO) is written in place: there is no file to replace, and renaming over
//! it would replace the device.
//!
//! Reading: [`open_regular`] opens an input without blocking and refuses anything but a regular
//! file (a FIFO named like an input would otherwise block the reader until a writer comes).
//! Locking: [`DirLock`] is an advisory lock (`flock`) on a directory's lock file [`LOCK_FILE`],
//! exclusive for a process that writes the directory, shared for one that reads it; the kernel
//! releases it when the process ends, however it ends.
//!
//! The checks: [`OutputFile::create`] fails at once if the path is a directory or its directory
//! does not exist or cannot be written; [`check_dir`] does the same for an output directory
//! without creating it; both, and [`create_dir`], refuse a dangling symbolic link (a link to
//! nothing) as the path or on the way to it, naming the link and its target, and never write
//! through one; [`check_distinct`] refuses the same file given for two outputs (or for an input
//! and an output), comparing canonical paths, also for files that do not exist yet.

use std::fs::{File, OpenOptions, Permissions};
use std::io::Write;
use std::os::unix::fs::{OpenOptionsExt, PermissionsExt};
use std::path::{Component, Path, PathBuf};

use nix::errno::Errno;
use nix::fcntl::{Flock, FlockArg, OFlag};
use tempfile::NamedTempFile;

use crate::SimError;

/// An output file being written; see the module doc.
#[derive(Debug)]
pub struct OutputFile {
    /// The final path.
    path: PathBuf,
    target: Target,
}

#[derive(Debug)]
enum Target {
    /// A temporary file in the final path's directory, renamed over it on commit.
    Temporary(NamedTempFile),
    /// The final path itself, an existing file that is not a regular file (a device, a FIFO).
    InPlace(File),
}

impl OutputFile {
    /// Starts the output file `path`: checks that it is not a directory and that its directory
    /// exists and is writable, and creates the temporary file there (or opens a device in
    /// place). Errors: [`SimError::Io`] naming `path`.
    pub fn create(path: &Path) -> Result<OutputFile, SimError> {
        let io = |source| SimError::Io {
            path: path.to_owned(),
            source,
        };
        if path.as_os_str().is_empty() {
            return Err(io(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "empty output path",
            )));
        }
        // A new file gets the usual mode (0666 less the umask), a replaced one keeps its own.
        let mut permissions = Permissions::from_mode(0o666);
        match std::fs::metadata(path) {
            Ok(meta) if meta.is_file() => permissions = meta.permissions(),
            Ok(meta) if meta.is_dir() => {
                return Err(io(std::io::Error::new(
                    std::io::ErrorKind::IsADirectory,
                    "is a directory, not a file",
                )))
            }
            Ok(meta) if !meta.is_file() => {
                let file = std::fs::OpenOptions::new()
                    .write(true)
                    .open(path)
                    .map_err(io)?;
                return Ok(OutputFile {
                    path: path.to_owned(),
                    target: Target::InPlace(file),
                });
            }
            _ => {}
        }
        if let Some((link, target)) = dangling_link(path) {
            return Err(io(std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                dangling_reason(&link, &target),
            )));
        }
        let name = path.file_name().ok_or_else(|| {
            io(std::io::Error::new(
                std::io::ErrorKind::InvalidInput,
                "no file name",
            ))
        })?;
        let temp = tempfile::Builder::new()
            .prefix(&format!(".{}.", name.to_string_lossy()))
            .suffix(".part")
            .permissions(permissions)
            .tempfile_in(parent_dir(path))
            .map_err(io)?;
        Ok(OutputFile {
            path: path.to_owned(),
            target: Target::Temporary(temp),
        })
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The path to write to until [`OutputFile::commit`]: the temporary file (or the device).
    /// A writer that opens files by name (such as the MCAP logger) opens this path.
    pub fn write_path(&self) -> &Path {
        match &self.target {
            Target::Temporary(temp) => temp.path(),
            Target::InPlace(_) => &self.path,
        }
    }

    /// The open file behind [`OutputFile::write_path`], for writers that take a `File`
    /// (`try_clone` it to hand over an owned handle).
    pub fn file(&mut self) -> &mut File {
        match &mut self.target {
            Target::Temporary(temp) => temp.as_file_mut(),
            Target::InPlace(file) => file,
        }
    }

    /// Writes all of `bytes` (to the temporary file).
    pub fn write_all(&mut self, bytes: &[u8]) -> Result<(), SimError> {
        let path = self.path.clone();
        self.file()
            .write_all(bytes)
            .map_err(|source| SimError::Io { path, source })
    }

    /// Writes all of `bytes` and commits: the whole file in one call.
    pub fn write_all_and_commit(mut self, bytes: &[u8]) -> Result<(), SimError> {
        self.write_all(bytes)?;
        self.commit()
    }

    /// Completes the file: syncs what was written through [`OutputFile::file`] or
    /// [`OutputFile::write_path`] to disk and renames the temporary file over the final path.
    /// On an error nothing is left under the final path that was not there before.
    pub fn commit(self) -> Result<(), SimError> {
        let io = |source| SimError::Io {
            path: self.path.clone(),
            source,
        };
        match self.target {
            Target::Temporary(mut temp) => {
                temp.as_file_mut().flush().map_err(io)?;
                temp.as_file().sync_all().map_err(io)?;
                temp.persist(&self.path).map_err(|e| io(e.error))?;
                Ok(())
            }
            Target::InPlace(mut file) => file.flush().map_err(io),
        }
    }
}

/// Opens the input `path` for reading without blocking, and refuses it unless it is a regular
/// file: a FIFO, a device or a directory under an input's name is an error naming `path`, not
/// a read that waits for a writer.
pub fn open_regular(path: &Path) -> Result<File, SimError> {
    Ok(crate::input::open_regular(path)?)
}

/// The lock file of a directory locked with [`DirLock`]; it stays in the directory.
pub const LOCK_FILE: &str = ".sim.lock";

/// An advisory lock on a directory, held while this value lives; see the module doc.
#[derive(Debug)]
pub struct DirLock {
    /// `None` for a shared lock of a directory without a lock file (no writer ever locked it).
    _lock: Option<Flock<File>>,
}

/// `Ok(Some(lock))`, `Ok(None)` when another process holds a conflicting lock, or the error.
fn flock(path: &Path, file: File, arg: FlockArg) -> Result<Option<DirLock>, SimError> {
    match Flock::lock(file, arg) {
        Ok(lock) => Ok(Some(DirLock { _lock: Some(lock) })),
        Err((_, Errno::EWOULDBLOCK)) => Ok(None),
        Err((_, errno)) => Err(SimError::Io {
            path: path.to_owned(),
            source: errno.into(),
        }),
    }
}

impl DirLock {
    /// Takes the exclusive lock of the directory `dir` (which must exist), for a process that
    /// writes it: `Ok(None)` when another process holds a lock on it. Creates the lock file.
    pub fn exclusive(dir: &Path) -> Result<Option<DirLock>, SimError> {
        let path = dir.join(LOCK_FILE);
        let file = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .custom_flags(OFlag::O_NONBLOCK.bits())
            .open(&path)
            .map_err(|source| SimError::Io {
                path: path.clone(),
                source,
            })?;
        flock(&path, file, FlockArg::LockExclusiveNonblock)
    }

    /// Takes a shared lock of the directory `dir`, for a process that reads it: `Ok(None)`
    /// when a writer holds it. A directory without a lock file has no writer, and is not
    /// changed (it may be read-only).
    pub fn shared(dir: &Path) -> Result<Option<DirLock>, SimError> {
        let path = dir.join(LOCK_FILE);
        match open_regular(&path) {
            Ok(file) => flock(&path, file, FlockArg::LockSharedNonblock),
            Err(SimError::Io { source, .. }) if source.kind() == std::io::ErrorKind::NotFound => {
                Ok(Some(DirLock { _lock: None }))
            }
            Err(e) => Err(e),
        }
    }
}

/// The directory a file path lives in (`.` for a bare file name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// The first of `path` and its ancestors that is a symbolic link to nothing (a dangling link),
/// with the link's target, looking no further than the nearest ancestor that exists. A
/// directory cannot be made there, and nothing is ever written through such a link.
fn dangling_link(path: &Path) -> Option<(PathBuf, PathBuf)> {
    let mut at = path;
    loop {
        if std::fs::metadata(at).is_ok() {
            return None;
        }
        if let Ok(meta) = std::fs::symlink_metadata(at) {
            if meta.file_type().is_symlink() {
                let target = std::fs::read_link(at).unwrap_or_default();
                return Some((at.to_owned(), target));
            }
        }
        at = match at.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => return None,
        };
    }
}

/// Why a dangling link cannot be an output directory or file, for the error message.
fn dangling_reason(link: &Path, target: &Path) -> String {
    format!(
        "{} is a symbolic link to {}, which does not exist; it is not followed",
        link.display(),
        target.display()
    )
}

/// Checks, without creating anything, that `dir` can receive the outputs of `flag`: it is a
/// writable directory, or it does not exist and its nearest existing ancestor is a writable
/// directory (it is then created with [`create_dir`] once the outputs are ready). A dangling
/// symbolic link on the way is refused.
pub fn check_dir(flag: &str, dir: &Path) -> Result<(), SimError> {
    if let Some((link, target)) = dangling_link(dir) {
        return Err(SimError::flag(flag, dangling_reason(&link, &target)));
    }
    let mut existing = dir;
    loop {
        match std::fs::metadata(existing) {
            Ok(meta) if meta.is_dir() => break,
            Ok(_) => {
                return Err(SimError::flag(
                    flag,
                    format!("{} exists and is not a directory", existing.display()),
                ))
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                existing = match existing.parent() {
                    Some(p) if !p.as_os_str().is_empty() => p,
                    _ => Path::new("."),
                };
            }
            Err(source) => {
                return Err(SimError::Io {
                    path: existing.to_owned(),
                    source,
                })
            }
        }
    }
    // A probe file shows that the directory can be written (read-only file systems, modes).
    tempfile::Builder::new()
        .prefix(".sim-write-check.")
        .tempfile_in(existing)
        .map(drop)
        .map_err(|source| SimError::Io {
            path: existing.to_owned(),
            source,
        })
}

/// Creates the output directory `dir` (and its parents) if needed; a dangling symbolic link on
/// the way is an error naming it (not "File exists").
pub fn create_dir(dir: &Path) -> Result<(), SimError> {
    if let Some((link, target)) = dangling_link(dir) {
        return Err(SimError::Io {
            path: dir.to_owned(),
            source: std::io::Error::new(
                std::io::ErrorKind::AlreadyExists,
                dangling_reason(&link, &target),
            ),
        });
    }
    std::fs::create_dir_all(dir).map_err(|source| SimError::Io {
        path: dir.to_owned(),
        source,
    })
}

/// Creates the directory `dir` (and its parents) if needed and checks that a file can be
/// written in it (a probe file is created and removed). Errors name `dir`.
pub fn ensure_writable_dir(dir: &Path) -> Result<(), SimError> {
    create_dir(dir)?;
    tempfile::Builder::new()
        .prefix(".sim-write-check.")
        .tempfile_in(dir)
        .map(drop)
        .map_err(|source| SimError::Io {
            path: dir.to_owned(),
            source,
        })
}

/// Removes the files `names` from the directory `dir`; files that do not exist are fine.
pub fn remove_files(dir: &Path, names: &[&str]) -> Result<(), SimError> {
    for name in names {
        let path = dir.join(name);
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(SimError::Io { path, source: e });
            }
            _ => {}
        }
    }
    Ok(())
}

/// Writes the files `(name, bytes)` into the directory `dir`, created if needed: every file is
/// written to its temporary file first and all are committed only once all were written, so
/// a full disk leaves none of them under its final name.
pub fn write_files(dir: &Path, files: &[(&str, &[u8])]) -> Result<(), SimError> {
    create_dir(dir)?;
    let mut outputs = Vec::with_capacity(files.len());
    for (name, bytes) in files {
        let mut file = OutputFile::create(&dir.join(name))?;
        file.write_all(bytes)?;
        outputs.push(file);
    }
    outputs.into_iter().try_for_each(OutputFile::commit)
}

/// The canonical form of `path`, also for a file that does not exist yet: `..` is resolved
/// after the symbolic links of the part before it, and the longest existing prefix is
/// canonicalised, with the rest (that does not exist) appended as written.
pub fn canonical(path: &Path) -> PathBuf {
    if let Ok(p) = path.canonicalize() {
        return p;
    }
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_owned());
    let mut out = PathBuf::new();
    for part in absolute.components() {
        match part {
            Component::ParentDir => {
                if let Ok(p) = out.canonicalize() {
                    out = p;
                }
                out.pop();
            }
            Component::CurDir => {}
            other => out.push(other),
        }
    }
    let mut rest = Vec::new();
    let mut base = out.as_path();
    loop {
        if let Ok(mut p) = base.canonicalize() {
            p.extend(rest.iter().rev());
            return p;
        }
        match (base.file_name(), base.parent()) {
            (Some(name), Some(parent)) => {
                rest.push(name);
                base = parent;
            }
            _ => return out,
        }
    }
}

/// Refuses two of `paths` (flag, path) that name the same file (exit status 2), e.g.
/// `--mcap same.out --summary same.out`. Inputs may be listed too, so that no output
/// overwrites an input.
pub fn check_distinct(paths: &[(&str, &Path)]) -> Result<(), SimError> {
    let canon: Vec<PathBuf> = paths.iter().map(|(_, p)| canonical(p)).collect();
    for (i, (flag, path)) in paths.iter().enumerate() {
        if let Some(j) = (0..i).find(|&j| canon[j] == canon[i]) {
            return Err(SimError::flag(
                *flag,
                format!(
                    "{} is the same file as {} {}",
                    path.display(),
                    paths[j].0,
                    paths[j].1.display()
                ),
            ));
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn the_file_appears_only_on_commit() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.json");
        let mut out = OutputFile::create(&path).unwrap();
        out.file().write_all(b"half").unwrap();
        assert!(!path.exists());
        let temp = names(dir.path());
        assert_eq!(temp.len(), 1);
        assert!(temp[0].starts_with(".out.json.") && temp[0].ends_with(".part"));
        out.commit().unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"half");
        assert_eq!(names(dir.path()), ["out.json"]);
    }

    #[test]
    fn modes_are_those_of_a_plain_create_or_of_the_replaced_file() {
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("plain");
        std::fs::File::create(&plain).unwrap();
        let new = dir.path().join("new");
        OutputFile::create(&new)
            .unwrap()
            .write_all_and_commit(b"")
            .unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&new), mode(&plain));
        std::fs::set_permissions(&plain, Permissions::from_mode(0o640)).unwrap();
        OutputFile::create(&plain)
            .unwrap()
            .write_all_and_commit(b"x")
            .unwrap();
        assert_eq!(mode(&plain), 0o640);
    }

    #[test]
    fn a_dropped_file_leaves_the_old_content() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.json");
        std::fs::write(&path, "old").unwrap();
        let mut out = OutputFile::create(&path).unwrap();
        out.file().write_all(b"new, half written").unwrap();
        drop(out);
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "old");
        assert_eq!(names(dir.path()), ["out.json"]);
    }

    #[test]
    fn devices_are_written_in_place() {
        let out = OutputFile::create(Path::new("/dev/null")).unwrap();
        assert_eq!(out.write_path(), Path::new("/dev/null"));
        out.write_all_and_commit(b"x").unwrap();
        let full = OutputFile::create(Path::new("/dev/full")).unwrap();
        let e = full.write_all_and_commit(&[0; 100]).unwrap_err();
        assert!(e.to_string().starts_with("/dev/full: "), "{e}");
        assert!(Path::new("/dev/full").exists());
    }

    #[test]
    fn bad_paths_fail_at_once() {
        let dir = tempfile::tempdir().unwrap();
        assert!(OutputFile::create(dir.path()).is_err());
        assert!(OutputFile::create(&dir.path().join("no/such/dir/x")).is_err());
        let file = dir.path().join("file");
        std::fs::write(&file, "").unwrap();
        let e = check_dir("--out", &file).unwrap_err().to_string();
        assert!(
            e.starts_with("--out: ") && e.ends_with("is not a directory"),
            "{e}"
        );
        assert!(check_dir("--out", &file.join("sub")).is_err());
        check_dir("--out", &dir.path().join("new/deeper")).unwrap();
        assert!(!dir.path().join("new").exists());
        assert_eq!(names(dir.path()), ["file"]);
        // A directory that is made: it exists, holds no probe, and a file in the way fails.
        ensure_writable_dir(&dir.path().join("made/deeper")).unwrap();
        assert_eq!(names(&dir.path().join("made/deeper")), Vec::<String>::new());
        let e = ensure_writable_dir(&file.join("sub"))
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with(&format!("{}: ", file.join("sub").display())),
            "{e}"
        );
        assert!(ensure_writable_dir(Path::new("/proc/no-such-dir")).is_err());
        remove_files(dir.path(), &["file", "never-was"]).unwrap();
        assert_eq!(names(dir.path()), ["made"]);
    }

    #[test]
    fn dangling_links_are_refused_and_never_written_through() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("gone/deeper");
        let link = dir.path().join("link");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let reason = format!(
            "{} is a symbolic link to {}, which does not exist; it is not followed",
            link.display(),
            target.display()
        );
        for path in [link.clone(), link.join("sub")] {
            let e = check_dir("--out", &path).unwrap_err().to_string();
            assert_eq!(e, format!("--out: {reason}"));
            let e = ensure_writable_dir(&path).unwrap_err().to_string();
            assert_eq!(e, format!("{}: {reason}", path.display()));
        }
        let e = OutputFile::create(&link).unwrap_err().to_string();
        assert_eq!(e, format!("{}: {reason}", link.display()));
        assert!(!dir.path().join("gone").exists());
        assert_eq!(names(dir.path()), ["link"]);
        // A link to a directory that exists is followed as before.
        std::fs::create_dir_all(&target).unwrap();
        check_dir("--out", &link).unwrap();
        ensure_writable_dir(&link.join("sub")).unwrap();
        assert!(target.join("sub").is_dir());
    }

    #[test]
    fn inputs_that_are_not_regular_files_are_refused_without_blocking() {
        let dir = tempfile::tempdir().unwrap();
        let fifo = dir.path().join("fifo");
        let made = std::process::Command::new("mkfifo")
            .arg(&fifo)
            .status()
            .unwrap();
        assert!(made.success());
        for path in [fifo.as_path(), dir.path(), Path::new("/dev/null")] {
            let e = open_regular(path).unwrap_err().to_string();
            assert!(
                e.ends_with(
                    "file: not a regular file (a FIFO, a device or a directory), so it is not read"
                ),
                "{e}"
            );
        }
        let file = dir.path().join("file");
        std::fs::write(&file, "x").unwrap();
        assert!(open_regular(&file).is_ok());
        assert!(open_regular(&dir.path().join("none")).is_err());
    }

    #[test]
    fn a_directory_lock_excludes_writers_and_admits_readers() {
        let dir = tempfile::tempdir().unwrap();
        // No lock file: readers go ahead and create nothing.
        let reader = DirLock::shared(dir.path()).unwrap().unwrap();
        assert_eq!(names(dir.path()), Vec::<String>::new());
        drop(reader);
        let writer = DirLock::exclusive(dir.path()).unwrap().unwrap();
        assert_eq!(names(dir.path()), [LOCK_FILE]);
        // Another open file description conflicts, as another process would.
        assert!(DirLock::exclusive(dir.path()).unwrap().is_none());
        assert!(DirLock::shared(dir.path()).unwrap().is_none());
        drop(writer);
        let a = DirLock::shared(dir.path()).unwrap().unwrap();
        let b = DirLock::shared(dir.path()).unwrap().unwrap();
        assert!(DirLock::exclusive(dir.path()).unwrap().is_none());
        drop((a, b));
        assert!(DirLock::exclusive(dir.path()).unwrap().is_some());
        assert!(DirLock::exclusive(&dir.path().join("none")).is_err());
    }

    #[test]
    fn the_same_file_is_found_through_different_spellings() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.out");
        let b = dir.path().join("sub/../a.out");
        std::fs::create_dir(dir.path().join("sub")).unwrap();
        assert_eq!(canonical(&a), canonical(&b));
        let e = check_distinct(&[("--mcap", &a), ("--summary", &b)])
            .unwrap_err()
            .to_string();
        assert!(
            e.starts_with("--summary: ") && e.contains("same file as --mcap"),
            "{e}"
        );
        std::fs::write(&a, "").unwrap();
        assert!(check_distinct(&[("--mcap", &a), ("--summary", &b)]).is_err());
        check_distinct(&[("--mcap", &a), ("--summary", &dir.path().join("b.out"))]).unwrap();
    }
}
