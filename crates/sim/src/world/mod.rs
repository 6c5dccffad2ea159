//! The world: the ground, the scene MuJoCo simulates, and the robot as the controller sees it
//! (model index, leg kinematics, link centres of mass, sensing). Nothing here knows about the
//! controller.

pub mod error;
pub mod kinematics;
pub mod link_coms;
pub mod robot;
pub mod scene;
pub mod sensing;
pub mod side;
pub mod terrain;
