//! How well a walk realises its own ZMP plan (docs/method.md#how-a-walk-is-judged), computed inside the run.
//!
//! Per control cycle (allocation-free: every buffer is preallocated from the plan's length
//! before the loop; [`Tracking::finish`] sorts once at the end):
//! - **single support**: one foot carries more than [`SINGLE_SUPPORT_SHARE`] of the total
//!   vertical ground force and the total is above [`SINGLE_SUPPORT_FORCE`];
//! - **ZMP tracking error**: in single support, the horizontal distance between the measured
//!   centre of pressure and the commanded ZMP `pref + paux`. The commanded ZMP of a sample is
//!   `pref(tau[k]) + paux[k-1]`: the inverse system realises `paux[k-1]` at sample `k`
//!   (eq. 19-22). With Section II.A on, the centre of pressure to compare with is the one
//!   the controller expects, the commanded ZMP without the II.A term
//!   ([`CycleReport::expected_cop_offset`]: an external force `f` moves the centre of
//!   pressure of the pattern's motion by `f z_h / (M g)`, which the term cancels), in every
//!   variant alike; without it (II.A off, or no feedback) that is `pref + paux` exactly. Both are compared in the frame of the plan: the leg kinematics only command
//!   the feet relative to the waist, so the real feet drift from the planned footholds; the
//!   measured centre of pressure is taken relative to the loaded soles and put back on their
//!   commanded footholds (as the controller does for eq. 29);
//! - **sole-edge fraction**: share of single-support cycles whose stance-foot centre of
//!   pressure lies within [`EDGE_MARGIN`] of the sole's edge, in the sole's own frame
//!   (orientation from the sole site's `site_xmat`, half-size from the sole geom's size,
//!   [`sole_half_sizes`]);
//! - **drift**: per step, the largest horizontal distance between the measured whole-body CoM
//!   (in the frame of the plan, as above) and the pattern CoM commanded for that sample; step
//!   `i` runs from the lift-off of swing `i` to the lift-off of swing `i + 1` (the last one
//!   includes the final standing). Reported as the largest of the first and of the last
//!   [`DRIFT_WINDOW`] steps, and per step;
//! - **tracking error per step**: the 95th percentile of the single-support ZMP tracking error
//!   of each step (steps as for the drift), and over all the single-support cycles of the first
//!   and of the last [`DRIFT_WINDOW`] steps: whether the error grows along a long walk;
//! - **landing error**: per swing, the horizontal distance between where the foot stands (its
//!   measured sole centre, world frame) and where the plan puts it, read at the first cycle
//!   after the swing in which it carries the robot (the next single support, or the final
//!   double support); reported as median and maximum over the walk's swings;
//! - **step durations**: how long each step (its single plus its double support) took in real
//!   time, from the cycle whose virtual time first reaches the step's planned lift-off to the
//!   one that first reaches the next step's (the last step's ends at the end of the plan);
//!   with eq. (28) virtual time runs faster or slower than real time and the steps' durations
//!   spread around the planned one. Reported per completed step and as minimum, median,
//!   maximum and standard deviation.
//!
//! - **causes of the large errors** ([`ExcessClasses`], docs/walk-quality.md#causes-of-the-large-errors):
//!   every single-support cycle whose tracking error exceeds [`EXCESS_ERROR`] is counted in
//!   the first of these classes that it meets: `late_landing` (the plan has moved the support
//!   onto a foot that does not carry the robot: in its double support the loaded foot is the
//!   one the reference ZMP leaves, or in the first half of its single support the loaded foot
//!   is the swing foot), `early_landing` (the loaded foot is the one the plan moves the
//!   support onto before the plan is there: in its double support the foot the reference
//!   ZMP goes to, or in the second half of its single support the swing foot),
//!   `outside_sole` (the commanded ZMP lies outside the loaded sole's rectangle),
//!   `after_touchdown` (within [`AFTER_TOUCHDOWN`] of real time after the loaded foot's
//!   touchdown: the first cycle in which its vertical force exceeded [`TOUCHDOWN_FORCE`]),
//!   `cop_on_edge` (the centre of pressure within [`EDGE_MARGIN`] of the sole's edge), and
//!   `other`; the [`WORST_CYCLES`] largest errors of the walk are kept with their cause;
//!
//! Diagnostics (the attribution of the tracking error, README "Walk quality"), same samples:
//! - `ss_model_zmp_error_*`: the multibody ZMP of the *commanded* whole-body motion
//!   ([`crate::control::multibody`], from the controller's link CoM kinematics) against `pref + paux`
//!   (plus the II.A reference shift, [`CycleReport::reference_shift`], the pattern's ZMP):
//!   what the cart-table model misses;
//! - `ss_cop_model_error_median`: the measured centre of pressure against that multibody ZMP
//!   (moved by `f z_h / (M g)` with Section II.A on, as above): what servo tracking,
//!   compliance and feedback add;
//! - `com_solve_error_max`: commanded kinematic CoM against the pattern CoM (waist solve);
//! - `com_servo_error_*`: measured CoM against the commanded kinematic CoM (servo tracking).
//!
//! Every single-support cycle is also returned by [`Tracking::record`] as a [`SupportSample`]
//! (the stance foot, its centre of pressure and the commanded ZMP in that sole's frame): the
//! sole-edge fraction is computed from it, and the run hands it to observers in
//! [`crate::run::walk::CycleRecord::support`], so that the `zmp_tracking.png` figure of
//! `sim figures` shows exactly the cycles and the classification these metrics count.

use mujoco::{Data, Model};
use serde::Serialize;

use crate::control::compliance::to_sole;
use crate::control::controller::CycleReport;
use crate::control::gait::{GaitPlan, Phase};
use crate::control::multibody::MultibodyZmp;
use crate::world::robot::RobotIndex;
use crate::world::sensing::Measurement;
use crate::world::side::{Feet, Side};
use crate::SimError;

/// Share of the vertical force on one foot above which a cycle is single support.
pub const SINGLE_SUPPORT_SHARE: f64 = 0.9;
/// Total vertical force \[N\] above which a cycle can be single support.
pub const SINGLE_SUPPORT_FORCE: f64 = 100.0;
/// Distance from the sole edge \[m\] within which the centre of pressure counts as on the edge.
pub const EDGE_MARGIN: f64 = 0.01;
/// Number of steps at the start and at the end of a walk compared for drift.
pub const DRIFT_WINDOW: usize = 10;
/// Single-support tracking error \[m\] above which a cycle is classified by its cause
/// ([`ExcessClasses`]): a walk's p95 is at most this exactly when at most 5 % of its
/// single-support cycles exceed it.
pub const EXCESS_ERROR: f64 = 0.05;
/// Real time \[s\] after a foot's touchdown within which a large error counts as
/// `after_touchdown`.
pub const AFTER_TOUCHDOWN: f64 = 0.2;
/// Vertical force \[N\] above which a foot counts as landed (the touchdown handling's).
pub const TOUCHDOWN_FORCE: f64 = 60.0;
/// Number of the largest single-support errors of a walk kept with their cause.
pub const WORST_CYCLES: usize = 10;

/// Why a single-support cycle's tracking error exceeds [`EXCESS_ERROR`]: the first class
/// that applies, in this order (the module doc defines each).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ExcessCause {
    LateLanding,
    EarlyLanding,
    OutsideSole,
    AfterTouchdown,
    CopOnEdge,
    Other,
}

/// How many single-support cycles exceed [`EXCESS_ERROR`], and why.
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct ExcessClasses {
    /// [`EXCESS_ERROR`] \[m\].
    pub threshold: f64,
    /// Single-support cycles whose error exceeds it.
    pub cycles: usize,
    /// `cycles` over all single-support cycles (`None` without single support).
    pub fraction: Option<f64>,
    /// The cycles of each [`ExcessCause`] (they add up to `cycles`).
    pub late_landing: ExcessClass,
    pub early_landing: ExcessClass,
    pub outside_sole: ExcessClass,
    pub after_touchdown: ExcessClass,
    pub cop_on_edge: ExcessClass,
    pub other: ExcessClass,
}

/// The single-support cycles of one [`ExcessCause`]: how many, and where in the loaded sole
/// the centre of pressure and the commanded ZMP were on average (the sole's frame of
/// [`SupportSample`], `y` turned so that it points to the inside, towards the other foot,
/// on either foot).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct ExcessClass {
    pub cycles: usize,
    /// `cycles` over all single-support cycles (`None` without single support).
    pub fraction: Option<f64>,
    /// Mean tracking error \[m\] (`None` without cycles).
    pub error_mean: Option<f64>,
    /// Mean centre of pressure `[x, y inwards]` \[m\].
    pub cop_mean: Option<[f64; 2]>,
    /// Mean commanded ZMP `[x, y inwards]` \[m\].
    pub commanded_mean: Option<[f64; 2]>,
    /// Mean |multibody ZMP of the commanded motion - the pattern's ZMP| \[m\] (as
    /// `ss_model_zmp_error_*`): how far the commanded motion itself is from the plan.
    pub model_error_mean: Option<f64>,
    /// Mean |measured CoM - commanded kinematic CoM| \[m\] (as `com_servo_error_*`).
    pub com_servo_error_mean: Option<f64>,
    /// Mean forward lean of the body (pitch, `Measurement::lean`) \[rad\].
    pub lean_mean: Option<f64>,
}

/// Sums of one class while the walk runs.
#[derive(Debug, Clone, Copy, Default)]
struct ClassSums {
    cycles: usize,
    error: f64,
    cop: [f64; 2],
    commanded: [f64; 2],
    /// Cycles with a multibody ZMP of the commanded motion, and the sum of its errors.
    model_cycles: usize,
    model_error: f64,
    servo: f64,
    lean: f64,
}

/// What a large error's cycle adds to its class besides its [`SupportSample`].
#[derive(Debug, Clone, Copy)]
struct ExcessContext {
    model_error: Option<f64>,
    servo: f64,
    lean: f64,
}

impl ClassSums {
    fn add(&mut self, sample: &SupportSample, context: ExcessContext) {
        // The inside of the right sole is its +y, of the left its -y.
        let inward = match sample.side {
            Side::Right => 1.0,
            Side::Left => -1.0,
        };
        self.cycles += 1;
        self.error += sample.error;
        for (sum, v) in [
            (&mut self.cop, sample.cop),
            (&mut self.commanded, sample.commanded),
        ] {
            sum[0] += v[0];
            sum[1] += inward * v[1];
        }
        if let Some(e) = context.model_error {
            self.model_cycles += 1;
            self.model_error += e;
        }
        self.servo += context.servo;
        self.lean += context.lean;
    }

    fn class(&self, ss_cycles: usize) -> ExcessClass {
        let n = self.cycles as f64;
        let mean = |v: [f64; 2]| (self.cycles > 0).then(|| [v[0] / n, v[1] / n]);
        ExcessClass {
            cycles: self.cycles,
            fraction: (ss_cycles > 0).then(|| n / ss_cycles as f64),
            error_mean: (self.cycles > 0).then(|| self.error / n),
            cop_mean: mean(self.cop),
            commanded_mean: mean(self.commanded),
            model_error_mean: (self.model_cycles > 0)
                .then(|| self.model_error / self.model_cycles as f64),
            com_servo_error_mean: (self.cycles > 0).then(|| self.servo / n),
            lean_mean: (self.cycles > 0).then(|| self.lean / n),
        }
    }
}

/// The [`ClassSums`] of every [`ExcessCause`], in its order.
#[derive(Debug, Clone, Copy, Default)]
struct Excess([ClassSums; 6]);

impl Excess {
    fn add(&mut self, cause: ExcessCause, sample: &SupportSample, context: ExcessContext) {
        self.0[cause as usize].add(sample, context);
    }

    fn classes(&self, ss_cycles: usize) -> ExcessClasses {
        let c = self.0.map(|s| s.class(ss_cycles));
        let cycles = self.0.iter().map(|s| s.cycles).sum::<usize>();
        ExcessClasses {
            threshold: EXCESS_ERROR,
            cycles,
            fraction: (ss_cycles > 0).then(|| cycles as f64 / ss_cycles as f64),
            late_landing: c[ExcessCause::LateLanding as usize],
            early_landing: c[ExcessCause::EarlyLanding as usize],
            outside_sole: c[ExcessCause::OutsideSole as usize],
            after_touchdown: c[ExcessCause::AfterTouchdown as usize],
            cop_on_edge: c[ExcessCause::CopOnEdge as usize],
            other: c[ExcessCause::Other as usize],
        }
    }
}

/// One of the [`WORST_CYCLES`] largest single-support errors of a walk.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WorstCycle {
    /// Simulation time at the start of the cycle \[s\] (the MCAP's).
    pub time: f64,
    /// Virtual time of the sample \[s\].
    pub tau: f64,
    /// The plan's phase at `tau` (0 double support, 1 right foot swinging, 2 left).
    pub plan_phase: u8,
    /// The loaded foot: `"right"` or `"left"`.
    pub foot: &'static str,
    /// Real time since that foot's touchdown \[s\] (`None` if it has stood since the start).
    pub since_touchdown: Option<f64>,
    /// |CoP - commanded ZMP| \[m\].
    pub error: f64,
    pub cause: ExcessCause,
    /// The centre of pressure and the commanded ZMP in the sole's frame \[m\], as in
    /// [`SupportSample`].
    pub cop: [f64; 2],
    pub commanded: [f64; 2],
}

/// The numbers of docs/method.md#how-a-walk-is-judged for one run (and the attribution diagnostics).
#[derive(Debug, Clone, PartialEq, Default, Serialize)]
pub struct TrackingMetrics {
    /// Number of single-support cycles.
    pub ss_cycles: usize,
    /// Median of the single-support ZMP tracking error \[m\] (`None` without single support).
    pub ss_zmp_error_median: Option<f64>,
    /// 95th percentile of the single-support ZMP tracking error \[m\].
    pub ss_zmp_error_p95: Option<f64>,
    /// Share of single-support cycles with the centre of pressure within 1 cm of the sole edge.
    pub sole_edge_fraction: Option<f64>,
    /// 95th percentile of the single-support ZMP tracking error over the single-support cycles
    /// of the first [`DRIFT_WINDOW`] steps \[m\] (`None` without any).
    pub ss_zmp_error_p95_first: Option<f64>,
    /// The same over the last [`DRIFT_WINDOW`] steps \[m\].
    pub ss_zmp_error_p95_last: Option<f64>,
    /// 95th percentile of the single-support ZMP tracking error of each step \[m\], steps 1..
    /// (`None` for a step without single support), steps as for `com_drift_per_step`.
    pub ss_zmp_error_p95_per_step: Vec<Option<f64>>,
    /// Largest per-step drift |CoM - pattern CoM| over the first [`DRIFT_WINDOW`] steps \[m\].
    pub com_drift_first: Option<f64>,
    /// Largest per-step drift over the last [`DRIFT_WINDOW`] steps \[m\].
    pub com_drift_last: Option<f64>,
    /// Per-step maximum of |CoM - pattern CoM| \[m\], steps 1.. (0 for a step not reached).
    pub com_drift_per_step: Vec<f64>,
    /// Median over the swings of |measured sole centre - planned foothold| after landing \[m\].
    pub landing_error_median: Option<f64>,
    /// Largest of the same \[m\].
    pub landing_error_max: Option<f64>,
    /// Largest |measured ZMP - (pref + paux)| over every cycle with support, double support
    /// included (world frame, same sample) \[m\].
    pub max_zmp_error_all_phases: f64,
    /// Median, single support, |multibody ZMP of the commanded motion - (pref + paux)| \[m\].
    pub ss_model_zmp_error_median: Option<f64>,
    /// 95th percentile of the same \[m\].
    pub ss_model_zmp_error_p95: Option<f64>,
    /// Median, single support, |measured CoP - multibody ZMP of the commanded motion| \[m\].
    pub ss_cop_model_error_median: Option<f64>,
    /// Largest |commanded kinematic CoM - pattern CoM| \[m\].
    pub com_solve_error_max: f64,
    /// Median, single support, |measured CoP - multibody ZMP of the measured motion| \[m\]
    /// (link poses of the simulated robot, 5 ms finite differences): how far the contact
    /// forces are from the rigid-link dynamics of the motion (a check of the diagnostics).
    pub ss_cop_actual_error_median: Option<f64>,
    /// Median, single support, |multibody ZMP of the measured motion - multibody ZMP of the
    /// commanded motion| \[m\]: what the servos' tracking of the commanded motion misses.
    pub ss_actual_model_error_median: Option<f64>,
    /// Median |measured CoM - commanded kinematic CoM| (plan frame) \[m\].
    pub com_servo_error_median: Option<f64>,
    /// Largest |measured CoM - commanded kinematic CoM| (plan frame) \[m\].
    pub com_servo_error_max: f64,
    /// Single-support samples not stored because the preallocated buffers were full.
    pub samples_dropped: usize,
    /// Real-time duration of each completed step (single plus double support) \[s\], step 1 first.
    pub step_durations: Vec<f64>,
    /// Shortest of `step_durations` \[s\] (`None` before a step is complete).
    pub step_duration_min: Option<f64>,
    /// Median (nearest rank) of `step_durations` \[s\].
    pub step_duration_median: Option<f64>,
    /// Longest of `step_durations` \[s\].
    pub step_duration_max: Option<f64>,
    /// Standard deviation of `step_durations` (over the steps, not a sample estimate) \[s\].
    pub step_duration_std: Option<f64>,
    /// Virtual time's lead over real time, `tau - t`, as each step starts (as in
    /// `step_durations`, step 1 first, then the end of the plan) \[s\]: with the tau adjust of
    /// eq. (28) the walk changes its speed, and these show by how much.
    pub step_time_shifts: Vec<f64>,
    /// The single-support cycles whose tracking error exceeds [`EXCESS_ERROR`], by cause.
    pub ss_excess: ExcessClasses,
    /// The [`WORST_CYCLES`] largest single-support errors, largest first.
    pub ss_worst_cycles: Vec<WorstCycle>,
}

/// One single-support cycle seen from its stance sole.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupportSample {
    /// The foot that carries more than [`SINGLE_SUPPORT_SHARE`] of the vertical force.
    pub side: Side,
    /// Its measured centre of pressure in its sole's frame `[x, y]` \[m\]: origin at the sole
    /// centre, axes of the sole site (x forward along the sole, y to the left), from the site's
    /// measured pose (so a yawed or tilted foot is accounted for).
    pub cop: [f64; 2],
    /// The commanded ZMP `pref(tau[k]) + paux[k-1]` (without the Section II.A term: the
    /// expected centre of pressure, as for the tracking error) relative to the centre the previous cycle
    /// commanded for this sole (the same sample pairing as the tracking error), in the axes of
    /// that commanded sole (turned by its commanded yaw; the ankle compliance only tilts it).
    pub commanded: [f64; 2],
    /// |CoP - commanded ZMP| \[m\] (plan frame), the cycle's tracking error.
    pub error: f64,
    /// Its cause if it exceeds [`EXCESS_ERROR`].
    pub cause: Option<ExcessCause>,
}

/// What the previous cycle commanded for this one.
#[derive(Debug, Clone, Copy)]
struct Commanded {
    /// `pref(tau[k]) + paux[k-1]` is formed from this cycle's `pref` and this `paux`.
    paux: [f64; 2],
    /// The expected centre of pressure relative to `pref` ([`CycleReport::expected_cop_offset`]).
    cop_offset: [f64; 2],
    /// The Section II.A term ([`CycleReport::paux_force`]) and its reference shift.
    paux_force: [f64; 2],
    reference_shift: [f64; 2],
    com_ref: [f64; 2],
    com_cmd: [f64; 2],
    footholds: Feet<[f64; 3]>,
    foot_yaw: Feet<f64>,
}

/// A single-support sample kept for the next cycle, whose measured motion gives its ZMP.
#[derive(Debug, Clone, Copy)]
struct LastSample {
    /// Measured centre of pressure (world).
    cop: [f64; 2],
    /// Multibody ZMP of the commanded motion (plan frame).
    model: Option<[f64; 2]>,
    /// World-to-plan offset of the sample.
    offset: [f64; 2],
}

/// Accumulates the metrics over a run.
#[derive(Debug)]
pub struct Tracking {
    sole_site: Feet<usize>,
    /// Half-size `[x, y]` of each sole.
    sole_half: Feet<[f64; 2]>,
    errors: Vec<f64>,
    /// The step (as for `drift`) of each of `errors`.
    error_steps: Vec<usize>,
    model_errors: Vec<f64>,
    cop_model_errors: Vec<f64>,
    servo_errors: Vec<f64>,
    actual_errors: Vec<f64>,
    actual_model_errors: Vec<f64>,
    actual_zmp: MultibodyZmp,
    /// Last cycle's sample, if it was single support.
    last_sample: Option<LastSample>,
    edge_cycles: usize,
    ss_cycles: usize,
    dropped: usize,
    /// Per-step drift, index = step (0 = standing before the first lift-off).
    drift: Vec<f64>,
    /// Landing error of each swing, index = swing (0 unused), `None` until read.
    landing: Vec<Option<f64>>,
    max_all: f64,
    solve_max: f64,
    servo_max: f64,
    prev: Option<Commanded>,
    /// Control period [s].
    dt: f64,
    /// Cycles recorded so far.
    cycles: usize,
    /// Real time (from the controller's start) at which virtual time first reached the
    /// lift-off of step `i + 1` (the end of the plan for `i = steps`), `None` until then.
    step_starts: Vec<Option<f64>>,
    /// `tau - t` when each of `step_starts` was reached.
    step_shifts: Vec<f64>,
    /// Number of `step_starts` reached.
    steps_started: usize,
    /// Whether each foot carried more than [`TOUCHDOWN_FORCE`] in the last cycle.
    loaded: Feet<bool>,
    /// Simulation time of each foot's last touchdown (`None` before its first).
    touchdown: Feet<Option<f64>>,
    excess: Excess,
    worst: [Option<WorstCycle>; WORST_CYCLES],
}

impl Tracking {
    /// Buffers for a walk of `steps` steps of at most `max_cycles` control cycles.
    pub fn new(
        model: &Model,
        robot: &RobotIndex,
        plan: &GaitPlan,
        max_cycles: usize,
        dt: f64,
    ) -> Result<Tracking, SimError> {
        let steps = plan.steps();
        Ok(Tracking {
            sole_site: robot.sole_site,
            sole_half: sole_half_sizes(model, robot)?,
            errors: Vec::with_capacity(max_cycles),
            error_steps: Vec::with_capacity(max_cycles),
            model_errors: Vec::with_capacity(max_cycles),
            cop_model_errors: Vec::with_capacity(max_cycles),
            servo_errors: Vec::with_capacity(max_cycles),
            actual_errors: Vec::with_capacity(max_cycles),
            actual_model_errors: Vec::with_capacity(max_cycles),
            actual_zmp: MultibodyZmp::new(model, robot.waist_body, dt),
            last_sample: None,
            edge_cycles: 0,
            ss_cycles: 0,
            dropped: 0,
            drift: vec![0.0; steps + 1],
            landing: vec![None; steps + 1],
            max_all: 0.0,
            solve_max: 0.0,
            servo_max: 0.0,
            prev: None,
            dt,
            cycles: 0,
            step_starts: vec![None; steps + 1],
            step_shifts: Vec::with_capacity(steps + 1),
            steps_started: 0,
            loaded: Feet {
                right: true,
                left: true,
            },
            touchdown: Feet::default(),
            excess: Excess::default(),
            worst: [None; WORST_CYCLES],
        })
    }

    /// One cycle: the measurement `m` and the measured CoM `com` at the start of the cycle,
    /// and what the controller decided in it, on its footstep plan `plan` (re-planned online
    /// when the walk is steered). Returns the cycle's [`SupportSample`] if it is single
    /// support. Allocation-free.
    pub fn record(
        &mut self,
        data: &Data,
        m: &Measurement,
        com: [f64; 3],
        report: &CycleReport,
        plan: &GaitPlan,
    ) -> Option<SupportSample> {
        // The ZMP of the measured motion is that of the previous sample (central differences).
        let ground = if m.zmp.is_some() { m.zmp_z } else { 0.0 };
        let actual = self.actual_zmp.push(data.xipos(), ground);
        if let (Some(a), Some(LastSample { cop, model, offset })) = (actual, self.last_sample) {
            if self.actual_errors.len() < self.actual_errors.capacity() {
                self.actual_errors.push(dist(a, cop));
                if let Some(z) = model {
                    let a_plan = [a[0] + offset[0], a[1] + offset[1]];
                    self.actual_model_errors.push(dist(a_plan, z));
                }
            }
        }
        self.last_sample = None;
        if let Some(p) = m.zmp {
            let offset = report.expected_cop_offset();
            let e = [0, 1].map(|a| p[a] - report.pref[a] - offset[a]);
            self.max_all = self.max_all.max(e[0].hypot(e[1]));
        }
        let solve = [0, 1].map(|a| report.com_cmd[a] - report.com_ref[a]);
        self.solve_max = self.solve_max.max(solve[0].hypot(solve[1]));
        self.record_landing(m, report.phase, plan);
        self.record_step_start(report.tau_next, plan);
        for (side, fz) in m.foot_fz.iter() {
            let loaded = *fz > TOUCHDOWN_FORCE;
            if loaded && !self.loaded[side] {
                self.touchdown[side] = Some(data.time());
            }
            self.loaded[side] = loaded;
        }
        let mut support = None;
        if let Some(prev) = self.prev {
            let offset = plan_offset(m, &prev.footholds);
            let com_plan = [com[0] + offset[0], com[1] + offset[1]];
            let drift = dist(com_plan, prev.com_ref);
            let step = match report.phase {
                Phase::Single { step, .. } | Phase::Double { step } => step,
            };
            if let Some(d) = self.drift.get_mut(step) {
                *d = d.max(drift);
            }
            let servo = dist(com_plan, prev.com_cmd);
            self.servo_max = self.servo_max.max(servo);
            // The expected centre of pressure, and the pattern's ZMP (the same without II.A).
            let cmd = [0, 1].map(|a| report.pref[a] + prev.cop_offset[a]);
            let pattern = [0, 1].map(|a| report.pref[a] + (prev.paux[a] + prev.reference_shift[a]));
            support = self.support_sample(data, m, cmd, &prev.footholds, &prev.foot_yaw);
            if let (Some(sample), Some(p)) = (support.as_mut(), m.zmp) {
                self.ss_cycles += 1;
                let cop = [p[0] + offset[0], p[1] + offset[1]];
                sample.error = dist(cop, cmd);
                if sample.error > EXCESS_ERROR {
                    let cause = self.cause(data, sample, report.tau, plan);
                    sample.cause = Some(cause);
                    let context = ExcessContext {
                        model_error: report.zmp_model.map(|z| dist(z, pattern)),
                        servo,
                        lean: m.lean[0],
                    };
                    self.excess.add(cause, sample, context);
                    self.keep_worst(data, sample, report.tau, plan);
                }
                if self.errors.len() < self.errors.capacity() {
                    self.errors.push(sample.error);
                    self.error_steps.push(step);
                    self.servo_errors.push(servo);
                    if let Some(z) = report.zmp_model {
                        self.model_errors.push(dist(z, pattern));
                        let moved = [0, 1].map(|a| z[a] - prev.paux_force[a]);
                        self.cop_model_errors.push(dist(cop, moved));
                    }
                } else {
                    self.dropped += 1;
                }
                self.last_sample = Some(LastSample {
                    cop: p,
                    model: report.zmp_model,
                    offset,
                });
                if self.on_edge(sample) {
                    self.edge_cycles += 1;
                }
            }
        }
        self.prev = Some(Commanded {
            paux: report.paux,
            cop_offset: report.expected_cop_offset(),
            paux_force: report.paux_force,
            reference_shift: report.reference_shift,
            com_ref: report.com_ref,
            com_cmd: report.com_cmd,
            footholds: report.footholds,
            foot_yaw: report.foot_yaw,
        });
        support
    }

    /// Notes the real time at which virtual time `tau_next` (the next cycle's) first reaches
    /// the planned start of a step.
    fn record_step_start(&mut self, tau_next: f64, plan: &GaitPlan) {
        self.cycles += 1;
        let t = self.cycles as f64 * self.dt;
        // Virtual time reaches the steps' starts in order (a jump may pass several at once).
        while let Some(start @ None) = self.step_starts.get_mut(self.steps_started) {
            if self.steps_started > plan.steps() || tau_next < plan.lift_off(self.steps_started + 1)
            {
                break;
            }
            *start = Some(t);
            self.step_shifts.push(tau_next - t);
            self.steps_started += 1;
        }
    }

    /// Reads the landing error of the swing that ended before `phase`, once per swing.
    fn record_landing(&mut self, m: &Measurement, phase: Phase, plan: &GaitPlan) {
        let steps = plan.steps();
        let (swing, foot) = match phase {
            Phase::Single { step, swing, .. } if step >= 2 => (step - 1, swing.other()),
            Phase::Double { step } if step == steps => (step, plan.swing_foot(step)),
            _ => return,
        };
        if let Some(slot @ None) = self.landing.get_mut(swing) {
            let hold = plan.foothold(foot, swing);
            *slot = Some(dist(m.sole_xy[foot], [hold.x, hold.y]));
        }
    }

    /// The cycle's [`SupportSample`] if it is single support: one foot carries more than
    /// [`SINGLE_SUPPORT_SHARE`] of a total vertical force above [`SINGLE_SUPPORT_FORCE`].
    /// `cmd` is the commanded ZMP of the sample, `footholds` and `yaw` the sole centres and
    /// yaws commanded for it (plan frame).
    fn support_sample(
        &self,
        data: &Data,
        m: &Measurement,
        cmd: [f64; 2],
        footholds: &Feet<[f64; 3]>,
        yaw: &Feet<f64>,
    ) -> Option<SupportSample> {
        let total = m.foot_fz.sum();
        if m.zmp.is_none() || total <= SINGLE_SUPPORT_FORCE {
            return None;
        }
        let side = Side::BOTH
            .into_iter()
            .find(|&f| m.foot_fz[f] > SINGLE_SUPPORT_SHARE * total)?;
        // Always present: the stance foot carries more than 90 N, far above the 1 N below
        // which `measure` leaves a foot's centre of pressure out.
        let cop = m.foot_cop[side]?;
        let site = self.sole_site[side];
        let centre = data.site_xpos()[site];
        let r = data.site_xmat()[site];
        let dz = m.foot_ground_z[side].map_or(0.0, |z| z - centre[2]);
        let d = [cop[0], cop[1], dz];
        // Row-major world-from-site matrix: local = R^T d.
        let local = [0, 1].map(|c| r[c] * d[0] + r[3 + c] * d[1] + r[6 + c] * d[2]);
        let hold = footholds[side];
        Some(SupportSample {
            side,
            cop: local,
            commanded: to_sole([cmd[0] - hold[0], cmd[1] - hold[1]], yaw[side]),
            error: 0.0,
            cause: None,
        })
    }

    /// The [`ExcessCause`] of a single-support sample of virtual time `tau` (the classes in
    /// the order of the module doc).
    fn cause(&self, data: &Data, sample: &SupportSample, tau: f64, plan: &GaitPlan) -> ExcessCause {
        let loaded = sample.side;
        match plan.phase(tau) {
            Phase::Double { step } => {
                // The foot the reference ZMP moves onto: the first stance foot before the
                // first swing, else the one that has just landed.
                let arriving = if step == 0 {
                    plan.swing_foot(1).other()
                } else {
                    plan.swing_foot(step)
                };
                return if loaded == arriving {
                    ExcessCause::EarlyLanding
                } else {
                    ExcessCause::LateLanding
                };
            }
            Phase::Single { swing, s, .. } if swing == loaded => {
                return if s < 0.5 {
                    ExcessCause::LateLanding
                } else {
                    ExcessCause::EarlyLanding
                };
            }
            Phase::Single { .. } => {}
        }
        let half = self.sole_half[loaded];
        let c = sample.commanded;
        if c[0].abs() > half[0] || c[1].abs() > half[1] {
            return ExcessCause::OutsideSole;
        }
        if self.touchdown[loaded].is_some_and(|t| data.time() - t < AFTER_TOUCHDOWN) {
            return ExcessCause::AfterTouchdown;
        }
        if self.on_edge(sample) {
            return ExcessCause::CopOnEdge;
        }
        ExcessCause::Other
    }

    /// Keeps `sample` among the [`WORST_CYCLES`] largest errors if it is one of them.
    fn keep_worst(&mut self, data: &Data, sample: &SupportSample, tau: f64, plan: &GaitPlan) {
        let Some(cause) = sample.cause else {
            return;
        };
        // The empty slot, else the smallest kept error if this one is larger.
        let mut slot = 0;
        for (i, w) in self.worst.iter().enumerate() {
            match (w, &self.worst[slot]) {
                (None, _) => {
                    slot = i;
                    break;
                }
                (Some(a), Some(b)) if a.error < b.error => slot = i,
                _ => {}
            }
        }
        if self.worst[slot].is_some_and(|w| w.error >= sample.error) {
            return;
        }
        let side = sample.side;
        self.worst[slot] = Some(WorstCycle {
            time: data.time(),
            tau,
            plan_phase: plan.phase(tau).code(),
            foot: match side {
                Side::Right => "right",
                Side::Left => "left",
            },
            since_touchdown: self.touchdown[side].map(|t| data.time() - t),
            error: sample.error,
            cause,
            cop: sample.cop,
            commanded: sample.commanded,
        });
    }

    /// Whether the sample's centre of pressure is within [`EDGE_MARGIN`] of its sole's edge.
    fn on_edge(&self, sample: &SupportSample) -> bool {
        let half = self.sole_half[sample.side];
        let margin = (half[0] - sample.cop[0].abs()).min(half[1] - sample.cop[1].abs());
        margin < EDGE_MARGIN
    }

    /// The 95th percentile of the single-support tracking error over the first and over the
    /// last [`DRIFT_WINDOW`] steps, and per step (steps 1..).
    fn per_step_p95(&self) -> (Option<f64>, Option<f64>, Vec<Option<f64>>) {
        let steps = self.drift.len() - 1;
        let mut by_step = vec![Vec::new(); steps + 1];
        for (&step, &e) in self.error_steps.iter().zip(&self.errors) {
            if let Some(b) = by_step.get_mut(step) {
                b.push(e);
            }
        }
        let window = steps.min(DRIFT_WINDOW);
        let pooled = |from: usize, to: usize| {
            let mut v: Vec<f64> = by_step[from..to].iter().flatten().copied().collect();
            quantiles(&mut v).1
        };
        let first = pooled(1, 1 + window);
        let last = pooled(steps + 1 - window, steps + 1);
        let per_step = by_step.iter_mut().skip(1).map(|b| quantiles(b).1).collect();
        (first, last, per_step)
    }

    /// The metrics of the run (sorts the samples once).
    pub fn finish(mut self) -> TrackingMetrics {
        let (p95_first, p95_last, p95_per_step) = self.per_step_p95();
        let (median, p95) = quantiles(&mut self.errors);
        let mut worst: Vec<WorstCycle> = self.worst.iter().flatten().copied().collect();
        worst.sort_by(|a, b| b.error.total_cmp(&a.error));
        let excess = self.excess.classes(self.ss_cycles);
        let (model_median, model_p95) = quantiles(&mut self.model_errors);
        let (cop_model_median, _) = quantiles(&mut self.cop_model_errors);
        let (servo_median, _) = quantiles(&mut self.servo_errors);
        let (actual_median, _) = quantiles(&mut self.actual_errors);
        let (actual_model_median, _) = quantiles(&mut self.actual_model_errors);
        let per_step: Vec<f64> = self.drift.iter().skip(1).copied().collect();
        let mut landing: Vec<f64> = self.landing.iter().flatten().copied().collect();
        let landing_max = landing.iter().copied().reduce(f64::max);
        let (landing_median, _) = quantiles(&mut landing);
        let window = |s: &[f64]| s.iter().copied().reduce(f64::max);
        let first = window(&per_step[..per_step.len().min(DRIFT_WINDOW)]);
        let last = window(&per_step[per_step.len().saturating_sub(DRIFT_WINDOW)..]);
        let step_durations: Vec<f64> = self
            .step_starts
            .windows(2)
            .map_while(|w| Some(w[1]? - w[0]?))
            .collect();
        let mut sorted = step_durations.clone();
        let (step_median, _) = quantiles(&mut sorted);
        let n = step_durations.len() as f64;
        let mean = step_durations.iter().sum::<f64>() / n;
        let step_std = (!step_durations.is_empty()).then(|| {
            (step_durations
                .iter()
                .map(|d| (d - mean).powi(2))
                .sum::<f64>()
                / n)
                .sqrt()
        });
        TrackingMetrics {
            ss_cycles: self.ss_cycles,
            ss_zmp_error_median: median,
            ss_zmp_error_p95: p95,
            sole_edge_fraction: (self.ss_cycles > 0)
                .then(|| self.edge_cycles as f64 / self.ss_cycles as f64),
            ss_zmp_error_p95_first: p95_first,
            ss_zmp_error_p95_last: p95_last,
            ss_zmp_error_p95_per_step: p95_per_step,
            com_drift_first: first,
            com_drift_last: last,
            com_drift_per_step: per_step,
            landing_error_median: landing_median,
            landing_error_max: landing_max,
            max_zmp_error_all_phases: self.max_all,
            ss_model_zmp_error_median: model_median,
            ss_model_zmp_error_p95: model_p95,
            ss_cop_model_error_median: cop_model_median,
            com_solve_error_max: self.solve_max,
            ss_cop_actual_error_median: actual_median,
            ss_actual_model_error_median: actual_model_median,
            com_servo_error_median: servo_median,
            com_servo_error_max: self.servo_max,
            samples_dropped: self.dropped,
            step_duration_min: sorted.first().copied(),
            step_duration_median: step_median,
            step_duration_max: sorted.last().copied(),
            step_duration_std: step_std,
            step_time_shifts: self.step_shifts.clone(),
            step_durations,
            ss_excess: excess,
            ss_worst_cycles: worst,
        }
    }
}

pub use crate::world::robot::sole_half_sizes;

/// What to add to a measured world position to put it in the frame of the plan: the commanded
/// footholds minus the measured sole centres, weighted by the vertical force on each foot.
pub fn plan_offset(m: &Measurement, footholds: &Feet<[f64; 3]>) -> [f64; 2] {
    let total = m.foot_fz.sum();
    if total <= 0.0 {
        return [0.0; 2];
    }
    let mut out = [0.0; 2];
    for (side, fz) in m.foot_fz.iter() {
        let (hold, sole) = (footholds[side], m.sole_xy[side]);
        let w = fz.max(0.0) / total;
        for (axis, o) in out.iter_mut().enumerate() {
            *o += w * (hold[axis] - sole[axis]);
        }
    }
    out
}

fn dist(a: [f64; 2], b: [f64; 2]) -> f64 {
    (a[0] - b[0]).hypot(a[1] - b[1])
}

/// Median and 95th percentile (nearest rank) of `v`, sorting it; `None` for no samples.
pub fn quantiles(v: &mut [f64]) -> (Option<f64>, Option<f64>) {
    if v.is_empty() {
        return (None, None);
    }
    v.sort_by(f64::total_cmp);
    let rank = |q: f64| {
        let i = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
        v[i]
    };
    (Some(rank(0.5)), Some(rank(0.95)))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quantiles_by_nearest_rank() {
        let mut v: Vec<f64> = (1..=100).rev().map(f64::from).collect();
        assert_eq!(quantiles(&mut v), (Some(50.0), Some(95.0)));
        assert_eq!(quantiles(&mut []), (None, None));
        assert_eq!(quantiles(&mut [3.0]), (Some(3.0), Some(3.0)));
    }

    #[test]
    fn excess_classes_add_up_and_turn_y_inwards() {
        let sample = |side, cop: [f64; 2], commanded: [f64; 2]| SupportSample {
            side,
            cop,
            commanded,
            error: 0.08,
            cause: None,
        };
        let context = ExcessContext {
            model_error: Some(0.02),
            servo: 0.01,
            lean: 0.004,
        };
        let mut excess = Excess::default();
        // The same centre of pressure, 5 cm to the inside, on either foot.
        let right = sample(Side::Right, [0.06, 0.05], [0.0, 0.01]);
        let left = sample(Side::Left, [0.04, -0.05], [0.0, -0.01]);
        excess.add(ExcessCause::AfterTouchdown, &right, context);
        excess.add(ExcessCause::AfterTouchdown, &left, context);
        excess.add(ExcessCause::LateLanding, &left, context);
        let c = excess.classes(10);
        assert_eq!((c.cycles, c.fraction), (3, Some(0.3)));
        let a = c.after_touchdown;
        assert_eq!((a.cycles, a.fraction), (2, Some(0.2)));
        let cop = a.cop_mean.unwrap();
        assert!((cop[0] - 0.05).abs() < 1e-12 && (cop[1] - 0.05).abs() < 1e-12);
        assert!((a.commanded_mean.unwrap()[1] - 0.01).abs() < 1e-12);
        assert!((a.error_mean.unwrap() - 0.08).abs() < 1e-12);
        assert_eq!(c.late_landing.cycles, 1);
        assert_eq!((c.other.cycles, c.other.cop_mean), (0, None));
    }

    #[test]
    fn plan_offset_puts_the_loaded_foot_on_its_foothold() {
        let m = Measurement {
            foot_fz: Feet {
                right: 0.0,
                left: 500.0,
            },
            sole_xy: Feet {
                right: [0.0, -0.1],
                left: [0.32, 0.09],
            },
            ..Default::default()
        };
        let holds = Feet {
            right: [0.0, -0.08, 0.0],
            left: [0.3, 0.08, 0.0],
        };
        let o = plan_offset(&m, &holds);
        assert!((o[0] + 0.02).abs() < 1e-12 && (o[1] + 0.01).abs() < 1e-12);
    }
}
