//! Running a study into its directory: [`Session::open`] checks the input (the directory can be
//! written, the first walk can be prepared) and starts the files, keeping the runs already
//! there when resuming; [`Session::run`] runs the others, each appended to the journal as it
//! finishes; [`Session::finish`] writes the ordered files and removes the journal.
//!
//! The directory is locked ([`fsutil::DirLock`]) from the start of [`Session::open`] until
//! the session ends: a second study, or a merge, into it is refused while this one writes it.
//!
//! Resuming keeps the runs already in the directory, which must hold the same study (by
//! `sweep.json`) written by the same build of `sim` and computed with the same MuJoCo version;
//! errored runs are kept too (a run is deterministic, so it would fail again). Without
//! resuming, the files of an earlier study in the directory are removed first.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use super::definition::{check_model, Study};
use super::error::StudyError;
use super::exec::{run_all, Progress};
use super::journal::Journal;
use super::store::{read_rows, read_study, remove_outputs, write_results, Report};
use super::table::{NodeInfo, Row, JOURNAL, RUNS_CSV, SWEEP_JSON};
use crate::fsutil::{self, DirLock, OutputFile};
use crate::run::walk::{prepare, run as run_walk, NoObserver};
use crate::world::scene::RobotModel;

/// A study being run into its directory; see the module doc.
#[derive(Debug)]
pub struct Session<'a> {
    study: &'a Study,
    model: RobotModel,
    dir: PathBuf,
    node: NodeInfo,
    /// The runs of this process's shard (all runs without one).
    work: Vec<usize>,
    /// The finished runs, those already in the directory first.
    rows: Vec<Row>,
    resumed: usize,
    journal: Journal,
    warnings: Vec<String>,
    /// Held until the session ends.
    _lock: DirLock,
}

impl<'a> Session<'a> {
    /// Opens `dir` for `study` on `model`: creates it if needed, checks that it can be written
    /// and locks it ([`StudyError::Locked`] if another process holds it), prepares the first
    /// walk (so that bad input fails before any run), reads the runs already there when
    /// `resume` (else removes the files of an earlier study), writes `sweep.json` and starts
    /// the journal.
    pub fn open(
        study: &'a Study,
        model: &RobotModel,
        dir: &Path,
        resume: bool,
    ) -> Result<Session<'a>, StudyError> {
        check_model(model, &study.definition().model)?;
        // Bad input (the configuration, the model) is refused before anything is written.
        let work = study.indices();
        if let Some(&first) = work.first() {
            prepare(&study.walk_spec(&study.plan().spec(first), model))?;
        }
        fsutil::ensure_writable_dir(dir)?;
        let lock = DirLock::exclusive(dir)?.ok_or_else(|| StudyError::Locked {
            dir: dir.to_owned(),
        })?;
        let node = NodeInfo::current();
        let (rows, warnings) = if resume {
            resume_rows(dir, study, &work, &node)?
        } else {
            remove_outputs(dir)?;
            (Vec::new(), Vec::new())
        };
        OutputFile::create(&dir.join(SWEEP_JSON))?
            .write_all_and_commit(study.to_json()?.as_bytes())?;
        let journal = Journal::start(dir, study.grid(), study.plan(), &rows)?;
        Ok(Session {
            study,
            model: model.clone(),
            dir: dir.to_owned(),
            node,
            work,
            resumed: rows.len(),
            rows,
            journal,
            warnings,
            _lock: lock,
        })
    }

    /// The number of runs of this process (its shard's, or the whole study's).
    pub fn expected(&self) -> usize {
        self.work.len()
    }

    /// The number of runs kept from the directory.
    pub fn resumed(&self) -> usize {
        self.resumed
    }

    /// The runs still to run, in run-list order.
    pub fn todo(&self) -> Vec<usize> {
        let mut done = vec![false; self.study.plan().len()];
        for row in &self.rows {
            done[row.index] = true;
        }
        self.work.iter().copied().filter(|&i| !done[i]).collect()
    }

    /// What reading the directory back left out and why.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Runs the runs still to run on `pool`, appending each to the journal as it finishes and
    /// reporting it to `progress`; returns how many finished. Once `stop` is set no run starts
    /// and the running ones stop (they are left out). A journal that cannot be written sets
    /// `stop` (an interruption would lose runs) and is the error.
    pub fn run(
        &mut self,
        pool: &rayon::ThreadPool,
        stop: &AtomicBool,
        progress: &dyn Progress,
    ) -> Result<usize, StudyError> {
        let todo = self.todo();
        let plan = self.study.plan();
        let specs: Vec<_> = todo.iter().map(|&i| plan.spec(i)).collect();
        let journal_error: Mutex<Option<StudyError>> = Mutex::new(None);
        let (study, model, node, journal) = (self.study, &self.model, &self.node, &self.journal);
        let new_rows = run_all(
            pool,
            &specs,
            stop,
            progress,
            |spec, stop| run_walk(&study.walk_spec(spec, model), &mut NoObserver, stop),
            |position, result, seconds| {
                let row = Row {
                    index: todo[position],
                    id: study.run_id(&specs[position]),
                    result,
                    node: node.clone(),
                    wall_time_s: seconds,
                };
                if let Err(e) = journal.append(study.grid(), plan, &row) {
                    stop.store(true, Ordering::SeqCst);
                    let mut first = journal_error.lock().unwrap_or_else(|p| p.into_inner());
                    first.get_or_insert(e);
                }
                row
            },
        );
        if let Some(e) = journal_error
            .into_inner()
            .unwrap_or_else(|p| p.into_inner())
        {
            return Err(e);
        }
        let ran = new_rows.len();
        self.rows.extend(new_rows);
        self.rows.sort_by_key(|r| r.index);
        Ok(ran)
    }

    /// Writes the ordered files with the runs that finished and removes the journal. When runs
    /// are missing, `runs.csv` and `success.csv` say so, with `why_missing`.
    pub fn finish(self, why_missing: &str) -> Result<Report, StudyError> {
        let report = write_results(
            &self.dir,
            self.study,
            self.rows,
            self.work.len(),
            why_missing,
        )?;
        self.journal.remove()?;
        Ok(report)
    }
}

/// The runs of `work` already in `dir` (and warnings): none when `dir` holds no study yet; an
/// error when it holds another study, one written by another build, or runs of another MuJoCo
/// version.
fn resume_rows(
    dir: &Path,
    study: &Study,
    work: &[usize],
    node: &NodeInfo,
) -> Result<(Vec<Row>, Vec<String>), StudyError> {
    let Some(previous) = read_study(dir)? else {
        if [RUNS_CSV, JOURNAL].iter().any(|f| dir.join(f).exists()) {
            return Err(StudyError::RunsWithoutDefinition {
                dir: dir.to_owned(),
            });
        }
        return Ok((Vec::new(), Vec::new()));
    };
    let (theirs, ours) = (&previous.definition().version, &study.definition().version);
    if theirs != ours {
        return Err(StudyError::OtherBuild {
            dir: dir.to_owned(),
            theirs: theirs.clone(),
            ours: ours.clone(),
        });
    }
    let differences = previous.differences(study)?;
    if !differences.is_empty() {
        return Err(StudyError::AnotherStudy {
            dir: dir.to_owned(),
            differences,
        });
    }
    let back = read_rows(dir, study, &study.ids(work), work.len())?;
    if let Some(r) = back.rows.iter().find(|r| r.node.mujoco != node.mujoco) {
        return Err(StudyError::OtherMujoco {
            id: r.id,
            dir: dir.to_owned(),
            theirs: r.node.mujoco.clone(),
            ours: node.mujoco.clone(),
        });
    }
    Ok((back.rows, back.warnings))
}
