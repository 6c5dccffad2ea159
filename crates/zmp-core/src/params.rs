//! Parameters of the preview controller (Section III.A, the table after eq. 9).

use crate::error::{invalid, positive, ZmpError};

/// Largest preview horizon `N` \[samples\] (the paper's 320 is 1.6 s at 5 ms; 4000 is 20 s at
/// 5 ms). The gains, and the work of every sample, grow with `N`.
pub const MAX_HORIZON: usize = 4000;

/// Physical and controller parameters of one axis of the preview pattern generator.
///
/// The defaults are the paper's table: `g = 9.8`, `zc = 0.8`, `dt = 0.005`, `Q = 1`,
/// `R = 1e-10`, `N = 320` (1.6 s of preview).
///
/// Note on eq. (16): the third pole 0.8539 printed in the paper is obtained with `Q/R = 1e3`
/// (e.g. `R = 1e-3`); with the table's `R = 1e-10` it is about 4e-6. The zeros and the double
/// pole do not depend on `R`. `R = 1e-10` stays the default because it tracks the reference ZMP
/// to millimetres, whereas `R = 1e-3` leaves centimetres of error.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(deny_unknown_fields, default))]
pub struct PreviewParams {
    /// Gravity acceleration `g` [m/s^2] (eq. 2).
    pub g: f64,
    /// CoM height `z_h` \[m\] (eq. 2).
    pub zc: f64,
    /// Sampling time `dt` \[s\] (eq. 5).
    pub dt: f64,
    /// Weight `Q` of the ZMP tracking error in the cost of eq. (6).
    pub q: f64,
    /// Weight `R` of the input (cart speed) in the cost of eq. (6).
    pub r: f64,
    /// Number `N` of previewed samples (eq. 7, 12).
    pub horizon: usize,
}

impl Default for PreviewParams {
    fn default() -> Self {
        Self {
            g: 9.8,
            zc: 0.8,
            dt: 0.005,
            q: 1.0,
            r: 1e-10,
            horizon: 320,
        }
    }
}

impl PreviewParams {
    /// Checks every field; the error names the first offending one.
    ///
    /// `g`, `zc`, `dt`, `q` and `r` must be finite and `> 0`, `1 <= horizon <=`
    /// [`MAX_HORIZON`]. `Q = 0` is refused: the cost of eq. (6) would weigh only the input, and
    /// the Riccati equation then has no solution that stabilises the cart-table (its pole at 1,
    /// the ZMP integrator, is not seen by the cost).
    pub fn validate(&self) -> Result<(), ZmpError> {
        positive("g", self.g)?;
        positive("zc", self.zc)?;
        positive("dt", self.dt)?;
        positive("q", self.q)?;
        positive("r", self.r)?;
        if !(1..=MAX_HORIZON).contains(&self.horizon) {
            return Err(invalid(
                "horizon",
                format!("must be in [1, {MAX_HORIZON}], got {}", self.horizon),
            ));
        }
        Ok(())
    }

    /// Natural frequency `w = sqrt(g / z_h)` of the linear inverted pendulum (eq. 2).
    pub fn omega(&self) -> f64 {
        (self.g / self.zc).sqrt()
    }
}
