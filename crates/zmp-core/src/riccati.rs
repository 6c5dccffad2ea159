//! Discrete algebraic Riccati equation of the preview controller (eq. 8).
//!
//! The output `p` does not see the pendulum modes `exp(+-w dt)` of the cart-table, so the
//! unstable mode is unobservable from the cost of eq. (6). Plain value iteration of the Riccati
//! recursion (and the structured doubling algorithm, which is value iteration at doubled
//! horizons) then converges to the *minimal* solution that leaves the pendulum unstabilised.
//! The paper's controller (eq. 16, double pole `exp(-w dt)`) is the *stabilising* solution.
//! It is computed in two stages:
//! 1. the structured doubling algorithm (SDA) on a slightly regularised problem (a tiny weight
//!    on every state makes the pair detectable), which yields a stabilising gain;
//! 2. Newton-Kleinman (Hewer) iterations on the true problem from that gain: each solves a
//!    Lyapunov equation exactly and converges quadratically to the stabilising solution.

use nalgebra::{Matrix3, RowVector3, SMatrix, SVector, Vector3};

use crate::error::ZmpError;

/// Relative residual accepted for the Riccati solution.
pub const RESIDUAL_TOLERANCE: f64 = 1e-9;
/// Maximum number of doubling steps and of Newton steps.
const MAX_ITERATIONS: usize = 100;
/// Regularising state weight of stage 1, relative to `Q + R`.
const REGULARISATION: f64 = 1e-6;

/// The stabilising solution `P` of
/// `P = A0'PA0 + c'Qc - A0'Pb0 (R + b0'Pb0)^-1 b0'PA0` (the Riccati equation after eq. 9).
///
/// Returns an error when an iteration fails or does not converge, the closed loop
/// `A0 - b0 K` is not stable, the relative residual `||P - rhs(P)||_F / ||P||_F` exceeds
/// [`RESIDUAL_TOLERANCE`], or a value is non-finite.
pub fn solve_dare(
    a0: &Matrix3<f64>,
    b0: &Vector3<f64>,
    c: &RowVector3<f64>,
    q: f64,
    r: f64,
) -> Result<Matrix3<f64>, ZmpError> {
    let qm = c.transpose() * c * q;
    let eps = REGULARISATION * (q + r);
    let p_reg = doubling(a0, b0, &(qm + Matrix3::identity() * eps), r)?;
    let mut k = gain(&p_reg, a0, b0, r);
    let mut p = p_reg;
    let mut iterations = 0;
    loop {
        iterations += 1;
        let acl = a0 - b0 * k;
        let rho = spectral_radius(&acl);
        if rho.is_nan() || rho >= 1.0 {
            return Err(ZmpError::UnstableClosedLoop {
                spectral_radius: rho,
            });
        }
        let p_next =
            lyapunov(&acl, &(qm + k.transpose() * k * r)).ok_or(ZmpError::RiccatiNotConverged {
                iterations,
                residual: f64::INFINITY,
            })?;
        let change = (p_next - p).norm() / p_next.norm();
        p = p_next;
        k = gain(&p, a0, b0, r);
        if change.is_nan() || change <= 1e-15 || iterations >= MAX_ITERATIONS {
            break;
        }
    }
    if !p.iter().all(|v| v.is_finite()) {
        return Err(ZmpError::NonFinite {
            what: "Riccati solution",
            t: None,
        });
    }
    let residual = relative_residual(&p, a0, b0, c, q, r);
    if residual.is_finite() && residual <= RESIDUAL_TOLERANCE {
        Ok(p)
    } else {
        Err(ZmpError::RiccatiNotConverged {
            iterations,
            residual,
        })
    }
}

/// `K = (R + b0'P b0)^-1 b0'P A0` (eq. 8).
pub fn gain(p: &Matrix3<f64>, a0: &Matrix3<f64>, b0: &Vector3<f64>, r: f64) -> RowVector3<f64> {
    let pb = p * b0;
    (a0.transpose() * pb).transpose() / (r + b0.dot(&pb))
}

/// Largest eigenvalue modulus.
pub fn spectral_radius(m: &Matrix3<f64>) -> f64 {
    m.complex_eigenvalues()
        .iter()
        .map(|z| z.norm())
        .fold(0.0, f64::max)
}

/// SDA (Chu, Fan, Lin 2005) for `X = A'X(I + G X)^-1 A + H`, `G = b b'/R`, `H = h`.
fn doubling(
    a0: &Matrix3<f64>,
    b0: &Vector3<f64>,
    h: &Matrix3<f64>,
    r: f64,
) -> Result<Matrix3<f64>, ZmpError> {
    let mut ak = *a0;
    let mut gk = b0 * b0.transpose() / r;
    let mut hk = *h;
    for iterations in 1..=MAX_ITERATIONS {
        let lu = (Matrix3::identity() + gk * hk).lu();
        let (Some(w_inv_a), Some(w_inv_g)) = (lu.solve(&ak), lu.solve(&gk)) else {
            break;
        };
        let h_next = symmetric(&(hk + ak.transpose() * hk * w_inv_a));
        gk = symmetric(&(gk + ak * w_inv_g * ak.transpose()));
        ak *= w_inv_a;
        let change = (h_next - hk).norm() / h_next.norm();
        hk = h_next;
        if !hk.iter().all(|v| v.is_finite()) {
            break;
        }
        if change.is_nan() || change <= f64::EPSILON {
            return Ok(hk);
        }
        if iterations == MAX_ITERATIONS {
            return Err(ZmpError::RiccatiNotConverged {
                iterations,
                residual: change,
            });
        }
    }
    Err(ZmpError::NonFinite {
        what: "Riccati doubling iterate",
        t: None,
    })
}

/// Solves `P = F' P F + W` through the 9x9 Kronecker system `(I - F' (x) F') vec(P) = vec(W)`.
fn lyapunov(f: &Matrix3<f64>, w: &Matrix3<f64>) -> Option<Matrix3<f64>> {
    let ft = f.transpose();
    let mut big = SMatrix::<f64, 9, 9>::identity();
    for col in 0..3 {
        for row in 0..3 {
            // (F' P F)[row, col] = sum_{k,l} F'[row, k] P[k, l] F'[col, l]
            for l in 0..3 {
                for k in 0..3 {
                    big[(col * 3 + row, l * 3 + k)] -= ft[(row, k)] * ft[(col, l)];
                }
            }
        }
    }
    let x = big
        .lu()
        .solve(&SVector::<f64, 9>::from_column_slice(w.as_slice()))?;
    Some(symmetric(&Matrix3::from_column_slice(x.as_slice())))
}

/// `||P - (A0'PA0 + c'Qc - A0'Pb0 (R + b0'Pb0)^-1 b0'PA0)||_F / ||P||_F`.
pub fn relative_residual(
    p: &Matrix3<f64>,
    a0: &Matrix3<f64>,
    b0: &Vector3<f64>,
    c: &RowVector3<f64>,
    q: f64,
    r: f64,
) -> f64 {
    let pb = p * b0;
    let denom = r + b0.dot(&pb);
    let ap_b = a0.transpose() * pb;
    let rhs = a0.transpose() * p * a0 + c.transpose() * c * q - ap_b * ap_b.transpose() / denom;
    (p - rhs).norm() / p.norm()
}

fn symmetric(m: &Matrix3<f64>) -> Matrix3<f64> {
    (m + m.transpose()) * 0.5
}
