//! Velocity commands while walking (docs/footsteps.md#velocity-commands), flat ground, the
//! default configuration, measured from the cycle records the logs are written from: a new
//! command is in the first uncommitted footstep; the walking speed is within 0.05 m/s of the
//! command two steps after it; the walk stops within two steps of the timeout, the feet side
//! by side; a 200-step random but valid command script walks in every variant.
#![forbid(unsafe_code)]

use std::path::Path;
use std::sync::atomic::AtomicBool;

use clap::Parser;
use mujoco::Data;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use sim::cmd::cli::Cli;
use sim::control::gait::Phase;
use sim::run::outcome::Outcome;
use sim::run::walk::{prepare, CycleRecord, ObserverError, WalkEvent, WalkObserver, WalkResult};
use sim::world::side::Side;

/// One landing: the step, the swing foot's commanded sole centre at touchdown and the time
/// (since the controller started).
#[derive(Debug, Clone, Copy)]
struct Landing {
    step: usize,
    at: [f64; 2],
    t: f64,
}

/// The landings and lift-offs of a walk.
#[derive(Default)]
struct Steps {
    t0: Option<f64>,
    swing: Option<(usize, Side)>,
    landings: Vec<Landing>,
    /// `(step, time)` of each lift-off.
    lift_offs: Vec<(usize, f64)>,
    /// Measured sole centres at the last cycle.
    last: Option<[[f64; 2]; 2]>,
}

impl WalkObserver for Steps {
    fn cycle(&mut self, _: &Data, r: &CycleRecord) -> Result<(), ObserverError> {
        let t0 = *self.t0.get_or_insert(r.t);
        let t = r.t - t0;
        match r.report.phase {
            Phase::Single { step, swing, .. } => {
                if self.swing.map(|s| s.0) != Some(step) {
                    self.lift_offs.push((step, t));
                }
                self.swing = Some((step, swing));
            }
            Phase::Double { .. } => {
                if let Some((step, foot)) = self.swing.take() {
                    let f = r.report.footholds[foot];
                    self.landings.push(Landing {
                        step,
                        at: [f[0], f[1]],
                        t,
                    });
                }
            }
        }
        let m = &r.measurement;
        self.last = Some([m.sole_xy.right, m.sole_xy.left]);
        Ok(())
    }
    fn event(&mut self, _: f64, _: &WalkEvent) -> Result<(), ObserverError> {
        Ok(())
    }
}

/// Walks the command file `text` for at most `steps` steps with `flags`.
fn walk(dir: &Path, text: &str, steps: usize, flags: &[&str]) -> (WalkResult, Steps) {
    let path = dir.join("commands.toml");
    std::fs::write(&path, text).unwrap();
    let steps = steps.to_string();
    let mut args = vec![
        "sim",
        "--commands",
        path.to_str().unwrap(),
        "--steps",
        &steps,
    ];
    args.extend_from_slice(flags);
    let cli = Cli::try_parse_from(&args).unwrap();
    let spec = sim::cmd::walk::spec(&cli.walk).unwrap();
    let mut record = Steps::default();
    let result = prepare(&spec)
        .unwrap()
        .run(&mut record, &AtomicBool::new(false))
        .unwrap();
    (result, record)
}

/// The step swinging (or about to) at time `t`.
fn step_at(s: &Steps, t: f64) -> usize {
    s.lift_offs.iter().filter(|(_, at)| *at <= t).count().max(1)
}

/// Forward stride of step `i`: its landing ahead of the previous landing (the stance foot).
fn stride(s: &Steps, i: usize) -> f64 {
    let at = |k: usize| s.landings.iter().find(|l| l.step == k).unwrap().at[0];
    at(i) - at(i - 1)
}

#[test]
fn a_new_command_is_in_the_first_uncommitted_footstep_and_the_speed_follows() {
    let dir = tempfile::tempdir().unwrap();
    // 0.1 m/s forward, 0.3 m/s from 6.1 s (in a single support).
    let text = "timeout = 0.5\nend = 60.0\n[[commands]]\nt = 0.0\nvx = 0.1\n\
                [[commands]]\nt = 6.1\nvx = 0.3\n";
    let (result, s) = walk(dir.path(), text, 16, &[]);
    assert_eq!(result.outcome, Outcome::Walked);
    let k = step_at(&s, 6.1);
    // Steps k (swinging) and k + 1 (next) are committed: 0.08 m strides (0.1 m/s x 0.8 s);
    // step k + 2, the first uncommitted one, has the new 0.24 m.
    for i in [k, k + 1] {
        assert!(
            (stride(&s, i) - 0.08).abs() < 0.01,
            "step {i}: {}",
            stride(&s, i)
        );
    }
    assert!(
        (stride(&s, k + 2) - 0.24).abs() < 0.01,
        "step {}: {}",
        k + 2,
        stride(&s, k + 2)
    );
    // The speed two steps after the first uncommitted one: the landings' advance over time.
    let landing = |i: usize| *s.landings.iter().find(|l| l.step == i).unwrap();
    for i in k + 4..k + 8 {
        let (a, b) = (landing(i - 2), landing(i));
        let speed = (b.at[0] - a.at[0]) / (b.t - a.t);
        eprintln!("steps {}..{i}: {speed:.3} m/s", i - 2);
        assert!((speed - 0.3).abs() <= 0.05, "steps {}..{i}: {speed}", i - 2);
    }
}

#[test]
fn a_timeout_stops_the_walk_within_two_steps_with_the_feet_side_by_side() {
    let dir = tempfile::tempdir().unwrap();
    // The stream ends at 7 s; the timeout of 0.5 s runs out at 7.5 s.
    let text = "timeout = 0.5\nend = 7.0\n[[commands]]\nt = 0.0\nvx = 0.25\n";
    let (result, s) = walk(dir.path(), text, 40, &[]);
    assert_eq!(result.outcome, Outcome::Walked);
    let after: Vec<usize> = s
        .lift_offs
        .iter()
        .filter(|(_, t)| *t > 7.5)
        .map(|(i, _)| *i)
        .collect();
    eprintln!(
        "lift-offs after the timeout: {after:?} of {}",
        result.steps_completed
    );
    assert!(after.len() <= 2, "{after:?}");
    let [r, l] = s.last.unwrap();
    assert!((r[0] - l[0]).abs() < 0.02 && (l[1] - r[1] - 0.16).abs() < 0.02);
    let last = s.landings.last().unwrap();
    assert_eq!(last.step, result.steps_completed);
}

/// A random but valid command script: a new command every 2 to 4 s, uniform in the limits.
fn random_script(seed: u64, end: f64) -> String {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut text = format!("timeout = 0.5\nend = {end}\n");
    let mut t = 0.0;
    while t < end {
        text += &format!(
            "[[commands]]\nt = {t}\nvx = {}\nvy = {}\nyaw_rate = {}\n",
            rng.random_range(-0.1..=0.375),
            rng.random_range(-0.1..=0.1),
            rng.random_range(-0.35..=0.35),
        );
        t += rng.random_range(2.0..4.0);
    }
    text
}

#[test]
fn a_200_step_random_command_script_walks_in_every_variant() {
    let dir = tempfile::tempdir().unwrap();
    let text = random_script(7, 170.0);
    for flags in [
        &[][..],
        &["--no-time-shift"],
        &["--no-tau-adjust"],
        &["--no-feedback"],
    ] {
        let (result, _) = walk(dir.path(), &text, 200, flags);
        eprintln!(
            "{flags:?}: {} steps, single-support ZMP error median {:?} p95 {:?}",
            result.steps_completed,
            result.tracking.ss_zmp_error_median,
            result.tracking.ss_zmp_error_p95
        );
        assert_eq!(result.outcome, Outcome::Walked, "{flags:?}");
        assert_eq!(result.steps_completed, 200, "{flags:?}");
    }
}
