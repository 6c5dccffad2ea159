//! Run logs: an MCAP writer for Foxglove and the observer that feeds it from a walk.

pub mod mcap_writer;
pub mod walk_log;
