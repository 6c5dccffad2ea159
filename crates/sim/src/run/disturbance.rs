//! External forces on the robot during a walk: the push of `[push]` and the sustained force of
//! `[external_force]` ([`crate::config::disturbance`]), applied by the simulation through
//! MuJoCo's `xfrc_applied`, physics step by physics step (1 ms), at their point of application
//! on the waist or the chest; and what was applied, for the summary and the log.
//!
//! `xfrc_applied` acts at a body's centre of mass, so a force `f` at the point `p` of the body
//! is given as `f` with the torque `(p - c) x f` (`c` the body's CoM), both from the body's
//! pose in the same physics step: the run splits each step into `mj_step1` (positions), this
//! module's [`Disturbance::apply`], and `mj_step2` (dynamics and integration). A walk without
//! either force never splits its steps ([`Disturbance::acts`]).
//!
//! Times: the push's phase trigger compares the controller's virtual time, interpolated over
//! the physics steps of a control period, with the planned virtual time of the phase; time
//! triggers, `[external_force].start` and the profile use the time since the controller
//! started (`t_control`, the clock `tau` is compared with). The controller does not read this
//! module: it measures the force ([`crate::world::sensing::Measurement::applied_force`]) or
//! estimates it ([`crate::control::force_compensation`]).

use mujoco::{Data, Model};
use nalgebra::{Matrix3, Vector3};
use serde::Serialize;

use crate::config::{
    ExternalForceConfig, ForcePoint, PushConfig, PushDirection, PushSize, PushTrigger, WalkConfig,
};
use crate::control::controller::CycleReport;
use crate::control::gait::{GaitPlan, Phase};
use crate::run::walk::WalkEvent;
use crate::world::robot::RobotIndex;
use crate::world::sensing::Measurement;
use crate::world::side::Side;

/// The point of application of [`ForcePoint::Chest`] in the frame of `CHEST_LINK1`: the centre
/// of its torso box (models/hrp2c/hrp2c.xml, geom `CHEST_torso`).
pub const CHEST_POINT: [f64; 3] = [-0.02, 0.0, 0.16];

/// Which external force.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ForceSource {
    /// `[push]`.
    Push,
    /// `[external_force]`.
    Sustained,
}

impl ForceSource {
    /// Name used in logs.
    pub fn name(self) -> &'static str {
        match self {
            ForceSource::Push => "push",
            ForceSource::Sustained => "external force",
        }
    }
}

/// An external force starting or ending ([`WalkEvent::Force`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ForceEvent {
    /// It starts acting with `force` `[fx, fy]` \[N\].
    Start {
        source: ForceSource,
        force: [f64; 2],
    },
    /// It stops acting after applying `impulse` `[x, y]` [N s].
    End {
        source: ForceSource,
        impulse: [f64; 2],
    },
}

/// A force acting in the last physics step: where and how strong (world frame).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AppliedForce {
    /// Point of application \[m\].
    pub point: [f64; 3],
    /// Force \[N\].
    pub force: [f64; 3],
}

/// The forces of the last physics step, by source (`None`: not acting).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AppliedForces {
    pub push: Option<AppliedForce>,
    pub sustained: Option<AppliedForce>,
}

/// A point fixed in a body.
#[derive(Debug, Clone, Copy)]
struct Attachment {
    body: usize,
    /// The point in the body frame.
    local: Vector3<f64>,
}

impl Attachment {
    fn new(point: ForcePoint, robot: &RobotIndex) -> Attachment {
        match point {
            ForcePoint::Waist => Attachment {
                body: robot.waist_body,
                local: Vector3::zeros(),
            },
            ForcePoint::Chest => Attachment {
                body: robot.chest_body,
                local: Vector3::from(CHEST_POINT),
            },
        }
    }

    /// The point in the world, from the body pose in `data`.
    fn world(&self, data: &Data) -> Vector3<f64> {
        let (Some(p), Some(m)) = (data.xpos().get(self.body), data.xmat().get(self.body)) else {
            return Vector3::zeros();
        };
        let rotation = Matrix3::from_row_slice(m);
        Vector3::from(*p) + rotation * self.local
    }
}

/// What the push did, for the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PushRecord {
    /// As configured (`forward`, ..., `inward`, `outward`).
    pub direction: &'static str,
    /// The unit direction `[x, y]` applied (inward and outward resolved at the start).
    pub direction_xy: Option<[f64; 2]>,
    pub point: &'static str,
    /// When it was to start, in words (`step 3 at 50 % of single support`, ...).
    pub trigger: String,
    /// The constant force \[N\].
    pub force: f64,
    /// How long it acts \[s\] (whole physics steps).
    pub duration: f64,
    /// `force * duration` [N s].
    pub impulse: f64,
    /// `impulse / M` [m/s].
    pub delta_v: f64,
    /// It acted (the walk reached its trigger).
    pub applied: bool,
    /// Simulation time of its first physics step \[s\].
    pub start_time: Option<f64>,
    /// The same, since the controller started \[s\].
    pub start_t_control: Option<f64>,
    /// Virtual time at its start \[s\].
    pub start_tau: Option<f64>,
    /// Simulation time after its last physics step \[s\].
    pub end_time: Option<f64>,
    /// Impulse applied `[x, y]` [N s], summed over its physics steps.
    pub applied_impulse: [f64; 2],
    /// Time from its start to the robot's fall \[s\] (`None`: no fall after it).
    pub fall_after: Option<f64>,
}

/// What the sustained force did, for the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SustainedRecord {
    pub point: &'static str,
    /// Simulation time of its first physics step \[s\].
    pub start_time: Option<f64>,
    /// Simulation time after its last physics step \[s\] (`None` if it acted until the end).
    pub end_time: Option<f64>,
    /// Impulse applied `[x, y]` [N s].
    pub impulse: [f64; 2],
    /// Mean force over the time it acted `[x, y]` \[N\].
    pub mean_force: [f64; 2],
    /// Largest horizontal magnitude \[N\].
    pub peak_force: f64,
}

/// Everything about external force in one walk, for the summary.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct DisturbanceReport {
    /// The robot's mass `M` \[kg\] (the model's), which turns `delta_v` into an impulse.
    pub robot_mass: f64,
    /// The push, if `[push]` is on.
    pub push: Option<PushRecord>,
    /// The sustained force, if `[external_force]` is on.
    pub external_force: Option<SustainedRecord>,
    /// Median over the control cycles of `|estimate - applied force|` \[N\] (the controller's
    /// estimate from its own sensors against the force the simulation applied; 0 applied
    /// without a disturbance).
    pub estimate_error_median: Option<f64>,
    /// 95th percentile of the same \[N\].
    pub estimate_error_p95: Option<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum PushState {
    Waiting,
    /// `remaining` physics steps to go in `direction`.
    Acting {
        remaining: usize,
        direction: [f64; 2],
    },
    Done,
}

#[derive(Debug, Clone)]
struct Push {
    config: PushConfig,
    at: Attachment,
    /// The trigger's virtual time (phase) or controller time (time) [s].
    start_at: f64,
    force: f64,
    steps: usize,
    state: PushState,
    record: PushRecord,
}

#[derive(Debug, Clone)]
struct Sustained {
    config: ExternalForceConfig,
    at: Attachment,
    acting: bool,
    done: bool,
    time: f64,
    record: SustainedRecord,
}

/// Room for the events of one control period (a push and a sustained force, each starting and
/// ending; a push that ends in the period it starts in takes two).
const MAX_PENDING: usize = 4;

/// The external forces of one walk (see the module documentation). Allocation-free after
/// construction.
#[derive(Debug, Clone)]
pub struct Disturbance {
    push: Option<Push>,
    sustained: Option<Sustained>,
    mass: f64,
    timestep: f64,
    /// The two bodies forces can act on (waist, chest), cleared before every step.
    bodies: [usize; 2],
    current: AppliedForces,
    /// Events since the last [`Disturbance::next_event`], with their simulation times.
    pending: [Option<(f64, WalkEvent)>; MAX_PENDING],
    /// `|estimate - applied|` of every cycle so far, preallocated.
    errors: Vec<f64>,
}

impl Disturbance {
    /// The forces of `config` for `robot` of `model` on the walk of `plan`, with room for the
    /// estimator error of `max_cycles` cycles.
    pub fn new(
        config: &WalkConfig,
        model: &Model,
        robot: &RobotIndex,
        plan: &GaitPlan,
        max_cycles: usize,
    ) -> Disturbance {
        let timestep = model.timestep();
        let mass = robot.mass;
        let push = config.push.enabled.then(|| {
            let p = config.push;
            let steps = ((p.duration / timestep).round() as usize).max(1);
            let duration = steps as f64 * timestep;
            let (force, impulse) = match p.sized_by {
                PushSize::Force => (p.magnitude, p.magnitude * duration),
                PushSize::Impulse => (p.magnitude / duration, p.magnitude),
                PushSize::DeltaV => (mass * p.magnitude / duration, mass * p.magnitude),
            };
            let step_start = plan.lift_off(p.step);
            let (single, double) = plan.durations(p.step);
            let (start_at, trigger) = match (p.trigger, p.double_support) {
                (PushTrigger::Time, _) => {
                    (p.time, format!("{} s after the controller starts", p.time))
                }
                (PushTrigger::Phase, false) => (
                    step_start + p.phase * single,
                    format!("step {} at {} % of single support", p.step, 100.0 * p.phase),
                ),
                (PushTrigger::Phase, true) => (
                    step_start + single + 0.5 * double,
                    format!(
                        "step {} at the middle of the double support that ends it",
                        p.step
                    ),
                ),
            };
            Push {
                config: p,
                at: Attachment::new(p.point, robot),
                start_at,
                force,
                steps,
                state: PushState::Waiting,
                record: PushRecord {
                    direction: p.direction.name(),
                    direction_xy: None,
                    point: p.point.name(),
                    trigger,
                    force,
                    duration,
                    impulse,
                    delta_v: impulse / mass,
                    applied: false,
                    start_time: None,
                    start_t_control: None,
                    start_tau: None,
                    end_time: None,
                    applied_impulse: [0.0; 2],
                    fall_after: None,
                },
            }
        });
        let sustained = config.external_force.enabled.then(|| Sustained {
            at: Attachment::new(config.external_force.point, robot),
            acting: false,
            done: false,
            time: 0.0,
            record: SustainedRecord {
                point: config.external_force.point.name(),
                start_time: None,
                end_time: None,
                impulse: [0.0; 2],
                mean_force: [0.0; 2],
                peak_force: 0.0,
            },
            config: config.external_force.clone(),
        });
        Disturbance {
            push,
            sustained,
            mass,
            timestep,
            bodies: [robot.waist_body, robot.chest_body],
            current: AppliedForces::default(),
            pending: [None; MAX_PENDING],
            errors: Vec::with_capacity(max_cycles),
        }
    }

    /// Some force is configured: the physics steps must be split around [`Disturbance::apply`].
    pub fn acts(&self) -> bool {
        self.push.is_some() || self.sustained.is_some()
    }

    /// The forces of the last physics step; `None` for a walk without configured forces.
    pub fn current(&self) -> Option<AppliedForces> {
        self.acts().then_some(self.current)
    }

    /// Sets `xfrc_applied` for the physics step about to run: `data` is after `mj_step1` (body
    /// poses of this step), `t_control` is its start since the controller started, `tau` the
    /// controller's virtual time then, `plan` the walk's plan (for inward and outward).
    pub fn apply(&mut self, data: &mut Data, t_control: f64, tau: f64, plan: &GaitPlan) {
        let time = data.time();
        let h = self.timestep;
        self.current = AppliedForces::default();
        let mut events: [Option<(f64, WalkEvent)>; MAX_PENDING] = [None; MAX_PENDING];
        if let Some(push) = &mut self.push {
            if push.state == PushState::Waiting {
                let due = match push.config.trigger {
                    PushTrigger::Phase => tau >= push.start_at - 1e-9,
                    PushTrigger::Time => t_control >= push.start_at - 1e-9,
                };
                if due {
                    let direction = direction_xy(push.config.direction, plan.phase(tau), plan);
                    push.state = PushState::Acting {
                        remaining: push.steps,
                        direction,
                    };
                    let r = &mut push.record;
                    r.applied = true;
                    r.direction_xy = Some(direction);
                    r.start_time = Some(time);
                    r.start_t_control = Some(t_control);
                    r.start_tau = Some(tau);
                    events[0] = Some((
                        time,
                        WalkEvent::Force(ForceEvent::Start {
                            source: ForceSource::Push,
                            force: direction.map(|d| d * push.force),
                        }),
                    ));
                }
            }
            if let PushState::Acting {
                remaining,
                direction,
            } = push.state
            {
                let f = direction.map(|d| d * push.force);
                for (total, v) in push.record.applied_impulse.iter_mut().zip(f) {
                    *total += v * h;
                }
                self.current.push = Some(AppliedForce {
                    point: push.at.world(data).into(),
                    force: [f[0], f[1], 0.0],
                });
                push.state = if remaining > 1 {
                    PushState::Acting {
                        remaining: remaining - 1,
                        direction,
                    }
                } else {
                    push.record.end_time = Some(time + h);
                    events[1] = Some((
                        time + h,
                        WalkEvent::Force(ForceEvent::End {
                            source: ForceSource::Push,
                            impulse: push.record.applied_impulse,
                        }),
                    ));
                    PushState::Done
                };
            }
        }
        if let Some(s) = &mut self.sustained {
            let since = t_control - s.config.start;
            let within =
                since >= -1e-9 && (s.config.duration == 0.0 || since < s.config.duration - 1e-9);
            if within && !s.done {
                let f = s.config.force_at(since.max(0.0));
                if !s.acting {
                    s.acting = true;
                    s.record.start_time = Some(time);
                    events[2] = Some((
                        time,
                        WalkEvent::Force(ForceEvent::Start {
                            source: ForceSource::Sustained,
                            force: f,
                        }),
                    ));
                }
                for (total, v) in s.record.impulse.iter_mut().zip(f) {
                    *total += v * h;
                }
                s.time += h;
                s.record.peak_force = s.record.peak_force.max(f[0].hypot(f[1]));
                self.current.sustained = Some(AppliedForce {
                    point: s.at.world(data).into(),
                    force: [f[0], f[1], 0.0],
                });
            } else if s.acting {
                s.acting = false;
                s.done = true;
                s.record.end_time = Some(time);
                events[3] = Some((
                    time,
                    WalkEvent::Force(ForceEvent::End {
                        source: ForceSource::Sustained,
                        impulse: s.record.impulse,
                    }),
                ));
            }
        }
        for (time, event) in events.into_iter().flatten() {
            if let Some(slot) = self.pending.iter_mut().find(|p| p.is_none()) {
                *slot = Some((time, event));
            }
        }
        self.write_xfrc(data);
    }

    /// Writes the current forces into `xfrc_applied` (clearing the two bodies first).
    fn write_xfrc(&self, data: &mut Data) {
        let mut wrench = [[0.0; 6]; 2];
        let forces = [
            self.current.push.zip(self.push.as_ref().map(|p| p.at)),
            self.current
                .sustained
                .zip(self.sustained.as_ref().map(|s| s.at)),
        ];
        for (applied, at) in forces.into_iter().flatten() {
            let Some(slot) = self.bodies.iter().position(|b| *b == at.body) else {
                continue;
            };
            let com = data.xipos().get(at.body).copied().unwrap_or([0.0; 3]);
            let w = wrench_at_com(applied.point, com, applied.force);
            for (sum, v) in wrench[slot].iter_mut().zip(w) {
                *sum += v;
            }
        }
        let xfrc = data.xfrc_applied_mut();
        for (body, w) in self.bodies.iter().zip(wrench) {
            if let Some(row) = xfrc.get_mut(*body) {
                *row = w;
            }
        }
    }

    /// The next event since the last call (start or end of a force), with its simulation time.
    pub fn next_event(&mut self) -> Option<(f64, WalkEvent)> {
        self.pending.iter_mut().find_map(Option::take)
    }

    /// Takes one control cycle into the estimator statistics: the controller's estimate in
    /// `report` against the force sensed in `m` (the force the simulation applied).
    pub fn record_cycle(&mut self, m: &Measurement, report: &CycleReport) {
        let e = report.force_estimate;
        let error = (e[0] - m.applied_force[0]).hypot(e[1] - m.applied_force[1]);
        if self.errors.len() < self.errors.capacity() {
            self.errors.push(error);
        }
    }

    /// The report of the walk that fell at `fall_time` (`None`: it did not fall); sorts the
    /// error samples once.
    pub fn finish(&mut self, fall_time: Option<f64>) -> DisturbanceReport {
        self.errors.sort_by(f64::total_cmp);
        let quantile = |q: f64| {
            let n = self.errors.len();
            (n > 0).then(|| self.errors[((q * (n - 1) as f64).round() as usize).min(n - 1)])
        };
        let sustained = self.sustained.as_ref().map(|s| {
            let mut r = s.record.clone();
            if s.time > 0.0 {
                r.mean_force = r.impulse.map(|i| i / s.time);
            }
            r
        });
        DisturbanceReport {
            robot_mass: self.mass,
            push: self.push.as_ref().map(|p| PushRecord {
                fall_after: fall_time.zip(p.record.start_time).map(|(f, s)| f - s),
                ..p.record.clone()
            }),
            external_force: sustained,
            estimate_error_median: quantile(0.5),
            estimate_error_p95: quantile(0.95),
        }
    }
}

/// The `xfrc_applied` row `[f, (p - c) x f]` that acts as the force `force` at the point
/// `point` of a body whose centre of mass is `com` (MuJoCo applies `xfrc_applied` at the
/// body's CoM; the torque carries the moment of the force about it).
pub fn wrench_at_com(point: [f64; 3], com: [f64; 3], force: [f64; 3]) -> [f64; 6] {
    let f = Vector3::from(force);
    let torque = (Vector3::from(point) - Vector3::from(com)).cross(&f);
    [f.x, f.y, f.z, torque.x, torque.y, torque.z]
}

/// The unit direction `[x, y]` in the world of a push starting in `phase` of `plan`: in the
/// robot's heading frame, whose `x` is the mean planned yaw of the two feet where they stand
/// then (after the steps done; 0 on a straight walk, where the frame is the world's), and
/// inward and outward relative to the foot that carries the robot (see [`PushDirection`]).
pub fn direction_xy(direction: PushDirection, phase: Phase, plan: &GaitPlan) -> [f64; 2] {
    let done = phase.steps_done();
    let heading =
        0.5 * (plan.foothold(Side::Right, done).yaw + plan.foothold(Side::Left, done).yaw);
    let local = heading_direction(direction, phase, plan);
    if heading == 0.0 {
        return local;
    }
    let (s, c) = heading.sin_cos();
    [c * local[0] - s * local[1], s * local[0] + c * local[1]]
}

/// The unit direction `[x, y]` of a push in the robot's heading frame.
fn heading_direction(direction: PushDirection, phase: Phase, plan: &GaitPlan) -> [f64; 2] {
    let supporting = match phase {
        Phase::Single { swing, .. } => swing.other(),
        // Before the first step: the first stance foot (the right foot swings first).
        Phase::Double { step: 0 } => plan.swing_foot(1).other(),
        // After a swing: the foot that has just landed.
        Phase::Double { step } => plan.swing_foot(step),
    };
    let outward = match supporting {
        Side::Left => 1.0,
        Side::Right => -1.0,
    };
    match direction {
        PushDirection::Forward => [1.0, 0.0],
        PushDirection::Backward => [-1.0, 0.0],
        PushDirection::Left => [0.0, 1.0],
        PushDirection::Right => [0.0, -1.0],
        PushDirection::Outward => [0.0, outward],
        PushDirection::Inward => [0.0, -outward],
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_force_off_the_com_carries_its_moment() {
        // 100 N forward, 0.2 m above the CoM: a torque of 20 N m about +y (pitching forward).
        let w = wrench_at_com([1.0, 0.0, 1.2], [1.0, 0.0, 1.0], [100.0, 0.0, 0.0]);
        assert_eq!(w[..3], [100.0, 0.0, 0.0]);
        assert!(
            (w[4] - 20.0).abs() < 1e-12 && w[3] == 0.0 && w[5] == 0.0,
            "{w:?}"
        );
        // 50 N to the left, 0.1 m in front of the CoM: a torque of 5 N m about +z.
        let w = wrench_at_com([0.1, 0.0, 0.0], [0.0; 3], [0.0, 50.0, 0.0]);
        assert!((w[5] - 5.0).abs() < 1e-12, "{w:?}");
        // At the CoM: no torque.
        let w = wrench_at_com([0.3, 0.2, 0.9], [0.3, 0.2, 0.9], [10.0, -5.0, 0.0]);
        assert_eq!(w[3..], [0.0; 3]);
    }

    #[test]
    fn inward_and_outward_follow_the_supporting_foot() {
        let plan = GaitPlan::new(&WalkConfig::default()).unwrap();
        // Step 1: the right foot swings, the left supports: outward is +y.
        let single = plan.phase(1.35);
        assert_eq!(
            direction_xy(PushDirection::Outward, single, &plan),
            [0.0, 1.0]
        );
        assert_eq!(
            direction_xy(PushDirection::Inward, single, &plan),
            [0.0, -1.0]
        );
        // The double support after step 1: the right foot has landed and supports next.
        let double = plan.phase(1.75);
        assert_eq!(double, Phase::Double { step: 1 });
        assert_eq!(
            direction_xy(PushDirection::Outward, double, &plan),
            [0.0, -1.0]
        );
        // Before the first step: the left foot is the first stance foot.
        let before = plan.phase(0.2);
        assert_eq!(
            direction_xy(PushDirection::Inward, before, &plan),
            [0.0, -1.0]
        );
        assert_eq!(
            direction_xy(PushDirection::Backward, before, &plan),
            [-1.0, 0.0]
        );
    }

    #[test]
    fn a_push_is_in_the_heading_of_a_turned_robot() {
        let mut config = WalkConfig::default();
        // Both feet turned by 90 degrees: forward is +y, the left foot's outward -x.
        let turned = |foot, x| zmp_core::Footstep {
            foot,
            x,
            y: 0.0,
            yaw: std::f64::consts::FRAC_PI_2,
            single_support: 0.7,
            double_support: 0.1,
        };
        let initial = [-0.1, 0.1].map(|y| zmp_core::FootPose {
            x: 0.0,
            y,
            yaw: 0.0,
        });
        let steps = zmp_core::FootstepPlan::new(
            1.0,
            initial,
            vec![
                turned(zmp_core::Foot::Right, 0.1),
                turned(zmp_core::Foot::Left, -0.1),
            ],
        )
        .unwrap();
        config.footsteps = Some(steps);
        let plan = GaitPlan::new(&config).unwrap();
        let after = Phase::Double { step: 2 };
        let close = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).abs() + (a[1] - b[1]).abs() < 1e-12;
        let forward = direction_xy(PushDirection::Forward, after, &plan);
        assert!(close(forward, [0.0, 1.0]), "{forward:?}");
        let left = direction_xy(PushDirection::Left, after, &plan);
        assert!(close(left, [-1.0, 0.0]), "{left:?}");
        // The left foot has just landed: outward is its side, -x.
        let outward = direction_xy(PushDirection::Outward, after, &plan);
        assert!(close(outward, [-1.0, 0.0]), "{outward:?}");
    }
}
