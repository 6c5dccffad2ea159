//! The walking controller of docs/method.md#closed-loop, run every 5 ms.
//!
//! Each cycle:
//! 1. eq. (29) turns the measured body lean, its rate and the ZMP error into the auxiliary
//!    ZMP of both axes: `paux = k1 theta + k2 theta' + k3 (pref - p)`, with the forward lean
//!    for `x` and the sideways lean for `y`; with `[support_polygon]` (Section II.B,
//!    [`crate::control::support_polygon`]) `paux` also carries the correction that moves the
//!    commanded ZMP `pref + paux` into the support polygon the loaded feet really make;
//! 2. the two-axis pattern generator ([`zmp_core::BipedPattern`]) realises `paux` through the
//!    inverse systems (stabilised or plain) and, when the reset trigger fires, resets them and
//!    adjusts virtual time (eq. 24, 28);
//! 3. the footstep plan ([`crate::control::gait`]) evaluated at the new virtual time gives the stance
//!    and swing foot targets; the pattern CoM gives the waist position that puts the
//!    whole-body CoM on it (solved with the link CoM kinematics of
//!    [`crate::world::link_coms`]);
//! 4. closed-form leg inverse kinematics turns waist and sole poses into joint targets for the
//!    position servos; chest, head and arms hold the half-sitting posture.
//!
//! Touchdown handling (switchable, applied to every variant alike): the swing foot stops
//! descending where it meets the ground, and a foot that has not met the ground at the
//! planned touchdown keeps descending slowly until it does; the foot then stands at the height
//! where it landed. The controller knows nothing of the terrain beyond those touchdowns.
//!
//! External force (switchable, [`crate::config::ForceCompensationConfig`], Section II.A): a
//! known or estimated horizontal force `f` adds `-f z_h / (M g)` to the `paux` of eq. (29),
//! to the preview reference over the whole horizon, or a share to each
//! ([`crate::control::force_compensation`]). Either way the centre of pressure the robot
//! should show is then the pattern's ZMP shifted by `f z_h / (M g)`, i.e. without that term
//! ([`CycleReport::expected_cop_offset`]): the ankle compliance's desired pressure is that
//! expected centre of pressure.
//!
//! Foot placement feedback (switchable, [`crate::config::PlacementConfig`]): late in the swing
//! the measured sole position is fed back into the swing foot's horizontal target, so that the
//! foot lands on its planned foothold in the world although the legs are commanded relative to
//! a waist whose real pose lags the commanded one; once landed, the correction decays, and the
//! stance leg takes the body back onto the pattern over the foot.

use std::sync::atomic::{AtomicBool, Ordering};

use mujoco::{Data, Model};
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use zmp_core::{AuxConfig, BipedPattern, CycleInput, PreviewGains, ReferenceTrack};

use crate::config::commands::VelocityCommand;
use crate::config::{PlacementConfig, SwingConfig, WalkConfig};
use crate::control::compliance::{to_sole, FootCompliance};
use crate::control::force_compensation::ForceCompensation;
use crate::control::gait::{GaitPlan, Phase};
use crate::control::load_transfer::LoadTransfer;
use crate::control::multibody::MultibodyZmp;
use crate::control::online_correction::{OnlineCorrection, ShadowStart, CATCH_UP};
use crate::control::steering::Steering;
use crate::control::support_height::SupportHeight;
use crate::control::support_polygon::{LateFoot, SupportPolygon};
use crate::control::swing::{swing_height, swing_horizontal};
use crate::control::ControlError;
use crate::world::kinematics::{leg_ik_limited, LegGeometry};
use crate::world::link_coms::LinkComs;
use crate::world::robot::RobotIndex;
use crate::world::sensing::Measurement;
use crate::world::side::{Feet, Side};

/// How often the multibody correction before a walk polls the stop flag [samples of the plan]:
/// a few milliseconds of work each.
pub const STOP_POLL_SAMPLES: usize = 200;

/// How long past its plan's end a steered walk's reference is sampled \[s\]; after that it
/// holds its last value, the midpoint of the final feet.
const REFERENCE_TAIL: f64 = 2.0;

/// How long a steered walk's reference has room for pauses in all (stopped by the timeout and
/// started again) \[s\]: a command after that does not start it again.
pub const MAX_PAUSES: f64 = 60.0;

/// What one cycle decided, for logs and summaries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleReport {
    /// Virtual time of this cycle.
    pub tau: f64,
    /// Virtual time of the targets just commanded (the next cycle's).
    pub tau_next: f64,
    /// Support phase at `tau_next`.
    pub phase: Phase,
    /// Reference ZMP `pref(tau)` `[x, y]`.
    pub pref: [f64; 2],
    /// Auxiliary ZMP `[x, y]` given to the pattern generator: eq. (29)'s with the Section
    /// II.A term, plus `paux_support`.
    pub paux: [f64; 2],
    /// The part of `paux` that moves the commanded ZMP into the measured support polygon
    /// (Section II.B, [`crate::control::support_polygon`]); 0 without it.
    pub paux_support: [f64; 2],
    /// Rate of virtual time this cycle: `tau` advanced by `time_rate dt` before any shift of
    /// eq. (28); below 1 only while `[late_foot]` waits for a late foot.
    pub time_rate: f64,
    /// The external force estimated from the robot's own sensors `[fx, fy]` \[N\]
    /// ([`crate::control::force_compensation`]).
    pub force_estimate: [f64; 2],
    /// The Section II.A term `-f z_h / (M g)` `[x, y]` \[m\] (0 when off or in the open
    /// loop), on its path: in `paux`, in the preview reference (`reference_shift`), or split
    /// between the two.
    pub paux_force: [f64; 2],
    /// The part of `paux_force` that shifts the preview reference instead of entering `paux`
    /// (`[force_compensation].path = "reference"`, or the share `1 - auxiliary_share` with
    /// `"split"`; [`zmp_core::BipedPattern::step_with`]);
    /// 0 otherwise.
    pub reference_shift: [f64; 2],
    /// Inverse-system output `[x, y]`.
    pub uaux: [f64; 2],
    /// Pattern CoM `[x, y]` commanded for the next cycle.
    pub com_ref: [f64; 2],
    /// Sole-centre targets `[right, left]`.
    pub footholds: Feet<[f64; 3]>,
    /// Yaw of the sole targets `[right, left]` \[rad\] (the plan's, interpolated in a swing).
    pub foot_yaw: Feet<f64>,
    /// A reset happened this cycle (with its tau jump).
    pub reset: Option<zmp_core::Reset>,
    /// Whole-body CoM `[x, y]` of the commanded configuration (link CoM kinematics): what the
    /// waist solve achieved for `com_ref`.
    pub com_cmd: [f64; 2],
    /// Multibody ZMP `[x, y]` of the commanded whole-body motion at this cycle's sample
    /// ([`crate::control::multibody`], from the commanded configurations of the last, this and the next
    /// sample); `None` for the first two cycles.
    pub zmp_model: Option<[f64; 2]>,
}

impl CycleReport {
    /// Where the centre of pressure should be relative to `pref`: `paux` without the Section
    /// II.A term it contains. The pattern realises the commanded ZMP `pref + paux` (plus
    /// `reference_shift`) for a robot without external force; the force `f` at the CoM
    /// moves the centre of pressure of that motion by `f z_h / (M g) = -paux_force`
    /// (docs/external-force.md), so the robot should show `pref + paux - (paux_force -
    /// reference_shift)`. Exactly `paux` without Section II.A.
    pub fn expected_cop_offset(&self) -> [f64; 2] {
        [0, 1].map(|a| self.paux[a] - (self.paux_force[a] - self.reference_shift[a]))
    }
}

/// Per-foot touchdown state.
#[derive(Debug, Clone, Copy, PartialEq)]
struct FootState {
    /// Height of the ground where this foot last landed (0 until it lands elsewhere).
    ground_z: f64,
    /// The current swing of this foot has met the ground.
    landed: bool,
    /// Target height of a foot searching for the ground after the planned touchdown.
    search_z: f64,
    /// Correction of this foot's horizontal target ([`crate::config::PlacementConfig`]).
    placement: [f64; 2],
}

/// The closed-loop walking controller.
pub struct WalkController {
    config: WalkConfig,
    robot: RobotIndex,
    legs: LegGeometry,
    plan: GaitPlan,
    pattern: BipedPattern,
    /// Link CoMs of the commanded configuration, to find the waist that puts the CoM on the
    /// pattern; they stay from the last solve for the multibody ZMP.
    links: LinkComs,
    /// Waist minus whole-body CoM, horizontal, from the last solve.
    waist_offset: [f64; 2],
    /// Waist height above the support in half-sitting.
    waist_height: f64,
    feet: Feet<FootState>,
    compliance: FootCompliance,
    /// Sole targets of the last cycle.
    last_footholds: Feet<[f64; 3]>,
    /// Offset of the commanded soles from the plan after a jump of virtual time.
    foot_offset: Feet<[f64; 3]>,
    /// Yaw of the sole targets of the last cycle.
    last_yaw: Feet<f64>,
    /// Offset of the commanded soles' yaw from the plan after a jump of virtual time.
    yaw_offset: Feet<f64>,
    /// Low-pass filtered measured ZMP (plan frame).
    zmp_filtered: Option<[f64; 2]>,
    /// Swing count of the last cycle's phase, to detect lift-off.
    last_swing: Option<(usize, Side)>,
    /// Joint targets in [`crate::world::robot::JOINT_NAMES`] order.
    targets: [f64; 30],
    /// Joint targets of the last cycle.
    last_targets: [f64; 30],
    /// What the servos get: `targets` with the velocity feed-forward.
    servo_targets: [f64; 30],
    ik_clamps: usize,
    /// ZMP of the commanded whole-body motion (diagnostic).
    model_zmp: MultibodyZmp,
    /// The auxiliary ZMP of the measured support polygon (Section II.B).
    support: SupportPolygon,
    /// The wait for a late foot on virtual time (`[late_foot]`).
    late_foot: LateFoot,
    /// `[load_transfer]`: the feet's height difference.
    load_transfer: LoadTransfer,
    /// The waist's height over the support's ground (`touchdown.height_follow`).
    support_height: SupportHeight,
    /// Section II.A: the force estimator and the `paux` term.
    force: ForceCompensation,
    /// The online footstep planner of a steered walk ([`crate::control::steering`]).
    steering: Option<Steering>,
    /// The multibody correction of a steered walk, online
    /// ([`crate::control::online_correction`]).
    online: Option<OnlineCorrection>,
    /// The shadow of `online` has not run yet: its first run goes the whole lead at once.
    shadow_unstarted: bool,
}

impl WalkController {
    /// A controller for the robot standing in `data` (half-sitting, settled): the pattern
    /// starts at its measured CoM. `None` if `stop` was set while the multibody correction
    /// ran (it is polled every [`STOP_POLL_SAMPLES`] samples of the plan).
    pub fn new(
        config: WalkConfig,
        model: &Model,
        data: &Data,
        robot: RobotIndex,
        stop: &AtomicBool,
    ) -> Result<Option<WalkController>, ControlError> {
        let mut plan = GaitPlan::new(&config)?;
        let dt = config.preview.dt;
        let mut span = plan.end_time() + 10.0 + config.preview.horizon as f64 * dt;
        let steering = config.commands.as_ref().map(|c| {
            // Room for every step a steered walk may plan and its pauses: re-planning never
            // allocates.
            plan.footsteps_mut().reserve(config.plan.steps + 2);
            span += MAX_PAUSES;
            Steering::new(
                &config.plan,
                config.plan.steps,
                c.timeout,
                span - REFERENCE_TAIL,
            )
        });
        let gains = PreviewGains::new(&config.preview)?;
        let track_x = ReferenceTrack::from_fn(dt, span, |t| plan.reference_zmp(t).0)?;
        let track_y = ReferenceTrack::from_fn(dt, span, |t| plan.reference_zmp(t).1)?;
        let com = data.subtree_com()[robot.waist_body];
        let pattern = BipedPattern::new(
            gains.clone(),
            [track_x, track_y],
            [com[0], com[1]],
            config.aux(),
        )?;
        let waist = data.xpos()[robot.waist_body];
        let soles = robot.sole_site.map(|s| data.site_xpos()[s]);
        let waist_height = waist[2] - 0.5 * (soles.right[2] + soles.left[2]);
        let mut targets = robot.half_sitting;
        for side in Side::BOTH {
            for (t, adr) in targets[RobotIndex::leg_joints(side)]
                .iter_mut()
                .zip(&robot.joint_qpos[RobotIndex::leg_joints(side)])
            {
                *t = data.qpos()[*adr];
            }
        }
        let links = LinkComs::new(model, &robot, data.qpos())?;
        let force = ForceCompensation::new(
            config.force_compensation,
            &config.preview,
            model,
            &robot,
            data.qpos(),
        )?;
        let correction = config.multibody_correction;
        // A steered walk's plan changes as it walks: its correction is computed online.
        let online = (correction.enabled && steering.is_some()).then(|| {
            OnlineCorrection::new(
                gains.clone(),
                pattern.tracks().clone(),
                [com[0], com[1]],
                (model, robot.waist_body),
                ShadowStart {
                    links: &links,
                    targets,
                    waist_offset: [waist[0] - com[0], waist[1] - com[1]],
                    waist_height,
                },
                config.swing,
            )
        });
        let mut controller = WalkController {
            waist_offset: [waist[0] - com[0], waist[1] - com[1]],
            waist_height,
            feet: Feet::from_fn(|_| FootState {
                ground_z: 0.0,
                landed: true,
                search_z: 0.0,
                placement: [0.0; 2],
            }),
            compliance: FootCompliance::default(),
            last_footholds: robot.sole_site.map(|s| data.site_xpos()[s]),
            foot_offset: Feet::default(),
            last_yaw: Feet::from_fn(|side| plan.foothold(side, 0).yaw),
            yaw_offset: Feet::default(),
            zmp_filtered: None,
            last_swing: None,
            targets,
            last_targets: targets,
            servo_targets: targets,
            ik_clamps: 0,
            model_zmp: MultibodyZmp::new(model, robot.waist_body, dt),
            support: SupportPolygon::new(model, &robot)?,
            late_foot: LateFoot::default(),
            load_transfer: LoadTransfer::default(),
            support_height: SupportHeight::default(),
            force,
            config,
            robot,
            legs: LegGeometry::default(),
            plan,
            pattern,
            links,
            steering,
            online,
            shadow_unstarted: true,
        };
        if correction.enabled
            && controller.steering.is_none()
            && !controller.correct_reference(correction.iterations, [com[0], com[1]], stop)?
        {
            return Ok(None);
        }
        Ok(Some(controller))
    }

    /// The multibody correction of the reference ZMP (see
    /// [`crate::config::MultibodyCorrectionConfig`]): replaces the pattern by one whose preview
    /// tracks are `pref - c`. Runs before the walk (allocates); leaves the controller's state
    /// as it was. Returns `false`, the pattern unchanged, if `stop` was set meanwhile.
    fn correct_reference(
        &mut self,
        iterations: usize,
        com: [f64; 2],
        stop: &AtomicBool,
    ) -> Result<bool, ControlError> {
        let dt = self.config.preview.dt;
        let gains = PreviewGains::new(&self.config.preview)?;
        let original: [Vec<f64>; 2] = [0, 1].map(|a| self.pattern.tracks()[a].samples().to_vec());
        let samples = ((self.plan.end_time() + 2.0) / dt).ceil() as usize;
        let samples = samples.min(original[0].len());
        let mut correction = [vec![0.0; original[0].len()], vec![0.0; original[1].len()]];
        let saved = (self.targets, self.waist_offset);
        let dry_aux = AuxConfig {
            reset: None,
            ..self.config.aux()
        };
        let mut tracks = self.pattern.tracks().clone();
        for _ in 0..iterations {
            let mut pattern = BipedPattern::new(gains.clone(), tracks.clone(), com, dry_aux)?;
            self.model_zmp.clear();
            for k in 0..samples {
                if k % STOP_POLL_SAMPLES == 0 && stop.load(Ordering::Relaxed) {
                    (self.targets, self.waist_offset) = saved;
                    self.model_zmp.clear();
                    return Ok(false);
                }
                let out = pattern.step([0.0; 2]);
                let (footholds, yaw) = planned_soles(&self.plan, pattern.tau(), &self.config.swing);
                let com_ref = [out.next[0].x, out.next[1].x];
                let flat = Feet::default();
                self.solve_whole_body(com_ref, self.waist_height, &footholds, yaw, &flat)?;
                // The ZMP of sample k (the configuration commanded at sample k - 1 was for k).
                if let (Some(z), true) = (self.model_zmp.push(self.links.xipos(), 0.0), k >= 1) {
                    for axis in 0..2 {
                        correction[axis][k] += z[axis] - original[axis][k];
                    }
                }
            }
            let next = [0, 1].map(|a| {
                let v: Vec<f64> = original[a]
                    .iter()
                    .zip(&correction[a])
                    .map(|(p, c)| p - c)
                    .collect();
                ReferenceTrack::from_samples(dt, v)
            });
            let [x, y] = next;
            tracks = [x?, y?];
        }
        self.pattern = BipedPattern::new(gains, tracks, com, self.config.aux())?;
        self.model_zmp.clear();
        (self.targets, self.waist_offset) = saved;
        self.last_targets = self.targets;
        self.ik_clamps = 0;
        Ok(true)
    }

    /// A steered walk ([`crate::control::steering`]): notes the command the source gave at
    /// time `t` since the start (`None`: nothing arrived) and, when the commitment grew, the
    /// command changed or the stream timed out, re-plans the uncommitted footsteps and
    /// rewrites the reference ZMP from the first sample they change on (eq. 25 previews it
    /// from the next cycle; the pattern state does not jump); with `[multibody_correction]`,
    /// runs the online correction's shadow ([`crate::control::online_correction`]). Call it
    /// before [`WalkController::cycle`]; nothing happens on a walk that is not steered.
    /// Allocation-free.
    pub fn steer(&mut self, t: f64, command: Option<VelocityCommand>) -> Result<(), ControlError> {
        let Some(steering) = self.steering.as_mut() else {
            return Ok(());
        };
        steering.hear(t, command);
        let tau = self.pattern.tau();
        let dt = self.config.preview.dt;
        let now = (tau / dt).floor().max(0.0) as usize;
        // Committed: the swing in progress and the next one; in double support the next one.
        let committed = match self.plan.phase(tau) {
            Phase::Single { step, .. } => step + 1,
            Phase::Double { step } => step + 1,
        };
        if let Some(want) = steering.due(t, committed) {
            // The plan reaches one horizon beyond the shadow's preview.
            let lead = self.online.as_ref().map_or(0, OnlineCorrection::lead);
            let ahead = (self.config.preview.horizon + lead) as f64 * dt;
            let until = tau + ahead + steering.period();
            let replanned = steering.replan(self.plan.footsteps_mut(), committed, want, tau, until);
            let keep = replanned.keep;
            // The first sample that may change: the double support after the last kept step
            // (it led to the end of the old plan, or to the first new step); never one the
            // pattern has reached.
            let change = if keep == 0 {
                0.0
            } else {
                self.plan.lift_off(keep) + self.plan.durations(keep).0
            };
            let from = ((change / dt).floor().max(0.0) as usize).max(now + 1);
            let count = ((self.plan.end_time() + REFERENCE_TAIL) / dt).ceil() as usize + 1;
            let plan = &self.plan;
            let [x, y] = self.pattern.tracks_mut();
            match self.online.as_mut() {
                None => {
                    x.rewrite_from(from, count, |t| plan.reference_zmp(t).0);
                    y.rewrite_from(from, count, |t| plan.reference_zmp(t).1);
                }
                Some(online) => {
                    // The uncorrected reference; the samples that changed are uncorrected
                    // until the shadow has run them again.
                    let [rx, ry] = online.raw_mut();
                    let first = [
                        rx.rewrite_changed(from, count, |t| plan.reference_zmp(t).0),
                        ry.rewrite_changed(from, count, |t| plan.reference_zmp(t).1),
                    ];
                    let changed = first.into_iter().flatten().min();
                    if let Some(first) = changed {
                        x.rewrite_from(first, count, |t| plan.reference_zmp(t).0);
                        y.rewrite_from(first, count, |t| plan.reference_zmp(t).1);
                    }
                    // The soles change from the lift-off of the first step that changed.
                    let feet = replanned
                        .first_changed
                        .map(|i| ((plan.lift_off(i) / dt).floor().max(0.0) as usize).max(now + 1));
                    if let Some(first) = [changed, feet].into_iter().flatten().min() {
                        online.replanned(first);
                    }
                }
            }
        }
        if let Some(online) = self.online.as_mut() {
            let body = WholeBody {
                legs: &self.legs,
                robot: &self.robot,
                iterations: self.config.whole_body.com_iterations,
                masses: &self.model_zmp,
            };
            // The first run (standing before the first step) goes the whole lead at once.
            let runs = if self.shadow_unstarted {
                online.lead().div_ceil(CATCH_UP)
            } else {
                1
            };
            self.shadow_unstarted = false;
            for _ in 0..runs {
                online.advance(self.pattern.tracks_mut(), &self.plan, &body, now)?;
            }
        }
        Ok(())
    }

    /// Commands clamped to their limits so far (steered walks).
    pub fn commands_clamped(&self) -> usize {
        self.steering.as_ref().map_or(0, Steering::clamped)
    }

    /// Whether a steered walk stopped on its timeout and a command may start it again.
    pub fn may_restart(&self) -> bool {
        self.steering
            .as_ref()
            .is_some_and(|s| s.may_restart(self.plan.footsteps(), self.pattern.tau()))
    }

    /// The footstep plan.
    pub fn plan(&self) -> &GaitPlan {
        &self.plan
    }

    /// The pattern generator (virtual time, resets, tracks).
    pub fn pattern(&self) -> &BipedPattern {
        &self.pattern
    }

    /// Joint targets (the commanded posture), in [`crate::world::robot::JOINT_NAMES`] order.
    pub fn targets(&self) -> &[f64; 30] {
        &self.targets
    }

    /// Controls for the position servos, in [`crate::world::robot::JOINT_NAMES`] order: the joint
    /// targets with the velocity feed-forward ([`crate::config::ServoConfig`]).
    pub fn servo_targets(&self) -> &[f64; 30] {
        &self.servo_targets
    }

    /// Number of IK targets clamped to reach or to joint limits so far.
    pub fn ik_clamps(&self) -> usize {
        self.ik_clamps
    }

    /// One control cycle from the measurement `m`. Allocation-free.
    pub fn cycle(&mut self, m: &Measurement) -> Result<CycleReport, ControlError> {
        let tau = self.pattern.tau();
        let pref = self.plan.reference_zmp(tau);
        let pref = [pref.0, pref.1];
        let filter = self.config.zmp_filter;
        let zmp = self.zmp_in_plan(m).map(|p| {
            let dt = self.config.preview.dt;
            let alpha = if filter.enabled {
                dt / (dt + filter.time_constant)
            } else {
                1.0
            };
            let filtered = match self.zmp_filtered {
                Some(f) => [0, 1].map(|a| f[a] + alpha * (p[a] - f[a])),
                None => p,
            };
            self.zmp_filtered = Some(filtered);
            filtered
        });
        let force = self.force.update(m);
        let feedback = &self.config.feedback;
        // Section II.A's term on its two paths (into `paux`, into the preview reference): none
        // in the open loop, which has no auxiliary ZMP.
        let (force_in_paux, reference_shift) = if feedback.enabled {
            (force.paux, force.reference)
        } else {
            ([0.0; 2], [0.0; 2])
        };
        let paux_force = [0, 1].map(|a| force_in_paux[a] + reference_shift[a]);
        let paux = if feedback.enabled {
            [0, 1].map(|a| {
                let g = feedback.axis(a);
                // Without support there is no measured ZMP, and no k3 term.
                let zmp_error = zmp.map_or(0.0, |p| pref[a] - p[a]);
                g.k1 * m.lean[a] + g.k2 * m.lean_rate[a] + g.k3 * zmp_error + force_in_paux[a]
            })
        } else {
            [0.0; 2]
        };
        // The walk waits for a late foot: virtual time advances by rate dt (beyond eq. 28);
        // with the auxiliary ZMP, so not in the open loop.
        let late = &self.config.late_foot;
        let time = if feedback.enabled && late.enabled {
            let dt = self.config.preview.dt;
            let phase = self.plan.phase(tau);
            self.late_foot.time(late, dt, &self.plan, phase, m)
        } else {
            CycleInput::default()
        };
        let time_rate = time.rate;
        // Section II.B: the centre of pressure expected at the next sample, pref(tau + rate dt)
        // + paux less the II.A term in paux (a compensated force moves the CoP back by as much,
        // see `CycleReport::expected_cop_offset`), moved into the support polygon of the loaded
        // feet; part of the auxiliary ZMP, so none in the open loop.
        let polygon = &self.config.support_polygon;
        let paux_support = if feedback.enabled && polygon.enabled {
            let dt = self.config.preview.dt;
            let ahead = self.plan.reference_zmp(tau + time_rate * dt);
            let want = [
                ahead.0 + paux[0] - force_in_paux[0],
                ahead.1 + paux[1] - force_in_paux[1],
            ];
            self.support
                .update(polygon, dt, m, &self.last_footholds, want)
        } else {
            [0.0; 2]
        };
        let paux = [0, 1].map(|a| paux[a] + paux_support[a]);
        if paux.iter().chain(&reference_shift).any(|v| !v.is_finite()) {
            return Err(ControlError::NonFinite {
                signal: "auxiliary ZMP",
                tau,
            });
        }
        let out = self.pattern.step_with(
            paux,
            CycleInput {
                reference_shift,
                ..time
            },
        );
        let tau_next = self.pattern.tau();
        let phase = self.plan.phase(tau_next);
        let mut footholds = self.foot_targets(phase, m);
        let mut foot_yaw = Feet::from_fn(|side| planned_yaw(&self.plan, phase, side));
        // A jump of virtual time moves the planned feet at once; the commanded feet instead
        // take up the difference smoothly.
        if out.reset.is_some_and(|r| r.done() && r.shifted_tau()) {
            for (side, offset) in self.foot_offset.iter_mut() {
                for axis in 0..3 {
                    offset[axis] = self.last_footholds[side][axis] - footholds[side][axis];
                }
                self.yaw_offset[side] = self.last_yaw[side] - foot_yaw[side];
            }
        }
        let decay = (-self.config.preview.dt / self.config.tau_adjust.feet_rejoin).exp();
        for (side, offset) in self.foot_offset.iter_mut() {
            for axis in 0..3 {
                footholds[side][axis] += offset[axis];
                offset[axis] *= decay;
            }
            foot_yaw[side] += self.yaw_offset[side];
            self.yaw_offset[side] *= decay;
        }
        let com_ref = [out.next[0].x, out.next[1].x];
        let next_pref = self.plan.reference_zmp(tau_next);
        let mut tilts = Feet::<[f64; 2]>::default();
        let gains = &self.config.compliance;
        if gains.enabled {
            let margin = gains.cop_margin;
            // Desired pressure of each foot: the point of its sole (within `cop_margin` of the
            // centre) nearest the expected centre of pressure: the commanded ZMP pref + paux
            // without the Section II.A term (an external force f shifts the centre of
            // pressure of the pattern's motion by f z_h / (M g), which that term cancels).
            // On a single stance foot that is the expected centre of pressure itself (kept
            // inside the sole); in double support each foot's pressure goes to its side
            // towards it between the feet, so that the stance foot of the next single
            // support already has its reference.
            // In each sole's own frame: `cop_margin` is along and across the sole.
            let want = [
                next_pref.0 + (paux[0] - force_in_paux[0]),
                next_pref.1 + (paux[1] - force_in_paux[1]),
            ];
            let cop_ref = Feet::from_fn(|foot| {
                let world = [want[0] - footholds[foot][0], want[1] - footholds[foot][1]];
                let local = to_sole(world, foot_yaw[foot]);
                [
                    local[0].clamp(-margin[0], margin[0]),
                    local[1].clamp(-margin[1], margin[1]),
                ]
            });
            self.compliance
                .update(gains, self.config.preview.dt, m, cop_ref, foot_yaw);
            tilts = Feet::from_fn(|foot| self.compliance.tilt(foot));
        }
        // The plan's share of the weight on the left foot.
        let left_share = match phase {
            Phase::Single { swing, .. } => match swing {
                Side::Right => 1.0,
                Side::Left => 0.0,
            },
            Phase::Double { .. } => {
                left_support_weight([next_pref.0, next_pref.1], &footholds, &foot_yaw)
            }
        };
        let support_z = match phase {
            // Only the stance foot's ground counts while the other foot swings.
            Phase::Single { swing, .. } => self.feet[swing.other()].ground_z,
            Phase::Double { .. } => {
                footholds.right[2] + left_share * (footholds.left[2] - footholds.right[2])
            }
        };
        let waist_z = self.waist_height
            + self.support_height.follow(
                self.config.touchdown.height_follow,
                self.config.preview.dt,
                support_z,
            );
        // `[load_transfer]` moves the legs' targets only: the plan's footholds, which a jump
        // of virtual time and the support polygon use, stay as they are.
        let mut leg_targets = footholds;
        if self.config.load_transfer.enabled {
            self.load_transfer.apply(
                &self.config.load_transfer,
                self.config.preview.dt,
                left_share,
                m.foot_fz,
                &mut leg_targets,
            );
        }
        let com_cmd = self.solve_whole_body(com_ref, waist_z, &leg_targets, foot_yaw, &tilts)?;
        let zmp_model = self.model_zmp.push(self.links.xipos(), support_z);
        self.last_footholds = footholds;
        self.last_yaw = foot_yaw;
        let dt = self.config.preview.dt;
        for i in 0..self.targets.len() {
            let lead = if self.config.servo.feedforward {
                self.robot.servo_lag[i] * (self.targets[i] - self.last_targets[i]) / dt
            } else {
                0.0
            };
            self.servo_targets[i] = self.targets[i] + lead;
        }
        self.last_targets = self.targets;
        Ok(CycleReport {
            tau: out.tau,
            tau_next,
            phase,
            pref,
            paux,
            paux_support,
            time_rate,
            force_estimate: force.estimate,
            paux_force,
            reference_shift,
            uaux: out.uaux,
            com_ref,
            footholds,
            foot_yaw,
            reset: out.reset,
            com_cmd,
            zmp_model,
        })
    }

    /// The measured ZMP in the frame of the plan: the robot drifts from the planned footholds
    /// (the leg kinematics only set feet relative to the waist), so the centre of pressure is
    /// taken relative to the feet that carry the load and put back on their planned footholds.
    fn zmp_in_plan(&self, m: &Measurement) -> Option<[f64; 2]> {
        let p = m.zmp?;
        let total = m.foot_fz.sum();
        let mut out = p;
        for foot in Side::BOTH {
            let w = m.foot_fz[foot] / total;
            for (axis, o) in out.iter_mut().enumerate() {
                *o += w * (self.last_footholds[foot][axis] - m.sole_xy[foot][axis]);
            }
        }
        Some(out)
    }

    /// Sole-centre targets at the phase of virtual time, with touchdown handling.
    fn foot_targets(&mut self, phase: Phase, m: &Measurement) -> Feet<[f64; 3]> {
        let dt = self.config.preview.dt;
        let swing = match phase {
            Phase::Single { step, swing, s } => Some((step, swing, s)),
            Phase::Double { .. } => None,
        };
        // The descent's end below the nominal ground (none without the touchdown handling,
        // which alone stops a foot where it meets the ground).
        let landing_depth = if self.config.touchdown.enabled {
            self.config.swing.landing_depth
        } else {
            0.0
        };
        // Lift-off of a new swing.
        if let Some((step, side, _)) = swing {
            if self.last_swing != Some((step, side)) {
                let foot = &mut self.feet[side];
                foot.landed = false;
                foot.search_z = -landing_depth;
            }
        }
        self.last_swing = swing.map(|(step, side, _)| (step, side));
        let done = phase.steps_done();
        let mut out = Feet::<[f64; 3]>::default();
        for side in Side::BOTH {
            let i = side;
            let cfg = &self.config;
            let foot = &mut self.feet[i];
            let touching = m.foot_fz[i] > cfg.touchdown.force;
            let contact_z = m.foot_ground_z[i].unwrap_or(foot.ground_z);
            match swing {
                Some((step, s_side, s)) if s_side == side => {
                    let from = self.plan.foothold(side, step - 1);
                    let to = self.plan.foothold(side, step);
                    let h = swing_horizontal(s);
                    let peak = foot.ground_z.max(0.0) + cfg.swing.clearance;
                    let mut z =
                        swing_height(s, foot.ground_z, peak, -landing_depth, cfg.swing.descent);
                    // Contact counts in the descent (from phase 0.6 with the default one).
                    let descending = s > (1.0 - cfg.swing.descent).min(0.6);
                    if cfg.touchdown.enabled && descending && (foot.landed || touching) {
                        if !foot.landed {
                            foot.landed = true;
                            foot.ground_z = contact_z;
                        }
                        z = z.max(foot.ground_z);
                    }
                    let plan_xy = [from.x + (to.x - from.x) * h, from.y + (to.y - from.y) * h];
                    if s >= cfg.placement.from {
                        place(foot, &cfg.placement, dt, plan_xy, m.sole_xy[i]);
                    }
                    out[i] = [
                        plan_xy[0] + foot.placement[0],
                        plan_xy[1] + foot.placement[1],
                        z,
                    ];
                }
                _ => {
                    let hold = self.plan.foothold(side, done);
                    if cfg.touchdown.enabled && !foot.landed {
                        if touching {
                            foot.landed = true;
                            foot.ground_z = contact_z;
                        } else {
                            foot.search_z = (foot.search_z - cfg.touchdown.search_speed * dt)
                                .max(-cfg.touchdown.search_depth.max(landing_depth));
                            foot.ground_z = foot.search_z;
                        }
                    } else if !cfg.touchdown.enabled {
                        foot.ground_z = 0.0;
                        foot.landed = true;
                    }
                    place(foot, &cfg.placement, dt, [hold.x, hold.y], m.sole_xy[i]);
                    out[i] = [
                        hold.x + foot.placement[0],
                        hold.y + foot.placement[1],
                        foot.ground_z,
                    ];
                }
            }
        }
        out
    }

    /// Finds the waist position that puts the whole-body CoM on `com_ref` (horizontally) at
    /// waist height `waist_z`, and the leg joint targets for the sole targets (centres
    /// `footholds`, yaws `yaw`, tilted by `tilts` about their own axes): see
    /// [`WholeBody::solve`]. Returns the whole-body CoM `[x, y]` of the final configuration,
    /// whose link CoMs stay in `links`.
    fn solve_whole_body(
        &mut self,
        com_ref: [f64; 2],
        waist_z: f64,
        footholds: &Feet<[f64; 3]>,
        yaw: Feet<f64>,
        tilts: &Feet<[f64; 2]>,
    ) -> Result<[f64; 2], ControlError> {
        let body = WholeBody {
            legs: &self.legs,
            robot: &self.robot,
            iterations: self.config.whole_body.com_iterations,
            masses: &self.model_zmp,
        };
        let (achieved, clamped) = body.solve(
            &mut self.links,
            &mut self.targets,
            &mut self.waist_offset,
            (com_ref, waist_z),
            footholds,
            yaw,
            tilts,
        )?;
        self.ik_clamps += usize::from(clamped);
        Ok(achieved)
    }
}

/// The whole-body CoM solve of a robot: its legs, joint limits, CoM iterations
/// (`[whole_body].com_iterations`) and link masses.
pub(crate) struct WholeBody<'a> {
    pub legs: &'a LegGeometry,
    pub robot: &'a RobotIndex,
    pub iterations: usize,
    /// For the whole-body CoM of the link CoMs ([`MultibodyZmp::com`]).
    pub masses: &'a MultibodyZmp,
}

impl WholeBody<'_> {
    /// Finds the waist position that puts the whole-body CoM on `com_ref` (horizontally) at
    /// waist height `waist_z`, starting from the waist offset `waist_offset` from the CoM (left
    /// as found), and the leg joint targets (into `targets`) for the sole targets (centres
    /// `footholds`, yaws `yaw`, tilted by `tilts` about their own axes). The waist faces the
    /// mean yaw of the soles. Returns the whole-body CoM `[x, y]` of the final configuration,
    /// whose link CoMs stay in `links`, and whether its IK was clamped.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &self,
        links: &mut LinkComs,
        targets: &mut [f64; 30],
        waist_offset: &mut [f64; 2],
        (com_ref, waist_z): ([f64; 2], f64),
        footholds: &Feet<[f64; 3]>,
        yaw: Feet<f64>,
        tilts: &Feet<[f64; 2]>,
    ) -> Result<([f64; 2], bool), ControlError> {
        let heading = UnitQuaternion::from_euler_angles(0.0, 0.0, 0.5 * (yaw.right + yaw.left));
        let iterations = self.iterations;
        let mut waist = [com_ref[0] + waist_offset[0], com_ref[1] + waist_offset[1]];
        let mut achieved = com_ref;
        let mut clamped_last = false;
        // The sole targets do not depend on the waist: built once for all iterations.
        let soles = Feet::from_fn(|side| {
            let f = footholds[side];
            let [pitch, roll] = tilts[side];
            Isometry3::from_parts(
                Translation3::new(f[0], f[1], f[2]),
                UnitQuaternion::from_euler_angles(0.0, 0.0, yaw[side])
                    * UnitQuaternion::from_euler_angles(0.0, pitch, 0.0)
                    * UnitQuaternion::from_euler_angles(roll, 0.0, 0.0),
            )
        });
        let limits = Feet::from_fn(|side| self.robot.leg_limits(side));
        for iteration in 0..=iterations {
            let pose =
                Isometry3::from_parts(Translation3::new(waist[0], waist[1], waist_z), heading);
            let mut clamped = false;
            for side in Side::BOTH {
                let ik = leg_ik_limited(self.legs, side, &pose, &soles[side], &limits[side])?;
                clamped |= ik.clamped;
                targets[RobotIndex::leg_joints(side)].copy_from_slice(&ik.q);
            }
            // Whole-body CoM with the waist at `pose` and the current joint targets.
            let com = self.masses.com(links.update(&pose, targets));
            achieved = [com[0], com[1]];
            if iteration == iterations {
                clamped_last = clamped;
                break;
            }
            waist[0] += com_ref[0] - com[0];
            waist[1] += com_ref[1] - com[1];
        }
        *waist_offset = [waist[0] - com_ref[0], waist[1] - com_ref[1]];
        Ok((achieved, clamped_last))
    }
}

/// One cycle of the placement feedback ([`crate::config::PlacementConfig`]) of a foot whose
/// planned sole position is `plan_xy` and measured one `measured_xy`: integrates the error
/// while the foot is in the air, and lets the correction decay with `stance_return` once it
/// has landed. (Before `from` in a swing the caller does not call it: the correction is held.)
fn place(
    foot: &mut FootState,
    config: &PlacementConfig,
    dt: f64,
    plan_xy: [f64; 2],
    measured_xy: [f64; 2],
) {
    if config.enabled && !foot.landed {
        let gain = dt / config.time_constant;
        for axis in 0..2 {
            foot.placement[axis] += gain * (plan_xy[axis] - measured_xy[axis]);
        }
    } else if config.enabled {
        let decay = (-dt / config.stance_return).exp();
        for c in &mut foot.placement {
            *c *= decay;
        }
    }
}

/// Yaw of the sole of `side` in `phase`: the plan's, interpolated like the horizontal
/// position during its swing.
fn planned_yaw(plan: &GaitPlan, phase: Phase, side: Side) -> f64 {
    match phase {
        Phase::Single { step, swing, s } if swing == side => {
            let (from, to) = (
                plan.foothold(side, step - 1).yaw,
                plan.foothold(side, step).yaw,
            );
            from + (to - from) * swing_horizontal(s)
        }
        _ => plan.foothold(side, phase.steps_done()).yaw,
    }
}

/// Sole-centre targets and yaws of the plan at virtual time `tau` on flat ground (what
/// [`WalkController::foot_targets`] commands when every touchdown happens as planned).
pub(crate) fn planned_soles(
    plan: &GaitPlan,
    tau: f64,
    profile: &SwingConfig,
) -> (Feet<[f64; 3]>, Feet<f64>) {
    let phase = plan.phase(tau);
    let done = phase.steps_done();
    let yaw = Feet::from_fn(|side| planned_yaw(plan, phase, side));
    let soles = Feet::from_fn(|side| match phase {
        Phase::Single { step, swing, s } if swing == side => {
            let from = plan.foothold(side, step - 1);
            let to = plan.foothold(side, step);
            let h = swing_horizontal(s);
            [
                from.x + (to.x - from.x) * h,
                from.y + (to.y - from.y) * h,
                swing_height(s, 0.0, profile.clearance, 0.0, profile.descent),
            ]
        }
        _ => {
            let hold = plan.foothold(side, done);
            [hold.x, hold.y, 0.0]
        }
    });
    (soles, yaw)
}

/// Fraction of the support on the left foot implied by the reference ZMP's lateral position
/// between the feet, across the walking direction (the mean yaw of the soles).
fn left_support_weight(pref: [f64; 2], footholds: &Feet<[f64; 3]>, yaw: &Feet<f64>) -> f64 {
    let heading = 0.5 * (yaw.right + yaw.left);
    let right = [footholds.right[0], footholds.right[1]];
    let across = |p: [f64; 2]| to_sole([p[0] - right[0], p[1] - right[1]], heading)[1];
    let span = across([footholds.left[0], footholds.left[1]]);
    if span.abs() < 1e-6 {
        0.5
    } else {
        (across(pref) / span).clamp(0.0, 1.0)
    }
}
