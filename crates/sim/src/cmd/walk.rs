//! The default command: one closed-loop walk on flat or random terrain, a short human summary
//! on stdout, optionally the summary as JSON and the run as an MCAP log. Exit status 0 walked,
//! 1 fell, 2 bad input, 3 the simulation diverged (the summary and the log are complete, with
//! the outcome `diverged`) or another failure, 128 + N stopped by signal N.
//!
//! Every output path is checked before the simulation starts, so a path that cannot be written,
//! or the same file given for `--mcap` and `--summary` (or an input), fails at once (exit status
//! 2). The outputs are written through [`OutputFile`]: to a temporary file beside the final path,
//! renamed once complete, so a failure or an interrupt never leaves a half-written file under
//! the final name. A signal stops the walk at the next control cycle; the summary (outcome
//! `interrupted`) and the MCAP file are still written completely. With `--live` the walk is also
//! served to Foxglove as it runs ([`crate::log::live`]): it starts once a viewer subscribes and is
//! paced to `--rate` times real time.
//!
//! `--seed` and `--amplitude` describe random plates, `--plate-index` and `--plate-height` the
//! single plate of `--terrain plate`: given with another terrain they have no effect, and a
//! warning on stderr says so.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use serde::Serialize;

use crate::cmd::cli::{TerrainKind, WalkArgs};
use crate::cmd::signals;
use crate::config::commands::VelocityCommand;
use crate::config::{commands, file, footsteps, WalkConfig};
use crate::control::steering::CommandSource;
use crate::fsutil::{self, OutputFile};
use crate::log::live::{self, LiveView};
use crate::log::mcap_writer::LogOutputs;
use crate::log::teleop::TeleopHandle;
use crate::log::walk_log::WalkLog;
use crate::run::disturbance::DisturbanceReport;
use crate::run::outcome::{FallReason, Outcome, OutcomeName};
use crate::run::tracking::TrackingMetrics;
use crate::run::walk::{prepare, NoObserver, TerrainSpec, WalkObserver, WalkResult, WalkSpec};
use crate::world::terrain::check_amplitude;
use crate::SimError;

/// The JSON summary of a walk (`--summary`).
#[derive(Debug, Serialize)]
pub struct Summary {
    pub outcome: OutcomeName,
    pub fall_time: Option<f64>,
    pub fall_reason: Option<FallReason>,
    pub steps_completed: usize,
    /// The steps of the plan: the configuration's, or those a steered walk planned and
    /// walked (committed steps not walked included when it stopped early).
    pub steps: usize,
    /// Velocity commands clamped to their limits (steered walks only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub commands_clamped: Option<usize>,
    pub sim_time: f64,
    pub time_shift: f64,
    pub resets: usize,
    pub tau_adjust_failures: usize,
    /// docs/method.md#how-a-walk-is-judged: `ss_zmp_error_median`, `ss_zmp_error_p95`, `sole_edge_fraction`,
    /// `com_drift_first`, `com_drift_last`, `com_drift_per_step`, `ss_zmp_error_p95_first`,
    /// `ss_zmp_error_p95_last`, `ss_zmp_error_p95_per_step`, `max_zmp_error_all_phases`,
    /// `landing_error_median`, `landing_error_max`, the step durations (`step_durations`,
    /// `step_duration_min`, `_median`, `_max`, `_std`), `step_time_shifts` and the attribution diagnostics (see
    /// [`crate::run::tracking`]).
    #[serde(flatten)]
    pub tracking: TrackingMetrics,
    pub ik_clamps: usize,
    /// External forces: what acted, when, with which impulse, and the error of the
    /// controller's force estimate ([`crate::run::disturbance`]).
    pub disturbance: DisturbanceReport,
    pub terrain: &'static str,
    pub seed: u64,
    /// Plate height amplitude of the terrain walked \[m\] (0 on flat ground, `|plate_height|`
    /// for `--terrain plate`).
    pub amplitude: f64,
    /// The plate that is not level (`--terrain plate`), `None` otherwise.
    pub plate_index: Option<usize>,
    /// Its height \[m\].
    pub plate_height: Option<f64>,
    pub variant: &'static str,
    /// Short hash of the effective configuration ([`file::short_hash`]).
    pub config_hash: String,
    /// The effective configuration (file, overrides and variant applied).
    pub config: WalkConfig,
    pub wall_time_s: f64,
    pub physics_steps_per_s: f64,
}

impl Summary {
    /// The summary of `result`, a run of `spec`.
    pub fn new(spec: &WalkSpec, result: &WalkResult) -> Result<Summary, SimError> {
        let (fall_time, fall_reason) = match result.outcome {
            Outcome::Fell { time, reason } => (Some(time), Some(reason)),
            _ => (None, None),
        };
        let config = spec.effective_config();
        Ok(Summary {
            outcome: OutcomeName::from(&result.outcome),
            fall_time,
            fall_reason,
            steps_completed: result.steps_completed,
            steps: result.steps_planned,
            commands_clamped: result.commands_clamped,
            sim_time: result.sim_time,
            time_shift: result.time_shift,
            resets: result.resets,
            tau_adjust_failures: result.tau_adjust_failures,
            tracking: result.tracking.clone(),
            ik_clamps: result.ik_clamps,
            disturbance: result.disturbance.clone(),
            terrain: spec.terrain.name(),
            seed: spec.terrain.seed().unwrap_or(0),
            amplitude: spec.terrain.amplitude(),
            plate_index: spec.terrain.plate().map(|(i, _)| i),
            plate_height: spec.terrain.plate().map(|(_, h)| h),
            variant: spec.variant.name(),
            config_hash: file::short_hash(&config)?,
            config,
            wall_time_s: result.wall_time_s,
            physics_steps_per_s: result.physics_steps as f64 / result.wall_time_s.max(1e-9),
        })
    }
}

/// Default `--seed` of a walk.
pub const DEFAULT_SEED: u64 = 0;
/// Default `--amplitude` of a walk \[m\].
pub const DEFAULT_AMPLITUDE: f64 = 0.03;
/// Default `--plate-index` of `--terrain plate`: the second footstep's plate.
pub const DEFAULT_PLATE_INDEX: usize = 2;
/// Default `--plate-height` of `--terrain plate` \[m\]: 4 cm below the plan, a late touchdown.
pub const DEFAULT_PLATE_HEIGHT: f64 = -0.04;

/// The walk the flags describe. `--amplitude` is range-checked also on flat ground, where it
/// has no effect; a negative zero amplitude is taken as 0 (it is printed and named as 0).
pub fn spec(args: &WalkArgs) -> Result<WalkSpec, SimError> {
    if let Some(a) = args.amplitude {
        check_amplitude(a)?;
    }
    let mut config = args.forces.apply(args.config.load(args.steps)?)?;
    if let Some(path) = &args.footsteps {
        config.footsteps = Some(footsteps::load(path)?);
    }
    if let Some(path) = &args.commands {
        config.commands = Some(commands::load(path)?);
    }
    if args.teleop {
        // Commands come only from the live view: none in the file, the stream open all run.
        config.commands = Some(commands::CommandScript {
            timeout: TELEOP_TIMEOUT,
            end: commands::MAX_END,
            commands: Vec::new(),
        });
    }
    let terrain = match args.terrain {
        TerrainKind::Flat => TerrainSpec::Flat,
        TerrainKind::Random => TerrainSpec::Random {
            seed: args.seed.unwrap_or(DEFAULT_SEED),
            amplitude: args.amplitude.unwrap_or(DEFAULT_AMPLITUDE) + 0.0,
        },
        TerrainKind::Plate => TerrainSpec::Plate {
            index: args.plate_index.unwrap_or(DEFAULT_PLATE_INDEX),
            height: args.plate_height.unwrap_or(DEFAULT_PLATE_HEIGHT) + 0.0,
        },
    };
    Ok(WalkSpec {
        terrain,
        config,
        variant: args.variant.variant(),
        model: args.config.model(),
    })
}

/// Warnings about flags that the walk ignores: `--seed` and `--amplitude` without random
/// plates, `--plate-index` and `--plate-height` without `--terrain plate`.
pub fn ignored_flags(args: &WalkArgs) -> Vec<String> {
    let terrain = match args.terrain {
        TerrainKind::Flat => "flat",
        TerrainKind::Random => "random",
        TerrainKind::Plate => "plate",
    };
    let flags = [
        (
            "--seed",
            args.seed.is_some(),
            TerrainKind::Random,
            "the random plates",
        ),
        (
            "--amplitude",
            args.amplitude.is_some(),
            TerrainKind::Random,
            "the random plates",
        ),
        (
            "--plate-index",
            args.plate_index.is_some(),
            TerrainKind::Plate,
            "--terrain plate",
        ),
        (
            "--plate-height",
            args.plate_height.is_some(),
            TerrainKind::Plate,
            "--terrain plate",
        ),
    ];
    flags
        .into_iter()
        .filter(|&(_, given, kind, _)| given && kind != args.terrain)
        .map(|(flag, _, _, what)| {
            format!("{flag} has no effect with --terrain {terrain} (it sets {what})")
        })
        .collect()
}

/// The default `--mcap` file of a walk, relative to the current directory:
/// `runs/<terrain>-seed<N>-a<amplitude in mm>-<variant>.mcap` (amplitude 0 on flat ground), and
/// `runs/plate-<index>-h<height in mm>-<variant>.mcap` for `--terrain plate`.
pub fn default_mcap_path(spec: &WalkSpec) -> PathBuf {
    // Millimetres, rounded to a micrometre so that 0.03 m is written as 30.
    let mm = |m: f64| (m * 1e6).round() / 1e3;
    let variant = spec.variant.name();
    let name = match spec.terrain.plate() {
        Some((index, height)) => format!("plate-{index}-h{}-{variant}.mcap", mm(height)),
        None => format!(
            "{}-seed{}-a{}-{variant}.mcap",
            spec.terrain.name(),
            spec.terrain.seed().unwrap_or(0),
            mm(spec.terrain.amplitude())
        ),
    };
    PathBuf::from("runs").join(name)
}

/// The output files of a walk, checked and started before the simulation.
struct Outputs {
    summary: Option<OutputFile>,
    mcap: Option<OutputFile>,
}

impl Outputs {
    /// Checks the output paths of `args` (distinct from each other and from the inputs,
    /// writable) and starts their temporary files. The default `--mcap` directory `runs/` is
    /// created here.
    fn create(args: &WalkArgs, spec: &WalkSpec) -> Result<Outputs, SimError> {
        let mcap_path = match &args.mcap {
            None => None,
            Some(Some(p)) => Some(p.clone()),
            Some(None) => {
                let p = default_mcap_path(spec);
                if let Some(dir) = p.parent() {
                    fsutil::create_dir(dir)?;
                }
                Some(p)
            }
        };
        let mut paths: Vec<(&str, &Path)> = Vec::new();
        if let Some(p) = &args.config.config {
            paths.push(("--config", p));
        }
        if let Some(p) = &args.config.model {
            paths.push(("--model", p));
        }
        if let Some(p) = &args.footsteps {
            paths.push(("--footsteps", p));
        }
        if let Some(p) = &args.commands {
            paths.push(("--commands", p));
        }
        if let Some(p) = &mcap_path {
            paths.push(("--mcap", p));
        }
        if let Some(p) = &args.summary {
            paths.push(("--summary", p));
        }
        fsutil::check_distinct(&paths)?;
        Ok(Outputs {
            summary: args
                .summary
                .as_deref()
                .map(OutputFile::create)
                .transpose()?,
            mcap: mcap_path.as_deref().map(OutputFile::create).transpose()?,
        })
    }
}

/// Runs the command: checks the flags and output paths, walks, prints the summary line and
/// writes the outputs; the exit status follows the outcome (0 walked, 1 fell, 128 + N on a
/// signal).
pub fn run(args: &WalkArgs) -> Result<ExitCode, SimError> {
    // Installed first, so a signal once the outputs exist always stops the walk cleanly.
    let signals = signals::install();
    if args.live.is_some() {
        live::check_rate(args.rate)?;
    }
    let spec = spec(args)?;
    let effective = spec.effective_config();
    let warnings = ignored_flags(args)
        .into_iter()
        .chain(args.config.ineffective_overrides(&effective, spec.variant));
    for warning in warnings {
        eprintln!("warning: {warning}");
    }
    let mut outputs = Outputs::create(args, &spec)?;
    let walk = prepare(&spec)?;
    let live = args
        .live
        .map(|addr| LiveView::start(addr, args.rate))
        .transpose()?;
    let mut log = match (&outputs.mcap, live) {
        (None, None) => None,
        (mcap, live) => Some(WalkLog::create(
            LogOutputs {
                mcap: mcap.as_ref().map(OutputFile::write_path),
                live,
            },
            &walk,
        )?),
    };
    if let Some(log) = &log {
        if let Some(addr) = log.live_addr() {
            eprintln!(
                "live view: ws://{addr} (Foxglove: Open connection > Foxglove WebSocket); the \
                 walk starts when a viewer subscribes"
            );
            log.wait_for_viewer(signals.stop_flag());
        }
    }
    let teleop = if args.teleop {
        log.as_ref().and_then(WalkLog::teleop)
    } else {
        None
    };
    let observer: &mut dyn WalkObserver = match &mut log {
        Some(log) => log,
        None => &mut NoObserver,
    };
    let result = match teleop {
        Some(handle) => {
            let mut source = TeleopSource::new(handle);
            walk.run_steered(observer, signals.stop_flag(), &mut source)
        }
        None => walk.run_to_end(observer, signals.stop_flag()),
    };
    // The log records how the run ended, an error included, and is kept also when the run
    // failed, so that the failure can be looked at; a log that cannot be finished is removed.
    let finished = log.map(|log| log.finish(result.as_ref()));
    if let Some(Ok(())) = &finished {
        if let Some(file) = outputs.mcap.take() {
            let kept = file.commit();
            if result.is_ok() {
                kept?;
            }
        }
    }
    let result = result?;
    finished.transpose()?;
    let summary = Summary::new(&spec, &result)?;
    println!(
        "{} ({} variant, {} terrain, seed {}, amplitude {} m, config {}): {} of {} steps, sim \
         time {:.2} s, time shift {:+.3} s, {} resets, single-support ZMP error median {} p95 \
         {}, CoP on the sole edge {}, CoM drift first/last 10 steps {} / {}, feet landed within {} of their \
         footholds, {} IK clamps, \
         {:.0} physics steps/s",
        summary.outcome,
        summary.variant,
        summary.terrain,
        summary.seed,
        summary.amplitude,
        summary.config_hash,
        summary.steps_completed,
        summary.steps,
        summary.sim_time,
        summary.time_shift,
        summary.resets,
        metres(summary.tracking.ss_zmp_error_median),
        metres(summary.tracking.ss_zmp_error_p95),
        percent(summary.tracking.sole_edge_fraction),
        metres(summary.tracking.com_drift_first),
        metres(summary.tracking.com_drift_last),
        metres(summary.tracking.landing_error_max),
        summary.ik_clamps,
        summary.physics_steps_per_s,
    );
    for line in disturbance_lines(&summary.disturbance) {
        println!("{line}");
    }
    if let (Some(t), Some(reason)) = (summary.fall_time, summary.fall_reason) {
        println!("fell at t = {t:.3} s ({})", reason.describe());
    }
    if let Some(file) = outputs.summary {
        let json = serde_json::to_string_pretty(&summary).map_err(|e| SimError::Encode {
            what: "summary",
            reason: e.to_string(),
        })?;
        file.write_all_and_commit((json + "\n").as_bytes())?;
    }
    Ok(match result.outcome {
        Outcome::Walked => ExitCode::SUCCESS,
        Outcome::Fell { .. } => ExitCode::from(1),
        Outcome::Interrupted => ExitCode::from(signals.exit_status().unwrap_or(130)),
        // Reported, and mapped to its exit status, by `main` like every error.
        Outcome::Diverged { time } => return Err(SimError::Diverged { time }),
    })
}

/// The external forces of a walk in words, one line each.
fn disturbance_lines(d: &DisturbanceReport) -> Vec<String> {
    let mut lines = Vec::new();
    if let Some(p) = &d.push {
        let when = match (p.start_time, p.start_t_control) {
            (Some(t), Some(tc)) => format!("at t = {t:.3} s ({tc:.3} s of control)"),
            _ => "never applied (the walk did not reach it)".to_owned(),
        };
        lines.push(format!(
            "push: {} at the {}, {:.0} N for {:.3} s = {:.1} N s (delta v {:.2} m/s), {}, {when}",
            p.direction, p.point, p.force, p.duration, p.impulse, p.delta_v, p.trigger
        ));
    }
    if let Some(f) = &d.external_force {
        lines.push(format!(
            "external force at the {}: mean ({:.1}, {:.1}) N, impulse ({:.1}, {:.1}) N s",
            f.point, f.mean_force[0], f.mean_force[1], f.impulse[0], f.impulse[1]
        ));
    }
    if !lines.is_empty() {
        if let (Some(m), Some(p95)) = (d.estimate_error_median, d.estimate_error_p95) {
            lines.push(format!(
                "force estimate error: median {m:.1} N, p95 {p95:.1} N"
            ));
        }
    }
    lines
}

/// `0.012 m`, or `n/a`.
fn metres(v: Option<f64>) -> String {
    v.map_or("n/a".into(), |v| format!("{v:.3} m"))
}

/// `12.5 %`, or `n/a`.
fn percent(v: Option<f64>) -> String {
    v.map_or("n/a".into(), |v| format!("{:.1} %", 100.0 * v))
}

/// How long a `--teleop` walk goes on without a command before it stops in place \[s\] (walk
/// time): Foxglove's Teleop panel publishes only while a button is held, 10 times a second in
/// foxglove/layout.json.
pub const TELEOP_TIMEOUT: f64 = 0.5;

/// The velocity commands of the live view's clients as the walk's command source: a command
/// each time a new one has arrived; until the first one, standing still in the walk (zero
/// velocity: stepping in place), so that the walk waits for its driver.
struct TeleopSource {
    handle: TeleopHandle,
    last: Option<u64>,
}

impl TeleopSource {
    fn new(handle: TeleopHandle) -> TeleopSource {
        TeleopSource { handle, last: None }
    }
}

impl CommandSource for TeleopSource {
    fn poll(&mut self, _t: f64) -> Option<VelocityCommand> {
        match self.handle.latest_command() {
            None => Some(VelocityCommand::default()),
            Some(c) if Some(c.seq) == self.last => None,
            Some(c) => {
                self.last = Some(c.seq);
                Some(VelocityCommand {
                    vx: c.vx,
                    vy: c.vy,
                    yaw_rate: c.yaw_rate,
                })
            }
        }
    }
}
