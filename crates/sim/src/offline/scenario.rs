//! Scenario files of `sim pattern`: one axis of the pattern generator, run offline.
//!
//! A scenario is a TOML file with four sections (see `scenarios/paper/` for the paper's figures):
//!
//! ```toml
//! [preview]            # optional; every key optional, defaults are the paper's table
//! g = 9.8              # m/s^2, (0, 100]
//! zc = 0.8             # CoM height z_h in m, (0, 10]
//! dt = 0.005           # sampling time in s, [1e-4, 0.1]
//! q = 1.0              # weight Q of eq. (6), (0, 1e12]
//! r = 1e-10            # weight R of eq. (6), (0, 1e12]
//! horizon = 320        # preview samples N, [1, 4000]
//! [reference]          # required, all keys required (docs/method.md#reference-zmp-of-a-walk)
//! start = 0.8          # s before the first step, [0, duration)
//! single_support = 0.7 # s, (0, 10]
//! double_support = 0.1 # s, [0, 10]
//! step_length = 0.3    # m, [-10, 10], not 0
//! steps = 2            # [1, 1000]
//! duration = 5.0       # s of simulated time, >= dt, at most 1e6 samples (duration / dt),
//!                      # and >= the plan's end, start + steps (single + double support)
//! [aux]                # optional; kind = "none" | "step" | "sine"
//! kind = "step"
//! start = 1.0          # s, [0, duration); the auxiliary ZMP is applied on [start, end)
//! end = 1.3            # s, > start (finite)
//! magnitude = -0.05    # m, [-1, 1]; the amplitude for "sine"
//! frequency = 50.0     # rad/s, [-1e4, 1e4], "sine" only: paux = magnitude * sin(frequency * t)
//! [inverse]            # optional (missing = mode "none")
//! mode = "tau"         # "none" | "plain" | "stabilized" | "reset" | "tau"
//! reset_at = 1.3       # "reset" and "tau": reset the inverse system (eq. 24) at this time,
//!                      # in (0, duration)
//! poles = [0.95, 0.951, 0.0]  # "stabilized" (required); "reset"/"tau" (optional): the
//!                      # poles of eq. (23) used until the reset, otherwise the plain inverse;
//!                      # exactly three, each |pole| < 1
//! tau_window = 1.0     # "tau" only, optional (default 1.0 s), (0, 5]: how far forward from
//!                      # tau the search for tau* of eq. (28) looks
//! ```
//!
//! Rules:
//! - Unknown keys or sections, wrong types and out-of-range values are errors. So are keys that do
//!   not apply to the chosen `kind`/`mode` (for example `frequency` with `kind = "step"`, or
//!   `poles` with `mode = "plain"`): a key that would be silently ignored is most likely a mistake
//!   in the scenario, so it is rejected with a message saying which kind/mode it belongs to.
//! - Every error reads `SCENARIO_PATH: [section].key: reason` (TOML syntax errors:
//!   `SCENARIO_PATH: line L, column C: reason`), and maps to exit status 2.
//! - Every number has the range above, checked before any work. `q = 0` is refused: the cost
//!   of eq. (6) would weigh only the input, and no preview controller stabilises the
//!   cart-table then. The plan must end within `duration` (a plan that starts after the end of
//!   the run has no finish time to report). `-0` is taken as 0.
//! - Keys in range can still describe no controller (a tiny `q / r`) or poles that cannot be
//!   placed: the gains and the inverse system are computed during validation, and their
//!   failures name `[preview]` and `[inverse].poles`.
//! - Range checks here name the scenario key; the pattern generator's own validation
//!   ([`zmp_core::PreviewParams::validate`] and the checks of [`zmp_core::offline::run`]) runs
//!   afterwards as a second line of defence.

use std::path::{Path, PathBuf};

use serde::Deserialize;
use zmp_core::offline::{AuxSignal, InverseMode, OfflineConfig};
use zmp_core::{InverseSystem, PreviewGains, PreviewParams, StepPlan};

use crate::config::{self, number, MAX_STEPS, MAX_TAU_WINDOW};
use crate::toml_input;
use crate::SimError;

/// Default width of the forward search window for `tau*` (eq. 28), in seconds.
pub const DEFAULT_TAU_WINDOW: f64 = 1.0;

/// Largest number of samples a scenario may ask for (`duration / dt`), to keep a typo from
/// exhausting memory (zmp-core's limit).
pub const MAX_SAMPLES: usize = zmp_core::offline::MAX_SAMPLES;

/// Largest `|[aux].magnitude|` \[m\].
pub const MAX_AUX_MAGNITUDE: f64 = 1.0;

/// Largest `|[aux].frequency|` [rad/s].
pub const MAX_AUX_FREQUENCY: f64 = 1e4;

/// Largest `|[reference].step_length|` \[m\].
pub const MAX_STEP_LENGTH: f64 = 10.0;

/// Largest `[reference].single_support` and `double_support` \[s\].
pub const MAX_PHASE: f64 = 10.0;

/// The paper's scenarios (`scenarios/paper/`), built into the binary: (file name, text).
pub const PAPER: [(&str, &str); 6] = [
    (
        "fig5.toml",
        include_str!("../../../../scenarios/paper/fig5.toml"),
    ),
    (
        "fig7.toml",
        include_str!("../../../../scenarios/paper/fig7.toml"),
    ),
    (
        "fig9a.toml",
        include_str!("../../../../scenarios/paper/fig9a.toml"),
    ),
    (
        "fig9b.toml",
        include_str!("../../../../scenarios/paper/fig9b.toml"),
    ),
    (
        "fig10.toml",
        include_str!("../../../../scenarios/paper/fig10.toml"),
    ),
    (
        "fig12.toml",
        include_str!("../../../../scenarios/paper/fig12.toml"),
    ),
];

/// The paper's scenario `name` (e.g. `fig12.toml`): from `dir` when given, else the built-in
/// copy (named `scenarios/paper/NAME` in errors).
pub fn load_paper(name: &str, dir: Option<&Path>) -> Result<Scenario, SimError> {
    if let Some(dir) = dir {
        return load(&dir.join(name));
    }
    let path = Path::new("scenarios/paper").join(name);
    match PAPER.iter().find(|(file, _)| *file == name) {
        Some((_, text)) => parse(&path, text),
        None => Err(SimError::Io {
            path,
            source: std::io::ErrorKind::NotFound.into(),
        }),
    }
}

/// A parsed and validated scenario: where it came from and the offline run it describes.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The file the scenario was read from (used in error messages).
    pub path: PathBuf,
    /// The offline run of the pattern generator.
    pub config: OfflineConfig,
}

/// Reads and validates a scenario file.
pub fn load(path: &Path) -> Result<Scenario, SimError> {
    parse(path, &toml_input::read(path)?)
}

/// Parses and validates scenario text; `path` is only used to name the file in errors.
pub fn parse(path: &Path, text: &str) -> Result<Scenario, SimError> {
    let file: ScenarioFile =
        toml::from_str(text).map_err(|e| toml_input::syntax_error(path, text, &e))?;
    let config = file
        .into_config()
        .map_err(|(location, reason)| SimError::InputFile {
            path: path.to_owned(),
            location,
            reason,
        })?;
    let error = |location: &str, e: zmp_core::ZmpError| SimError::InputFile {
        path: path.to_owned(),
        location: location.into(),
        reason: e.to_string(),
    };
    let gains = PreviewGains::new(&config.params).map_err(|e| error("[preview]", e))?;
    if let InverseMode::Stabilized { poles: p }
    | InverseMode::Reset { poles: Some(p), .. }
    | InverseMode::Tau { poles: Some(p), .. } = config.inverse
    {
        InverseSystem::stabilized(&gains, p).map_err(|e| error("[inverse].poles", e))?;
    }
    Ok(Scenario {
        path: path.to_owned(),
        config,
    })
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ScenarioFile {
    preview: Option<PreviewSection>,
    reference: ReferenceSection,
    aux: Option<AuxSection>,
    inverse: Option<InverseSection>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PreviewSection {
    g: Option<f64>,
    zc: Option<f64>,
    dt: Option<f64>,
    q: Option<f64>,
    r: Option<f64>,
    horizon: Option<usize>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ReferenceSection {
    start: f64,
    single_support: f64,
    double_support: f64,
    step_length: f64,
    steps: usize,
    duration: f64,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
enum AuxKind {
    None,
    Step,
    Sine,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct AuxSection {
    kind: AuxKind,
    start: Option<f64>,
    end: Option<f64>,
    magnitude: Option<f64>,
    frequency: Option<f64>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
enum Mode {
    None,
    Plain,
    Stabilized,
    Reset,
    Tau,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct InverseSection {
    mode: Mode,
    reset_at: Option<f64>,
    poles: Option<Vec<f64>>,
    tau_window: Option<f64>,
}

/// An error before it gets the file name: (`[section].key`, reason).
type KeyError = (String, String);

fn key_error(section: &str, key: &str, reason: impl Into<String>) -> KeyError {
    (format!("[{section}].{key}"), reason.into())
}

/// A finite value satisfying `ok`, described by `what` ("> 0", ">= 0", ...); `-0` becomes 0.
fn check(
    section: &str,
    key: &str,
    value: f64,
    what: &str,
    ok: impl Fn(f64) -> bool,
) -> Result<f64, KeyError> {
    if !value.is_finite() {
        return Err(key_error(
            section,
            key,
            format!("must be finite, got {}", number(value)),
        ));
    }
    if !ok(value) {
        return Err(key_error(
            section,
            key,
            format!("must be {what}, got {}", number(value)),
        ));
    }
    Ok(value + 0.0)
}

/// `[section].key` of a key of the walk configuration's kind (`section.key`).
fn scenario_key(e: config::KeyError) -> KeyError {
    let (section, key) = e.key.rsplit_once('.').unwrap_or(("", &e.key));
    key_error(section, key, e.reason)
}

/// A finite value in `(lo, hi]` (`open_lo`) or `[lo, hi]` ([`config::in_range`]); `-0`
/// becomes 0.
fn within(
    section: &str,
    key: &str,
    value: f64,
    (lo, hi): (f64, f64),
    open_lo: bool,
) -> Result<f64, KeyError> {
    config::in_range(&format!("{section}.{key}"), value, lo, hi, open_lo).map_err(scenario_key)?;
    Ok(value + 0.0)
}

fn non_negative(section: &str, key: &str, value: f64) -> Result<f64, KeyError> {
    check(section, key, value, ">= 0", |v| v >= 0.0)
}

/// A count in `[lo, hi]` ([`config::count_in_range`]).
fn count(section: &str, key: &str, value: usize, lo: usize, hi: usize) -> Result<usize, KeyError> {
    config::count_in_range(&format!("{section}.{key}"), value, lo, hi).map_err(scenario_key)?;
    Ok(value)
}

fn required<T>(section: &str, key: &str, value: Option<T>, context: &str) -> Result<T, KeyError> {
    value.ok_or_else(|| key_error(section, key, format!("missing; required {context}")))
}

fn not_applicable<T>(
    section: &str,
    key: &str,
    value: &Option<T>,
    context: &str,
) -> Result<(), KeyError> {
    match value {
        Some(_) => Err(key_error(
            section,
            key,
            format!("does not apply {context}; remove it"),
        )),
        None => Ok(()),
    }
}

impl ScenarioFile {
    fn into_config(self) -> Result<OfflineConfig, KeyError> {
        let params = self
            .preview
            .map_or(Ok(PreviewParams::default()), |p| p.params())?;
        let (plan, duration) = self.reference.plan(params.dt)?;
        let aux = match self.aux {
            Some(aux) => aux.signal(duration)?,
            None => AuxSignal::None,
        };
        let inverse = match self.inverse {
            Some(inverse) => inverse.mode(duration)?,
            None => InverseMode::None,
        };
        Ok(OfflineConfig {
            params,
            plan,
            duration,
            aux,
            inverse,
        })
    }
}

impl PreviewSection {
    /// The parameters, the defaults for keys not given, checked by the walk configuration's
    /// `[preview]` ranges ([`config::validate_preview`]).
    fn params(self) -> Result<PreviewParams, KeyError> {
        let d = PreviewParams::default();
        let params = PreviewParams {
            g: self.g.unwrap_or(d.g),
            zc: self.zc.unwrap_or(d.zc),
            dt: self.dt.unwrap_or(d.dt),
            q: self.q.unwrap_or(d.q),
            r: self.r.unwrap_or(d.r),
            horizon: self.horizon.unwrap_or(d.horizon),
        };
        config::validate_preview(&params).map_err(scenario_key)?;
        Ok(params)
    }
}

impl ReferenceSection {
    fn plan(self, dt: f64) -> Result<(StepPlan, f64), KeyError> {
        const S: &str = "reference";
        let steps = count(S, "steps", self.steps, 1, MAX_STEPS)?;
        let duration = check(
            S,
            "duration",
            self.duration,
            "at least one sample (>= dt)",
            |v| v >= dt,
        )?;
        if duration / dt > MAX_SAMPLES as f64 {
            return Err(key_error(
                S,
                "duration",
                format!(
                    "{} s at dt = {dt} s is more than the limit of {MAX_SAMPLES} samples",
                    number(duration)
                ),
            ));
        }
        let start = non_negative(S, "start", self.start)?;
        if start >= duration {
            return Err(key_error(
                S,
                "start",
                format!(
                    "must be < [reference].duration ({duration} s), got {start}: the run would \
                     end before the first step"
                ),
            ));
        }
        let plan = StepPlan {
            start,
            single_support: within(
                S,
                "single_support",
                self.single_support,
                (0.0, MAX_PHASE),
                true,
            )?,
            double_support: within(
                S,
                "double_support",
                self.double_support,
                (0.0, MAX_PHASE),
                false,
            )?,
            step_length: check(
                S,
                "step_length",
                self.step_length,
                &format!("non-zero and in [-{MAX_STEP_LENGTH}, {MAX_STEP_LENGTH}] (a plan without motion has no finish time)"),
                |v| v != 0.0 && v.abs() <= MAX_STEP_LENGTH,
            )?,
            steps,
        };
        let end = plan.planned_finish_time();
        if end > duration {
            return Err(key_error(
                S,
                "duration",
                format!(
                    "must cover the plan, which ends at start + steps (single_support + \
                     double_support) = {end} s, got {duration}"
                ),
            ));
        }
        Ok((plan, duration))
    }
}

impl AuxSection {
    fn signal(self, duration: f64) -> Result<AuxSignal, KeyError> {
        const S: &str = "aux";
        let (context, is_sine) = match self.kind {
            AuxKind::None => {
                let context = "with kind = \"none\"";
                not_applicable(S, "start", &self.start, context)?;
                not_applicable(S, "end", &self.end, context)?;
                not_applicable(S, "magnitude", &self.magnitude, context)?;
                not_applicable(S, "frequency", &self.frequency, context)?;
                return Ok(AuxSignal::None);
            }
            AuxKind::Step => ("with kind = \"step\"", false),
            AuxKind::Sine => ("with kind = \"sine\"", true),
        };
        let start = check(
            S,
            "start",
            required(S, "start", self.start, context)?,
            &format!(">= 0 and < [reference].duration ({duration} s)"),
            |v| v >= 0.0 && v < duration,
        )?;
        let end = required(S, "end", self.end, context)?;
        let end = check(S, "end", end, &format!("> start ({start})"), |v| v > start)?;
        let magnitude = within(
            S,
            "magnitude",
            required(S, "magnitude", self.magnitude, context)?,
            (-MAX_AUX_MAGNITUDE, MAX_AUX_MAGNITUDE),
            false,
        )?;
        if !is_sine {
            not_applicable(S, "frequency", &self.frequency, context)?;
            Ok(AuxSignal::Step {
                start,
                end,
                magnitude,
            })
        } else {
            let frequency = required(S, "frequency", self.frequency, context)?;
            Ok(AuxSignal::Sine {
                start,
                end,
                amplitude: magnitude,
                frequency: within(
                    S,
                    "frequency",
                    frequency,
                    (-MAX_AUX_FREQUENCY, MAX_AUX_FREQUENCY),
                    false,
                )?,
            })
        }
    }
}

impl InverseSection {
    fn mode(self, duration: f64) -> Result<InverseMode, KeyError> {
        const S: &str = "inverse";
        let poles = |context: &str| -> Result<Option<[f64; 3]>, KeyError> {
            let Some(poles) = &self.poles else {
                return Ok(None);
            };
            if poles.len() != 3 {
                return Err(key_error(
                    S,
                    "poles",
                    format!("must have exactly 3 entries, got {}", poles.len()),
                ));
            }
            let mut checked = [0.0; 3];
            for (i, &pole) in poles.iter().enumerate() {
                checked[i] = check(
                    S,
                    &format!("poles[{i}]"),
                    pole,
                    &format!("inside the unit circle (|pole| < 1) {context}"),
                    |v| v.abs() < 1.0,
                )?;
            }
            Ok(Some(checked))
        };
        let reset_at = |context: &str| -> Result<f64, KeyError> {
            let reset_at = required(S, "reset_at", self.reset_at, context)?;
            check(
                S,
                "reset_at",
                reset_at,
                &format!("> 0 and < [reference].duration ({duration})"),
                |v| v > 0.0 && v < duration,
            )
        };
        match self.mode {
            Mode::None | Mode::Plain => {
                let context = match self.mode {
                    Mode::None => "with mode = \"none\"",
                    _ => "with mode = \"plain\"",
                };
                not_applicable(S, "reset_at", &self.reset_at, context)?;
                not_applicable(S, "poles", &self.poles, context)?;
                not_applicable(S, "tau_window", &self.tau_window, context)?;
                Ok(match self.mode {
                    Mode::None => InverseMode::None,
                    _ => InverseMode::Plain,
                })
            }
            Mode::Stabilized => {
                let context = "with mode = \"stabilized\"";
                not_applicable(S, "reset_at", &self.reset_at, context)?;
                not_applicable(S, "tau_window", &self.tau_window, context)?;
                let poles = required(S, "poles", poles(context)?, context)?;
                Ok(InverseMode::Stabilized { poles })
            }
            Mode::Reset => {
                let context = "with mode = \"reset\"";
                not_applicable(S, "tau_window", &self.tau_window, context)?;
                Ok(InverseMode::Reset {
                    reset_at: reset_at(context)?,
                    poles: poles(context)?,
                })
            }
            Mode::Tau => {
                let context = "with mode = \"tau\"";
                let window = self.tau_window.unwrap_or(DEFAULT_TAU_WINDOW);
                Ok(InverseMode::Tau {
                    reset_at: reset_at(context)?,
                    poles: poles(context)?,
                    window: within(S, "tau_window", window, (0.0, MAX_TAU_WINDOW), true)?,
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = "\
[reference]
start = 0.8
single_support = 0.7
double_support = 0.1
step_length = 0.3
steps = 2
duration = 5.0
";

    fn error(text: &str) -> String {
        parse(Path::new("s.toml"), text).unwrap_err().to_string()
    }

    #[test]
    fn minimal_scenario_uses_paper_defaults() {
        let s = parse(Path::new("s.toml"), GOOD).unwrap();
        assert_eq!(s.config.params, PreviewParams::default());
        assert_eq!(s.config.plan.steps, 2);
        assert!(matches!(s.config.aux, AuxSignal::None));
        assert!(matches!(s.config.inverse, InverseMode::None));
    }

    #[test]
    fn unknown_key_names_section_and_key() {
        let e = error(&format!("{GOOD}speed = 1.0\n"));
        assert!(
            e.starts_with("s.toml: [reference].speed (line 8): unknown field"),
            "{e}"
        );
    }

    #[test]
    fn wrong_type_names_key() {
        let e = error(&GOOD.replace("steps = 2", "steps = \"two\""));
        assert!(
            e.starts_with("s.toml: [reference].steps (line 6): invalid type"),
            "{e}"
        );
    }

    #[test]
    fn missing_key_names_key() {
        let e = error(&GOOD.replace("steps = 2\n", ""));
        assert!(e.contains("[reference].steps"), "{e}");
        assert!(e.contains("missing field"), "{e}");
    }

    #[test]
    fn out_of_range_values_name_key() {
        let e = error(&format!("[preview]\ndt = -1\n{GOOD}"));
        assert_eq!(e, "s.toml: [preview].dt: must be in [0.0001, 0.1], got -1");
        let e = error(&GOOD.replace("steps = 2", "steps = 0"));
        assert_eq!(e, "s.toml: [reference].steps: must be in [1, 1000], got 0");
        let e = error(&format!(
            "{GOOD}[inverse]\nmode = \"stabilized\"\npoles = [0.9, 1.5, 0]\n"
        ));
        assert!(
            e.starts_with("s.toml: [inverse].poles[1]: must be inside"),
            "{e}"
        );
    }

    #[test]
    fn runs_that_cannot_report_a_finish_are_rejected() {
        // A plan that starts after the run ends, or ends after it (issue 11).
        let e = error(&GOOD.replace("start = 0.8", "start = 10.0"));
        assert!(
            e.starts_with("s.toml: [reference].start: must be < [reference].duration (5 s)"),
            "{e}"
        );
        let e = error(&GOOD.replace("duration = 5.0", "duration = 2.0"));
        assert!(e.starts_with("s.toml: [reference].duration: must cover the plan, which ends at"));
        assert!(e.ends_with("= 2.4 s, got 2"), "{e}");
    }

    #[test]
    fn q_zero_and_unstabilisable_weights_name_the_preview() {
        let e = error(&format!("[preview]\nq = 0.0\n{GOOD}"));
        assert!(
            e.starts_with("s.toml: [preview].q: must be > 0, got 0: with Q = 0"),
            "{e}"
        );
        let e = error(&format!("[preview]\nq = 1e-300\n{GOOD}"));
        assert!(
            e.starts_with("s.toml: [preview]: no stabilising preview controller"),
            "{e}"
        );
    }

    #[test]
    fn keys_of_other_kinds_are_rejected() {
        let e = error(&format!(
            "{GOOD}[aux]\nkind = \"step\"\nstart = 1\nend = 1.3\nmagnitude = -0.05\nfrequency = 5\n"
        ));
        assert_eq!(
            e,
            "s.toml: [aux].frequency: does not apply with kind = \"step\"; remove it"
        );
        let e = error(&format!(
            "{GOOD}[inverse]\nmode = \"plain\"\nreset_at = 1.3\n"
        ));
        assert!(
            e.starts_with("s.toml: [inverse].reset_at: does not apply"),
            "{e}"
        );
    }

    #[test]
    fn unknown_mode_names_key() {
        let e = error(&format!("{GOOD}[inverse]\nmode = \"magic\"\n"));
        assert!(
            e.starts_with("s.toml: [inverse].mode (line 9): unknown variant"),
            "{e}"
        );
    }

    #[test]
    fn tau_mode_defaults_window() {
        let s = parse(
            Path::new("s.toml"),
            &format!("{GOOD}[inverse]\nmode = \"tau\"\nreset_at = 1.3\n"),
        )
        .unwrap();
        match s.config.inverse {
            InverseMode::Tau {
                reset_at,
                poles,
                window,
            } => {
                assert_eq!(reset_at, 1.3);
                assert_eq!(poles, None);
                assert_eq!(window, DEFAULT_TAU_WINDOW);
            }
            other => panic!("unexpected mode {other:?}"),
        }
    }
}
