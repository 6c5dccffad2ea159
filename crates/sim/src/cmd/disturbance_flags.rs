//! The short flags of external force, shared by every walking command: `--push`,
//! `--external-force` and `--compensate`. Each sets keys of `[push]`, `[external_force]` or
//! `[force_compensation]` ([`crate::config::disturbance`]) after `--config` and `--set`; the other
//! keys of those sections (duration, point, profile, ...) keep their values, so `--set` can
//! refine them.
//!
//! `--push DIRECTION:SIZE[@WHEN]`:
//! - `DIRECTION`: `forward`, `backward`, `left`, `right`, `inward` or `outward`;
//! - `SIZE`: a change of CoM velocity in m/s (`0.3`, or `0.3m/s`), an impulse (`17Ns`) or a
//!   force (`170N`);
//! - `WHEN`: `stepK:F` (fraction `F` of the single support of step `K`), `stepK:ds` (the middle
//!   of the double support that ends step `K`) or `Ts` (`T` seconds after the controller
//!   starts, e.g. `2.5s`); without it, the configuration's trigger.
//!
//! Examples: `--push forward:0.3@step3:0.5`, `--push inward:0.15@step4:ds`,
//! `--push backward:170N@2.5s --set push.duration=0.05 --set push.point=chest`.
//!
//! `--external-force FX,FY`: a constant force \[N\] (world axes) from the controller's start,
//! e.g. `--external-force 50,0`. `--compensate known|estimated`: Section II.A on.

use crate::cmd::cli::ForceFlags;
use crate::config::{PushDirection, PushSize, PushTrigger, WalkConfig};
use crate::SimError;

/// A parsed `--push`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PushFlag {
    pub direction: PushDirection,
    pub sized_by: PushSize,
    pub magnitude: f64,
    pub when: Option<PushWhen>,
}

/// The `@WHEN` of a `--push`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum PushWhen {
    /// Fraction of the single support of a step.
    Single { step: usize, phase: f64 },
    /// The middle of the double support that ends a step.
    Double { step: usize },
    /// Seconds after the controller starts.
    Time(f64),
}

fn number(text: &str, what: &str) -> Result<f64, String> {
    text.trim()
        .parse::<f64>()
        .ok()
        .filter(|v| v.is_finite())
        .ok_or_else(|| format!("{what} {text:?} is not a number"))
}

/// Parses `DIRECTION:SIZE[@WHEN]` (see the module documentation); the error says what is
/// wrong.
pub fn parse_push(text: &str) -> Result<PushFlag, String> {
    let (head, when) = match text.split_once('@') {
        Some((h, w)) => (h, Some(w)),
        None => (text, None),
    };
    let (direction, size) = head
        .split_once(':')
        .ok_or_else(|| "expected DIRECTION:SIZE[@WHEN], e.g. forward:0.3@step3:0.5".to_owned())?;
    let direction = PushDirection::from_name(direction.trim()).ok_or_else(|| {
        format!(
            "unknown direction {direction:?} (known: {})",
            PushDirection::ALL.map(PushDirection::name).join(", ")
        )
    })?;
    let size = size.trim();
    let (sized_by, value) = if let Some(v) = size.strip_suffix("m/s") {
        (PushSize::DeltaV, v)
    } else if let Some(v) = size.strip_suffix("Ns") {
        (PushSize::Impulse, v)
    } else if let Some(v) = size.strip_suffix('N') {
        (PushSize::Force, v)
    } else {
        (PushSize::DeltaV, size)
    };
    let magnitude = number(value, "size")?;
    let when = when.map(parse_when).transpose()?;
    Ok(PushFlag {
        direction,
        sized_by,
        magnitude,
        when,
    })
}

fn parse_when(text: &str) -> Result<PushWhen, String> {
    let text = text.trim();
    if let Some(rest) = text.strip_prefix("step") {
        let (step, phase) = rest
            .split_once(':')
            .ok_or_else(|| format!("expected stepK:F or stepK:ds, got {text:?}"))?;
        let step = step
            .trim()
            .parse::<usize>()
            .map_err(|_| format!("step {step:?} is not a whole number"))?;
        return Ok(match phase.trim() {
            "ds" => PushWhen::Double { step },
            f => PushWhen::Single {
                step,
                phase: number(f, "phase")?,
            },
        });
    }
    if let Some(t) = text.strip_suffix('s') {
        return Ok(PushWhen::Time(number(t, "time")?));
    }
    Err(format!(
        "expected stepK:F, stepK:ds or a time Ts after @, got {text:?}"
    ))
}

/// Parses `FX,FY` \[N\].
pub fn parse_force(text: &str) -> Result<[f64; 2], String> {
    let (x, y) = text
        .split_once(',')
        .ok_or_else(|| "expected FX,FY in newtons, e.g. 50,0".to_owned())?;
    Ok([number(x, "fx")?, number(y, "fy")?])
}

impl ForceFlags {
    /// `config` with the flags applied, validated; errors name the flag (exit status 2).
    pub fn apply(&self, mut config: WalkConfig) -> Result<WalkConfig, SimError> {
        if let Some(text) = self.push.as_deref() {
            let p = parse_push(text).map_err(|e| SimError::flag("--push", e))?;
            let push = &mut config.push;
            push.enabled = true;
            push.direction = p.direction;
            push.sized_by = p.sized_by;
            push.magnitude = p.magnitude;
            match p.when {
                None => {}
                Some(PushWhen::Single { step, phase }) => {
                    push.trigger = PushTrigger::Phase;
                    push.step = step;
                    push.phase = phase;
                    push.double_support = false;
                }
                Some(PushWhen::Double { step }) => {
                    push.trigger = PushTrigger::Phase;
                    push.step = step;
                    push.double_support = true;
                }
                Some(PushWhen::Time(t)) => {
                    push.trigger = PushTrigger::Time;
                    push.time = t;
                }
            }
        }
        if let Some(text) = self.external_force.as_deref() {
            let f = parse_force(text).map_err(|e| SimError::flag("--external-force", e))?;
            config.external_force.enabled = true;
            config.external_force.force = f;
        }
        if let Some(mode) = self.compensate {
            config.force_compensation.enabled = true;
            config.force_compensation.mode = mode;
        }
        if let Err(e) = config.validate() {
            let flag = match e.key.split('.').next() {
                Some("push") if self.push.is_some() => "--push",
                Some("external_force") if self.external_force.is_some() => "--external-force",
                _ => return Err(SimError::flag(e.key, e.reason)),
            };
            return Err(SimError::flag(flag, format!("{}: {}", e.key, e.reason)));
        }
        Ok(config)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::CompensationMode;

    #[test]
    fn push_flags_parse() {
        let p = parse_push("forward:0.3@step3:0.5").unwrap();
        assert_eq!(p.direction, PushDirection::Forward);
        assert_eq!((p.sized_by, p.magnitude), (PushSize::DeltaV, 0.3));
        assert_eq!(
            p.when,
            Some(PushWhen::Single {
                step: 3,
                phase: 0.5
            })
        );
        let p = parse_push("inward:17Ns@step4:ds").unwrap();
        assert_eq!((p.sized_by, p.magnitude), (PushSize::Impulse, 17.0));
        assert_eq!(p.when, Some(PushWhen::Double { step: 4 }));
        let p = parse_push("backward:170N@2.5s").unwrap();
        assert_eq!((p.sized_by, p.magnitude), (PushSize::Force, 170.0));
        assert_eq!(p.when, Some(PushWhen::Time(2.5)));
        let p = parse_push("outward:0.15m/s").unwrap();
        assert_eq!((p.sized_by, p.when), (PushSize::DeltaV, None));
        for bad in [
            "forward",
            "sideways:0.3",
            "forward:fast",
            "forward:0.3@3:0.5",
            "forward:0.3@stepx:0.5",
            "forward:0.3@step3",
            "forward:0.3@soon",
            "forward:nan",
        ] {
            assert!(parse_push(bad).is_err(), "{bad}");
        }
        assert_eq!(parse_force("50,-30").unwrap(), [50.0, -30.0]);
        assert!(parse_force("50").is_err());
    }

    #[test]
    fn flags_set_their_keys_and_range_errors_name_the_flag() {
        let flags = ForceFlags {
            push: Some("inward:0.15@step4:ds".into()),
            external_force: Some("0,30".into()),
            compensate: Some(CompensationMode::Known),
        };
        let c = flags.apply(WalkConfig::default()).unwrap();
        assert!(c.push.enabled && c.push.double_support && c.push.step == 4);
        assert_eq!(c.push.direction, PushDirection::Inward);
        assert_eq!(c.external_force.force, [0.0, 30.0]);
        assert!(c.force_compensation.enabled);
        let too_late = ForceFlags {
            push: Some("forward:0.3@step11:0.5".into()),
            ..ForceFlags::default()
        };
        let e = too_late
            .apply(WalkConfig::default())
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "--push: push.step: must be in [1, plan.steps = 10], got 11"
        );
        let huge = ForceFlags {
            external_force: Some("5000,0".into()),
            ..ForceFlags::default()
        };
        let e = huge.apply(WalkConfig::default()).unwrap_err().to_string();
        assert!(
            e.starts_with("--external-force: external_force.force: "),
            "{e}"
        );
    }
}
