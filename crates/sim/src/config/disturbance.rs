//! The sections of external force: `[push]` (one short shove during the walk),
//! `[external_force]` (a sustained force, constant or a profile over time) and
//! `[force_compensation]` (the paper's Section II.A: the force enters the auxiliary ZMP as
//! `paux = -f z_h / (M g)`).
//!
//! The forces are applied by the simulation ([`crate::run::disturbance`]), never by the
//! controller; the controller learns of them only through its measurements (a force sensor at
//! the point of contact, or the estimate from its own sensors,
//! [`crate::control::force_compensation`]). `[push]` and `[external_force]` are off by
//! default; `[force_compensation]` is on (the estimated force, a quarter of it through `paux`:
//! docs/external-force.md#the-walking-speed-under-a-sustained-force), and without a force it
//! adds only the estimate's noise to `paux`.
//!
//! Units: N, N s, m/s, s. A push's direction is in the robot's heading frame when it starts
//! (the mean planned yaw of the feet, [`crate::run::disturbance::direction_xy`]: on a straight
//! walk the world's axes, `x` the walking direction, `y` to the left); a sustained force is in
//! world axes.

use serde::{Deserialize, Deserializer, Serialize};

use super::{in_range, KeyError, PlanConfig};

/// Largest time of a push trigger or of a sustained force's start, duration or profile row
/// \[s\].
pub const MAX_FORCE_TIME: f64 = 1000.0;
/// Largest component of a sustained force \[N\].
pub const MAX_SUSTAINED_FORCE: f64 = 2000.0;
/// Largest number of rows of a force profile.
pub const MAX_PROFILE_ROWS: usize = 1000;

/// Where an external force acts on the robot: a point fixed in one of its bodies. A force at a
/// point off that body's centre of mass also turns it (the simulation applies the torque
/// `r x f` too).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ForcePoint {
    /// The origin of the `WAIST` body, the midpoint of the two hip centres (0.65 m above the
    /// soles in half-sitting, 0.15 m below the walking CoM height).
    Waist,
    /// The centre of the torso box of `CHEST_LINK1` (1.16 m above the soles in half-sitting).
    Chest,
}

impl ForcePoint {
    /// Name used in files and summaries.
    pub fn name(self) -> &'static str {
        match self {
            ForcePoint::Waist => "waist",
            ForcePoint::Chest => "chest",
        }
    }
}

/// Direction of a push, in the robot's heading frame when it starts (`forward` along the mean
/// planned yaw of the feet; the world's `+x` on a straight walk). `inward` and `outward` are
/// lateral and taken relative to the foot that
/// carries the robot at the push: in single support of step `k` its stance foot; in the double
/// support that ends step `k` the foot that has just landed (it carries the next single
/// support); with a time trigger the stance foot of the step under way (the first stance foot
/// before the first step, the last foot that landed after the last). `outward` points from the
/// walking line to that foot's side (the left foot: `+y`), `inward` the other way, towards the
/// swinging (or trailing) foot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PushDirection {
    /// `+x`.
    Forward,
    /// `-x`.
    Backward,
    /// `+y`.
    Left,
    /// `-y`.
    Right,
    /// Lateral, towards the walking line from the supporting foot.
    Inward,
    /// Lateral, away from the walking line on the supporting foot's side.
    Outward,
}

impl PushDirection {
    /// Every direction, in the order of the docs.
    pub const ALL: [PushDirection; 6] = [
        PushDirection::Forward,
        PushDirection::Backward,
        PushDirection::Left,
        PushDirection::Right,
        PushDirection::Inward,
        PushDirection::Outward,
    ];

    /// Name used in files and summaries.
    pub fn name(self) -> &'static str {
        match self {
            PushDirection::Forward => "forward",
            PushDirection::Backward => "backward",
            PushDirection::Left => "left",
            PushDirection::Right => "right",
            PushDirection::Inward => "inward",
            PushDirection::Outward => "outward",
        }
    }

    /// The direction of a name.
    pub fn from_name(name: &str) -> Option<PushDirection> {
        PushDirection::ALL.into_iter().find(|d| d.name() == name)
    }
}

/// When a push starts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PushTrigger {
    /// At a phase of the gait: when the controller's virtual time passes the phase's planned
    /// virtual time (so a walk slowed or quickened by eq. (28) is pushed at the same phase).
    Phase,
    /// At a time after the controller starts (the clock `tau` is compared with).
    Time,
}

/// What [`PushConfig::magnitude`] gives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PushSize {
    /// A change of CoM velocity `dv` [m/s]: impulse `M dv` with `M` the robot's mass from the
    /// model.
    DeltaV,
    /// An impulse [N s].
    Impulse,
    /// A force \[N\].
    Force,
}

impl PushSize {
    /// Name used in files and summaries.
    pub fn name(self) -> &'static str {
        match self {
            PushSize::DeltaV => "delta_v",
            PushSize::Impulse => "impulse",
            PushSize::Force => "force",
        }
    }

    /// Upper bound of the magnitude in this unit (m/s, N s, N).
    pub fn max(self) -> f64 {
        match self {
            PushSize::DeltaV => 5.0,
            PushSize::Impulse => 500.0,
            PushSize::Force => 10000.0,
        }
    }
}

/// `[push]`: one short, constant horizontal force during the walk (a shove, as push-recovery
/// benchmarks apply it), off unless `enabled`.
///
/// It starts at a gait phase (`trigger = "phase"`: `phase` of the single support of step
/// `step`, or with `double_support` the middle of the double support that ends that step) or at
/// a time (`trigger = "time"`), and acts for `duration` (rounded to whole physics steps, at
/// least one) with the force that gives its size: `magnitude` as a change of CoM velocity, an
/// impulse or a force (`sized_by`). The summary records when it acted and the impulse applied.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PushConfig {
    pub enabled: bool,
    pub direction: PushDirection,
    pub trigger: PushTrigger,
    /// The step (1-based swing number) whose phase starts the push, [1, `plan.steps`]
    /// (checked against `plan.steps` when the push is on with `trigger = "phase"`, else against
    /// the largest plan, 1000).
    pub step: usize,
    /// Fraction of that step's single support at which it starts, [0, 1] (1: its end).
    pub phase: f64,
    /// Start at the middle of the double support that ends the step instead of at `phase`.
    pub double_support: bool,
    /// Start \[s\] after the controller starts (`trigger = "time"`), [0, 1000].
    pub time: f64,
    /// What `magnitude` gives: `delta_v` [m/s], `impulse` [N s] or `force` \[N\].
    pub sized_by: PushSize,
    /// Size of the push in the unit of `sized_by`: (0, 5] m/s, (0, 500] N s, (0, 10000] N.
    pub magnitude: f64,
    /// How long it acts \[s\], [0.001, 1].
    pub duration: f64,
    pub point: ForcePoint,
}

impl Default for PushConfig {
    fn default() -> Self {
        PushConfig {
            enabled: false,
            direction: PushDirection::Forward,
            trigger: PushTrigger::Phase,
            step: 3,
            phase: 0.5,
            double_support: false,
            time: 0.0,
            sized_by: PushSize::DeltaV,
            magnitude: 0.3,
            duration: 0.1,
            point: ForcePoint::Waist,
        }
    }
}

/// `[external_force]`: a sustained horizontal force, off unless `enabled`: from `start` \[s\]
/// after the controller starts, for `duration` (0: until the run ends), either the constant
/// `force` or, when `profile` has rows, the piecewise-linear profile of its rows `[t, fx, fy]`
/// (`t` after `start`; before the first row the first row's force, after the last the last
/// row's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExternalForceConfig {
    pub enabled: bool,
    pub point: ForcePoint,
    /// \[s\] after the controller starts, [0, 1000].
    pub start: f64,
    /// \[s\], [0, 1000]; 0: until the end of the run.
    pub duration: f64,
    /// The constant force `[fx, fy]` \[N\], each in [-2000, 2000].
    #[serde(deserialize_with = "super::exactly")]
    pub force: [f64; 2],
    /// Rows `[t, fx, fy]` (\[s\] after `start`, strictly increasing, in [0, 1000]; \[N\], each in
    /// [-2000, 2000]); at most 1000 rows; empty: the constant `force`.
    #[serde(deserialize_with = "rows_of_three")]
    pub profile: Vec<[f64; 3]>,
}

impl Default for ExternalForceConfig {
    fn default() -> Self {
        ExternalForceConfig {
            enabled: false,
            point: ForcePoint::Waist,
            start: 0.0,
            duration: 0.0,
            force: [0.0; 2],
            profile: Vec::new(),
        }
    }
}

impl ExternalForceConfig {
    /// The force `[fx, fy]` at `s` seconds after `start` (before the end of `duration`): the
    /// constant force, or the profile interpolated linearly (held beyond its ends).
    pub fn force_at(&self, s: f64) -> [f64; 2] {
        let rows = &self.profile;
        let (Some(first), Some(last)) = (rows.first(), rows.last()) else {
            return self.force;
        };
        if s <= first[0] {
            return [first[1], first[2]];
        }
        if s >= last[0] {
            return [last[1], last[2]];
        }
        // The first row after s; it exists and is not the first row (s lies inside).
        let i = rows.partition_point(|r| r[0] <= s).clamp(1, rows.len() - 1);
        let (a, b) = (rows[i - 1], rows[i]);
        let w = (s - a[0]) / (b[0] - a[0]);
        [a[1] + w * (b[1] - a[1]), a[2] + w * (b[2] - a[2])]
    }
}

/// Rows of exactly three numbers: a longer or shorter row is an error, not cut or padded.
fn rows_of_three<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<[f64; 3]>, D::Error> {
    let rows = Vec::<Vec<f64>>::deserialize(d)?;
    rows.into_iter()
        .enumerate()
        .map(|(i, row)| {
            let len = row.len();
            row.try_into().map_err(|_| {
                serde::de::Error::invalid_length(
                    len,
                    &format!("row {i} of exactly 3 numbers [t, fx, fy]").as_str(),
                )
            })
        })
        .collect()
}

/// Where the force of Section II.A comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum CompensationMode {
    /// A force sensor at the point of contact measures the force (as when the robot pushes a
    /// cart with its hands): the applied external force, pushes included.
    Known,
    /// Estimated from the robot's own sensors (foot force sensors, IMU, joint angles), see
    /// [`crate::control::force_compensation`].
    Estimated,
}

impl CompensationMode {
    /// Name used in files and summaries.
    pub fn name(self) -> &'static str {
        match self {
            CompensationMode::Known => "known",
            CompensationMode::Estimated => "estimated",
        }
    }
}

/// Which way the Section II.A term `-f z_h / (M g)` reaches the pattern generator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CompensationPath {
    /// Added to the `paux` of eq. (29), realised through the inverse system (eq. 22 or 23),
    /// as the paper's Section II.A writes it. The stabilised inverse of eq. (23) realises
    /// little of a sustained `paux` (the paper's Fig. 9(a)).
    Auxiliary,
    /// Added to the reference ZMP of the whole preview horizon, held constant over it (the
    /// pattern plans as if the force persisted at its current value):
    /// [`zmp_core::BipedPattern::step_with`] (`CycleInput::reference_shift`). A sustained force then shifts the pattern's
    /// CoM against it by `f z_h / (M g)`.
    Reference,
    /// The share `auxiliary_share` of the term through `paux` (as `Auxiliary`: the resets of
    /// eq. 24 with eq. 28 turn it into a change of walking speed), the rest through the preview
    /// reference (as `Reference`: the pattern's CoM leans against that part of the force).
    Split,
}

impl CompensationPath {
    /// Name used in files and summaries.
    pub fn name(self) -> &'static str {
        match self {
            CompensationPath::Auxiliary => "auxiliary",
            CompensationPath::Reference => "reference",
            CompensationPath::Split => "split",
        }
    }
}

/// `[force_compensation]`: Section II.A, an external horizontal force `f` on the CoM is
/// equivalent to the auxiliary ZMP `paux = -f z_h / (M g)` (`z_h` = `preview.zc`, `g` =
/// `preview.g`, `M` the robot's mass from the model); with it on, that term is added per axis
/// to the `paux` of eq. (29), in every variant that has the feedback (the open-loop variant has
/// no auxiliary ZMP). The force estimate is computed in every walk (and logged); this switch
/// only decides whether it (or the sensed force) enters `paux`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ForceCompensationConfig {
    pub enabled: bool,
    /// `known` (force sensor at the point of contact) or `estimated` (own sensors).
    pub mode: CompensationMode,
    /// Time constant of the estimator's first-order low-pass filter \[s\], (0, 1].
    pub time_constant: f64,
    /// `auxiliary` (into `paux`, the paper's form) or `reference` (into the preview
    /// reference, held constant over the horizon) or `split` (`auxiliary_share` of it into
    /// `paux`, the rest into the reference); applied alike to every variant with `paux`.
    pub path: CompensationPath,
    /// With `path = "split"`: the share of the term that enters `paux`, \[0, 1\] (1 is
    /// `auxiliary`, 0 is `reference`); unused by the other paths.
    pub auxiliary_share: f64,
}

impl Default for ForceCompensationConfig {
    fn default() -> Self {
        ForceCompensationConfig {
            enabled: true,
            mode: CompensationMode::Estimated,
            time_constant: 0.05,
            path: CompensationPath::Split,
            auxiliary_share: 0.25,
        }
    }
}

/// Checks `[push]` (with the plan it refers to), `[external_force]` and
/// `[force_compensation]`; the error names the first offending key.
pub fn validate(
    push: &PushConfig,
    sustained: &ExternalForceConfig,
    compensation: &ForceCompensationConfig,
    plan: &PlanConfig,
) -> Result<(), KeyError> {
    let bad = |key: &str, reason: String| KeyError {
        key: key.to_owned(),
        reason,
    };
    // The step must exist in the plan only when it triggers a push (so that `--steps 2` does
    // not trip over the default step of a push that is off).
    let last = if push.enabled && push.trigger == PushTrigger::Phase {
        plan.steps
    } else {
        super::MAX_STEPS
    };
    if !(1..=last).contains(&push.step) {
        let limit = if last == plan.steps {
            format!("plan.steps = {last}")
        } else {
            last.to_string()
        };
        return Err(bad(
            "push.step",
            format!("must be in [1, {limit}], got {}", push.step),
        ));
    }
    in_range("push.phase", push.phase, 0.0, 1.0, false)?;
    in_range("push.time", push.time, 0.0, MAX_FORCE_TIME, false)?;
    let max = push.sized_by.max();
    in_range("push.magnitude", push.magnitude, 0.0, max, true).map_err(|e| {
        bad(
            &e.key,
            format!("{} (push.sized_by = {})", e.reason, push.sized_by.name()),
        )
    })?;
    in_range("push.duration", push.duration, 0.001, 1.0, false)?;
    let s = sustained;
    in_range("external_force.start", s.start, 0.0, MAX_FORCE_TIME, false)?;
    in_range(
        "external_force.duration",
        s.duration,
        0.0,
        MAX_FORCE_TIME,
        false,
    )?;
    for f in s.force {
        in_range(
            "external_force.force",
            f,
            -MAX_SUSTAINED_FORCE,
            MAX_SUSTAINED_FORCE,
            false,
        )?;
    }
    if s.profile.len() > MAX_PROFILE_ROWS {
        return Err(bad(
            "external_force.profile",
            format!("has {} rows, at most {MAX_PROFILE_ROWS}", s.profile.len()),
        ));
    }
    let mut previous: Option<f64> = None;
    for (i, row) in s.profile.iter().enumerate() {
        let [t, fx, fy] = *row;
        let row_error =
            |reason: String| bad("external_force.profile", format!("row {i}: {reason}"));
        if !(t.is_finite() && (0.0..=MAX_FORCE_TIME).contains(&t)) {
            return Err(row_error(format!(
                "time must be in [0, {MAX_FORCE_TIME}], got {}",
                super::number(t)
            )));
        }
        if previous.is_some_and(|p| t <= p) {
            return Err(row_error(format!(
                "times must increase strictly, got {} after {}",
                super::number(t),
                super::number(previous.unwrap_or(0.0))
            )));
        }
        previous = Some(t);
        for f in [fx, fy] {
            if !(f.is_finite() && f.abs() <= MAX_SUSTAINED_FORCE) {
                return Err(row_error(format!(
                    "force must be in [-{MAX_SUSTAINED_FORCE}, {MAX_SUSTAINED_FORCE}], got {}",
                    super::number(f)
                )));
            }
        }
    }
    in_range(
        "force_compensation.time_constant",
        compensation.time_constant,
        0.0,
        1.0,
        true,
    )?;
    in_range(
        "force_compensation.auxiliary_share",
        compensation.auxiliary_share,
        0.0,
        1.0,
        false,
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(push: PushConfig, sustained: ExternalForceConfig) -> Result<(), KeyError> {
        validate(
            &push,
            &sustained,
            &ForceCompensationConfig::default(),
            &PlanConfig::default(),
        )
    }

    #[test]
    fn defaults_are_valid_and_bad_values_are_named() {
        check(PushConfig::default(), ExternalForceConfig::default()).unwrap();
        let key = |push: PushConfig, sustained: ExternalForceConfig| {
            check(push, sustained).unwrap_err().key
        };
        let d = PushConfig::default;
        let e = ExternalForceConfig::default;
        let on = || PushConfig {
            enabled: true,
            ..d()
        };
        assert_eq!(key(PushConfig { step: 11, ..on() }, e()), "push.step");
        // A push that is off may name any step of a plan.
        check(PushConfig { step: 11, ..d() }, e()).unwrap();
        assert_eq!(key(PushConfig { step: 0, ..d() }, e()), "push.step");
        assert_eq!(key(PushConfig { phase: 1.01, ..d() }, e()), "push.phase");
        assert_eq!(
            key(
                PushConfig {
                    magnitude: 6.0,
                    ..d()
                },
                e()
            ),
            "push.magnitude"
        );
        // 6 is a fine force.
        check(
            PushConfig {
                magnitude: 6.0,
                sized_by: PushSize::Force,
                ..d()
            },
            e(),
        )
        .unwrap();
        assert_eq!(
            key(
                PushConfig {
                    duration: 0.0,
                    ..d()
                },
                e()
            ),
            "push.duration"
        );
        let rows = |profile: Vec<[f64; 3]>| ExternalForceConfig { profile, ..e() };
        let msg = check(d(), rows(vec![[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]])).unwrap_err();
        assert_eq!(msg.key, "external_force.profile");
        assert!(
            msg.reason.starts_with("row 1: times must increase"),
            "{msg:?}"
        );
        let msg = check(d(), rows(vec![[0.5, 3000.0, 0.0]])).unwrap_err();
        assert!(msg.reason.starts_with("row 0: force"), "{msg:?}");
        let force = ExternalForceConfig {
            force: [0.0, f64::NAN],
            ..e()
        };
        assert_eq!(key(d(), force), "external_force.force");
    }

    #[test]
    fn profile_rows_have_exactly_three_numbers() {
        let parse = |rows: &str| {
            toml::from_str::<crate::config::WalkConfig>(&format!(
                "[external_force]\nprofile = {rows}\n"
            ))
        };
        let ok = parse("[[0.0, 1.0, 2.0], [1.5, 3.0, 4.0]]").unwrap();
        assert_eq!(
            ok.external_force.profile,
            [[0.0, 1.0, 2.0], [1.5, 3.0, 4.0]]
        );
        for bad in ["[[0.0, 0.0, 0.0, 0.0]]", "[[0.0, 0.0]]", "[0.0, 0.0, 0.0]"] {
            assert!(parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn a_profile_is_interpolated_and_held_beyond_its_ends() {
        let c = ExternalForceConfig {
            force: [9.0, 9.0],
            profile: vec![[1.0, 0.0, 10.0], [2.0, 50.0, -10.0], [4.0, 50.0, 0.0]],
            ..ExternalForceConfig::default()
        };
        assert_eq!(c.force_at(0.0), [0.0, 10.0]);
        assert_eq!(c.force_at(1.5), [25.0, 0.0]);
        assert_eq!(c.force_at(2.0), [50.0, -10.0]);
        assert_eq!(c.force_at(3.0), [50.0, -5.0]);
        assert_eq!(c.force_at(10.0), [50.0, 0.0]);
        let constant = ExternalForceConfig {
            force: [9.0, -3.0],
            ..ExternalForceConfig::default()
        };
        assert_eq!(constant.force_at(123.0), [9.0, -3.0]);
    }
}
