//! A study directory: writing a study's files (every file written to a temporary file and
//! renamed once all are written, [`fsutil::write_files`]), and reading back its definition and
//! the runs it holds, each checked against the study like an input.
//!
//! `DIR` holds:
//! - `sweep.json`: the definition ([`Study::to_json`]), written before any run;
//! - `runs.partial.csv` while a study runs ([`super::journal`]);
//! - `.sim.lock`, the lock file of the directory ([`fsutil::DirLock`]), which stays;
//! - `runs.csv` and `nodes.csv` ([`super::table`]): one row per finished run, in run-list order;
//! - for a whole study (not a shard), `success.csv` ([`super::stats`]) and `success.png`
//!   ([`super::report`]).

use std::collections::{HashMap, HashSet};
use std::io::Read;
use std::path::{Path, PathBuf};

use super::definition::Study;
use super::error::StudyError;
use super::plan::RunId;
use super::report::success_figure;
use super::stats::{success_rates, SuccessRate};
use super::table::{
    self, journal_header, nodes_header, parse_node, parse_run, read_table, run_prefix, runs_header,
    verify_journal_record, NodeInfo, Row, JOURNAL, NODES_CSV, RUNS_CSV, SUCCESS_CSV, SUCCESS_PNG,
    SWEEP_JSON,
};
use crate::fsutil;
use crate::plot;
use crate::SimError;

/// Largest `sweep.json` read \[bytes\].
pub const MAX_JSON_BYTES: u64 = 64 << 20;

/// The files a study writes into its directory.
pub const OUTPUTS: [&str; 6] = [
    JOURNAL,
    RUNS_CSV,
    NODES_CSV,
    SUCCESS_CSV,
    SUCCESS_PNG,
    SWEEP_JSON,
];

/// Removes the files of an earlier study from `dir` (a study that does not resume starts
/// afresh); missing files are fine.
pub fn remove_outputs(dir: &Path) -> Result<(), StudyError> {
    Ok(fsutil::remove_files(dir, &OUTPUTS)?)
}

/// The study of `dir/sweep.json`, read back and checked ([`Study::from_json`]); `None` if
/// there is none.
pub fn read_study(dir: &Path) -> Result<Option<Study>, StudyError> {
    let path = dir.join(SWEEP_JSON);
    let io = |source| -> StudyError {
        SimError::Io {
            path: path.clone(),
            source,
        }
        .into()
    };
    if !present(&path)? {
        return Ok(None);
    }
    let file = fsutil::open_regular(&path)?;
    let mut text = String::new();
    file.take(MAX_JSON_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(io)?;
    if text.len() as u64 > MAX_JSON_BYTES {
        return Err(StudyError::file(
            &path,
            "file",
            format!("longer than the limit of {MAX_JSON_BYTES} bytes"),
        ));
    }
    Study::from_json(&path, &text).map(Some)
}

/// The runs read back from a directory.
#[derive(Debug)]
pub struct ReadBack {
    /// The runs, in run-list order.
    pub rows: Vec<Row>,
    /// What was left out and why (a journal line cut short by a kill).
    pub warnings: Vec<String>,
}

/// A run read back, before it is checked against the study.
struct Entry {
    path: PathBuf,
    line: u64,
    run: table::ParsedRun,
    node: (NodeInfo, f64),
}

/// Whether `path` exists; an error if it exists but is not a regular file (a FIFO, a device or
/// a directory under the name of a study file is refused, whether or not it would be read).
fn present(path: &Path) -> Result<bool, StudyError> {
    match std::fs::metadata(path) {
        Ok(meta) if meta.is_file() => Ok(true),
        Ok(_) => Err(StudyError::file(
            path,
            "file",
            "not a regular file (a FIFO, a device or a directory), so it is not read",
        )),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(false),
        Err(source) => Err(SimError::Io {
            path: path.to_owned(),
            source,
        }
        .into()),
    }
}

/// The runs of the journal `path`, each line's check verified, and the warning of a last line
/// cut short by a kill.
fn journal_entries(
    path: &Path,
    study: &Study,
    warnings: &mut Vec<String>,
) -> Result<Vec<Entry>, StudyError> {
    let grid = study.grid();
    let read = read_table(path, &journal_header(grid), true)?;
    if let Some(line) = read.cut {
        warnings.push(format!(
            "{}: line {line} is incomplete (the sweep was killed while writing it); that run is \
             done again",
            path.display()
        ));
    }
    let mut entries = Vec::with_capacity(read.records.len());
    for (line, record) in read.records {
        verify_journal_record(path, line, &record)?;
        let mut run = parse_run(path, line, &record, grid.keys.len(), true)?;
        let node = run
            .node
            .take()
            .ok_or_else(|| StudyError::file(path, format!("line {line}"), "no node columns"))?;
        entries.push(Entry {
            path: path.to_owned(),
            line,
            run,
            node,
        });
    }
    Ok(entries)
}

/// The runs of `dir/runs.csv` with their nodes from `dir/nodes.csv`.
fn table_entries(dir: &Path, study: &Study) -> Result<Vec<Entry>, StudyError> {
    let runs = dir.join(RUNS_CSV);
    let nodes_path = dir.join(NODES_CSV);
    let mut nodes: HashMap<RunId, (NodeInfo, f64)> = HashMap::new();
    for (line, record) in read_table(&nodes_path, &nodes_header(), false)?.records {
        let (id, node, wall) = parse_node(&nodes_path, line, &record)?;
        if nodes.insert(id, (node, wall)).is_some() {
            return Err(StudyError::file(
                &nodes_path,
                format!("line {line}"),
                format!("run {id} is listed twice"),
            ));
        }
    }
    let mut listed = HashSet::new();
    let mut entries = Vec::new();
    for (line, record) in read_table(&runs, &runs_header(study.grid()), false)?.records {
        let run = parse_run(&runs, line, &record, study.grid().keys.len(), false)?;
        if !listed.insert(run.id) {
            return Err(StudyError::file(
                &runs,
                format!("line {line}"),
                format!("run {} is listed twice", run.id),
            ));
        }
        let node = nodes.remove(&run.id).ok_or_else(|| {
            StudyError::file(
                &nodes_path,
                "file",
                format!(
                    "no line for run {} of {} line {line}",
                    run.id,
                    runs.display()
                ),
            )
        })?;
        entries.push(Entry {
            path: runs.clone(),
            line,
            run,
            node,
        });
    }
    if let Some(id) = nodes.keys().next() {
        return Err(StudyError::file(
            &nodes_path,
            "file",
            format!("run {id} is not in {}", runs.display()),
        ));
    }
    Ok(entries)
}

/// The runs already finished in `dir`, runs of `study` whose files should hold `expected`
/// runs: from `runs.csv` and `nodes.csv` when they hold all of them; else from the journal if
/// there is one (a study that was killed, or is still running; a journal beside a complete
/// `runs.csv` is left from an earlier run and not read); else from a partial `runs.csv`; none
/// if there are no such files. Every line must be one of the runs `ids` (mapped to their
/// index), at most once, and agree with the study (amplitude, swept values, seed, variant, at
/// most the steps of its walk).
pub fn read_rows(
    dir: &Path,
    study: &Study,
    ids: &HashMap<RunId, usize>,
    expected: usize,
) -> Result<ReadBack, StudyError> {
    let journal = dir.join(JOURNAL);
    let runs = dir.join(RUNS_CSV);
    let grid = study.grid();
    let mut warnings = Vec::new();
    let has_journal = present(&journal)?;
    let entries = if present(&runs)? {
        let entries = table_entries(dir, study)?;
        if entries.len() == expected || !has_journal {
            if has_journal {
                warnings.push(format!(
                    "{} is left from an earlier run and not read: {} holds all {expected} runs",
                    journal.display(),
                    runs.display()
                ));
            }
            entries
        } else {
            journal_entries(&journal, study, &mut warnings)?
        }
    } else if has_journal {
        journal_entries(&journal, study, &mut warnings)?
    } else {
        Vec::new()
    };
    let plan = study.plan();
    let mut seen = vec![false; plan.len()];
    let mut rows = Vec::with_capacity(entries.len());
    for Entry {
        path,
        line,
        run,
        node: (node, wall_time_s),
    } in entries
    {
        let bad = |reason: String| StudyError::file(&path, format!("line {line}"), reason);
        let id = run.id;
        let index = *ids
            .get(&id)
            .ok_or_else(|| bad(format!("run {id} is not a run of this sweep")))?;
        if std::mem::replace(&mut seen[index], true) {
            return Err(bad(format!("run {id} is listed twice")));
        }
        let spec = plan.spec(index);
        let steps = grid.config(spec.config).plan.steps;
        if let Some(m) = run.result.metrics().filter(|m| m.steps_completed > steps) {
            return Err(StudyError::file(
                &path,
                format!("line {line}, column steps_completed"),
                format!(
                    "{} exceeds the {steps} steps of the walk",
                    m.steps_completed
                ),
            ));
        }
        let agrees = run.amplitude == spec.amplitude
            && run.values == grid.values(spec.config)
            && run.seed == spec.seed
            && run.variant == Some(spec.variant);
        if !agrees {
            return Err(bad(format!(
                "run {id} should start with {:?} (amplitude, swept values, seed, variant)",
                run_prefix(grid, plan, id, index)
            )));
        }
        rows.push(Row {
            index,
            id,
            result: run.result,
            node,
            wall_time_s,
        });
    }
    rows.sort_by_key(|r| r.index);
    Ok(ReadBack { rows, warnings })
}

/// The finished runs of a study written to its directory.
#[derive(Debug)]
pub struct Report {
    /// The finished runs, in run-list order.
    pub rows: Vec<Row>,
    /// The number of runs the files should hold (the shard's or the whole study's).
    pub expected: usize,
    /// The success rates written (none for a shard).
    pub rates: Vec<SuccessRate>,
    /// Why `success.png` was not written, if it was not (no rate to draw).
    pub png_skipped: Option<String>,
}

impl Report {
    /// The number of errored runs.
    pub fn errors(&self) -> usize {
        self.rows.iter().filter(|r| r.result.is_error()).count()
    }
}

/// Writes the files of `study` holding `rows` (in run-list order) into `dir`: `sweep.json`,
/// `runs.csv`, `nodes.csv` and, unless the study is a shard, `success.csv` and `success.png`
/// (not when there is no rate to draw). When fewer than `expected` runs are there, `runs.csv`
/// and `success.csv` start with `# partial: N of M runs (why_missing)`.
pub fn write_results(
    dir: &Path,
    study: &Study,
    rows: Vec<Row>,
    expected: usize,
    why_missing: &str,
) -> Result<Report, StudyError> {
    let note = (rows.len() < expected).then(|| {
        format!(
            "# partial: {} of {expected} runs ({why_missing})",
            rows.len()
        )
    });
    let grid = study.grid();
    let plan = study.plan();
    let mut files: Vec<(&str, Vec<u8>)> = vec![
        (SWEEP_JSON, study.to_json()?.into_bytes()),
        (
            RUNS_CSV,
            table::runs_csv(grid, plan, &rows, note.as_deref())?,
        ),
        (NODES_CSV, table::nodes_csv(&rows)?),
    ];
    let mut rates = Vec::new();
    let mut png_skipped = None;
    if study.shard().is_none() {
        rates = success_rates(plan, &rows);
        let d = study.definition();
        let subtitle = format!(
            "seeds {}..{}, {} steps{}",
            d.seeds.start,
            d.seeds.end,
            study.steps(),
            if note.is_some() { ", partial" } else { "" }
        );
        files.push((
            SUCCESS_CSV,
            table::success_csv(grid, &rates, note.as_deref())?,
        ));
        match plot::render_png(&success_figure(grid, &rates, &plan.variants, &subtitle)) {
            Ok(png) => files.push((SUCCESS_PNG, png)),
            // No rate at all (every run errored or none finished): there is nothing to draw.
            Err(e) => png_skipped = Some(e.to_string()),
        }
    }
    let files: Vec<(&str, &[u8])> = files.iter().map(|(n, b)| (*n, b.as_slice())).collect();
    fsutil::write_files(dir, &files)?;
    Ok(Report {
        rows,
        expected,
        rates,
        png_skipped,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::{Variant, WalkConfig};
    use crate::study::definition::StudyDefinition;
    use crate::study::plan::Shard;
    use crate::study::stats::{wilson_interval, Z_95};
    use crate::study::table::{Metrics, RunResult};

    fn study(shard: Option<Shard>) -> Study {
        Study::new(StudyDefinition {
            version: crate::study::build_version(),
            amplitudes: vec![0.0, 0.01],
            seeds: 0..5,
            variants: vec![Variant::Tau],
            model: "m".into(),
            base: WalkConfig::default(),
            axes: Vec::new(),
            shard,
        })
        .unwrap()
    }

    /// Rows of every run: seed 1 errors, seed 3 falls, the others walk.
    fn rows(study: &Study) -> Vec<Row> {
        let metrics = |median| Metrics {
            steps_completed: 2,
            time_shift: -0.25,
            resets: 4,
            ss_zmp_error_median: Some(median),
            ss_zmp_error_p95: Some(0.5),
            sole_edge_fraction: None,
            com_drift_last: None,
            landing_error_max: None,
        };
        study
            .indices()
            .into_iter()
            .map(|index| {
                let spec = study.plan().spec(index);
                let result = match spec.seed {
                    1 => RunResult::Error("boom, \"really\"".into()),
                    3 => RunResult::Fell {
                        time: 1.5,
                        metrics: metrics(0.2),
                    },
                    s => RunResult::Walked(metrics(0.125 * s as f64)),
                };
                Row {
                    index,
                    id: study.run_id(&spec),
                    result,
                    node: NodeInfo {
                        host: "h".into(),
                        cpu_model: "cpu, fast".into(),
                        mujoco: "222".into(),
                    },
                    wall_time_s: 0.5,
                }
            })
            .collect()
    }

    #[test]
    fn rows_read_back_from_the_journal_and_the_final_files_are_the_same() {
        let study = study(None);
        let rows = rows(&study);
        let ids = study.ids(&study.indices());
        let dir = tempfile::tempdir().unwrap();
        // A journal in completion order, the last line cut short by a kill.
        let journal = crate::study::journal::Journal::start(
            dir.path(),
            study.grid(),
            study.plan(),
            &rows[..3],
        )
        .unwrap();
        for row in rows[3..].iter().rev() {
            journal.append(study.grid(), study.plan(), row).unwrap();
        }
        drop(journal);
        let path = dir.path().join(JOURNAL);
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("0123456789abcdef,0.01,9,tau,wal");
        std::fs::write(&path, &text).unwrap();
        let back = read_rows(dir.path(), &study, &ids, 10).unwrap();
        assert_eq!(back.rows, rows);
        assert_eq!(back.warnings.len(), 1);
        assert!(
            back.warnings[0].contains("line 12 is incomplete"),
            "{:?}",
            back.warnings
        );

        // The final files, partial note included, read back the same.
        std::fs::remove_file(&path).unwrap();
        let report = write_results(dir.path(), &study, rows.clone(), 11, "test").unwrap();
        assert_eq!(report.errors(), 2);
        assert!(report.png_skipped.is_none());
        let back = read_rows(dir.path(), &study, &ids, 10).unwrap();
        assert_eq!((back.rows, back.warnings.len()), (rows.clone(), 0));
        let runs = std::fs::read_to_string(dir.path().join(RUNS_CSV)).unwrap();
        assert!(
            runs.starts_with("# partial: 10 of 11 runs (test)\nrun_id,"),
            "{runs}"
        );
        assert!(
            runs.contains(",0,1,tau,error,,,,,,,,,,\"boom, \"\"really\"\"\"\n"),
            "{runs}"
        );
        let back_study = read_study(dir.path()).unwrap().unwrap();
        assert!(back_study.differences(&study).unwrap().is_empty());

        // 0.01: 4 runs without error, 3 walked, the median of 0, 0.25, 0.5.
        let success = std::fs::read_to_string(dir.path().join(SUCCESS_CSV)).unwrap();
        let (lo, hi) = wilson_interval(3, 4, Z_95).unwrap();
        assert_eq!(
            success,
            format!(
                "# partial: 10 of 11 runs (test)\n\
                 amplitude,variant,runs,walked,rate,ci_low,ci_high,ss_zmp_error_median\n\
                 0,tau,4,3,0.75,{lo},{hi},0.25\n0.01,tau,4,3,0.75,{lo},{hi},0.25\n"
            )
        );
        let png = std::fs::read(dir.path().join(SUCCESS_PNG)).unwrap();
        assert_eq!(&png[1..4], b"PNG");

        // A line of another run, a changed seed or a duplicate are refused, naming the line.
        let refused = |text: String, needle: &str| {
            std::fs::write(dir.path().join(RUNS_CSV), text).unwrap();
            let e = read_rows(dir.path(), &study, &ids, 10)
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle), "{needle}: {e}");
        };
        refused(
            runs.replacen(",0,1,tau,", ",0,7,tau,", 1),
            "runs.csv: line 4: ",
        );
        refused(
            runs.replacen(",0,1,tau,", ",0,7,tau,", 1),
            "should start with",
        );
        let first = runs.lines().nth(2).unwrap();
        refused(format!("{runs}{first}\n"), "listed twice");
        // Only the shard's ids are expected: a run of another shard is not one of them.
        std::fs::write(dir.path().join(RUNS_CSV), &runs).unwrap();
        let shard = Some(Shard { index: 0, count: 2 });
        let mine = study.plan().indices(shard);
        let e = read_rows(dir.path(), &study, &study.ids(&mine), mine.len())
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a run of this sweep"), "{e}");
    }

    #[test]
    fn a_shard_writes_no_rates_and_no_rows_draw_no_figure() {
        let dir = tempfile::tempdir().unwrap();
        let shard = study(Some(Shard { index: 1, count: 2 }));
        let report = write_results(dir.path(), &shard, Vec::new(), 5, "none").unwrap();
        assert!(report.rates.is_empty());
        let mut names: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        assert_eq!(names, [NODES_CSV, RUNS_CSV, SWEEP_JSON]);
        let whole = study(None);
        let report = write_results(dir.path(), &whole, Vec::new(), 10, "none").unwrap();
        assert_eq!(report.rates.len(), 2);
        assert!(report.rates.iter().all(|r| r.runs == 0 && r.rate.is_none()));
        assert!(report.png_skipped.is_some());
        let success = std::fs::read_to_string(dir.path().join(SUCCESS_CSV)).unwrap();
        assert!(
            success.lines().skip(2).all(|l| l.ends_with(",0,0,,,,")),
            "{success}"
        );
        assert!(!dir.path().join(SUCCESS_PNG).exists());
        remove_outputs(dir.path()).unwrap();
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
