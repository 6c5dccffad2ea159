//! Preview-control gains of the pattern generator (eq. 4-12).

use nalgebra::{Matrix3, RowVector3, Vector3};

use crate::cart;
use crate::error::ZmpError;
use crate::params::PreviewParams;
use crate::riccati::{self, solve_dare};
use crate::transfer::TransferFunction;

/// Gains of the preview controller for one axis, computed once from [`PreviewParams`].
///
/// Holds the exact discretisation `(A0, b0, c)` (eq. 5), the stabilising Riccati solution `P`,
/// the state feedback `K` (eq. 8), the preview gains `f_1..f_N` (eq. 9), the remainder
/// `f_{N+1} + f_{N+2} + ...` of the infinite preview ([`PreviewGains::f_tail`]) and the closed
/// loop `A = A0 - b0 K` driven by the internal signal `u` (eq. 10-12).
#[derive(Debug, Clone, PartialEq)]
pub struct PreviewGains {
    params: PreviewParams,
    a0: Matrix3<f64>,
    b0: Vector3<f64>,
    c: RowVector3<f64>,
    p: Matrix3<f64>,
    k: RowVector3<f64>,
    a: Matrix3<f64>,
    f: Vec<f64>,
    /// `f_prefix[i] = f_1 + ... + f_i` (length `N + 1`), for clamped reference ends.
    f_prefix: Vec<f64>,
    /// `sum_{i > N} f_i`, in closed form.
    f_tail: f64,
}

impl PreviewGains {
    /// Validates `params`, discretises the cart-table, solves the Riccati equation and computes
    /// `K` (eq. 8) and `f_i` (eq. 9).
    pub fn new(params: &PreviewParams) -> Result<Self, ZmpError> {
        params.validate()?;
        let omega = params.omega();
        let (a0, b0) = cart::discretize(omega, params.dt);
        let c = cart::output_row();
        let p = solve_dare(&a0, &b0, &c, params.q, params.r)?;
        let denom = params.r + b0.dot(&(p * b0));
        let k = riccati::gain(&p, &a0, &b0, params.r);
        let a = a0 - b0 * k;
        let spectral_radius = riccati::spectral_radius(&a);
        if spectral_radius.is_nan() || spectral_radius >= 1.0 {
            return Err(ZmpError::UnstableClosedLoop { spectral_radius });
        }
        // f_i = (R + b0'P b0)^-1 b0' (A0 - b0 K)'^(i-1) c' Q (eq. 9), by the recurrence
        // v_1 = c'Q, v_{i+1} = A' v_i.
        let mut v = c.transpose() * params.q;
        let at = a.transpose();
        let mut f = Vec::with_capacity(params.horizon);
        let mut f_prefix = Vec::with_capacity(params.horizon + 1);
        f_prefix.push(0.0);
        let mut sum = 0.0;
        for _ in 0..params.horizon {
            let fi = b0.dot(&v) / denom;
            f.push(fi);
            sum += fi;
            f_prefix.push(sum);
            v = at * v;
        }
        // sum_{i > N} f_i = (R + b0'P b0)^-1 b0' (I - A')^-1 A'^N c'Q, and v = A'^N c'Q now;
        // I - A' is invertible as A is stable (checked above).
        let f_tail = (Matrix3::identity() - at)
            .lu()
            .solve(&v)
            .map_or(f64::NAN, |w| b0.dot(&w) / denom);
        if !(k
            .iter()
            .chain(f.iter())
            .chain([&f_tail])
            .all(|x| x.is_finite()))
        {
            return Err(ZmpError::NonFinite {
                what: "preview gains",
                t: None,
            });
        }
        Ok(Self {
            params: *params,
            a0,
            b0,
            c,
            p,
            k,
            a,
            f,
            f_prefix,
            f_tail,
        })
    }

    /// The parameters the gains were computed from.
    pub fn params(&self) -> &PreviewParams {
        &self.params
    }

    /// Discrete open-loop matrix `A0` (eq. 5).
    pub fn a0(&self) -> Matrix3<f64> {
        self.a0
    }

    /// Discrete input vector `b0` (eq. 5); also `b` of the closed loop (eq. 10).
    pub fn b0(&self) -> Vector3<f64> {
        self.b0
    }

    /// Output row `c = [0, 0, 1]` (eq. 5, 11).
    pub fn c(&self) -> RowVector3<f64> {
        self.c
    }

    /// Stabilising solution `P` of the Riccati equation (after eq. 9).
    pub fn riccati(&self) -> &Matrix3<f64> {
        &self.p
    }

    /// State feedback gain `K` (eq. 8).
    pub fn k(&self) -> RowVector3<f64> {
        self.k
    }

    /// Preview gains `f_1..f_N` (eq. 9); index `i - 1` holds `f_i`.
    pub fn f(&self) -> &[f64] {
        &self.f
    }

    /// Closed-loop matrix `A = A0 - b0 K` (eq. 10).
    pub fn a(&self) -> Matrix3<f64> {
        self.a
    }

    /// Transfer function `G(z) = c (zI - A)^-1 b` from `u` to `p` (eq. 16).
    pub fn transfer_function(&self) -> TransferFunction {
        TransferFunction::from_state_space(&self.a, &self.b0, &self.c)
    }

    /// The preview gains beyond the horizon, `f_{N+1} + f_{N+2} + ...` (eq. 9 summed to
    /// infinity): the weight of the reference held at its last previewed value
    /// `pref[k+N]` after the horizon in the preview input ([`crate::preview_input`]).
    ///
    /// All gains together weigh a standing state exactly: `f_1 + ... + f_N + f_tail = K [1, 0, 1]'`,
    /// so a pattern standing at any `x` with `pref = x` stays there. The truncated sum alone
    /// (the paper's eq. 12) falls short of `K [1, 0, 1]'` by 0.75 % for the table's `N = 320`:
    /// the pattern then settles at 99.25 % of a constant reference, an error that grows with the
    /// distance from the origin of the world frame (21 cm after 28 m of walking).
    pub fn f_tail(&self) -> f64 {
        self.f_tail
    }

    /// Partial sums `f_1 + ... + f_i` for `i = 0..=N`.
    pub(crate) fn f_prefix(&self) -> &[f64] {
        &self.f_prefix
    }
}
