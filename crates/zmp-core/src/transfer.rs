//! Zeros, poles and gain of a single-input single-output transfer function (eq. 16).

use nalgebra::{Matrix3, RowVector3, Vector3};
use num_complex::Complex64;

/// `G(z) = gain * prod(z - zeros) / prod(z - poles)`.
///
/// Zeros and poles are sorted by descending real part, then descending imaginary part, so the
/// order is deterministic.
#[derive(Debug, Clone, PartialEq)]
pub struct TransferFunction {
    /// Leading coefficient of the numerator (`c b` for a strictly proper 3rd-order system).
    pub gain: f64,
    /// Roots of the numerator.
    pub zeros: Vec<Complex64>,
    /// Roots of the denominator (eigenvalues of the system matrix).
    pub poles: Vec<Complex64>,
}

impl TransferFunction {
    /// `G(z) = c (zI - A)^-1 b` of a third-order system.
    ///
    /// Poles are the eigenvalues of `A`. The numerator is `c adj(zI - A) b`, which by
    /// Cayley-Hamilton equals `cb z^2 + c(A + a2 I)b z + c(A^2 + a2 A + a1 I)b` with
    /// `det(zI - A) = z^3 + a2 z^2 + a1 z + a0`; its leading coefficient `cb` is the gain.
    pub fn from_state_space(a: &Matrix3<f64>, b: &Vector3<f64>, c: &RowVector3<f64>) -> Self {
        let a2 = -a.trace();
        let a_sq = a * a;
        let a1 = 0.5 * (a.trace().powi(2) - a_sq.trace());
        let eye = Matrix3::identity();
        let n2 = c.dot(&b.transpose());
        let n1 = (c * (a + eye * a2) * b)[0];
        let n0 = (c * (a_sq + a * a2 + eye * a1) * b)[0];
        let mut zeros = quadratic_roots(n2, n1, n0);
        let mut poles: Vec<Complex64> = a.complex_eigenvalues().iter().copied().collect();
        sort_roots(&mut zeros);
        sort_roots(&mut poles);
        Self {
            gain: n2,
            zeros,
            poles,
        }
    }
}

/// Roots of `a z^2 + b z + c` (fewer if the leading coefficients vanish), computed without
/// cancellation.
fn quadratic_roots(a: f64, b: f64, c: f64) -> Vec<Complex64> {
    if a == 0.0 {
        return if b == 0.0 {
            Vec::new()
        } else {
            vec![Complex64::new(-c / b, 0.0)]
        };
    }
    let disc = b * b - 4.0 * a * c;
    if disc >= 0.0 {
        let q = -0.5 * (b + b.signum() * disc.sqrt());
        if q == 0.0 {
            return vec![Complex64::new(0.0, 0.0); 2];
        }
        vec![Complex64::new(q / a, 0.0), Complex64::new(c / q, 0.0)]
    } else {
        let re = -b / (2.0 * a);
        let im = (-disc).sqrt() / (2.0 * a.abs());
        vec![Complex64::new(re, im), Complex64::new(re, -im)]
    }
}

fn sort_roots(roots: &mut [Complex64]) {
    roots.sort_by(|x, y| y.re.total_cmp(&x.re).then(y.im.total_cmp(&x.im)));
}
