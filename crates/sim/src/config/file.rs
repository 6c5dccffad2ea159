//! Walk configuration files and `--set` overrides.
//!
//! A file is a TOML document with the sections of [`WalkConfig`]; every key is optional (a
//! missing key keeps its default), unknown sections and keys are errors. `--set
//! section.key=VALUE` (for example `--set feedback.x.k3=0.1`, `--set tau_adjust.enabled=false`,
//! `--set inverse.poles=[0.9,0.9,0]`, `--set inverse.mode=plain`) then changes single keys;
//! `VALUE` is a TOML value, or a bare word for a string.
//!
//! Errors name the key: `FILE: [section].key (line L): reason` for the file,
//! `--set section.key=VALUE: reason` for an override.

use std::path::{Path, PathBuf};

use sha2::{Digest, Sha256};

use super::{ConfigError, KeyError, WalkConfig};
use crate::input::InputError;
use crate::toml_input;

/// The shipped default configuration (`configs/walk/default.toml`), identical to
/// [`WalkConfig::default`] (a test keeps them together).
pub const DEFAULT_TOML: &str = include_str!("../../../../configs/walk/default.toml");

/// Where a configuration came from, to name the place of an error.
#[derive(Debug, Clone, Default)]
pub struct ConfigSource {
    /// The file and its text, if one was given.
    file: Option<(PathBuf, String)>,
    /// The `--set` overrides, as given.
    overrides: Vec<(String, String)>,
}

/// A `--set section.key=VALUE` split at the first `=`. One key and one value per `--set`: a
/// line break (or any other control character) is refused, as TOML would read what follows it
/// as more keys or tables.
pub fn split_override(text: &str) -> Result<(String, String), ConfigError> {
    if text.chars().any(char::is_control) {
        return Err(ConfigError::Override {
            key: text.escape_debug().to_string(),
            reason: "contains a line break or another control character (one section.key=VALUE \
                     per --set)"
                .into(),
        });
    }
    match text.split_once('=') {
        Some((key, value)) if !key.trim().is_empty() => {
            Ok((key.trim().to_owned(), value.trim().to_owned()))
        }
        _ => Err(ConfigError::Override {
            key: text.to_owned(),
            reason: "expected section.key=VALUE".into(),
        }),
    }
}

/// Reads the configuration file `path` (or the defaults without one), applies `overrides`
/// (`section.key=VALUE` each) in order and validates the result.
pub fn load(path: Option<&Path>, overrides: &[String]) -> Result<WalkConfig, ConfigError> {
    let mut source = ConfigSource::default();
    let mut config = match path {
        Some(path) => {
            let text = toml_input::read(path)?;
            let config = parse(path, &text)?;
            source.file = Some((path.to_owned(), text));
            config
        }
        None => WalkConfig::default(),
    };
    for o in overrides {
        let (key, value) = split_override(o)?;
        config = apply_override(&config, &key, &value)?;
        source.overrides.push((key, value));
    }
    config.validate().map_err(|e| source.error(e))?;
    without_negative_zeros(&config)
}

/// `config` with every `-0.0` replaced by `0.0`: the same walk, so it prints, and hashes, as
/// the same configuration.
fn without_negative_zeros(config: &WalkConfig) -> Result<WalkConfig, ConfigError> {
    fn positive_zeros(v: &mut toml::Value) {
        match v {
            toml::Value::Float(f) => *f += 0.0,
            toml::Value::Array(a) => a.iter_mut().for_each(positive_zeros),
            toml::Value::Table(t) => t.iter_mut().for_each(|(_, v)| positive_zeros(v)),
            _ => {}
        }
    }
    let encode = |e: String| ConfigError::Encode {
        what: "configuration",
        reason: e,
    };
    let mut tree = toml::Value::try_from(config).map_err(|e| encode(e.to_string()))?;
    positive_zeros(&mut tree);
    tree.try_into()
        .map_err(|e: toml::de::Error| encode(e.to_string()))
}

/// Parses configuration text (types and unknown keys; ranges are [`WalkConfig::validate`]'s).
pub fn parse(path: &Path, text: &str) -> Result<WalkConfig, ConfigError> {
    toml::from_str(text).map_err(|e| toml_input::syntax_error(path, text, &e).into())
}

/// `config` with the dotted `key` set to the TOML `value` (one value: TOML text that holds
/// more, such as `3\n[fall]\nlean = 9`, is refused).
pub fn apply_override(
    config: &WalkConfig,
    key: &str,
    value: &str,
) -> Result<WalkConfig, ConfigError> {
    let err = |reason: String| ConfigError::Override {
        key: format!("{key}={value}").escape_debug().to_string(),
        reason,
    };
    // A bare word is a string: `--set inverse.mode=plain` as `inverse.mode="plain"`.
    let bare = value.starts_with(|c: char| c.is_ascii_alphabetic())
        && value
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-');
    let text = if bare && value != "true" && value != "false" && value != "inf" && value != "nan" {
        format!("v = \"{value}\"")
    } else {
        format!("v = {value}")
    };
    let parsed: toml::Table = toml::from_str(&text).map_err(|_| {
        err("the value is not a TOML value (a number, true/false, a word or [a, b])".into())
    })?;
    if parsed.len() != 1 {
        return Err(err(
            "the value is more than one TOML value (one section.key=VALUE per --set)".into(),
        ));
    }
    let new = parsed
        .get("v")
        .cloned()
        .ok_or_else(|| err("no value".into()))?;
    let mut tree = toml::Value::try_from(config).map_err(|e| err(e.to_string()))?;
    let mut node = &mut tree;
    let parts: Vec<&str> = key.split('.').collect();
    for (i, part) in parts.iter().enumerate() {
        let table = node
            .as_table_mut()
            .ok_or_else(|| err(format!("{} is not a section", parts[..i].join("."))))?;
        if !table.contains_key(*part) {
            let known: Vec<&str> = table.keys().map(String::as_str).collect();
            return Err(err(format!(
                "unknown key {part:?} (known here: {})",
                known.join(", ")
            )));
        }
        node = table
            .get_mut(*part)
            .ok_or_else(|| err(format!("unknown key {part:?}")))?;
    }
    if node.is_table() {
        return Err(err(format!("{key} is a section, not a key")));
    }
    *node = new;
    tree.try_into::<WalkConfig>()
        .map_err(|e| err(e.message().trim().to_owned()))
}

impl ConfigSource {
    /// The error for a key out of range, named where the key was given.
    fn error(&self, e: KeyError) -> ConfigError {
        if let Some((key, value)) = self.overrides.iter().rev().find(|(k, _)| *k == e.key) {
            return ConfigError::Override {
                key: format!("{key}={value}"),
                reason: e.reason,
            };
        }
        if let Some((path, text)) = &self.file {
            if let Some(line) = toml_input::line_of(text, &e.key) {
                let (section, key) = e.key.rsplit_once('.').unwrap_or(("", &e.key));
                return InputError::InputFile {
                    path: path.clone(),
                    location: format!("[{section}].{key} (line {line})"),
                    reason: e.reason,
                }
                .into();
            }
        }
        // A key out of range that was not given itself, because of another key that was
        // (`push.step` beyond a `plan.steps` given): bad input, named by the key.
        if self.file.is_some() || !self.overrides.is_empty() {
            return ConfigError::Implied {
                key: e.key,
                reason: e.reason,
            };
        }
        ConfigError::BuiltIn {
            key: e.key,
            reason: e.reason,
        }
    }
}

/// The configuration as TOML, every key written (what `sim config` prints).
pub fn to_toml(config: &WalkConfig) -> Result<String, ConfigError> {
    toml::to_string(config).map_err(|e| ConfigError::Encode {
        what: "configuration",
        reason: e.to_string(),
    })
}

/// A short hash of the configuration: the first 12 hex digits of the SHA-256 of [`to_toml`].
/// Equal configurations have equal hashes on every machine.
pub fn short_hash(config: &WalkConfig) -> Result<String, ConfigError> {
    let digest = Sha256::digest(to_toml(config)?.as_bytes());
    Ok(digest[..6].iter().map(|b| format!("{b:02x}")).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_shipped_file_is_the_built_in_default() {
        let parsed = parse(Path::new("default.toml"), DEFAULT_TOML).unwrap();
        assert_eq!(parsed, WalkConfig::default());
        // Every key is written in the file, so that it documents all of them.
        let full = to_toml(&WalkConfig::default()).unwrap();
        let tree: toml::Table = toml::from_str(&full).unwrap();
        for (section, value) in &tree {
            let keys: Vec<String> = match value {
                toml::Value::Table(t) => t
                    .iter()
                    .flat_map(|(k, v)| match v {
                        toml::Value::Table(sub) => {
                            sub.keys().map(|s| format!("{section}.{k}.{s}")).collect()
                        }
                        _ => vec![format!("{section}.{k}")],
                    })
                    .collect(),
                _ => vec![section.clone()],
            };
            for key in keys {
                assert!(
                    toml_input::line_of(DEFAULT_TOML, &key).is_some(),
                    "{key} is missing from configs/walk/default.toml"
                );
            }
        }
    }

    /// What follows a line break in `--set` would be more TOML (a table, other keys): refused,
    /// on one line that shows the override with its line breaks escaped.
    #[test]
    fn an_override_is_one_key_and_one_value() {
        let text = "plan.steps=3\n[fall]\nlean=9";
        let e = split_override(text).unwrap_err().to_string();
        assert_eq!(e.lines().count(), 1, "{e}");
        assert!(
            e.starts_with(r"--set plan.steps=3\n[fall]\nlean=9: contains a line break"),
            "{e}"
        );
        for value in ["3\n[fall]\nlean=9", "3\nplan = 4", "3\r\n[fall]"] {
            let e = apply_override(&WalkConfig::default(), "plan.steps", value)
                .unwrap_err()
                .to_string();
            assert_eq!(e.lines().count(), 1, "{e}");
            assert!(e.contains("more than one TOML value"), "{e}");
        }
        assert!(load(None, &[text.to_owned()]).is_err());
        assert!(split_override("plan.steps=3\t").is_err());
        assert_eq!(
            load(None, &["plan.steps=3 # three".to_owned()])
                .unwrap()
                .plan
                .steps,
            3
        );
    }

    #[test]
    fn overrides_change_one_key_and_name_bad_ones() {
        let c = WalkConfig::default();
        let k3 = apply_override(&c, "feedback.x.k3", "0.1").unwrap();
        assert_eq!(k3.feedback.x.k3, 0.1);
        assert_eq!(k3.feedback.y, c.feedback.y);
        let poles = apply_override(&c, "inverse.poles", "[0.9, 0.9, 0]").unwrap();
        assert_eq!(poles.inverse.poles, [0.9, 0.9, 0.0]);
        let off = apply_override(&c, "touchdown.enabled", "false").unwrap();
        assert!(!off.touchdown.enabled);
        // A bare word is a string.
        let plain = apply_override(&c, "inverse.mode", "plain").unwrap();
        assert_eq!(plain.inverse.mode, crate::config::InverseMode::Plain);
        let quoted = apply_override(&c, "tau_adjust.no_root", "\"defer\"").unwrap();
        assert_eq!(
            quoted.tau_adjust.no_root,
            crate::config::NoRootPolicy::Defer
        );
        // Names as bare words or as TOML strings.
        let chest = apply_override(&c, "push.point", "chest").unwrap();
        assert_eq!(chest.push.point, crate::config::ForcePoint::Chest);
        let back = apply_override(&c, "push.direction", "\"backward\"").unwrap();
        assert_eq!(back.push.direction, crate::config::PushDirection::Backward);
        let e = apply_override(&c, "push.direction", "sideways").unwrap_err();
        assert!(e.to_string().contains("unknown variant"), "{e}");
        for (key, value, says) in [
            ("feedback.x.k4", "1", "unknown key"),
            ("nosuch.k", "1", "unknown key"),
            ("feedback", "1", "section"),
            ("inverse.poles", "[0.9, 0.9, 0, 7]", ""),
            ("plan.steps", "ten", "invalid type: string"),
            ("plan.steps", "[1,", "not a TOML value"),
            ("inverse.mode", "plan", "expected `stabilised` or `plain`"),
            ("plan.steps", "1 2", "not a TOML value"),
            ("plan.steps", "1.5", ""),
        ] {
            let e = apply_override(&c, key, value).unwrap_err().to_string();
            assert!(e.starts_with(&format!("--set {key}={value}: ")), "{e}");
            assert!(e.contains(says), "{e}");
        }
    }

    #[test]
    fn range_errors_name_the_file_line_or_the_override() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("c.toml");
        std::fs::write(
            &path,
            "[plan]\nsteps = 3\n\n[tau_adjust]\nwindow_forward = 1e7\n",
        )
        .unwrap();
        let e = load(Some(&path), &[]).unwrap_err().to_string();
        assert!(
            e.ends_with(
                "c.toml: [tau_adjust].window_forward (line 5): must be in [0, 5], got 10000000"
            ),
            "{e}"
        );
        let e = load(None, &["plan.steps=0".into()])
            .unwrap_err()
            .to_string();
        assert_eq!(e, "--set plan.steps=0: must be in [1, 1000], got 0");
        std::fs::write(&path, "[plan]\nstep = 3\n").unwrap();
        let e = load(Some(&path), &[]).unwrap_err().to_string();
        assert!(
            e.contains("[plan].step (line 2): unknown field `step`"),
            "{e}"
        );
        let c = load(Some(&path.with_file_name("none.toml")), &[]);
        assert!(matches!(c, Err(ConfigError::Input(InputError::Io { .. }))));
    }

    #[test]
    fn negative_zero_is_zero() {
        let zero = load(None, &["swing.clearance=0.0".into()]).unwrap();
        let negative = load(None, &["swing.clearance=-0.0".into()]).unwrap();
        assert!(negative.swing.clearance.is_sign_positive());
        assert_eq!(short_hash(&zero).unwrap(), short_hash(&negative).unwrap());
    }

    #[test]
    fn hash_follows_the_content() {
        let c = WalkConfig::default();
        let h = short_hash(&c).unwrap();
        assert_eq!(h.len(), 12);
        assert_eq!(h, short_hash(&c.clone()).unwrap());
        let other = apply_override(&c, "feedback.x.k3", "0.1").unwrap();
        assert_ne!(h, short_hash(&other).unwrap());
    }
}
