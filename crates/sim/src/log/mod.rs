//! Run logs, in layers. At the bottom the record of a run ([`record`]: the state of a cycle, its
//! fields, the events). Above it the sinks: a writer of Foxglove data to an MCAP file and a live
//! view ([`mcap_writer`], [`live`], with the velocity commands its clients publish,
//! [`teleop`]); the writer's parts are the message types (`foxglove`) and
//! their JSON schemas (`schemas`), the scene entities (`scene`), the URDF export (`urdf`) and
//! the frames (`frames`). On top the observer that fills the record from a walk and feeds the
//! writer ([`walk_log`]). Each module imports only modules below it. The layer's errors are
//! [`LogError`] (in [`error`], beside the record at the bottom).

pub mod error;
mod foxglove;
mod frames;
pub mod live;
pub mod mcap_writer;
pub mod record;
mod scene;
mod schemas;
pub mod teleop;
mod urdf;
pub mod walk_log;

pub use error::LogError;
