//! zmp-core (placeholder until the pattern generator lands).

/// Errors of the pattern generator.
#[derive(Debug, thiserror::Error)]
pub enum ZmpError {
    #[error("invalid parameter {name}: {reason}")]
    InvalidParameter { name: &'static str, reason: String },
}
