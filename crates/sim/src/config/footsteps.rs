//! Footstep plan files (`sim --footsteps FILE`, docs/footsteps.md): TOML, or JSON when the
//! file name ends in `.json`, read size-bounded and checked against
//! [`FootstepLimits::default`] before anything runs; an error names the file, the step and
//! the key on one line.
//!
//! Two forms. The explicit one lists the steps (`[[steps]]` in TOML, `"steps": [...]` in
//! JSON), each with its `foot`, landing `x`, `y`, `yaw` (default 0) and optionally its own
//! `single_support` and `double_support`; the file's top-level `single_support` and
//! `double_support` are the defaults of its steps, `start` the first lift-off and `[initial]`
//! the feet before the walk. The compact one, `[straight]`, is the straight walk of `[plan]`:
//! `steps`, `step_length`, `step_width`.

use std::path::Path;

use serde::Deserialize;
use zmp_core::{Foot, FootPose, Footstep, FootstepLimits, FootstepPlan, InitialFeet};

use crate::config::ConfigError;
use crate::config::PlanConfig;
use crate::input::InputError;
use crate::toml_input;

/// One step as written: the durations may come from the file's defaults.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileStep {
    foot: Foot,
    x: f64,
    y: f64,
    #[serde(default)]
    yaw: f64,
    single_support: Option<f64>,
    double_support: Option<f64>,
}

/// The compact form of a straight walk (the keys of `[plan]`, its defaults when omitted).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Straight {
    steps: usize,
    step_length: f64,
    step_width: Option<f64>,
}

/// A footstep file as written.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct FootstepFile {
    /// First lift-off \[s\] (default `[plan].start`).
    start: Option<f64>,
    /// Default single support of the steps \[s\] (default `[plan].single_support`).
    single_support: Option<f64>,
    /// Default double support of the steps \[s\] (default `[plan].double_support`).
    double_support: Option<f64>,
    /// The feet before the walk (default: side by side at `x = 0`, `y = ±[plan].step_width/2`).
    initial: Option<InitialFeet>,
    steps: Option<Vec<FileStep>>,
    straight: Option<Straight>,
}

/// Reads and checks the footstep file `path`.
pub fn load(path: &Path) -> Result<FootstepPlan, ConfigError> {
    let text = toml_input::read(path)?;
    parse(path, &text)
}

/// Parses and checks footstep text (JSON if `path` ends in `.json`, TOML otherwise).
pub fn parse(path: &Path, text: &str) -> Result<FootstepPlan, ConfigError> {
    let bad = |location: String, reason: String| {
        ConfigError::from(InputError::InputFile {
            path: path.to_owned(),
            location,
            reason,
        })
    };
    let file: FootstepFile = if path.extension().is_some_and(|e| e == "json") {
        serde_json::from_str(text).map_err(|e| {
            let reason = toml_input::one_line(&e.to_string());
            bad(format!("line {}", e.line()), reason)
        })?
    } else {
        toml::from_str(text).map_err(|e| toml_input::syntax_error(path, text, &e))?
    };
    let defaults = PlanConfig::default();
    let start = file.start.unwrap_or(defaults.start);
    let single = file.single_support.unwrap_or(defaults.single_support);
    let double = file.double_support.unwrap_or(defaults.double_support);
    let plan = match (file.steps, file.straight) {
        (Some(_), Some(_)) | (None, None) => {
            return Err(bad(
                "top level".into(),
                "needs exactly one of `steps` (the list) and `straight` (the compact form)".into(),
            ))
        }
        (None, Some(s)) => {
            if file.initial.is_some() {
                return Err(bad(
                    "[initial]".into(),
                    "the straight form starts with the feet side by side: no [initial]".into(),
                ));
            }
            let max = FootstepLimits::default().max_steps;
            if !(1..=max).contains(&s.steps) {
                return Err(bad(
                    "[straight].steps".into(),
                    format!("must be in [1, {max}], got {}", s.steps),
                ));
            }
            let width = s.step_width.unwrap_or(defaults.step_width);
            FootstepPlan::straight(s.steps, s.step_length, width, single, double, start)
        }
        (Some(steps), None) => {
            let half = 0.5 * defaults.step_width;
            let initial = file.initial.unwrap_or(InitialFeet {
                right: FootPose {
                    x: 0.0,
                    y: -half,
                    yaw: 0.0,
                },
                left: FootPose {
                    x: 0.0,
                    y: half,
                    yaw: 0.0,
                },
            });
            let steps = steps
                .into_iter()
                .map(|s| Footstep {
                    foot: s.foot,
                    x: s.x + 0.0,
                    y: s.y + 0.0,
                    yaw: s.yaw + 0.0,
                    single_support: s.single_support.unwrap_or(single),
                    double_support: s.double_support.unwrap_or(double),
                })
                .collect();
            FootstepPlan::new(start, [initial.right, initial.left], steps)
        }
    }
    .map_err(|e| bad(location(e.index, e.key), e.reason.clone()))?;
    plan.validate(&FootstepLimits::default())
        .map_err(|e| bad(location(e.index, e.key), e.reason.clone()))?;
    Ok(plan)
}

/// Where an error of a plan is: `step N: key`, or the key of the plan itself.
pub fn location(index: usize, key: &str) -> String {
    if index == 0 {
        key.to_owned()
    } else {
        format!("step {index}: {key}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toml(text: &str) -> Result<FootstepPlan, String> {
        parse(Path::new("plan.toml"), text).map_err(|e| e.to_string())
    }

    #[test]
    fn the_straight_form_is_the_plan_of_equal_steps() {
        let p = toml("[straight]\nsteps = 10\nstep_length = 0.3\n").unwrap();
        let d = PlanConfig::default();
        let same = FootstepPlan::straight(10, 0.3, 0.16, d.single_support, d.double_support, 1.0);
        assert_eq!(p, same.unwrap());
    }

    #[test]
    fn explicit_steps_take_the_file_defaults() {
        let text = "single_support = 0.8\n[[steps]]\nfoot = \"left\"\nx = 0.2\ny = 0.08\n\
                    double_support = 0.2\n[[steps]]\nfoot = \"right\"\nx = 0.2\ny = -0.08\n";
        let p = toml(text).unwrap();
        let s = p.steps();
        assert_eq!((s[0].single_support, s[0].double_support), (0.8, 0.2));
        assert_eq!((s[1].single_support, s[1].double_support), (0.8, 0.1));
        assert_eq!(s[0].foot, Foot::Left);
    }

    #[test]
    fn json_is_read_too() {
        let text = r#"{"steps": [{"foot": "right", "x": 0.25, "y": -0.08, "yaw": 0.1},
                                 {"foot": "left", "x": 0.25, "y": 0.08, "yaw": 0.1}]}"#;
        let p = parse(Path::new("plan.json"), text).unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(p.steps()[1].yaw, 0.1);
    }

    #[test]
    fn errors_name_the_file_the_step_and_the_key() {
        let text = "[[steps]]\nfoot = \"right\"\nx = 0.3\ny = -0.08\n\
                    [[steps]]\nfoot = \"left\"\nx = 0.3\ny = 0.08\nyaw = 0.9\n";
        let e = toml(text).unwrap_err();
        assert!(e.starts_with("plan.toml: step 2: yaw: 0.900 rad"), "{e}");
        let both = "[straight]\nsteps = 3\nstep_length = 0.3\n\
                    [[steps]]\nfoot = \"right\"\nx = 0.3\ny = -0.08\n";
        let e = toml(both).unwrap_err();
        assert!(e.contains("exactly one of"), "{e}");
        let e = toml("[straight]\nsteps = 3\nstep_length = 0.3\nlength = 2\n").unwrap_err();
        assert!(e.starts_with("plan.toml: [straight].length"), "{e}");
        let e = parse(Path::new("p.json"), "{\"steps\": [}")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("p.json: line 1: "), "{e}");
        assert!(!e.contains('\n'));
    }
}
