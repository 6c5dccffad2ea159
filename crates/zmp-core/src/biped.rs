//! The two-axis pattern generator of a walk: sagittal (x) and lateral (y) generators with the
//! auxiliary ZMP through stabilised inverse systems, sharing one virtual time `tau`.
//!
//! Each control cycle, for both axes: `uref = gp(tau)` (eq. 25), `uaux` from the stabilised
//! inverse system driven by `paux` (eq. 22-23), and the generator is stepped with
//! `u = uref + uaux` (eq. 10).
//!
//! Reset and tau adjust (eq. 24, 28), with one `tau` for two axes: when `|uaux|` of an axis
//! passes the threshold, that axis's inverse system is reset and `tau*` solves eq. (28) on
//! that axis, so its internal signal stays continuous. The other axis is not reset: its
//! reference moves with the same `tau`, and the change `gp(tau + dt) - gp(tau*)` this makes in
//! its preview input is added to its inverse system's output ([`InverseSystem::shift_output`]),
//! so its internal signal stays continuous too and the difference decays through its
//! stabilised dynamics. If both axes pass at once, the sagittal one decides.
//!
//! Two closed-loop details, both documented choices:
//! - The feedback keeps producing `paux` after a reset, so the reset removes only the state
//!   part of `uaux`; eq. (28) is solved for `gp(tau*) = u[k] - d1 paux[k]`, which keeps `u`
//!   continuous when `paux` goes on (and is eq. 28 itself when `paux` stops, as offline).
//! - `tau*` is searched in `[tau - tau_backward, tau + tau_window]` ([`AuxConfig`]); with
//!   `tau_backward = 0` (SPEC section 3's default) virtual time never runs backwards. When the
//!   window holds no root, the reset is not done (it would make `u` jump, the Fig. 10 case);
//!   the inverse system keeps running stabilised, and the failure is counted.

use crate::error::ZmpError;
use crate::generator::AxisGenerator;
use crate::inverse::InverseSystem;
use crate::preview::PreviewGains;
use crate::reference::ReferenceTrack;
use crate::virtual_time::{preview_input, TauOutcome, TauSearch, MAX_TAU_WINDOW};
use crate::CartState;

/// How the auxiliary ZMP is realised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuxConfig {
    /// Poles of the stabilised inverse system (eq. 23).
    pub poles: [f64; 3],
    /// `Some(threshold)`: reset the inverse systems and adjust tau (eq. 28) when `|uaux|` of an
    /// axis passes `threshold`, i.e. rises from at most `threshold` to above it (right after a
    /// reset `uaux = d1 paux` may still be above it; that does not trigger another reset).
    /// `None`: stabilised inverse only, never reset.
    pub tau_adjust: Option<f64>,
    /// Window searched forward from `tau` for `tau*` [s].
    pub tau_window: f64,
    /// How far before `tau` the search may go [s]; 0 (virtual time never runs backwards) is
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
    /// A reset at the end of this cycle, or a reset that found no root, if either happened.
    pub reset: Option<Reset>,
}

/// A reset of an inverse system (eq. 24) with its jump of virtual time (eq. 28).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reset {
    /// The axis that passed the threshold (0 sagittal, 1 lateral).
    pub axis: usize,
    /// `tau[k+1] - (tau[k] + dt)`: the virtual time gained (0 without a root).
    pub tau_jump: f64,
    /// Whether eq. (28) had a root in the window (without one, nothing was reset).
    pub root_found: bool,
    /// Change of the other axis's preview input that its inverse system took over.
    pub other_axis_shift: f64,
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
    /// Whether `|uaux|` of each axis was above the threshold in the last cycle.
    above: [bool; 2],
    resets: usize,
    tau_failures: usize,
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
        if let Some(t) = config.tau_adjust {
            if !(t.is_finite() && t > 0.0) {
                return Err(ZmpError::InvalidParameter {
                    name: "reset_threshold",
                    reason: format!("must be finite and positive, got {t}"),
                });
            }
        }
        for (axis, x) in initial.iter().enumerate() {
            if !x.is_finite() {
                return Err(ZmpError::NonFinite {
                    what: if axis == 0 { "initial x" } else { "initial y" },
                    t: None,
                });
            }
        }
        let inverse = [
            InverseSystem::stabilized(&gains, config.poles)?,
            InverseSystem::stabilized(&gains, config.poles)?,
        ];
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
            resets: 0,
            tau_failures: 0,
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

    /// Number of resets so far.
    pub fn resets(&self) -> usize {
        self.resets
    }

    /// Number of threshold crossings at which eq. (28) had no root in the window.
    pub fn tau_adjust_failures(&self) -> usize {
        self.tau_failures
    }

    /// One control cycle with the auxiliary ZMP `paux = [x, y]`. Allocation-free.
    pub fn step(&mut self, paux: [f64; 2]) -> BipedCycle {
        let dt = self.gains.params().dt;
        let tau = self.tau;
        let mut pref = [0.0; 2];
        let mut uref = [0.0; 2];
        let mut uaux = [0.0; 2];
        let mut u = [0.0; 2];
        for axis in 0..2 {
            pref[axis] = self.tracks[axis].value(tau);
            uref[axis] = preview_input(&self.gains, &self.tracks[axis], tau);
            uaux[axis] = self.inverse[axis].step(paux[axis]);
            u[axis] = uref[axis] + uaux[axis];
            self.generators[axis].step(u[axis]);
        }
        let mut next_tau = tau + dt;
        let mut reset = None;
        if let Some(threshold) = self.config.tau_adjust {
            let above = uaux.map(|v| v.abs() > threshold);
            let passed = [0, 1].map(|a| above[a] && !self.above[a]);
            self.above = above;
            if let Some(axis) = passed.iter().position(|&p| p) {
                let other = 1 - axis;
                let search = TauSearch {
                    window: self.config.tau_window,
                    backward: self.config.tau_backward,
                };
                let target = u[axis] - self.inverse[axis].d1() * paux[axis];
                reset = Some(
                    match search.find(&self.gains, &self.tracks[axis], tau, target) {
                        TauOutcome::Found(t) => {
                            self.inverse[axis].reset();
                            self.resets += 1;
                            next_tau = t;
                            let shift = preview_input(&self.gains, &self.tracks[other], tau + dt)
                                - preview_input(&self.gains, &self.tracks[other], t);
                            self.inverse[other].shift_output(shift);
                            Reset {
                                axis,
                                tau_jump: t - (tau + dt),
                                root_found: true,
                                other_axis_shift: shift,
                            }
                        }
                        TauOutcome::NoRoot => {
                            self.tau_failures += 1;
                            Reset {
                                axis,
                                tau_jump: 0.0,
                                root_found: false,
                                other_axis_shift: 0.0,
                            }
                        }
                    },
                );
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
}
