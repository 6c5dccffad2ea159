//! Writes a closed-loop walk to a run log (MCAP file and/or live view): a [`WalkObserver`] that
//! turns every settling period and every [`CycleRecord`] of [`crate::run::walk`] into a
//! [`StateRecord`] for the [`RunLogger`], forwards the run's events, and records the run's
//! settings and outcome.
//!
//! Besides the topics of [`RunLogger`], the MCAP file gets two metadata records:
//! - `run`, at the start: `sim_version`, `terrain`, `seed`, `amplitude_m`, `variant`, `steps`,
//!   `model`, `config_hash` ([`file::short_hash`]), `control_start_s` (when the controller takes
//!   over, `[fall].settle_time`) and `config` (the effective configuration as TOML,
//!   [`file::to_toml`]);
//! - `outcome`, at the end: `outcome` ([`OutcomeName`]: `walked`, `fell`, `interrupted`,
//!   `diverged` or `error`) and, for a
//!   run that ended, `steps_completed`, `sim_time_s`, `time_shift_s`, `resets`,
//!   `ss_zmp_error_median_m`, `ik_clamps`, with `fall_time_s` and `fall_reason` for a fall; `error`
//!   (the message) for a run that failed.
//!
//! `/events` starts with the settings in words and ends with the outcome in words.
//!
//! The body poses of `/tf` and the sole corners of the support polygon are read from the
//! `Data` as the observer receives it, right after the physics steps: MuJoCo's positional
//! quantities then describe the state at the start of the last physics step (1 ms older than
//! `qpos`), a consistent snapshot that the logger accepts to avoid an extra `forward` per cycle.

use std::collections::BTreeMap;
use std::net::SocketAddr;
use std::sync::atomic::AtomicBool;

use mujoco::Data;

use crate::config::file;
use crate::log::mcap_writer::{LogOutputs, RunLogger};
use crate::log::record::{ForceArrow, LogEvent, StateRecord, SUPPORT_POLYGON_MAX};
use crate::log::LogError;
use crate::run::disturbance::ForceEvent;
use crate::run::outcome::{FallReason, Outcome, OutcomeName};
use crate::run::walk::{
    CycleRecord, ObserverError, PreparedWalk, WalkEvent, WalkObserver, WalkResult,
};
use crate::world::robot::RobotIndex;
use crate::world::scene::RobotModel;
use crate::world::sensing::{measure, Measurement};
use crate::world::side::{Feet, Side};

/// Logs a walk through a [`RunLogger`].
///
/// The outputs are finalised by [`WalkLog::finish`], or when the `WalkLog` is dropped (so a
/// run that stops on an error still leaves a complete, readable file, without its outcome).
pub struct WalkLog {
    logger: RunLogger,
    robot: RobotIndex,
    /// Half sizes of the sole box geoms `[right, left]`.
    sole_half: Feet<[f64; 3]>,
    /// The first `/events` entry, logged with the first cycle (so that a live viewer, which
    /// the walk waits for, gets it too).
    start: Option<LogEvent>,
    /// The last measured ZMP, logged while the robot has no support (no ZMP is defined).
    last_zmp: Option<[f64; 2]>,
    /// Simulation time of the first control cycle.
    control_start: Option<f64>,
    /// Latest simulation time logged.
    last_t: f64,
    /// Planned steps.
    steps: usize,
}

impl WalkLog {
    /// Opens the outputs for `walk` (see [`RunLogger::create`] for what is written at once and
    /// for the errors) and writes the `run` metadata; the settings go on `/events` at t = 0
    /// with the first cycle.
    pub fn create(outputs: LogOutputs, walk: &PreparedWalk) -> Result<WalkLog, LogError> {
        let robot = RobotIndex::new(&walk.model)?;
        let mut logger = RunLogger::create(outputs, &walk.model, &walk.terrain)?;
        let size = walk.model.geom_size();
        let sole_half = robot.sole_geom.map(|g| size[g]);
        let settings = run_metadata(walk)?;
        let start = LogEvent::Start {
            settings: settings_text(&settings),
        };
        logger.metadata("run", settings)?;
        Ok(WalkLog {
            logger,
            robot,
            sole_half,
            start: Some(start),
            last_zmp: None,
            control_start: None,
            last_t: 0.0,
            steps: walk.config.steps(),
        })
    }

    /// The address of the live view, if the log has one.
    pub fn live_addr(&self) -> Option<SocketAddr> {
        self.logger.live().map(|live| live.addr())
    }

    /// With a live view, the velocity commands its clients publish on `/cmd_vel`
    /// ([`crate::log::live::LiveView::teleop`]), for the walk to poll once per control cycle.
    pub fn teleop(&self) -> Option<crate::log::teleop::TeleopHandle> {
        self.logger.live().map(|live| live.teleop())
    }

    /// With a live view, waits until a viewer subscribes (or `stop` is set); see
    /// [`crate::log::live::LiveView::wait_for_viewer`]. Without one, returns at once.
    pub fn wait_for_viewer(&self, stop: &AtomicBool) {
        if let Some(live) = self.logger.live() {
            live.wait_for_viewer(stop);
        }
    }

    /// Logs how the run ended (the last `/events` entry and the `outcome` metadata), then
    /// finalises the outputs and reports any error doing so.
    pub fn finish<E: std::fmt::Display>(
        mut self,
        result: Result<&WalkResult, &E>,
    ) -> Result<(), LogError> {
        let mut outcome = BTreeMap::new();
        let mut put = |key: &str, value: String| outcome.insert(key.to_owned(), value);
        let name = OutcomeName::of(result);
        put("outcome", name.to_string());
        let (summary, t) = match result {
            Ok(r) => {
                put("steps_completed", r.steps_completed.to_string());
                put("sim_time_s", r.sim_time.to_string());
                put("time_shift_s", r.time_shift.to_string());
                put("resets", r.resets.to_string());
                if let Some(e) = r.tracking.ss_zmp_error_median {
                    put("ss_zmp_error_median_m", e.to_string());
                }
                put("ik_clamps", r.ik_clamps.to_string());
                let steps = format!("{} of {} steps", r.steps_completed, self.steps);
                let summary = match r.outcome {
                    Outcome::Walked => format!(
                        "{steps}, sim time {:.3} s, time shift {:+.3} s, {} resets",
                        r.sim_time, r.time_shift, r.resets
                    ),
                    Outcome::Fell { time, reason } => {
                        put("fall_time_s", time.to_string());
                        put("fall_reason", fall_reason_key(reason));
                        format!("at t = {time:.3} s ({}), {steps}", reason.describe())
                    }
                    Outcome::Interrupted => format!("at t = {:.3} s, {steps}", r.sim_time),
                    Outcome::Diverged { time } => {
                        format!("the simulation diverged at t = {time:.3} s, {steps}")
                    }
                };
                (summary, r.sim_time.max(self.last_t))
            }
            Err(e) => {
                put("error", e.to_string());
                (e.to_string(), self.last_t)
            }
        };
        self.log_start()?;
        self.logger.event(
            t,
            &LogEvent::End {
                outcome: name.as_str(),
                summary,
            },
        )?;
        self.logger.metadata("outcome", outcome)?;
        self.logger.finish()
    }

    /// The state record at time `t` from the measurement `m` and CoM `com`, with the support
    /// polygon from the sole geoms in `data`; `control` is the cycle's record once the
    /// controller runs.
    fn state(
        &mut self,
        data: &Data,
        t: f64,
        m: &Measurement,
        com: [f64; 3],
        control: Option<&CycleRecord>,
    ) -> StateRecord {
        let zmp = m
            .zmp
            .or(self.last_zmp)
            .or(control.map(|r| r.report.pref))
            .unwrap_or([com[0], com[1]]);
        self.last_zmp = Some(zmp);
        let mut corners = [[0.0; 2]; SUPPORT_POLYGON_MAX];
        let mut n = 0;
        for foot in Side::BOTH {
            // A foot is in contact when it carries load (as the measurement defines it).
            if m.foot_ground_z[foot].is_none() {
                continue;
            }
            let g = self.robot.sole_geom[foot];
            for c in sole_corners(
                data.geom_xpos()[g],
                data.geom_xmat()[g],
                self.sole_half[foot],
            ) {
                corners[n] = c;
                n += 1;
            }
        }
        let mut support_polygon = [[0.0; 2]; SUPPORT_POLYGON_MAX];
        let support_polygon_len = convex_hull(&mut corners[..n], &mut support_polygon);
        let mut s = StateRecord {
            t,
            com,
            zmp,
            pitch: m.lean[0],
            // The measurement's lateral lean is towards +y, i.e. minus the roll about x.
            roll: -m.lean[1],
            pitch_rate: m.lean_rate[0],
            roll_rate: -m.lean_rate[1],
            foot_fz: m.foot_fz,
            support_polygon,
            support_polygon_len,
            applied_force: [m.applied_force[0], m.applied_force[1]],
            ..StateRecord::default()
        };
        if let Some(r) = control {
            let rep = &r.report;
            let start = *self.control_start.get_or_insert(r.t);
            s.t_control = Some(r.t - start);
            s.tau = rep.tau;
            s.com_ref = rep.com_ref;
            s.zmp_ref = rep.pref;
            s.zmp_expected = [0, 1].map(|a| rep.pref[a] + rep.paux[a]);
            s.paux = rep.paux;
            s.uaux = rep.uaux;
            s.phase = rep.phase.code();
            s.resets = u32::try_from(r.resets).unwrap_or(u32::MAX);
            s.footholds = rep.footholds;
            s.force_estimate = rep.force_estimate;
            s.paux_force = rep.paux_force;
            s.forces = r.forces.map(|f| {
                [f.push, f.sustained].map(|a| {
                    a.map(|a| ForceArrow {
                        point: a.point,
                        force: a.force,
                    })
                })
            });
        }
        s
    }

    fn log(&mut self, data: &Data, state: &StateRecord) -> Result<(), LogError> {
        self.log_start()?;
        self.last_t = self.last_t.max(state.t);
        self.logger.log_cycle(data, state)
    }

    /// Logs the settings on `/events` at t = 0 unless done already.
    fn log_start(&mut self) -> Result<(), LogError> {
        match self.start.take() {
            Some(start) => self.logger.event(0.0, &start),
            None => Ok(()),
        }
    }
}

impl WalkObserver for WalkLog {
    fn settle(&mut self, data: &Data, t: f64) -> Result<(), ObserverError> {
        let m = measure(data, &self.robot);
        let com = data.subtree_com()[self.robot.waist_body];
        let state = self.state(data, t, &m, com, None);
        Ok(self.log(data, &state)?)
    }

    fn cycle(&mut self, data: &Data, record: &CycleRecord) -> Result<(), ObserverError> {
        let state = self.state(
            data,
            record.t,
            &record.measurement,
            record.com,
            Some(record),
        );
        Ok(self.log(data, &state)?)
    }

    fn event(&mut self, t: f64, event: &WalkEvent) -> Result<(), ObserverError> {
        let event = match *event {
            WalkEvent::PhaseChange { from, to } => LogEvent::Phase { from, to },
            WalkEvent::Reset { tau_jump } => LogEvent::Reset { tau_jump },
            WalkEvent::Fall { reason } => LogEvent::Fall {
                reason: reason.describe().to_owned(),
            },
            WalkEvent::Force(ForceEvent::Start { source, force }) => LogEvent::ForceStart {
                what: source.name(),
                force,
            },
            WalkEvent::Force(ForceEvent::End { source, impulse }) => LogEvent::ForceEnd {
                what: source.name(),
                impulse,
            },
        };
        Ok(self.logger.event(t, &event)?)
    }
}

/// The `run` metadata of `walk` (see the module documentation).
fn run_metadata(walk: &PreparedWalk) -> Result<BTreeMap<String, String>, LogError> {
    let spec = &walk.spec;
    let model = match &spec.model {
        RobotModel::Embedded => "built-in".to_owned(),
        RobotModel::File(path) => path.display().to_string(),
    };
    Ok([
        ("sim_version", env!("CARGO_PKG_VERSION").to_owned()),
        ("terrain", spec.terrain.name().to_owned()),
        ("seed", spec.terrain.seed().unwrap_or(0).to_string()),
        ("amplitude_m", spec.terrain.amplitude().to_string()),
        ("variant", spec.variant.name().to_owned()),
        ("steps", walk.config.steps().to_string()),
        ("model", model),
        ("config_hash", file::short_hash(&walk.config)?),
        ("control_start_s", walk.config.fall.settle_time.to_string()),
        ("config", file::to_toml(&walk.config)?),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_owned(), v))
    .collect())
}

/// The settings of the `run` metadata in words, for the first `/events` entry.
fn settings_text(run: &BTreeMap<String, String>) -> String {
    let get = |key: &str| run.get(key).map_or("?", String::as_str);
    format!(
        "{} terrain, seed {}, amplitude {} m, {} variant, {} steps, model {}, config {}, sim {}",
        get("terrain"),
        get("seed"),
        get("amplitude_m"),
        get("variant"),
        get("steps"),
        get("model"),
        get("config_hash"),
        get("sim_version"),
    )
}

/// The fall reason as the JSON summary writes it (its serde name, e.g. `waist-dropped`).
fn fall_reason_key(reason: FallReason) -> String {
    match serde_json::to_value(reason) {
        Ok(serde_json::Value::String(key)) => key,
        _ => reason.describe().to_owned(),
    }
}

/// The four bottom corners `(x, y)` of a box geom at `pos` with rotation `mat` (row-major,
/// world) and half sizes `half`.
pub fn sole_corners(pos: [f64; 3], mat: [f64; 9], half: [f64; 3]) -> [[f64; 2]; 4] {
    [[1.0, 1.0], [1.0, -1.0], [-1.0, -1.0], [-1.0, 1.0]].map(|[sx, sy]| {
        let local = [sx * half[0], sy * half[1], -half[2]];
        let world = |row: usize| {
            pos[row]
                + mat[3 * row] * local[0]
                + mat[3 * row + 1] * local[1]
                + mat[3 * row + 2] * local[2]
        };
        [world(0), world(1)]
    })
}

/// Writes the convex hull of `points` counter-clockwise into `hull` and returns its vertex
/// count (Andrew's monotone chain; collinear points are dropped). `points` is sorted in place;
/// `hull` must hold at least `points.len()` entries (the hull of `n` points has at most `n`).
pub fn convex_hull(points: &mut [[f64; 2]], hull: &mut [[f64; 2]]) -> usize {
    let n = points.len();
    if n < 3 {
        hull[..n].copy_from_slice(points);
        return n;
    }
    points.sort_unstable_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
    let cross = |o: [f64; 2], a: [f64; 2], b: [f64; 2]| {
        (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
    };
    // Lower then upper chain in a scratch array of 2n points, as the algorithm needs.
    let mut chain = [[0.0; 2]; 2 * SUPPORT_POLYGON_MAX];
    let mut k = 0;
    for &p in points.iter() {
        while k >= 2 && cross(chain[k - 2], chain[k - 1], p) <= 0.0 {
            k -= 1;
        }
        chain[k] = p;
        k += 1;
    }
    let lower = k + 1;
    for &p in points.iter().rev().skip(1) {
        while k >= lower && cross(chain[k - 2], chain[k - 1], p) <= 0.0 {
            k -= 1;
        }
        chain[k] = p;
        k += 1;
    }
    // The last point repeats the first.
    let len = k - 1;
    hull[..len].copy_from_slice(&chain[..len]);
    len
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hull_of_two_feet_is_the_outer_rectangle() {
        // Two 0.24 x 0.14 soles side by side at y = +-0.1: the hull is the outer rectangle.
        let mut pts = [[0.0; 2]; 8];
        let a = sole_corners([0.0, -0.1, 0.0], IDENTITY, [0.12, 0.07, 0.01]);
        let b = sole_corners([0.0, 0.1, 0.0], IDENTITY, [0.12, 0.07, 0.01]);
        pts[..4].copy_from_slice(&a);
        pts[4..].copy_from_slice(&b);
        let mut hull = [[0.0; 2]; 8];
        let n = convex_hull(&mut pts, &mut hull);
        assert_eq!(n, 4);
        let mut got = hull[..n].to_vec();
        got.sort_by(|a, b| a[0].total_cmp(&b[0]).then(a[1].total_cmp(&b[1])));
        let want = [[-0.12, -0.17], [-0.12, 0.17], [0.12, -0.17], [0.12, 0.17]];
        for (g, w) in got.iter().zip(want) {
            assert!(
                (g[0] - w[0]).abs() < 1e-12 && (g[1] - w[1]).abs() < 1e-12,
                "{got:?}"
            );
        }
        // Counter-clockwise: positive shoelace area equal to the rectangle's.
        let area: f64 = (0..n)
            .map(|i| {
                let (p, q) = (hull[i], hull[(i + 1) % n]);
                p[0] * q[1] - q[0] * p[1]
            })
            .sum::<f64>()
            / 2.0;
        assert!((area - 0.24 * 0.34).abs() < 1e-12, "{area}");
    }

    #[test]
    fn hull_of_a_staggered_pair_has_six_vertices() {
        // Left foot 0.3 m ahead: the hull cuts two corners of each sole.
        let mut pts = [[0.0; 2]; 8];
        pts[..4].copy_from_slice(&sole_corners([0.0, -0.1, 0.0], IDENTITY, [0.12, 0.07, 0.0]));
        pts[4..].copy_from_slice(&sole_corners([0.3, 0.1, 0.0], IDENTITY, [0.12, 0.07, 0.0]));
        let mut hull = [[0.0; 2]; 8];
        assert_eq!(convex_hull(&mut pts, &mut hull), 6);
    }

    #[test]
    fn rotated_sole_corners() {
        // 90 degrees about z: the long side lies along y.
        let mat = [0.0, -1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 0.0, 1.0];
        let c = sole_corners([1.0, 2.0, 0.5], mat, [0.12, 0.07, 0.01]);
        assert!((c[0][0] - (1.0 - 0.07)).abs() < 1e-12);
        assert!((c[0][1] - (2.0 + 0.12)).abs() < 1e-12);
    }

    const IDENTITY: [f64; 9] = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
}
