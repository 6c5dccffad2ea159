//! Section II.B of the paper: on uneven ground the robot may not be able to realise `pref`
//! "because of the ground shape"; then "the pattern generator should move the ZMP into the
//! actual support polygon by using the auxiliary ZMP" (eq. 1: expected ZMP = `pref + paux`).
//!
//! Every cycle, from the robot's own measurements only (no terrain map): the feet whose
//! vertical force passes `[support_polygon].load` support the robot. The polygon is the sole
//! rectangle of the one loaded foot, or the convex hull of both in double support, each
//! rectangle shrunk by `margin`, turned by its sole's measured yaw and centred on the sole
//! target the controller commanded (the frame of the plan: the controller puts the measured ZMP
//! of eq. (29) there too, [`crate::control::controller`]). When the commanded ZMP lies outside
//! it, the correction that moves it to the nearest point of the polygon becomes an extra
//! auxiliary ZMP. The correction follows that target through a first-order filter of
//! `time_constant`, so that it is released smoothly when the polygon widens, but a filtered
//! value that would leave the commanded ZMP outside the polygon is projected back onto it at
//! once (the commanded ZMP never lags outside). The controller adds it to eq. (29)'s
//! `paux`, so it goes through the same inverse system, reset and eq. (28). Without any loaded
//! foot (the robot in the air for a few milliseconds) the correction is held.
//!
//! A foot that lands late (a lower plate) leaves the support on the other sole while the plan
//! moves `pref` towards it: the correction holds the commanded ZMP on the loaded sole. A foot
//! that lands early and takes the load lets the commanded ZMP onto it.
//!
//! [`LateFoot`] (`[late_foot]`, beyond eq. 28) makes the walk wait for that foot directly on
//! virtual time: while the plan wants load on a landing foot that carries none, `tau`
//! advances slower (or not at all), so that `pref` does not run on onto the unloaded foot;
//! optionally a reset with eq. (28) when the wait ends lets `tau` catch up with the pattern.

use mujoco::Model;

use crate::config::{LateFootConfig, SupportPolygonConfig};
use crate::control::gait::{GaitPlan, Phase};
use crate::control::ControlError;
use crate::world::robot::RobotIndex;
use crate::world::sensing::Measurement;
use crate::world::side::{Feet, Side};
use zmp_core::CycleInput;

/// The support polygon's auxiliary ZMP, with its filter state.
#[derive(Debug, Clone, PartialEq)]
pub struct SupportPolygon {
    /// Half-size `[x, y]` of each sole's box geom [m].
    sole_half: Feet<[f64; 2]>,
    /// Filtered correction `[x, y]` [m].
    correction: [f64; 2],
}

impl SupportPolygon {
    /// The soles of `robot` in `model`. Errors if a sole geom's half-size is not finite and
    /// positive.
    pub fn new(model: &Model, robot: &RobotIndex) -> Result<SupportPolygon, ControlError> {
        let sole_half = crate::world::robot::sole_half_sizes(model, robot)?;
        Ok(SupportPolygon {
            sole_half,
            correction: [0.0; 2],
        })
    }

    /// The current (filtered) correction `[x, y]` \[m\].
    pub fn correction(&self) -> [f64; 2] {
        self.correction
    }

    /// One cycle: the measurement `m`, the sole centres `soles` the last cycle commanded (plan
    /// frame) and the commanded ZMP `want` (`pref + paux` of eq. 29). Returns the correction
    /// to add to `paux`. Allocation-free.
    pub fn update(
        &mut self,
        config: &SupportPolygonConfig,
        dt: f64,
        m: &Measurement,
        soles: &Feet<[f64; 3]>,
        want: [f64; 2],
    ) -> [f64; 2] {
        let mut points = [[0.0; 2]; 8];
        let mut n = 0;
        for side in Side::BOTH {
            if m.foot_fz[side] > config.load {
                let half = self.sole_half[side].map(|h| (h - config.margin).max(0.0));
                let (s, c) = m.sole_yaw[side].sin_cos();
                let centre = soles[side];
                for (sx, sy) in [(1.0, 1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0)] {
                    let (dx, dy) = (sx * half[0], sy * half[1]);
                    points[n] = [centre[0] + c * dx - s * dy, centre[1] + s * dx + c * dy];
                    n += 1;
                }
            }
        }
        if n == 0 {
            return self.correction;
        }
        let corners = hull(&mut points[..n]);
        let hull = &points[..corners];
        let nearest = nearest_in_hull(hull, want);
        let target = [nearest[0] - want[0], nearest[1] - want[1]];
        // The correction moves towards `target` through the filter (so a release, as a foot
        // takes load and the polygon widens, is smooth), but the commanded ZMP it gives is
        // never left outside the polygon: a filtered step that would leave it is projected
        // back onto the polygon at once.
        let alpha = dt / (dt + config.time_constant);
        let step = [0, 1].map(|a| self.correction[a] + alpha * (target[a] - self.correction[a]));
        let commanded = [want[0] + step[0], want[1] + step[1]];
        let inside = nearest_in_hull(hull, commanded);
        self.correction = [inside[0] - want[0], inside[1] - want[1]];
        if self.correction.iter().any(|c| !c.is_finite()) {
            self.correction = [0.0; 2];
        }
        self.correction
    }
}

/// Which landing the walk waits for, and for how long it has waited
/// ([`crate::config::LateFootConfig`]).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LateFoot {
    /// The swing (1-based) whose foot the plan last wanted loaded; 0 before the first.
    landing: usize,
    /// That foot has carried more than `load` since the plan wanted it loaded.
    loaded: bool,
    /// Real time virtual time has been slowed for that landing \[s\].
    held: f64,
    /// Virtual time was slowed in the last cycle.
    slowed: bool,
}

impl LateFoot {
    /// What virtual time does this cycle, from the support `phase` of its virtual time and the
    /// measurement `m`: advance at `config.rate` while the plan is past the planned touchdown
    /// of a swing (the double support after it, or the single support on that foot) and that
    /// foot has not yet carried more than `config.load`, for at most `config.max_hold` of real
    /// time per landing, at 1 otherwise; with `config.catch_up`, a reset (eq. 24, 28) is
    /// requested in the first cycle after a slowed one, so that eq. (28) may move `tau` to
    /// where the pattern's state is. Allocation-free.
    pub fn time(
        &mut self,
        config: &LateFootConfig,
        dt: f64,
        plan: &GaitPlan,
        phase: Phase,
        m: &Measurement,
    ) -> CycleInput {
        let was_slowed = self.slowed;
        let rate = self.rate(config, dt, plan, phase, m);
        self.slowed = rate < 1.0;
        CycleInput {
            rate,
            reset: config.catch_up && was_slowed && !self.slowed,
            ..CycleInput::default()
        }
    }

    fn rate(
        &mut self,
        config: &LateFootConfig,
        dt: f64,
        plan: &GaitPlan,
        phase: Phase,
        m: &Measurement,
    ) -> f64 {
        let landing = match phase {
            Phase::Double { step } => step,
            Phase::Single { step, .. } => step.saturating_sub(1),
        };
        let wanted = match phase {
            _ if landing == 0 || landing > plan.steps() => None,
            Phase::Single { swing, .. } if plan.swing_foot(landing) == swing => None,
            _ => Some(plan.swing_foot(landing)),
        };
        let Some(foot) = wanted else {
            return 1.0;
        };
        if landing != self.landing {
            self.landing = landing;
            self.loaded = false;
            self.held = 0.0;
        }
        self.loaded |= m.foot_fz[foot] > config.load;
        if self.loaded || self.held + 0.5 * dt > config.max_hold {
            return 1.0;
        }
        self.held += dt;
        config.rate
    }
}

/// The point of the convex polygon `hull` (counter-clockwise vertices, as [`hull`] leaves
/// them) nearest `q`: `q` itself if inside, the only vertex of a point, the nearest point of a
/// segment; `q` for an empty polygon.
fn nearest_in_hull(hull: &[[f64; 2]], q: [f64; 2]) -> [f64; 2] {
    let n = hull.len();
    match n {
        0 => q,
        1 => hull[0],
        _ => {
            // Counter-clockwise: inside when left of (or on) every edge.
            let mut inside = n >= 3;
            let mut best = hull[0];
            let mut best_d = f64::INFINITY;
            for i in 0..n {
                let a = hull[i];
                let b = hull[(i + 1) % n];
                if cross(a, b, q) < 0.0 {
                    inside = false;
                }
                let p = nearest_on_segment(a, b, q);
                let d = (p[0] - q[0]).hypot(p[1] - q[1]);
                if d < best_d {
                    best_d = d;
                    best = p;
                }
            }
            if inside {
                q
            } else {
                best
            }
        }
    }
}

/// `(b - a) x (c - a)`: positive when `c` is left of the line from `a` to `b`.
fn cross(a: [f64; 2], b: [f64; 2], c: [f64; 2]) -> f64 {
    (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])
}

fn nearest_on_segment(a: [f64; 2], b: [f64; 2], q: [f64; 2]) -> [f64; 2] {
    let d = [b[0] - a[0], b[1] - a[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    let s = if len2 > 0.0 {
        (((q[0] - a[0]) * d[0] + (q[1] - a[1]) * d[1]) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    [a[0] + s * d[0], a[1] + s * d[1]]
}

/// Convex hull of `points` (Andrew's monotone chain), in place: the first `n` points on return
/// are the hull's vertices counter-clockwise, collinear points dropped; returns `n`.
/// Non-finite points sort last and are left out; only the first 8 finite points count.
fn hull(points: &mut [[f64; 2]]) -> usize {
    let finite = points
        .iter()
        .filter(|p| p.iter().all(|v| v.is_finite()))
        .count();
    points.sort_unstable_by(|a, b| {
        let key = |p: &[f64; 2]| !p.iter().all(|v| v.is_finite());
        key(a)
            .cmp(&key(b))
            .then(a[0].total_cmp(&b[0]))
            .then(a[1].total_cmp(&b[1]))
    });
    let len = finite;
    if len < 3 {
        // Two points make a segment (or one a point); equal points collapse.
        return if len == 2 && points[0] == points[1] {
            1
        } else {
            len
        };
    }
    // The two chains hold at most 2 len - 1 points; they are built in stack buffers.
    let len = len.min(8);
    let sorted: [[f64; 2]; 8] = std::array::from_fn(|i| points[i.min(len - 1)]);
    let mut out = [[0.0; 2]; 17];
    let mut k = 0;
    for p in sorted.iter().take(len) {
        while k >= 2 && cross(out[k - 2], out[k - 1], *p) <= 0.0 {
            k -= 1;
        }
        out[k] = *p;
        k += 1;
    }
    let lower = k + 1;
    for p in sorted.iter().take(len - 1).rev() {
        while k >= lower && cross(out[k - 2], out[k - 1], *p) <= 0.0 {
            k -= 1;
        }
        out[k] = *p;
        k += 1;
    }
    // The last point repeats the first.
    let n = (k - 1).max(1);
    points[..n].copy_from_slice(&out[..n]);
    n
}

#[cfg(test)]
mod tests {
    use super::*;

    fn polygon() -> SupportPolygon {
        SupportPolygon {
            sole_half: Feet {
                right: [0.12, 0.07],
                left: [0.12, 0.07],
            },
            correction: [0.0; 2],
        }
    }

    fn config() -> SupportPolygonConfig {
        SupportPolygonConfig {
            enabled: true,
            margin: 0.02,
            load: 60.0,
            time_constant: 0.0,
        }
    }

    fn measurement(fz: [f64; 2]) -> Measurement {
        Measurement {
            foot_fz: Feet {
                right: fz[0],
                left: fz[1],
            },
            ..Default::default()
        }
    }

    const SOLES: Feet<[f64; 3]> = Feet {
        right: [0.3, -0.08, 0.0],
        left: [0.0, 0.08, 0.0],
    };

    #[test]
    fn one_loaded_sole_holds_the_commanded_zmp_on_it() {
        let mut p = polygon();
        // Only the left (rear) foot carries load; pref has moved onto the right foot.
        let m = measurement([10.0, 500.0]);
        let c = p.update(&config(), 0.005, &m, &SOLES, [0.3, -0.08]);
        // Nearest point of the shrunk left sole (x <= 0.10, y >= 0.03).
        assert!(
            (c[0] + 0.2).abs() < 1e-12 && (c[1] - 0.11).abs() < 1e-12,
            "{c:?}"
        );
        // Inside the sole: nothing.
        let c = p.update(&config(), 0.005, &m, &SOLES, [0.05, 0.1]);
        assert_eq!(c, [0.0, 0.0]);
    }

    #[test]
    fn both_loaded_soles_span_their_hull() {
        let mut p = polygon();
        let m = measurement([300.0, 300.0]);
        // Between the feet: inside the hull.
        assert_eq!(
            p.update(&config(), 0.005, &m, &SOLES, [0.15, 0.0]),
            [0.0; 2]
        );
        // Beyond the front toe: back onto the front edge of the right sole.
        let c = p.update(&config(), 0.005, &m, &SOLES, [0.5, -0.08]);
        assert!((c[0] + 0.1).abs() < 1e-12 && c[1].abs() < 1e-12, "{c:?}");
        // Outside the hull's diagonal edge: onto that edge, perpendicular.
        let q = [0.25, 0.1];
        let c = p.update(&config(), 0.005, &m, &SOLES, q);
        let r = [q[0] + c[0], q[1] + c[1]];
        // The hull's edge from the left sole's front outer corner (0.10, 0.13) to the right
        // sole's front inner corner (0.40, -0.03): r lies on it and c is perpendicular to it.
        let (a, b) = ([0.10, 0.13], [0.40, -0.03]);
        assert!(cross(a, b, r).abs() < 1e-12, "{r:?}");
        let d = [b[0] - a[0], b[1] - a[1]];
        assert!((c[0] * d[0] + c[1] * d[1]).abs() < 1e-12);
    }

    #[test]
    fn the_correction_holds_at_once_and_is_released_through_the_filter() {
        let mut p = polygon();
        let cfg = SupportPolygonConfig {
            time_constant: 0.015,
            ..config()
        };
        let m = measurement([10.0, 500.0]);
        // Growing: followed at once, the commanded ZMP never leaves the sole.
        let c = p.update(&cfg, 0.005, &m, &SOLES, [0.3, 0.08]);
        assert!((c[0] + 0.2).abs() < 1e-12 && c[1] == 0.0, "{c:?}");
        // Without support it is held.
        let held = p.update(&cfg, 0.005, &measurement([0.0, 0.0]), &SOLES, [9.0, 9.0]);
        assert_eq!(held, c);
        // The front foot takes load: released by a quarter (dt / (dt + T)) per cycle.
        let both = measurement([300.0, 300.0]);
        let c = p.update(&cfg, 0.005, &both, &SOLES, [0.3, -0.08]);
        assert!((c[0] + 0.15).abs() < 1e-12 && c[1] == 0.0, "{c:?}");
        // Only the front foot carries the robot: the commanded ZMP (0.15, -0.08) is moved onto
        // its sole at once, although the correction changes sign.
        let front = measurement([500.0, 10.0]);
        let c = p.update(&cfg, 0.005, &front, &SOLES, [0.3, -0.08]);
        assert!((c[0] + 0.1).abs() < 1e-12 && c[1] == 0.0, "{c:?}");
        let c = p.update(&cfg, 0.005, &front, &SOLES, [0.0, 0.08]);
        assert!(
            (c[0] - 0.2).abs() < 1e-12 && (c[1] + 0.11).abs() < 1e-12,
            "{c:?}"
        );
    }

    #[test]
    fn the_walk_waits_for_a_late_foot_until_it_takes_load() {
        let walk = crate::config::WalkConfig::default();
        let plan = GaitPlan::new(&walk).unwrap();
        let config = LateFootConfig {
            enabled: true,
            rate: 0.25,
            catch_up: true,
            max_hold: 0.02,
            ..Default::default()
        };
        let foot = plan.swing_foot(1);
        let fz = |landing: f64| {
            let mut m = measurement([500.0, 500.0]);
            m.foot_fz[foot] = landing;
            m
        };
        let double = Phase::Double { step: 1 };
        let mut late = LateFoot::default();
        // Standing before the first swing, and in the swing itself: never slowed.
        let stand = late.time(&config, 0.005, &plan, Phase::Double { step: 0 }, &fz(0.0));
        assert_eq!(stand, CycleInput::default());
        // After the planned touchdown, the landing foot unloaded: slowed, then loaded: real time
        // again with the catch-up reset, and not slowed again for that landing.
        assert_eq!(
            late.time(&config, 0.005, &plan, double, &fz(0.0)).rate,
            0.25
        );
        let back = late.time(&config, 0.005, &plan, double, &fz(100.0));
        assert_eq!(
            back,
            CycleInput {
                rate: 1.0,
                reset: true,
                ..CycleInput::default()
            }
        );
        let again = late.time(&config, 0.005, &plan, double, &fz(0.0));
        assert_eq!(again, CycleInput::default());
        // The next landing, never loaded: slowed for at most `max_hold` (4 cycles of 5 ms).
        let next = Phase::Double { step: 2 };
        let foot2 = plan.swing_foot(2);
        let mut m = measurement([500.0, 500.0]);
        m.foot_fz[foot2] = 0.0;
        let rates: Vec<f64> = (0..6)
            .map(|_| late.time(&config, 0.005, &plan, next, &m).rate)
            .collect();
        assert_eq!(rates, [0.25, 0.25, 0.25, 0.25, 1.0, 1.0]);
    }

    #[test]
    fn degenerate_and_hostile_hulls() {
        let q = [1.0, 1.0];
        let nearest = |points: &mut [[f64; 2]], q| {
            let n = hull(points);
            nearest_in_hull(&points[..n], q)
        };
        // A segment.
        let mut seg = [[0.0, 0.0], [2.0, 0.0], [2.0, 0.0], [0.0, 0.0]];
        assert_eq!(nearest(&mut seg, q), [1.0, 0.0]);
        // A point.
        let mut one = [[0.5, 0.5]; 4];
        assert_eq!(nearest(&mut one, q), [0.5, 0.5]);
        // NaN corners are left out.
        let mut bad = [[f64::NAN, 0.0], [0.0, 0.0], [0.0, 2.0], [2.0, 0.0]];
        let r = nearest(&mut bad, [2.0, 2.0]);
        assert!(
            (r[0] - 1.0).abs() < 1e-12 && (r[1] - 1.0).abs() < 1e-12,
            "{r:?}"
        );
        let mut none = [[f64::NAN; 2]; 4];
        assert_eq!(nearest(&mut none, q), q);
    }
}
