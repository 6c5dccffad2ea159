//! The errors of the world layer: a robot model that cannot be read, compiled or used, composed
//! into [`crate::SimError`] where the layers meet. Nothing here knows the command line or exit
//! statuses.

use crate::input::InputError;

/// A robot model (and the scene built from it) that cannot be read, compiled or used.
#[derive(Debug, thiserror::Error)]
pub enum WorldError {
    /// The model file cannot be read.
    #[error(transparent)]
    Input(#[from] InputError),
    /// MuJoCo rejected the model, or the model lacks an object the simulation needs.
    #[error(transparent)]
    Model(#[from] mujoco::MjError),
    /// The robot model does not have exactly one terrain marker.
    #[error("the robot model must contain the marker {marker} exactly once (found {found})")]
    TerrainMarker { marker: &'static str, found: usize },
    /// The robot model does not fit the controller (e.g. its soles are not boxes).
    #[error("robot model: {0}")]
    RobotModel(String),
    /// A physics option of the robot model (`<option>`) is out of its documented bound
    /// ([`crate::world::scene::check_options`]); `model` is `--model PATH` or the built-in one.
    #[error("{model}: <option {option}>: {reason}")]
    ModelOption {
        model: String,
        option: &'static str,
        reason: String,
    },
    /// MuJoCo gave a negative or out-of-range address for an object of the model.
    #[error("bad model address {0}")]
    ModelAddress(i32),
}
