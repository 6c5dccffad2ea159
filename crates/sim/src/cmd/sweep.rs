//! `sim sweep`: many closed-loop walks in parallel, one per (amplitude, configuration, seed,
//! variant), and the success rate of each variant and configuration against the plate height
//! amplitude (docs/method.md#closed-loop); `sim sweep merge` joins the shards of a sweep run on a cluster.
//!
//! This module turns the flags into a [`StudyDefinition`], shows the progress, handles signals
//! and exit codes; the study itself (its grid, run list and ids, the executor, the files and
//! their read-back, merge and resume) is [`crate::study`]'s.
//!
//! `--set section.key=V1,V2,...` sweeps a key over values (commas inside `[...]` belong to one
//! value); several `--set` make a grid, in the order given. Every value is checked before any
//! run starts, and two values that give the same configuration are refused.
//!
//! `--shard K/N` runs only the runs whose index is K modulo N (`--shard auto` takes K and N
//! from Slurm or Kubernetes, see [`shard`]); the shards of one sweep are joined by
//! `sim sweep merge` ([`crate::study::merge()`]) into the same bytes a single-machine sweep
//! writes. The runs go to a local thread pool of `--jobs` threads (all cores by default, at most
//! [`crate::study::MAX_JOBS`]). `DIR` receives the files of [`crate::study::store`] and
//! [`crate::study::table`].
//!
//! `--resume` keeps the runs already in `DIR` (which must hold the same sweep, written by the
//! same build) and runs the others ([`crate::study::session`]). Without `--resume`, the files
//! of an earlier sweep in `DIR` are removed first. `DIR` is locked while the sweep writes it:
//! a second sweep (or a merge) into it exits 2.
//!
//! Before any run, the flags, the configuration and the model are checked (one walk is
//! prepared) and `DIR` is checked writable; bad input is exit status 2, and so is a file read
//! back that is not a regular file or holds values that are not a run's results. Until the
//! runs start, a signal ends the process at once. Once they run, a signal (SIGINT, SIGTERM,
//! SIGHUP) stops starting runs and stops the running ones, which are left out; the
//! files are written with the runs that finished, `runs.csv` and `success.csv` starting with a
//! `# partial: ...` line, and the exit status is 128 + the signal number. A sweep (or merge) in
//! which any run errored exits with [`EXIT_ERRORED`] and says how many.

pub mod shard;

use std::ops::Range;
use std::process::ExitCode;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

use crate::cmd::cli::{ConfigFlags, MergeArgs, PairArgs, SweepArgs, SweepCommand};
use crate::cmd::signals::{self, signal_name};
use crate::config::{file, ConfigError, Variant};
use crate::study::table::SUCCESS_PNG;
use crate::study::{
    self, build_version, exec, model_id, pairing, Axis, MergeOptions, Progress, Report, RunResult,
    RunSpec, Session, Study, StudyDefinition, StudyError, MAX_CONFIGS,
};
use crate::SimError;

/// Exit status of a sweep (or merge) in which at least one run errored: the status of a run
/// that could not complete.
pub const EXIT_ERRORED: u8 = 3;

/// The flag of a field of the definition, for errors.
fn flag_of(field: &str) -> &'static str {
    match field {
        "amplitudes" => "--amplitudes",
        "seeds" => "--seeds",
        "variants" => "--variants",
        "shard" => "--shard",
        "jobs" => "--jobs",
        "model" => "--model",
        "base_config" => "--config",
        "dirs" => "sweep merge",
        _ => "sweep",
    }
}

/// A study's error as the command line reports it, naming its flag; the errors of the
/// directories read are named `sweep merge` (`study_error` below).
impl From<StudyError> for SimError {
    fn from(e: StudyError) -> SimError {
        study_error(e, "sweep merge")
    }
}

/// The conversion above, with the errors of the directories read (no definition, locked, a
/// variant missing, shards that do not fit together) named by `command`.
fn study_error(e: StudyError, command: &'static str) -> SimError {
    let reason = e.to_string();
    match e {
        StudyError::Sim(e) => e,
        StudyError::Invalid { field, reason } => SimError::flag(flag_of(field), reason),
        StudyError::DuplicateAxis { axis } => ConfigError::Override {
            key: axis,
            reason: "this key is already swept by an earlier --set".into(),
        }
        .into(),
        StudyError::TooManyConfigurations { axis } => ConfigError::Override {
            key: axis,
            reason: format!("the grid would exceed {MAX_CONFIGS} configurations"),
        }
        .into(),
        StudyError::SameConfiguration { label, other } => ConfigError::Override {
            key: label,
            reason: format!("gives the same configuration as {other}"),
        }
        .into(),
        StudyError::TooManyRuns { .. } => SimError::flag("--seeds/--amplitudes/--set", reason),
        StudyError::File {
            path,
            location,
            reason,
        } => SimError::InputFile {
            path,
            location,
            reason,
        },
        StudyError::RunsWithoutDefinition { .. }
        | StudyError::OtherBuild { .. }
        | StudyError::AnotherStudy { .. }
        | StudyError::OtherMujoco { .. } => SimError::flag("--resume", reason),
        StudyError::MixedBuilds { .. } => SimError::flag(
            command,
            format!("{reason}. --allow-mixed-versions merges them all the same"),
        ),
        StudyError::Missing { .. } => SimError::flag(
            command,
            format!("{reason}. Give every shard, or --allow-partial to merge what is there"),
        ),
        StudyError::VariantNotSwept { .. }
        | StudyError::NoDefinition { .. }
        | StudyError::DifferentStudies { .. }
        | StudyError::GivenTwice { .. }
        | StudyError::InTwoDirectories { .. }
        | StudyError::MixedMujoco { .. }
        | StudyError::InputLocked { .. } => SimError::flag(command, reason),
        StudyError::OutputIsInput { .. } | StudyError::Locked { .. } => {
            SimError::flag("--out", reason)
        }
        StudyError::Threads(t) => SimError::Threads(t),
        StudyError::CellFailed { .. } => SimError::flag("push", reason),
    }
}

/// Splits `V1,V2,...` at the commas outside brackets.
pub fn split_values(text: &str) -> Vec<String> {
    let mut values = vec![String::new()];
    let mut depth = 0i32;
    for c in text.chars() {
        match c {
            '[' => depth += 1,
            ']' => depth -= 1,
            _ => {}
        }
        if c == ',' && depth <= 0 {
            values.push(String::new());
        } else if let Some(last) = values.last_mut() {
            last.push(c);
        }
    }
    values.into_iter().map(|v| v.trim().to_owned()).collect()
}

/// The axes of the `--set section.key=V1,V2,...` flags, in order.
pub fn parse_axes(sets: &[String]) -> Result<Vec<Axis>, SimError> {
    sets.iter()
        .map(|set| {
            let (key, values) = file::split_override(set)?;
            Ok(Axis {
                key,
                values: split_values(&values),
            })
        })
        .collect()
}

/// Parses `--amplitudes`: comma-separated numbers of metres (their range is checked with the
/// definition). The result is sorted ascending without duplicates, -0 read as 0.
pub fn parse_amplitudes(text: &str) -> Result<Vec<f64>, SimError> {
    let mut amplitudes = text
        .split(',')
        .map(|item| {
            let item = item.trim();
            // `+ 0.0` turns -0 into 0, so that it prints as 0.
            item.parse::<f64>().map(|a| a + 0.0).map_err(|_| {
                SimError::flag(
                    "--amplitudes",
                    format!("{item:?} is not a number of metres"),
                )
            })
        })
        .collect::<Result<Vec<f64>, SimError>>()?;
    amplitudes.sort_by(f64::total_cmp);
    amplitudes.dedup();
    Ok(amplitudes)
}

/// Parses `--seeds`: a half-open range `A..B` of unsigned integers (it must not be empty,
/// which is checked with the definition).
pub fn parse_seeds(text: &str) -> Result<Range<u64>, SimError> {
    let bad = |why: &str| SimError::flag("--seeds", format!("{text:?} {why}"));
    let (a, b) = text
        .split_once("..")
        .ok_or_else(|| bad("is not a range A..B (e.g. 0..100)"))?;
    let parse = |s: &str| s.trim().parse::<u64>();
    match (parse(a), parse(b)) {
        (Ok(a), Ok(b)) => Ok(a..b),
        _ => Err(bad("is not a range A..B of non-negative integers")),
    }
}

/// Parses `--variants`: comma-separated names from `tau`, `no-time-shift`, `no-tau`,
/// `open-loop`. The result is in that order, without duplicates.
pub fn parse_variants(text: &str) -> Result<Vec<Variant>, SimError> {
    let mut chosen = [false; Variant::EVERY.len()];
    for item in text.split(',').map(str::trim) {
        let i = Variant::EVERY
            .iter()
            .position(|v| v.name() == item)
            .ok_or_else(|| {
                SimError::flag(
                    "--variants",
                    format!(
                        "unknown variant {item:?} \
                         (expected tau, no-time-shift, no-tau or open-loop)"
                    ),
                )
            })?;
        chosen[i] = true;
    }
    Ok(Variant::EVERY
        .iter()
        .zip(chosen)
        .filter_map(|(v, c)| c.then_some(*v))
        .collect())
}

/// `value` of a flag that clap requires (absent only with a subcommand).
fn required<'a>(value: Option<&'a str>, flag: &str) -> Result<&'a str, SimError> {
    value.ok_or_else(|| SimError::flag(flag, "is required"))
}

/// The progress bar on stderr, and the message of every run that errors.
struct Bar(ProgressBar);

impl Progress for Bar {
    fn run_ended(&self, spec: &RunSpec, result: Option<&RunResult>) {
        self.0.inc(1);
        if let Some(RunResult::Error(e)) = result {
            self.0.suspend(|| {
                eprintln!(
                    "run amplitude {} seed {} {}: error: {e}",
                    spec.amplitude,
                    spec.seed,
                    spec.variant.name()
                )
            });
        }
    }
}

/// Prints one line per rate on stdout, and why `success.png` was not written.
fn print_rates(study: &Study, report: &Report) {
    for r in &report.rates {
        let rate = r.rate.map_or("-".to_owned(), |(rate, (lo, hi))| {
            format!("{rate:.3} [{lo:.3}, {hi:.3}]")
        });
        let label = study.grid().label(r.config);
        println!(
            "amplitude {} m, {}{}{}: {}/{} walked, rate {rate}",
            r.amplitude,
            r.variant.name(),
            if label.is_empty() { "" } else { ", " },
            label,
            r.walked,
            r.runs
        );
    }
    if let Some(e) = &report.png_skipped {
        eprintln!("{SUCCESS_PNG} not written: {e}");
    }
}

/// [`EXIT_ERRORED`] with a message on stderr if any run errored, else success.
fn exit_status(report: &Report) -> ExitCode {
    match report.errors() {
        0 => ExitCode::SUCCESS,
        n => {
            eprintln!(
                "error: {n} of {} runs errored (outcome error in runs.csv)",
                report.rows.len()
            );
            ExitCode::from(EXIT_ERRORED)
        }
    }
}

/// The study of the flags of `sim sweep`, and its robot model.
fn definition(args: &SweepArgs) -> Result<(Study, crate::world::scene::RobotModel), SimError> {
    let amplitudes = parse_amplitudes(required(args.amplitudes.as_deref(), "--amplitudes")?)?;
    let seeds = parse_seeds(required(args.seeds.as_deref(), "--seeds")?)?;
    let variants = parse_variants(&args.variants)?;
    let shard = shard::parse(args.shard.as_deref(), args.shard_count, |name| {
        std::env::var_os(name).map(|v| v.to_string_lossy().into_owned())
    })?;
    let flags = ConfigFlags {
        config: args.config.clone(),
        set: Vec::new(),
        model: args.model.clone(),
    };
    let base = flags.load(args.steps)?;
    let axes = parse_axes(&args.set)?;
    let model = flags.model();
    let study = Study::new(StudyDefinition {
        version: build_version(),
        amplitudes,
        seeds,
        variants,
        model: model_id(&model)?,
        base,
        axes,
        shard,
    })?;
    Ok((study, model))
}

/// Runs the command (`sim sweep merge` included).
pub fn run(args: &SweepArgs) -> Result<ExitCode, SimError> {
    match &args.command {
        Some(SweepCommand::Merge(merge_args)) => return merge(merge_args),
        Some(SweepCommand::Pair(pair_args)) => return pair(pair_args),
        None => {}
    }
    let out = args
        .out
        .as_deref()
        .ok_or_else(|| SimError::flag("--out", "is required"))?;
    let pool = exec::pool(args.jobs)?;
    let (study, model) = definition(args)?;
    let mut session = Session::open(&study, &model, out, args.resume)?;
    // Until the runs start, a signal ends the process at once (nothing is half-written: every
    // file is replaced atomically); from here on it stops the runs and the files are written.
    let signals = signals::install();
    for warning in session.warnings() {
        eprintln!("warning: {warning}");
    }
    let todo = session.todo().len();
    if session.resumed() > 0 {
        println!(
            "resuming: {} of {} runs already in {}, {todo} to run",
            session.resumed(),
            session.expected(),
            out.display(),
        );
    }
    let bar = ProgressBar::with_draw_target(Some(todo as u64), ProgressDrawTarget::stderr());
    if let Ok(style) =
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} elapsed, ETA {eta}")
    {
        bar.set_style(style);
    }
    let wall = Instant::now();
    let progress = Bar(bar);
    let ran = session.run(&pool, signals.stop_flag(), &progress);
    progress.0.finish_and_clear();
    let ran = ran?;
    let expected = session.expected();
    let signal = signals.exit_status();
    let why = format!(
        "interrupted by {}",
        signal.map_or("a stop".into(), signal_name)
    );
    let report = session.finish(&why)?;

    print_rates(&study, &report);
    let of_what = match study.shard() {
        Some(s) => format!(" of shard {}/{}", s.index, s.count),
        None => String::new(),
    };
    println!(
        "{} of {expected} runs{of_what} finished, {} errored; {ran} ran now, in {:.1} s; wrote {}",
        report.rows.len(),
        report.errors(),
        wall.elapsed().as_secs_f64(),
        out.display()
    );
    let status = exit_status(&report);
    Ok(match signal {
        Some(code) => {
            eprintln!(
                "interrupted by {}: the files hold the {} runs that finished",
                signal_name(code),
                report.rows.len()
            );
            ExitCode::from(code)
        }
        None => status,
    })
}

/// `sim sweep merge DIR... --out DIR [--allow-partial]` ([`crate::study::merge()`]). Errors
/// are exit status 2; a merge whose runs include errored ones exits with [`EXIT_ERRORED`].
fn merge(args: &MergeArgs) -> Result<ExitCode, SimError> {
    let options = MergeOptions {
        partial: args.allow_partial.then_some("merged with --allow-partial"),
        mixed_builds: args.allow_mixed_versions,
    };
    let merged = study::merge(&args.dirs, &args.out, options)?;
    for warning in &merged.warnings {
        eprintln!("warning: {warning}");
    }
    print_rates(&merged.study, &merged.report);
    println!(
        "merged {} of {} runs, {} errored, from {} directories into {}",
        merged.report.rows.len(),
        merged.report.expected,
        merged.report.errors(),
        args.dirs.len(),
        args.out.display()
    );
    Ok(exit_status(&merged.report))
}

/// `sim sweep pair`: one line per amplitude and configuration.
fn pair(args: &PairArgs) -> Result<ExitCode, SimError> {
    let rows = pairing::pair(&args.dir, args.variant, args.baseline, args.metric)
        .map_err(|e| study_error(e, "sweep pair"))?;
    println!(
        "{} - {}, {} per seed (seeds both walked): amplitude, configuration, pairs, median \
         difference, lower / higher / equal, sign test p",
        args.variant.name(),
        args.baseline.name(),
        args.metric.name()
    );
    for r in rows {
        println!(
            "{} {} {} {} {} / {} / {} p={:.2e}",
            r.amplitude,
            if r.label.is_empty() { "-" } else { &r.label },
            r.pairs,
            r.median.map_or("-".into(), |m| format!("{m:+.6}")),
            r.lower,
            r.higher,
            r.equal,
            r.p
        );
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parsers_accept_good_input_and_reject_bad_input() {
        assert_eq!(
            parse_amplitudes("0.03, 0,0.01,0").unwrap(),
            [0.0, 0.01, 0.03]
        );
        assert_eq!(parse_amplitudes("-0").unwrap()[0].to_string(), "0");
        for bad in ["", "0.01,x", "1 cm"] {
            assert!(
                matches!(parse_amplitudes(bad), Err(SimError::Flag { .. })),
                "{bad}"
            );
        }
        assert_eq!(parse_seeds("0..100").unwrap(), 0..100);
        assert_eq!(parse_seeds(" 3 .. 4").unwrap(), 3..4);
        for bad in ["5", "-1..3", "a..b", "0..=3"] {
            assert!(
                matches!(parse_seeds(bad), Err(SimError::Flag { .. })),
                "{bad}"
            );
        }
        assert_eq!(
            parse_variants("open-loop,tau,tau").unwrap(),
            [Variant::Tau, Variant::OpenLoop]
        );
        assert_eq!(
            parse_variants("no-tau,no-time-shift,tau").unwrap(),
            [Variant::Tau, Variant::NoTimeShift, Variant::NoTau]
        );
        assert!(matches!(
            parse_variants("tau,fast"),
            Err(SimError::Flag { .. })
        ));
        let axes = parse_axes(&[
            "feedback.x.k3 = 0, 0.1".into(),
            "inverse.poles=[0.9, 0.9, 0],[0.95,0.951,0]".into(),
        ])
        .unwrap();
        assert_eq!(axes[0].to_string(), "feedback.x.k3=0,0.1");
        assert_eq!(axes[1].values, ["[0.9, 0.9, 0]", "[0.95,0.951,0]"]);
        assert!(parse_axes(&["=1".into()]).is_err());
    }

    #[test]
    fn study_errors_name_the_flag() {
        let base = crate::config::WalkConfig::default();
        let definition = |amplitudes: Vec<f64>, seeds: Range<u64>, axes: &[&str]| {
            let axes =
                parse_axes(&axes.iter().map(|a| (*a).to_owned()).collect::<Vec<_>>()).unwrap();
            Study::new(StudyDefinition {
                version: build_version(),
                amplitudes,
                seeds,
                variants: vec![Variant::Tau],
                model: "m".into(),
                base: base.clone(),
                axes,
                shard: None,
            })
            .map(drop)
            .map_err(SimError::from)
            .unwrap_err()
            .to_string()
        };
        let e = definition(vec![-0.01], 0..1, &[]);
        assert!(
            e.starts_with("--amplitudes: -0.01 is not a number of metres in"),
            "{e}"
        );
        let e = definition(vec![f64::NAN], 0..1, &[]);
        assert!(e.starts_with("--amplitudes: NaN "), "{e}");
        let e = definition(vec![0.0], 2..2, &[]);
        assert!(e.starts_with("--seeds: 2..2 is empty"), "{e}");
        let e = definition(vec![0.0], 0..1_000_001, &[]);
        assert!(e.starts_with("--seeds/--amplitudes/--set: "), "{e}");
        let e = definition(vec![0.0], 0..1, &["plan.steps=1", "plan.steps=2"]);
        assert_eq!(
            e,
            "--set plan.steps=2: this key is already swept by an earlier --set"
        );
        let e = definition(vec![0.0], 0..1, &["feedback.x.k3=0.1,0.10"]);
        assert_eq!(
            e,
            "--set feedback.x.k3=0.10: gives the same configuration as feedback.x.k3=0.1"
        );
        let e = definition(vec![0.0], 0..1, &["feedback.x.k3=0,99"]);
        assert!(e.starts_with("--set feedback.x.k3=99: "), "{e}");
    }
}
