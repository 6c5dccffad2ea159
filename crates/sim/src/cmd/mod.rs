//! The command line: argument definitions ([`cli`]), signal handling ([`signals`]) and one
//! module per command. Commands use the layers below; nothing below imports a command.

pub mod cli;
pub mod config;
pub mod disturbance_flags;
pub mod figures;
pub mod pattern;
pub mod push;
pub mod signals;
pub mod sweep;
pub mod walk;
