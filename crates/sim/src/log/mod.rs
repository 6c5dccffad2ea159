//! Run logs: a writer of Foxglove data to an MCAP file and a live view ([`mcap_writer`],
//! [`live`]) and the observer that feeds it from a walk ([`walk_log`]). The writer's parts: the
//! message types (`foxglove`) and their JSON schemas (`schemas`), the scene entities
//! (`scene`), the URDF export (`urdf`) and frame poses (`frames`).

mod foxglove;
mod frames;
pub mod live;
pub mod mcap_writer;
mod scene;
mod schemas;
mod urdf;
pub mod walk_log;
