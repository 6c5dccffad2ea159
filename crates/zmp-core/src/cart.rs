//! The cart-table model of one axis (eq. 2-5): state and exact discretisation.

use nalgebra::{Matrix3, RowVector3, Vector3};

/// State `s = [x, x', p]` of one axis of the cart-table model (eq. 4).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CartState {
    /// CoM position `x` \[m\].
    pub x: f64,
    /// CoM velocity `x'` [m/s].
    pub xd: f64,
    /// ZMP (cart position) `p` \[m\].
    pub p: f64,
}

impl CartState {
    /// The state as the column vector `[x, x', p]`.
    pub fn to_vector(self) -> Vector3<f64> {
        Vector3::new(self.x, self.xd, self.p)
    }

    /// The state from the column vector `[x, x', p]`.
    pub fn from_vector(s: &Vector3<f64>) -> Self {
        Self {
            x: s[0],
            xd: s[1],
            p: s[2],
        }
    }
}

/// Continuous-time system matrices `(Ac, bc)` of eq. (4) for `w^2 = g / z_h`.
pub fn continuous(omega: f64) -> (Matrix3<f64>, Vector3<f64>) {
    let w2 = omega * omega;
    let ac = Matrix3::new(0.0, 1.0, 0.0, w2, 0.0, -w2, 0.0, 0.0, 0.0);
    (ac, Vector3::new(0.0, 0.0, 1.0))
}

/// Output row `c = [0, 0, 1]` (eq. 4, 11): the ZMP is the cart position.
pub fn output_row() -> RowVector3<f64> {
    RowVector3::new(0.0, 0.0, 1.0)
}

/// Exact zero-order-hold discretisation `(A0, b0)` of eq. (4) with sampling time `dt` (eq. 5).
///
/// With the cart speed `v` held over a sample, `p` moves linearly and `x - p` evolves with
/// `cosh`/`sinh` of `w dt`, which gives the closed form used here (no Euler approximation:
/// eq. 16 is only reproduced by the exact discretisation).
pub fn discretize(omega: f64, dt: f64) -> (Matrix3<f64>, Vector3<f64>) {
    let wt = omega * dt;
    let ch = wt.cosh();
    let sh = wt.sinh();
    // 1 - cosh(y) = -2 sinh^2(y/2), free of cancellation for small y.
    let one_minus_ch = -2.0 * (0.5 * wt).sinh().powi(2);
    let a0 = Matrix3::new(
        ch,
        sh / omega,
        one_minus_ch,
        omega * sh,
        ch,
        -omega * sh,
        0.0,
        0.0,
        1.0,
    );
    let b0 = Vector3::new(-sinh_minus_identity(wt) / omega, one_minus_ch, dt);
    (a0, b0)
}

/// `sinh(y) - y`, by its Taylor series for small `|y|` to avoid cancellation.
fn sinh_minus_identity(y: f64) -> f64 {
    if y.abs() >= 1.0 {
        return y.sinh() - y;
    }
    let y2 = y * y;
    let mut term = y * y2 / 6.0;
    let mut sum = 0.0f64;
    let mut n = 3.0;
    while term.abs() > f64::EPSILON * sum.abs() * 0.25 && n < 60.0 {
        sum += term;
        term *= y2 / ((n + 1.0) * (n + 2.0));
        n += 2.0;
    }
    sum + term
}
