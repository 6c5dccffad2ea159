//! The `sim` crate: command-line tools around `zmp-core`.
//!
//! - [`cli`] holds the argument definitions; [`error`] the error type and exit status.
//! - [`pattern_cmd`] runs one axis of the pattern generator offline (`sim pattern`) from a
//!   [`scenario`] file and draws it with [`plot`].
//! - [`walk_cmd`] is the default command: the simulated robot on flat or random terrain.

pub mod cli;
pub mod error;
pub mod pattern_cmd;
pub mod plot;
pub mod scenario;
pub mod walk_cmd;

pub use error::SimError;
