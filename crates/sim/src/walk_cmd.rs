//! The default command: one closed-loop walk on flat or random terrain, a short human summary
//! on stdout, optionally the summary as JSON and the run as an MCAP log. Exit status 0 walked,
//! 1 fell, 2 bad input, 130 stopped by Ctrl-C.
//!
//! Every output file is opened before the simulation starts, so a path that cannot be written
//! fails at once (exit status 2). Ctrl-C stops the walk at the next control cycle; the summary
//! (outcome `interrupted`) and the MCAP file are still written completely.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use serde::Serialize;

use crate::cli::{TerrainKind, WalkArgs};
use crate::controller::ControllerConfig;
use crate::run_log::install_interrupt_flag;
use crate::scene::{default_model_path, load_scene};
use crate::terrain::Terrain;
use crate::tracking::TrackingMetrics;
use crate::walk::{run_walk, NoObserver, Outcome, Variant, WalkObserver, WalkResult};
use crate::walk_log::WalkLog;
use crate::SimError;

/// Exit status of a walk stopped by Ctrl-C (128 + SIGINT, as shells report it).
pub const EXIT_INTERRUPTED: u8 = 130;

/// Plate length of the random terrain: one footstep per plate (SPEC section 5).
pub const PLATE_LENGTH: f64 = 0.30;

/// The JSON summary of a walk (`--summary`).
#[derive(Debug, Serialize)]
pub struct Summary {
    pub outcome: &'static str,
    pub fall_time: Option<f64>,
    pub fall_reason: Option<crate::walk::FallReason>,
    pub steps_completed: usize,
    pub sim_time: f64,
    pub time_shift: f64,
    pub resets: usize,
    pub tau_adjust_failures: usize,
    /// SPEC section 7: `ss_zmp_error_median`, `ss_zmp_error_p95`, `sole_edge_fraction`,
    /// `com_drift_first`, `com_drift_last`, `com_drift_per_step`, `max_zmp_error_all_phases`
    /// and the attribution diagnostics (see [`crate::tracking`]).
    #[serde(flatten)]
    pub tracking: TrackingMetrics,
    pub ik_clamps: usize,
    pub terrain: &'static str,
    pub seed: u64,
    /// Plate height amplitude of the terrain walked [m] (0 on flat ground).
    pub amplitude: f64,
    pub variant: &'static str,
    pub wall_time_s: f64,
    pub physics_steps_per_s: f64,
}

impl Summary {
    fn new(args: &WalkArgs, variant: Variant, terrain: &Terrain, r: &WalkResult) -> Summary {
        let (outcome, fall_time, fall_reason) = match r.outcome {
            Outcome::Walked => ("walked", None, None),
            Outcome::Fell { time, reason } => ("fell", Some(time), Some(reason)),
            Outcome::Interrupted => ("interrupted", None, None),
        };
        Summary {
            outcome,
            fall_time,
            fall_reason,
            steps_completed: r.steps_completed,
            sim_time: r.sim_time,
            time_shift: r.time_shift,
            resets: r.resets,
            tau_adjust_failures: r.tau_adjust_failures,
            tracking: r.tracking.clone(),
            ik_clamps: r.ik_clamps,
            terrain: match args.terrain {
                TerrainKind::Flat => "flat",
                TerrainKind::Random => "random",
            },
            seed: args.seed,
            amplitude: terrain.amplitude,
            variant: variant.name(),
            wall_time_s: r.wall_time_s,
            physics_steps_per_s: r.physics_steps as f64 / r.wall_time_s.max(1e-9),
        }
    }
}

/// The variant the flags select.
pub fn variant(args: &WalkArgs) -> Variant {
    if args.no_feedback {
        Variant::OpenLoop
    } else if args.no_tau_adjust {
        Variant::NoTau
    } else {
        Variant::Tau
    }
}

/// The terrain the flags select.
pub fn terrain(args: &WalkArgs) -> Result<Terrain, SimError> {
    match args.terrain {
        TerrainKind::Flat => Ok(Terrain::flat()),
        TerrainKind::Random => random_plates(args.seed, args.amplitude, args.steps),
    }
}

/// The random plates of a walk of `steps` steps: one plate per footstep plus margin, of
/// [`PLATE_LENGTH`], heights uniform in `[-amplitude, amplitude]` from `seed`.
pub fn random_plates(seed: u64, amplitude: f64, steps: usize) -> Result<Terrain, SimError> {
    Terrain::random(seed, amplitude, PLATE_LENGTH, steps.max(1) + 2)
}

/// Everything a walk of the flags needs, before any simulation.
pub struct WalkSetup {
    pub variant: Variant,
    pub terrain: Terrain,
    pub model: mujoco::Model,
    pub config: ControllerConfig,
}

/// Checks the flags and builds the terrain, the scene and the controller configuration.
///
/// Errors: [`SimError::BadInput`] for a negative or non-finite amplitude; model errors.
pub fn setup(args: &WalkArgs) -> Result<WalkSetup, SimError> {
    if !(args.amplitude.is_finite() && args.amplitude >= 0.0) {
        return Err(SimError::BadInput(format!(
            "--amplitude must be a finite non-negative number of metres, got {}",
            args.amplitude
        )));
    }
    let variant = variant(args);
    let terrain = terrain(args)?;
    let model = load_scene(&default_model_path(), &terrain)?;
    let mut config = ControllerConfig::default();
    config.gait.steps = args.steps;
    for addition in &args.enable {
        addition.enable(&mut config);
    }
    for addition in &args.disable {
        addition.disable(&mut config);
    }
    Ok(WalkSetup {
        variant,
        config: variant.apply(config),
        terrain,
        model,
    })
}

/// The default `--mcap` file of a walk, relative to the current directory:
/// `runs/<terrain>-seed<N>-a<amplitude in mm>-<variant>.mcap` (amplitude 0 on flat ground).
pub fn default_mcap_path(args: &WalkArgs, terrain: &Terrain) -> PathBuf {
    let name = match args.terrain {
        TerrainKind::Flat => "flat",
        TerrainKind::Random => "random",
    };
    // Millimetres, rounded to a micrometre so that 0.03 m is written as 30.
    let mm = (terrain.amplitude * 1e6).round() / 1e3;
    PathBuf::from("runs").join(format!(
        "{name}-seed{}-a{mm}-{}.mcap",
        args.seed,
        variant(args).name()
    ))
}

pub fn run(args: &WalkArgs) -> Result<ExitCode, SimError> {
    // Installed first, so a Ctrl-C once the outputs exist always stops the walk cleanly.
    let stop = install_interrupt_flag();
    let setup = setup(args)?;
    if let Some(path) = &args.summary {
        check_writable(path)?;
    }
    let mut log = match &args.mcap {
        None => None,
        Some(path) => {
            let path = match path {
                Some(p) => p.clone(),
                None => {
                    let p = default_mcap_path(args, &setup.terrain);
                    if let Some(dir) = p.parent() {
                        std::fs::create_dir_all(dir).map_err(|source| SimError::Io {
                            path: dir.to_path_buf(),
                            source,
                        })?;
                    }
                    p
                }
            };
            Some(WalkLog::create(&path, &setup.model, &setup.terrain)?)
        }
    };
    let observer: &mut dyn WalkObserver = match &mut log {
        Some(log) => log,
        None => &mut NoObserver,
    };
    // On an error the log is dropped, which still finalises the file.
    let result = run_walk(&setup.model, setup.config, observer, &stop)?;
    if let Some(log) = log {
        log.finish()?;
    }
    let variant = setup.variant;
    let summary = Summary::new(args, variant, &setup.terrain, &result);
    println!(
        "{} ({} variant, {} terrain, seed {}, amplitude {} m): {} of {} steps, sim time {:.2} s, \
         time shift {:+.3} s, {} resets, single-support ZMP error median {} p95 {}, CoP on the \
         sole edge {}, CoM drift first/last 10 steps {} / {}, {} IK clamps, {:.0} physics steps/s",
        summary.outcome,
        summary.variant,
        summary.terrain,
        summary.seed,
        summary.amplitude,
        summary.steps_completed,
        args.steps,
        summary.sim_time,
        summary.time_shift,
        summary.resets,
        metres(summary.tracking.ss_zmp_error_median),
        metres(summary.tracking.ss_zmp_error_p95),
        percent(summary.tracking.sole_edge_fraction),
        metres(summary.tracking.com_drift_first),
        metres(summary.tracking.com_drift_last),
        summary.ik_clamps,
        summary.physics_steps_per_s,
    );
    if let (Some(t), Outcome::Fell { reason, .. }) = (summary.fall_time, result.outcome) {
        println!("fell at t = {t:.3} s: {reason}");
    }
    if let Some(path) = &args.summary {
        let json = serde_json::to_string_pretty(&summary)
            .map_err(|e| SimError::Failed(format!("summary: {e}")))?;
        std::fs::write(path, json + "\n").map_err(|source| SimError::Io {
            path: path.clone(),
            source,
        })?;
    }
    Ok(match result.outcome {
        Outcome::Walked => ExitCode::SUCCESS,
        Outcome::Fell { .. } => ExitCode::from(1),
        Outcome::Interrupted => ExitCode::from(EXIT_INTERRUPTED),
    })
}

/// `0.012 m`, or `n/a`.
fn metres(v: Option<f64>) -> String {
    v.map_or("n/a".into(), |v| format!("{v:.3} m"))
}

/// `12.5 %`, or `n/a`.
fn percent(v: Option<f64>) -> String {
    v.map_or("n/a".into(), |v| format!("{:.1} %", 100.0 * v))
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
