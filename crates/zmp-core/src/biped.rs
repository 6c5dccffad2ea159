//! The two-axis pattern generator of a walk: sagittal (x) and lateral (y) generators with the
//! auxiliary ZMP through stabilised inverse systems, sharing one virtual time `tau`.
//!
//! Each control cycle, for both axes: `uref = gp(tau)` (eq. 25), `uaux` from the stabilised
//! inverse system driven by `paux` (eq. 22-23), and the generator is stepped with
//! `u = uref + uaux` (eq. 10). When `|uaux|` of either axis passes the reset threshold, both
//! inverse systems are reset (eq. 24) and, with tau adjust on, virtual time jumps per eq. (28).
//!
//! One `tau` for two axes: eq. (28) cannot in general hold for both axes at one `tau*`. We solve
//! it on the sagittal axis, whose reference rises monotonically with the walk, so its root is
//! well defined and sets the progress along the plan; the lateral axis follows the same `tau`
//! (its reference is a function of the same plan), and its jump of `u` at the reset is reported
//! in [`Reset::lateral_u_jump`]. The lateral reference is periodic with the gait, so a lateral
//! root would pick an arbitrary phase.

use crate::error::ZmpError;
use crate::generator::AxisGenerator;
use crate::inverse::InverseSystem;
use crate::preview::PreviewGains;
use crate::reference::ReferenceTrack;
use crate::virtual_time::{preview_input, TauOutcome, TauSearch};
use crate::CartState;

/// How the auxiliary ZMP is realised.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuxConfig {
    /// Poles of the stabilised inverse system (eq. 23).
    pub poles: [f64; 3],
    /// `Some(threshold)`: reset the inverse systems and adjust tau (eq. 28) when `|uaux|` of an
    /// axis passes `threshold`. `None`: stabilised inverse only, never reset.
    pub tau_adjust: Option<f64>,
    /// Window searched forward from `tau` for `tau*` [s].
    pub tau_window: f64,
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
    /// A reset at the end of this cycle, if one happened.
    pub reset: Option<Reset>,
}

/// A reset of the inverse systems (eq. 24), with or without a jump of virtual time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reset {
    /// `tau[k+1] - (tau[k] + dt)`: the virtual time gained (0 without tau adjust or root).
    pub tau_jump: f64,
    /// Whether eq. (28) had a root in the window.
    pub root_found: bool,
    /// `gp_y(tau[k+1]) - u_y[k]`: the lateral internal-signal jump the shared tau leaves.
    pub lateral_u_jump: f64,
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
        if !(config.tau_window.is_finite() && config.tau_window >= 0.0) {
            return Err(ZmpError::InvalidParameter {
                name: "tau_window",
                reason: format!("must be finite and non-negative, got {}", config.tau_window),
            });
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

    /// Number of resets at which eq. (28) had no root in the window.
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
            if uaux.iter().any(|v| v.abs() > threshold) {
                self.inverse.iter_mut().for_each(InverseSystem::reset);
                self.resets += 1;
                let search = TauSearch {
                    window: self.config.tau_window,
                };
                let root_found = match search.find(&self.gains, &self.tracks[0], tau, u[0]) {
                    TauOutcome::Found(t) => {
                        next_tau = t;
                        true
                    }
                    TauOutcome::NoRoot => {
                        self.tau_failures += 1;
                        false
                    }
                };
                let lateral = preview_input(&self.gains, &self.tracks[1], next_tau) - u[1];
                reset = Some(Reset {
                    tau_jump: next_tau - (tau + dt),
                    root_found,
                    lateral_u_jump: lateral,
                });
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
