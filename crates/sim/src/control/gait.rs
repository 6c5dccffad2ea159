//! The footstep plan of a straight walk, as functions of virtual time `tau`.
//!
//! Everything that follows the plan — support phase, footholds, swing-foot phase and the
//! reference ZMP of both axes — is evaluated on `tau`, never on simulation time, so that a
//! jump of virtual time at a reset (eq. 28) shifts the whole gait consistently (docs/method.md#virtual-time).
//!
//! The walk: both feet start side by side at `x = 0`, `y = ±foot_y`. There are `steps` swing
//! phases, right foot first. Swings `1..steps-1` put the swing foot `step_length` ahead of the
//! stance foot (footprint `i` at `x = i L`, one footprint per terrain plate); the last swing
//! brings the trailing foot alongside the leading one, so the walk starts and ends in double
//! support. Timing: an initial double support until `start`, then per step a single support of
//! `single_support` and a double support of `double_support`.
//!
//! The reference ZMP (docs/method.md#reference-zmp-of-a-walk, both axes): at the midpoint of the feet before the walk;
//! moving to the first stance foot during the last `double_support` before `start`; on the
//! stance foot in single support; moving linearly to the next stance foot in double support;
//! after the last step, to the midpoint of the final feet.

use crate::config::PlanConfig;
use crate::world::kinematics::Side;

/// Support phase at some virtual time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Phase {
    /// Both feet on the ground. `step` is the number of swings completed so far.
    Double { step: usize },
    /// One foot swinging: swing `step` (1-based) of `swing`, with phase `s` in `[0, 1)`.
    Single { step: usize, swing: Side, s: f64 },
}

impl Phase {
    /// Number of swings completed in this phase.
    pub fn steps_done(&self) -> usize {
        match *self {
            Phase::Single { step, .. } => step - 1,
            Phase::Double { step } => step,
        }
    }

    /// A small integer code for logs: 0 double support, 1 right foot swinging, 2 left.
    pub fn code(&self) -> u8 {
        match self {
            Phase::Double { .. } => 0,
            Phase::Single {
                swing: Side::Right, ..
            } => 1,
            Phase::Single {
                swing: Side::Left, ..
            } => 2,
        }
    }
}

/// A planned foothold: where a foot stands, on nominally flat ground at `z = 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Foothold {
    pub x: f64,
    pub y: f64,
}

/// The footstep plan: validated parameters and the derived timing.
#[derive(Debug, Clone, PartialEq)]
pub struct GaitPlan {
    params: PlanConfig,
}

impl GaitPlan {
    /// The plan of `params`. Precondition: `params` passed [`crate::config::WalkConfig::validate`]
    /// (positive durations, `start >= double_support`, at least one step).
    pub fn new(params: PlanConfig) -> GaitPlan {
        GaitPlan { params }
    }

    pub fn params(&self) -> &PlanConfig {
        &self.params
    }

    /// Duration of one step (single plus double support).
    fn period(&self) -> f64 {
        self.params.single_support + self.params.double_support
    }

    /// Virtual time at which the last double support ends and the robot stands still.
    pub fn end_time(&self) -> f64 {
        self.params.start + self.params.steps as f64 * self.period()
    }

    /// The foot that swings in swing `i` (1-based): right first, then alternating.
    pub fn swing_foot(&self, i: usize) -> Side {
        if i % 2 == 1 {
            Side::Right
        } else {
            Side::Left
        }
    }

    /// Where `foot` stands after `done` swings.
    pub fn foothold(&self, foot: Side, done: usize) -> Foothold {
        let p = &self.params;
        // Swings of this foot so far; footprint of swing i lands at min(i, steps - 1) * L.
        let last_swing = (1..=done.min(p.steps))
            .rev()
            .find(|&i| self.swing_foot(i) == foot);
        let x = match last_swing {
            Some(i) => i.min(p.steps - 1) as f64 * p.step_length,
            None => 0.0,
        };
        Foothold {
            x,
            y: foot.lateral_sign() * 0.5 * p.step_width,
        }
    }

    /// Support phase at virtual time `tau`.
    pub fn phase(&self, tau: f64) -> Phase {
        let p = &self.params;
        if tau < p.start {
            return Phase::Double { step: 0 };
        }
        let since = tau - p.start;
        let k = (since / self.period()).floor();
        if k >= p.steps as f64 {
            return Phase::Double { step: p.steps };
        }
        let step = k as usize + 1;
        let within = since - k * self.period();
        if within < p.single_support {
            Phase::Single {
                step,
                swing: self.swing_foot(step),
                s: within / p.single_support,
            }
        } else {
            Phase::Double { step }
        }
    }

    /// Reference ZMP `(x, y)` at virtual time `tau` (see the module doc).
    pub fn reference_zmp(&self, tau: f64) -> (f64, f64) {
        let p = &self.params;
        let mid = |a: Foothold, b: Foothold| ((a.x + b.x) / 2.0, (a.y + b.y) / 2.0);
        let lerp =
            |a: (f64, f64), b: (f64, f64), s: f64| (a.0 + (b.0 - a.0) * s, a.1 + (b.1 - a.1) * s);
        let stance_of = |step: usize| {
            let foot = self.swing_foot(step).other();
            let h = self.foothold(foot, step - 1);
            (h.x, h.y)
        };
        let initial = mid(self.foothold(Side::Right, 0), self.foothold(Side::Left, 0));
        if tau < p.start - p.double_support {
            return initial;
        }
        if tau < p.start {
            let s = (tau - (p.start - p.double_support)) / p.double_support;
            return lerp(initial, stance_of(1), s);
        }
        match self.phase(tau) {
            Phase::Single { step, .. } => stance_of(step),
            Phase::Double { step } if step >= p.steps && tau >= self.end_time() => mid(
                self.foothold(Side::Right, p.steps),
                self.foothold(Side::Left, p.steps),
            ),
            Phase::Double { step } => {
                let ds_start = p.start + (step - 1) as f64 * self.period() + p.single_support;
                let s = ((tau - ds_start) / p.double_support).clamp(0.0, 1.0);
                let to = if step >= p.steps {
                    mid(
                        self.foothold(Side::Right, p.steps),
                        self.foothold(Side::Left, p.steps),
                    )
                } else {
                    stance_of(step + 1)
                };
                lerp(stance_of(step), to, s)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan() -> GaitPlan {
        GaitPlan::new(PlanConfig::default())
    }

    #[test]
    fn footholds_advance_one_plate_per_step_and_close() {
        let g = plan();
        // After swing 1 the right foot is at L, after swing 2 the left foot at 2L, ...
        assert_eq!(g.foothold(Side::Right, 1).x, 0.3);
        assert_eq!(g.foothold(Side::Left, 1).x, 0.0);
        assert!((g.foothold(Side::Left, 2).x - 0.6).abs() < 1e-12);
        // The closing (10th) swing brings the left foot beside the right at 9L.
        let r = g.foothold(Side::Right, 10);
        let l = g.foothold(Side::Left, 10);
        assert!((r.x - 2.7).abs() < 1e-12 && (l.x - 2.7).abs() < 1e-12);
        assert_eq!(r.y, -0.08);
        assert_eq!(l.y, 0.08);
    }

    #[test]
    fn phases_follow_the_paper_timing() {
        let g = plan();
        assert_eq!(g.phase(0.5), Phase::Double { step: 0 });
        match g.phase(1.35) {
            Phase::Single { step, swing, s } => {
                assert_eq!((step, swing), (1, Side::Right));
                assert!((s - 0.5).abs() < 1e-12);
            }
            other => panic!("expected single support, got {other:?}"),
        }
        assert_eq!(g.phase(1.75), Phase::Double { step: 1 });
        assert_eq!(g.end_time(), 9.0);
        assert_eq!(g.phase(9.5), Phase::Double { step: 10 });
    }

    #[test]
    fn reference_zmp_sits_on_the_stance_foot_and_is_continuous() {
        let g = plan();
        assert_eq!(g.reference_zmp(0.0), (0.0, 0.0));
        assert_eq!(g.reference_zmp(1.3), (0.0, 0.08)); // step 1: left stance
        assert_eq!(g.reference_zmp(2.1), (0.3, -0.08)); // step 2: right stance at L
        let end = g.reference_zmp(20.0);
        assert!((end.0 - 2.7).abs() < 1e-12 && end.1 == 0.0);
        let mut prev = g.reference_zmp(0.0);
        let mut t = 0.0;
        while t < 10.0 {
            let now = g.reference_zmp(t);
            // Fastest change: 0.16 m over a 0.1 s double support, i.e. 8 mm per 5 ms.
            assert!((now.0 - prev.0).abs() <= 0.0151 && (now.1 - prev.1).abs() <= 0.0081);
            prev = now;
            t += 0.005;
        }
    }
}
