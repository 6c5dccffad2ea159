//! `swing.landing_depth` on level plates (`sim --terrain plate --plate-height 0`): the descent
//! ends below the ground the robot stands on, so every foot meets the ground before its planned
//! touchdown, while it still descends. The foot then rebounds and carries nothing through most
//! of the double support that follows, while the plan moves the reference ZMP onto it: why an
//! early landing costs more than a late one (docs/walk-quality.md#the-landing-depth). Both walks
//! in the stabilised loop (`configs/walk/stabilised.toml`) where that was measured; in the
//! default loop of today the early foot carries nothing in 6 of the 21 cycles.
#![forbid(unsafe_code)]

mod common;

use common::plate_walk::plate_walk;
use sim::config::{SwingConfig, WalkConfig};
use sim::run::walk::CycleRecord;

/// The first swing (the right foot's) of a walk on level plates with `landing_depth` \[m\]:
/// the virtual time of the first cycle in which the right foot carries more than the
/// touchdown force after its lift-off, and the number of cycles of the plan's double support
/// after that swing in which it carries less.
fn first_landing(landing_depth: f64) -> (f64, usize, usize, WalkConfig) {
    let config = WalkConfig {
        swing: SwingConfig {
            landing_depth,
            ..SwingConfig::default()
        },
        ..common::stabilised()
    };
    let (cycles, _) = plate_walk(2, 0.0, &config);
    let p = &config.plan;
    let touchdown = p.start + p.single_support;
    let loaded = |c: &&CycleRecord| c.measurement.foot_fz.right > config.touchdown.force;
    let contact = cycles
        .iter()
        .filter(|c| c.report.tau > p.start + 0.05)
        .find(loaded)
        .map(|c| c.report.tau)
        .unwrap();
    let double: Vec<&CycleRecord> = cycles
        .iter()
        .filter(|c| (touchdown..touchdown + p.double_support).contains(&c.report.tau))
        .collect();
    let unloaded = double.iter().filter(|c| !loaded(c)).count();
    (contact, unloaded, double.len(), config)
}

#[test]
fn without_a_landing_depth_the_foot_lands_at_the_planned_touchdown() {
    let (contact, unloaded, cycles, config) = first_landing(0.0);
    let touchdown = config.plan.start + config.plan.single_support;
    println!(
        "contact at {contact:.3} s, planned {touchdown:.3} s; unloaded {unloaded} of {cycles}"
    );
    assert!(contact > touchdown - 0.01, "contact at {contact:.3} s");
    assert!(unloaded <= cycles / 4, "unloaded {unloaded} of {cycles}");
}

#[test]
fn with_a_landing_depth_the_foot_lands_early_and_rebounds_off_the_ground() {
    let (contact, unloaded, cycles, config) = first_landing(0.02);
    let touchdown = config.plan.start + config.plan.single_support;
    println!(
        "contact at {contact:.3} s, planned {touchdown:.3} s; unloaded {unloaded} of {cycles}"
    );
    assert!(contact < touchdown - 0.04, "contact at {contact:.3} s");
    assert!(unloaded >= cycles / 2, "unloaded {unloaded} of {cycles}");
}
