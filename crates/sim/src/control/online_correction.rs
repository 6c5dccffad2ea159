//! The multibody correction of a steered walk's reference ZMP, online
//! (docs/footsteps.md#velocity-commands).
//!
//! Before a walk whose plan is known, the correction (`[multibody_correction]`) runs a dry
//! pattern over the whole plan, solves the whole-body CoM and the legs for its CoM and the
//! planned soles, and previews `pref - c` with `c = zmp_multibody - pref`
//! ([`crate::control::multibody`]). A steered walk's plan is known only some way ahead, and the
//! correction is only needed where eq. (25) previews it, `N` samples ahead. So a shadow
//! pattern runs ahead of the real one by the horizon plus a margin ([`lead`]), one sample per
//! control cycle: the cart-table generator under the preview control of eq. (25) on the
//! uncorrected reference (no auxiliary ZMP, no reset: the first iteration of the correction
//! before a walk), the whole-body solve for its CoM and the planned soles, the multibody ZMP of
//! that motion; the real track gets `pref - c` at that future sample.
//!
//! When steering re-plans, the samples that changed are written uncorrected and the shadow
//! goes back: it keeps its states for the samples it may go back to, runs its cart states
//! again from `N` samples before the first changed one (the last state that previewed only
//! unchanged samples), and the whole samples from the first changed one, at most
//! [`CATCH_UP`] samples per cycle until it is [`lead`] ahead again. Allocation-free after
//! construction; deterministic.

use mujoco::Model;
use zmp_core::{preview_input, AxisGenerator, CartState, PreviewGains, ReferenceTrack};

use crate::config::SwingConfig;
use crate::control::controller::{planned_soles, WholeBody};
use crate::control::gait::GaitPlan;
use crate::control::multibody::MultibodyZmp;
use crate::control::ControlError;
use crate::world::link_coms::LinkComs;
use crate::world::side::Feet;

/// Samples the shadow runs ahead of the pattern beyond the preview horizon: 0.2 s at 5 ms,
/// the margin within which a sample's correction is written before eq. (25) previews it.
pub const MARGIN: usize = 40;

/// Most shadow samples per control cycle (catching up after a re-plan).
pub const CATCH_UP: usize = 16;

/// How far ahead of the pattern the shadow runs for a preview horizon of `horizon` samples.
pub fn lead(horizon: usize) -> usize {
    horizon + MARGIN
}

/// The shadow pattern and what it needs.
pub struct OnlineCorrection {
    gains: PreviewGains,
    /// The uncorrected reference `[x, y]`.
    raw: [ReferenceTrack; 2],
    generators: [AxisGenerator; 2],
    /// The sample the shadow steps next (its state is at that sample).
    next: usize,
    /// The state at the start of each recent sample (by sample modulo the length): cart states
    /// and the waist offset of the solve.
    checkpoints: Vec<([CartState; 2], [f64; 2])>,
    zmp: MultibodyZmp,
    links: LinkComs,
    targets: [f64; 30],
    waist_offset: [f64; 2],
    waist_height: f64,
    swing: SwingConfig,
    lead: usize,
}

/// What the shadow's whole-body solve starts from: the controller's link CoMs, joint targets,
/// waist offset and waist height at the start.
pub struct ShadowStart<'a> {
    pub links: &'a LinkComs,
    pub targets: [f64; 30],
    pub waist_offset: [f64; 2],
    pub waist_height: f64,
}

impl OnlineCorrection {
    /// A shadow at the start of the walk (sample 0, at rest at the CoM `com`) on the
    /// uncorrected reference `raw` with the preview `gains`, for the robot of `model` (waist
    /// body `root`) and the swing profile `swing`.
    pub fn new(
        gains: PreviewGains,
        raw: [ReferenceTrack; 2],
        com: [f64; 2],
        (model, root): (&Model, usize),
        start: ShadowStart,
        swing: SwingConfig,
    ) -> OnlineCorrection {
        let dt = gains.params().dt;
        let lead = lead(gains.params().horizon);
        let at = |x: f64| CartState { x, xd: 0.0, p: x };
        let generators = com.map(|x| AxisGenerator::new(&gains, at(x)));
        OnlineCorrection {
            raw,
            generators,
            next: 0,
            checkpoints: vec![
                ([CartState::default(); 2], [0.0; 2]);
                lead + gains.params().horizon + 8
            ],
            zmp: MultibodyZmp::new(model, root, dt),
            links: start.links.clone(),
            targets: start.targets,
            waist_offset: start.waist_offset,
            waist_height: start.waist_height,
            swing,
            lead,
            gains,
        }
    }

    /// How far ahead of the pattern the shadow runs \[samples\].
    pub fn lead(&self) -> usize {
        self.lead
    }

    /// The uncorrected reference `[x, y]`, to re-plan it ([`OnlineCorrection::replanned`]).
    pub fn raw_mut(&mut self) -> &mut [ReferenceTrack; 2] {
        &mut self.raw
    }

    /// The uncorrected reference changed from sample `first` on: if the shadow had passed
    /// it, it goes back. Its state at `first - N` previewed only unchanged samples (eq. 25
    /// reads `N` ahead): from there its cart states are run again at once (no whole-body
    /// solve), and from two samples before `first` (for the multibody ZMP's second
    /// differences) the whole samples, as the shadow advances.
    pub fn replanned(&mut self, first: usize) {
        if first >= self.next {
            return;
        }
        let n = self.checkpoints.len();
        let oldest = self.next.saturating_sub(n - 1);
        let exact = first
            .saturating_sub(self.gains.params().horizon)
            .max(oldest);
        let resume = first.saturating_sub(2).max(exact);
        let (states, _) = self.checkpoints[exact % n];
        for (g, s) in self.generators.iter_mut().zip(states) {
            *g = AxisGenerator::new(&self.gains, s);
        }
        let dt = self.gains.params().dt;
        for k in exact..resume {
            self.checkpoints[k % n].0 = [0, 1].map(|a| self.generators[a].state());
            for (g, track) in self.generators.iter_mut().zip(&self.raw) {
                g.step(preview_input(&self.gains, track, k as f64 * dt));
            }
        }
        self.waist_offset = self.checkpoints[resume % n].1;
        self.zmp.clear();
        self.next = resume;
    }

    /// Runs the shadow until it is [`lead`] samples ahead of the pattern's sample `now`, at
    /// most [`CATCH_UP`] samples, writing each corrected sample into `tracks`.
    pub(crate) fn advance(
        &mut self,
        tracks: &mut [ReferenceTrack; 2],
        plan: &GaitPlan,
        body: &WholeBody,
        now: usize,
    ) -> Result<(), ControlError> {
        let dt = self.gains.params().dt;
        for _ in 0..CATCH_UP {
            let k = self.next;
            if k >= now + self.lead {
                break;
            }
            let states = [0, 1].map(|a| self.generators[a].state());
            let n = self.checkpoints.len();
            self.checkpoints[k % n] = (states, self.waist_offset);
            for (g, track) in self.generators.iter_mut().zip(&self.raw) {
                g.step(preview_input(&self.gains, track, k as f64 * dt));
            }
            let com = [0, 1].map(|a| self.generators[a].state().x);
            let (soles, yaw) = planned_soles(plan, (k + 1) as f64 * dt, &self.swing);
            body.solve(
                &mut self.links,
                &mut self.targets,
                &mut self.waist_offset,
                (com, self.waist_height),
                &soles,
                yaw,
                &Feet::default(),
            )?;
            // The ZMP of sample k (the configuration just solved is that of sample k + 1).
            if let Some(z) = self.zmp.push(self.links.xipos(), 0.0) {
                for axis in 0..2 {
                    let raw = &self.raw[axis];
                    let p = raw.samples().get(k).copied().unwrap_or(raw.final_value());
                    tracks[axis].set_sample(k, p - (z[axis] - p));
                }
            }
            self.next = k + 1;
        }
        Ok(())
    }
}
