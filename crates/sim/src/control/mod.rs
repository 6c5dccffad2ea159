//! The walking controller of docs/method.md#closed-loop: the footstep plan on virtual time, swing and
//! touchdown, foot compliance, and the cycle that combines them with eq. (29) and the pattern
//! generator. It reads the world through [`crate::world`] and is configured by
//! [`crate::config::WalkConfig`]. Its errors are [`ControlError`] (in [`error`]).

pub mod compliance;
pub mod controller;
pub mod error;
pub mod force_compensation;
pub mod gait;
pub mod load_transfer;
pub mod multibody;
pub mod online_correction;
pub mod steering;
pub mod support_height;
pub mod support_polygon;
pub mod swing;

pub use error::ControlError;
