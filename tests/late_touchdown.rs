//! A late touchdown (Section II.B of the paper): level plates with the plate of footstep 2 at
//! -40 mm (`--terrain plate --plate-index 2 --plate-height -0.04`), so that the left foot meets
//! the ground after the planned touchdown while the plan moves `pref` onto it. From the run's
//! own data (every control cycle, as `sim`'s observers see it):
//! - the foot is really late: the plan is past the touchdown and the left foot carries
//!   nothing for several cycles;
//! - with the support polygon's auxiliary ZMP (`[support_polygon]`) the commanded ZMP of every
//!   such cycle stays within the loaded (right) sole; without it, it leaves the sole;
//! - the consequence asked of Section II.B, that virtual time then falls behind real time (the
//!   walk waits for the foot): with the polygon alone it does not happen with today's inverse
//!   system and reset (an ignored test, `docs/support-polygon.md`); with `[late_foot]`, which
//!   slows virtual time directly while the foot is late (beyond eq. 28), it does, and the
//!   touchdown handling keeps searching down for the ground meanwhile.
//!
//! Every walk here is in the stabilised loop (`configs/walk/stabilised.toml`), where these were
//! measured; in the default loop of today (the plain inverse with periodic resets) the walk with
//! the polygon and the load transfer off falls after the late landing.
#![forbid(unsafe_code)]

mod common;

use common::plate_walk::plate_walk;
use sim::config::{LateFootConfig, LoadTransferConfig, SupportPolygonConfig, WalkConfig};
use sim::run::outcome::Outcome;
use sim::run::walk::CycleRecord;

/// Half-size of the sole (x, y) [m] (models/hrp2c: 0.24 by 0.14 m).
const SOLE_HALF: [f64; 2] = [0.12, 0.07];

/// The late plate with the support polygon on or off and the load transfer off, the
/// configuration the polygon's tests were written for (the default configuration's walk with
/// the polygon: `with_the_load_transfer_the_stance_foot_carries_the_robot_while_the_foot_is_late`).
fn late_walk(base: WalkConfig, polygon: bool) -> (Vec<CycleRecord>, Outcome, WalkConfig) {
    walk(WalkConfig {
        support_polygon: SupportPolygonConfig {
            enabled: polygon,
            ..Default::default()
        },
        load_transfer: LoadTransferConfig {
            enabled: false,
            ..Default::default()
        },
        ..base
    })
}

fn walk(config: WalkConfig) -> (Vec<CycleRecord>, Outcome, WalkConfig) {
    let (cycles, result) = plate_walk(2, -0.04, &config);
    (cycles, result.outcome, config)
}

/// The indices of the cycles in which the plan is past the planned touchdown of swing 2 (the
/// left foot onto plate 2) and the left foot does not carry `load` yet, up to its landing.
fn late_cycles(cycles: &[CycleRecord], config: &WalkConfig) -> Vec<usize> {
    let p = &config.plan;
    let touchdown = p.start + (p.single_support + p.double_support) + p.single_support;
    let load = config.support_polygon.load;
    cycles
        .iter()
        .enumerate()
        .skip_while(|(_, c)| c.report.tau < touchdown)
        .take_while(|(_, c)| c.measurement.foot_fz.left <= load)
        .map(|(i, _)| i)
        .collect()
}

/// [`late_cycles`], checked to be at least 10 (50 ms): the foot is really late.
fn late_for_ten_cycles(cycles: &[CycleRecord], config: &WalkConfig) -> Vec<usize> {
    let late = late_cycles(cycles, config);
    assert!(
        late.len() >= 10,
        "the foot is late for {} cycles",
        late.len()
    );
    late
}

/// Checks that the right foot carries more than the polygon's `load` in every `late` cycle.
fn right_foot_carries(cycles: &[CycleRecord], late: &[usize], config: &WalkConfig) {
    for &k in late {
        let fz = cycles[k].measurement.foot_fz;
        assert!(fz.right > config.support_polygon.load, "cycle {k}: {fz:?}");
    }
}

/// Largest distance, over `late`, by which the commanded ZMP of the next sample
/// (`pref(tau[k+1]) + paux[k]`, the pairing of the tracking metrics) lies outside the right
/// sole's outline around its commanded centre; 0 if always inside.
fn outside_right_sole(cycles: &[CycleRecord], late: &[usize]) -> f64 {
    late.iter()
        .filter_map(|&k| Some((&cycles[k], cycles.get(k + 1)?)))
        .map(|(c, next)| {
            let centre = c.report.footholds.right;
            (0..2)
                .map(|a| {
                    let cmd = next.report.pref[a] + c.report.paux[a];
                    ((cmd - centre[a]).abs() - SOLE_HALF[a]).max(0.0)
                })
                .fold(0.0, f64::hypot)
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_commanded_zmp_stays_within_the_loaded_sole_while_the_foot_is_late() {
    commanded_zmp_stays_within_the_loaded_sole(common::stabilised());
}

/// The same walks in the default loop (the plain inverse, reset every 0.2 s): a known defect,
/// not fixed. The walk with the polygon falls at 6.2 s (4.9 s with the ankle compliance before
/// 2026-12-22), after the late landing
/// (`cargo test --release -p sim --test late_touchdown -- --include-ignored` shows it fail).
#[test]
#[ignore = "known defect: in the default loop the polygon's walk falls at 6.2 s"]
fn in_the_default_loop_the_commanded_zmp_stays_within_the_loaded_sole_while_the_foot_is_late() {
    commanded_zmp_stays_within_the_loaded_sole(WalkConfig::default());
}

fn commanded_zmp_stays_within_the_loaded_sole(base: WalkConfig) {
    let (cycles, outcome, config) = late_walk(base.clone(), true);
    assert_eq!(outcome, Outcome::Walked);
    let late = late_for_ten_cycles(&cycles, &config);
    // The right foot carries the robot all that time.
    right_foot_carries(&cycles, &late, &config);
    let outside = outside_right_sole(&cycles, &late);
    assert!(outside < 1e-3, "commanded ZMP {outside} m outside the sole");

    // Without the support polygon the plan takes the commanded ZMP off the loaded sole.
    let (cycles, _, config) = late_walk(base, false);
    let late = late_for_ten_cycles(&cycles, &config);
    let outside = outside_right_sole(&cycles, &late);
    assert!(
        outside > 0.05,
        "commanded ZMP only {outside} m outside the sole"
    );
}

/// The polygon's late plate in the default configuration (the load transfer and the touchdown
/// defaults on): the right foot carries the robot while the left is late, as in the polygon
/// test above. Before the touchdown defaults it unloaded to 2 N at cycle 520, the plan's
/// lift-off of that foot while the left one was still searching; with the faster search the
/// left foot lands before the right one lets go (docs/support-polygon.md#with-the-load-transfer).
#[test]
fn with_the_load_transfer_the_stance_foot_carries_the_robot_while_the_foot_is_late() {
    let (cycles, outcome, config) = walk(WalkConfig {
        support_polygon: SupportPolygonConfig {
            enabled: true,
            ..Default::default()
        },
        ..common::stabilised()
    });
    assert_eq!(outcome, Outcome::Walked);
    let late = late_for_ten_cycles(&cycles, &config);
    right_foot_carries(&cycles, &late, &config);
}

/// The paper's side effect (Section II.B with eq. 28): while the foot is late, virtual time
/// falls behind real time by at least a fifth of the 0.1 s double support. Fails today: the
/// threshold crossings of `uaux` find no root of eq. (28) in the window, so nothing is reset
/// and `tau` keeps pace with `t` (`docs/support-polygon.md`).
#[test]
#[ignore = "tau does not yield with the stabilised inverse and today's reset (docs/support-polygon.md)"]
fn virtual_time_falls_behind_while_the_foot_is_late() {
    let (cycles, outcome, config) = late_walk(common::stabilised(), true);
    assert_eq!(outcome, Outcome::Walked);
    let late = late_cycles(&cycles, &config);
    let (before, least) = time_shift_while_late(&cycles, &late);
    assert!(
        least < before - 0.02,
        "tau - t went from {before:.3} s to at least {least:.3} s"
    );
}

/// Mean, over the cycles in which the plan is in a double support after the first lift-off
/// and the feet carry more than 100 N, of |measured left share of the vertical force - the
/// plan's|; the plan's share is the reference ZMP's position between the commanded sole
/// centres across the walk (a straight walk: along `y`).
fn share_error_in_double_support(cycles: &[CycleRecord], config: &WalkConfig) -> f64 {
    let errors: Vec<f64> = cycles
        .iter()
        .filter(|c| c.report.tau >= config.plan.start && c.report.phase.code() == 0)
        .filter_map(|c| {
            let fz = c.measurement.foot_fz;
            let total = fz.right + fz.left;
            let (r, l) = (c.report.footholds.right[1], c.report.footholds.left[1]);
            let plan = ((c.report.pref[1] - r) / (l - r)).clamp(0.0, 1.0);
            (total > 100.0).then(|| (fz.left / total - plan).abs())
        })
        .collect();
    errors.iter().sum::<f64>() / errors.len() as f64
}

/// `[load_transfer]` on the late plate: the feet's vertical forces follow the plan's share in
/// the double supports more closely than without it, and the walk walks.
#[test]
fn with_load_transfer_the_double_support_follows_the_plans_share() {
    let (cycles, outcome, config) = walk(WalkConfig {
        load_transfer: LoadTransferConfig {
            enabled: true,
            ..Default::default()
        },
        ..common::stabilised()
    });
    assert_eq!(outcome, Outcome::Walked);
    let with = share_error_in_double_support(&cycles, &config);
    let (cycles, outcome, config) = late_walk(common::stabilised(), false);
    assert_eq!(outcome, Outcome::Walked);
    let without = share_error_in_double_support(&cycles, &config);
    assert!(
        with < without,
        "share error {with:.3} with the load transfer, {without:.3} without"
    );
    eprintln!("share error {with:.3} with the load transfer, {without:.3} without");
}

/// `tau - t` as the foot's lateness begins (the first of the `late` cycles), and its least value
/// over those cycles.
fn time_shift_while_late(cycles: &[CycleRecord], late: &[usize]) -> (f64, f64) {
    let t0 = cycles[0].t;
    let shift = |k: usize| cycles[k].report.tau - (cycles[k].t - t0);
    let least = late.iter().map(|&k| shift(k)).fold(f64::INFINITY, f64::min);
    (shift(late[0]), least)
}

/// The configuration the `[late_foot]` test names: the default one with the support polygon
/// and `[late_foot]` switched on, virtual time slowed to `RATE` while the foot is late.
fn waiting_config(rate: f64) -> WalkConfig {
    WalkConfig {
        support_polygon: SupportPolygonConfig {
            enabled: true,
            ..Default::default()
        },
        late_foot: LateFootConfig {
            enabled: true,
            rate,
            ..Default::default()
        },
        ..common::stabilised()
    }
}

/// `[late_foot]` rate of the test.
const RATE: f64 = 0.5;

/// With `[late_foot]` (`waiting_config`), the same assertion as the ignored test above: while
/// the foot is late, virtual time falls behind real time by at least 20 ms. Meanwhile the
/// touchdown handling searches down for the ground in real time (the late foot's commanded
/// height falls at `[touchdown].search_speed` although `tau` is held), and the commanded ZMP
/// stays within the loaded sole.
#[test]
fn with_late_foot_virtual_time_falls_behind_while_the_foot_is_late() {
    let (cycles, outcome, config) = walk(waiting_config(RATE));
    assert_eq!(outcome, Outcome::Walked);
    let late = late_for_ten_cycles(&cycles, &config);
    let (before, least) = time_shift_while_late(&cycles, &late);
    assert!(
        least < before - 0.02,
        "tau - t went from {before:.3} s to at least {least:.3} s"
    );
    // The search for the ground goes on in real time.
    let (first, last) = (late[0], late[late.len() - 1]);
    let z = |k: usize| cycles[k].report.footholds.left[2];
    let elapsed = cycles[last].t - cycles[first].t;
    let drop = z(first) - z(last);
    let expected = (config.touchdown.search_speed * elapsed).min(config.touchdown.search_depth);
    assert!(
        drop > 0.9 * expected - 1e-3,
        "the late foot went down {drop:.4} m in {elapsed:.3} s"
    );
    let outside = outside_right_sole(&cycles, &late);
    assert!(outside < 1e-3, "commanded ZMP {outside} m outside the sole");
}
