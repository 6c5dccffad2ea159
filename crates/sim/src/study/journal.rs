//! The journal of a running study, `runs.partial.csv`: each run is appended as it finishes (in
//! completion order, written through to disk), with its `runs.csv` columns followed by the
//! `nodes.csv` ones. The study removes it once the ordered files are written; it is left only
//! when the process was killed, and then holds every run that finished.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use super::error::StudyError;
use super::grid::Grid;
use super::plan::Plan;
use super::table::{journal_lines, Row, JOURNAL};
use crate::fsutil::OutputFile;
use crate::SimError;

/// The journal of a running study; see the module doc.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    file: Mutex<File>,
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> StudyError + '_ {
    move |source| {
        SimError::Io {
            path: path.to_owned(),
            source,
        }
        .into()
    }
}

impl Journal {
    /// Starts the journal in `dir` with its header and the `rows` already finished (a resumed
    /// study), written atomically.
    pub fn start(
        dir: &Path,
        grid: &Grid,
        plan: &Plan,
        rows: &[Row],
    ) -> Result<Journal, StudyError> {
        let path = dir.join(JOURNAL);
        OutputFile::create(&path)?.write_all_and_commit(&journal_lines(grid, plan, rows, true)?)?;
        let file = OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(io_error(&path))?;
        Ok(Journal {
            path,
            file: Mutex::new(file),
        })
    }

    /// Appends `row`, a run of `plan` over `grid`, and syncs it to disk.
    pub fn append(&self, grid: &Grid, plan: &Plan, row: &Row) -> Result<(), StudyError> {
        let line = journal_lines(grid, plan, std::slice::from_ref(row), false)?;
        let mut file = self.file.lock().unwrap_or_else(|p| p.into_inner());
        file.write_all(&line)
            .and_then(|()| file.sync_data())
            .map_err(io_error(&self.path))
    }

    /// Removes the journal (once the ordered files are written).
    pub fn remove(self) -> Result<(), StudyError> {
        std::fs::remove_file(&self.path).map_err(io_error(&self.path))
    }
}
