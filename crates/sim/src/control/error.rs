//! The errors of the control layer, [`ControlError`]: what stops the controller from being
//! built for a robot (its model, the pattern generator's parameters, the footstep plan) or from
//! completing a cycle (a non-finite signal, the leg inverse kinematics). Composed into
//! `crate::SimError` where the layers meet; nothing here knows the command line's exit
//! statuses.

use crate::config::ConfigError;
use crate::world::error::WorldError;
use crate::world::kinematics::IkError;

/// Why the controller could not be built or could not complete a cycle.
#[derive(Debug, thiserror::Error)]
pub enum ControlError {
    /// The footstep plan of a configuration cannot be built ([`ConfigError::BuiltIn`]: the
    /// configuration passed its checks, so this is a programming error).
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The robot model does not fit the controller (link centres of mass, sole geometry).
    #[error(transparent)]
    World(#[from] WorldError),
    /// The pattern generator rejected its parameters or reference tracks (eq. 2-9).
    #[error(transparent)]
    Zmp(#[from] zmp_core::ZmpError),
    /// The leg inverse kinematics refused its input.
    #[error("inverse kinematics: {0}")]
    Ik(#[from] IkError),
    /// A signal of the control loop became NaN or infinite.
    #[error("non-finite {signal} at tau = {tau:.3} s")]
    NonFinite { signal: &'static str, tau: f64 },
}
