//! Writes a closed-loop walk to an MCAP run log: a [`WalkObserver`] that turns every
//! [`CycleRecord`] of [`crate::run::walk::run_walk`] into a [`StateRecord`] for the [`RunLogger`]
//! and forwards the run's events.
//!
//! The body poses of `/tf` and the sole corners of the support polygon are read from the
//! `Data` as the observer receives it, right after the physics steps: MuJoCo's positional
//! quantities then describe the state at the start of the last physics step (1 ms older than
//! `qpos`), a consistent snapshot that the logger accepts to avoid an extra `forward` per cycle.

use std::path::Path;

use mujoco::{Data, Model};

use crate::log::mcap_writer::{LogEvent, RunLogger, StateRecord, SUPPORT_POLYGON_MAX};
use crate::run::outcome::FallReason;
use crate::run::walk::{CycleRecord, WalkEvent, WalkObserver};
use crate::world::robot::RobotIndex;
use crate::world::terrain::Terrain;
use crate::SimError;

/// Logs a walk to an MCAP file through a [`RunLogger`].
///
/// The file is finalised by [`WalkLog::finish`], or when the `WalkLog` is dropped (so a run
/// that stops on an error still leaves a complete, readable file).
pub struct WalkLog {
    logger: RunLogger,
    /// The sole box geoms `[right, left]` and their half sizes.
    sole_geom: [usize; 2],
    sole_half: [[f64; 3]; 2],
    /// The last measured ZMP, logged while the robot has no support (no ZMP is defined).
    last_zmp: Option<[f64; 2]>,
}

impl WalkLog {
    /// Creates the log file at `path` for a walk of `model` on `terrain` (see
    /// [`RunLogger::create`] for what is written at once and for the errors).
    pub fn create(path: &Path, model: &Model, terrain: &Terrain) -> Result<WalkLog, SimError> {
        let robot = RobotIndex::new(model)?;
        let logger = RunLogger::create(path, model, terrain)?;
        let size = model.geom_size();
        Ok(WalkLog {
            logger,
            sole_geom: robot.sole_geom,
            sole_half: robot.sole_geom.map(|g| size[g]),
            last_zmp: None,
        })
    }

    /// Finalises the file and reports any error doing so.
    pub fn finish(self) -> Result<(), SimError> {
        self.logger.finish()
    }

    /// The state record of one cycle, with the support polygon from the sole geoms in `data`.
    fn state(&mut self, data: &Data, r: &CycleRecord) -> StateRecord {
        let m = &r.measurement;
        let rep = &r.report;
        let zmp = m.zmp.or(self.last_zmp).unwrap_or(rep.pref);
        self.last_zmp = Some(zmp);
        let mut corners = [[0.0; 2]; SUPPORT_POLYGON_MAX];
        let mut n = 0;
        for foot in 0..2 {
            // A foot is in contact when it carries load (as the measurement defines it).
            if m.foot_ground_z[foot].is_none() {
                continue;
            }
            let g = self.sole_geom[foot];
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
        StateRecord {
            t: r.t,
            tau: rep.tau,
            com: r.com,
            com_ref: rep.com_ref,
            zmp,
            zmp_ref: rep.pref,
            zmp_expected: [0, 1].map(|a| rep.pref[a] + rep.paux[a]),
            paux: rep.paux,
            uaux: rep.uaux,
            pitch: m.lean[0],
            // The measurement's lateral lean is towards +y, i.e. minus the roll about x.
            roll: -m.lean[1],
            pitch_rate: m.lean_rate[0],
            roll_rate: -m.lean_rate[1],
            foot_fz: m.foot_fz,
            phase: rep.phase.code(),
            resets: u32::try_from(r.resets).unwrap_or(u32::MAX),
            footholds: rep.footholds,
            support_polygon,
            support_polygon_len,
        }
    }
}

impl WalkObserver for WalkLog {
    fn cycle(&mut self, data: &Data, record: &CycleRecord) -> Result<(), SimError> {
        let state = self.state(data, record);
        self.logger.log_cycle(data, &state)
    }

    fn event(&mut self, t: f64, event: &WalkEvent) -> Result<(), SimError> {
        let event = match *event {
            WalkEvent::PhaseChange { from, to } => LogEvent::Phase { from, to },
            WalkEvent::Reset { tau_jump } => LogEvent::Reset { tau_jump },
            WalkEvent::Fall { reason } => LogEvent::Fall {
                reason: fall_reason_text(reason).to_owned(),
            },
        };
        self.logger.event(t, &event)
    }
}

fn fall_reason_text(reason: FallReason) -> &'static str {
    match reason {
        FallReason::WaistDropped => "the waist dropped below the limit",
        FallReason::BodyTilted => "the body tilted past the limit",
        FallReason::BodyOnGround => "a body other than a foot touched the ground",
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
