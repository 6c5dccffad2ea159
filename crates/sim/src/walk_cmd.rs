//! The default command: placeholder until the simulation lands.

use std::process::ExitCode;

use crate::{cli::WalkArgs, SimError};

pub fn run(_args: &WalkArgs) -> Result<ExitCode, SimError> {
    Err(SimError::Failed(
        "the simulation is not implemented yet".into(),
    ))
}
