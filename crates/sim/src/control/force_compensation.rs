//! Section II.A of the paper: an external horizontal force `f` applied on the CoM is
//! equivalent to the auxiliary ZMP `paux = -f z_h / (M g)`, so the pattern generator can absorb
//! it. With `[force_compensation]` on, that term is added per axis to the `paux` of eq. (29),
//! to the preview reference, or split between the two
//! ([`crate::config::ForceCompensationConfig`], `path`); the force
//! is either *known* (a force sensor at the point of contact, [`Measurement::applied_force`]) or
//! *estimated* from the robot's own sensors by [`ForceEstimator`], which runs in every walk
//! (its estimate is logged either way).
//!
//! # The centre of pressure to expect
//!
//! The cart-table model with the force `f` at the CoM `x` (height `z_h`): the ground force
//! acts at the centre of pressure `p`, so horizontally `M x'' = M g (x - p) / z_h + f`, i.e.
//! `p = x - (z_h / g) x'' + f z_h / (M g)`. The pattern generator realises the cart-table ZMP
//! `x - (z_h / g) x''` = `pref + paux` (the commanded ZMP) for a robot *without* the force;
//! with it the centre of pressure of the same motion is `pref + paux + f z_h / (M g)` =
//! `pref + paux - paux_f` with `paux_f = -f z_h / (M g)`, the II.A term (the paper's Fig.
//! 2(a): the force moves the centre of pressure forward by `f z_h / (M g)`, the II.A term moves
//! the pattern's ZMP back by as much). With the term in `paux` the robot should therefore show
//! its centre of pressure at `pref + (paux - paux_f)`: where the rest of eq. (29) puts it, not
//! at the commanded ZMP. The ankle compliance's desired pressure and the tracking metrics use
//! that expected centre of pressure
//! ([`crate::control::controller::CycleReport::expected_cop_offset`]); aiming the compliance
//! at `pref + paux` instead drives the centre of pressure `|paux_f|` (6.9 cm at 50 N) against
//! the force, onto the sole's edge (docs/external-force.md measures both).
//!
//! # The three paths
//!
//! - `auxiliary` (the paper's form): `paux_f` enters the `paux` of eq. (29) and reaches the
//!   pattern through the inverse system. The stabilised inverse of eq. (23) realises a sustained
//!   `paux` only at about -12.5 % (the paper's Fig. 9(a)), so a sustained force does not move
//!   the pattern's CoM against it (measured at 50 N forward: `paux` -9.8 cm, the pattern's ZMP
//!   +1.2 cm and its CoM +1.3 cm from `pref`, against +0.2 / +0.4 cm with II.A off): the robot
//!   carries the force with its ankles, and its centre of pressure sits `f z_h / (M g)` ahead
//!   of the pattern's ZMP, on the sole's edge (docs/external-force.md). The plain inverse
//!   realises it fully but lets the CoM diverge from it (Fig. 7) until a reset, and eq. (28)
//!   can fold only a change of speed, not a constant offset, into virtual time.
//! - `reference`: `paux_f` shifts the reference ZMP of the whole preview horizon, held
//!   constant over it, as if the force were known to persist at its current value
//!   ([`zmp_core::BipedPattern::step_with`] with `CycleInput::reference_shift`): the pattern plans for `pref + paux_f` and
//!   moves its CoM against the force by `f z_h / (M g)`, so that the centre of pressure stays
//!   on `pref` (plus the rest of eq. 29).
//! - `split`: the share `s` = `[force_compensation].auxiliary_share` of `paux_f` through
//!   `paux` (as `auxiliary`, with its resets and eq. 28), the share `1 - s` through the
//!   reference (as `reference`).
//!
//! Every path is applied in the same variants as the auxiliary ZMP (none in the open loop).
//! # The estimator
//!
//! Newton's law for the whole robot, horizontally: `M c'' = F + f`, with `c` the whole-body
//! CoM, `F` the horizontal ground force on the feet and `f` the external force. So
//! `f = M c'' - F`, with
//! - `F` the foot force sensors' horizontal forces, sampled at every physics step and weighted
//!   as the second difference of `c` sees them ([`Measurement::ground_force_ramps`], below);
//! - `c` from the robot's kinematics: the waist orientation from the IMU quaternion and the 30
//!   measured joint angles give every link's CoM relative to the waist
//!   ([`crate::world::link_coms`]) and each sole's position ([`leg_fk`]), hence the CoM relative
//!   to each sole. A foot that has carried more than [`LOADED_FORCE`] for [`SETTLE_TIME`]
//!   without a break stands still, so the change of the CoM relative to it is the CoM's
//!   motion: the CoM velocity of a cycle is the force-weighted mean, over the feet standing at
//!   both its ends, of the change of the CoM relative to that foot, divided by the control
//!   period `dt`; its acceleration is the difference of two successive velocities over `dt`.
//!   A foot that has just taken load (the impact of a touchdown, a foot settling onto an
//!   uneven plate) still moves, so it is not used before [`SETTLE_TIME`]; without a standing
//!   foot the estimate is held.
//!
//! No world position enters (no simulator ground truth): only the IMU's orientation, the joint
//! encoders and velocities, and the foot force sensors. Unlike the LIPM form
//! `M (c'' - (g / z_h) (c - p))`, the linear momentum balance holds for the multibody robot
//! (its swing leg and upper body) and needs neither `z_h` nor the centre of pressure.
//!
//! All signals are of one instant: the IMU and the foot forces of a measurement are those of
//! the last physics step's forward pass, and the joint angles are taken at that instant too
//! ([`Measurement::joint_q_synced`]), not after the step's integration.
//!
//! Filter and delay: the second difference of the CoM over two control periods of `n` physics
//! steps sums the physics steps' ground forces with the weights of a triangle centred on the
//! last cycle's state ([`crate::world::sensing::GroundForceSampler`]); the last period's
//! rising half and this period's falling half of the sampled forces are that sum, so an
//! impact lasting a few physics steps cancels. The raw force `M c'' - F`, centred one control
//! period before the current cycle, then passes a first-order low-pass filter
//! `f <- f + a (raw - f)`, `a = dt / (dt + T)`, `T` = `[force_compensation].time_constant`
//! (50 ms by default): after a step of the external force the estimate reaches 63 % of the
//! step about `T + dt` later, 95 % about `3 T + dt` later (docs/external-force.md has the
//! measured numbers).

use mujoco::Model;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

use zmp_core::PreviewParams;

use crate::config::{CompensationMode, CompensationPath, ForceCompensationConfig};
use crate::control::ControlError;
use crate::world::kinematics::{leg_fk, LegGeometry};
use crate::world::link_coms::LinkComs;
use crate::world::robot::RobotIndex;
use crate::world::sensing::Measurement;
use crate::world::side::{Feet, Side};

/// Vertical force \[N\] above which a foot counts as loaded.
pub const LOADED_FORCE: f64 = 50.0;

/// How long \[s\] a foot must have been loaded without a break before it counts as standing
/// still under the robot (the reference of the CoM's motion): the impact of a touchdown, and
/// on uneven ground the foot settling onto its plate, move the foot for a few tens of
/// milliseconds after it takes load (docs/external-force.md measures the choice).
pub const SETTLE_TIME: f64 = 0.03;

/// The external horizontal force on the robot, estimated from its own sensors (see the module
/// documentation). Allocation-free after construction.
#[derive(Debug, Clone)]
pub struct ForceEstimator {
    links: LinkComs,
    legs: LegGeometry,
    /// Mass of each model body of the robot's tree, 0 for the others (rows of `xipos`).
    body_mass: Vec<f64>,
    /// The robot's mass `M` [kg].
    mass: f64,
    dt: f64,
    /// Filter coefficient `dt / (dt + T)`.
    alpha: f64,
    /// CoM relative to each sole `[x, y]` at the last cycle (world axes), `None` if that foot
    /// was not loaded.
    last_relative: Feet<Option<[f64; 2]>>,
    /// Consecutive cycles each foot has carried more than [`LOADED_FORCE`].
    loaded_cycles: Feet<u32>,
    /// Cycles of [`SETTLE_TIME`] (at least 1).
    settle_cycles: u32,
    /// CoM velocity over the last control period, if it was measurable.
    last_velocity: Option<[f64; 2]>,
    /// The rising half of the last control period's weighted ground force \[N\]
    /// ([`Measurement::ground_force_ramps`]).
    last_rise: [f64; 2],
    estimate: [f64; 2],
}

impl ForceEstimator {
    /// An estimator for `robot` of `model`, sampled every `dt` with filter time constant
    /// `time_constant`; `qpos` holds the joints of the robot's tree that are not measured (see
    /// [`LinkComs::new`]).
    pub fn new(
        model: &Model,
        robot: &RobotIndex,
        qpos: &[f64],
        dt: f64,
        time_constant: f64,
    ) -> Result<ForceEstimator, ControlError> {
        let body_mass = model
            .body_mass()
            .iter()
            .zip(model.body_rootid())
            .map(|(m, r)| {
                if usize::try_from(*r) == Ok(robot.waist_body) {
                    *m
                } else {
                    0.0
                }
            })
            .collect();
        Ok(ForceEstimator {
            links: LinkComs::new(model, robot, qpos)?,
            legs: LegGeometry::default(),
            body_mass,
            mass: robot.mass,
            dt,
            alpha: dt / (dt + time_constant),
            last_relative: Feet::default(),
            loaded_cycles: Feet::default(),
            settle_cycles: ((SETTLE_TIME / dt).round() as u32).max(1),
            last_velocity: None,
            last_rise: [0.0; 2],
            estimate: [0.0; 2],
        })
    }

    /// The current estimate `[fx, fy]` \[N\].
    pub fn estimate(&self) -> [f64; 2] {
        self.estimate
    }

    /// Takes one cycle's measurement and returns the new estimate `[fx, fy]` \[N\].
    pub fn update(&mut self, m: &Measurement) -> [f64; 2] {
        let [w, x, y, z] = m.imu_quat;
        let q = Quaternion::new(w, x, y, z);
        let rotation = if q.norm() > 1e-9 {
            UnitQuaternion::from_quaternion(q)
        } else {
            UnitQuaternion::identity()
        };
        // Everything relative to the waist origin, in world axes.
        let waist = Isometry3::from_parts(Translation3::identity(), rotation);
        let xipos = self.links.update(&waist, &m.joint_q_synced);
        let mut com = [0.0; 2];
        for (mass, p) in self.body_mass.iter().zip(xipos) {
            com[0] += mass * p[0];
            com[1] += mass * p[1];
        }
        let com = com.map(|c| c / self.mass);
        let mut relative = Feet::<Option<[f64; 2]>>::default();
        let mut sum = [0.0; 2];
        let mut weight = 0.0;
        for side in Side::BOTH {
            if m.foot_fz[side] <= LOADED_FORCE {
                self.loaded_cycles[side] = 0;
                continue;
            }
            self.loaded_cycles[side] = self.loaded_cycles[side].saturating_add(1);
            if self.loaded_cycles[side] < self.settle_cycles {
                continue;
            }
            let mut leg = [0.0; 6];
            leg.copy_from_slice(&m.joint_q_synced[RobotIndex::leg_joints(side)]);
            let sole: Vector3<f64> = rotation * leg_fk(&self.legs, side, &leg).translation.vector;
            let now = [com[0] - sole.x, com[1] - sole.y];
            relative[side] = Some(now);
            if let Some(before) = self.last_relative[side] {
                let w = m.foot_fz[side];
                for a in 0..2 {
                    sum[a] += w * (now[a] - before[a]);
                }
                weight += w;
            }
        }
        let velocity = (weight > 0.0).then(|| sum.map(|s| s / (weight * self.dt)));
        if let (Some(v), Some(before)) = (velocity, self.last_velocity) {
            let [_, fall] = m.ground_force_ramps;
            for a in 0..2 {
                // The second difference, centred on the last cycle's state, sees the physics
                // steps' ground forces through the triangle of the last period's rising and
                // this period's falling half.
                let ground = self.last_rise[a] + fall[a];
                let raw = self.mass * (v[a] - before[a]) / self.dt - ground;
                self.estimate[a] += self.alpha * (raw - self.estimate[a]);
            }
        }
        self.last_relative = relative;
        self.last_velocity = velocity;
        self.last_rise = m.ground_force_ramps[0];
        self.estimate
    }
}

/// What Section II.A gave in one cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ForceTerm {
    /// The estimator's force `[fx, fy]` \[N\] (computed in every walk).
    pub estimate: [f64; 2],
    /// The part of the term `-f z_h / (M g)` added to `paux` `[x, y]` \[m\]: all of it on
    /// the auxiliary path, the share `auxiliary_share` of it on the split path, 0 when
    /// switched off or on the reference path.
    pub paux: [f64; 2],
    /// The rest of the term, which goes through the preview reference
    /// ([`CompensationPath::Reference`], [`CompensationPath::Split`]), 0 otherwise.
    pub reference: [f64; 2],
}

/// Section II.A in the controller: the estimator and the switch.
#[derive(Debug, Clone)]
pub struct ForceCompensation {
    config: ForceCompensationConfig,
    estimator: ForceEstimator,
    /// `z_h / (M g)` [m/N].
    scale: f64,
}

impl ForceCompensation {
    /// For `robot` of `model` under `config`, with `z_h` and `g` of the pattern generator.
    pub fn new(
        config: ForceCompensationConfig,
        preview: &PreviewParams,
        model: &Model,
        robot: &RobotIndex,
        qpos: &[f64],
    ) -> Result<ForceCompensation, ControlError> {
        Ok(ForceCompensation {
            estimator: ForceEstimator::new(model, robot, qpos, preview.dt, config.time_constant)?,
            scale: preview.zc / (robot.mass * preview.g),
            config,
        })
    }

    /// One cycle: updates the estimate from `m` and returns it with the term of the known
    /// (sensed) or estimated force, `-f z_h / (M g)` per axis, on its configured path.
    pub fn update(&mut self, m: &Measurement) -> ForceTerm {
        let estimate = self.estimator.update(m);
        let term = if self.config.enabled {
            let f = match self.config.mode {
                CompensationMode::Known => [m.applied_force[0], m.applied_force[1]],
                CompensationMode::Estimated => estimate,
            };
            f.map(|f| -f * self.scale)
        } else {
            [0.0; 2]
        };
        let (paux, reference) = match self.config.path {
            CompensationPath::Auxiliary => (term, [0.0; 2]),
            CompensationPath::Reference => ([0.0; 2], term),
            CompensationPath::Split => {
                let paux = term.map(|t| self.config.auxiliary_share * t);
                (paux, [0, 1].map(|a| term[a] - paux[a]))
            }
        };
        ForceTerm {
            estimate,
            paux,
            reference,
        }
    }
}
