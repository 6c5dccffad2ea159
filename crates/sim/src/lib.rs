//! The `sim` crate: command-line tools around `zmp-core`.
//!
//! - [`cli`] holds the argument definitions; [`error`] the error type and exit status.
//! - [`pattern_cmd`] runs one axis of the pattern generator offline (`sim pattern`).
//! - [`walk_cmd`] is the default command: the simulated robot on flat or random terrain.
//! - [`terrain`] describes the ground (flat or random plates); [`scene`] puts it under the robot
//!   model and loads the scene with MuJoCo.

pub mod cli;
pub mod error;
pub mod pattern_cmd;
pub mod scene;
pub mod terrain;
pub mod walk_cmd;

pub use error::SimError;
