//! The command line: argument definitions and one module per command. Commands use the layers
//! below; nothing below imports a command.

pub mod cli;
pub mod figures;
pub mod pattern;
pub mod sweep;
pub mod walk;
