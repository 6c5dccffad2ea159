//! Running a push-recovery study into its directory ([`run_study`]) and merging the
//! directories of its shards ([`merge`]).
//!
//! A directory holds `push.json` (the definition), `push.csv` (the cells of its shard, or of
//! the whole study, in cell order) and, for the whole study, the maps `push-<variant>.png`.
//! It is locked while it is written. The files of an earlier study in it are removed first;
//! every file is written atomically, and `push.csv` and the maps only once every cell has
//! finished: a study stopped by a signal leaves `push.json` alone. Nothing written depends on
//! the machine, the time or the number of threads.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;

use rayon::prelude::*;

use super::map::{map_png, MapSkipped};
use super::table::{push_csv, read_push_csv, PushRow};
use super::{mms_text, Cell, PushStudy, PUSH_CSV, PUSH_JSON};
use crate::fsutil::{self, DirLock, OutputFile};
use crate::run::outcome::Outcome;
use crate::run::walk::{prepare, NoObserver};
use crate::study::definition::check_model;
use crate::study::error::StudyError;
use crate::world::scene::RobotModel;
use crate::SimError;

/// Largest `push.json` read back \[bytes\].
pub const MAX_JSON_BYTES: u64 = 16 << 20;

/// What a push study reports while it runs; called from the worker threads.
pub trait PushProgress: Sync {
    /// A walk of `cell` pushed with `dv` \[m/s\] ended with `outcome`.
    fn walk_ended(&self, cell: &Cell, dv: f64, outcome: &Outcome);
}

/// The bisection of cell `cell` of `study` (see the module doc of [`super`]); `None` when
/// `stop` was set before it ended. A walk that cannot run is the error.
pub fn bisect(
    study: &PushStudy,
    cell: &Cell,
    model: &RobotModel,
    stop: &AtomicBool,
    progress: &dyn PushProgress,
) -> Result<Option<PushRow>, SimError> {
    let d = study.definition();
    let res = d.resolution;
    let mut walks = 0;
    // `Some(outcome)` of the walk at `dv` mm/s, `None` once stopped.
    let mut walk = |dv: u32| -> Result<Option<Outcome>, SimError> {
        if stop.load(Ordering::Relaxed) {
            return Ok(None);
        }
        let result =
            prepare(&study.walk_spec(cell, dv, model))?.run_to_end(&mut NoObserver, stop)?;
        walks += 1;
        if result.outcome == Outcome::Interrupted {
            return Ok(None);
        }
        progress.walk_ended(cell, f64::from(dv) / 1000.0, &result.outcome);
        Ok(Some(result.outcome))
    };
    let survived = |o: &Outcome| *o == Outcome::Walked;
    // (largest survived, smallest failed with its outcome)
    let mut lo: Option<u32> = None;
    let mut hi: Option<(u32, Outcome)> = None;
    let Some(at_low) = walk(d.low)? else {
        return Ok(None);
    };
    if survived(&at_low) {
        lo = Some(d.low);
        let Some(at_high) = walk(d.high)? else {
            return Ok(None);
        };
        if survived(&at_high) {
            lo = Some(d.high);
        } else {
            hi = Some((d.high, at_high));
        }
    } else {
        hi = Some((d.low, at_low));
    }
    while let (Some(l), Some((h, _))) = (lo, hi) {
        if h - l <= res {
            break;
        }
        let mid = l + ((h - l) / res / 2).max(1) * res;
        let Some(outcome) = walk(mid)? else {
            return Ok(None);
        };
        if survived(&outcome) {
            lo = Some(mid);
        } else {
            hi = Some((mid, outcome));
        }
    }
    let mut check_failed = None;
    if let Some(l) = lo {
        let steps = (l - d.low) / res;
        let mut tested = vec![d.low, l];
        for i in 1..=d.checks {
            let c = d.low + (steps * i as u32 / (d.checks as u32 + 1)) * res;
            if tested.contains(&c) {
                continue;
            }
            tested.push(c);
            let Some(outcome) = walk(c)? else {
                return Ok(None);
            };
            if !survived(&outcome) {
                check_failed = Some(check_failed.map_or(c, |f: u32| f.min(c)));
            }
        }
    }
    let (fail_outcome, fail_reason, fail_time) = match hi.map(|h| h.1) {
        Some(Outcome::Fell { time, reason }) => (
            "fell".to_owned(),
            serde_json::to_value(reason)
                .ok()
                .and_then(|v| v.as_str().map(str::to_owned))
                .unwrap_or_default(),
            Some(time),
        ),
        Some(Outcome::Diverged { time }) => ("diverged".to_owned(), String::new(), Some(time)),
        _ => (String::new(), String::new(), None),
    };
    let mps = |mms: u32| f64::from(mms) / 1000.0;
    // To the millisecond: the physics step.
    let fail_time = fail_time.map(|t| (t * 1000.0).round() / 1000.0);
    let row = PushRow {
        variant: cell.variant.name().into(),
        compensation: cell.compensation.name().into(),
        direction: cell.direction.name().into(),
        phase: cell.phase.name(),
        dv_survived: lo.map(mps),
        dv_failed: hi.map(|h| mps(h.0)),
        walks,
        fail_outcome,
        fail_reason,
        fail_time,
        check_failed: check_failed.map(mps),
    };
    Ok(Some(row))
}

/// A study (or shard) run, or merged, into a directory.
#[derive(Debug)]
pub struct PushReport {
    /// The rows written, in cell order; `None` when stopped before every cell finished
    /// (then only `push.json` was written).
    pub rows: Option<Vec<PushRow>>,
    /// The walks run.
    pub walks: usize,
    /// The maps written (file names), and why a map was not.
    pub maps: Vec<String>,
    pub maps_skipped: Vec<MapSkipped>,
}

/// The file names of the outputs of a study directory (`push-<variant>.png` for every
/// variant).
fn outputs() -> Vec<String> {
    let mut names = vec![PUSH_JSON.to_owned(), PUSH_CSV.to_owned()];
    names.extend(
        crate::config::Variant::EVERY
            .iter()
            .map(|v| super::map::map_name(*v)),
    );
    names
}

fn remove_outputs(dir: &Path) -> Result<(), StudyError> {
    let names = outputs();
    let names: Vec<&str> = names.iter().map(String::as_str).collect();
    Ok(fsutil::remove_files(dir, &names)?)
}

/// Writes `push.csv` (and for a whole study the maps) of `rows` into `dir`.
fn write_rows(
    dir: &Path,
    study: &PushStudy,
    rows: &[PushRow],
) -> Result<(Vec<String>, Vec<MapSkipped>), StudyError> {
    let csv = push_csv(rows)?;
    let mut files: Vec<(String, Vec<u8>)> = vec![(PUSH_CSV.into(), csv)];
    let mut skipped = Vec::new();
    if study.definition().shard.is_none() {
        for &variant in &study.definition().variants {
            match map_png(study, variant, rows) {
                Ok(png) => files.push((super::map::map_name(variant), png)),
                Err(e) => skipped.push(e),
            }
        }
    }
    let refs: Vec<(&str, &[u8])> = files
        .iter()
        .map(|(n, b)| (n.as_str(), b.as_slice()))
        .collect();
    fsutil::write_files(dir, &refs)?;
    let maps = files.into_iter().skip(1).map(|(n, _)| n).collect();
    Ok((maps, skipped))
}

/// Runs `study` (its shard) on `model` into `dir` on `pool`: checks the model and the first
/// walk (bad input fails before anything is written), locks `dir`
/// ([`StudyError::Locked`]), removes the files of an earlier study, writes `push.json`, runs
/// the cells in parallel and writes `push.csv` (and the maps) once all finished. Once `stop` is
/// set no walk starts and the running ones stop; nothing more is written. The first walk that
/// cannot run sets `stop` and is the error.
pub fn run_study(
    study: &PushStudy,
    model: &RobotModel,
    dir: &Path,
    pool: &rayon::ThreadPool,
    stop: &AtomicBool,
    progress: &dyn PushProgress,
) -> Result<PushReport, StudyError> {
    check_model(model, &study.definition().model)?;
    let work = study.indices();
    if let Some(&first) = work.first() {
        prepare(&study.walk_spec(&study.cell(first), study.definition().low, model))?;
    }
    fsutil::ensure_writable_dir(dir)?;
    let _lock = DirLock::exclusive(dir)?.ok_or_else(|| StudyError::Locked {
        dir: dir.to_owned(),
    })?;
    remove_outputs(dir)?;
    OutputFile::create(&dir.join(PUSH_JSON))?.write_all_and_commit(study.to_json()?.as_bytes())?;
    let first_error: Mutex<Option<StudyError>> = Mutex::new(None);
    let done: Vec<Option<PushRow>> = pool.install(|| {
        work.par_iter()
            .map(
                |&i| match bisect(study, &study.cell(i), model, stop, progress) {
                    Ok(row) => row,
                    Err(e) => {
                        stop.store(true, Ordering::SeqCst);
                        let mut first = first_error.lock().unwrap_or_else(|p| p.into_inner());
                        first.get_or_insert(StudyError::CellFailed {
                            cell: study.describe(i),
                            reason: e.to_string(),
                        });
                        None
                    }
                },
            )
            .collect()
    });
    if let Some(e) = first_error.into_inner().unwrap_or_else(|p| p.into_inner()) {
        return Err(e);
    }
    let walks = done.iter().flatten().map(|r| r.walks).sum();
    if done.iter().any(Option::is_none) {
        return Ok(PushReport {
            rows: None,
            walks,
            maps: Vec::new(),
            maps_skipped: Vec::new(),
        });
    }
    let rows: Vec<PushRow> = done.into_iter().flatten().collect();
    let (maps, maps_skipped) = write_rows(dir, study, &rows)?;
    Ok(PushReport {
        rows: Some(rows),
        walks,
        maps,
        maps_skipped,
    })
}

/// Reads the `push.json` of `dir`.
pub fn read_study(dir: &Path) -> Result<PushStudy, StudyError> {
    let path = dir.join(PUSH_JSON);
    let file = fsutil::open_regular(&path)?;
    let mut text = String::new();
    use std::io::Read;
    file.take(MAX_JSON_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(|source| SimError::Io {
            path: path.clone(),
            source,
        })?;
    if text.len() as u64 > MAX_JSON_BYTES {
        return Err(StudyError::file(
            &path,
            "file",
            format!("more than {MAX_JSON_BYTES} bytes"),
        ));
    }
    PushStudy::from_json(&path, &text)
}

/// Merges the directories `dirs` of the shards of one push study into `out` (not one of them):
/// every directory locked shared while it is read and holding the same study but for the
/// shard (by `push.json`, one build of `sim`), every row of every `push.csv` a cell of its
/// shard, every cell of the study exactly once. `out` receives the files a single run of the
/// whole study writes, byte for byte.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<(PushStudy, PushReport), StudyError> {
    let invalid = |reason: String| StudyError::Invalid {
        field: "dirs",
        reason,
    };
    if dirs.is_empty() {
        return Err(invalid("no directory to merge".into()));
    }
    let out_canonical = fsutil::canonical(out);
    if let Some(d) = dirs.iter().find(|d| fsutil::canonical(d) == out_canonical) {
        return Err(StudyError::OutputIsInput { dir: d.clone() });
    }
    let mut locks = Vec::new();
    let mut whole: Option<PushStudy> = None;
    let mut cells: Vec<Option<PushRow>> = Vec::new();
    for dir in dirs {
        locks.push(
            DirLock::shared(dir)?.ok_or_else(|| StudyError::InputLocked { dir: dir.clone() })?,
        );
        let study = read_study(dir)?;
        let this_whole = study.whole();
        match &whole {
            None => {
                cells = vec![None; this_whole.cells()];
                whole = Some(this_whole);
            }
            Some(w) if *w != this_whole => {
                return Err(invalid(format!(
                    "{} holds another push study than {}",
                    dir.display(),
                    dirs[0].display()
                )))
            }
            Some(_) => {}
        }
        for (i, row) in read_push_csv(&dir.join(PUSH_CSV), &study)? {
            if cells[i].replace(row).is_some() {
                return Err(invalid(format!(
                    "cell {} is in two directories (the second: {})",
                    study.describe(i),
                    dir.display()
                )));
            }
        }
    }
    let Some(whole) = whole else {
        return Err(invalid("no directory to merge".into()));
    };
    let missing = cells.iter().filter(|c| c.is_none()).count();
    if let Some(first) = cells.iter().position(Option::is_none) {
        return Err(invalid(format!(
            "{missing} of {} cells are missing (the first: {}); give every shard",
            cells.len(),
            whole.describe(first)
        )));
    }
    let rows: Vec<PushRow> = cells.into_iter().flatten().collect();
    fsutil::create_dir(out)?;
    let _lock = DirLock::exclusive(out)?.ok_or_else(|| StudyError::Locked {
        dir: out.to_owned(),
    })?;
    remove_outputs(out)?;
    OutputFile::create(&out.join(PUSH_JSON))?.write_all_and_commit(whole.to_json()?.as_bytes())?;
    let (maps, maps_skipped) = write_rows(out, &whole, &rows)?;
    drop(locks);
    let walks = rows.iter().map(|r| r.walks).sum();
    Ok((
        whole,
        PushReport {
            rows: Some(rows),
            walks,
            maps,
            maps_skipped,
        },
    ))
}

/// A cell's result in words: `0.7 m/s (0.71 fell: body-tilted at 4.5 s)`.
pub fn describe_row(row: &PushRow, study: &PushStudy) -> String {
    let d = study.definition();
    let survived = match row.dv_survived {
        Some(v) if row.dv_failed.is_none() => format!(">= {v} m/s (the bracket's high end)"),
        Some(v) => format!("{v} m/s"),
        None => format!("none (the bracket's low end {} m/s fell)", mms_text(d.low)),
    };
    let failed = match (row.dv_failed, row.fail_time) {
        (Some(f), Some(t)) => format!(
            ", {f} {}{} at {t:.2} s",
            row.fail_outcome,
            if row.fail_reason.is_empty() {
                String::new()
            } else {
                format!(" ({})", row.fail_reason)
            }
        ),
        _ => String::new(),
    };
    let check = row.check_failed.map_or(String::new(), |c| {
        format!(", NOT MONOTONE: {c} m/s fell below it")
    });
    format!("{survived}{failed}{check}, {} walks", row.walks)
}
