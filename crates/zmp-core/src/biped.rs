//! The two-axis pattern generator of a walk: sagittal (x) and lateral (y) generators with the
//! auxiliary ZMP through inverse systems, sharing one virtual time `tau`.
//!
//! Each control cycle, for both axes: `uref = gp(tau)` (eq. 25), `uaux` from the inverse
//! system driven by `paux` (eq. 22, plain, or eq. 23, stabilised: [`InverseKind`]), and the
//! generator is stepped with `u = uref + uaux` (eq. 10).
//!
//! Reset and tau adjust (eq. 24, 28), configured by a [`ResetPolicy`]:
//! - what starts a reset ([`ResetTrigger`]): `|uaux|` passing a threshold (the paper's
//!   Section VI), its state part, the divergent component of the inverse system's state, or a
//!   period;
//! - whether `tau` is shifted (eq. 28) or not (`time_shift = false`: the reset alone, the
//!   paper's Fig. 18 walk "without using eq. (28)", where `u` jumps as in Fig. 10);
//! - what happens when eq. (28) has no root in the window ([`NoRoot`]);
//! - how one `tau` serves two axes ([`Coupling`]): the axis that triggered is reset and picks
//!   `tau*` while the other takes the change of its preview input into its inverse system's
//!   output, or both are reset at the `tau*` that fits both axes' eq. (28) best.
//!
//! Two closed-loop details, both documented choices:
//! - The feedback keeps producing `paux` after a reset, so the reset removes only the state
//!   part of `uaux`; eq. (28) is solved for `gp(tau*) = u[k] - d1 paux[k]`, which keeps `u`
//!   continuous when `paux` goes on (and is eq. 28 itself when `paux` stops, as offline).
//! - `tau*` is searched in `[tau - tau_backward, tau + tau_window]` ([`AuxConfig`]); with
//!   `tau_backward = 0` virtual time never runs backwards.
//!
//! Beyond eq. (28): the rate of virtual time ([`BipedPattern::step_with`], [`CycleInput`]). The caller may
//! let `tau` advance by `rate dt` instead of `dt` (`rate` in `[0, 1]`, 0 holds it): the walk
//! waits, e.g. for a foot that lands late, directly on `tau`. The pattern state does not
//! jump: the generator is stepped as always, with the preview input of eq. (25) at the held
//! `tau`. A reset during a held cycle searches eq. (28) only up to `tau + rate dt` forward
//! (virtual time never runs ahead of the rate; backwards as configured). The caller may also
//! request a reset (eq. 24 with eq. 28, by the configured policy, as if the sagittal trigger
//! had fired), e.g. when the wait ends, so that `tau` catches up with the pattern's state.

use crate::error::ZmpError;
use crate::generator::AxisGenerator;
use crate::inverse::InverseSystem;
use crate::preview::PreviewGains;
use crate::reference::ReferenceTrack;
use crate::virtual_time::{preview_input, TauOutcome, TauSearch, MAX_TAU_WINDOW};
use crate::CartState;

/// Which inverse system realises the auxiliary ZMP (Sections IV.C-D, V.A).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum InverseKind {
    /// The plain inverse of eq. (20-22). It is unstable (Fig. 7: its pole `exp(w dt)`, 1.0177
    /// per 5 ms sample, grows a deviation tenfold in 0.66 s), so only resets (eq. 24) keep it
    /// bounded: Section V.A resets it "instead of the stabilization".
    Plain,
    /// The inverse stabilised by eq. (23), with these poles of `A1 + b1 Kinv` (each
    /// `|pole| < 1`). It realises a fast `paux` but little of a sustained one (Fig. 9).
    Stabilised([f64; 3]),
}

/// What starts the reset of an axis's inverse system (eq. 24).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ResetTrigger {
    /// `|uaux|` rises past this threshold [m/s]: from at most the threshold to above it, so a
    /// `uaux` that stays above does not trigger again. The paper's Section VI: "when the
    /// output of the inverse system uaux reached predetermined threshold". Right after a
    /// reset `uaux = d1 paux` (`d1 = 1/(c b) = 1/dt`, 200 at 5 ms): 3 cm of `paux` alone
    /// make 6.
    Uaux(f64),
    /// The state part `|uaux - d1 paux|` [m/s] rises past this threshold (as for `Uaux`);
    /// 0 right after a reset.
    UauxState(f64),
    /// The divergent component `|xi|` of the inverse system's state
    /// ([`InverseSystem::divergent_component`], \[m\]) rises past this threshold (as for
    /// `Uaux`): the part of the pattern's deviation that the plain inverse lets grow.
    Divergent(f64),
    /// An axis is reset once its inverse system has run this long \[s\] since its last reset
    /// (or since the start); a skipped reset is tried again every cycle.
    Periodic(f64),
}

/// What a reset does when eq. (28) has no root in the window (within
/// [`ResetPolicy::tolerance`]). Every such reset counts as a failure
/// ([`BipedPattern::tau_adjust_failures`]); a deferred one when its deadline is reached.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum NoRoot {
    /// Nothing is reset (`u` would jump, the Fig. 10 case); the inverse system runs on.
    Skip,
    /// The inverse system is reset and `tau` is not shifted: `u` jumps.
    InPlace,
    /// The inverse system is reset at the `tau` of the window that minimises
    /// `|gp(tau) - target|` (both axes' sum of squares with [`Coupling::Joint`]): the
    /// smallest jump of `u` the window allows.
    Nearest,
    /// Tried again every cycle, with that cycle's target, until a root exists or this long
    /// \[s\] after the trigger; at the deadline as [`NoRoot::Nearest`].
    Defer(f64),
}

/// How the two axes share the one virtual time at a reset.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Coupling {
    /// The axis that triggered is reset and solves eq. (28) on its own track. The other axis
    /// is not reset: its reference moves with the same `tau`, and the change
    /// `gp(tau + dt) - gp(tau*)` of its preview input is added to its inverse system's output
    /// ([`InverseSystem::shift_output`]), so its `u` stays continuous too (with a stabilised
    /// inverse the difference then decays; a plain one lets it grow until that axis is reset
    /// in turn). If both axes trigger at once, the sagittal one decides.
    ShiftOutput,
    /// Both axes are reset at one `tau*`: the one of the window that minimises the sum of the
    /// two axes' squared eq. (28) residuals ([`TauSearch::least_squares`]). It counts as a
    /// root when both residuals are within the tolerance.
    Joint,
}

/// When and how the inverse systems are reset and virtual time shifted (eq. 24, 28).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ResetPolicy {
    /// What starts a reset.
    pub trigger: ResetTrigger,
    /// Whether the reset shifts virtual time by eq. (28). `false`: the paper's Fig. 18
    /// baseline, "without using eq. (28)": the inverse system is reset, `tau` runs on and `u`
    /// jumps as in Fig. 10 ([`Coupling::Joint`] resets both axes, [`Coupling::ShiftOutput`]
    /// the triggering one; [`ResetPolicy::no_root`] and the tolerance play no part).
    pub time_shift: bool,
    /// What happens when eq. (28) has no root in the window.
    pub no_root: NoRoot,
    /// How the other axis follows.
    pub coupling: Coupling,
    /// Largest `|gp(tau*) - target|` [m/s] accepted as a root of eq. (28), `>= 0`; 0 accepts
    /// exact roots only. A residual `r` makes `u` jump by `r`, i.e. moves the pattern's ZMP
    /// by `r dt` at the next sample.
    pub tolerance: f64,
}

impl ResetPolicy {
    /// Reset when `|uaux|` passes `threshold` (the paper's Section VI), `tau*` by eq. (28) on
    /// the triggering axis with exact roots, the reset skipped without one, the other axis
    /// by [`Coupling::ShiftOutput`].
    pub fn uaux_threshold(threshold: f64) -> Self {
        ResetPolicy {
            trigger: ResetTrigger::Uaux(threshold),
            time_shift: true,
            no_root: NoRoot::Skip,
            coupling: Coupling::ShiftOutput,
            tolerance: 0.0,
        }
    }
}

/// How the auxiliary ZMP is realised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuxConfig {
    /// The inverse system of both axes.
    pub inverse: InverseKind,
    /// `Some`: reset and tau adjust by this policy; `None`: never reset (with a plain inverse
    /// the pattern then diverges, Fig. 7).
    pub reset: Option<ResetPolicy>,
    /// Window searched forward from `tau` for `tau*` \[s\].
    pub tau_window: f64,
    /// How far before `tau` the search may go \[s\]; 0 (virtual time never runs backwards) is
    /// the paper's setting.
    pub tau_backward: f64,
}

/// What one cycle produced, per axis `[x, y]`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BipedCycle {
    /// Virtual time of this cycle, `tau[k]`.
    pub tau: f64,
    /// Reference ZMP `pref(tau[k])`.
    pub pref: [f64; 2],
    /// Pattern state after the step, `s[k+1]`: the target for the next cycle.
    pub next: [CartState; 2],
    /// The preview input `uref[k] = gp(tau[k])`.
    pub uref: [f64; 2],
    /// The inverse system's output `uaux[k]`.
    pub uaux: [f64; 2],
    /// A reset requested this cycle (or deferred from an earlier one), with what was done.
    pub reset: Option<Reset>,
}

/// What a requested reset did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResetKind {
    /// Eq. (28) had a root (within the tolerance): reset, `tau` jumped to it.
    Shifted,
    /// No root: reset at the least-squares `tau` ([`NoRoot::Nearest`], or a deferred reset
    /// at its deadline).
    Nearest,
    /// Reset without a shift of `tau` ([`NoRoot::InPlace`], or `time_shift` off).
    InPlace,
    /// No root; nothing was reset ([`NoRoot::Skip`]).
    Skipped,
    /// No root yet; tried again next cycle ([`NoRoot::Defer`]).
    Deferred,
}

/// A reset of the inverse systems (eq. 24) with its jump of virtual time (eq. 28), or a
/// reset that was requested and not (yet) done.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reset {
    /// The axis whose trigger requested it (0 sagittal, 1 lateral).
    pub axis: usize,
    /// What was done.
    pub kind: ResetKind,
    /// The inverse systems `[x, y]` reset at the end of this cycle.
    pub axes: [bool; 2],
    /// `tau[k+1] - (tau[k] + dt)`: the virtual time gained (0 unless `tau` was shifted).
    pub tau_jump: f64,
    /// Change of the other axis's preview input that its inverse system took over
    /// ([`Coupling::ShiftOutput`]).
    pub other_axis_shift: f64,
    /// The jump of the internal signal `u` left per reset axis, `gp(tau[k+1]) - (u[k] - d1
    /// paux[k])` [m/s] (0 for an axis not reset): 0 at an exact root of eq. (28).
    pub u_jump: [f64; 2],
}

impl Reset {
    /// Whether an inverse system was reset.
    pub fn done(&self) -> bool {
        self.axes[0] || self.axes[1]
    }

    /// Whether virtual time was moved to a `tau*` of the window.
    pub fn shifted_tau(&self) -> bool {
        matches!(self.kind, ResetKind::Shifted | ResetKind::Nearest)
    }
}

/// What the caller asks of one cycle ([`BipedPattern::step_with`]) beyond `paux`: the rate of
/// virtual time and a requested reset (beyond eq. 28), and a shift of the previewed reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CycleInput {
    /// `tau` advances by `rate dt` (before any shift of eq. 28), in `[0, 1]`; 1 is real time.
    pub rate: f64,
    /// Request a reset this cycle (by the reset policy, as if the sagittal trigger fired).
    pub reset: bool,
    /// The reference ZMP of the whole preview horizon shifted by `[x, y]` \[m\] (e.g. Section
    /// II.A's term for a force held over the horizon); `[0, 0]` shifts nothing.
    pub reference_shift: [f64; 2],
}

impl Default for CycleInput {
    fn default() -> Self {
        CycleInput {
            rate: 1.0,
            reset: false,
            reference_shift: [0.0; 2],
        }
    }
}

/// The two-axis walking pattern generator.
#[derive(Debug, Clone)]
pub struct BipedPattern {
    gains: PreviewGains,
    tracks: [ReferenceTrack; 2],
    generators: [AxisGenerator; 2],
    inverse: [InverseSystem; 2],
    config: AuxConfig,
    tau: f64,
    /// Whether the trigger signal of each axis was above the threshold in the last cycle.
    above: [bool; 2],
    /// Cycles each axis's inverse system has run since its last reset.
    since_reset: [usize; 2],
    /// A deferred reset: the axis that requested it and the cycles since the request.
    pending: Option<(usize, usize)>,
    resets: usize,
    tau_failures: usize,
    /// How far virtual time advances this cycle without a reset, `rate dt` \[s\].
    advance: f64,
}

/// Checks that a parameter is finite and positive (or, with `zero_ok`, non-negative).
fn check(name: &'static str, v: f64, zero_ok: bool) -> Result<(), ZmpError> {
    if v.is_finite() && (v > 0.0 || (zero_ok && v == 0.0)) {
        Ok(())
    } else {
        let what = if zero_ok { "non-negative" } else { "positive" };
        Err(ZmpError::InvalidParameter {
            name,
            reason: format!("must be finite and {what}, got {v}"),
        })
    }
}

impl BipedPattern {
    /// A pattern from the reference tracks `[x, y]`, starting at rest at `initial` CoM
    /// position (ZMP under the CoM).
    pub fn new(
        gains: PreviewGains,
        tracks: [ReferenceTrack; 2],
        initial: [f64; 2],
        config: AuxConfig,
    ) -> Result<Self, ZmpError> {
        for (name, v) in [
            ("tau_window", config.tau_window),
            ("tau_backward", config.tau_backward),
        ] {
            if !(v.is_finite() && (0.0..=MAX_TAU_WINDOW).contains(&v)) {
                return Err(ZmpError::InvalidParameter {
                    name,
                    reason: format!("must be in [0, {MAX_TAU_WINDOW}] s, got {v}"),
                });
            }
        }
        if let Some(policy) = &config.reset {
            match policy.trigger {
                ResetTrigger::Uaux(t) | ResetTrigger::UauxState(t) | ResetTrigger::Divergent(t) => {
                    check("reset_threshold", t, false)?
                }
                ResetTrigger::Periodic(t) => check("reset_period", t, false)?,
            }
            if let NoRoot::Defer(d) = policy.no_root {
                check("defer_deadline", d, true)?;
            }
            check("tau_tolerance", policy.tolerance, true)?;
        }
        for (axis, x) in initial.iter().enumerate() {
            if !x.is_finite() {
                return Err(ZmpError::NonFinite {
                    what: if axis == 0 { "initial x" } else { "initial y" },
                    t: None,
                });
            }
        }
        let inverse = match config.inverse {
            InverseKind::Plain => [InverseSystem::plain(&gains), InverseSystem::plain(&gains)],
            InverseKind::Stabilised(poles) => [
                InverseSystem::stabilized(&gains, poles)?,
                InverseSystem::stabilized(&gains, poles)?,
            ],
        };
        let start = |x: f64| CartState { x, xd: 0.0, p: x };
        let generators = [
            AxisGenerator::new(&gains, start(initial[0])),
            AxisGenerator::new(&gains, start(initial[1])),
        ];
        Ok(BipedPattern {
            gains,
            tracks,
            generators,
            inverse,
            config,
            tau: 0.0,
            above: [false; 2],
            since_reset: [0; 2],
            pending: None,
            resets: 0,
            tau_failures: 0,
            advance: 0.0,
        })
    }

    /// Virtual time of the next cycle.
    pub fn tau(&self) -> f64 {
        self.tau
    }

    /// Current pattern state `[x, y]`.
    pub fn state(&self) -> [CartState; 2] {
        [self.generators[0].state(), self.generators[1].state()]
    }

    /// The reference ZMP tracks `[x, y]`.
    pub fn tracks(&self) -> &[ReferenceTrack; 2] {
        &self.tracks
    }

    /// The reference ZMP tracks `[x, y]`, to re-plan the reference online
    /// ([`ReferenceTrack::rewrite_from`]) beyond the samples the preview has committed to;
    /// the pattern state is untouched, so the pattern does not jump (eq. 25 reads the new
    /// samples from the next cycle on).
    pub fn tracks_mut(&mut self) -> &mut [ReferenceTrack; 2] {
        &mut self.tracks
    }

    /// The inverse systems `[x, y]`.
    pub fn inverse(&self) -> &[InverseSystem; 2] {
        &self.inverse
    }

    /// Number of resets done so far (each cycle with a reset counts once, whether it reset
    /// one axis or both).
    pub fn resets(&self) -> usize {
        self.resets
    }

    /// Number of requested resets at which eq. (28) had no root in the window within the
    /// tolerance (a deferred one counts when its deadline is reached).
    pub fn tau_adjust_failures(&self) -> usize {
        self.tau_failures
    }

    /// One control cycle with the auxiliary ZMP `paux = [x, y]`; virtual time advances by
    /// `dt` (or as eq. 28 shifts it). Allocation-free.
    pub fn step(&mut self, paux: [f64; 2]) -> BipedCycle {
        self.step_with(paux, CycleInput::default())
    }

    /// One control cycle with the caller's say on virtual time and on the reference
    /// ([`CycleInput`]):
    /// - `tau` advances by `rate dt` instead of `dt` (`rate` is clamped to `[0, 1]`, a
    ///   non-finite one counts as 1; 0 holds `tau`). The pattern is stepped as in
    ///   [`BipedPattern::step`], with the preview input of eq. (25) at this cycle's `tau`, so its
    ///   state does not jump. A reset in this cycle searches `tau*` of eq. (28) in
    ///   `[tau - tau_backward, tau + min(tau_window, rate dt)]` (the full window at rate 1) and
    ///   aims at `tau + rate dt` (a `tau` not shifted goes on there). With `reset` a reset is
    ///   requested as if the sagittal trigger had fired (nothing without a reset policy).
    /// - The reference ZMP of the whole preview horizon is shifted by `reference_shift = [x, y]`
    ///   \[m\] (held constant over the horizon): the preview input of eq. (9) becomes
    ///   `sum_j f_j (pref[k+j] + shift) = gp(tau) + (f_1 + ... + f_N + f_tail) shift`, so a
    ///   shift held long enough moves the pattern's CoM and ZMP by `shift` (the gains together
    ///   weigh a standing state exactly, [`PreviewGains::f_tail`]). Eq. (28) is solved with the
    ///   same shift on both sides.
    ///
    /// `CycleInput::default()` is [`BipedPattern::step`], bit for bit. Allocation-free.
    pub fn step_with(&mut self, paux: [f64; 2], input: CycleInput) -> BipedCycle {
        let shift = input.reference_shift;
        let dt = self.gains.params().dt;
        let rate = if input.rate.is_finite() {
            input.rate.clamp(0.0, 1.0)
        } else {
            1.0
        };
        self.advance = rate * dt;
        let tau = self.tau;
        // All preview gains together, f_1 + ... + f_N + f_tail.
        let weight = self.gains.f_prefix().last().copied().unwrap_or(0.0) + self.gains.f_tail();
        // The preview input added by the shift (not added at all without one).
        let added = shift.map(|s| (s != 0.0).then_some(weight * s));
        let mut pref = [0.0; 2];
        let mut uref = [0.0; 2];
        let mut uaux = [0.0; 2];
        let mut u = [0.0; 2];
        for axis in 0..2 {
            pref[axis] = self.tracks[axis].value(tau);
            uref[axis] = preview_input(&self.gains, &self.tracks[axis], tau);
            if let Some(a) = added[axis] {
                uref[axis] += a;
            }
            uaux[axis] = self.inverse[axis].step(paux[axis]);
            u[axis] = uref[axis] + uaux[axis];
            self.generators[axis].step(u[axis]);
        }
        let mut next_tau = tau + self.advance;
        let mut reset = None;
        if let Some(policy) = self.config.reset {
            for n in &mut self.since_reset {
                *n += 1;
            }
            let fired = self
                .trigger(&policy, uaux, paux)
                .or(input.reset.then_some(0));
            let request = match self.pending {
                Some((axis, cycles)) => Some((axis, cycles + 1)),
                None => fired.map(|axis| (axis, 0)),
            };
            if let Some((axis, cycles)) = request {
                // eq. (28) per axis, with the feedback's paux going on: gp(tau*) = u - d1 paux.
                // With a shift: gp(tau*) + weight shift = u - d1 paux.
                let targets = [0, 1].map(|a| {
                    let target = u[a] - self.inverse[a].d1() * paux[a];
                    added[a].map_or(target, |s| target - s)
                });
                let (r, t) = self.attempt(&policy, axis, cycles, tau, targets);
                next_tau = t;
                reset = Some(r);
            }
        }
        self.tau = next_tau;
        BipedCycle {
            tau,
            pref,
            next: self.state(),
            uref,
            uaux,
            reset,
        }
    }

    /// The axis whose trigger fires this cycle (the sagittal one first), if any.
    fn trigger(&mut self, policy: &ResetPolicy, uaux: [f64; 2], paux: [f64; 2]) -> Option<usize> {
        let level = |threshold: f64, value: [f64; 2], above: &mut [bool; 2]| {
            let now = value.map(|v| v.abs() > threshold);
            let passed = [0, 1].map(|a| now[a] && !above[a]);
            *above = now;
            passed.iter().position(|&p| p)
        };
        match policy.trigger {
            ResetTrigger::Uaux(t) => level(t, uaux, &mut self.above),
            ResetTrigger::UauxState(t) => {
                let state = [0, 1].map(|a| uaux[a] - self.inverse[a].d1() * paux[a]);
                level(t, state, &mut self.above)
            }
            ResetTrigger::Divergent(t) => {
                let xi = [0, 1].map(|a| self.inverse[a].divergent_component());
                level(t, xi, &mut self.above)
            }
            ResetTrigger::Periodic(period) => {
                let dt = self.gains.params().dt;
                let due = (period / dt - 1e-9).ceil().max(1.0);
                self.since_reset.iter().position(|&n| n as f64 >= due)
            }
        }
    }

    /// Tries the reset requested by `axis` `cycles` cycles ago, at virtual time `tau`, for the
    /// eq. (28) targets `[x, y]`; returns what was done and the next cycle's virtual time.
    fn attempt(
        &mut self,
        policy: &ResetPolicy,
        axis: usize,
        cycles: usize,
        tau: f64,
        targets: [f64; 2],
    ) -> (Reset, f64) {
        let dt = self.gains.params().dt;
        let aim = tau + self.advance;
        if !policy.time_shift {
            return self.reset_at(policy, axis, aim, ResetKind::InPlace, targets);
        }
        // A held virtual time (rate < 1) is not run ahead of its rate by eq. (28).
        let window = if self.advance < dt {
            self.config.tau_window.min(self.advance)
        } else {
            self.config.tau_window
        };
        let search = TauSearch {
            window,
            backward: self.config.tau_backward,
        };
        let tol = policy.tolerance;
        // The least-squares tau of the coupling (one axis's, or both axes') and whether its
        // residuals are within the tolerance.
        let nearest = |p: &Self| match policy.coupling {
            Coupling::ShiftOutput => search
                .least_squares(&p.gains, [&p.tracks[axis]], tau, [targets[axis]])
                .map(|(t, r)| (t, r[0].abs() <= tol)),
            Coupling::Joint => {
                let [x, y] = &p.tracks;
                search
                    .least_squares(&p.gains, [x, y], tau, targets)
                    .map(|(t, r)| (t, r.iter().all(|v| v.abs() <= tol)))
            }
        };
        let mut fallback = None;
        let root = match policy.coupling {
            Coupling::ShiftOutput => {
                match search.find(&self.gains, &self.tracks[axis], tau, targets[axis]) {
                    TauOutcome::Found(t) => Some(t),
                    TauOutcome::NoRoot => {
                        fallback = nearest(self);
                        fallback.filter(|&(_, ok)| ok && tol > 0.0).map(|(t, _)| t)
                    }
                }
            }
            Coupling::Joint => {
                fallback = nearest(self);
                fallback.filter(|&(_, ok)| ok).map(|(t, _)| t)
            }
        };
        if let Some(t) = root {
            return self.reset_at(policy, axis, t, ResetKind::Shifted, targets);
        }
        let nothing = |kind| Reset {
            axis,
            kind,
            axes: [false; 2],
            tau_jump: 0.0,
            other_axis_shift: 0.0,
            u_jump: [0.0; 2],
        };
        if let NoRoot::Defer(deadline) = policy.no_root {
            if (cycles as f64) * dt < deadline - 1e-12 {
                self.pending = Some((axis, cycles));
                return (nothing(ResetKind::Deferred), aim);
            }
        }
        self.pending = None;
        self.tau_failures += 1;
        match (policy.no_root, fallback) {
            (NoRoot::Skip, _) | (_, None) => (nothing(ResetKind::Skipped), aim),
            (NoRoot::InPlace, _) => self.reset_at(policy, axis, aim, ResetKind::InPlace, targets),
            (NoRoot::Nearest | NoRoot::Defer(_), Some((t, _))) => {
                self.reset_at(policy, axis, t, ResetKind::Nearest, targets)
            }
        }
    }

    /// Resets the inverse systems of the coupling (the one of `axis`, or both) so that the
    /// next cycle runs at virtual time `next_tau`; returns what was done and `next_tau`.
    fn reset_at(
        &mut self,
        policy: &ResetPolicy,
        axis: usize,
        next_tau: f64,
        kind: ResetKind,
        targets: [f64; 2],
    ) -> (Reset, f64) {
        let aim = self.tau + self.advance;
        let mut axes = [false; 2];
        let mut other_axis_shift = 0.0;
        match policy.coupling {
            Coupling::ShiftOutput => {
                axes[axis] = true;
                if matches!(kind, ResetKind::Shifted | ResetKind::Nearest) {
                    let other = 1 - axis;
                    let track = &self.tracks[other];
                    other_axis_shift = preview_input(&self.gains, track, aim)
                        - preview_input(&self.gains, track, next_tau);
                    self.inverse[other].shift_output(other_axis_shift);
                }
            }
            Coupling::Joint => axes = [true; 2],
        }
        let mut u_jump = [0.0; 2];
        for a in 0..2 {
            if axes[a] {
                self.inverse[a].reset();
                self.since_reset[a] = 0;
                u_jump[a] = preview_input(&self.gains, &self.tracks[a], next_tau) - targets[a];
            }
        }
        self.pending = None;
        self.resets += 1;
        let record = Reset {
            axis,
            kind,
            axes,
            tau_jump: next_tau - aim,
            other_axis_shift,
            u_jump,
        };
        (record, next_tau)
    }
}
