//! `sim config`: the effective walk configuration, and the loading of `--config`/`--set`
//! that every walking command shares.

use std::io::Write;
use std::process::ExitCode;

use crate::cmd::cli::{ConfigArgs, ConfigFlags, VariantFlags};
use crate::cmd::signals;
use crate::config::{
    file, ConfigError, InverseMode, NoRootPolicy, TauAdjustConfig, Trigger, Variant, WalkConfig,
};
use crate::world::scene::RobotModel;
use crate::SimError;
use zmp_core::PreviewGains;

impl ConfigFlags {
    /// The configuration of `--config` and `--set`, with `--steps` when given, validated; and
    /// the check that `--model`, when given, is a regular file (a device such as `/dev/zero`
    /// or a FIFO would be read without end).
    pub fn load(&self, steps: Option<usize>) -> Result<WalkConfig, SimError> {
        if let Some(path) = &self.model {
            let meta = std::fs::metadata(path).map_err(|source| SimError::Io {
                path: path.clone(),
                source,
            })?;
            if !meta.is_file() {
                return Err(SimError::flag(
                    "--model",
                    format!("{} is not a regular file", path.display()),
                ));
            }
        }
        let mut config = file::load(self.config.as_deref(), &self.set)?;
        if let Some(steps) = steps {
            config.plan.steps = steps;
            if let Err(e) = config.validate() {
                let reason = match e.key.as_str() {
                    "plan.steps" => e.reason,
                    key => format!("{key}: {}", e.reason),
                };
                return Err(SimError::flag("--steps", reason));
            }
        }
        self.check_preview(&config)?;
        Ok(config)
    }

    /// The keys of `[preview]` can each be in range and still admit no stabilising preview
    /// controller (a tiny `q / r`): the gains are computed once here, and a failure is named
    /// where `[preview]` was set (the last `--set preview.*`, else the `--config` file).
    fn check_preview(&self, config: &WalkConfig) -> Result<(), SimError> {
        let Err(e) = PreviewGains::new(&config.preview) else {
            return Ok(());
        };
        let reason = e.to_string();
        if let Some(o) = self
            .set
            .iter()
            .rev()
            .find(|o| o.trim().starts_with("preview."))
        {
            return Err(ConfigError::Override {
                key: o.clone(),
                reason,
            }
            .into());
        }
        Err(match &self.config {
            Some(path) => SimError::InputFile {
                path: path.clone(),
                location: "[preview]".into(),
                reason,
            },
            None => SimError::Zmp(e),
        })
    }

    /// Warnings for the `--set` overrides that have no effect in `effective` (the
    /// configuration with `variant` applied): a key of a section that is switched off, a
    /// switch that the variant sets, the poles of a plain inverse, a key of a reset policy
    /// that does not use it, or the eq. (28) keys of resets without the time shift.
    pub fn ineffective_overrides(&self, effective: &WalkConfig, variant: Variant) -> Vec<String> {
        // The flag of the variant that switched `section` off.
        let by_variant = |section: &str| match (variant, section) {
            (Variant::OpenLoop, "feedback" | "tau_adjust") => " (--no-feedback)",
            (Variant::NoTau, "tau_adjust") => " (--no-tau-adjust)",
            _ => "",
        };
        // The keys the variant sets ([`Variant::apply`]), and its flag.
        let (set_by_variant, flag): (&[&str], &str) = match variant {
            Variant::Tau => (&[], ""),
            Variant::NoTimeShift => (&["tau_adjust.time_shift"], "--no-time-shift"),
            Variant::NoTau => (&["tau_adjust.enabled", "inverse.mode"], "--no-tau-adjust"),
            Variant::OpenLoop => (&["feedback.enabled", "tau_adjust.enabled"], "--no-feedback"),
        };
        let mut warnings = Vec::new();
        for text in &self.set {
            let Ok((key, value)) = file::split_override(text) else {
                continue;
            };
            let (section, name) = key.split_once('.').unwrap_or((&key, ""));
            let on = match section {
                "feedback" | "inverse" => effective.feedback.enabled,
                "support_polygon" => {
                    effective.feedback.enabled && effective.support_polygon.enabled
                }
                "late_foot" => effective.feedback.enabled && effective.late_foot.enabled,
                "tau_adjust" => effective.tau_adjust.enabled,
                "zmp_filter" => effective.zmp_filter.enabled,
                "touchdown" => effective.touchdown.enabled,
                "placement" => effective.placement.enabled,
                "compliance" => effective.compliance.enabled,
                "push" => effective.push.enabled,
                "external_force" => effective.external_force.enabled,
                "force_compensation" => effective.force_compensation.enabled,
                _ => true,
            };
            // `inverse` turns the feedback's paux into uaux: off with the feedback; the support
            // polygon's correction is part of paux, so off with the feedback too.
            let switch = if section == "inverse"
                || (matches!(section, "support_polygon" | "late_foot")
                    && !effective.feedback.enabled)
            {
                "feedback"
            } else {
                section
            };
            if set_by_variant.contains(&key.as_str()) {
                warnings.push(format!(
                    "--set {key}={value} has no effect: the variant ({flag}) sets [{section}].{name}"
                ));
            } else if !on && name != "enabled" {
                warnings.push(format!(
                    "--set {key}={value} has no effect: [{switch}] is off{}",
                    by_variant(switch)
                ));
            } else if key == "inverse.poles" && effective.inverse.mode == InverseMode::Plain {
                warnings.push(format!(
                    "--set {key}={value} has no effect: [inverse].mode is plain"
                ));
            } else if let Some(why) = unused_by_policy(&key, &effective.tau_adjust) {
                warnings.push(format!("--set {key}={value} has no effect: {why}"));
            } else if !effective.tau_adjust.time_shift
                && matches!(
                    key.as_str(),
                    "tau_adjust.no_root"
                        | "tau_adjust.deadline"
                        | "tau_adjust.tolerance"
                        | "tau_adjust.window_forward"
                        | "tau_adjust.window_backward"
                )
            {
                warnings.push(format!(
                    "--set {key}={value} has no effect: virtual time is not shifted ([tau_adjust].time_shift is false)"
                ));
            }
        }
        warnings
    }

    /// The robot model of `--model`.
    pub fn model(&self) -> RobotModel {
        self.model
            .clone()
            .map_or(RobotModel::Embedded, RobotModel::File)
    }
}

/// Why a `[tau_adjust]` key plays no part in the reset policy `t`, if it does not.
fn unused_by_policy(key: &str, t: &TauAdjustConfig) -> Option<&'static str> {
    let periodic = t.trigger == Trigger::Periodic;
    match key {
        "tau_adjust.threshold" if periodic => Some("[tau_adjust].trigger is periodic"),
        "tau_adjust.period" if !periodic => Some("[tau_adjust].trigger is not periodic"),
        "tau_adjust.deadline" if t.no_root != NoRootPolicy::Defer => {
            Some("[tau_adjust].no_root is not defer")
        }
        _ => None,
    }
}

impl VariantFlags {
    /// The variant the flags select (clap rejects two flags together).
    pub fn variant(&self) -> Variant {
        if self.no_feedback {
            Variant::OpenLoop
        } else if self.no_tau_adjust {
            Variant::NoTau
        } else if self.no_time_shift {
            Variant::NoTimeShift
        } else {
            Variant::Tau
        }
    }
}

/// Prints the effective configuration as TOML, with its short hash in a comment. SIGINT,
/// SIGTERM and SIGHUP end the command within [`signals::POLL`] with exit status 128 + N, also
/// while the output waits for a reader ([`signals::run_interruptible`]).
pub fn run(args: &ConfigArgs) -> Result<ExitCode, SimError> {
    let args = args.clone();
    signals::run_interruptible(move |_| print_config(&args))
}

/// The work of [`run`].
fn print_config(args: &ConfigArgs) -> Result<ExitCode, SimError> {
    let variant = args.variant.variant();
    let config = variant.apply(args.forces.apply(args.config.load(None)?)?);
    if args.config.model.is_some() {
        eprintln!("warning: --model has no effect on `sim config` (the model is not part of the configuration)");
    }
    for warning in args.config.ineffective_overrides(&config, variant) {
        eprintln!("warning: {warning}");
    }
    let text = format!(
        "# effective walk configuration, hash {}\n{}\n",
        file::short_hash(&config)?,
        file::to_toml(&config)?
    );
    let mut stdout = std::io::stdout().lock();
    stdout
        .write_all(text.as_bytes())
        .and_then(|()| stdout.flush())
        .map_err(|source| SimError::Io {
            path: "stdout".into(),
            source,
        })?;
    Ok(ExitCode::SUCCESS)
}
