//! The `sim` crate: the closed-loop humanoid simulator around `zmp-core`, and the offline tools.
//!
//! Layers, each using only those above it in this list:
//! - [`error`]: [`SimError`], the top of the errors, composing each layer's own
//!   ([`config::ConfigError`], [`world::error::WorldError`], [`control::ControlError`],
//!   [`log::LogError`], [`input::InputError`]); only the `sim` binary maps it to exit statuses;
//! - [`config`]: the walk configuration (every gain of the walk, from a TOML file or the
//!   built-in defaults); [`fsutil`]: output files that never appear half-written; [`input`]: an
//!   input file that cannot be read (under everything);
//! - [`world`]: terrain, the MuJoCo scene, the robot's model index, leg kinematics, link
//!   centres of mass, sensing;
//! - [`control`]: footstep plan, swing, compliance and the controller cycle (eq. 29 and the
//!   pattern generator of `zmp-core`);
//! - [`run`]: one walk as a value ([`run::walk::WalkSpec`]) and the function that runs it with an
//!   observer, fall detection and the summary numbers;
//! - [`log`]: the MCAP run log for Foxglove, fed by a walk observer;
//! - [`offline`] and [`plot`]: one-axis pattern runs from scenario files, and PNG plots;
//! - [`study`]: many walks as one study (a sweep): its definition, grid, parallel executor,
//!   statistics, tables, journal, merge and resume;
//! - [`cmd`]: the command line (walk, `pattern`, `sweep`, `figures`, `config`).

#![forbid(unsafe_code)]

pub mod cmd;
pub mod config;

pub mod control;
pub mod error;
pub mod fsutil;
pub mod input;
pub mod log;
pub mod offline;
pub mod plot;
pub mod run;
pub mod study;
pub mod toml_input;
pub mod world;

pub use error::SimError;
