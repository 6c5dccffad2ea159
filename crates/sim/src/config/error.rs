//! The errors of the configuration layer, [`ConfigError`]: a walk configuration that is not
//! valid, named where it was given (a file and its line, a `--set` override, a key implied by
//! another, a caller's value, the built-in defaults), and a control period that does not fit
//! the model's timestep. An input file that cannot be read is the crate's [`InputError`].
//! Composed into `crate::SimError` where the layers meet; nothing here knows the command line's
//! exit statuses.

use crate::input::InputError;

/// A walk configuration (or a file of it: footsteps, velocity commands) that is not valid.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// A configuration, footstep or command file cannot be read, or a key of it is invalid
    /// ([`InputError::InputFile`] names `[section].key (line L)`).
    #[error(transparent)]
    Input(#[from] InputError),
    /// A `--set section.key=VALUE` override is invalid.
    #[error("--set {key}: {reason}")]
    Override { key: String, reason: String },
    /// A key out of its range that was not given itself, because of another key that was
    /// (`push.step` beyond a `plan.steps` given): bad input, named by the key.
    #[error("{key}: {reason}")]
    Implied { key: String, reason: String },
    /// The built-in walk configuration is invalid (a programming error, not an input).
    #[error("built-in configuration: {key}: {reason}")]
    BuiltIn { key: String, reason: String },
    /// A walk configuration handed to [`crate::run::walk::prepare`] by its caller (a program
    /// using the library, a test) has a key out of its range: bad input, named by the key.
    #[error("configuration: {key}: {reason}")]
    Invalid { key: String, reason: String },
    /// The control period (`preview.dt`) is not a whole number of the model's physics steps.
    #[error(
        "preview.dt: control period {dt} s is not a multiple of the physics timestep {timestep} s"
    )]
    ControlPeriod { dt: f64, timestep: f64 },
    /// The configuration could not be encoded as TOML.
    #[error("encoding {what}: {reason}")]
    Encode { what: &'static str, reason: String },
}
