//! Merging the directories of the shards of one study into the files of the whole study, as a
//! single machine writes them (`runs.csv`, `success.csv`, `success.png` and `sweep.json` byte
//! for byte; `nodes.csv` in the same order, with each run's own node).
//!
//! Checks, before anything is written: every directory holds a `sweep.json`, all of them the
//! same study but for the shard, each read back and checked ([`Study::from_json`]); every line
//! of the shards' files is a run of the study that agrees with it; no run is in two
//! directories (also when runs may be missing: that is two shards mixed up); all runs used one
//! MuJoCo version; and no run of the study is missing, unless allowed, in which case
//! `runs.csv` and `success.csv` start with a `# partial: ...` line.

use std::path::{Path, PathBuf};

use super::definition::Study;
use super::error::StudyError;
use super::store::{read_rows, read_study, remove_outputs, write_results, Report};
use super::table::Row;
use crate::fsutil;

/// A merge written.
#[derive(Debug)]
pub struct Merged {
    /// The whole study.
    pub study: Study,
    pub report: Report,
    /// What reading the directories back left out and why.
    pub warnings: Vec<String>,
}

/// Whether `a` and `b` name the same directory (both existing).
fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Merges the study directories `dirs` into `out` (not one of them). Runs may be missing only
/// with `partial`, the reason the files then give.
pub fn merge(dirs: &[PathBuf], out: &Path, partial: Option<&str>) -> Result<Merged, StudyError> {
    let studies = dirs
        .iter()
        .map(|d| read_study(d)?.ok_or_else(|| StudyError::NoDefinition { dir: d.clone() }))
        .collect::<Result<Vec<_>, _>>()?;
    let Some(first) = studies.first() else {
        return Err(StudyError::Invalid {
            field: "dirs",
            reason: "no directory to merge".into(),
        });
    };
    for (dir, study) in dirs.iter().zip(&studies).skip(1) {
        let differences: Vec<&str> = study
            .differences(first)?
            .into_iter()
            .filter(|&d| d != "shard")
            .collect();
        if !differences.is_empty() {
            return Err(StudyError::DifferentStudies {
                first: dirs[0].clone(),
                other: dir.clone(),
                differences,
            });
        }
    }
    let whole = first.whole();
    let plan = whole.plan();
    let ids = whole.ids(&whole.indices());

    let mut source: Vec<Option<usize>> = vec![None; plan.len()];
    let mut rows: Vec<Row> = Vec::new();
    let mut warnings = Vec::new();
    for (d, dir) in dirs.iter().enumerate() {
        if let Some(e) = dirs[..d].iter().find(|e| same_dir(e, dir)) {
            return Err(StudyError::GivenTwice {
                dir: dir.clone(),
                also: (e != dir).then(|| e.clone()),
            });
        }
        let back = read_rows(dir, &whole, &ids)?;
        warnings.extend(back.warnings);
        for row in back.rows {
            if let Some(other) = source[row.index].replace(d) {
                return Err(StudyError::InTwoDirectories {
                    id: row.id,
                    run: whole.describe(row.index),
                    first: dirs[other].clone(),
                    second: dir.clone(),
                });
            }
            rows.push(row);
        }
    }
    rows.sort_by_key(|r| r.index);
    let mut versions: Vec<&str> = rows.iter().map(|r| r.node.mujoco.as_str()).collect();
    versions.sort_unstable();
    versions.dedup();
    if versions.len() > 1 {
        return Err(StudyError::MixedMujoco {
            versions: versions.into_iter().map(str::to_owned).collect(),
        });
    }
    let missing = plan.len() - rows.len();
    if missing > 0 && partial.is_none() {
        let first_index = source.iter().position(Option::is_none).unwrap_or(0);
        return Err(StudyError::Missing {
            missing,
            total: plan.len(),
            first_id: whole.run_id(&plan.spec(first_index)),
            first_run: whole.describe(first_index),
            first_index,
            shards: studies
                .iter()
                .filter_map(|s| s.shard().map(|s| format!("{}/{}", s.index, s.count)))
                .collect(),
        });
    }
    if let Some(dir) = dirs.iter().find(|d| same_dir(d, out)) {
        return Err(StudyError::OutputIsInput { dir: dir.clone() });
    }
    fsutil::ensure_writable_dir(out)?;
    // A merge replaces the files of an earlier merge in its output directory.
    remove_outputs(out)?;
    let expected = plan.len();
    let report = write_results(out, &whole, rows, expected, partial.unwrap_or_default())?;
    Ok(Merged {
        study: whole,
        report,
        warnings,
    })
}
