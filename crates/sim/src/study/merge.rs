//! Merging the directories of the shards of one study into the files of the whole study, as a
//! single machine writes them (`runs.csv`, `success.csv`, `success.png` and `sweep.json` byte
//! for byte; `nodes.csv` in the same order, with each run's own node).
//!
//! Checks, before anything is written: no directory is being written by another process (each
//! is locked shared while it is read, the output directory exclusively while it is written);
//! every directory holds a `sweep.json`, all of them the same study but for the shard, each
//! read back and checked ([`Study::from_json`]); all of them written by one build of `sim`,
//! unless mixed builds are allowed (the merged `sweep.json` then lists every version); every
//! line of the shards' files is a run of the study that agrees with it; no run is in two
//! directories (also when runs may be missing: that is two shards mixed up); all runs used one
//! MuJoCo version; and no run of the study is missing, unless allowed, in which case
//! `runs.csv` and `success.csv` start with a `# partial: ...` line.

use std::path::{Path, PathBuf};

use super::definition::Study;
use super::error::StudyError;
use super::store::{read_rows, read_study, remove_outputs, write_results, Report};
use super::table::Row;
use crate::fsutil::{self, DirLock};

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

/// What a merge may do.
#[derive(Debug, Clone, Copy, Default)]
pub struct MergeOptions<'a> {
    /// Merge when runs are missing, the files giving this reason.
    pub partial: Option<&'a str>,
    /// Merge directories written by different builds of `sim`.
    pub mixed_builds: bool,
}

/// Merges the study directories `dirs` into `out` (not one of them); see the module doc.
pub fn merge(dirs: &[PathBuf], out: &Path, options: MergeOptions) -> Result<Merged, StudyError> {
    // Held until the merge is written: no sweep starts writing a directory while it is read.
    let mut locks = Vec::with_capacity(dirs.len());
    for dir in dirs {
        let lock =
            DirLock::shared(dir)?.ok_or_else(|| StudyError::InputLocked { dir: dir.clone() })?;
        locks.push(lock);
    }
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
            .filter(|&d| d != "shard" && d != "version")
            .collect();
        if !differences.is_empty() {
            return Err(StudyError::DifferentStudies {
                first: dirs[0].clone(),
                other: dir.clone(),
                differences,
            });
        }
    }
    let mut versions: Vec<(String, PathBuf)> = Vec::new();
    for (dir, study) in dirs.iter().zip(&studies) {
        let version = &study.definition().version;
        if !versions.iter().any(|(v, _)| v == version) {
            versions.push((version.clone(), dir.clone()));
        }
    }
    if versions.len() > 1 && !options.mixed_builds {
        return Err(StudyError::MixedBuilds { versions });
    }
    let mut names: Vec<String> = versions.into_iter().map(|(v, _)| v).collect();
    names.sort();
    let whole = first.whole(names.join(" + "));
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
        let back = read_rows(dir, &whole, &ids, plan.count(studies[d].shard()))?;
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
    if missing > 0 && options.partial.is_none() {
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
    let _out_lock = DirLock::exclusive(out)?.ok_or_else(|| StudyError::Locked {
        dir: out.to_owned(),
    })?;
    // A merge replaces the files of an earlier merge in its output directory.
    remove_outputs(out)?;
    let expected = plan.len();
    let why = options.partial.unwrap_or_default();
    let report = write_results(out, &whole, rows, expected, why)?;
    Ok(Merged {
        study: whole,
        report,
        warnings,
    })
}
