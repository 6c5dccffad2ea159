//! The error type of the `sim` crate and its mapping to exit status.

use std::path::PathBuf;

/// Everything that can go wrong in a `sim` command.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// Bad input from the user: arguments, scenario files, output paths.
    #[error("{0}")]
    BadInput(String),
    /// A scenario file is invalid: `location` is `[section].key` (with the line when known).
    #[error("{path}: {location}: {reason}")]
    Scenario {
        path: PathBuf,
        location: String,
        reason: String,
    },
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
    /// Anything else that stops a run.
    #[error("{0}")]
    Failed(String),
}

impl SimError {
    /// Exit status of the command line: 2 for bad input (including a bad model), 3 for a run that could not complete.
    pub fn exit_status(&self) -> u8 {
        match self {
            SimError::BadInput(_)
            | SimError::Scenario { .. }
            | SimError::ScenarioRun { .. }
            | SimError::Io { .. }
            | SimError::Zmp(_)
            | SimError::Model(_) => 2,
            SimError::Failed(_) => 3,
        }
    }
}
