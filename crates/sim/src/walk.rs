//! One closed-loop walk: the scene, the controller every 5 ms, physics in between, fall
//! detection (SPEC section 5) and the summary.
//!
//! The robot starts in the `half_sitting` keyframe and settles under its servos for
//! [`SETTLE_TIME`] before the controller takes over with virtual time 0. The run ends when the
//! robot falls, or when virtual time has passed the end of the plan by [`STAND_AFTER`]
//! (then it "walked" if every planned step was completed).
//!
//! A fall is: the waist more than [`FALL_DROP`] below its starting height above the ground,
//! the body leaning more than [`FALL_LEAN`], or a robot geom other than a sole on the ground.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use mujoco::{Data, Model};
use serde::Serialize;

use crate::controller::{ControllerConfig, CycleReport, WalkController};
use crate::gait::Phase;
use crate::robot::RobotIndex;
use crate::sensing::{measure, Measurement};
use crate::tracking::{Tracking, TrackingMetrics};
use crate::SimError;

/// Time the robot stands under its servos before the controller starts [s].
pub const SETTLE_TIME: f64 = 0.3;
/// Standing time after the end of the plan that counts as having walked [s].
pub const STAND_AFTER: f64 = 1.0;
/// Waist drop that counts as a fall [m].
pub const FALL_DROP: f64 = 0.25;
/// Body lean that counts as a fall [rad].
pub const FALL_LEAN: f64 = 0.6;

/// The variants compared in SPEC section 5, with identical gains.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Variant {
    /// eq. (29) feedback, stabilised inverse, reset and tau adjust (eq. 28).
    Tau,
    /// eq. (29) feedback through the stabilised inverse only (no reset, no eq. 28).
    NoTau,
    /// No feedback: the open-loop pattern.
    OpenLoop,
}

impl Variant {
    /// The controller configuration of this variant, derived from the full one.
    pub fn apply(self, mut config: ControllerConfig) -> ControllerConfig {
        match self {
            Variant::Tau => {}
            Variant::NoTau => config.aux.tau_adjust = None,
            Variant::OpenLoop => {
                config.feedback = None;
                config.aux.tau_adjust = None;
            }
        }
        config
    }

    /// Name used in summaries and files.
    pub fn name(self) -> &'static str {
        match self {
            Variant::Tau => "tau",
            Variant::NoTau => "no-tau",
            Variant::OpenLoop => "open-loop",
        }
    }
}

/// Why a run counts as a fall.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FallReason {
    WaistDropped,
    BodyTilted,
    BodyOnGround,
}

impl std::fmt::Display for FallReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            FallReason::WaistDropped => "the waist dropped below its limit",
            FallReason::BodyTilted => "the body tilted past its limit",
            FallReason::BodyOnGround => "a body other than a sole touched the ground",
        })
    }
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Outcome {
    Walked,
    Fell {
        time: f64,
        reason: FallReason,
    },
    /// Stopped early by the user (Ctrl-C).
    Interrupted,
}

/// One control cycle, as observers see it.
#[derive(Debug, Clone, Copy)]
pub struct CycleRecord {
    /// Simulation time at the start of the cycle.
    pub t: f64,
    pub measurement: Measurement,
    pub report: CycleReport,
    /// Measured whole-body CoM.
    pub com: [f64; 3],
    pub resets: usize,
}

/// Something that happened during a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WalkEvent {
    PhaseChange { from: u8, to: u8 },
    Reset { tau_jump: f64 },
    Fall { reason: FallReason },
}

/// Receives every cycle and event of a run (logs, plots).
pub trait WalkObserver {
    fn cycle(&mut self, data: &Data, record: &CycleRecord) -> Result<(), SimError>;
    fn event(&mut self, t: f64, event: &WalkEvent) -> Result<(), SimError>;
}

/// An observer that ignores everything.
pub struct NoObserver;

impl WalkObserver for NoObserver {
    fn cycle(&mut self, _: &Data, _: &CycleRecord) -> Result<(), SimError> {
        Ok(())
    }
    fn event(&mut self, _: f64, _: &WalkEvent) -> Result<(), SimError> {
        Ok(())
    }
}

/// The result of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct WalkResult {
    pub outcome: Outcome,
    pub steps_completed: usize,
    /// Simulation time at the end [s].
    pub sim_time: f64,
    /// Final virtual time minus controller time [s].
    pub time_shift: f64,
    pub resets: usize,
    pub tau_adjust_failures: usize,
    /// How well the walk realised its ZMP plan (SPEC section 7), see [`crate::tracking`].
    pub tracking: TrackingMetrics,
    pub ik_clamps: usize,
    pub physics_steps: u64,
    pub wall_time_s: f64,
}

/// Runs one walk of `config` on the compiled scene `model`.
pub fn run_walk(
    model: &Model,
    config: ControllerConfig,
    observer: &mut dyn WalkObserver,
    stop: &AtomicBool,
) -> Result<WalkResult, SimError> {
    let wall = Instant::now();
    let robot = RobotIndex::new(model)?;
    let dt = config.preview.dt;
    let substeps = (dt / model.timestep()).round();
    if substeps < 1.0 || (substeps * model.timestep() - dt).abs() > 1e-9 {
        return Err(SimError::BadInput(format!(
            "control period {dt} s is not a multiple of the physics timestep {} s",
            model.timestep()
        )));
    }
    let substeps = substeps as usize;
    let config_steps = config.gait.steps;
    let config_interpolate = config.servo_interpolation;
    let mut data = Data::new(model);
    data.reset_keyframe(robot.half_sitting_key)?;
    for (i, act) in robot.actuator.iter().enumerate() {
        data.ctrl_mut()[*act] = robot.half_sitting[i];
    }
    let mut physics_steps = 0u64;
    while data.time() < SETTLE_TIME {
        data.step();
        physics_steps += 1;
    }
    data.forward();
    let waist_start = data.xpos()[robot.waist_body][2];
    let mut controller = WalkController::new(config, model, &data, robot.clone())?;
    let end = controller.plan().end_time() + STAND_AFTER;
    let t0 = data.time();

    // Room for every cycle of the plan run at half speed (virtual time may run slow).
    let max_cycles = (2.0 * (end + 1.0) / dt).ceil() as usize;
    let mut tracking = Tracking::new(model, &robot, config_steps, max_cycles, dt)?;
    let mut steps_completed = 0;
    let interpolate = config_interpolate;
    let mut previous_ctrl = robot.half_sitting;
    for (q, act) in previous_ctrl.iter_mut().zip(&robot.actuator) {
        *q = data.ctrl()[*act];
    }
    let mut last_phase: Option<Phase> = None;
    let outcome = loop {
        if stop.load(Ordering::Relaxed) {
            break Outcome::Interrupted;
        }
        let t = data.time();
        let m = measure(&data, &robot);
        let report = controller.cycle(&m)?;
        let com = data.subtree_com()[robot.waist_body];
        tracking.record(&data, &m, com, &report);
        let record = CycleRecord {
            t,
            measurement: m,
            report,
            com,
            resets: controller.pattern().resets(),
        };
        observer.cycle(&data, &record)?;
        // Counted from the phase, so a jump of virtual time over a double support still counts.
        steps_completed = steps_completed.max(report.phase.steps_done());
        if let Some(prev) = last_phase {
            if prev.code() != report.phase.code() {
                observer.event(
                    t,
                    &WalkEvent::PhaseChange {
                        from: prev.code(),
                        to: report.phase.code(),
                    },
                )?;
            }
        }
        last_phase = Some(report.phase);
        if let Some(r) = report.reset.filter(|r| r.root_found) {
            observer.event(
                t,
                &WalkEvent::Reset {
                    tau_jump: r.tau_jump,
                },
            )?;
        }
        if let Some(reason) = fall(&data, &robot, &m, waist_start) {
            observer.event(t, &WalkEvent::Fall { reason })?;
            break Outcome::Fell { time: t, reason };
        }
        if report.tau_next >= end {
            // Past the plan's end every step is done: the phase is the final double support.
            break Outcome::Walked;
        }
        // Between two cycles the servo controls go from the last cycle's to this cycle's
        // targets (the targets are for the next cycle's time), or jump at once (zero-order
        // hold) without `servo_interpolation`.
        let servo = controller.servo_targets();
        let from = if interpolate { &previous_ctrl } else { servo };
        for j in 0..substeps {
            let s = (j + 1) as f64 / substeps as f64;
            for (i, act) in robot.actuator.iter().enumerate() {
                data.ctrl_mut()[*act] = from[i] + s * (servo[i] - from[i]);
            }
            data.step();
        }
        previous_ctrl = *servo;
        physics_steps += substeps as u64;
        if data.diverged() {
            return Err(SimError::Failed(format!(
                "the simulation diverged at t = {:.3} s",
                data.time()
            )));
        }
    };
    Ok(WalkResult {
        outcome,
        steps_completed,
        sim_time: data.time(),
        time_shift: controller.pattern().tau() - (data.time() - t0),
        resets: controller.pattern().resets(),
        tau_adjust_failures: controller.pattern().tau_adjust_failures(),
        tracking: tracking.finish(),
        ik_clamps: controller.ik_clamps(),
        physics_steps,
        wall_time_s: wall.elapsed().as_secs_f64(),
    })
}

/// The fall test of SPEC section 5 on the current state.
fn fall(data: &Data, robot: &RobotIndex, m: &Measurement, waist_start: f64) -> Option<FallReason> {
    let waist_z = data.xpos()[robot.waist_body][2];
    let ground = if m.zmp.is_some() { m.zmp_z } else { 0.0 };
    if waist_z - ground < waist_start - FALL_DROP {
        Some(FallReason::WaistDropped)
    } else if m.lean[0].abs() > FALL_LEAN || m.lean[1].abs() > FALL_LEAN {
        Some(FallReason::BodyTilted)
    } else if m.body_on_ground {
        Some(FallReason::BodyOnGround)
    } else {
        None
    }
}
