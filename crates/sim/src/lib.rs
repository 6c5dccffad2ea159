//! The `sim` crate: command-line tools around `zmp-core`.
//!
//! - [`kinematics`]: leg forward kinematics and closed-form inverse kinematics.
//! - [`gait`]: the footstep plan, support phase and reference ZMP on virtual time.
//! - [`swing`]: the swing-foot horizontal and height profile over a step.
//! - [`cli`] holds the argument definitions; [`error`] the error type and exit status.
//! - [`pattern_cmd`] runs one axis of the pattern generator offline (`sim pattern`).
//! - [`walk_cmd`] is the default command: the simulated robot on flat or random terrain.
//! - [`terrain`] describes the ground (flat or random plates).
//! - [`run_log`] writes a run to an MCAP file for Foxglove (poses, markers, state, events).

pub mod cli;
pub mod error;
pub mod gait;
pub mod kinematics;
pub mod pattern_cmd;
pub mod run_log;
pub mod swing;
pub mod terrain;
pub mod walk_cmd;

pub use error::SimError;
