//! The error type of the `sim` crate at the top, where the layers meet: [`SimError`] composes
//! the errors of the layers below, each kept in its own layer ([`InputError`] of the input
//! files, [`ConfigError`] of the walk configuration, [`WorldError`] (and [`TerrainError`]) of
//! the robot model and the ground, [`ControlError`] of the controller, [`LogError`] of the run
//! log), and adds the causes met above them: the flags of the command line, the run (a
//! diverged simulation), the studies, the figures, signals. Each layer's message is shown as
//! it is (`#[error(transparent)]`). Exit statuses are chosen by `main.rs` alone, from the
//! composed error: 2 for bad input, 3 for a run that could not complete, 128 + N for signal N.

use std::path::PathBuf;

use crate::config::ConfigError;
use crate::control::ControlError;
use crate::input::InputError;
use crate::log::LogError;
use crate::run::walk::ObserverError;
use crate::world::error::WorldError;
use crate::world::terrain::TerrainError;

/// Everything that can go wrong in a `sim` command.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A command-line flag has a value outside its documented range, or flags conflict.
    #[error("{flag}: {reason}")]
    Flag { flag: String, reason: String },
    /// A TOML input file (scenario, study directory file) is invalid: `location` is
    /// `[section].key (line L)` when known, or `file`.
    #[error("{path}: {location}: {reason}")]
    InputFile {
        path: PathBuf,
        location: String,
        reason: String,
    },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The walk configuration is invalid, where it was given (a file, `--set`, the caller's
    /// value, the built-in one), or does not fit the model ([`ConfigError`]).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The pattern generator rejected the run a scenario file describes.
    #[error("{path}: {source}")]
    ScenarioRun {
        path: PathBuf,
        #[source]
        source: zmp_core::ZmpError,
    },
    /// The pattern generator rejected its parameters or failed.
    #[error(transparent)]
    Zmp(#[from] zmp_core::ZmpError),
    /// MuJoCo rejected the model, or the model lacks an object the simulation needs.
    #[error(transparent)]
    Model(#[from] mujoco::MjError),
    /// The terrain cannot be built (amplitude, plates out of range); the message names the
    /// flag that sets the value.
    #[error("{flag}: {0}", flag = terrain_flag(.0))]
    Terrain(#[from] TerrainError),
    /// The robot model does not fit the simulation ([`WorldError`]: terrain marker, sole
    /// geometry, `<option>` bounds, addresses); a model file that cannot be read is
    /// [`SimError::Io`] or [`SimError::InputFile`], one MuJoCo rejects [`SimError::Model`].
    #[error(transparent)]
    World(WorldError),
    /// The controller could not be built or could not complete a cycle ([`ControlError`]).
    #[error(transparent)]
    Control(#[from] ControlError),
    /// The physics diverged.
    #[error("the simulation diverged at t = {time:.3} s")]
    Diverged { time: f64 },
    /// The run log (MCAP file, live view) could not be written ([`LogError`]).
    #[error(transparent)]
    Log(#[from] LogError),
    /// An observer of a walk other than the run log failed (its own error).
    #[error(transparent)]
    Observer(ObserverError),
    /// A value could not be encoded (JSON of a summary or a study).
    #[error("encoding {what}: {reason}")]
    Encode { what: &'static str, reason: String },
    /// A plot could not be drawn.
    #[error("plot {what}: {reason}")]
    Plot { what: String, reason: String },
    /// The worker threads could not be started.
    #[error("cannot start the worker threads: {0}")]
    Threads(String),
    /// A signal stopped a command before its end (`status` is 128 + the signal number, the
    /// exit status); its outputs were not written, or, when the signal came while they were
    /// being written, all were (see [`crate::cmd::signals::run_interruptible`]).
    #[error("interrupted by {}", crate::cmd::signals::signal_name(*status))]
    Interrupted { status: u8 },
}

impl SimError {
    /// A flag error.
    pub fn flag(flag: impl Into<String>, reason: impl Into<String>) -> SimError {
        SimError::Flag {
            flag: flag.into(),
            reason: reason.into(),
        }
    }
}

/// An input file that cannot be read is the crate's [`SimError::Io`] or [`SimError::InputFile`].
impl From<InputError> for SimError {
    fn from(e: InputError) -> SimError {
        match e {
            InputError::Io { path, source } => SimError::Io { path, source },
            InputError::InputFile {
                path,
                location,
                reason,
            } => SimError::InputFile {
                path,
                location,
                reason,
            },
        }
    }
}

/// The world's errors where they meet the others: a model file that cannot be read is an input
/// error and a model MuJoCo rejects a model error, whichever layer met them.
impl From<WorldError> for SimError {
    fn from(e: WorldError) -> SimError {
        match e {
            WorldError::Input(e) => e.into(),
            WorldError::Model(e) => SimError::Model(e),
            other => SimError::World(other),
        }
    }
}

/// An observer's error out of a run: the run log's [`LogError`] (or a [`SimError`]) as itself,
/// any other as [`SimError::Observer`].
impl From<ObserverError> for SimError {
    fn from(e: ObserverError) -> SimError {
        match e.downcast::<LogError>() {
            Ok(e) => SimError::Log(*e),
            Err(e) => match e.downcast::<SimError>() {
                Ok(e) => *e,
                Err(e) => SimError::Observer(e),
            },
        }
    }
}

/// The command-line flag that sets the value of a terrain error.
fn terrain_flag(e: &TerrainError) -> &'static str {
    match e {
        TerrainError::PlateHeight(_) => "--plate-height",
        TerrainError::PlateIndex { .. } => "--plate-index",
        TerrainError::Amplitude(_) | TerrainError::PlateLength(_) | TerrainError::PlateCount(_) => {
            "--amplitude"
        }
    }
}
