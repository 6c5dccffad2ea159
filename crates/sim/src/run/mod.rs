//! One closed-loop walk as a value and a function: [`walk::WalkSpec`] says what to walk,
//! [`walk::run`] builds the scene, runs the controller with physics in between, tests for
//! falls and sums the run up, reporting every cycle to a [`walk::WalkObserver`].

pub mod walk;
