//! Inverse system of the pattern generator (eq. 20-22), its stabilisation by pole assignment
//! (eq. 23) and its reset (eq. 24).

use nalgebra::{Matrix3, RowVector3, Vector3};

use crate::error::ZmpError;
use crate::preview::PreviewGains;

/// Relative controllability measure below which pole placement is refused.
const CONTROLLABILITY_TOLERANCE: f64 = 1e-12;
/// Accepted mismatch between requested and realised characteristic-polynomial coefficients.
const PLACEMENT_TOLERANCE: f64 = 1e-7;

/// `G^INV(z)` in state space: turns the auxiliary ZMP `paux[k]` into the extra internal signal
/// `uaux[k]` so that `p[k+1] = pref[k+1] + paux[k]` (eq. 19-22), optionally stabilised by
/// `paux2 = paux + Kinv xinv` (eq. 23).
///
/// With `c1 = -(cb)^-1 c A`, `d1 = (cb)^-1`, `A1 = A + b c1`, `b1 = b d1`, one step is
/// `paux2 = paux + Kinv xinv; uaux = c1 xinv + d1 paux2; xinv <- A1 xinv + b1 paux2`.
/// The plain inverse (`Kinv = 0`) has the unstable eigenvalue `exp(w dt)` (Fig. 7).
#[derive(Debug, Clone, PartialEq)]
pub struct InverseSystem {
    a1: Matrix3<f64>,
    b1: Vector3<f64>,
    c1: RowVector3<f64>,
    d1: f64,
    kinv: RowVector3<f64>,
    /// Left eigenvector of the plain `A1` for its unstable eigenvalue, scaled to 1 on `x`.
    divergent: RowVector3<f64>,
    x: Vector3<f64>,
}

impl InverseSystem {
    /// The plain inverse system of eq. (20-22), state zero.
    pub fn plain(gains: &PreviewGains) -> Self {
        let a = gains.a();
        let b = gains.b0();
        let c = gains.c();
        let cb = c.dot(&b.transpose());
        let c1 = -(c * a) / cb;
        let d1 = 1.0 / cb;
        let a1 = a + b * c1;
        let omega = (gains.params().g / gains.params().zc).sqrt();
        Self {
            a1,
            b1: b * d1,
            c1,
            d1,
            kinv: RowVector3::zeros(),
            divergent: left_eigenvector(&a1, (omega * gains.params().dt).exp()),
            x: Vector3::zeros(),
        }
    }

    /// The inverse system stabilised by eq. (23): `Kinv` places the eigenvalues of
    /// `A1 + b1 Kinv` at `poles` (Ackermann's formula after a controllability check).
    ///
    /// Errors: a non-finite pole, a pole with `|z| >= 1`, an (almost) uncontrollable pair
    /// `(A1, b1)`, or a placement whose realised characteristic polynomial misses the request.
    pub fn stabilized(gains: &PreviewGains, poles: [f64; 3]) -> Result<Self, ZmpError> {
        for (index, &pole) in poles.iter().enumerate() {
            if !pole.is_finite() {
                return Err(ZmpError::NonFinite {
                    what: "inverse-system pole",
                    t: None,
                });
            }
            if pole.abs() >= 1.0 {
                return Err(ZmpError::PoleOutsideUnitCircle { index, pole });
            }
        }
        let mut inv = Self::plain(gains);
        inv.kinv = place_poles(&inv.a1, &inv.b1, poles)?;
        Ok(inv)
    }

    /// One sample: returns `uaux[k]` for the input `paux[k]` and advances `xinv` (eq. 22-23).
    pub fn step(&mut self, paux: f64) -> f64 {
        let paux2 = paux + self.kinv.tr_dot(&self.x);
        let uaux = self.c1.tr_dot(&self.x) + self.d1 * paux2;
        self.x = self.a1 * self.x + self.b1 * paux2;
        uaux
    }

    /// Adds `delta` to the next output `uaux` by moving the state along the output row
    /// `c1 + d1 Kinv`; the stabilised dynamics then let it decay. Used to keep the internal
    /// signal continuous when the reference is shifted in time under this axis.
    pub fn shift_output(&mut self, delta: f64) {
        let row = self.c1 + self.kinv * self.d1;
        let norm = row.norm_squared();
        if norm > 0.0 && delta.is_finite() {
            self.x += row.transpose() * (delta / norm);
        }
    }

    /// Reset of eq. (24): `xinv = 0`.
    pub fn reset(&mut self) {
        self.x = Vector3::zeros();
    }

    /// The divergent component of the state, `xi = v xinv` \[m\]: `v` is the left eigenvector
    /// of the plain inverse's `A1` for its unstable eigenvalue `exp(w dt)` (Fig. 7), scaled so
    /// that `xi = dx + dx' / w + e dp` (`e` small). `xinv` is the pattern's deviation
    /// `[dx, dx', dp]` caused by `paux` since the last reset, so `xi` is the deviation of the
    /// pattern's divergent (capture-point) component; without stabilisation it grows by
    /// `exp(w dt)` per sample, whatever the feedback does.
    pub fn divergent_component(&self) -> f64 {
        self.divergent.tr_dot(&self.x)
    }

    /// Current state `xinv`.
    pub fn state(&self) -> Vector3<f64> {
        self.x
    }

    /// `A1 = A + b c1` (eq. 22).
    pub fn a1(&self) -> Matrix3<f64> {
        self.a1
    }

    /// `b1 = b d1` (eq. 22).
    pub fn b1(&self) -> Vector3<f64> {
        self.b1
    }

    /// `c1 = -(cb)^-1 c A` (eq. 20).
    pub fn c1(&self) -> RowVector3<f64> {
        self.c1
    }

    /// `d1 = (cb)^-1` (eq. 20).
    pub fn d1(&self) -> f64 {
        self.d1
    }

    /// Stabilising feedback `Kinv` of eq. (23) (zero for the plain inverse).
    pub fn kinv(&self) -> RowVector3<f64> {
        self.kinv
    }
}

/// The left eigenvector `v` (`v A = lambda v`) of a 3 x 3 matrix with the simple eigenvalue
/// `lambda`, scaled to `v[0] = 1`: `v` is orthogonal to the columns of `A - lambda I`, which has
/// rank 2, so it is the cross product of its two most independent columns.
fn left_eigenvector(a: &Matrix3<f64>, lambda: f64) -> RowVector3<f64> {
    let n = a - Matrix3::identity() * lambda;
    let cols = [
        n.column(0).into_owned(),
        n.column(1).into_owned(),
        n.column(2).into_owned(),
    ];
    let mut best = Vector3::zeros();
    for (i, j) in [(0, 1), (0, 2), (1, 2)] {
        let v = cols[i].cross(&cols[j]);
        if v.norm() > best.norm() {
            best = v;
        }
    }
    if best[0] == 0.0 {
        RowVector3::zeros()
    } else {
        (best / best[0]).transpose()
    }
}

/// Ackermann's formula for `A + b k` with the characteristic polynomial
/// `(z - p1)(z - p2)(z - p3)`: `k = -e3' C^-1 phi(A)` with `C = [b, Ab, A^2 b]`.
fn place_poles(
    a: &Matrix3<f64>,
    b: &Vector3<f64>,
    poles: [f64; 3],
) -> Result<RowVector3<f64>, ZmpError> {
    let ab = a * b;
    let aab = a * ab;
    let ctrb = Matrix3::from_columns(&[*b, ab, aab]);
    let scale = b.norm() * ab.norm() * aab.norm();
    let measure = ctrb.determinant().abs() / scale;
    if measure.is_nan() || measure <= CONTROLLABILITY_TOLERANCE {
        return Err(ZmpError::PolePlacement {
            reason: format!(
                "(A1, b1) is not controllable (relative controllability determinant {measure:e})"
            ),
        });
    }
    let [p1, p2, p3] = poles;
    // phi(z) = z^3 + s2 z^2 + s1 z + s0
    let s2 = -(p1 + p2 + p3);
    let s1 = p1 * p2 + p1 * p3 + p2 * p3;
    let s0 = -p1 * p2 * p3;
    let eye = Matrix3::identity();
    let phi = a * a * a + a * a * s2 + a * s1 + eye * s0;
    let Some(row) = ctrb.transpose().lu().solve(&Vector3::new(0.0, 0.0, 1.0)) else {
        return Err(ZmpError::PolePlacement {
            reason: "controllability matrix is singular".into(),
        });
    };
    let k = -(row.transpose() * phi);
    // Check the realised characteristic polynomial against the request.
    let acl = a + b * k;
    let acl_sq = acl * acl;
    let got = [
        -acl.trace(),
        0.5 * (acl.trace().powi(2) - acl_sq.trace()),
        -acl.determinant(),
    ];
    let want = [s2, s1, s0];
    let mismatch = got
        .iter()
        .zip(want)
        .map(|(g, w)| (g - w).abs())
        .fold(0.0, f64::max);
    if mismatch.is_nan() || mismatch > PLACEMENT_TOLERANCE || !k.iter().all(|v| v.is_finite()) {
        return Err(ZmpError::PolePlacement {
            reason: format!(
                "realised characteristic polynomial misses the request by {mismatch:e}"
            ),
        });
    }
    Ok(k)
}
