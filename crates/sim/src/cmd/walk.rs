//! The default command: one closed-loop walk on flat or random terrain, a short human summary
//! on stdout, optionally the summary as JSON and the run as an MCAP log. Exit status 0 walked,
//! 1 fell, 2 bad input, 128 + N stopped by signal N.
//!
//! Every output file is opened before the simulation starts, so a path that cannot be written
//! fails at once (exit status 2). A signal stops the walk at the next control cycle; the summary
//! (outcome `interrupted`) and the MCAP file are still written completely. With `--live` the
//! walk is also served to Foxglove as it runs ([`crate::log::live`]): it starts once a viewer
//! subscribes and is paced to `--rate` times real time.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use serde::Serialize;

use crate::cmd::cli::{TerrainKind, WalkArgs};
use crate::cmd::signals;
use crate::config::{file, WalkConfig};
use crate::log::live::{self, LiveView};
use crate::log::mcap_writer::LogOutputs;
use crate::log::walk_log::WalkLog;
use crate::run::outcome::{FallReason, Outcome};
use crate::run::walk::{prepare, NoObserver, TerrainSpec, WalkObserver, WalkResult, WalkSpec};
use crate::SimError;

/// The JSON summary of a walk (`--summary`).
#[derive(Debug, Serialize)]
pub struct Summary {
    pub outcome: &'static str,
    pub fall_time: Option<f64>,
    pub fall_reason: Option<FallReason>,
    pub steps_completed: usize,
    pub steps: usize,
    pub sim_time: f64,
    pub time_shift: f64,
    pub resets: usize,
    pub tau_adjust_failures: usize,
    pub max_zmp_error: f64,
    pub ik_clamps: usize,
    pub terrain: &'static str,
    pub seed: u64,
    /// Plate height amplitude of the terrain walked [m] (0 on flat ground).
    pub amplitude: f64,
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
            outcome: result.outcome.name(),
            fall_time,
            fall_reason,
            steps_completed: result.steps_completed,
            steps: config.plan.steps,
            sim_time: result.sim_time,
            time_shift: result.time_shift,
            resets: result.resets,
            tau_adjust_failures: result.tau_adjust_failures,
            max_zmp_error: result.max_zmp_error,
            ik_clamps: result.ik_clamps,
            terrain: spec.terrain.name(),
            seed: spec.terrain.seed().unwrap_or(0),
            amplitude: spec.terrain.amplitude(),
            variant: spec.variant.name(),
            config_hash: file::short_hash(&config)?,
            config,
            wall_time_s: result.wall_time_s,
            physics_steps_per_s: result.physics_steps as f64 / result.wall_time_s.max(1e-9),
        })
    }
}

/// The walk the flags describe.
pub fn spec(args: &WalkArgs) -> Result<WalkSpec, SimError> {
    let config = args.config.load(args.steps)?;
    let terrain = match args.terrain {
        TerrainKind::Flat => TerrainSpec::Flat,
        TerrainKind::Random => TerrainSpec::Random {
            seed: args.seed,
            amplitude: args.amplitude,
        },
    };
    Ok(WalkSpec {
        terrain,
        config,
        variant: args.variant.variant(),
        model: args.config.model(),
    })
}

/// The default `--mcap` file of a walk, relative to the current directory:
/// `runs/<terrain>-seed<N>-a<amplitude in mm>-<variant>.mcap` (amplitude 0 on flat ground).
pub fn default_mcap_path(spec: &WalkSpec) -> PathBuf {
    // Millimetres, rounded to a micrometre so that 0.03 m is written as 30.
    let mm = (spec.terrain.amplitude() * 1e6).round() / 1e3;
    PathBuf::from("runs").join(format!(
        "{}-seed{}-a{mm}-{}.mcap",
        spec.terrain.name(),
        spec.terrain.seed().unwrap_or(0),
        spec.variant.name()
    ))
}

pub fn run(args: &WalkArgs) -> Result<ExitCode, SimError> {
    // Installed first, so a signal once the outputs exist always stops the walk cleanly.
    let signals = signals::install();
    if args.live.is_some() {
        live::check_rate(args.rate)?;
    }
    let spec = spec(args)?;
    let walk = prepare(&spec)?;
    if let Some(path) = &args.summary {
        check_writable(path)?;
    }
    let mcap = match &args.mcap {
        None => None,
        Some(Some(path)) => Some(path.clone()),
        Some(None) => {
            let p = default_mcap_path(&spec);
            if let Some(dir) = p.parent() {
                std::fs::create_dir_all(dir).map_err(|source| SimError::Io {
                    path: dir.to_path_buf(),
                    source,
                })?;
            }
            Some(p)
        }
    };
    let live = args
        .live
        .map(|addr| LiveView::start(addr, args.rate))
        .transpose()?;
    let mut log = match (&mcap, live) {
        (None, None) => None,
        (mcap, live) => Some(WalkLog::create(
            LogOutputs {
                mcap: mcap.as_deref(),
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
    let observer: &mut dyn WalkObserver = match &mut log {
        Some(log) => log,
        None => &mut NoObserver,
    };
    let result = walk.run(observer, signals.stop_flag());
    // The log records how the run ended, an error included; the run's error comes first.
    let finished = log.map(|log| log.finish(result.as_ref()));
    let result = result?;
    finished.transpose()?;
    let summary = Summary::new(&spec, &result)?;
    println!(
        "{} ({} variant, {} terrain, seed {}, amplitude {} m, config {}): {} of {} steps, sim \
         time {:.2} s, time shift {:+.3} s, {} resets, max ZMP error {:.3} m, {} IK clamps, \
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
        summary.max_zmp_error,
        summary.ik_clamps,
        summary.physics_steps_per_s,
    );
    if let (Some(t), Some(reason)) = (summary.fall_time, summary.fall_reason) {
        println!("fell at t = {t:.3} s ({})", reason.describe());
    }
    if let Some(path) = &args.summary {
        let json = serde_json::to_string_pretty(&summary).map_err(|e| SimError::Encode {
            what: "summary",
            reason: e.to_string(),
        })?;
        std::fs::write(path, json + "\n").map_err(|source| SimError::Io {
            path: path.clone(),
            source,
        })?;
    }
    Ok(match result.outcome {
        Outcome::Walked => ExitCode::SUCCESS,
        Outcome::Fell { .. } => ExitCode::from(1),
        Outcome::Interrupted => ExitCode::from(signals.exit_status().unwrap_or(130)),
    })
}

/// Fails with a clear error, before any simulation, if `path` cannot be written.
fn check_writable(path: &Path) -> Result<(), SimError> {
    std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(path)
        .map(drop)
        .map_err(|source| SimError::Io {
            path: path.to_path_buf(),
            source,
        })
}
