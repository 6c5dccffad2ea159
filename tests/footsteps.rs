//! Footstep plans (docs/footsteps.md): every example of `scenarios/footsteps/` walks on flat
//! ground with the default configuration, and the feet end where the plan puts them (position
//! and yaw, measured from the sole sites in the cycle records the logs are written from); the
//! 90 degree turn is done within its 6 steps with the single-support ZMP tracking of the
//! walk-quality targets; a bad plan is refused before the walk with one line naming the step
//! and the key (exit status 2).
#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;

use clap::Parser;
use mujoco::Data;
use sim::cmd::cli::Cli;
use sim::run::outcome::Outcome;
use sim::run::walk::{prepare, CycleRecord, ObserverError, WalkEvent, WalkObserver, WalkResult};
use sim::world::side::{Feet, Side};
use zmp_core::FootstepPlan;

fn example(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/footsteps")
        .join(name)
}

/// The measured sole positions and yaws of every cycle, with its completed steps.
#[derive(Default)]
struct Soles {
    cycles: Vec<(usize, Feet<[f64; 3]>)>,
}

impl WalkObserver for Soles {
    fn cycle(&mut self, _: &Data, r: &CycleRecord) -> Result<(), ObserverError> {
        let m = &r.measurement;
        let pose = |s: Side| [m.sole_xy[s][0], m.sole_xy[s][1], m.sole_yaw[s]];
        let done = r.report.phase.steps_done();
        self.cycles.push((done, Feet::from_fn(pose)));
        Ok(())
    }
    fn event(&mut self, _: f64, _: &WalkEvent) -> Result<(), ObserverError> {
        Ok(())
    }
}

/// Walks `file` with the default configuration; the plan, the result and the soles.
fn walk(file: &Path) -> (FootstepPlan, WalkResult, Soles) {
    let cli = Cli::try_parse_from(["sim", "--footsteps", file.to_str().unwrap()]).unwrap();
    let spec = sim::cmd::walk::spec(&cli.walk).unwrap();
    let plan = spec.config.footsteps.clone().unwrap();
    let mut soles = Soles::default();
    let result = prepare(&spec)
        .unwrap()
        .run(&mut soles, &AtomicBool::new(false))
        .unwrap();
    (plan, result, soles)
}

/// The largest distance [m] and yaw difference [rad] between the measured soles and the
/// plan's final feet at the last cycle.
fn final_error(plan: &FootstepPlan, soles: &Soles) -> (f64, f64) {
    let (_, last) = soles.cycles.last().unwrap();
    let mut worst = (0.0_f64, 0.0_f64);
    for (side, foot) in [
        (Side::Right, zmp_core::Foot::Right),
        (Side::Left, zmp_core::Foot::Left),
    ] {
        let want = plan.foothold(foot, plan.len());
        let got = last[side];
        worst.0 = worst.0.max((got[0] - want.x).hypot(got[1] - want.y));
        worst.1 = worst.1.max((got[2] - want.yaw).abs());
    }
    worst
}

fn walks_to_its_feet(name: &str) -> (FootstepPlan, WalkResult, Soles) {
    let (plan, result, soles) = walk(&example(name));
    assert_eq!(result.outcome, Outcome::Walked, "{name}");
    assert_eq!(result.steps_completed, plan.len(), "{name}");
    let (distance, yaw) = final_error(&plan, &soles);
    eprintln!(
        "{name}: final feet within {distance:.4} m, {yaw:.4} rad; single-support ZMP error \
         median {:?} p95 {:?}",
        result.tracking.ss_zmp_error_median, result.tracking.ss_zmp_error_p95
    );
    assert!(
        distance < 0.03 && yaw < 0.05,
        "{name}: {distance} m, {yaw} rad"
    );
    (plan, result, soles)
}

#[test]
fn the_turn_of_90_degrees_is_done_within_6_steps_and_tracks_the_zmp() {
    let (plan, result, soles) = walks_to_its_feet("turn90.toml");
    assert_eq!(plan.len(), 6);
    // At the first cycle with 6 steps done, both soles face +y (within 3 degrees).
    let (_, at6) = soles.cycles.iter().find(|(done, _)| *done >= 6).unwrap();
    for side in Side::BOTH {
        let yaw = at6[side][2];
        assert!(
            (yaw - std::f64::consts::FRAC_PI_2).abs() < 0.05,
            "{side:?}: {yaw}"
        );
    }
    // The walk turns in every step: its single supports are the turning ones.
    let median = result.tracking.ss_zmp_error_median.unwrap();
    let p95 = result.tracking.ss_zmp_error_p95.unwrap();
    assert!(median <= 0.015 && p95 <= 0.04, "{median} {p95}");
}

#[test]
fn the_side_step_the_backward_walk_and_the_stop_walk_to_their_feet() {
    for name in ["sidestep.toml", "backward.toml", "stop_restart.toml"] {
        walks_to_its_feet(name);
    }
}

#[test]
fn a_bad_plan_is_refused_before_the_walk_naming_the_step_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    let text = "[[steps]]\nfoot = \"right\"\nx = 0.3\ny = -0.08\n\
                [[steps]]\nfoot = \"left\"\nx = 0.9\ny = 0.08\n";
    std::fs::write(&path, text).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(["--footsteps", path.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(
        err.contains("bad.toml: step 2: x: 0.600 m along the stance sole"),
        "{err}"
    );
    // Plates are laid out for the straight walk: refused with a footstep plan.
    let out = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(["--terrain", "random", "--footsteps"])
        .arg(example("turn90.toml"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.contains("flat ground only"), "{err}");
}

#[test]
fn hostile_footstep_and_command_files_are_refused_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let step = |x: &str, yaw: &str| {
        format!("[[steps]]\nfoot = \"right\"\nx = {x}\ny = -0.08\nyaw = {yaw}\n")
    };
    let command = |head: &str, vx: &str| format!("{head}[[commands]]\nt = 0.0\nvx = {vx}\n");
    let ok_head = "timeout = 0.5\nend = 5.0\n";
    let cases: Vec<(&str, String)> = vec![
        ("--footsteps", step("nan", "0.0")),
        ("--footsteps", step("0.1", "inf")),
        ("--footsteps", step("1e308", "0.0")),
        (
            "--footsteps",
            "[straight]\nsteps = 1000000000\nstep_length = 0.1\n".into(),
        ),
        (
            "--footsteps",
            "[straight]\nsteps = 3\nstep_length = -0.0\nsingle = 1\n".into(),
        ),
        ("--footsteps", "steps = []\n".into()),
        ("--commands", command(ok_head, "nan")),
        ("--commands", command(ok_head, "0.5")),
        ("--commands", command("timeout = inf\nend = 5.0\n", "0.1")),
        ("--commands", command("timeout = 0.5\nend = -1.0\n", "0.1")),
    ];
    for (i, (flag, text)) in cases.iter().enumerate() {
        let path = dir.path().join(format!("case{i}.toml"));
        std::fs::write(&path, text).unwrap();
        let out = Command::new(env!("CARGO_BIN_EXE_sim"))
            .args([flag, path.to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8(out.stderr).unwrap();
        assert_eq!(out.status.code(), Some(2), "{flag} {text:?}: {err}");
        assert_eq!(err.lines().count(), 1, "{flag} {text:?}: {err}");
    }
}
