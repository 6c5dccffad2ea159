//! The footstep plan of a walk, as functions of virtual time `tau`.
//!
//! Everything that follows the plan — support phase, footholds (sole centre and yaw),
//! swing-foot phase and the reference ZMP of both axes — is evaluated on `tau`, never on
//! simulation time, so that a jump of virtual time at a reset (eq. 28) shifts the whole gait
//! consistently (docs/method.md#virtual-time).
//!
//! The plan is a [`zmp_core::FootstepPlan`]: a `--footsteps` file (docs/footsteps.md), or the
//! straight walk of `[plan]` written as one ([`FootstepPlan::straight`]): both feet side by
//! side at `x = 0`, `y = ±step_width / 2`; `steps` swings, right foot first; swings
//! `1..steps-1` put the swing foot `step_length` ahead of the stance foot (footprint `i` at
//! `x = i L`, one footprint per terrain plate); the last swing brings the trailing foot
//! alongside the leading one, so the walk starts and ends in double support. Timing: an
//! initial double support until `start`, then per step its single and its double support.
//!
//! The reference ZMP (docs/method.md#reference-zmp-of-a-walk, both axes): at the midpoint of
//! the feet before the walk; moving to the first stance foot during the first step's double
//! support before `start`; on the stance foot in single support; moving linearly to the next
//! stance foot in double support; after the last step, to the midpoint of the final feet.
//!
//! The phase boundaries (lift-offs, touchdowns) lie on the control grid, and so do the control
//! samples, but virtual time is a sum of `rate dt` increments (and of the shifts of eq. 28),
//! whose rounding error wanders either side of the grid along a walk (about 1e-13 s after ten
//! steps, 1e-10 s after two hundred). A sample on a boundary belongs to the phase it closes
//! ([`BOUNDARY_TOLERANCE`]): the last sample of a swing commands its end (`s = 1`, the foot on
//! its foothold at ground height) before the touchdown handling takes over, and the first
//! sample after a lift-off is one sample into the swing. Without that, which of the two
//! phases a boundary sample fell in changed with the sign of the rounding error, and the
//! gait of a long walk with it (docs/walk-quality.md#long-walks).

use zmp_core::{Foot, FootPose, FootstepPlan, StepPhase};

use crate::config::ConfigError;
use crate::config::WalkConfig;
use crate::world::kinematics::Side;

/// How far after a phase boundary virtual time must be for the next phase to begin \[s\]:
/// far above the rounding error of virtual time over any walk, far below a control period.
pub const BOUNDARY_TOLERANCE: f64 = 1e-6;

/// Support phase at some virtual time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Phase {
    /// Both feet on the ground. `step` is the number of swings completed so far.
    Double { step: usize },
    /// One foot swinging: swing `step` (1-based) of `swing`, with phase `s` in `(0, 1]`.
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

/// A planned foothold: where a foot stands, on nominally flat ground at `z = 0`: its sole
/// centre and the yaw of its sole \[rad\].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Foothold {
    pub x: f64,
    pub y: f64,
    pub yaw: f64,
}

impl From<FootPose> for Foothold {
    fn from(p: FootPose) -> Self {
        Foothold {
            x: p.x,
            y: p.y,
            yaw: p.yaw,
        }
    }
}

/// The foot of a side.
pub fn foot(side: Side) -> Foot {
    match side {
        Side::Right => Foot::Right,
        Side::Left => Foot::Left,
    }
}

/// The side of a foot.
pub fn side(foot: Foot) -> Side {
    match foot {
        Foot::Right => Side::Right,
        Foot::Left => Side::Left,
    }
}

/// The footstep plan of a walk.
#[derive(Debug, Clone, PartialEq)]
pub struct GaitPlan {
    steps: FootstepPlan,
}

impl GaitPlan {
    /// The plan of `config`: its `footsteps` if it has them, else the straight walk of its
    /// `[plan]`. Precondition: `config` passed [`crate::config::WalkConfig::validate`]
    /// (positive durations, `start >= double_support`, at least one step).
    pub fn new(config: &WalkConfig) -> Result<GaitPlan, ConfigError> {
        let steps = match &config.footsteps {
            Some(plan) => plan.clone(),
            None => {
                let p = &config.plan;
                FootstepPlan::straight(
                    p.steps,
                    p.step_length,
                    p.step_width,
                    p.single_support,
                    p.double_support,
                    p.start,
                )
                .map_err(|e| ConfigError::BuiltIn {
                    key: "plan.steps".into(),
                    reason: e.reason,
                })?
            }
        };
        Ok(GaitPlan { steps })
    }

    /// The footsteps.
    pub fn footsteps(&self) -> &FootstepPlan {
        &self.steps
    }

    /// The footsteps, to re-plan them online ([`crate::control::steering`]).
    pub fn footsteps_mut(&mut self) -> &mut FootstepPlan {
        &mut self.steps
    }

    /// Number of swings, the closing one included.
    pub fn steps(&self) -> usize {
        self.steps.len()
    }

    /// Virtual time of the lift-off of swing `i` (1-based); past the last, the end of the plan.
    pub fn lift_off(&self, i: usize) -> f64 {
        self.steps.lift_off(i)
    }

    /// The single- and double-support durations of swing `i` (1-based; the last swing's
    /// beyond the plan).
    pub fn durations(&self, i: usize) -> (f64, f64) {
        let steps = self.steps.steps();
        let s = steps[i.clamp(1, steps.len()) - 1];
        (s.single_support, s.double_support)
    }

    /// Virtual time at which the last double support ends and the robot stands still.
    pub fn end_time(&self) -> f64 {
        self.steps.end_time()
    }

    /// The foot that swings in swing `i` (1-based).
    pub fn swing_foot(&self, i: usize) -> Side {
        side(self.steps.swing_foot(i))
    }

    /// Where `foot` stands after `done` swings.
    pub fn foothold(&self, foot_side: Side, done: usize) -> Foothold {
        self.steps.foothold(foot(foot_side), done).into()
    }

    /// Support phase at virtual time `tau`; a `tau` within [`BOUNDARY_TOLERANCE`] after a
    /// boundary is still in the phase the boundary ends (the module doc), and the swing phase
    /// `s` is that of `tau` itself, up to 1.
    pub fn phase(&self, tau: f64) -> Phase {
        match self.steps.phase(tau - BOUNDARY_TOLERANCE) {
            StepPhase::Double { done } => Phase::Double { step: done },
            StepPhase::Single { step, foot, .. } => {
                let single = self.durations(step).0;
                Phase::Single {
                    step,
                    swing: side(foot),
                    s: ((tau - self.lift_off(step)) / single).clamp(0.0, 1.0),
                }
            }
        }
    }

    /// Reference ZMP `(x, y)` at virtual time `tau` (see the module doc).
    pub fn reference_zmp(&self, tau: f64) -> (f64, f64) {
        self.steps.reference_zmp(tau)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan() -> GaitPlan {
        GaitPlan::new(&WalkConfig::default()).unwrap()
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
        // A sample on a boundary closes the phase before it, on either side of the rounding.
        for eps in [0.0, 1e-12, -1e-12] {
            assert_eq!(g.phase(1.0 + eps), Phase::Double { step: 0 });
            assert!(
                matches!(g.phase(1.7 + eps), Phase::Single { step: 1, s, .. } if (s - 1.0).abs() < 1e-9)
            );
            assert!(matches!(g.phase(1.705 + eps), Phase::Double { step: 1 }));
            assert!(
                matches!(g.phase(1.005 + eps), Phase::Single { step: 1, s, .. } if (s - 0.005 / 0.7).abs() < 1e-9)
            );
        }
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
