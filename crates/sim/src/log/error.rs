//! The errors of the log layer, [`LogError`]: an MCAP file that cannot be written, a live view
//! that cannot listen or whose pace is out of range, a record that cannot be logged, a value
//! that cannot be encoded. Composed into `crate::SimError` where the layers meet; nothing here
//! knows the command line's exit statuses.

use std::net::SocketAddr;
use std::path::PathBuf;

use crate::config::ConfigError;
use crate::world::error::WorldError;

/// Why a run could not be logged.
#[derive(Debug, thiserror::Error)]
pub enum LogError {
    /// The MCAP file could not be created or written.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The MCAP writer failed (not an I/O error).
    #[error("{path}: MCAP: {reason}")]
    Mcap { path: PathBuf, reason: String },
    /// The live view's server cannot listen on its address (`--live`).
    #[error("--live {addr}: {reason}")]
    LiveView { addr: SocketAddr, reason: String },
    /// The live view's pace (`--rate`, times real time) is not finite or not in `(0, max]`
    /// (`crate::log::live::MAX_RATE`).
    #[error("--rate: must be in (0, {max}], got {rate}")]
    Rate { rate: f64, max: f64 },
    /// A record given to the run log is invalid (non-finite, out of range).
    #[error("run log: {0}")]
    Record(String),
    /// A value could not be encoded (JSON, URDF).
    #[error("encoding {what}: {reason}")]
    Encode { what: &'static str, reason: String },
    /// The walk's configuration could not be encoded for the log's metadata.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The robot model does not fit the log (its model index).
    #[error(transparent)]
    World(#[from] WorldError),
}
