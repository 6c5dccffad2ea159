//! One closed-loop walk: the value that describes it ([`WalkSpec`]), its preparation (checks,
//! terrain, scene) and the run: the controller every control period, physics in between, fall
//! detection (docs/method.md#closed-loop) and the summary numbers. Every command, test and bench runs walks
//! through here.
//!
//! The robot starts in the `half_sitting` keyframe and settles under its servos for
//! `[fall].settle_time` before the controller takes over with virtual time 0 (observers see the
//! settling too, [`WalkObserver::settle`]). The run ends when the robot falls
//! ([`crate::run::outcome::fall`]) or stops standing on its feet
//! ([`crate::run::outcome::SupportWatch`], a fall too), or when virtual time has passed the end
//! of the plan by `[fall].stand_after` (then it "walked": every planned step was completed, on
//! its feet).
//!
//! In every phase (settling, the multibody correction before the walk, the walk) the stop flag
//! is polled at least every control period (every 200 samples of the correction), and every
//! physics step is checked for divergence (a non-finite state, or MuJoCo's bad-qpos/qvel/qacc
//! warnings: MuJoCo then resets the state, time included, and would run on for ever): the run
//! then ends at once, [`Outcome::Interrupted`] or [`Outcome::Diverged`], with its result.
//!
//! External forces (`[push]`, `[external_force]`) act from the physics steps after the
//! controller starts ([`crate::run::disturbance`]); a walk without them steps the physics as
//! one `mj_step` per step, a walk with them splits each step to set the force at its point.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use mujoco::{Data, Model};

use crate::config::{ConfigError, Variant, WalkConfig};
use crate::control::controller::{CycleReport, WalkController};
use crate::control::gait::{GaitPlan, Phase};
use crate::control::steering::{CommandSource, ScriptSource};
use crate::run::disturbance::{AppliedForces, Disturbance, DisturbanceReport, ForceEvent};
use crate::run::outcome::{fall, FallReason, Outcome, SupportWatch};
use crate::run::tracking::{SupportSample, Tracking, TrackingMetrics};
use crate::world::robot::RobotIndex;
use crate::world::scene::{load_scene, RobotModel};
use crate::world::sensing::{measure, GroundForceSampler, Measurement};
use crate::world::terrain::Terrain;
use crate::SimError;

/// The ground of a walk.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TerrainSpec {
    Flat,
    /// Random plates of the walk's step length, heights uniform in `[-amplitude, amplitude]`
    /// from `seed` (see [`crate::world::terrain`]).
    Random {
        seed: u64,
        amplitude: f64,
    },
    /// Level plates of the walk's step length with plate `index` (footstep `index` lands on
    /// it; 1 to `steps + 1`) at `height` (see [`Terrain::one_plate`]): one touchdown error.
    Plate {
        index: usize,
        height: f64,
    },
}

impl TerrainSpec {
    /// `flat` or `random`.
    pub fn name(&self) -> &'static str {
        match self {
            TerrainSpec::Flat => "flat",
            TerrainSpec::Random { .. } => "random",
            TerrainSpec::Plate { .. } => "plate",
        }
    }

    /// The plate height amplitude (0 on flat ground; `|height|` of a single plate).
    pub fn amplitude(&self) -> f64 {
        match self {
            TerrainSpec::Flat => 0.0,
            TerrainSpec::Random { amplitude, .. } => *amplitude,
            TerrainSpec::Plate { height, .. } => height.abs(),
        }
    }

    /// The seed of the plates (`None` on flat ground and for a single plate).
    pub fn seed(&self) -> Option<u64> {
        match self {
            TerrainSpec::Flat | TerrainSpec::Plate { .. } => None,
            TerrainSpec::Random { seed, .. } => Some(*seed),
        }
    }

    /// The single plate `(index, height)` of [`TerrainSpec::Plate`], `None` otherwise.
    pub fn plate(&self) -> Option<(usize, f64)> {
        match *self {
            TerrainSpec::Plate { index, height } => Some((index, height)),
            _ => None,
        }
    }

    /// The terrain of a walk of `config`: one plate per footstep plus margin, of the step
    /// length. Errors: see [`Terrain::random`]; plates under a footstep plan or a steered
    /// walk (they are laid out for the straight walk of `[plan]`).
    pub fn build(&self, config: &WalkConfig) -> Result<Terrain, SimError> {
        let planned = config.footsteps.is_some() || config.commands.is_some();
        if planned && *self != TerrainSpec::Flat {
            return Err(SimError::Flag {
                flag: "--terrain".into(),
                reason: format!(
                    "{}: a footstep plan or a steered walk walks on flat ground only \
                     (--terrain flat)",
                    self.name()
                ),
            });
        }
        match *self {
            TerrainSpec::Flat => Ok(Terrain::flat()),
            TerrainSpec::Random { seed, amplitude } => Ok(Terrain::random(
                seed,
                amplitude,
                config.plan.step_length,
                config.plan.steps + 2,
            )?),
            TerrainSpec::Plate { index, height } => Ok(Terrain::one_plate(
                index,
                height,
                config.plan.step_length,
                config.plan.steps + 2,
            )?),
        }
    }
}

/// Everything that describes one walk.
#[derive(Debug, Clone, PartialEq)]
pub struct WalkSpec {
    pub terrain: TerrainSpec,
    /// The configuration before the variant's preset.
    pub config: WalkConfig,
    pub variant: Variant,
    pub model: RobotModel,
}

impl WalkSpec {
    /// The configuration the controller runs with: the variant's preset over `config`.
    pub fn effective_config(&self) -> WalkConfig {
        self.variant.apply(self.config.clone())
    }
}

/// A checked walk with its terrain and compiled scene, ready to run.
pub struct PreparedWalk {
    pub spec: WalkSpec,
    /// [`WalkSpec::effective_config`].
    pub config: WalkConfig,
    pub terrain: Terrain,
    pub model: Model,
}

/// Checks `spec` (configuration ranges, amplitude) and builds its terrain and scene. A key of
/// the caller's configuration out of its range is [`ConfigError::Invalid`] (bad input).
pub fn prepare(spec: &WalkSpec) -> Result<PreparedWalk, SimError> {
    let config = spec.effective_config();
    config.validate().map_err(|e| ConfigError::Invalid {
        key: e.key,
        reason: e.reason,
    })?;
    let terrain = spec.terrain.build(&config)?;
    let model = load_scene(&spec.model, &terrain)?;
    Ok(PreparedWalk {
        spec: spec.clone(),
        config,
        terrain,
        model,
    })
}

/// Prepares and runs `spec` (see [`PreparedWalk::run`]).
pub fn run(
    spec: &WalkSpec,
    observer: &mut dyn WalkObserver,
    stop: &AtomicBool,
) -> Result<WalkResult, SimError> {
    prepare(spec)?.run(observer, stop)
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
    /// The cycle seen from its stance sole if it is single support, as the tracking metrics
    /// count it ([`crate::run::tracking`]).
    pub support: Option<SupportSample>,
    /// The external forces of the last physics step ([`crate::run::disturbance`]); `None`
    /// for a walk without `[push]` and `[external_force]`.
    pub forces: Option<AppliedForces>,
}

/// Something that happened during a run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WalkEvent {
    PhaseChange {
        from: u8,
        to: u8,
    },
    Reset {
        tau_jump: f64,
    },
    Fall {
        reason: FallReason,
    },
    // An external force starts or stops acting (see `ForceEvent`).
    Force(ForceEvent),
    /// Velocity commands of a steered walk were clamped to their limits: `total` so far (at
    /// most one event per [`CLAMP_EVENT_PERIOD`] while the count grows).
    CommandsClamped {
        total: usize,
    },
}

/// Shortest time between two [`WalkEvent::CommandsClamped`] \[s\] (simulation time).
pub const CLAMP_EVENT_PERIOD: f64 = 1.0;

/// An observer's own error (the run log's `crate::log::LogError`, boxed), carried out of the
/// run unchanged: the run's [`SimError`] recovers it (`From<ObserverError> for SimError`), so
/// that an observer above this layer keeps its error type without the run knowing it.
pub type ObserverError = Box<dyn std::error::Error + Send + Sync>;

/// Receives every cycle and event of a run (logs, plots). Its errors end the run.
pub trait WalkObserver {
    /// Called every control period while the robot settles before the controller starts, from
    /// t = 0 (simulation time `t`), with `data` as after the physics steps (at t = 0, as after
    /// `forward`). Does nothing unless implemented.
    fn settle(&mut self, _data: &Data, _t: f64) -> Result<(), ObserverError> {
        Ok(())
    }
    /// Called every control cycle, after the controller set its targets.
    fn cycle(&mut self, data: &Data, record: &CycleRecord) -> Result<(), ObserverError>;
    /// Called for every event, at the simulation time `t` of its cycle.
    fn event(&mut self, t: f64, event: &WalkEvent) -> Result<(), ObserverError>;
}

/// An observer that ignores everything.
pub struct NoObserver;

impl WalkObserver for NoObserver {
    fn cycle(&mut self, _: &Data, _: &CycleRecord) -> Result<(), ObserverError> {
        Ok(())
    }
    fn event(&mut self, _: f64, _: &WalkEvent) -> Result<(), ObserverError> {
        Ok(())
    }
}

/// The result of a run.
#[derive(Debug, Clone, PartialEq)]
pub struct WalkResult {
    pub outcome: Outcome,
    pub steps_completed: usize,
    /// The steps of the plan at the end: the configuration's, or those a steered walk planned
    /// (the walked ones and any committed after them).
    pub steps_planned: usize,
    /// Velocity commands clamped to their limits (steered walks; `None` otherwise).
    pub commands_clamped: Option<usize>,
    /// Simulation time at the end \[s\].
    pub sim_time: f64,
    /// Final virtual time minus controller time \[s\].
    pub time_shift: f64,
    pub resets: usize,
    pub tau_adjust_failures: usize,
    /// How well the walk realised its ZMP plan (docs/method.md#how-a-walk-is-judged), see [`crate::run::tracking`].
    pub tracking: TrackingMetrics,
    pub ik_clamps: usize,
    pub physics_steps: u64,
    pub wall_time_s: f64,
    /// The external forces applied and the force estimate's error.
    pub disturbance: DisturbanceReport,
}

impl PreparedWalk {
    /// Runs the walk, reporting every cycle and event to `observer`; stops at the next cycle
    /// once `stop` is set (outcome [`Outcome::Interrupted`]). A simulation that diverges is
    /// the error [`SimError::Diverged`] (see [`PreparedWalk::run_to_end`] for its result).
    pub fn run(
        &self,
        observer: &mut dyn WalkObserver,
        stop: &AtomicBool,
    ) -> Result<WalkResult, SimError> {
        let result = self.run_to_end(observer, stop)?;
        match result.outcome {
            Outcome::Diverged { time } => Err(SimError::Diverged { time }),
            _ => Ok(result),
        }
    }

    /// [`PreparedWalk::run`], but a simulation that diverges ends the run with the outcome
    /// [`Outcome::Diverged`] and the numbers of the run up to then, for a complete summary.
    pub fn run_to_end(
        &self,
        observer: &mut dyn WalkObserver,
        stop: &AtomicBool,
    ) -> Result<WalkResult, SimError> {
        match &self.config.commands {
            Some(script) => {
                let mut source = ScriptSource::new(script);
                run_loop(&self.model, &self.config, observer, stop, Some(&mut source))
            }
            None => run_loop(&self.model, &self.config, observer, stop, None),
        }
    }

    /// [`PreparedWalk::run_to_end`] steered by the velocity commands of `source`, polled once
    /// per control cycle ([`crate::control::steering`]), for instance a live one; the
    /// configuration's command file, if any, is not read.
    pub fn run_steered(
        &self,
        observer: &mut dyn WalkObserver,
        stop: &AtomicBool,
        source: &mut dyn CommandSource,
    ) -> Result<WalkResult, SimError> {
        run_loop(&self.model, &self.config, observer, stop, Some(source))
    }
}

/// Advances `data` by one physics step; `Some(time)` of the step if the simulation diverged in
/// it (MuJoCo may have reset the state, so the time is taken before the step).
fn physics_step(data: &mut Data) -> Option<f64> {
    let time = data.time() + data.model().timestep();
    data.step();
    data.diverged().then_some(time)
}

/// [`physics_step`] split in two (`mj_step1`, `mj_step2`) for `force` to set the external
/// forces from the step's body poses in between.
fn physics_step_forced(data: &mut Data, force: impl FnOnce(&mut Data)) -> Option<f64> {
    let time = data.time() + data.model().timestep();
    data.step1();
    force(data);
    data.step2();
    data.diverged().then_some(time)
}

fn run_loop(
    model: &Model,
    config: &WalkConfig,
    observer: &mut dyn WalkObserver,
    stop: &AtomicBool,
    mut source: Option<&mut dyn CommandSource>,
) -> Result<WalkResult, SimError> {
    let wall = Instant::now();
    let robot = RobotIndex::new(model)?;
    let dt = config.preview.dt;
    let substeps = (dt / model.timestep()).round();
    if substeps < 1.0 || (substeps * model.timestep() - dt).abs() > 1e-9 {
        return Err(ConfigError::ControlPeriod {
            dt,
            timestep: model.timestep(),
        }
        .into());
    }
    let substeps = substeps as usize;
    let mut data = Data::new(model);
    data.reset_keyframe(robot.half_sitting_key)?;
    for (i, act) in robot.actuator.iter().enumerate() {
        data.ctrl_mut()[*act] = robot.half_sitting[i];
    }
    let plan = GaitPlan::new(config)?;
    let end = plan.end_time() + config.fall.stand_after;
    // Room for every cycle of the plan run at half speed (virtual time may run slow).
    let max_cycles = (2.0 * (end + 1.0) / dt).ceil() as usize;
    let mut tracking = Tracking::new(model, &robot, &plan, max_cycles, dt)?;
    let mut disturbance = Disturbance::new(config, model, &robot, &plan, max_cycles);
    let mut physics_steps = 0u64;
    // The result of a run that ends before the walk starts.
    let steered = source.is_some();
    let planned = plan.steps();
    let unstarted = |outcome, sim_time, physics_steps, tracking: Tracking| WalkResult {
        outcome,
        steps_completed: 0,
        steps_planned: planned,
        commands_clamped: steered.then_some(0),
        sim_time,
        time_shift: 0.0,
        resets: 0,
        tau_adjust_failures: 0,
        tracking: tracking.finish(),
        ik_clamps: 0,
        physics_steps,
        wall_time_s: wall.elapsed().as_secs_f64(),
        disturbance: DisturbanceReport::default(),
    };
    // The observer sees the settling too, one control period apart; the initial state's
    // kinematics are computed for it (this changes nothing the physics steps compute).
    data.forward();
    while data.time() < config.fall.settle_time {
        if stop.load(Ordering::Relaxed) {
            let t = data.time();
            return Ok(unstarted(Outcome::Interrupted, t, physics_steps, tracking));
        }
        observer.settle(&data, data.time())?;
        for _ in 0..substeps {
            if data.time() >= config.fall.settle_time {
                break;
            }
            physics_steps += 1;
            if let Some(time) = physics_step(&mut data) {
                let outcome = Outcome::Diverged { time };
                return Ok(unstarted(outcome, time, physics_steps, tracking));
            }
        }
    }
    data.forward();
    let waist_start = data.xpos()[robot.waist_body][2];
    let Some(mut controller) =
        WalkController::new(config.clone(), model, &data, robot.clone(), stop)?
    else {
        let t = data.time();
        return Ok(unstarted(Outcome::Interrupted, t, physics_steps, tracking));
    };
    let t0 = data.time();
    let mut steps_completed = 0;
    let mut previous_ctrl = robot.half_sitting;
    for (q, act) in previous_ctrl.iter_mut().zip(&robot.actuator) {
        *q = data.ctrl()[*act];
    }
    let mut last_phase: Option<Phase> = None;
    let mut standing = SupportWatch::new(model, &robot);
    // The foot force sensors at every physics step, for the force estimator.
    let mut ground_force = GroundForceSampler::new(substeps);
    // The clamped commands last reported, and when.
    let mut clamps_noted = (0, f64::NEG_INFINITY);
    let outcome = loop {
        if stop.load(Ordering::Relaxed) {
            break Outcome::Interrupted;
        }
        let t = data.time();
        let m = Measurement {
            ground_force_ramps: ground_force.take(),
            ..measure(&data, &robot)
        };
        if let Some(source) = source.as_deref_mut() {
            let since = t - t0;
            controller.steer(since, source.poll(since))?;
            let total = controller.commands_clamped();
            if total > clamps_noted.0 && t - clamps_noted.1 >= CLAMP_EVENT_PERIOD {
                clamps_noted = (total, t);
                observer.event(t, &WalkEvent::CommandsClamped { total })?;
            }
        }
        let report = controller.cycle(&m)?;
        let com = data.subtree_com()[robot.waist_body];
        let support = tracking.record(&data, &m, com, &report, controller.plan());
        disturbance.record_cycle(&m, &report);
        let record = CycleRecord {
            t,
            measurement: m,
            report,
            com,
            resets: controller.pattern().resets(),
            support,
            forces: disturbance.current(),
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
        if let Some(r) = report.reset.filter(|r| r.done()) {
            observer.event(
                t,
                &WalkEvent::Reset {
                    tau_jump: r.tau_jump,
                },
            )?;
        }
        let unsupported = standing.update(t, &m);
        if let Some(reason) = fall(&config.fall, &data, &robot, &m, waist_start).or(unsupported) {
            observer.event(t, &WalkEvent::Fall { reason })?;
            break Outcome::Fell { time: t, reason };
        }
        // A steered walk stopped by its timeout waits standing while its source may still
        // start it again.
        let waiting = source
            .as_deref()
            .is_some_and(|s| s.waits(t - t0) && controller.may_restart());
        if !waiting && report.tau_next >= controller.plan().end_time() + config.fall.stand_after {
            // Past the plan's end every step is done: the phase is the final double support.
            break Outcome::Walked;
        }
        // Between two cycles the servo controls go from the last cycle's to this cycle's
        // targets (the targets are for the next cycle's time), or jump at once (zero-order
        // hold) without `[servo].interpolation`.
        let servo = controller.servo_targets();
        let from = if config.servo.interpolation {
            &previous_ctrl
        } else {
            servo
        };
        let mut diverged = None;
        for j in 0..substeps {
            let s = (j + 1) as f64 / substeps as f64;
            for (i, act) in robot.actuator.iter().enumerate() {
                data.ctrl_mut()[*act] = from[i] + s * (servo[i] - from[i]);
            }
            physics_steps += 1;
            diverged = if disturbance.acts() {
                // External force at its point, from this step's body poses.
                let share = j as f64 / substeps as f64;
                let tau = report.tau + share * (report.tau_next - report.tau);
                let t_control = data.time() - t0;
                physics_step_forced(&mut data, |data| {
                    disturbance.apply(data, t_control, tau, controller.plan())
                })
            } else {
                physics_step(&mut data)
            };
            if diverged.is_some() {
                break;
            }
            ground_force.sample(&data, &robot);
        }
        while let Some((time, event)) = disturbance.next_event() {
            observer.event(time, &event)?;
        }
        previous_ctrl = *servo;
        if let Some(time) = diverged {
            break Outcome::Diverged { time };
        }
    };
    let sim_time = match outcome {
        Outcome::Diverged { time } => time,
        _ => data.time(),
    };
    let fall_time = match outcome {
        Outcome::Fell { time, .. } => Some(time),
        _ => None,
    };
    Ok(WalkResult {
        outcome,
        steps_completed,
        steps_planned: controller.plan().steps(),
        commands_clamped: steered.then(|| controller.commands_clamped()),
        sim_time,
        time_shift: controller.pattern().tau() - (sim_time - t0),
        resets: controller.pattern().resets(),
        tau_adjust_failures: controller.pattern().tau_adjust_failures(),
        tracking: tracking.finish(),
        ik_clamps: controller.ik_clamps(),
        physics_steps,
        wall_time_s: wall.elapsed().as_secs_f64(),
        disturbance: disturbance.finish(fall_time),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A caller's configuration with a key out of its range is the caller's bad input (exit
    /// status 2), one line naming the key, found before anything is built.
    #[test]
    fn a_callers_invalid_configuration_is_bad_input_named_by_its_key() {
        let mut config = WalkConfig::default();
        config.plan.steps = 0;
        let spec = WalkSpec {
            terrain: TerrainSpec::Flat,
            config,
            variant: Variant::Tau,
            model: RobotModel::Embedded,
        };
        let Err(e) = prepare(&spec) else {
            panic!("plan.steps = 0 was accepted");
        };
        assert!(
            matches!(e, SimError::Config(ConfigError::Invalid { .. })),
            "{e:?}"
        );
        let message = e.to_string();
        assert!(
            message.starts_with("configuration: plan.steps: must be in [1, "),
            "{message}"
        );
        assert!(!message.contains("built-in"), "{message}");
        assert_eq!(message.lines().count(), 1, "{message}");
    }
}
