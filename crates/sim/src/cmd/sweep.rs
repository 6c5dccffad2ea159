//! `sim sweep`: many closed-loop walks in parallel, one per (amplitude, configuration, seed,
//! variant), and the success rate of each variant and configuration against the plate height
//! amplitude (SPEC section 5); `sim sweep merge` joins the shards of a sweep run on a cluster.
//!
//! Every run is the walk of `sim --terrain random --amplitude A --seed S` with the variant's
//! preset over the configuration (`--config FILE`, then the `--set` values of this run): random
//! plates of the step length whose heights are uniform in `[-A, A]`. Amplitude 0 is the same
//! kind of scene with every plate at height 0 (not the flat-ground scene), so the only thing that
//! changes along the amplitude axis is the plate heights.
//!
//! `--set section.key=V1,V2,...` sweeps a key over values (commas inside `[...]` belong to one
//! value); several `--set` make a grid, in the order given. Every value is checked before any
//! run starts, and two values that give the same configuration are refused.
//!
//! The run list ([`Plan`]) is ordered by amplitude (ascending), configuration (grid order), seed
//! (ascending) and variant (tau, no-tau, open-loop); it holds at most [`MAX_RUNS`] runs. Each
//! run has a stable id ([`RunId`]): a hash of its terrain, seed, amplitude, variant and
//! configuration. `--shard K/N` runs only the runs whose index is K modulo N (`--shard auto`
//! takes K and N from Slurm or Kubernetes, see [`shard`]); the shards of one sweep are joined by
//! `sim sweep merge` ([`merge`]) into the same bytes a single-machine sweep writes.
//!
//! The runs go to a local rayon thread pool of `--jobs` threads (all cores by default, at most
//! [`MAX_JOBS`]). Every run is deterministic, so the files do not depend on `--jobs`, on the
//! machine or on the sharding. `DIR` receives (see [`files`]):
//! - `sweep.json`: the definition of the sweep ([`Definition`]), written before any run;
//! - `runs.partial.csv` while the sweep runs: every run as it finishes, synced to disk;
//! - `runs.csv` (header [`runs_header`]): one row per finished run, in run-list order.
//!   `outcome` is `walked`, `fell` or `error`; `fall_time` (simulation time [s]) is empty unless
//!   the robot fell; the single-support tracking numbers of SPEC section 7 (`ss_zmp_error_median`,
//!   `ss_zmp_error_p95`, `sole_edge_fraction`, empty without single support) and
//!   `com_drift_last`, and `landing_error_max`, how far a foot stood from its planned foothold
//!   at worst ([`crate::run::tracking::TrackingMetrics`]); for `error` the numbers are
//!   empty and `error` holds the message (a run that fails does not stop the sweep);
//! - `nodes.csv`: per run, the host, CPU model and MuJoCo version it ran with and its wall time;
//! - without `--shard`, `success.csv` ([`success_header`]): per amplitude, configuration and
//!   variant, `runs` (finished runs without errors), `walked`, `rate = walked / runs` and its
//!   95 % Wilson score interval ([`wilson_interval`]), the last three empty when `runs` is 0,
//!   and `ss_zmp_error_median`, the median of the walks that walked of their own median (empty
//!   without one); and `success.png`: the rates against the amplitude, one line per variant and
//!   configuration, with the intervals.
//!
//! `--resume` keeps the runs already in `DIR` (which must hold the same sweep) and runs the
//! others; errored runs are kept too (a run is deterministic, so it would fail again). Without
//! `--resume`, the files of an earlier sweep in `DIR` are removed first.
//!
//! Before any run, the flags, the configuration and the model are checked (one walk is
//! prepared) and `DIR` is checked writable; bad input is exit status 2. A signal (SIGINT,
//! SIGTERM, SIGHUP) stops starting runs and stops the running ones, which are left out; the
//! files are written with the runs that finished, `runs.csv` and `success.csv` starting with a
//! `# partial: ...` line, and the exit status is 128 + the signal number. A sweep in which any
//! run errored exits with [`EXIT_ERRORED`] and says how many.

pub mod definition;
pub mod files;
pub mod merge;
pub mod shard;

use std::collections::HashMap;
use std::fmt::Write as _;
use std::ops::Range;
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::path::Path;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Mutex;
use std::time::Instant;

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;

use crate::cmd::cli::{ConfigFlags, SweepArgs, SweepCommand};
use crate::cmd::signals;
use crate::config::{file, Variant, WalkConfig};
use crate::plot::{self, Figure, Mark, Panel, Series, PALETTE};
use crate::run::outcome::Outcome;
use crate::run::tracking::quantiles;
use crate::run::walk::{prepare, run as run_walk, NoObserver, TerrainSpec, WalkResult, WalkSpec};
use crate::world::scene::RobotModel;
use crate::world::terrain::MAX_AMPLITUDE;
use crate::SimError;

pub use definition::{Definition, Plan, RunId, RunSpec, Shard, MAX_RUNS};
pub use files::{csv_field, runs_header, NodeInfo, Row, RowOutcome};
use files::{Expected, Journal};

/// Columns of `runs.csv` after `run_id`, the amplitude and the swept keys.
pub const RUNS_COLUMNS: &str = "seed,variant,outcome,fall_time,steps_completed,time_shift,\
                                resets,ss_zmp_error_median,ss_zmp_error_p95,\
                                sole_edge_fraction,com_drift_last,landing_error_max,error";

/// Columns of `success.csv` after the amplitude and the swept keys.
pub const SUCCESS_COLUMNS: &str = "variant,runs,walked,rate,ci_low,ci_high,ss_zmp_error_median";

/// The standard normal quantile of 97.5 %: the `z` of a two-sided 95 % interval.
pub const Z_95: f64 = 1.959_963_984_540_054;

/// Size of `success.png` in pixels.
pub const PLOT_SIZE: (u32, u32) = (1100, 700);

/// Largest `--jobs`.
pub const MAX_JOBS: usize = 256;

/// Exit status of a sweep (or merge) in which at least one run errored: the status of a run
/// that could not complete.
pub const EXIT_ERRORED: u8 = 3;

/// Stack size of the worker threads: a walk keeps its controller on the stack.
const WORKER_STACK: usize = 8 << 20;

/// The variants in output order.
const VARIANTS: [Variant; 3] = Variant::ALL;

/// The configurations of a sweep: the base configuration with every combination of the swept
/// values, in grid order (the last `--set` varies fastest).
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// The swept keys, in `--set` order.
    pub keys: Vec<String>,
    /// Per configuration: the values of the keys (as given) and the configuration.
    pub configs: Vec<(Vec<String>, WalkConfig)>,
    /// Per configuration: its [`file::short_hash`], part of the run ids.
    pub hashes: Vec<String>,
}

/// Largest number of configurations of a grid.
pub const MAX_CONFIGS: usize = 10_000;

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

impl Grid {
    /// The grid of `base` and the `--set key=V1,V2,...` flags; every configuration is
    /// validated, and no two may be equal, so a bad value fails before any run.
    pub fn new(base: &WalkConfig, sets: &[String]) -> Result<Grid, SimError> {
        let mut keys = Vec::new();
        let mut configs = vec![(Vec::new(), base.clone())];
        for set in sets {
            let (key, values) = file::split_override(set)?;
            if keys.contains(&key) {
                return Err(SimError::Override {
                    key: set.clone(),
                    reason: "this key is already swept by an earlier --set".into(),
                });
            }
            let values = split_values(&values);
            if values.len().saturating_mul(configs.len()) > MAX_CONFIGS {
                return Err(SimError::Override {
                    key: set.clone(),
                    reason: format!("the grid would exceed {MAX_CONFIGS} configurations"),
                });
            }
            let mut next = Vec::new();
            for (given, config) in &configs {
                for value in &values {
                    let changed = file::apply_override(config, &key, value)?;
                    changed.validate().map_err(|e| SimError::Override {
                        key: format!("{key}={value}"),
                        reason: format!("{}: {}", e.key, e.reason),
                    })?;
                    let mut given = given.clone();
                    given.push(value.clone());
                    next.push((given, changed));
                }
            }
            keys.push(key);
            configs = next;
        }
        let hashes = configs
            .iter()
            .map(|(_, c)| file::short_hash(c))
            .collect::<Result<Vec<_>, _>>()?;
        let grid = Grid {
            keys,
            configs,
            hashes,
        };
        let mut first: HashMap<&str, usize> = HashMap::new();
        for (j, hash) in grid.hashes.iter().enumerate() {
            if let Some(&i) = first.get(hash.as_str()) {
                return Err(SimError::Override {
                    key: grid.label(j),
                    reason: format!("gives the same configuration as {}", grid.label(i)),
                });
            }
            first.insert(hash, j);
        }
        Ok(grid)
    }

    /// `key=value` of configuration `i`, for labels (empty without swept keys).
    pub fn label(&self, i: usize) -> String {
        self.keys
            .iter()
            .zip(&self.configs[i].0)
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(" ")
    }

    /// The values of configuration `i` as CSV fields, each followed by a comma.
    fn fields(&self, i: usize) -> String {
        self.configs[i]
            .0
            .iter()
            .map(|v| format!("{},", csv_field(v)))
            .collect()
    }

    /// The id of `spec`, a run over this grid.
    pub fn run_id(&self, spec: &RunSpec) -> RunId {
        RunId::of(spec, &self.hashes[spec.config])
    }

    /// The ids of the runs `indices` of `plan`, mapped to their index.
    pub fn ids(&self, plan: &Plan, indices: &[usize]) -> HashMap<RunId, usize> {
        indices
            .iter()
            .map(|&i| (self.run_id(&plan.spec(i)), i))
            .collect()
    }
}

/// Header row of `success.csv`.
pub fn success_header(grid: &Grid) -> String {
    let mut h = String::from("amplitude,");
    for k in &grid.keys {
        h.push_str(&csv_field(k));
        h.push(',');
    }
    h.push_str(SUCCESS_COLUMNS);
    h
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

/// Parses `--amplitudes`: comma-separated metres in `[0, MAX_AMPLITUDE]`. The result is
/// sorted ascending without duplicates.
pub fn parse_amplitudes(text: &str) -> Result<Vec<f64>, SimError> {
    let mut amplitudes = text
        .split(',')
        .map(|item| {
            let item = item.trim();
            match item.parse::<f64>() {
                // `+ 0.0` turns -0 into 0, so that it prints as 0.
                Ok(a) if (0.0..=MAX_AMPLITUDE).contains(&a) => Ok(a + 0.0),
                _ => Err(SimError::flag(
                    "--amplitudes",
                    format!("{item:?} is not a number of metres in [0, {MAX_AMPLITUDE}]"),
                )),
            }
        })
        .collect::<Result<Vec<f64>, SimError>>()?;
    amplitudes.sort_by(f64::total_cmp);
    amplitudes.dedup();
    Ok(amplitudes)
}

/// Parses `--seeds`: a non-empty half-open range `A..B` of unsigned integers.
pub fn parse_seeds(text: &str) -> Result<Range<u64>, SimError> {
    let bad = |why: &str| SimError::flag("--seeds", format!("{text:?} {why}"));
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
                SimError::flag(
                    "--variants",
                    format!("unknown variant {item:?} (expected tau, no-tau or open-loop)"),
                )
            })?;
        chosen[i] = true;
    }
    Ok(VARIANTS
        .iter()
        .zip(chosen)
        .filter_map(|(v, c)| c.then_some(*v))
        .collect())
}

/// The walk of `spec`: its plates and its configuration of `grid` (the variant is applied by
/// the walk).
pub fn walk_spec(spec: &RunSpec, grid: &Grid, model: &RobotModel) -> WalkSpec {
    WalkSpec {
        terrain: TerrainSpec::Random {
            seed: spec.seed,
            amplitude: spec.amplitude,
        },
        config: grid.configs[spec.config].1.clone(),
        variant: spec.variant,
        model: model.clone(),
    }
}

/// One walk of the sweep ([`walk_spec`]).
pub fn run_one(
    spec: &RunSpec,
    grid: &Grid,
    model: &RobotModel,
    stop: &AtomicBool,
) -> Result<WalkResult, SimError> {
    run_walk(&walk_spec(spec, grid, model), &mut NoObserver, stop)
}

/// Runs `run` for every spec on `pool`, in parallel, and hands each finished run to `finish`
/// as it finishes (with its position in `specs`, its result and its wall time [s]); returns
/// what `finish` made, in the order of `specs`. Once `stop` is set no further run starts; runs
/// that `run` reports as [`Outcome::Interrupted`] are left out. An error or a panic of `run`
/// becomes an `Err` with the message. `progress` advances by one per run that ends.
pub fn run_all<T, F, G>(
    pool: &rayon::ThreadPool,
    specs: &[RunSpec],
    stop: &AtomicBool,
    progress: &ProgressBar,
    run: F,
    finish: G,
) -> Vec<T>
where
    T: Send,
    F: Fn(&RunSpec, &AtomicBool) -> Result<WalkResult, SimError> + Sync,
    G: Fn(usize, Result<WalkResult, String>, f64) -> T + Sync,
{
    let done: Vec<Option<T>> = pool.install(|| {
        specs
            .par_iter()
            .enumerate()
            .map(|(position, spec)| {
                if stop.load(Ordering::Relaxed) {
                    return None;
                }
                let wall = Instant::now();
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
                result.map(|r| finish(position, r, wall.elapsed().as_secs_f64()))
            })
            .collect()
    });
    done.into_iter().flatten().collect()
}

fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    let text = panic
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into());
    format!("panicked: {text}")
}

/// One line of `success.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct SuccessRate {
    pub amplitude: f64,
    /// Index of the configuration in the grid.
    pub config: usize,
    pub variant: Variant,
    /// Finished runs without errors.
    pub runs: usize,
    pub walked: usize,
    /// `walked / runs` and its 95 % Wilson interval; `None` without runs.
    pub rate: Option<(f64, (f64, f64))>,
    /// Median over the walks that walked of their single-support ZMP error median [m]
    /// (SPEC section 7); `None` without such walks.
    pub ss_zmp_error_median: Option<f64>,
}

/// The success rate of every (amplitude, configuration, variant) of `plan`, in that order,
/// over the finished `rows`.
pub fn success_rates(plan: &Plan, rows: &[Row]) -> Vec<SuccessRate> {
    let mut counts = vec![(0usize, 0usize, Vec::new()); plan.cells()];
    for row in rows {
        let (runs, walked, medians) = &mut counts[plan.cell(row.index)];
        match row.outcome {
            RowOutcome::Walked => {
                *runs += 1;
                *walked += 1;
                medians.extend(row.ss_zmp_error_median);
            }
            RowOutcome::Fell => *runs += 1,
            RowOutcome::Error => {}
        }
    }
    let nv = plan.variants.len();
    counts
        .into_iter()
        .enumerate()
        .map(|(cell, (runs, walked, mut medians))| SuccessRate {
            amplitude: plan.amplitudes[cell / (nv * plan.configs)],
            config: (cell / nv) % plan.configs,
            variant: plan.variants[cell % nv],
            runs,
            walked,
            rate: wilson_interval(walked, runs, Z_95).map(|ci| (walked as f64 / runs as f64, ci)),
            ss_zmp_error_median: quantiles(&mut medians).0,
        })
        .collect()
}

/// `success.csv`: the comment line `note` when given, [`success_header`] and one line per rate.
pub fn success_csv(grid: &Grid, rates: &[SuccessRate], note: Option<&str>) -> String {
    let mut csv = String::new();
    if let Some(note) = note {
        csv.push_str(note);
        csv.push('\n');
    }
    csv.push_str(&success_header(grid));
    csv.push('\n');
    for r in rates {
        let _ = write!(
            csv,
            "{},{}{},{},{},",
            r.amplitude,
            grid.fields(r.config),
            r.variant.name(),
            r.runs,
            r.walked
        );
        let _ = match r.rate {
            Some((rate, (lo, hi))) => write!(csv, "{rate},{lo},{hi},"),
            None => write!(csv, ",,,"),
        };
        let _ = match r.ss_zmp_error_median {
            Some(m) => writeln!(csv, "{m}"),
            None => writeln!(csv),
        };
    }
    csv
}

/// The figure of `success.png`: rate against amplitude in mm, one line per variant and
/// configuration, with the intervals. The lines are drawn side by side, offset by a small
/// fraction of the amplitude range, so that their bars do not hide each other.
pub fn success_figure(
    grid: &Grid,
    rates: &[SuccessRate],
    variants: &[Variant],
    subtitle: &str,
) -> Figure {
    let amplitudes_mm: Vec<f64> = rates.iter().map(|r| 1e3 * r.amplitude).collect();
    let span = amplitudes_mm.iter().copied().fold(0.0, f64::max)
        - amplitudes_mm.iter().copied().fold(f64::INFINITY, f64::min);
    let offset_unit = if span > 0.0 { 0.006 * span } else { 0.02 };
    let lines: Vec<(usize, Variant)> = (0..grid.configs.len())
        .flat_map(|c| variants.iter().map(move |&v| (c, v)))
        .collect();
    let series = lines
        .iter()
        .enumerate()
        .map(|(i, &(config, variant))| {
            let offset = (i as f64 - (lines.len() as f64 - 1.0) / 2.0) * offset_unit;
            let of_line = || {
                rates
                    .iter()
                    .filter(move |r| r.variant == variant && r.config == config)
                    .filter_map(|r| {
                        r.rate
                            .map(|(rate, ci)| (1e3 * r.amplitude + offset, rate, ci))
                    })
            };
            let label = grid.label(config);
            let name = if label.is_empty() {
                format!("{} (walked / runs, 95 % Wilson interval)", variant.name())
            } else {
                format!("{} {label}", variant.name())
            };
            let colour = [1, 2, 0][VARIANTS.iter().position(|v| *v == variant).unwrap_or(0) % 3];
            Series::new(
                name,
                PALETTE[(colour + 3 * config) % PALETTE.len()],
                of_line().map(|(x, rate, _)| (x, rate)).collect(),
            )
            .with_mark(Mark::LinePoints)
            .with_intervals(of_line().map(|(x, _, (lo, hi))| (x, lo, hi)).collect())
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

/// The finished runs of a sweep (or of a shard) and how to write them.
pub struct Results<'a> {
    pub grid: &'a Grid,
    pub plan: &'a Plan,
    pub definition: &'a Definition,
    /// Finished runs, in run-list order.
    pub rows: &'a [Row],
    /// The number of runs the files should hold (the shard's or the whole plan's).
    pub expected: usize,
    /// Why runs are missing, for the `# partial` line (`None` when none are).
    pub partial: Option<String>,
}

impl Results<'_> {
    /// The `# partial: ...` comment line, if runs are missing.
    fn note(&self) -> Option<String> {
        self.partial.as_ref().map(|why| {
            format!(
                "# partial: {} of {} runs ({why})",
                self.rows.len(),
                self.expected
            )
        })
    }

    /// The success rates (whole sweeps only, see [`Results::write`]).
    pub fn rates(&self) -> Vec<SuccessRate> {
        success_rates(self.plan, self.rows)
    }

    /// Writes `sweep.json`, `runs.csv`, `nodes.csv` and, unless the files are one shard's,
    /// `success.csv` and `success.png` (not when there is no rate to draw), each atomically;
    /// returns the rates written.
    pub fn write(&self, out: &Path) -> Result<Vec<SuccessRate>, SimError> {
        let note = self.note();
        files::write_atomic(
            &out.join(files::SWEEP_JSON),
            self.definition.to_json()?.as_bytes(),
        )?;
        files::write_atomic(
            &out.join(files::RUNS_CSV),
            files::runs_csv(self.grid, self.rows, note.as_deref()).as_bytes(),
        )?;
        files::write_atomic(
            &out.join(files::NODES_CSV),
            files::nodes_csv(self.rows).as_bytes(),
        )?;
        if self.definition.shard.is_some() {
            return Ok(Vec::new());
        }
        let rates = self.rates();
        let subtitle = format!(
            "seeds {}, {} steps{}",
            self.definition.seeds,
            self.definition.steps,
            if note.is_some() { ", partial" } else { "" }
        );
        let png = plot::render_png(&success_figure(
            self.grid,
            &rates,
            &self.plan.variants,
            &subtitle,
        ));
        files::write_atomic(
            &out.join(files::SUCCESS_CSV),
            success_csv(self.grid, &rates, note.as_deref()).as_bytes(),
        )?;
        match png {
            Ok(png) => files::write_atomic(&out.join(files::SUCCESS_PNG), &png)?,
            // No rate at all (every run errored or none finished): there is nothing to draw.
            Err(e) => eprintln!("{} not written: {e}", files::SUCCESS_PNG),
        }
        Ok(rates)
    }

    /// Prints one line per rate on stdout.
    pub fn print_rates(&self, rates: &[SuccessRate]) {
        for r in rates {
            let rate = r.rate.map_or("-".to_owned(), |(rate, (lo, hi))| {
                format!("{rate:.3} [{lo:.3}, {hi:.3}]")
            });
            let label = self.grid.label(r.config);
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
    }

    /// The number of errored runs.
    pub fn errors(&self) -> usize {
        self.rows
            .iter()
            .filter(|r| r.outcome == RowOutcome::Error)
            .count()
    }

    /// [`EXIT_ERRORED`] with a message on stderr if any run errored, else success.
    pub fn exit_status(&self) -> ExitCode {
        match self.errors() {
            0 => ExitCode::SUCCESS,
            n => {
                eprintln!(
                    "error: {n} of {} runs errored (outcome error in runs.csv)",
                    self.rows.len()
                );
                ExitCode::from(EXIT_ERRORED)
            }
        }
    }
}

/// The name of signal `status - 128`, for the partial note.
fn signal_name(status: u8) -> String {
    match status.saturating_sub(128) {
        1 => "SIGHUP".into(),
        2 => "SIGINT".into(),
        15 => "SIGTERM".into(),
        n => format!("signal {n}"),
    }
}

/// The runs already in `out` for `--resume`: none when `out` holds no sweep yet; an error when
/// it holds another sweep (by `sweep.json`) or runs of another MuJoCo version.
fn resume_rows(
    out: &Path,
    definition: &Definition,
    expected: &Expected,
    node: &NodeInfo,
) -> Result<Vec<Row>, SimError> {
    let Some(text) = files::read_definition_text(out)? else {
        if [files::RUNS_CSV, files::JOURNAL]
            .iter()
            .any(|f| out.join(f).exists())
        {
            return Err(SimError::flag(
                "--resume",
                format!(
                    "{} holds runs but no {}, so they cannot be matched to this sweep",
                    out.display(),
                    files::SWEEP_JSON
                ),
            ));
        }
        return Ok(Vec::new());
    };
    let previous: Definition = serde_json::from_str(&text).map_err(|e| SimError::InputFile {
        path: out.join(files::SWEEP_JSON),
        location: "file".into(),
        reason: e.to_string(),
    })?;
    let differences = previous.differences(definition);
    if !differences.is_empty() {
        return Err(SimError::flag(
            "--resume",
            format!(
                "{} holds another sweep (its {} differ; see {})",
                out.display(),
                differences.join(", "),
                files::SWEEP_JSON
            ),
        ));
    }
    let rows = files::read_rows(out, expected)?;
    if let Some(r) = rows.iter().find(|r| r.mujoco != node.mujoco) {
        return Err(SimError::flag(
            "--resume",
            format!(
                "run {} in {} was computed with MuJoCo {}, this is MuJoCo {}",
                r.id,
                out.display(),
                r.mujoco,
                node.mujoco
            ),
        ));
    }
    Ok(rows)
}

/// `value` of a flag that clap requires (absent only with a subcommand).
fn required<'a>(value: Option<&'a str>, flag: &str) -> Result<&'a str, SimError> {
    value.ok_or_else(|| SimError::flag(flag, "is required"))
}

/// Runs the command (`sim sweep merge` included).
pub fn run(args: &SweepArgs) -> Result<ExitCode, SimError> {
    if let Some(SweepCommand::Merge(merge_args)) = &args.command {
        return merge::run(merge_args);
    }
    let signals = signals::install();
    let amplitudes = parse_amplitudes(required(args.amplitudes.as_deref(), "--amplitudes")?)?;
    let seeds = parse_seeds(required(args.seeds.as_deref(), "--seeds")?)?;
    let variants = parse_variants(&args.variants)?;
    let out = args
        .out
        .as_deref()
        .ok_or_else(|| SimError::flag("--out", "is required"))?;
    if let Some(j) = args.jobs.filter(|&j| j == 0 || j > MAX_JOBS) {
        return Err(SimError::flag(
            "--jobs",
            format!("{j} is not in 1..={MAX_JOBS}"),
        ));
    }
    let shard = shard::parse(args.shard.as_deref(), args.shard_count, |name| {
        std::env::var_os(name).map(|v| v.to_string_lossy().into_owned())
    })?;
    let flags = ConfigFlags {
        config: args.config.clone(),
        set: Vec::new(),
        model: args.model.clone(),
    };
    let base = flags.load(args.steps)?;
    let grid = Grid::new(&base, &args.set)?;
    let plan = Plan::new(amplitudes, grid.configs.len(), seeds, variants)?;
    let model = flags.model();
    let definition = Definition::new(
        &plan,
        &grid,
        definition::model_id(model == RobotModel::Embedded, &model.xml()?),
        (file::to_toml(&base)?, base.plan.steps),
        shard,
    );
    let work = plan.indices(shard);
    let ids = grid.ids(&plan, &work);

    files::check_writable(out)?;
    // The model and the terrain of the first run are built once, so that bad input fails now.
    if let Some(&first) = work.first() {
        prepare(&walk_spec(&plan.spec(first), &grid, &model))?;
    }
    let node = NodeInfo::current();
    let expected = Expected {
        grid: &grid,
        plan: &plan,
        ids: &ids,
    };
    let previous = if args.resume {
        resume_rows(out, &definition, &expected, &node)?
    } else {
        files::remove_outputs(out)?;
        Vec::new()
    };
    files::write_atomic(
        &out.join(files::SWEEP_JSON),
        definition.to_json()?.as_bytes(),
    )?;
    let journal = Journal::start(out, &files::journal_header(&grid), &previous)?;

    let mut done = vec![false; plan.len()];
    for row in &previous {
        done[row.index] = true;
    }
    let todo: Vec<usize> = work.iter().copied().filter(|&i| !done[i]).collect();
    let todo_specs: Vec<RunSpec> = todo.iter().map(|&i| plan.spec(i)).collect();
    if !previous.is_empty() {
        println!(
            "resuming: {} of {} runs already in {}, {} to run",
            previous.len(),
            work.len(),
            out.display(),
            todo.len()
        );
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.jobs.unwrap_or(0))
        .stack_size(WORKER_STACK)
        .build()
        .map_err(|e| SimError::Threads(e.to_string()))?;
    let progress =
        ProgressBar::with_draw_target(Some(todo.len() as u64), ProgressDrawTarget::stderr());
    if let Ok(style) =
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs, {elapsed} elapsed, ETA {eta}")
    {
        progress.set_style(style);
    }
    let stop = signals.stop_flag();
    let journal_error: Mutex<Option<SimError>> = Mutex::new(None);
    let wall = Instant::now();
    let new_rows = run_all(
        &pool,
        &todo_specs,
        stop,
        &progress,
        |spec, stop| run_one(spec, &grid, &model, stop),
        |position, result, seconds| {
            let spec = &todo_specs[position];
            let row = Row::new(
                &grid,
                (todo[position], grid.run_id(spec), spec),
                &result,
                &node,
                seconds,
            );
            if let Err(e) = journal.append(&row) {
                // Without the journal an interruption would lose runs: stop the sweep.
                stop.store(true, Ordering::SeqCst);
                let mut first = journal_error.lock().unwrap_or_else(|p| p.into_inner());
                first.get_or_insert(e);
            }
            row
        },
    );
    progress.finish_and_clear();
    if let Some(e) = journal_error
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
    {
        return Err(e);
    }
    let ran = new_rows.len();
    let mut rows = previous;
    rows.extend(new_rows);
    rows.sort_by_key(|r| r.index);
    let signal = signals.exit_status();
    let results = Results {
        grid: &grid,
        plan: &plan,
        definition: &definition,
        rows: &rows,
        expected: work.len(),
        partial: (rows.len() < work.len()).then(|| {
            format!(
                "interrupted by {}",
                signal.map_or("a stop".into(), signal_name)
            )
        }),
    };
    let rates = results.write(out)?;
    journal.remove()?;

    results.print_rates(&rates);
    let of_what = match shard {
        Some(s) => format!(" of shard {}/{}", s.index, s.count),
        None => String::new(),
    };
    println!(
        "{} of {} runs{of_what} finished, {} errored; {ran} ran now, in {:.1} s; wrote {}",
        rows.len(),
        work.len(),
        results.errors(),
        wall.elapsed().as_secs_f64(),
        out.display()
    );
    let status = results.exit_status();
    Ok(match signal {
        Some(code) => {
            eprintln!(
                "interrupted by {}: the files hold the {} runs that finished",
                signal_name(code),
                rows.len()
            );
            ExitCode::from(code)
        }
        None => status,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::run::outcome::FallReason;

    fn plain() -> Grid {
        Grid::new(&WalkConfig::default(), &[]).unwrap()
    }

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
        assert_eq!(parse_amplitudes("-0").unwrap()[0].to_string(), "0");
        for bad in ["", "-0.01", "nan", "inf", "0.01,x"] {
            assert!(
                matches!(parse_amplitudes(bad), Err(SimError::Flag { .. })),
                "{bad}"
            );
        }
        assert_eq!(parse_seeds("0..100").unwrap(), 0..100);
        assert_eq!(parse_seeds(" 3 .. 4").unwrap(), 3..4);
        for bad in ["5", "2..2", "5..2", "-1..3", "a..b", "0..=3"] {
            assert!(
                matches!(parse_seeds(bad), Err(SimError::Flag { .. })),
                "{bad}"
            );
        }
        assert_eq!(
            parse_variants("open-loop,tau,tau").unwrap(),
            [Variant::Tau, Variant::OpenLoop]
        );
        assert!(matches!(
            parse_variants("tau,fast"),
            Err(SimError::Flag { .. })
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
            tracking: crate::run::tracking::TrackingMetrics {
                ss_zmp_error_median: Some(0.125),
                ss_zmp_error_p95: Some(0.5),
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
            1 => Err(SimError::Encode {
                what: "boom",
                reason: "\"diverged\"".into(),
            }),
            2 => panic!("fake panic"),
            3 => Ok(result(Outcome::Fell {
                time: 1.5,
                reason: FallReason::BodyTilted,
            })),
            _ => Ok(result(Outcome::Walked)),
        }
    }

    fn node() -> NodeInfo {
        NodeInfo {
            host: "h".into(),
            cpu_model: "cpu, fast".into(),
            mujoco: "222".into(),
        }
    }

    /// Runs `plan` with [`fake`], recording the order in which runs finish.
    fn fake_rows(plan: &Plan, grid: &Grid, stop: &AtomicBool) -> (Vec<Row>, Vec<usize>) {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(3)
            .build()
            .unwrap();
        let specs: Vec<RunSpec> = (0..plan.len()).map(|i| plan.spec(i)).collect();
        let finished = Mutex::new(Vec::new());
        let rows = run_all(
            &pool,
            &specs,
            stop,
            &ProgressBar::hidden(),
            fake,
            |i, r, s| {
                finished.lock().unwrap().push(i);
                Row::new(grid, (i, grid.run_id(&specs[i]), &specs[i]), &r, &node(), s)
            },
        );
        (rows, finished.into_inner().unwrap())
    }

    #[test]
    fn run_all_keeps_the_order_records_errors_and_tabulates() {
        let plan = Plan::new(vec![0.0], 1, 0..5, vec![Variant::Tau]).unwrap();
        let grid = plain();
        let (rows, finished) = fake_rows(&plan, &grid, &AtomicBool::new(false));
        assert_eq!(rows.len(), 5);
        // `finish` saw every run once, in completion order; the rows are in list order.
        let mut finished = finished;
        finished.sort_unstable();
        assert_eq!(finished, [0, 1, 2, 3, 4]);
        assert!(rows.iter().zip(0..).all(|(r, i)| r.index == i));
        let csv = files::runs_csv(&grid, &rows, None);
        let lines: Vec<&str> = csv.lines().collect();
        assert_eq!(lines[0], runs_header(&grid));
        assert_eq!(lines[0], format!("run_id,amplitude,{RUNS_COLUMNS}"));
        let id = |seed| grid.run_id(&plan.spec(seed));
        assert_eq!(
            lines[1],
            format!("{},0,0,tau,walked,,2,-0.25,4,0.125,0.5,,,,", id(0))
        );
        assert_eq!(
            lines[2],
            format!(
                "{},0,1,tau,error,,,,,,,,,,\"encoding boom: \"\"diverged\"\"\"",
                id(1)
            )
        );
        assert_eq!(
            lines[3],
            format!("{},0,2,tau,error,,,,,,,,,,panicked: fake panic", id(2))
        );
        assert_eq!(
            lines[4],
            format!("{},0,3,tau,fell,1.5,2,-0.25,4,0.125,0.5,,,,", id(3))
        );
        assert!(
            rows[0].node.starts_with("h,\"cpu, fast\",222,"),
            "{}",
            rows[0].node
        );

        // 3 runs without error, 2 walked.
        let rates = success_rates(&plan, &rows);
        assert_eq!((rates[0].runs, rates[0].walked), (3, 2));
        let (lo, hi) = wilson_interval(2, 3, Z_95).unwrap();
        assert_eq!(
            success_csv(&grid, &rates, Some("# partial: x")),
            format!(
                "# partial: x\namplitude,{SUCCESS_COLUMNS}\n0,tau,3,2,{},{lo},{hi},0.125\n",
                2.0 / 3.0
            )
        );
        let png =
            plot::render_png(&success_figure(&grid, &rates, &[Variant::Tau], "test")).unwrap();
        assert_eq!(&png[1..4], b"PNG");
    }

    #[test]
    fn rows_read_back_from_the_journal_and_the_final_files_are_the_same() {
        let plan = Plan::new(vec![0.0, 0.01], 1, 0..5, vec![Variant::Tau]).unwrap();
        let grid = plain();
        let (rows, _) = fake_rows(&plan, &grid, &AtomicBool::new(false));
        let ids = grid.ids(&plan, &plan.indices(None));
        let expected = Expected {
            grid: &grid,
            plan: &plan,
            ids: &ids,
        };
        let dir = tempfile::tempdir().unwrap();
        // A journal in completion order, the last line cut short by a kill.
        let journal = Journal::start(dir.path(), &files::journal_header(&grid), &[]).unwrap();
        for row in rows.iter().rev() {
            journal.append(row).unwrap();
        }
        drop(journal);
        let path = dir.path().join(files::JOURNAL);
        let mut text = std::fs::read_to_string(&path).unwrap();
        text.push_str("0123456789abcdef,0.01,9,tau,wal");
        std::fs::write(&path, &text).unwrap();
        assert_eq!(files::read_rows(dir.path(), &expected).unwrap(), rows);

        // The final files, partial note included, read back the same.
        std::fs::remove_file(&path).unwrap();
        let note = Some("# partial: 10 of 10 runs (test)");
        let runs = files::runs_csv(&grid, &rows, note);
        std::fs::write(dir.path().join(files::RUNS_CSV), &runs).unwrap();
        std::fs::write(dir.path().join(files::NODES_CSV), files::nodes_csv(&rows)).unwrap();
        assert_eq!(files::read_rows(dir.path(), &expected).unwrap(), rows);

        // A line of another run, a changed seed or a duplicate are refused, naming the line.
        let other = runs.replacen(",0,1,tau,", ",0,7,tau,", 1);
        std::fs::write(dir.path().join(files::RUNS_CSV), other).unwrap();
        let e = files::read_rows(dir.path(), &expected)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("runs.csv: line 4: ") && e.contains("should start with"),
            "{e}"
        );
        let twice = format!("{runs}{}\n", rows[0].line);
        std::fs::write(dir.path().join(files::RUNS_CSV), twice).unwrap();
        let e = files::read_rows(dir.path(), &expected)
            .unwrap_err()
            .to_string();
        assert!(e.contains("listed twice"), "{e}");
        // Only the shard's ids are expected: a run of another shard is not one of them.
        let mine = plan.indices(Some(Shard { index: 0, count: 2 }));
        let ids = grid.ids(&plan, &mine);
        let shard = Expected {
            grid: &grid,
            plan: &plan,
            ids: &ids,
        };
        std::fs::write(dir.path().join(files::RUNS_CSV), &runs).unwrap();
        let e = files::read_rows(dir.path(), &shard)
            .unwrap_err()
            .to_string();
        assert!(e.contains("not a run of this sweep"), "{e}");
    }

    #[test]
    fn a_set_stop_flag_starts_nothing() {
        let plan = Plan::new(vec![0.0, 0.01], 1, 0..3, VARIANTS.to_vec()).unwrap();
        let (rows, _) = fake_rows(&plan, &plain(), &AtomicBool::new(true));
        assert!(rows.is_empty());
        let rates = success_rates(&plan, &rows);
        assert_eq!(rates.len(), 6);
        assert!(rates.iter().all(|r| r.runs == 0 && r.rate.is_none()));
        assert!(success_csv(&plain(), &rates, None)
            .lines()
            .skip(1)
            .all(|l| l.ends_with(",0,0,,,,")));
    }

    #[test]
    fn a_grid_is_the_product_of_the_swept_values_in_order() {
        let base = WalkConfig::default();
        let grid = Grid::new(
            &base,
            &[
                "feedback.x.k3=0,0.1".into(),
                "inverse.poles=[0.9, 0.9, 0],[0.95,0.951,0]".into(),
            ],
        )
        .unwrap();
        assert_eq!(grid.keys, ["feedback.x.k3", "inverse.poles"]);
        assert_eq!(grid.configs.len(), 4);
        assert_eq!(grid.hashes.len(), 4);
        assert_eq!(
            grid.label(1),
            "feedback.x.k3=0 inverse.poles=[0.95,0.951,0]"
        );
        assert_eq!(grid.configs[2].1.feedback.x.k3, 0.1);
        assert_eq!(grid.configs[2].1.inverse.poles, [0.9, 0.9, 0.0]);
        assert_eq!(
            runs_header(&grid),
            format!("run_id,amplitude,feedback.x.k3,inverse.poles,{RUNS_COLUMNS}")
        );
        assert_eq!(grid.fields(1), "0,\"[0.95,0.951,0]\",");
        // A bad value fails before anything runs, naming the key.
        let e = Grid::new(&base, &["feedback.x.k3=0,99".into()]).unwrap_err();
        assert!(e.to_string().starts_with("--set feedback.x.k3=99: "), "{e}");
        let e = Grid::new(&base, &["plan.steps=1".into(), "plan.steps=2".into()]).unwrap_err();
        assert!(e.to_string().contains("already swept"), "{e}");
        // Two values of one configuration would give two runs of one id.
        let e = Grid::new(&base, &["feedback.x.k3=0.1,0.10".into()]).unwrap_err();
        assert_eq!(
            e.to_string(),
            "--set feedback.x.k3=0.10: gives the same configuration as feedback.x.k3=0.1"
        );
    }

    #[test]
    fn the_definition_lists_the_grid_and_reads_back() {
        let base = WalkConfig::default();
        let grid = Grid::new(
            &base,
            &["feedback.x.k3 = 0, 0.1".into(), "plan.steps=3,4".into()],
        )
        .unwrap();
        let plan = Plan::new(vec![0.0, 0.02], 4, 0..3, VARIANTS.to_vec()).unwrap();
        let def = Definition::new(
            &plan,
            &grid,
            "built-in sha256:x".into(),
            (file::to_toml(&base).unwrap(), base.plan.steps),
            Some(Shard { index: 1, count: 3 }),
        );
        assert_eq!(def.sets, ["feedback.x.k3=0,0.1", "plan.steps=3,4"]);
        assert_eq!(def.runs, 2 * 4 * 3 * 3);
        let back: Definition = serde_json::from_str(&def.to_json().unwrap()).unwrap();
        assert_eq!(back, def);
        assert!(back.differences(&def).is_empty());
        // The grid rebuilt from the definition has the same hashes (what merge relies on).
        let parsed = file::parse(Path::new("sweep.json"), &def.base_config).unwrap();
        let again = Grid::new(&parsed, &def.sets).unwrap();
        assert_eq!(again.hashes, grid.hashes);
        let whole = Definition {
            shard: None,
            ..def.clone()
        };
        assert_eq!(whole.differences(&def), ["shard"]);
    }
}
