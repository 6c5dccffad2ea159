//! Velocity commands while walking (docs/footsteps.md#velocity-commands): a stream of
//! `(vx, vy, yaw_rate)` turned into the footsteps beyond the committed ones, and the reference
//! ZMP re-planned online from there (the preview of eq. 25 only needs it one horizon ahead).
//!
//! - **Committed**: the swing in progress and the next one (in double support: the next one).
//!   They never move; every other step is re-planned whenever the commitment grows (at each
//!   lift-off), the command changes or the stream times out. A new command is therefore in
//!   the first uncommitted footstep.
//! - **Footsteps from a command**: the body frame of the last planned step (its sole, moved
//!   half the step width inwards) advances by `vx T` forward each step (`T` the step period
//!   of `[plan]`), by `2 vy T` sideways and by `2 yaw_rate T` in yaw on the steps of the foot
//!   on that side (the leading foot opens, the other one closes beside it), and the swing foot
//!   lands half the step width out from it. A step that the legs do not reach or whose sole
//!   would touch the stance sole ([`zmp_core::reachable`]) is widened by 1 cm at a time (up to
//!   5 cm), then taken without its turn and side-step.
//! - **Look-ahead**: steps are planned until the plan ends at least one preview horizon plus
//!   a step beyond the current virtual time (with the online multibody correction, beyond its
//!   shadow's preview: [`crate::control::online_correction`]); the reference after the plan's end holds the
//!   midpoint of its final feet. At most `[plan].steps` steps: the last one closes.
//! - **Timeout**: when no command has arrived for the source's timeout, the first uncommitted
//!   step brings the swing foot beside the stance foot and the plan ends there: the robot
//!   stops in place within two steps.
//! - **Restart**: a command after a timeout plans steps again. If the plan has ended (or
//!   ends) before `[plan].start` from now, the first new step lifts off `[plan].start` after
//!   the command, as a walk starts: the reference ZMP holds the midpoint of the feet and moves
//!   to the new stance foot in the double support before it
//!   ([`FootstepPlan::push_after`]); otherwise the new steps follow the committed ones.
//!
//! Sources ([`CommandSource`], polled once per control cycle): a file of timed commands
//! ([`CommandScript`], `sim --commands FILE`) or any other, such as a live one.

use zmp_core::{reachable, Foot, FootPose, Footstep, FootstepLimits, FootstepPlan};

use crate::config::commands::{CommandScript, VelocityCommand};

/// Where the commands of a walk come from, polled once per control cycle with the time since
/// the controller started: `Some` when a command arrived (or is in force) this cycle.
pub trait CommandSource {
    fn poll(&mut self, t: f64) -> Option<VelocityCommand>;

    /// Whether the walk, stopped by the timeout, waits standing for more commands at time `t`
    /// (else it ends `[fall].stand_after` after its plan, unless a command restarts it
    /// before). Default: it does not wait.
    fn waits(&self, _t: f64) -> bool {
        false
    }
}

/// The commands of a [`CommandScript`] as a source.
pub struct ScriptSource<'a> {
    script: &'a CommandScript,
    next: usize,
}

impl<'a> ScriptSource<'a> {
    pub fn new(script: &'a CommandScript) -> ScriptSource<'a> {
        ScriptSource { script, next: 0 }
    }
}

impl CommandSource for ScriptSource<'_> {
    fn poll(&mut self, t: f64) -> Option<VelocityCommand> {
        let c = &self.script.commands;
        while self.next < c.len() && c[self.next].t <= t {
            self.next += 1;
        }
        let current = self.next.checked_sub(1).map(|i| &c[i]);
        current
            .filter(|c| t < self.script.end && !c.silent)
            .map(|c| c.command())
    }

    /// A script's walk waits for its commands until the script's `end`.
    fn waits(&self, t: f64) -> bool {
        t < self.script.end
    }
}

/// The state of the online planner.
#[derive(Debug, Clone)]
pub struct Steering {
    timeout: f64,
    /// Time of the last command heard, and the command.
    heard: Option<(f64, VelocityCommand)>,
    /// The command and timeout state the uncommitted steps were planned for.
    planned: Option<(VelocityCommand, bool)>,
    /// Steps committed at the last re-plan (`None` before the first).
    committed: Option<usize>,
    /// Commands clamped to the limits so far.
    clamped: usize,
    width: f64,
    period: f64,
    single: f64,
    double: f64,
    max_steps: usize,
    /// How long before its first lift-off a restarted walk is planned \[s\] (`[plan].start`).
    lead: f64,
    limits: FootstepLimits,
    /// The uncommitted steps before the last re-plan (room for `max_steps` reserved).
    previous: Vec<Footstep>,
    /// The latest end of a plan the reference has room for \[s\] (virtual time).
    reference_end: f64,
}

/// What a re-plan did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Replanned {
    /// Steps kept.
    pub keep: usize,
    /// The first step (1-based) that differs from the plan before, or was added or removed;
    /// `None` if the plan is the same.
    pub first_changed: Option<usize>,
}

impl Steering {
    /// A planner for the step timing and width of `[plan]` (at most `max_steps` steps), a
    /// source with this timeout \[s\] and a reference with room for plans that end by
    /// `reference_end` \[s\] (a restart that would end later is not made).
    pub fn new(
        plan: &crate::config::PlanConfig,
        max_steps: usize,
        timeout: f64,
        reference_end: f64,
    ) -> Steering {
        Steering {
            timeout,
            heard: None,
            planned: None,
            committed: None,
            clamped: 0,
            width: plan.step_width,
            period: plan.single_support + plan.double_support,
            single: plan.single_support,
            double: plan.double_support,
            max_steps,
            lead: plan.start,
            limits: FootstepLimits::default(),
            previous: Vec::with_capacity(max_steps + 2),
            reference_end,
        }
    }

    /// The step period \[s\].
    pub fn period(&self) -> f64 {
        self.period
    }

    /// Commands clamped to the limits so far.
    pub fn clamped(&self) -> usize {
        self.clamped
    }

    /// Whether the walk stopped on a timeout and a command may start it again at virtual time
    /// `now`, with the plan `plan`: it has steps left and the reference room for them.
    pub fn may_restart(&self, plan: &FootstepPlan, now: f64) -> bool {
        let left = self.max_steps.saturating_sub(plan.len());
        let end = now.max(plan.end_time()) + self.lead + left as f64 * self.period;
        matches!(self.planned, Some((_, true))) && left > 0 && end <= self.reference_end
    }

    /// Notes what the source gave at time `t`.
    pub fn hear(&mut self, t: f64, command: Option<VelocityCommand>) {
        if let Some(c) = command {
            let (c, changed) = c.clamped();
            self.clamped += usize::from(changed);
            self.heard = Some((t, c));
        }
    }

    /// The steps to keep and whether to re-plan, at time `t` with `committed` steps committed.
    /// `None`: nothing to do.
    pub fn due(&self, t: f64, committed: usize) -> Option<(VelocityCommand, bool)> {
        let (command, timed_out) = match self.heard {
            Some((at, c)) => (c, t - at > self.timeout),
            None => (VelocityCommand::default(), true),
        };
        let want = (command, timed_out);
        if matches!(self.planned, Some((_, true))) {
            // (A restart the reference has no room for is refused by `replan`.)
            // Stopped: only a command (no timeout) starts the walk again.
            return (!timed_out).then_some(want);
        }
        let fresh = self.committed.is_none_or(|c| committed > c);
        (fresh || self.planned != Some(want)).then_some(want)
    }

    /// Re-plans `plan` beyond its first `committed` steps (all of them on the first call,
    /// whatever `committed`) for `command`, or stops it (`timed_out`), so that it reaches past
    /// `until`; `now` is the virtual time (a restart lifts off `[plan].start` after it).
    /// Allocation-free within the capacity reserved for `max_steps`. Returns the number of
    /// steps kept and the first that changed.
    pub fn replan(
        &mut self,
        plan: &mut FootstepPlan,
        committed: usize,
        want: (VelocityCommand, bool),
        now: f64,
        until: f64,
    ) -> Replanned {
        let from = if self.committed.is_none() {
            0
        } else {
            committed.min(plan.len())
        };
        self.previous.clear();
        let room = self.previous.capacity();
        let old = &plan.steps()[from..];
        self.previous.extend_from_slice(&old[..old.len().min(room)]);
        let keep = self.replan_steps(plan, committed, want, now, until);
        let new = &plan.steps()[from..];
        let same = new.iter().zip(&self.previous).position(|(a, b)| a != b);
        let first_changed = match same {
            Some(i) => Some(from + i + 1),
            None if new.len() != self.previous.len() => {
                Some(from + new.len().min(self.previous.len()) + 1)
            }
            None => None,
        };
        Replanned {
            keep,
            first_changed,
        }
    }

    /// [`Steering::replan`]'s work; returns the number of steps kept.
    fn replan_steps(
        &mut self,
        plan: &mut FootstepPlan,
        committed: usize,
        (command, timed_out): (VelocityCommand, bool),
        now: f64,
        until: f64,
    ) -> usize {
        let keep = if self.committed.is_none() {
            0
        } else {
            committed.min(plan.len())
        };
        let restart = matches!(self.planned, Some((_, true))) && !timed_out;
        if restart && !self.may_restart(plan, now) {
            // Stays stopped.
            return committed.min(plan.len());
        }
        self.committed = Some(committed);
        self.planned = Some((command, timed_out));
        if keep == 0 {
            // Only the initial feet: rebuild from them (a plan holds at least one step).
            let first = self.step(plan.initial()[1], Foot::Left, command);
            plan.restart(first);
        } else {
            plan.truncate(keep);
        }
        if plan.len() >= self.max_steps {
            return keep;
        }
        if !timed_out {
            if restart && plan.len() + 1 < self.max_steps {
                let (pose, foot) = last(plan);
                plan.push_after(self.step(pose, foot, command), now + self.lead);
            }
            while plan.end_time() <= until && plan.len() + 1 < self.max_steps {
                let (pose, foot) = last(plan);
                plan.push(self.step(pose, foot, command));
            }
            if plan.end_time() > until {
                return keep;
            }
        }
        // Stopped, or the last step allowed: the other foot closes beside the last one.
        let (pose, foot) = last(plan);
        plan.push(self.closing(pose, foot));
        keep
    }

    /// The step after the foot `foot` landed at `pose`: the other foot, for `command`.
    fn step(&self, pose: FootPose, foot: Foot, command: VelocityCommand) -> Footstep {
        let swing = foot.other();
        let side = swing.lateral_sign();
        let t = self.period;
        let lateral = if side * command.vy > 0.0 {
            2.0 * command.vy * t
        } else {
            0.0
        };
        let turn = if side * command.yaw_rate > 0.0 {
            2.0 * command.yaw_rate * t
        } else {
            0.0
        };
        let body = offset(pose, -foot.lateral_sign() * 0.5 * self.width);
        for (lateral, turn) in [(lateral, turn), (0.0, 0.0)] {
            let heading = body.yaw + 0.5 * turn;
            let (s, c) = heading.sin_cos();
            let (dx, dy) = (command.vx * t, lateral);
            let moved = FootPose {
                x: body.x + c * dx - s * dy,
                y: body.y + s * dx + c * dy,
                yaw: body.yaw + turn,
            };
            for widen in 0..=5 {
                let out = offset(moved, side * (0.5 * self.width + 0.01 * widen as f64));
                let candidate = self.footstep(swing, out);
                if reachable(&pose, &candidate, &self.limits) {
                    return candidate;
                }
            }
        }
        self.closing(pose, foot)
    }

    /// The step that brings the other foot beside the foot `foot` standing at `pose`.
    fn closing(&self, pose: FootPose, foot: Foot) -> Footstep {
        let swing = foot.other();
        let out = offset(pose, swing.lateral_sign() * self.width);
        self.footstep(swing, out)
    }

    fn footstep(&self, foot: Foot, p: FootPose) -> Footstep {
        Footstep {
            foot,
            x: p.x,
            y: p.y,
            yaw: p.yaw,
            single_support: self.single,
            double_support: self.double,
        }
    }
}

/// The pose and foot of the last step of `plan`.
fn last(plan: &FootstepPlan) -> (FootPose, Foot) {
    let s = plan.steps()[plan.len() - 1];
    (s.pose(), s.foot)
}

/// `pose` moved by `d` along its own `y` axis.
fn offset(pose: FootPose, d: f64) -> FootPose {
    let (s, c) = pose.yaw.sin_cos();
    FootPose {
        x: pose.x - s * d,
        y: pose.y + c * d,
        yaw: pose.yaw,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::PlanConfig;

    fn planner() -> (Steering, FootstepPlan) {
        let p = PlanConfig::default();
        let mut plan = FootstepPlan::straight(20, 0.3, 0.16, 0.7, 0.1, 1.0).unwrap();
        plan.reserve(200);
        (Steering::new(&p, 200, 0.5, 1e4), plan)
    }

    fn walk(vx: f64) -> VelocityCommand {
        VelocityCommand {
            vx,
            ..Default::default()
        }
    }

    #[test]
    fn a_command_moves_the_uncommitted_steps_only() {
        let (mut s, mut plan) = planner();
        s.hear(0.0, Some(walk(0.25)));
        let want = s.due(0.0, 0).unwrap();
        s.replan(&mut plan, 0, want, 0.0, 5.0);
        assert!(plan.end_time() > 5.0);
        let (first, second) = (plan.steps()[0], plan.steps()[1]);
        assert_eq!(first.foot, Foot::Right);
        // Step 2 is 0.2 m (vx T) ahead of step 1.
        assert!(
            (second.x - first.x - 0.2).abs() < 1e-12,
            "{first:?} {second:?}"
        );
        let kept: Vec<Footstep> = plan.steps()[..3].to_vec();
        // Step 2 swinging: steps 1..3 are committed; a stop command moves step 4 on.
        s.hear(2.0, Some(walk(0.0)));
        let want = s.due(2.0, 3).unwrap();
        assert_eq!(s.replan(&mut plan, 3, want, 2.0, 7.0).keep, 3);
        assert_eq!(&plan.steps()[..3], &kept[..]);
        assert!((plan.steps()[3].x - kept[2].x).abs() < 1e-12);
        // Nothing new: nothing to do.
        assert!(s.due(2.1, 3).is_none());
    }

    #[test]
    fn a_timeout_closes_the_feet_after_the_committed_steps() {
        let (mut s, mut plan) = planner();
        s.hear(0.0, Some(walk(0.3)));
        let want = s.due(0.0, 0).unwrap();
        s.replan(&mut plan, 0, want, 0.0, 5.0);
        let want = s.due(2.0, 3).unwrap();
        assert!(want.1, "timed out");
        s.replan(&mut plan, 3, want, 2.0, 7.0);
        assert_eq!(plan.len(), 4);
        let [r, l] = [Foot::Right, Foot::Left].map(|f| plan.foothold(f, 4));
        assert!((r.x - l.x).abs() < 1e-12 && ((l.y - r.y) - 0.16).abs() < 1e-12);
        assert!(s.due(3.0, 4).is_none(), "stays stopped");
        assert!(s.may_restart(&plan, 3.0));
        // A command at 6 s, the plan ended at 4.2 s: the walk starts again 1 s later.
        s.hear(6.0, Some(walk(0.2)));
        let want = s.due(6.0, 5).unwrap();
        assert!(!want.1);
        let r = s.replan(&mut plan, 5, want, 6.0, 9.0);
        assert_eq!((r.keep, r.first_changed), (4, Some(5)));
        assert!(
            (plan.lift_off(5) - 7.0).abs() < 1e-12,
            "{}",
            plan.lift_off(5)
        );
        assert!(plan.end_time() > 9.0);
        assert!(s.due(6.1, 5).is_none());
    }

    #[test]
    fn the_plan_never_exceeds_its_steps_and_closes_at_the_last() {
        let p = PlanConfig::default();
        let mut s = Steering::new(&p, 8, 0.5, 1e4);
        let mut plan = FootstepPlan::straight(8, 0.3, 0.16, 0.7, 0.1, 1.0).unwrap();
        s.hear(0.0, Some(walk(0.3)));
        for committed in 1..=9 {
            let t = committed as f64 * 0.8;
            s.hear(t, Some(walk(0.3)));
            if let Some(want) = s.due(t, committed) {
                s.replan(&mut plan, committed, want, t, t + 2.4);
            }
            assert!(plan.len() <= 8, "{committed}: {}", plan.len());
        }
        assert_eq!(plan.len(), 8);
        let [r, l] = [Foot::Right, Foot::Left].map(|f| plan.foothold(f, 8));
        assert!((r.x - l.x).abs() < 1e-12, "closed: {r:?} {l:?}");
    }

    #[test]
    fn turning_and_side_steps_stay_within_reach() {
        let (mut s, mut plan) = planner();
        let c = VelocityCommand {
            vx: 0.375,
            vy: 0.1,
            yaw_rate: 0.35,
        };
        s.hear(0.0, Some(c));
        let want = s.due(0.0, 0).unwrap();
        s.replan(&mut plan, 0, want, 0.0, 60.0);
        assert!(plan.len() > 60);
        assert!(plan.validate(&FootstepLimits::default()).is_ok());
        let turned = plan.foothold(Foot::Left, plan.len()).yaw;
        assert!(turned > 10.0, "{turned}");
    }
}
