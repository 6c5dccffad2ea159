//! `sim pattern`: placeholder until the offline runner lands.

use crate::{cli::PatternArgs, SimError};

pub fn run(_args: &PatternArgs) -> Result<(), SimError> {
    Err(SimError::Failed(
        "sim pattern is not implemented yet".into(),
    ))
}
