//! `sim sweep merge DIR... --out DIR [--allow-partial]`: joins the output directories of the
//! shards of one sweep into the files of a single-machine `sim sweep` of the same definition
//! (`runs.csv`, `success.csv`, `success.png` and `sweep.json` byte for byte; `nodes.csv` in the
//! same order, with each run's own node).
//!
//! Checks, before anything is written: every directory holds a `sweep.json`, all of them the
//! same sweep but for the shard; the configuration rebuilt from it has the recorded hashes;
//! every line of the shards' files is a run of the sweep that agrees with it; no run is in two
//! directories (also not with `--allow-partial`: that is two shards mixed up); all runs used one
//! MuJoCo version; and no run of the sweep is missing, unless `--allow-partial`, in which case
//! `runs.csv` and `success.csv` start with a `# partial: ...` line. Errors are exit status 2.
//! A merge whose runs include errored ones exits with [`super::EXIT_ERRORED`], like the sweep.

use std::path::Path;
use std::process::ExitCode;

use super::definition::{Definition, Plan, FORMAT};
use super::files::{self, Expected, Row};
use super::{parse_amplitudes, parse_seeds, parse_variants, Grid, Results};
use crate::cmd::cli::MergeArgs;
use crate::config::file;
use crate::SimError;

fn merge_error(reason: String) -> SimError {
    SimError::flag("sweep merge", reason)
}

/// Reads and parses `sweep.json` of `dir`.
fn definition(dir: &Path) -> Result<Definition, SimError> {
    let path = dir.join(files::SWEEP_JSON);
    let text = files::read_definition_text(dir)?.ok_or_else(|| {
        merge_error(format!(
            "{} has no {} (not the output of sim sweep)",
            dir.display(),
            files::SWEEP_JSON
        ))
    })?;
    let def: Definition = serde_json::from_str(&text).map_err(|e| SimError::InputFile {
        path: path.clone(),
        location: "file".into(),
        reason: e.to_string(),
    })?;
    if def.format != FORMAT {
        return Err(SimError::InputFile {
            path,
            location: "format".into(),
            reason: format!("{:?} is not {FORMAT:?}", def.format),
        });
    }
    Ok(def)
}

/// The grid and plan of `def` (read from `path`), checked against its recorded hashes.
fn rebuild(def: &Definition, path: &Path) -> Result<(Grid, Plan), SimError> {
    let bad = |location: &str, reason: String| SimError::InputFile {
        path: path.to_owned(),
        location: location.into(),
        reason,
    };
    let base = file::parse(path, &def.base_config)?;
    base.validate()
        .map_err(|e| bad("base_config", format!("{}: {}", e.key, e.reason)))?;
    let grid = Grid::new(&base, &def.sets)?;
    let recorded: Vec<&str> = def.configs.iter().map(|c| c.hash.as_str()).collect();
    if grid.hashes != recorded || grid.keys != def.keys {
        return Err(bad(
            "configs",
            "the configurations rebuilt from base_config and sets do not have the recorded \
             hashes (written by another version of sim?)"
                .into(),
        ));
    }
    let amplitudes = parse_amplitudes(&def.amplitudes.join(","))
        .map_err(|e| bad("amplitudes", e.to_string()))?;
    let seeds = parse_seeds(&def.seeds).map_err(|e| bad("seeds", e.to_string()))?;
    let variants =
        parse_variants(&def.variants.join(",")).map_err(|e| bad("variants", e.to_string()))?;
    let plan = Plan::new(amplitudes, grid.configs.len(), seeds, variants)
        .map_err(|e| bad("runs", e.to_string()))?;
    if plan.len() != def.runs || plan.amplitudes.len() != def.amplitudes.len() {
        return Err(bad(
            "runs",
            format!(
                "{} runs recorded, the definition gives {}",
                def.runs,
                plan.len()
            ),
        ));
    }
    Ok((grid, plan))
}

/// Whether `a` and `b` name the same directory (both existing).
fn same_dir(a: &Path, b: &Path) -> bool {
    match (a.canonicalize(), b.canonicalize()) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    }
}

/// Runs the command.
pub fn run(args: &MergeArgs) -> Result<ExitCode, SimError> {
    let defs = args
        .dirs
        .iter()
        .map(|d| definition(d))
        .collect::<Result<Vec<_>, _>>()?;
    let first = &defs[0];
    let whole = Definition {
        shard: None,
        ..first.clone()
    };
    for (dir, def) in args.dirs.iter().zip(&defs).skip(1) {
        let differences: Vec<&str> = def
            .differences(first)
            .into_iter()
            .filter(|&d| d != "shard")
            .collect();
        if !differences.is_empty() {
            return Err(merge_error(format!(
                "{} and {} hold different sweeps (their {} differ)",
                args.dirs[0].display(),
                dir.display(),
                differences.join(", ")
            )));
        }
    }
    let (grid, plan) = rebuild(first, &args.dirs[0].join(files::SWEEP_JSON))?;
    let ids = grid.ids(&plan, &plan.indices(None));
    let expected = Expected {
        grid: &grid,
        plan: &plan,
        ids: &ids,
    };

    let mut source: Vec<Option<usize>> = vec![None; plan.len()];
    let mut rows: Vec<Row> = Vec::new();
    for (d, dir) in args.dirs.iter().enumerate() {
        if let Some(e) = args.dirs[..d].iter().find(|e| same_dir(e, dir)) {
            return Err(merge_error(if e == dir {
                format!("{} is given twice", dir.display())
            } else {
                format!("{} is given twice (also as {})", dir.display(), e.display())
            }));
        }
        for row in files::read_rows(dir, &expected)? {
            if let Some(other) = source[row.index].replace(d) {
                let spec = plan.spec(row.index);
                return Err(merge_error(format!(
                    "run {} (amplitude {}, {}seed {}, {}) is in both {} and {}",
                    row.id,
                    spec.amplitude,
                    label_part(&grid, spec.config),
                    spec.seed,
                    spec.variant.name(),
                    args.dirs[other].display(),
                    dir.display()
                )));
            }
            rows.push(row);
        }
    }
    rows.sort_by_key(|r| r.index);
    let mut versions: Vec<&str> = rows.iter().map(|r| r.mujoco.as_str()).collect();
    versions.sort_unstable();
    versions.dedup();
    if versions.len() > 1 {
        return Err(merge_error(format!(
            "the runs were computed with different MuJoCo versions ({}); their results are \
             not comparable",
            versions.join(", ")
        )));
    }
    let missing = plan.len() - rows.len();
    if missing > 0 && !args.allow_partial {
        let first_missing = source.iter().position(Option::is_none).unwrap_or(0);
        let spec = plan.spec(first_missing);
        let shards: Vec<String> = defs
            .iter()
            .filter_map(|d| d.shard.map(|s| format!("{}/{}", s.index, s.count)))
            .collect();
        return Err(merge_error(format!(
            "{missing} of {} runs are missing, the first run {} (amplitude {}, {}seed {}, {}, \
             run {first_missing} of the list); the directories hold shards [{}]. Give every \
             shard, or --allow-partial to merge what is there",
            plan.len(),
            grid.run_id(&spec),
            spec.amplitude,
            label_part(&grid, spec.config),
            spec.seed,
            spec.variant.name(),
            shards.join(", ")
        )));
    }
    if let Some(dir) = args.dirs.iter().find(|d| same_dir(d, &args.out)) {
        return Err(SimError::flag(
            "--out",
            format!(
                "{} is one of the shard directories; merge into another one",
                dir.display()
            ),
        ));
    }
    files::check_writable(&args.out)?;

    let results = Results {
        grid: &grid,
        plan: &plan,
        definition: &whole,
        rows: &rows,
        expected: plan.len(),
        partial: (missing > 0).then(|| "merged with --allow-partial".to_owned()),
    };
    // A merge replaces the files of an earlier merge in its output directory.
    files::remove_outputs(&args.out)?;
    let rates = results.write(&args.out)?;
    results.print_rates(&rates);
    println!(
        "merged {} of {} runs, {} errored, from {} directories into {}",
        rows.len(),
        plan.len(),
        results.errors(),
        args.dirs.len(),
        args.out.display()
    );
    Ok(results.exit_status())
}

/// `key=value ... ` of configuration `config`, for messages (empty without swept keys).
fn label_part(grid: &Grid, config: usize) -> String {
    let label = grid.label(config);
    if label.is_empty() {
        label
    } else {
        format!("{label}, ")
    }
}
