//! `sim config`: the effective walk configuration, and the loading of `--config`/`--set`
//! that every walking command shares.

use std::process::ExitCode;

use crate::cmd::cli::{ConfigArgs, ConfigFlags, VariantFlags};
use crate::config::{file, Variant, WalkConfig};
use crate::world::scene::RobotModel;
use crate::SimError;

impl ConfigFlags {
    /// The configuration of `--config` and `--set`, with `--steps` when given, validated.
    pub fn load(&self, steps: Option<usize>) -> Result<WalkConfig, SimError> {
        let mut config = file::load(self.config.as_deref(), &self.set)?;
        if let Some(steps) = steps {
            config.plan.steps = steps;
            if let Err(e) = config.validate() {
                return Err(SimError::flag("--steps", e.reason));
            }
        }
        Ok(config)
    }

    /// The robot model of `--model`.
    pub fn model(&self) -> RobotModel {
        self.model
            .clone()
            .map_or(RobotModel::Embedded, RobotModel::File)
    }
}

impl VariantFlags {
    /// The variant the flags select (clap rejects both flags together).
    pub fn variant(&self) -> Variant {
        if self.no_feedback {
            Variant::OpenLoop
        } else if self.no_tau_adjust {
            Variant::NoTau
        } else {
            Variant::Tau
        }
    }
}

/// Prints the effective configuration as TOML, with its short hash in a comment.
pub fn run(args: &ConfigArgs) -> Result<ExitCode, SimError> {
    let config = args.variant.variant().apply(args.config.load(None)?);
    println!(
        "# effective walk configuration, hash {}\n{}",
        file::short_hash(&config)?,
        file::to_toml(&config)?
    );
    Ok(ExitCode::SUCCESS)
}
