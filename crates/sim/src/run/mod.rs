//! One closed-loop walk as a value and a function: [`walk::WalkSpec`] says what to walk
//! (terrain, configuration, variant, model), [`walk::prepare`] checks it and builds the scene,
//! [`walk::PreparedWalk::run`] runs the controller with physics in between, reporting every
//! cycle to a [`walk::WalkObserver`], and sums the run up; [`outcome`] tells how it ended,
//! [`disturbance`] applies external forces, [`tracking`] measures how the walk realised its
//! plan (its step durations included).

pub mod disturbance;
pub mod outcome;
pub mod tracking;
pub mod walk;
