//! Closed-loop pattern generator of one axis (eq. 10-11).

use nalgebra::{Matrix3, Vector3};

use crate::cart::CartState;
use crate::preview::PreviewGains;

/// The cart-table under the preview state feedback, driven by the internal signal `u`:
/// `s[k+1] = A s[k] + b u[k]`, `p[k] = c s[k]` (eq. 10-11).
///
/// [`AxisGenerator::step`] works on stack matrices only and never allocates.
#[derive(Debug, Clone, PartialEq)]
pub struct AxisGenerator {
    a: Matrix3<f64>,
    b: Vector3<f64>,
    s: Vector3<f64>,
}

impl AxisGenerator {
    /// A generator with the closed loop of `gains`, starting from `initial`.
    pub fn new(gains: &PreviewGains, initial: CartState) -> Self {
        Self {
            a: gains.a(),
            b: gains.b0(),
            s: initial.to_vector(),
        }
    }

    /// Current state `s[k]`; its `p` is the output `c s[k]` (eq. 11).
    pub fn state(&self) -> CartState {
        CartState::from_vector(&self.s)
    }

    /// Advances one sample with the internal signal `u[k]` (eq. 10).
    pub fn step(&mut self, u: f64) {
        self.s = self.a * self.s + self.b * u;
    }
}
