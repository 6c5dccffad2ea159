//! Footstep plans as data: where each foot lands (position and yaw), when it lifts off and
//! how long the double support after it lasts, and the reference ZMP of the walk built from
//! them (docs/method.md#reference-zmp-of-a-walk).
//!
//! A plan starts with both feet standing at their `initial` poses. Step `i` (1-based) swings
//! `steps[i - 1].foot` from where it stands to the step's pose in a single support of
//! `single_support`; a double support of `double_support` follows. The first lift-off is at
//! `start`. Timing: `start`, then per step its single and its double support.
//!
//! The reference ZMP `pref(t)` of both axes, the input of the preview control of eq. (25-26)
//! (piecewise linear, like the offline plan of Fig. 5):
//! - at the midpoint of the initial feet until `start - double_support` of the first step;
//! - moving linearly to the first stance foot until `start`;
//! - on the stance foot (the sole centre of the foot that does not swing) in single support;
//! - moving linearly to the next stance foot in double support (after the last step, to the
//!   midpoint of the final feet), and there after the end.
//!
//! Yaw turns a foot about the vertical through its sole centre; the reference ZMP only uses
//! the sole centres, so it is the same for any yaw. Yaw is not wrapped: a plan that turns a
//! full circle ends at `2 pi`, and each step's yaw is compared with its stance foot's as it is.
//!
//! Timing is evaluated per run of consecutive steps with the same durations, so that the
//! plan of equal steps computes its phases exactly as a single period (`start + k period`).

/// Which foot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "lowercase"))]
pub enum Foot {
    /// The right foot (at `-y` when the robot faces `+x`).
    Right,
    /// The left foot.
    Left,
}

impl Foot {
    /// The other foot.
    pub fn other(self) -> Foot {
        match self {
            Foot::Right => Foot::Left,
            Foot::Left => Foot::Right,
        }
    }

    /// -1 for the right foot, +1 for the left: the side of `+y` the foot stands on.
    pub fn lateral_sign(self) -> f64 {
        match self {
            Foot::Right => -1.0,
            Foot::Left => 1.0,
        }
    }

    fn index(self) -> usize {
        match self {
            Foot::Right => 0,
            Foot::Left => 1,
        }
    }
}

/// Where a foot stands on the ground: its sole centre `(x, y)` \[m\] and yaw \[rad\] (the
/// rotation of the sole's `x` axis about the vertical, counter-clockwise from `+x`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct FootPose {
    /// Sole centre, world `x` \[m\].
    pub x: f64,
    /// Sole centre, world `y` \[m\].
    pub y: f64,
    /// Yaw \[rad\]; 0 when omitted in a file.
    #[cfg_attr(feature = "serde", serde(default))]
    pub yaw: f64,
}

impl FootPose {
    /// `other` seen in the frame of this pose: `(dx, dy, dyaw)` along this sole's own axes.
    pub fn relative(&self, other: &FootPose) -> (f64, f64, f64) {
        let (s, c) = self.yaw.sin_cos();
        let (dx, dy) = (other.x - self.x, other.y - self.y);
        (c * dx + s * dy, -s * dx + c * dy, other.yaw - self.yaw)
    }
}

/// One step of a plan: the foot that swings, where it lands, and its timing.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct Footstep {
    /// The swinging foot.
    pub foot: Foot,
    /// Landing sole centre `x` \[m\].
    pub x: f64,
    /// Landing sole centre `y` \[m\].
    pub y: f64,
    /// Landing yaw \[rad\]; 0 when omitted in a file.
    #[cfg_attr(feature = "serde", serde(default))]
    pub yaw: f64,
    /// Duration of the swing (single support) \[s\].
    pub single_support: f64,
    /// Duration of the double support after the landing \[s\].
    pub double_support: f64,
}

impl Footstep {
    /// The landing pose.
    pub fn pose(&self) -> FootPose {
        FootPose {
            x: self.x,
            y: self.y,
            yaw: self.yaw,
        }
    }
}

/// Support phase of a plan at some time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepPhase {
    /// Both feet on the ground, `done` steps completed.
    Double {
        /// Steps completed.
        done: usize,
    },
    /// Step `step` (1-based) swinging `foot`, at phase `s` in `[0, 1)` of its single support.
    Single {
        /// The step, 1-based.
        step: usize,
        /// The swinging foot.
        foot: Foot,
        /// Phase of the swing.
        s: f64,
    },
}

impl StepPhase {
    /// Number of steps completed in this phase.
    pub fn steps_done(&self) -> usize {
        match *self {
            StepPhase::Single { step, .. } => step - 1,
            StepPhase::Double { done } => done,
        }
    }
}

/// The bounds a plan is checked against before it runs ([`FootstepPlan::validate`]): what the
/// legs reach from the stance foot, in the stance sole's own frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FootstepLimits {
    /// Landing sole centre along the stance sole's `x` \[m\]: `[min, max]`.
    pub step_x: [f64; 2],
    /// Landing sole centre away from the stance sole, along its `y` towards the swing foot's
    /// side (`+y` for the left foot) \[m\]: `[min, max]`.
    pub step_y: [f64; 2],
    /// Largest `|yaw - stance yaw|` of a landing \[rad\].
    pub yaw: f64,
    /// Half-size `[x, y]` of a sole rectangle \[m\].
    pub sole_half: [f64; 2],
    /// Smallest gap between the two sole rectangles of a double support \[m\].
    pub clearance: f64,
    /// Single-support duration `[min, max]` \[s\].
    pub single_support: [f64; 2],
    /// Double-support duration `[min, max]` \[s\].
    pub double_support: [f64; 2],
    /// Time of the first lift-off `[min, max]` \[s\]; at least the first step's double support.
    pub start: [f64; 2],
    /// Largest number of steps.
    pub max_steps: usize,
    /// Largest `|x|` \[m\], `|y|` \[m\] and `|yaw|` \[rad\] of any foot.
    pub extent: f64,
}

impl Default for FootstepLimits {
    /// The bounds of the HRP-2-class model (soles 0.24 x 0.14 m, 0.30 m thigh and shank, hip
    /// yaw range about ±0.52 rad towards the other leg).
    fn default() -> Self {
        FootstepLimits {
            step_x: [-0.30, 0.40],
            step_y: [0.12, 0.40],
            yaw: 0.6,
            sole_half: [0.12, 0.07],
            clearance: 0.01,
            single_support: [0.1, 10.0],
            double_support: [0.01, 10.0],
            start: [0.0, 10.0],
            max_steps: 10_000,
            extent: 1.0e4,
        }
    }
}

/// Why a plan is refused: the step (0 for the initial stance and the plan's own keys), the key
/// and the reason with the value.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("step {index}: {key}: {reason}")]
pub struct FootstepError {
    /// The step, 1-based; 0 for the initial stance or the plan as a whole.
    pub index: usize,
    /// The key of the step (`x`, `y`, `yaw`, `single_support`, ...).
    pub key: &'static str,
    /// Why, with the value and the bound.
    pub reason: String,
}

/// A run of consecutive steps with the same durations.
#[derive(Debug, Clone, Copy, PartialEq)]
struct TimingRun {
    /// Index of the run's first step, 0-based.
    first: usize,
    /// Number of steps in it.
    count: usize,
    single: f64,
    double: f64,
    /// Lift-off of its first step.
    t0: f64,
}

impl TimingRun {
    fn period(&self) -> f64 {
        self.single + self.double
    }
}

/// The initial feet of a plan, as written in a file.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct InitialFeet {
    /// The right foot.
    pub right: FootPose,
    /// The left foot.
    pub left: FootPose,
}

/// A plan as written: the first lift-off, the initial feet and the steps
/// ([`FootstepPlan`] adds the derived timing).
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields))]
pub struct FootstepData {
    /// Time of the first lift-off \[s\].
    pub start: f64,
    /// Where the feet stand before the first step.
    pub initial: InitialFeet,
    /// The steps, in order.
    pub steps: Vec<Footstep>,
}

impl TryFrom<FootstepData> for FootstepPlan {
    type Error = FootstepError;

    fn try_from(d: FootstepData) -> Result<Self, Self::Error> {
        FootstepPlan::new(d.start, [d.initial.right, d.initial.left], d.steps)
    }
}

impl From<FootstepPlan> for FootstepData {
    fn from(p: FootstepPlan) -> Self {
        let [right, left] = p.initial;
        FootstepData {
            start: p.start,
            initial: InitialFeet { right, left },
            steps: p.steps,
        }
    }
}

/// A footstep plan with its timing; see the module doc.
#[derive(Debug, Clone, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(try_from = "FootstepData", into = "FootstepData")
)]
pub struct FootstepPlan {
    start: f64,
    initial: [FootPose; 2],
    steps: Vec<Footstep>,
    /// `stance[i]`: where the feet `[right, left]` stand after `i` steps.
    stance: Vec<[FootPose; 2]>,
    runs: Vec<TimingRun>,
}

impl FootstepPlan {
    /// The plan of `steps` from the feet `initial = [right, left]`, first lift-off at
    /// `start`. Needs at least one step; [`FootstepPlan::validate`] checks the bounds.
    pub fn new(
        start: f64,
        initial: [FootPose; 2],
        steps: Vec<Footstep>,
    ) -> Result<FootstepPlan, FootstepError> {
        if steps.is_empty() {
            return Err(FootstepError {
                index: 0,
                key: "steps",
                reason: "needs at least one step".into(),
            });
        }
        let mut plan = FootstepPlan {
            start,
            initial,
            steps: Vec::with_capacity(steps.len()),
            stance: Vec::with_capacity(steps.len() + 1),
            runs: Vec::new(),
        };
        plan.stance.push(initial);
        for step in steps {
            plan.push(step);
        }
        Ok(plan)
    }

    /// The straight walk of equal steps (the walk configuration's `[plan]`): feet side by side
    /// at `x = 0`, `y = ±width / 2`; `steps` swings, right foot first; swings `1..steps-1` put
    /// the swing foot `length` ahead of the stance foot (footprint `i` at `x = i length`), the
    /// last one brings the trailing foot beside the leading one.
    pub fn straight(
        steps: usize,
        length: f64,
        width: f64,
        single_support: f64,
        double_support: f64,
        start: f64,
    ) -> Result<FootstepPlan, FootstepError> {
        let side = |foot: Foot| foot.lateral_sign() * 0.5 * width;
        let initial = [Foot::Right, Foot::Left].map(|foot| FootPose {
            x: 0.0,
            y: side(foot),
            yaw: 0.0,
        });
        let list = (1..=steps)
            .map(|i| {
                let foot = if i % 2 == 1 { Foot::Right } else { Foot::Left };
                Footstep {
                    foot,
                    x: i.min(steps - 1) as f64 * length,
                    y: side(foot),
                    yaw: 0.0,
                    single_support,
                    double_support,
                }
            })
            .collect();
        FootstepPlan::new(start, initial, list)
    }

    /// Appends a step (its timing continues the last run when the durations are equal).
    /// Allocates only beyond the capacity reserved with [`FootstepPlan::reserve`].
    pub fn push(&mut self, step: Footstep) {
        let index = self.steps.len();
        let mut stance = *self.stance.last().unwrap_or(&self.initial);
        stance[step.foot.index()] = step.pose();
        self.stance.push(stance);
        self.steps.push(step);
        match self.runs.last_mut() {
            Some(run) if run.single == step.single_support && run.double == step.double_support => {
                run.count += 1
            }
            last => {
                let t0 = last.map_or(self.start, |r| r.t0 + r.count as f64 * r.period());
                self.runs.push(TimingRun {
                    first: index,
                    count: 1,
                    single: step.single_support,
                    double: step.double_support,
                    t0,
                });
            }
        }
    }

    /// Appends a step that lifts off at `lift_off` or, if the plan ends later, when it ends:
    /// after a pause, a walk that stopped starts again (online re-planning). Over the pause the
    /// feet stand: the reference ZMP of the step before it goes to the midpoint of its feet,
    /// as at the end of a plan, holds there and moves to the new stance foot over the new
    /// step's `double_support` before its lift-off, as at the start of a plan. A pause is
    /// not part of [`FootstepData`]. Allocates like [`FootstepPlan::push`].
    pub fn push_after(&mut self, step: Footstep, lift_off: f64) {
        let end = self.end_time();
        if lift_off <= end {
            self.push(step);
            return;
        }
        let index = self.steps.len();
        let mut stance = *self.stance.last().unwrap_or(&self.initial);
        stance[step.foot.index()] = step.pose();
        self.stance.push(stance);
        self.steps.push(step);
        self.runs.push(TimingRun {
            first: index,
            count: 1,
            single: step.single_support,
            double: step.double_support,
            t0: lift_off,
        });
    }

    /// Whether the plan pauses after step `done` (1-based; see [`FootstepPlan::push_after`]):
    /// the next step lifts off later than the end of this step's double support.
    fn paused_after(&self, done: usize) -> bool {
        if done == 0 || done >= self.steps.len() {
            return false;
        }
        let run = self.run_of(done);
        let end = self.lift_off(done) + run.period();
        let next = self.run_of(done + 1);
        next.first == done && next.t0 > end
    }

    /// Removes every step after the first `keep` (none if there are fewer).
    pub fn truncate(&mut self, keep: usize) {
        let keep = keep.max(1);
        if keep >= self.steps.len() {
            return;
        }
        self.steps.truncate(keep);
        self.stance.truncate(keep + 1);
        while let Some(run) = self.runs.last_mut() {
            if run.first >= keep {
                self.runs.pop();
            } else {
                run.count = run.count.min(keep - run.first);
                break;
            }
        }
    }

    /// Replaces every step by `first` (from the initial feet). Allocation-free.
    pub fn restart(&mut self, first: Footstep) {
        self.steps.clear();
        self.stance.truncate(1);
        self.runs.clear();
        self.push(first);
    }

    /// Reserves room for `additional` more steps, so that [`FootstepPlan::push`] does not
    /// allocate (the timing runs get the same room).
    pub fn reserve(&mut self, additional: usize) {
        self.steps.reserve(additional);
        self.stance.reserve(additional);
        self.runs.reserve(additional);
    }

    /// Time of the first lift-off \[s\].
    pub fn start(&self) -> f64 {
        self.start
    }

    /// The initial feet `[right, left]`.
    pub fn initial(&self) -> [FootPose; 2] {
        self.initial
    }

    /// The steps.
    pub fn steps(&self) -> &[Footstep] {
        &self.steps
    }

    /// Number of steps.
    pub fn len(&self) -> usize {
        self.steps.len()
    }

    /// Whether the plan has no step (never true for a plan built by [`FootstepPlan::new`]).
    pub fn is_empty(&self) -> bool {
        self.steps.is_empty()
    }

    /// The foot that swings in step `i` (1-based; the last step's foot beyond the plan).
    pub fn swing_foot(&self, i: usize) -> Foot {
        self.steps[i.clamp(1, self.steps.len()) - 1].foot
    }

    /// Where `foot` stands after `done` steps (after the last step beyond the plan).
    pub fn foothold(&self, foot: Foot, done: usize) -> FootPose {
        self.stance[done.min(self.steps.len())][foot.index()]
    }

    /// The run holding step `i` (1-based, at most the number of steps).
    fn run_of(&self, i: usize) -> &TimingRun {
        let k = self.runs.partition_point(|r| r.first < i).saturating_sub(1);
        &self.runs[k]
    }

    /// Lift-off time of step `i` (1-based); for `i` past the last step, the end of the plan.
    pub fn lift_off(&self, i: usize) -> f64 {
        let n = self.steps.len();
        if i > n {
            return self.end_time();
        }
        let run = self.run_of(i.max(1));
        run.t0 + (i.max(1) - 1 - run.first) as f64 * run.period()
    }

    /// Time at which the last double support ends and the robot stands still.
    pub fn end_time(&self) -> f64 {
        let run = self.runs[self.runs.len() - 1];
        run.t0 + run.count as f64 * run.period()
    }

    /// Support phase at time `tau`.
    pub fn phase(&self, tau: f64) -> StepPhase {
        if tau < self.start {
            return StepPhase::Double { done: 0 };
        }
        // The run whose span holds tau: the last one starting at or before it.
        let r = self.runs.partition_point(|r| r.t0 <= tau).max(1) - 1;
        let run = &self.runs[r];
        let since = tau - run.t0;
        let k = (since / run.period()).floor();
        if k >= run.count as f64 {
            // Past this run: only the last run ends in the final double support.
            return StepPhase::Double {
                done: run.first + run.count,
            };
        }
        let step = run.first + k as usize + 1;
        let within = since - k * run.period();
        if within < run.single {
            StepPhase::Single {
                step,
                foot: self.steps[step - 1].foot,
                s: within / run.single,
            }
        } else {
            StepPhase::Double { done: step }
        }
    }

    /// Sole centre of the stance foot of step `i` (1-based).
    fn stance_of(&self, i: usize) -> (f64, f64) {
        let h = self.foothold(self.swing_foot(i).other(), i - 1);
        (h.x, h.y)
    }

    /// Midpoint of the feet after `done` steps.
    fn mid(&self, done: usize) -> (f64, f64) {
        let [a, b] = self.stance[done.min(self.steps.len())];
        ((a.x + b.x) / 2.0, (a.y + b.y) / 2.0)
    }

    /// Reference ZMP `(x, y)` at time `tau` (see the module doc). Allocation-free.
    pub fn reference_zmp(&self, tau: f64) -> (f64, f64) {
        let n = self.steps.len();
        let lerp =
            |a: (f64, f64), b: (f64, f64), s: f64| (a.0 + (b.0 - a.0) * s, a.1 + (b.1 - a.1) * s);
        let first_double = self.steps[0].double_support;
        if tau < self.start - first_double {
            return self.mid(0);
        }
        if tau < self.start {
            let s = (tau - (self.start - first_double)) / first_double;
            return lerp(self.mid(0), self.stance_of(1), s);
        }
        match self.phase(tau) {
            StepPhase::Single { step, .. } => self.stance_of(step),
            StepPhase::Double { done } if done >= n && tau >= self.end_time() => self.mid(n),
            StepPhase::Double { done } => {
                let run = self.run_of(done);
                let ds_start = self.lift_off(done) + run.single;
                let paused = self.paused_after(done);
                if paused && tau >= ds_start + run.double {
                    // Standing in a pause: at the midpoint, then to the next stance foot.
                    let next = self.lift_off(done + 1);
                    let ramp = self.steps[done].double_support;
                    let s = ((tau - (next - ramp)) / ramp).clamp(0.0, 1.0);
                    return lerp(self.mid(done), self.stance_of(done + 1), s);
                }
                let s = ((tau - ds_start) / run.double).clamp(0.0, 1.0);
                let to = if done >= n || paused {
                    self.mid(done)
                } else {
                    self.stance_of(done + 1)
                };
                lerp(self.stance_of(done), to, s)
            }
        }
    }

    /// Checks the plan against `limits`: finite numbers, the number of steps, the start, the
    /// initial feet not colliding, and for every step its durations, its landing pose in the
    /// frame of its stance foot (reach and yaw) and the two soles of the following double
    /// support not colliding (rectangles `sole_half` apart by at least `clearance`).
    pub fn validate(&self, limits: &FootstepLimits) -> Result<(), FootstepError> {
        let err = |index, key, reason: String| FootstepError { index, key, reason };
        let n = self.steps.len();
        if n > limits.max_steps {
            return Err(err(
                0,
                "steps",
                format!("at most {} steps, got {n}", limits.max_steps),
            ));
        }
        let [s0, s1] = limits.start;
        let first_double = self.steps[0].double_support;
        if !(self.start.is_finite() && self.start >= s0.max(first_double) && self.start <= s1) {
            return Err(err(
                0,
                "start",
                format!(
                    "must be in [max({s0}, first double_support {first_double}), {s1}] s, got {}",
                    self.start
                ),
            ));
        }
        let pose_finite = |index, pose: &FootPose| {
            for (key, v) in [("x", pose.x), ("y", pose.y), ("yaw", pose.yaw)] {
                if !(v.is_finite() && v.abs() <= limits.extent) {
                    return Err(err(
                        index,
                        key,
                        format!("must be finite, |{key}| <= {}, got {v}", limits.extent),
                    ));
                }
            }
            Ok(())
        };
        for pose in &self.initial {
            pose_finite(0, pose)?;
        }
        let [right, left] = self.initial;
        if let Some(gap) = collision(&right, &left, limits) {
            return Err(err(0, "initial", gap));
        }
        for (i, step) in self.steps.iter().enumerate() {
            let index = i + 1;
            pose_finite(index, &step.pose())?;
            for (key, v, [lo, hi]) in [
                ("single_support", step.single_support, limits.single_support),
                ("double_support", step.double_support, limits.double_support),
            ] {
                if !(v.is_finite() && v >= lo && v <= hi) {
                    return Err(err(
                        index,
                        key,
                        format!("must be in [{lo}, {hi}] s, got {v}"),
                    ));
                }
            }
            let stance = self.foothold(step.foot.other(), i);
            let (dx, dy, dyaw) = stance.relative(&step.pose());
            let out = dy * step.foot.lateral_sign();
            let [x0, x1] = limits.step_x;
            let [y0, y1] = limits.step_y;
            if !(dx >= x0 && dx <= x1) {
                return Err(err(
                    index,
                    "x",
                    format!("{dx:.3} m along the stance sole, must be in [{x0}, {x1}]"),
                ));
            }
            if !(out >= y0 && out <= y1) {
                return Err(err(
                    index,
                    "y",
                    format!("{out:.3} m out from the stance sole, must be in [{y0}, {y1}]"),
                ));
            }
            if !(dyaw.is_finite() && dyaw.abs() <= limits.yaw) {
                return Err(err(
                    index,
                    "yaw",
                    format!(
                        "{dyaw:.3} rad from the stance sole's yaw, |yaw change| must be <= {}",
                        limits.yaw
                    ),
                ));
            }
            if let Some(gap) = collision(&stance, &step.pose(), limits) {
                return Err(err(index, "y", gap));
            }
        }
        Ok(())
    }
}

/// Whether `step` lands within `limits` of the `stance` foot: reach along and across the
/// stance sole, yaw change, and the two soles apart (what [`FootstepPlan::validate`] checks
/// for each step, without its messages). Allocation-free.
pub fn reachable(stance: &FootPose, step: &Footstep, limits: &FootstepLimits) -> bool {
    let (dx, dy, dyaw) = stance.relative(&step.pose());
    let out = dy * step.foot.lateral_sign();
    let [x0, x1] = limits.step_x;
    let [y0, y1] = limits.step_y;
    dx >= x0
        && dx <= x1
        && out >= y0
        && out <= y1
        && dyaw.abs() <= limits.yaw
        && apart(stance, &step.pose(), limits)
}

/// Whether the sole rectangles at `a` and `b` are at least the clearance apart
/// (separating-axis test of the two rectangles). Allocation-free.
fn apart(a: &FootPose, b: &FootPose, limits: &FootstepLimits) -> bool {
    let [hx, hy] = limits.sole_half;
    let c = limits.clearance;
    let axes = |p: &FootPose| {
        let (s, co) = p.yaw.sin_cos();
        [[co, s], [-s, co]]
    };
    let d = [b.x - a.x, b.y - a.y];
    let (ua, ub) = (axes(a), axes(b));
    let dot = |u: [f64; 2], v: [f64; 2]| u[0] * v[0] + u[1] * v[1];
    // Half-extent of a rectangle with axes `u` and half-sizes along an axis `n`.
    let extent = |u: [[f64; 2]; 2], n: [f64; 2]| hx * dot(u[0], n).abs() + hy * dot(u[1], n).abs();
    [ua[0], ua[1], ub[0], ub[1]]
        .into_iter()
        .any(|n| dot(d, n).abs() - extent(ua, n) - extent(ub, n) >= c)
}

/// `Some(reason)` if the sole rectangles at `a` and `b` are closer than the clearance.
fn collision(a: &FootPose, b: &FootPose, limits: &FootstepLimits) -> Option<String> {
    if apart(a, b, limits) {
        return None;
    }
    let c = limits.clearance;
    Some(format!(
        "the soles at ({:.3}, {:.3}) and ({:.3}, {:.3}) are less than {c} m apart",
        a.x, a.y, b.x, b.y
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight() -> FootstepPlan {
        FootstepPlan::straight(10, 0.3, 0.16, 0.7, 0.1, 1.0).unwrap()
    }

    #[test]
    fn the_straight_plan_advances_one_step_length_per_swing_and_closes() {
        let g = straight();
        assert_eq!(g.foothold(Foot::Right, 1).x, 0.3);
        assert_eq!(g.foothold(Foot::Left, 1).x, 0.0);
        assert!((g.foothold(Foot::Left, 2).x - 0.6).abs() < 1e-12);
        let (r, l) = (g.foothold(Foot::Right, 10), g.foothold(Foot::Left, 10));
        assert!((r.x - 2.7).abs() < 1e-12 && (l.x - 2.7).abs() < 1e-12);
        assert_eq!((r.y, l.y), (-0.08, 0.08));
        assert_eq!(g.end_time(), 9.0);
        assert!((g.lift_off(3) - 2.6).abs() < 1e-12);
        assert!(g.validate(&FootstepLimits::default()).is_ok());
    }

    #[test]
    fn phases_and_reference_follow_the_timing_of_each_step() {
        let mut steps = straight().steps().to_vec();
        steps.truncate(4);
        steps[1].single_support = 1.0; // step 2: a slower swing
        steps[1].double_support = 2.0; // then a long stop
        let g = FootstepPlan::new(1.0, straight().initial(), steps).unwrap();
        let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
        assert!(close(g.lift_off(2), 1.8));
        assert!(close(g.lift_off(3), 4.8));
        assert!(close(g.end_time(), 6.4));
        assert!(matches!(
            g.phase(2.5),
            StepPhase::Single {
                step: 2,
                foot: Foot::Left,
                ..
            }
        ));
        assert_eq!(g.phase(3.5), StepPhase::Double { done: 2 });
        assert!(matches!(g.phase(5.0), StepPhase::Single { step: 3, .. }));
        assert_eq!(g.phase(7.0), StepPhase::Double { done: 4 });
        // Halfway through the long double support, halfway between the stance feet.
        let (x, y) = g.reference_zmp(2.8 + 1.0);
        assert!((x - 0.45).abs() < 1e-12 && y.abs() < 1e-12);
    }

    #[test]
    fn truncate_and_push_rebuild_the_same_plan() {
        let full = straight();
        let mut g = full.clone();
        g.truncate(4);
        assert_eq!(g.len(), 4);
        for s in &full.steps()[4..] {
            g.push(*s);
        }
        assert_eq!(g, full);
    }

    #[test]
    fn validation_names_the_step_and_the_key() {
        let limits = FootstepLimits::default();
        let mut steps = straight().steps().to_vec();
        steps[2].yaw = 0.7;
        let e = FootstepPlan::new(1.0, straight().initial(), steps.clone())
            .unwrap()
            .validate(&limits)
            .unwrap_err();
        assert_eq!((e.index, e.key), (3, "yaw"));
        steps[2].yaw = 0.0;
        steps[2].y = -0.02; // the right foot onto the left one's line: too narrow
        let e = FootstepPlan::new(1.0, straight().initial(), steps.clone())
            .unwrap()
            .validate(&limits)
            .unwrap_err();
        assert_eq!((e.index, e.key), (3, "y"));
        steps[2].y = -0.08;
        steps[2].x = 0.6 + 0.5; // 0.5 m ahead of the left foot at 0.6
        let e = FootstepPlan::new(1.0, straight().initial(), steps.clone())
            .unwrap()
            .validate(&limits)
            .unwrap_err();
        assert_eq!((e.index, e.key), (3, "x"));
        steps[2].x = 0.9;
        steps[2].single_support = 0.05;
        let e = FootstepPlan::new(1.0, straight().initial(), steps)
            .unwrap()
            .validate(&limits)
            .unwrap_err();
        assert_eq!((e.index, e.key), (3, "single_support"));
        assert_eq!(
            e.to_string(),
            "step 3: single_support: must be in [0.1, 10] s, got 0.05"
        );
    }

    #[test]
    fn yawed_soles_that_overlap_collide() {
        let limits = FootstepLimits::default();
        let a = FootPose::default();
        // Side by side 0.16 apart: 2 cm gap.
        assert!(collision(
            &a,
            &FootPose {
                x: 0.0,
                y: 0.16,
                yaw: 0.0
            },
            &limits
        )
        .is_none());
        // Toes turned in by 0.6 rad at the same spacing: the front corners overlap.
        assert!(collision(
            &a,
            &FootPose {
                x: 0.0,
                y: 0.16,
                yaw: -0.6
            },
            &limits
        )
        .is_some());
        // 0.3 m ahead, any yaw: apart.
        assert!(collision(
            &a,
            &FootPose {
                x: 0.3,
                y: 0.16,
                yaw: 0.6
            },
            &limits
        )
        .is_none());
    }

    #[test]
    fn a_pause_stands_at_the_midpoint_and_starts_again_like_a_plan() {
        // Two steps and the closing one end at 1 + 3 x 0.8 = 3.4 s; the next lifts off at 5 s.
        let mut plan = FootstepPlan::straight(3, 0.3, 0.16, 0.7, 0.1, 1.0).unwrap();
        let end = plan.end_time();
        let next = Footstep {
            foot: Foot::Right,
            x: 0.9,
            y: -0.08,
            yaw: 0.0,
            single_support: 0.7,
            double_support: 0.1,
        };
        plan.push_after(next, 5.0);
        assert!((plan.lift_off(4) - 5.0).abs() < 1e-12);
        assert_eq!(plan.phase(4.0), StepPhase::Double { done: 3 });
        // At the midpoint of the feet from the end to 4.9 s, then to the left foot at 5 s.
        for tau in [end, 4.0, 4.9] {
            let p = plan.reference_zmp(tau);
            assert!(
                (p.0 - 0.6).abs() < 1e-12 && p.1.abs() < 1e-12,
                "{tau}: {p:?}"
            );
        }
        let p = plan.reference_zmp(4.95);
        assert!((p.1 - 0.04).abs() < 1e-9, "{p:?}");
        assert_eq!(plan.reference_zmp(5.3), (0.6, 0.08));
        // Continuous (8 mm per 5 ms at most) across the pause.
        let mut prev = plan.reference_zmp(0.0);
        for k in 1..1400 {
            let now = plan.reference_zmp(k as f64 * 0.005);
            assert!((now.0 - prev.0).abs() <= 0.0151 && (now.1 - prev.1).abs() <= 0.0081);
            prev = now;
        }
        // A lift-off before the end is no pause.
        let mut plain = FootstepPlan::straight(3, 0.3, 0.16, 0.7, 0.1, 1.0).unwrap();
        plain.push_after(next, 1.0);
        assert!((plain.lift_off(4) - end).abs() < 1e-12);
    }
}
