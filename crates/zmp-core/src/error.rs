//! Typed errors of the pattern generator.

/// Everything that can go wrong while building or running the pattern generator.
///
/// Bad numbers (non-finite or out-of-range inputs) are reported here instead of panicking.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ZmpError {
    /// A configuration value is out of its admissible range; `name` is the field.
    #[error("invalid parameter {name}: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Why it is rejected, with its value.
        reason: String,
    },
    /// The Riccati equation of eq. (8) could not be solved to the required accuracy.
    #[error(
        "Riccati equation not solved: relative residual {residual:e} after {iterations} iterations"
    )]
    RiccatiNotConverged {
        /// Iterations done.
        iterations: usize,
        /// Relative residual reached.
        residual: f64,
    },
    /// The Riccati solution does not stabilise the cart-table (closed loop of eq. 10).
    #[error(
        "no stabilising preview controller for these g, zc, dt, q, r: the closed loop \
         A = A0 - b0 K has spectral radius {spectral_radius} (raise q / r)"
    )]
    UnstableClosedLoop {
        /// Spectral radius of `A0 - b0 K`.
        spectral_radius: f64,
    },
    /// A requested pole of the stabilised inverse system (eq. 23) is not strictly inside the
    /// unit circle.
    #[error(
        "pole {index} = {pole} of the stabilised inverse system is not inside the unit circle"
    )]
    PoleOutsideUnitCircle {
        /// Index of the pole in the request.
        index: usize,
        /// The pole.
        pole: f64,
    },
    /// Pole assignment for eq. (23) failed (uncontrollable pair or numerically unreliable).
    #[error("pole placement failed: {reason}")]
    PolePlacement {
        /// What failed.
        reason: String,
    },
    /// A value became NaN or infinite; `what` names it and `t` is the time if known.
    #[error("non-finite value of {what}{}", t.map(|t| format!(" at t = {t}")).unwrap_or_default())]
    NonFinite {
        /// The value.
        what: &'static str,
        /// The time, if known.
        t: Option<f64>,
    },
}

/// Helper: an [`ZmpError::InvalidParameter`] with a formatted reason.
pub(crate) fn invalid(name: &'static str, reason: impl Into<String>) -> ZmpError {
    ZmpError::InvalidParameter {
        name,
        reason: reason.into(),
    }
}

/// Helper: checks that `value` is finite, naming the field otherwise.
pub(crate) fn finite(name: &'static str, value: f64) -> Result<f64, ZmpError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(invalid(name, format!("must be finite, got {value}")))
    }
}

/// Helper: checks that `value` is finite and strictly positive.
pub(crate) fn positive(name: &'static str, value: f64) -> Result<f64, ZmpError> {
    finite(name, value)?;
    if value > 0.0 {
        Ok(value)
    } else {
        Err(invalid(name, format!("must be > 0, got {value}")))
    }
}

/// Helper: checks that `value` is finite and not negative.
pub(crate) fn non_negative(name: &'static str, value: f64) -> Result<f64, ZmpError> {
    finite(name, value)?;
    if value >= 0.0 {
        Ok(value)
    } else {
        Err(invalid(name, format!("must be >= 0, got {value}")))
    }
}
