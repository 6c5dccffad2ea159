//! The `sim` crate: the closed-loop humanoid simulator around `zmp-core`, and the offline tools.
//!
//! The world: [`terrain`] describes the ground (flat or random plates); [`scene`] puts it under
//! the robot model and loads the scene with MuJoCo; [`robot`] resolves the robot's joints,
//! feet and sensors once.
//!
//! The controller: [`gait`] is the footstep plan, support phase and reference ZMP on virtual
//! time; [`swing`] the swing-foot profile; [`kinematics`] the leg forward and closed-form
//! inverse kinematics; [`compliance`] the foot compliance (ankle damping and foot force
//! difference control); [`sensing`] measures the ZMP, foot forces and body lean; [`controller`]
//! combines them with eq. (29) and the pattern generator every 5 ms; [`walk`] runs the
//! closed loop with fall detection and sums it up; [`tracking`] judges how well it realised
//! its ZMP plan (SPEC section 7); [`multibody`] computes the ZMP of a whole-body motion;
//! [`run_log`] writes a run to an MCAP file for Foxglove (poses, geometry, terrain, markers,
//! state, events), and [`walk_log`] feeds it from a walk.
//!
//! The command line: [`cli`] holds the argument definitions, [`error`] the error type and exit
//! status; [`pattern_cmd`] runs one axis offline (`sim pattern`) from a [`scenario`] file and
//! draws it with [`plot`]; [`walk_cmd`] is the default command, a walk on flat or random terrain;
//! [`sweep`] runs many walks in parallel and tabulates success rates (`sim sweep`); [`figures`]
//! regenerates the paper's figures from this code (`sim figures`).

pub mod cli;
pub mod compliance;
pub mod controller;
pub mod error;
pub mod figures;
pub mod gait;
pub mod kinematics;
pub mod multibody;
pub mod pattern_cmd;
pub mod plot;
pub mod robot;
pub mod run_log;
pub mod scenario;
pub mod scene;
pub mod sensing;
pub mod sweep;
pub mod swing;
pub mod terrain;
pub mod tracking;
pub mod walk;
pub mod walk_cmd;
pub mod walk_log;

pub use error::SimError;
