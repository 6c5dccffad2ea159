//! `sim push`: the push-recovery study ([`crate::study::push`]); `sim push merge` joins its
//! shards. This module turns the flags into a [`PushDefinition`], shows the progress, prints
//! every cell's result and the speed, handles signals and exit codes.
//!
//! Every flag is checked before any walk (exit status 2, one line naming the flag), and the
//! first walk is prepared. A signal stops the walks; only `push.json` is then written and the
//! exit status is 128 + the signal number. A walk that cannot run ends the study with
//! [`EXIT_ERRORED`].

use std::process::ExitCode;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::cmd::cli::{ConfigFlags, PushArgs, PushCommand, PushMergeArgs};
use crate::cmd::signals;
use crate::cmd::sweep::{parse_variants, shard, EXIT_ERRORED};
use crate::config::PushDirection;
use crate::run::outcome::Outcome;
use crate::study::push::run::{describe_row, merge, run_study, PushProgress, PushReport};
use crate::study::push::{parse_mms, Cell, Compensation, Phase, PushDefinition, PushStudy};
use crate::study::{build_version, exec, model_id, StudyError};
use crate::SimError;

/// The flag of a field of the definition, for errors.
fn flag_of(field: &str) -> &'static str {
    match field {
        "variants" => "--variants",
        "compensations" => "--compensation",
        "directions" => "--directions",
        "phases" => "--phases",
        "step" => "--step",
        "bracket" => "--bracket",
        "resolution" => "--resolution",
        "checks" => "--checks",
        "shard" => "--shard",
        "jobs" => "--jobs",
        "model" => "--model",
        "base_config" => "--config",
        "dirs" => "push merge",
        _ => "push",
    }
}

/// A study error naming the flag of `sim push`.
fn to_sim(e: StudyError) -> SimError {
    match e {
        StudyError::Invalid { field, reason } => SimError::flag(flag_of(field), reason),
        StudyError::OutputIsInput { .. } | StudyError::Locked { .. } => {
            SimError::flag("--out", e.to_string())
        }
        StudyError::InputLocked { .. } => SimError::flag("push merge", e.to_string()),
        other => other.into(),
    }
}

/// Comma-separated names parsed by `parse`, returned in the order of `all` without
/// duplicates.
fn parse_list<T: Copy + PartialEq>(
    flag: &str,
    text: &str,
    all: &[T],
    name: impl Fn(T) -> String,
) -> Result<Vec<T>, SimError> {
    let mut chosen = vec![false; all.len()];
    for item in text.split(',').map(str::trim) {
        let i = all.iter().position(|a| name(*a) == item).ok_or_else(|| {
            let names: Vec<String> = all.iter().map(|a| name(*a)).collect();
            SimError::flag(
                flag,
                format!("unknown name {item:?} (expected {})", names.join(", ")),
            )
        })?;
        chosen[i] = true;
    }
    Ok(all
        .iter()
        .zip(chosen)
        .filter_map(|(a, c)| c.then_some(*a))
        .collect())
}

/// Parses `--phases`: `ssP` and `ds`, returned ascending without duplicates.
fn parse_phases(text: &str) -> Result<Vec<Phase>, SimError> {
    let mut phases = text
        .split(',')
        .map(|item| {
            Phase::from_name(item.trim()).ok_or_else(|| {
                SimError::flag(
                    "--phases",
                    format!("{item:?} is not ssP (P an integer percent, 0 to 100) or ds"),
                )
            })
        })
        .collect::<Result<Vec<Phase>, SimError>>()?;
    phases.sort_unstable();
    phases.dedup();
    Ok(phases)
}

/// A speed flag in m/s, a multiple of 0.001 in [0, 5], as mm/s.
fn speed(flag: &str, text: &str) -> Result<u32, SimError> {
    parse_mms(text).ok_or_else(|| {
        SimError::flag(
            flag,
            format!("{text:?} is not a speed in m/s in [0, 5] with at most three decimals"),
        )
    })
}

/// The study of the flags of `sim push`, and its robot model.
fn definition(args: &PushArgs) -> Result<(PushStudy, crate::world::scene::RobotModel), SimError> {
    let variants = parse_variants(&args.variants)?;
    let compensations = parse_list(
        "--compensation",
        &args.compensation,
        &Compensation::ALL,
        |c| c.name().into(),
    )?;
    let directions = parse_list("--directions", &args.directions, &PushDirection::ALL, |d| {
        d.name().into()
    })?;
    let phases = parse_phases(&args.phases)?;
    let (low, high) = args.bracket.split_once("..").ok_or_else(|| {
        SimError::flag(
            "--bracket",
            format!("{:?} is not LOW..HIGH (e.g. 0.05..1.55)", args.bracket),
        )
    })?;
    let (low, high) = (speed("--bracket", low)?, speed("--bracket", high)?);
    let resolution = speed("--resolution", &args.resolution)?;
    let shard = shard::parse(args.shard.as_deref(), args.shard_count, |name| {
        std::env::var_os(name).map(|v| v.to_string_lossy().into_owned())
    })?;
    let flags: &ConfigFlags = &args.config;
    let base = flags.load(args.steps)?;
    let model = flags.model();
    let study = PushStudy::new(PushDefinition {
        version: build_version(),
        model: model_id(&model)?,
        base,
        variants,
        compensations,
        directions,
        phases,
        step: args.step,
        low,
        high,
        resolution,
        checks: args.checks,
        shard,
    })
    .map_err(to_sim)?;
    Ok((study, model))
}

/// The progress bar on stderr, counting walks.
struct Bar(ProgressBar);

impl PushProgress for Bar {
    fn walk_ended(&self, _: &Cell, _: f64, _: &Outcome) {
        self.0.inc(1);
    }
}

/// Prints every cell's result on stdout, in cell order, and why a map was not written.
fn print_rows(study: &PushStudy, report: &PushReport) {
    for (i, row) in report.rows.iter().flatten().enumerate() {
        let index = study.indices()[i];
        println!("{}: {}", study.describe(index), describe_row(row, study));
    }
    for skipped in &report.maps_skipped {
        eprintln!("{skipped}");
    }
}

/// Runs the command (`sim push merge` included).
pub fn run(args: &PushArgs) -> Result<ExitCode, SimError> {
    if let Some(PushCommand::Merge(merge_args)) = &args.command {
        return run_merge(merge_args);
    }
    let out = args
        .out
        .as_deref()
        .ok_or_else(|| SimError::flag("--out", "is required"))?;
    let pool = exec::pool(args.jobs).map_err(to_sim)?;
    let (study, model) = definition(args)?;
    let signals = signals::install();
    let cells = study.indices().len();
    // A cell takes about 2 + log2((HIGH - LOW) / resolution) + checks walks.
    let d = study.definition();
    let per_cell = 2 + f64::from((d.high - d.low) / d.resolution).log2().ceil() as usize + d.checks;
    let bar = ProgressBar::with_draw_target(
        Some((cells * per_cell) as u64),
        ProgressDrawTarget::stderr(),
    );
    if let Ok(style) =
        ProgressStyle::with_template("{bar:40} {pos}/~{len} walks, {elapsed} elapsed, ETA {eta}")
    {
        bar.set_style(style);
    }
    let wall = Instant::now();
    let progress = Bar(bar);
    let report = run_study(&study, &model, out, &pool, signals.stop_flag(), &progress);
    progress.0.finish_and_clear();
    let seconds = wall.elapsed().as_secs_f64();
    let report = match report {
        Ok(r) => r,
        Err(e @ StudyError::CellFailed { .. }) => {
            eprintln!("error: {e}");
            return Ok(ExitCode::from(EXIT_ERRORED));
        }
        Err(e) => return Err(to_sim(e)),
    };
    if let Some(code) = signals.exit_status() {
        eprintln!(
            "interrupted: {} walks ran; only push.json is written in {}",
            report.walks,
            out.display()
        );
        return Ok(ExitCode::from(code));
    }
    print_rows(&study, &report);
    let threads = pool.current_num_threads();
    let of_what = match study.definition().shard {
        Some(s) => format!(" of shard {}/{}", s.index, s.count),
        None => String::new(),
    };
    println!(
        "{cells} cells{of_what}, {} walks in {seconds:.1} s on {threads} threads: {:.2} walks/s, \
         {:.2} walks/s per thread; wrote {}",
        report.walks,
        report.walks as f64 / seconds,
        report.walks as f64 / seconds / threads as f64,
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// `sim push merge DIR... --out DIR`.
fn run_merge(args: &PushMergeArgs) -> Result<ExitCode, SimError> {
    let (study, report) = merge(&args.dirs, &args.out).map_err(to_sim)?;
    print_rows(&study, &report);
    println!(
        "merged {} cells from {} directories into {}",
        study.cells(),
        args.dirs.len(),
        args.out.display()
    );
    Ok(ExitCode::SUCCESS)
}
