//! Offline pattern runs (no physics): scenario files for one axis of the pattern generator
//! ([`scenario`]), and the run with its CSV, summary and figure ([`pattern`]).

pub mod pattern;
pub mod scenario;
