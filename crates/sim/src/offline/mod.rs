//! Offline pattern runs (no physics): scenario files for one axis of the pattern generator.

pub mod scenario;
