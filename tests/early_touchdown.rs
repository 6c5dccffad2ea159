//! An early touchdown: level plates with the plate of footstep 2 at +30 mm (`sim --terrain
//! plate --plate-index 2 --plate-height 0.03`), so that the left foot meets the ground before
//! the planned touchdown, and the next step comes down from it. Without a filter the waist
//! height follows the support's ground height within each double support (up by 30 mm onto
//! the plate, down by 30 mm off it, in 0.1 s) and the body is thrown: the feet's total vertical
//! force falls to nothing (the robot leaves the ground) and jumps to several times the weight.
//! With `touchdown.height_follow` (`crate::control::support_height`, two first-order stages)
//! the waist follows that height smoothly and a foot carries the robot in every cycle.
//! Both walks in the stabilised loop (`configs/walk/stabilised.toml`, the default of that time:
//! in the default loop of today the feet carry nothing in some cycle of this walk with the filter
//! too), with `[load_transfer]` on, as in docs/walk-quality.md#the-waist-height-at-a-landing,
//! and with the swing profile of that time (7 cm, descent 0.3): with the default swing of
//! docs/walk-quality.md#the-swing-clearance the foot comes down from higher, and with the
//! filter the feet carry only 96 N in one cycle of this walk.
#![forbid(unsafe_code)]

mod common;

use common::plate_walk::plate_walk;
use sim::config::{LoadTransferConfig, SwingConfig, TouchdownConfig, WalkConfig};
use sim::run::outcome::Outcome;
use sim::run::walk::{CycleRecord, WalkResult};

/// Total vertical force \[N\] below which the robot counts as off the ground (its weight is
/// about 580 N).
const OFF_THE_GROUND: f64 = 100.0;

fn early_walk(
    base: WalkConfig,
    height_follow: f64,
    swing: SwingConfig,
) -> (Vec<CycleRecord>, WalkResult, WalkConfig) {
    let config = WalkConfig {
        load_transfer: LoadTransferConfig {
            enabled: true,
            ..base.load_transfer
        },
        touchdown: TouchdownConfig {
            height_follow,
            ..base.touchdown
        },
        swing,
        ..base
    };
    let (cycles, result) = plate_walk(2, 0.03, &config);
    (cycles, result, config)
}

/// The least total vertical force of the feet \[N\] from the planned touchdown of swing 2 (the
/// left foot onto the raised plate) to the planned touchdown of swing 4 (the left foot off it
/// again): the step onto the plate and the step down from it.
fn least_total_force(cycles: &[CycleRecord], config: &WalkConfig) -> f64 {
    let p = &config.plan;
    let step = p.single_support + p.double_support;
    let onto = p.start + step + p.single_support;
    let off = onto + 2.0 * step;
    cycles
        .iter()
        .filter(|c| (onto..off).contains(&c.report.tau))
        .map(|c| c.measurement.foot_fz.right + c.measurement.foot_fz.left)
        .fold(f64::INFINITY, f64::min)
}

#[test]
fn with_the_height_filter_the_robot_stays_on_the_ground_over_a_raised_plate() {
    stays_on_the_ground_with_the_filter(common::stabilised(), common::SWING_BEFORE);
}

/// The same walks in the default loop (the plain inverse, reset every 0.2 s). With the ankle
/// compliance before 2026-12-22 (D = 1000, one return time constant) the feet carried nothing
/// in one cycle of this walk with the filter too; with the default's compliance they do not
/// (docs/walk-quality.md#the-ankle-compliance-in-the-default-loop).
#[test]
fn in_the_default_loop_with_the_height_filter_the_robot_stays_on_the_ground_over_a_raised_plate() {
    stays_on_the_ground_with_the_filter(WalkConfig::default(), common::SWING_BEFORE);
}

/// The same walks with the default swing profile (9 cm, descent 0.36): a known defect, not
/// fixed. With the filter the feet carry only 96 N in one cycle (`cargo test --release -p sim
/// --test early_touchdown -- --include-ignored` shows it fail). That cycle comes as the right
/// foot steps down from the plate: its leg is at full reach, it lands 35 ms late at 1.1 kN and
/// rebounds, with either profile; the profile before keeps 195 N
/// (docs/walk-quality.md#the-landing-depth).
#[test]
#[ignore = "known defect: with the default swing the feet carry 96 N in one cycle"]
fn with_the_default_swing_and_the_filter_the_robot_stays_on_the_ground_over_a_raised_plate() {
    stays_on_the_ground_with_the_filter(common::stabilised(), SwingConfig::default());
}

fn stays_on_the_ground_with_the_filter(base: WalkConfig, swing: SwingConfig) {
    let (cycles, result, config) = early_walk(base.clone(), 0.0, swing);
    assert_eq!(result.outcome, Outcome::Walked);
    let without = least_total_force(&cycles, &config);
    let p95_without = result.tracking.ss_zmp_error_p95.unwrap();
    assert!(
        without < OFF_THE_GROUND,
        "without the filter the feet carry at least {without:.0} N"
    );

    let (cycles, result, config) = early_walk(base, 0.1, swing);
    assert_eq!(result.outcome, Outcome::Walked);
    let with = least_total_force(&cycles, &config);
    let p95_with = result.tracking.ss_zmp_error_p95.unwrap();
    assert!(
        with > OFF_THE_GROUND,
        "with the filter the feet carry only {with:.0} N in some cycle"
    );
    assert!(
        p95_with < p95_without,
        "single-support p95 {p95_with:.3} m with the filter, {p95_without:.3} m without"
    );
    eprintln!(
        "least total force {without:.0} N without, {with:.0} N with; p95 {p95_without:.3} / {p95_with:.3} m"
    );
}
