//! The `sim` crate: command-line tools around `zmp-core`.
//!
//! - [`kinematics`]: leg forward kinematics and closed-form inverse kinematics.
//! - [`gait`]: the footstep plan, support phase and reference ZMP on virtual time.
//! - [`swing`]: the swing-foot horizontal and height profile over a step.
//! - [`cli`] holds the argument definitions; [`error`] the error type and exit status.
//! - [`pattern_cmd`] runs one axis of the pattern generator offline (`sim pattern`).
//! - [`walk_cmd`] is the default command: the simulated robot on flat or random terrain.
//! - [`terrain`] describes the ground (flat or random plates).

pub mod cli;
pub mod error;
pub mod gait;
pub mod kinematics;
pub mod pattern_cmd;
pub mod swing;
pub mod terrain;
pub mod walk_cmd;

pub use error::SimError;
