//! A step up onto a single raised plate (`sim --terrain plate --plate-index 1 --plate-height
//! 0.075`): the right foot's first swing goes from plate 0, level, onto a plate 7.5 cm higher.
//! The controller does not know the plate is there (no terrain map), so only the swing
//! profile's clearance can take the foot over its edge. With the default profile (`[swing]`,
//! clearance 9 cm, descent 0.36 of the swing) the foot passes above the plate and the robot
//! walks; with the profile before it (7 cm, 0.3) the foot meets the plate while it is still
//! rising or travelling, and the robot falls: the cause of most ±70 mm falls,
//! docs/walk-quality.md#the-swing-clearance.
#![forbid(unsafe_code)]

mod common;

use common::plate_walk::plate_walk;
use sim::config::{SwingConfig, WalkConfig};
use sim::run::outcome::Outcome;
use sim::run::walk::{CycleRecord, WalkResult};

/// Height of the raised plate \[m\].
const STEP_UP: f64 = 0.075;

fn step_up_walk(swing: SwingConfig) -> (Vec<CycleRecord>, WalkResult, WalkConfig) {
    let config = WalkConfig {
        swing,
        ..Default::default()
    };
    let (cycles, result) = plate_walk(1, STEP_UP, &config);
    (cycles, result, config)
}

/// The largest vertical force \[N\] on the right sole while it rises and travels in its first
/// swing: from 0.02 s after the lift-off (the sole unloading) to the swing phase where
/// touchdown starts to count (0.6 of the swing, `control::controller`).
fn force_before_the_descent(cycles: &[CycleRecord], config: &WalkConfig) -> f64 {
    let p = &config.plan;
    let window = (p.start + 0.02)..(p.start + 0.6 * p.single_support);
    cycles
        .iter()
        .filter(|c| window.contains(&c.report.tau))
        .map(|c| c.measurement.foot_fz.right)
        .fold(0.0, f64::max)
}

#[test]
fn the_default_swing_clears_a_plate_seven_and_a_half_centimetres_up() {
    let (cycles, result, config) = step_up_walk(SwingConfig::default());
    let force = force_before_the_descent(&cycles, &config);
    println!(
        "default swing: {:?}, {force:.0} N before the descent",
        result.outcome
    );
    assert_eq!(result.outcome, Outcome::Walked);
    assert!(
        force < config.touchdown.force,
        "the swing foot met the plate before its descent: {force:.0} N"
    );
}

#[test]
fn the_previous_swing_meets_that_plate_before_its_descent_and_the_robot_falls() {
    let (cycles, result, config) = step_up_walk(common::SWING_BEFORE);
    let force = force_before_the_descent(&cycles, &config);
    println!(
        "7 cm / 0.3 swing: {:?}, {force:.0} N before the descent",
        result.outcome
    );
    assert!(
        force > config.touchdown.force,
        "the foot did not meet the plate early: {force:.0} N"
    );
    assert!(
        matches!(result.outcome, Outcome::Fell { .. }),
        "{:?}",
        result.outcome
    );
}
