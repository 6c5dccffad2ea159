//! `sim sweep`: many closed-loop walks in parallel, one per (amplitude, seed, variant), and the
//! success rate of each variant against the plate height amplitude (SPEC section 5).
//!
//! Every run is the default walk of `sim --terrain random --amplitude A --seed S` with the
//! variant's flags and `--steps K`: random plates of [`crate::walk_cmd::PLATE_LENGTH`] whose
//! heights are uniform in `[-A, A]`. Amplitude 0 is the same kind of scene with every plate at
//! height 0 (not the flat-ground scene), so the only thing that changes along the amplitude axis
//! is the plate heights.
//!
//! The runs go to a local rayon thread pool of `--jobs` threads (all cores by default). The
//! output is ordered by amplitude (ascending), seed (ascending) and variant (tau, no-tau,
//! open-loop), whatever the order in which runs finish, and every run is deterministic, so the
//! files do not depend on `--jobs`. `DIR` receives:
//! - `runs.csv` ([`RUNS_HEADER`]): one row per finished run. `outcome` is `walked`, `fell` or
//!   `error`; `fall_time` (simulation time [s]) is empty unless the robot fell; for `error` the
//!   numbers are empty and `error` holds the message (a run that fails does not stop the sweep).
//! - `success.csv` ([`SUCCESS_HEADER`]): per amplitude and variant, `runs` (finished runs without
//!   errors), `walked`, `rate = walked / runs` and its 95 % Wilson score interval
//!   ([`wilson_interval`]); the last three are empty when `runs` is 0.
//! - `success.png`: the rates against the amplitude, one line per variant, with the intervals.
//!
//! Ctrl-C stops starting runs; the running ones are stopped through their `stop` flag and, being
//! unfinished, left out of the files, which hold every run that finished. The exit status is then
//! 1 (0 for a complete sweep); bad arguments give 2 before anything runs.

use std::fmt::Write as _;
use std::ops::Range;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;

use crate::cli::SweepArgs;
use crate::controller::ControllerConfig;
use crate::plot::{self, Figure, Mark, Panel, Series, PALETTE};
use crate::run_log::install_interrupt_flag;
use crate::scene::{default_model_path, load_scene};
use crate::walk::{run_walk, NoObserver, Outcome, Variant, WalkResult};
use crate::walk_cmd::random_plates;
use crate::SimError;

/// Header row of `runs.csv`.
pub const RUNS_HEADER: &str = "amplitude,seed,variant,outcome,fall_time,steps_completed,\
                               time_shift,resets,ss_zmp_error_median,error";

/// Header row of `success.csv`.
pub const SUCCESS_HEADER: &str = "amplitude,variant,runs,walked,rate,ci_low,ci_high";

/// The standard normal quantile of 97.5 %: the `z` of a two-sided 95 % interval.
pub const Z_95: f64 = 1.959_963_984_540_054;

/// Size of `success.png` in pixels.
pub const PLOT_SIZE: (u32, u32) = (1100, 700);

/// Stack size of the worker threads: a walk keeps its controller on the stack.
const WORKER_STACK: usize = 8 << 20;

/// The variants in output order.
const VARIANTS: [Variant; 3] = [Variant::Tau, Variant::NoTau, Variant::OpenLoop];

/// One run of the sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSpec {
    pub amplitude: f64,
    pub seed: u64,
    pub variant: Variant,
}

/// A finished run: its spec and its result, or the message of the error that stopped it.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    pub spec: RunSpec,
    pub result: Result<WalkResult, String>,
}

/// The Wilson score interval of a binomial proportion: `successes` out of `n` trials, normal
/// quantile `z` ([`Z_95`] for 95 %). `None` for `n = 0` or `successes > n`.
///
/// With `p = successes / n`, the interval is
/// `(p + z^2 / 2n ± z sqrt(p (1 - p) / n + z^2 / 4n^2)) / (1 + z^2 / n)`, clamped to `[0, 1]`
/// against rounding. Unlike the normal approximation it stays inside `[0, 1]` and is not
/// degenerate at 0 or `n` successes.
pub fn wilson_interval(successes: usize, n: usize, z: f64) -> Option<(f64, f64)> {
    if n == 0 || successes > n {
        return None;
    }
    let n = n as f64;
    let p = successes as f64 / n;
    let z2 = z * z;
    let denominator = 1.0 + z2 / n;
    let centre = (p + z2 / (2.0 * n)) / denominator;
    let half = z * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt() / denominator;
    Some(((centre - half).max(0.0), (centre + half).min(1.0)))
}

/// Parses `--amplitudes`: comma-separated finite, non-negative metres. The result is sorted
/// ascending without duplicates.
pub fn parse_amplitudes(text: &str) -> Result<Vec<f64>, SimError> {
    let mut amplitudes = text
        .split(',')
        .map(|item| {
            let item = item.trim();
            match item.parse::<f64>() {
                Ok(a) if a.is_finite() && a >= 0.0 => Ok(a),
                _ => Err(SimError::BadInput(format!(
                    "--amplitudes: {item:?} is not a finite non-negative number of metres"
                ))),
            }
        })
        .collect::<Result<Vec<f64>, SimError>>()?;
    amplitudes.sort_by(f64::total_cmp);
    amplitudes.dedup();
    Ok(amplitudes)
}

/// Parses `--seeds`: a non-empty half-open range `A..B` of unsigned integers.
pub fn parse_seeds(text: &str) -> Result<Range<u64>, SimError> {
    let bad = |why: &str| SimError::BadInput(format!("--seeds: {text:?} {why}"));
    let (a, b) = text
        .split_once("..")
        .ok_or_else(|| bad("is not a range A..B (e.g. 0..100)"))?;
    let parse = |s: &str| s.trim().parse::<u64>();
    let (a, b) = match (parse(a), parse(b)) {
        (Ok(a), Ok(b)) => (a, b),
        _ => return Err(bad("is not a range A..B of non-negative integers")),
    };
    if a >= b {
        return Err(bad(
            "is empty: A..B holds the seeds A to B - 1, so B must exceed A",
        ));
    }
    Ok(a..b)
}

/// Parses `--variants`: comma-separated names from `tau`, `no-tau`, `open-loop`. The result is
/// in that order, without duplicates.
pub fn parse_variants(text: &str) -> Result<Vec<Variant>, SimError> {
    let mut chosen = [false; VARIANTS.len()];
    for item in text.split(',').map(str::trim) {
        let i = VARIANTS
            .iter()
            .position(|v| v.name() == item)
            .ok_or_else(|| {
                SimError::BadInput(format!(
                    "--variants: unknown variant {item:?} (expected tau, no-tau or open-loop)"
                ))
            })?;
        chosen[i] = true;
    }
    Ok(VARIANTS
        .iter()
        .zip(chosen)
        .filter_map(|(v, c)| c.then_some(*v))
        .collect())
}

/// Every (amplitude, seed, variant) in output order.
pub fn specs(amplitudes: &[f64], seeds: Range<u64>, variants: &[Variant]) -> Vec<RunSpec> {
    let mut specs = Vec::new();
    for &amplitude in amplitudes {
        for seed in seeds.clone() {
            for &variant in variants {
                specs.push(RunSpec {
                    amplitude,
                    seed,
                    variant,
                });
            }
        }
    }
    specs
}

/// One walk of the sweep: the scene of `spec`, the default controller with `steps` steps and
/// the variant applied.
pub fn run_one(spec: &RunSpec, steps: usize, stop: &AtomicBool) -> Result<WalkResult, SimError> {
    let terrain = random_plates(spec.seed, spec.amplitude, steps)?;
    let model = load_scene(&default_model_path(), &terrain)?;
    let mut config = ControllerConfig::default();
    config.gait.steps = steps;
    run_walk(&model, spec.variant.apply(config), &mut NoObserver, stop)
}

/// Runs `run` for every spec on `pool`, in parallel; returns the finished runs in the order of
/// `specs`. Once `stop` is set no further run starts; runs that `run` reports as
/// [`Outcome::Interrupted`] are left out. An error or a panic of `run` becomes a row with the
/// message. `progress` advances by one per run that ends (finished or not).
pub fn run_all<F>(
    pool: &rayon::ThreadPool,
    specs: &[RunSpec],
    stop: &AtomicBool,
    progress: &ProgressBar,
    run: F,
) -> Vec<RunRow>
where
    F: Fn(&RunSpec, &AtomicBool) -> Result<WalkResult, SimError> + Sync,
{
    let rows: Vec<Option<RunRow>> = pool.install(|| {
        specs
            .par_iter()
            .map(|spec| {
                if stop.load(Ordering::Relaxed) {
                    return None;
                }
                let result = match catch_unwind(AssertUnwindSafe(|| run(spec, stop))) {
                    Ok(Ok(r)) if r.outcome == Outcome::Interrupted => None,
                    Ok(Ok(r)) => Some(Ok(r)),
                    Ok(Err(e)) => Some(Err(e.to_string())),
                    Err(panic) => Some(Err(panic_message(panic.as_ref()))),
                };
                progress.inc(1);
                if let Some(Err(e)) = &result {
                    progress.suspend(|| {
                        eprintln!(
                            "run amplitude {} seed {} {}: error: {e}",
                            spec.amplitude,
                            spec.seed,
                            spec.variant.name()
                        )
                    });
                }
                result.map(|result| RunRow {
                    spec: *spec,
                    result,
                })
            })
            .collect()
    });
    rows.into_iter().flatten().collect()
}

fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    let text = panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    format!("panicked: {text}")
}

/// A CSV field: quoted (with doubled quotes) when it holds a comma, quote or line break; line
/// breaks become spaces.
fn csv_field(text: &str) -> String {
    let text = text.replace(['\n', '\r'], " ");
    if text.contains([',', '"']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text
    }
}

/// `runs.csv`: [`RUNS_HEADER`] and one line per row. Numbers in Rust's shortest round-trip form.
pub fn runs_csv(rows: &[RunRow]) -> String {
    let mut csv = String::from(RUNS_HEADER);
    csv.push('\n');
    for row in rows {
        let s = &row.spec;
        // Writing to a String cannot fail.
        let _ = write!(csv, "{},{},{},", s.amplitude, s.seed, s.variant.name());
        let _ = match &row.result {
            Ok(r) => {
                let (outcome, fall_time) = match r.outcome {
                    Outcome::Fell { time, .. } => ("fell", time.to_string()),
                    _ => ("walked", String::new()),
                };
                let median = r
                    .tracking
                    .ss_zmp_error_median
                    .map_or(String::new(), |v| v.to_string());
                writeln!(
                    csv,
                    "{outcome},{fall_time},{},{},{},{median},",
                    r.steps_completed, r.time_shift, r.resets
                )
            }
            Err(e) => writeln!(csv, "error,,,,,,{}", csv_field(e)),
        };
    }
    csv
}

/// One line of `success.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct SuccessRate {
    pub amplitude: f64,
    pub variant: Variant,
    /// Finished runs without errors.
    pub runs: usize,
    pub walked: usize,
    /// `walked / runs` and its 95 % Wilson interval; `None` without runs.
    pub rate: Option<(f64, (f64, f64))>,
}

/// The success rate of every (amplitude, variant), in that order.
pub fn success_rates(
    amplitudes: &[f64],
    variants: &[Variant],
    rows: &[RunRow],
) -> Vec<SuccessRate> {
    let mut rates = Vec::new();
    for &amplitude in amplitudes {
        for &variant in variants {
            let results = rows
                .iter()
                .filter(|r| r.spec.amplitude == amplitude && r.spec.variant == variant)
                .filter_map(|r| r.result.as_ref().ok());
            let (runs, walked) = results.fold((0, 0), |(n, w), r| {
                (n + 1, w + usize::from(r.outcome == Outcome::Walked))
            });
            let rate =
                wilson_interval(walked, runs, Z_95).map(|ci| (walked as f64 / runs as f64, ci));
            rates.push(SuccessRate {
                amplitude,
                variant,
                runs,
                walked,
                rate,
            });
        }
    }
    rates
}

/// `success.csv`: [`SUCCESS_HEADER`] and one line per rate.
pub fn success_csv(rates: &[SuccessRate]) -> String {
    let mut csv = String::from(SUCCESS_HEADER);
    csv.push('\n');
    for r in rates {
        let _ = write!(
            csv,
            "{},{},{},{},",
            r.amplitude,
            r.variant.name(),
            r.runs,
            r.walked
        );
        let _ = match r.rate {
            Some((rate, (lo, hi))) => writeln!(csv, "{rate},{lo},{hi}"),
            None => writeln!(csv, ",,"),
        };
    }
    csv
}

/// The figure of `success.png`: rate against amplitude in mm, one line per variant, with the
/// intervals. The variants are drawn side by side, offset by a small fraction of the amplitude
/// range, so that their bars do not hide each other.
pub fn success_figure(rates: &[SuccessRate], variants: &[Variant], subtitle: &str) -> Figure {
    let amplitudes_mm: Vec<f64> = rates.iter().map(|r| 1e3 * r.amplitude).collect();
    let span = amplitudes_mm.iter().copied().fold(0.0, f64::max)
        - amplitudes_mm.iter().copied().fold(f64::INFINITY, f64::min);
    let offset_unit = if span > 0.0 { 0.006 * span } else { 0.02 };
    let series = variants
        .iter()
        .enumerate()
        .map(|(i, &variant)| {
            let offset = (i as f64 - (variants.len() as f64 - 1.0) / 2.0) * offset_unit;
            let of_variant = || {
                rates
                    .iter()
                    .filter(move |r| r.variant == variant)
                    .filter_map(|r| {
                        r.rate
                            .map(|(rate, ci)| (1e3 * r.amplitude + offset, rate, ci))
                    })
            };
            Series::new(
                format!("{} (walked / runs, 95 % Wilson interval)", variant.name()),
                PALETTE[[1, 2, 0][i % 3]],
                of_variant().map(|(x, rate, _)| (x, rate)).collect(),
            )
            .with_mark(Mark::LinePoints)
            .with_intervals(of_variant().map(|(x, _, (lo, hi))| (x, lo, hi)).collect())
        })
        .collect();
    Figure {
        title: format!("Success rate vs plate height amplitude ({subtitle})"),
        x_label: "plate height amplitude a (heights uniform in [-a, a]) [mm]".into(),
        panels: vec![Panel {
            y_label: "success rate (walked / runs) [-]".into(),
            series,
        }],
        size: PLOT_SIZE,
        x_margin: 0.05,
    }
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), SimError> {
    std::fs::write(path, bytes).map_err(|source| SimError::Io {
        path: path.to_owned(),
        source,
    })
}

/// Runs the command.
pub fn run(args: &SweepArgs) -> Result<ExitCode, SimError> {
    let amplitudes = parse_amplitudes(&args.amplitudes)?;
    let seeds = parse_seeds(&args.seeds)?;
    let variants = parse_variants(&args.variants)?;
    if args.steps == 0 {
        return Err(SimError::BadInput("--steps must be at least 1".into()));
    }
    if args.jobs == Some(0) {
        return Err(SimError::BadInput("--jobs must be at least 1".into()));
    }
    let out = &args.out;
    std::fs::create_dir_all(out).map_err(|source| SimError::Io {
        path: out.clone(),
        source,
    })?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs.unwrap_or(0))
        .stack_size(WORKER_STACK)
        .build()
        .map_err(|e| SimError::Failed(format!("cannot start the worker threads: {e}")))?;

    let specs = specs(&amplitudes, seeds.clone(), &variants);
    let progress =
        ProgressBar::with_draw_target(Some(specs.len() as u64), ProgressDrawTarget::stderr());
    if let Ok(style) =
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} elapsed, ETA {eta}")
    {
        progress.set_style(style);
    }
    let stop = install_interrupt_flag();
    let wall = Instant::now();
    let rows = run_all(&pool, &specs, &stop, &progress, |spec, stop| {
        run_one(spec, args.steps, stop)
    });
    progress.finish_and_clear();
    let interrupted = stop.load(Ordering::Relaxed) || rows.len() < specs.len();

    let rates = success_rates(&amplitudes, &variants, &rows);
    let subtitle = format!(
        "seeds {}..{}, {} steps{}",
        seeds.start,
        seeds.end,
        args.steps,
        if interrupted { ", interrupted" } else { "" }
    );
    write(&out.join("runs.csv"), runs_csv(&rows).as_bytes())?;
    write(&out.join("success.csv"), success_csv(&rates).as_bytes())?;
    match plot::render_png(&success_figure(&rates, &variants, &subtitle)) {
        Ok(png) => write(&out.join("success.png"), &png)?,
        Err(e) => eprintln!("success.png not written: {e}"),
    }

    let errors = rows.iter().filter(|r| r.result.is_err()).count();
    for r in &rates {
        let rate = r.rate.map_or("-".to_owned(), |(rate, (lo, hi))| {
            format!("{rate:.3} [{lo:.3}, {hi:.3}]")
        });
        println!(
            "amplitude {} m, {}: {}/{} walked, rate {rate}",
            r.amplitude,
            r.variant.name(),
            r.walked,
            r.runs
        );
    }
    println!(
        "{} of {} runs finished ({errors} errors) in {:.1} s; wrote {}",
        rows.len(),
        specs.len(),
        wall.elapsed().as_secs_f64(),
        out.display()
    );
    Ok(if interrupted {
        eprintln!("interrupted: the files hold the runs that finished");
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::walk::FallReason;

    #[test]
    fn wilson_interval_matches_hand_computed_values() {
        // 90/100: p = 0.9, z^2/n = 0.038415; centre 0.919207 / 1.038415 = 0.885203,
        // half-width 1.959964 sqrt(0.0009 + 0.0000960) / 1.038415 = 0.059568.
        let (lo, hi) = wilson_interval(90, 100, Z_95).unwrap();
        assert!((lo - 0.825_634).abs() < 1e-5, "{lo}");
        assert!((hi - 0.944_771).abs() < 1e-5, "{hi}");
        // 0/10: centre = half-width = 0.192073 / 1.38415 = 0.138766.
        let (lo, hi) = wilson_interval(0, 10, Z_95).unwrap();
        assert_eq!(lo, 0.0);
        assert!((hi - 0.277_533).abs() < 1e-5, "{hi}");
        // Symmetric: 10/10 mirrors 0/10.
        let (lo, hi) = wilson_interval(10, 10, Z_95).unwrap();
        assert!((lo - 0.722_467).abs() < 1e-5, "{lo}");
        assert!((hi - 1.0).abs() < 1e-15, "{hi}");
        // 5/10: centred on 0.5, half-width 1.96 sqrt(0.025 + 0.0096) / 1.38415 = 0.263407.
        let (lo, hi) = wilson_interval(5, 10, Z_95).unwrap();
        assert!((lo + hi - 1.0).abs() < 1e-12);
        assert!((hi - 0.5 - 0.263_407).abs() < 1e-5, "{hi}");
        assert_eq!(wilson_interval(0, 0, Z_95), None);
        assert_eq!(wilson_interval(3, 2, Z_95), None);
    }

    #[test]
    fn parsers_accept_good_input_and_reject_bad_input() {
        assert_eq!(
            parse_amplitudes("0.03, 0,0.01,0").unwrap(),
            [0.0, 0.01, 0.03]
        );
        for bad in ["", "-0.01", "nan", "inf", "0.01,x"] {
            assert!(
                matches!(parse_amplitudes(bad), Err(SimError::BadInput(_))),
                "{bad}"
            );
        }
        assert_eq!(parse_seeds("0..100").unwrap(), 0..100);
        assert_eq!(parse_seeds(" 3 .. 4").unwrap(), 3..4);
        for bad in ["5", "2..2", "5..2", "-1..3", "a..b", "0..=3"] {
            assert!(
                matches!(parse_seeds(bad), Err(SimError::BadInput(_))),
                "{bad}"
            );
        }
        assert_eq!(
            parse_variants("open-loop,tau,tau").unwrap(),
            [Variant::Tau, Variant::OpenLoop]
        );
        assert!(matches!(
            parse_variants("tau,fast"),
            Err(SimError::BadInput(_))
        ));
    }

    fn result(outcome: Outcome) -> WalkResult {
        WalkResult {
            outcome,
            steps_completed: 2,
            sim_time: 3.0,
            time_shift: -0.25,
            resets: 4,
            tau_adjust_failures: 0,
            tracking: crate::tracking::TrackingMetrics {
                ss_zmp_error_median: Some(0.125),
                ..Default::default()
            },
            ik_clamps: 0,
            physics_steps: 3000,
            wall_time_s: 0.1,
        }
    }

    /// A fake walk: seed 1 errors, seed 2 panics, seed 3 falls, the others walk; seed 0 takes
    /// longest so that it finishes last.
    fn fake(spec: &RunSpec, _: &AtomicBool) -> Result<WalkResult, SimError> {
        match spec.seed {
            0 => {
                std::thread::sleep(std::time::Duration::from_millis(50));
                Ok(result(Outcome::Walked))
            }
            1 => Err(SimError::Failed("boom, \"diverged\"".into())),
            2 => panic!("fake panic"),
            3 => Ok(result(Outcome::Fell {
                time: 1.5,
                reason: FallReason::BodyTilted,
            })),
            _ => Ok(result(Outcome::Walked)),
        }
    }

    #[test]
    fn run_all_keeps_the_order_records_errors_and_tabulates() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let specs = specs(&[0.0], 0..5, &[Variant::Tau]);
        let stop = AtomicBool::new(false);
        let rows = run_all(&pool, &specs, &stop, &ProgressBar::hidden(), fake);
        assert_eq!(rows.len(), 5);
        assert!(rows.iter().zip(0..).all(|(r, s)| r.spec.seed == s));
        let csv = runs_csv(&rows);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], RUNS_HEADER);
        assert_eq!(lines[1], "0,0,tau,walked,,2,-0.25,4,0.125,");
        assert_eq!(lines[2], "0,1,tau,error,,,,,,\"boom, \"\"diverged\"\"\"");
        assert_eq!(lines[3], "0,2,tau,error,,,,,,panicked: fake panic");
        assert_eq!(lines[4], "0,3,tau,fell,1.5,2,-0.25,4,0.125,");

        // 3 runs without error, 2 walked.
        let rates = success_rates(&[0.0], &[Variant::Tau], &rows);
        assert_eq!((rates[0].runs, rates[0].walked), (3, 2));
        let (lo, hi) = wilson_interval(2, 3, Z_95).unwrap();
        assert_eq!(
            success_csv(&rates),
            format!("{SUCCESS_HEADER}\n0,tau,3,2,{},{lo},{hi}\n", 2.0 / 3.0)
        );
        let png = plot::render_png(&success_figure(&rates, &[Variant::Tau], "test")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }

    #[test]
    fn a_set_stop_flag_starts_nothing() {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let specs = specs(&[0.0, 0.01], 0..3, &VARIANTS);
        let stop = AtomicBool::new(true);
        let rows = run_all(&pool, &specs, &stop, &ProgressBar::hidden(), fake);
        assert!(rows.is_empty());
        let rates = success_rates(&[0.0, 0.01], &VARIANTS, &rows);
        assert_eq!(rates.len(), 6);
        assert!(rates.iter().all(|r| r.runs == 0 && r.rate.is_none()));
        assert!(success_csv(&rates)
            .lines()
            .skip(1)
            .all(|l| l.ends_with(",0,0,,,")));
    }
}
