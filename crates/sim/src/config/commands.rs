//! Velocity command files (`sim --commands FILE`, docs/footsteps.md#velocity-commands): timed
//! `(vx, vy, yaw_rate)` commands within documented limits, checked before the walk; the
//! online planner that turns them into footsteps is [`crate::control::steering`].

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::config::ConfigError;
use crate::input::InputError;
use crate::toml_input;

/// Forward speed limits `[min, max]` \[m/s\].
pub const VX: [f64; 2] = [-0.1, 0.375];
/// Largest `|vy|` \[m/s\].
pub const VY: f64 = 0.1;
/// Largest `|yaw_rate|` \[rad/s\].
pub const YAW_RATE: f64 = 0.35;
/// Largest timeout of a command stream \[s\].
pub const MAX_TIMEOUT: f64 = 10.0;
/// Latest `end` of a command script \[s\].
pub const MAX_END: f64 = 1e5;

/// A velocity command in the robot's frame: forward `vx` \[m/s\], to the left `vy` \[m/s\],
/// `yaw_rate` counter-clockwise \[rad/s\].
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VelocityCommand {
    #[serde(default)]
    pub vx: f64,
    #[serde(default)]
    pub vy: f64,
    #[serde(default)]
    pub yaw_rate: f64,
}

impl VelocityCommand {
    /// The command within the limits ([`VX`], [`VY`], [`YAW_RATE`]), a non-finite value as 0;
    /// `true` if anything was changed.
    pub fn clamped(self) -> (VelocityCommand, bool) {
        let clamp = |v: f64, lo: f64, hi: f64| if v.is_finite() { v.clamp(lo, hi) } else { 0.0 };
        let c = VelocityCommand {
            vx: clamp(self.vx, VX[0], VX[1]),
            vy: clamp(self.vy, -VY, VY),
            yaw_rate: clamp(self.yaw_rate, -YAW_RATE, YAW_RATE),
        };
        (c, c != self)
    }

    /// The first key out of its limits and why, if any.
    pub fn check(&self) -> Result<(), (&'static str, String)> {
        for (key, v, lo, hi) in [
            ("vx", self.vx, VX[0], VX[1]),
            ("vy", self.vy, -VY, VY),
            ("yaw_rate", self.yaw_rate, -YAW_RATE, YAW_RATE),
        ] {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err((key, format!("must be in [{lo}, {hi}], got {v}")));
            }
        }
        Ok(())
    }
}

/// One command of a file, in force from `t` until the next one (the last until `end`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimedCommand {
    /// Time since the controller started \[s\].
    pub t: f64,
    #[serde(default)]
    pub vx: f64,
    #[serde(default)]
    pub vy: f64,
    #[serde(default)]
    pub yaw_rate: f64,
}

impl TimedCommand {
    /// The command.
    pub fn command(&self) -> VelocityCommand {
        VelocityCommand {
            vx: self.vx,
            vy: self.vy,
            yaw_rate: self.yaw_rate,
        }
    }
}

/// A file of timed commands (`sim --commands FILE`, docs/footsteps.md#velocity-commands).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CommandScript {
    /// How long the walk goes on without a command before it stops \[s\], (0, 10].
    pub timeout: f64,
    /// The stream stops at this time \[s\] (then the timeout stops the walk).
    pub end: f64,
    /// The commands, in increasing `t`, each within the limits.
    pub commands: Vec<TimedCommand>,
}

impl CommandScript {
    /// The first bad key (`timeout`, `end`, `commands[i].key`) and why, if any.
    pub fn check(&self) -> Result<(), (String, String)> {
        if !(self.timeout > 0.0 && self.timeout <= MAX_TIMEOUT) {
            return Err((
                "timeout".into(),
                format!("must be in (0, {MAX_TIMEOUT}] s, got {}", self.timeout),
            ));
        }
        if !(self.end.is_finite() && self.end >= 0.0 && self.end <= MAX_END) {
            return Err((
                "end".into(),
                format!("must be in [0, 1e5] s, got {}", self.end),
            ));
        }
        let mut last = f64::NEG_INFINITY;
        for (i, c) in self.commands.iter().enumerate() {
            if !(c.t.is_finite() && c.t >= 0.0 && c.t > last && c.t <= self.end) {
                return Err((
                    format!("commands[{i}].t"),
                    format!("must increase, within [0, end], got {}", c.t),
                ));
            }
            last = c.t;
            c.command()
                .check()
                .map_err(|(key, reason)| (format!("commands[{i}].{key}"), reason))?;
        }
        Ok(())
    }
}

/// Reads and checks the command file `path` (JSON if it ends in `.json`, TOML otherwise).
pub fn load(path: &Path) -> Result<CommandScript, ConfigError> {
    let text = toml_input::read(path)?;
    let bad = |location: String, reason: String| {
        ConfigError::from(InputError::InputFile {
            path: path.to_owned(),
            location,
            reason,
        })
    };
    let script: CommandScript = if path.extension().is_some_and(|e| e == "json") {
        serde_json::from_str(&text).map_err(|e| {
            bad(
                format!("line {}", e.line()),
                toml_input::one_line(&e.to_string()),
            )
        })?
    } else {
        toml::from_str(&text).map_err(|e| toml_input::syntax_error(path, &text, &e))?
    };
    script.check().map_err(|(key, reason)| bad(key, reason))?;
    Ok(script)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn commands_out_of_the_limits_are_clamped_and_refused_in_files() {
        let c = VelocityCommand {
            vx: 1.0,
            vy: f64::NAN,
            yaw_rate: -1.0,
        };
        let (k, changed) = c.clamped();
        assert!(changed);
        assert_eq!((k.vx, k.vy, k.yaw_rate), (0.375, 0.0, -0.35));
        assert_eq!(c.check().unwrap_err().0, "vx");
    }

    #[test]
    fn a_file_out_of_order_or_out_of_limits_names_the_command_and_the_key() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.toml");
        let head = "timeout = 0.5\nend = 10.0\n";
        for (body, want) in [
            (
                "[[commands]]\nt = 1.0\nvx = 0.2\n[[commands]]\nt = 0.5\n",
                "commands[1].t",
            ),
            (
                "[[commands]]\nt = 0.0\nyaw_rate = 0.5\n",
                "commands[0].yaw_rate",
            ),
        ] {
            std::fs::write(&path, format!("{head}{body}")).unwrap();
            let e = load(&path).unwrap_err().to_string();
            assert!(e.contains(&format!("c.toml: {want}: ")), "{e}");
        }
        std::fs::write(&path, format!("{head}[[commands]]\nt = 0.0\nvx = 0.2\n")).unwrap();
        assert_eq!(load(&path).unwrap().commands[0].vx, 0.2);
    }
}
