//! The error type of the `sim` crate, one variant per cause, composing the errors of the layers
//! below ([`InputError`] of the input files, [`WorldError`] of the robot model). Only `main`
//! maps them to exit status ([`SimError::exit_status`]): 2 for bad input, 3 for a run that could
//! not complete.

use std::path::PathBuf;

use crate::input::InputError;
use crate::world::error::WorldError;
use crate::world::kinematics::IkError;
use crate::world::terrain::TerrainError;

/// Everything that can go wrong in a `sim` command.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// A command-line flag has a value outside its documented range, or flags conflict.
    #[error("{flag}: {reason}")]
    Flag { flag: String, reason: String },
    /// A TOML input file (scenario or walk configuration) is invalid: `location` is
    /// `[section].key (line L)` when known, or `file`.
    #[error("{path}: {location}: {reason}")]
    InputFile {
        path: PathBuf,
        location: String,
        reason: String,
    },
    /// A `--set section.key=VALUE` override is invalid.
    #[error("--set {key}: {reason}")]
    Override { key: String, reason: String },
    /// The built-in walk configuration is invalid (a programming error, not an input).
    #[error("built-in configuration: {key}: {reason}")]
    Config { key: String, reason: String },
    /// A walk configuration handed to [`crate::run::walk::prepare`] by its caller (a program
    /// using the library, a test) has a key out of its range: bad input, named by the key.
    #[error("configuration: {key}: {reason}")]
    InvalidConfig { key: String, reason: String },
    /// The pattern generator rejected the run a scenario file describes.
    #[error("{path}: {source}")]
    ScenarioRun {
        path: PathBuf,
        #[source]
        source: zmp_core::ZmpError,
    },
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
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
    /// The control period is not a whole number of physics steps.
    #[error(
        "preview.dt: control period {dt} s is not a multiple of the physics timestep {timestep} s"
    )]
    ControlPeriod { dt: f64, timestep: f64 },
    /// A signal of the control loop became NaN or infinite.
    #[error("non-finite {signal} at tau = {tau:.3} s")]
    NonFinite { signal: &'static str, tau: f64 },
    /// The leg inverse kinematics refused its input.
    #[error("inverse kinematics: {0}")]
    Ik(#[from] IkError),
    /// The physics diverged.
    #[error("the simulation diverged at t = {time:.3} s")]
    Diverged { time: f64 },
    /// The MCAP run log could not be written.
    #[error("{path}: MCAP: {reason}")]
    Mcap { path: PathBuf, reason: String },
    /// The live view's server cannot listen on its address (`--live`).
    #[error("--live {addr}: {reason}")]
    LiveView {
        addr: std::net::SocketAddr,
        reason: String,
    },
    /// A record given to the run log is invalid (non-finite, out of range).
    #[error("run log: {0}")]
    LogRecord(String),
    /// A value could not be encoded (JSON, TOML, URDF).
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

    /// Exit status of the command line: 2 for bad input (flags, files, model, output paths),
    /// 3 for a run that could not complete.
    pub fn exit_status(&self) -> u8 {
        match self {
            SimError::Flag { .. }
            | SimError::InputFile { .. }
            | SimError::Override { .. }
            | SimError::InvalidConfig { .. }
            | SimError::ScenarioRun { .. }
            | SimError::Io { .. }
            | SimError::Zmp(_)
            | SimError::Model(_)
            | SimError::Terrain(_)
            | SimError::World(
                WorldError::Input(_)
                | WorldError::Model(_)
                | WorldError::TerrainMarker { .. }
                | WorldError::RobotModel(_)
                | WorldError::ModelOption { .. },
            )
            | SimError::ControlPeriod { .. }
            | SimError::LiveView { .. } => 2,
            SimError::Config { .. }
            | SimError::World(WorldError::ModelAddress(_))
            | SimError::NonFinite { .. }
            | SimError::Ik(_)
            | SimError::Diverged { .. }
            | SimError::Mcap { .. }
            | SimError::LogRecord(_)
            | SimError::Encode { .. }
            | SimError::Plot { .. }
            | SimError::Threads(_) => 3,
            SimError::Interrupted { status } => *status,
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
