//! External force (docs/external-force.md): the estimator of the controller follows a known
//! applied force within a stated error after a stated delay, standing and walking, and stays
//! near zero without a force on flat ground and on plates; a push is
//! applied as configured (impulse `M dv`, inward and outward resolved from the supporting foot,
//! start and end on `/events`, the force on `/state`, an arrow in `/markers` only while it
//! acts); bad values are refused before any work (exit status 2, one line naming the key); a
//! sustained force with Section II.A through the preview reference keeps the centre of pressure
//! off the sole edges (the target), and with the plain inverse and a share of it
//! through `paux` it also changes the walking speed with the force.
//!
//! The bounds come from the estimator's design (a first-order low-pass filter with the default
//! time constant T = 50 ms behind a second difference one control period dt = 5 ms late) and
//! from the physics of the walk (touchdown impacts sampled at 200 Hz), measured first:
//! - standing, 40 N step: the estimate reaches 63 % of the step 55-60 ms after it (T + dt; bound
//!   [T, T + 4 dt]); from 0.25 s after it the error stays below 1 N (the filter leaves
//!   40 N x 0.909^48 = 0.4 N; measured 0.10 N from 0.3 s); before it below 1 N (measured 0.02 N);
//! - walking, 40 N step along x and along y at 2 s of a 10-step walk: over the rest of the plan
//!   from 0.25 s after the step, the median error is below 2 N (5 % of the step; measured
//!   0.4 N) and the 95th percentile below 12 N (30 %; measured 5.8 N along x, 3.7 N along y:
//!   the cycles after a touchdown; 7.7 N and 6.2 N before the foot forces were sampled at
//!   every physics step).
#![forbid(unsafe_code)]

mod common;

use common::sim_in as sim;
use std::sync::atomic::AtomicBool;

use mujoco::Data;
use serde_json::Value;
use sim::config::file;
use sim::run::disturbance::ForceEvent;
use sim::run::walk::{
    prepare, CycleRecord, ObserverError, TerrainSpec, WalkEvent, WalkObserver, WalkResult, WalkSpec,
};

/// Control period [s].
const DT: f64 = 0.005;
/// Time since the controller started at which the test force steps on [s].
const STEP_AT: f64 = 2.0;
/// The force step [N].
const STEP_FORCE: f64 = 40.0;

/// Per cycle: (time since the controller started, applied force, estimate), and the cycles'
/// simulation times.
#[derive(Default)]
struct Forces {
    t0: Option<f64>,
    samples: Vec<(f64, [f64; 2], [f64; 2])>,
    times: Vec<f64>,
    events: Vec<(f64, WalkEvent)>,
}

impl WalkObserver for Forces {
    fn cycle(&mut self, _: &Data, r: &CycleRecord) -> Result<(), ObserverError> {
        let t0 = *self.t0.get_or_insert(r.t);
        let f = r.measurement.applied_force;
        self.samples
            .push((r.t - t0, [f[0], f[1]], r.report.force_estimate));
        self.times.push(r.t);
        Ok(())
    }
    fn event(&mut self, t: f64, event: &WalkEvent) -> Result<(), ObserverError> {
        self.events.push((t, *event));
        Ok(())
    }
}

/// `configs/walk/stabilised.toml`: the stabilised loop, the default when the tests that use it
/// were measured.
fn stabilised() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/walk/stabilised.toml")
}

/// Walks flat ground with `overrides` (`--set` form) and records the forces.
fn walk(overrides: &[&str]) -> (WalkResult, Forces) {
    walk_on(TerrainSpec::Flat, overrides)
}

/// [`walk`] on `terrain`.
fn walk_on(terrain: TerrainSpec, overrides: &[&str]) -> (WalkResult, Forces) {
    walk_config(terrain, None, overrides)
}

/// [`walk_on`] from the configuration file `config` (the built-in configuration if `None`).
fn walk_config(
    terrain: TerrainSpec,
    config: Option<&std::path::Path>,
    overrides: &[&str],
) -> (WalkResult, Forces) {
    let sets: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let config = file::load(config, &sets).unwrap();
    let walk = prepare(&WalkSpec {
        terrain,
        config,
        variant: sim::config::Variant::Tau,
        model: Default::default(),
    })
    .unwrap();
    let mut forces = Forces::default();
    let report = walk.run(&mut forces, &AtomicBool::new(false)).unwrap();
    (report, forces)
}

/// The errors `|estimate - applied|` along `axis` for the samples in `[from, to)`.
fn errors(forces: &Forces, axis: usize, from: f64, to: f64) -> Vec<f64> {
    let mut e: Vec<f64> = forces
        .samples
        .iter()
        .filter(|(t, _, _)| (from..to).contains(t))
        .map(|(_, f, est)| (est[axis] - f[axis]).abs())
        .collect();
    e.sort_by(f64::total_cmp);
    e
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((q * (sorted.len() - 1) as f64).round() as usize).min(sorted.len() - 1)]
}

fn step_overrides(axis: usize) -> Vec<String> {
    let force = if axis == 0 {
        format!("[{STEP_FORCE}, 0]")
    } else {
        format!("[0, {STEP_FORCE}]")
    };
    vec![
        "external_force.enabled=true".into(),
        format!("external_force.start={STEP_AT}"),
        format!("external_force.force={force}"),
    ]
}

#[test]
fn the_estimate_follows_a_step_force_on_the_standing_robot() {
    // One step, with the robot standing until 6 s: the force acts on the standing robot.
    let mut sets = step_overrides(0);
    sets.extend(["plan.steps=1".into(), "plan.start=6".into()]);
    let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
    let (report, forces) = walk(&sets);
    assert_eq!(report.outcome.name(), "walked");
    let before = errors(&forces, 0, 0.2, STEP_AT);
    assert!(
        before[before.len() - 1] < 1.0,
        "before the step: {before:?}"
    );
    let rise = forces
        .samples
        .iter()
        .find(|(t, _, est)| *t >= STEP_AT && est[0] >= 0.63 * STEP_FORCE)
        .map(|(t, _, _)| t - STEP_AT)
        .unwrap();
    assert!(
        (0.05..=0.05 + 4.0 * DT + 1e-9).contains(&rise),
        "63 % after {rise} s"
    );
    let after = errors(&forces, 0, STEP_AT + 0.25, 5.5);
    assert!(after.len() > 500);
    assert!(
        after[after.len() - 1] < 1.0,
        "max error {}",
        after[after.len() - 1]
    );
    // Nothing appears on the other axis.
    let cross = errors(&forces, 1, STEP_AT, 5.5);
    assert!(
        cross[cross.len() - 1] < 1.0,
        "cross-axis {}",
        cross[cross.len() - 1]
    );
}

#[test]
fn the_estimate_follows_a_step_force_on_the_walking_robot() {
    for axis in [0, 1] {
        let sets = step_overrides(axis);
        let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
        let (report, forces) = walk(&sets);
        assert_eq!(report.outcome.name(), "walked", "axis {axis}");
        // From 0.25 s after the step to the end of the plan (9 s of control).
        let after = errors(&forces, axis, STEP_AT + 0.25, 8.0);
        let (median, p95) = (quantile(&after, 0.5), quantile(&after, 0.95));
        assert!(median < 2.0, "axis {axis}: median {median}");
        assert!(p95 < 12.0, "axis {axis}: p95 {p95}");
        // The summary's statistics see the same cycles.
        let summary = report.disturbance.estimate_error_median.unwrap();
        assert!(summary < 2.0, "summary median {summary}");
    }
}

#[test]
fn the_estimate_stays_near_zero_without_a_force_on_flat_ground_and_plates() {
    // No force acts: the estimate is the estimator's error. Flat ground, and plates of
    // +-30 mm whose touchdowns come early or late: median below 1 N, 95th percentile below
    // 12 N (the walking bound above; measured flat 0.2 / 2.4 N, plates seeds 0-2 at most
    // 0.33 / 9.2 N, `disturbance.estimate_error_*` of the summary; before the per-physics-step
    // ground force and the settling gate the seed-1 plates walk reached a p95 of 30 N, peaks
    // of 266 N).
    let mut terrains = vec![TerrainSpec::Flat];
    terrains.extend((0..3).map(|seed| TerrainSpec::Random {
        seed,
        amplitude: 0.03,
    }));
    for terrain in terrains {
        let name = format!("{terrain:?}");
        let (report, forces) = walk_on(terrain, &[]);
        assert_eq!(report.outcome.name(), "walked", "{name}");
        for axis in [0, 1] {
            let e = errors(&forces, axis, 0.3, 8.0);
            let (median, p95) = (quantile(&e, 0.5), quantile(&e, 0.95));
            assert!(median < 1.0, "{name} axis {axis}: median {median}");
            assert!(p95 < 12.0, "{name} axis {axis}: p95 {p95}");
        }
        let summary = report.disturbance.estimate_error_p95.unwrap();
        assert!(summary < 12.0, "{name}: summary p95 {summary}");
    }
}

#[test]
fn a_push_gives_its_impulse_in_the_resolved_direction() {
    // Inward in the single support of step 3: the right foot swings (odd steps), the left
    // supports, so inward is -y; 0.15 m/s for 58 kg is 8.7 N s.
    let (report, forces) = walk(&[
        "push.enabled=true",
        "push.direction=inward",
        "push.step=3",
        "push.phase=0.5",
        "push.magnitude=0.15",
    ]);
    let push = report.disturbance.push.expect("push recorded");
    assert!(push.applied);
    assert_eq!(push.direction_xy, Some([0.0, -1.0]));
    let mass = report.disturbance.robot_mass;
    assert!((mass - 58.0).abs() < 0.01, "{mass}");
    assert!((push.impulse - 0.15 * mass).abs() < 1e-9);
    assert!((push.applied_impulse[1] + 0.15 * mass).abs() < 1e-6);
    assert_eq!(push.applied_impulse[0], 0.0);
    // 0.1 s from the planned virtual time 1 + 2 x 0.8 + 0.35 = 2.95 s.
    let start = push.start_tau.unwrap();
    assert!((start - 2.95).abs() <= DT, "{start}");
    let (t0, t1) = (push.start_time.unwrap(), push.end_time.unwrap());
    assert!((t1 - t0 - 0.1).abs() < 1e-9);
    // Its start and end as events, at those times.
    let starts: Vec<_> = forces
        .events
        .iter()
        .filter(|(_, e)| matches!(e, WalkEvent::Force(ForceEvent::Start { .. })))
        .collect();
    assert_eq!(starts.len(), 1);
    assert_eq!(starts[0].0, t0);
    assert!(forces
        .events
        .iter()
        .any(|(t, e)| *t == t1 && matches!(e, WalkEvent::Force(ForceEvent::End { .. }))));
    // The sensed force is the push in the cycles after its physics steps, zero otherwise (a
    // cycle measures the force of the physics step before it).
    let f = 0.15 * mass / 0.1;
    let mut acting_cycles = 0;
    for (t, (_, applied, _)) in forces.times.iter().zip(&forces.samples) {
        let acting = *t > t0 + 1e-6 && *t <= t1 + 1e-6;
        acting_cycles += usize::from(acting);
        let want = if acting { -f } else { 0.0 };
        assert!((applied[1] - want).abs() < 1e-6, "t {t}: {applied:?}");
    }
    assert_eq!(acting_cycles, 20);
}

#[test]
fn bad_values_are_refused_before_any_work_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("c.toml");
    std::fs::write(&config, "[push]\nenabled = true\nduration = 2\n").unwrap();
    let config = config.to_str().unwrap();
    for (args, needle) in [
        (vec!["--set", "push.duration=0"], "push.duration"),
        (vec!["--set", "push.magnitude=-1"], "push.magnitude"),
        (vec!["--set", "push.direction=sideways"], "push.direction"),
        (
            vec!["--set", "external_force.force=[1e4, 0]"],
            "external_force.force",
        ),
        (
            vec!["--set", "external_force.profile=[[1, 0, 0], [0.5, 1, 1]]"],
            "external_force.profile",
        ),
        (
            vec!["--set", "force_compensation.time_constant=0"],
            "force_compensation.time_constant",
        ),
        (
            vec!["--set", "force_compensation.mode=guess"],
            "force_compensation.mode",
        ),
        (
            vec!["--set", "force_compensation.path=sideways"],
            "force_compensation.path",
        ),
        (
            vec!["--set", "force_compensation.auxiliary_share=1.5"],
            "force_compensation.auxiliary_share",
        ),
        (vec!["--config", config], "[push].duration (line 3)"),
        (
            vec!["--push", "forward:0.3@step11:0.5"],
            "--push: push.step",
        ),
        (vec!["--push", "up:0.3"], "--push: unknown direction"),
        (vec!["--push", "forward:6"], "--push: push.magnitude"),
        (vec!["--external-force", "50"], "--external-force"),
        (vec!["--external-force", "nan,0"], "--external-force: fx"),
        (
            vec!["--external-force", "0,3000"],
            "--external-force: external_force.force",
        ),
        (vec!["--push", "forward:inf"], "--push: size"),
        (vec!["--compensate", "guess"], "--compensate"),
        (
            vec!["--set", "plan.steps=2", "--set", "push.enabled=true"],
            "push.step: must be in [1, plan.steps = 2], got 3",
        ),
    ] {
        let out = sim(dir.path(), &args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?}: nothing ran");
        assert_eq!(err.lines().count(), 1, "{args:?}: one line: {err}");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}

/// Messages of an MCAP file on `topic`: (log time [s], JSON payload).
fn messages(bytes: &[u8], topic: &str) -> Vec<(f64, Value)> {
    mcap::MessageStream::new(bytes)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic == topic)
        .map(|m| {
            (
                m.log_time as f64 * 1e-9,
                serde_json::from_slice(&m.data).unwrap(),
            )
        })
        .collect()
}

#[test]
fn a_push_is_logged_on_events_state_and_markers() {
    let dir = tempfile::tempdir().unwrap();
    let out = sim(
        dir.path(),
        &[
            "--steps",
            "4",
            "--push",
            "backward:170N@step2:ds",
            "--set",
            "push.point=chest",
            "--mcap",
            "run.mcap",
            "--summary",
            "s.json",
        ],
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("push: backward at the chest, 170 N"),
        "{stdout}"
    );
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("s.json")).unwrap()).unwrap();
    let push = &summary["disturbance"]["push"];
    assert_eq!(push["applied"], true);
    assert_eq!(push["point"], "chest");
    let (t0, t1) = (
        push["start_time"].as_f64().unwrap(),
        push["end_time"].as_f64().unwrap(),
    );
    // Four steps: four durations, the last one to the end of the plan.
    assert_eq!(summary["step_durations"].as_array().unwrap().len(), 4);
    assert_eq!(summary["step_time_shifts"].as_array().unwrap().len(), 5);
    let bytes = std::fs::read(dir.path().join("run.mcap")).unwrap();
    let events: Vec<String> = messages(&bytes, "/events")
        .into_iter()
        .map(|(_, v)| v["message"].as_str().unwrap().to_owned())
        .collect();
    assert!(
        events
            .iter()
            .any(|e| e == "push starts: force (-170.0, 0.0) N"),
        "{events:?}"
    );
    assert!(
        events
            .iter()
            .any(|e| e == "push ends: impulse (-17.00, 0.00) N s"),
        "{events:?}"
    );
    // The force on /state and an arrow ending at the chest while it acts, none before or after.
    let markers = messages(&bytes, "/markers");
    let mut with_arrow = 0;
    for ((t, state), (_, scene)) in messages(&bytes, "/state").iter().zip(&markers) {
        let entity = scene["entities"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["id"] == "external_force");
        let arrows = entity.map_or(0, |e| e["arrows"].as_array().unwrap().len());
        // The record of a cycle shows the force of the physics step before it.
        let acting = *t > t0 + 1e-6 && *t <= t1 + 1e-6;
        assert_eq!(arrows, usize::from(acting), "t {t}");
        let fx = state["force_x"].as_f64().unwrap();
        assert_eq!(fx, if acting { -170.0 } else { 0.0 }, "t {t}");
        if acting {
            with_arrow += 1;
            let a = &entity.unwrap()["arrows"][0];
            // Pointing along -x: half a turn about z.
            assert!((a["pose"]["orientation"]["z"].as_f64().unwrap().abs() - 1.0).abs() < 1e-9);
            let tail_z = a["pose"]["position"]["z"].as_f64().unwrap();
            assert!((1.0..1.3).contains(&tail_z), "chest height {tail_z}");
        }
    }
    assert_eq!(with_arrow, 20);
}

#[test]
fn the_forces_change_nothing_when_off_and_are_deterministic() {
    // Sections present but off: the same walk as the defaults, bit for bit.
    let plain = walk(&[]).0;
    let off = walk(&["push.magnitude=1", "external_force.force=[20, 0]"]).0;
    assert_eq!(plain.tracking, off.tracking);
    // Section II.A (on by default) switched off: its other keys change nothing either.
    let without = walk(&["force_compensation.enabled=false"]).0;
    let without_keys = walk(&[
        "force_compensation.enabled=false",
        "force_compensation.mode=known",
        "force_compensation.path=auxiliary",
        "force_compensation.auxiliary_share=0.3",
    ])
    .0;
    assert_eq!(without.tracking, without_keys.tracking);
    assert_ne!(plain.tracking, without.tracking);
    let sets = [
        "push.enabled=true",
        "push.magnitude=0.2",
        "external_force.enabled=true",
        "external_force.profile=[[0, 0, 0], [3, 30, -10]]",
        "force_compensation.enabled=true",
    ];
    let (a, b) = (walk(&sets).0, walk(&sets).0);
    assert_eq!(a.tracking, b.tracking);
    assert_eq!(a.disturbance, b.disturbance);
    let profile = a.disturbance.external_force.unwrap();
    assert!((profile.peak_force - 30f64.hypot(10.0)).abs() < 1e-9);
}

#[test]
fn section_ii_a_changes_nothing_in_the_open_loop() {
    // The open loop has no auxiliary ZMP, so Section II.A (on by default) has no term to add:
    // under a sustained force the walk is the same, bit for bit, with it on and off (the
    // ankle compliance's expected centre of pressure included).
    let open_loop = [
        "feedback.enabled=false",
        "tau_adjust.enabled=false",
        "external_force.enabled=true",
        "external_force.force=[30, 0]",
    ];
    let on = walk(&open_loop).0;
    let mut without = open_loop.to_vec();
    without.push("force_compensation.enabled=false");
    let off = walk(&without).0;
    assert_eq!(on.tracking, off.tracking);
}

#[test]
fn sustained_forces_through_the_preview_reference_keep_the_cop_off_the_sole_edges() {
    // The target for a sustained force through a 10-step walk (tau variant), in the
    // stabilised loop: it walks with the centre of pressure off the sole edges in at least 95 %
    // of single support, with Section II.A estimated from the robot's sensors and fed through
    // the preview reference (measured 2.8 %, 2.6 %, 0.2 %, 0.2 %; docs/external-force.md).
    for force in ["[50, 0]", "[-50, 0]", "[0, 30]", "[0, -30]"] {
        let sets = [
            "external_force.enabled=true".to_owned(),
            format!("external_force.force={force}"),
            "force_compensation.enabled=true".to_owned(),
            "force_compensation.mode=estimated".to_owned(),
            "force_compensation.path=reference".to_owned(),
        ];
        let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
        let report = walk_config(TerrainSpec::Flat, Some(&stabilised()), &sets).0;
        assert_eq!(report.outcome.name(), "walked", "{force}");
        let edge = report.tracking.sole_edge_fraction.unwrap();
        assert!(edge <= 0.05, "{force}: sole edge {edge}");
    }
}

#[test]
fn the_split_path_is_its_two_paths_at_the_ends_and_keeps_the_cop_off_the_sole_edges() {
    // In the stabilised loop, where these were measured (the default's loop: below).
    let forced = |force: &str, path: &[&str]| {
        let mut sets = vec![
            "external_force.enabled=true".to_owned(),
            format!("external_force.force={force}"),
            "force_compensation.enabled=true".to_owned(),
            "force_compensation.mode=estimated".to_owned(),
        ];
        sets.extend(path.iter().map(|s| (*s).to_owned()));
        let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
        walk_config(TerrainSpec::Flat, Some(&stabilised()), &sets).0
    };
    // The whole term through paux is the auxiliary path, none of it the reference path.
    let split = |share: &str| {
        [
            "force_compensation.path=split".to_owned(),
            format!("force_compensation.auxiliary_share={share}"),
        ]
    };
    let [a, b] = split("1");
    let all = forced("[50, 0]", &[&a, &b]);
    let auxiliary = forced("[50, 0]", &["force_compensation.path=auxiliary"]);
    assert_eq!(all.tracking, auxiliary.tracking);
    let [a, b] = split("0");
    let none = forced("[0, 30]", &[&a, &b]);
    let reference = forced("[0, 30]", &["force_compensation.path=reference"]);
    assert_eq!(none.tracking, reference.tracking);
    // A quarter through paux: the sole-edge target for the four sustained forces
    // (measured 2.7 %, 0.2 %, 0.1 %, 0.0 %; with `[load_transfer]` on 0.1 %, 0.7 %, 0.1 %, 0.0 %;
    // docs/external-force.md).
    let [a, b] = split("0.25");
    for force in ["[50, 0]", "[-50, 0]", "[0, 30]", "[0, -30]"] {
        let report = forced(force, &[&a, &b]);
        assert_eq!(report.outcome.name(), "walked", "{force}");
        let edge = report.tracking.sole_edge_fraction.unwrap();
        assert!(edge <= 0.05, "{force}: sole edge {edge}");
    }
}

#[test]
fn the_default_loop_adapts_the_walking_speed_to_a_sustained_force() {
    // The whole sustained-force target (walks, centre of pressure off the sole edges in
    // at least 95 % of single support, walking speed visibly adapted) in the default
    // configuration (the paper's Section V.A loop: plain inverse, resets every 0.2 s with
    // eq. (28), a quarter of the estimated II.A term through paux): a forward force makes the
    // steps shorter than the planned 0.8 s, a backward one longer. "Visibly": the median of
    // steps 2-9 (the starting and the closing step left out) at least 50 ms from 0.8 s.
    // Measured: sole edge 4.3 %, 0.4 %, 0.3 %, 0.4 %; median step 0.705 s forward, 0.980 s
    // backward (the LIPM with the window's cap predicts 0.704 and 0.994 s;
    // docs/external-force.md).
    for force in ["[50, 0]", "[-50, 0]", "[0, 30]", "[0, -30]"] {
        let sets = [
            "external_force.enabled=true".to_owned(),
            format!("external_force.force={force}"),
        ];
        let sets: Vec<&str> = sets.iter().map(String::as_str).collect();
        let report = walk(&sets).0;
        assert_eq!(report.outcome.name(), "walked", "{force}");
        let edge = report.tracking.sole_edge_fraction.unwrap();
        assert!(edge <= 0.05, "{force}: sole edge {edge}");
        let mut steps = report.tracking.step_durations[1..9].to_vec();
        steps.sort_by(f64::total_cmp);
        let median = (steps[3] + steps[4]) / 2.0;
        match force {
            "[50, 0]" => assert!(median <= 0.75, "{force}: median step {median} s"),
            "[-50, 0]" => assert!(median >= 0.85, "{force}: median step {median} s"),
            _ => {}
        }
    }
}
