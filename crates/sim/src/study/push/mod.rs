//! The push-recovery study (`sim push`): for every cell (variant x Section II.A x push
//! direction x gait phase), the largest change of CoM velocity `dv` of a push that the robot
//! survives, found by bisection.
//!
//! Every walk of the study is the walk of `sim --push DIRECTION:DV@stepK:F` on flat ground with
//! the base configuration (default: 10 steps of 0.30 m and 0.8 s) and the variant's preset: one
//! push of `[push].duration` (default 0.1 s) at `[push].point` (default the waist), sized as the
//! impulse `M dv`, at fraction `F` of the single support of step `K` (or the middle of the
//! double support that ends it), with Section II.A (`[force_compensation]`) off, fed the known
//! force or the estimated one. A walk survives when its outcome is `walked`: it completed the
//! plan and stands at its end. No step adjustment: the footholds stay as planned.
//!
//! The bisection of a cell ([`run::bisect`]) works on the grid `low + k resolution` of the
//! bracket `[low, high]`: it walks at `low` (a cell whose low end falls is reported as such),
//! at `high` (a cell that survives it is reported as at least `high`), then halves
//! `[survived, failed]` until the two are one resolution apart. Bisection assumes that a robot
//! that survives `dv` survives every smaller push; `checks` further walks at evenly spaced
//! points below the result test that, and a cell in which one of them falls records the
//! smallest such `dv` (`check_failed`).
//!
//! A cell's walks are deterministic and run one after the other, cells in parallel, so the
//! results do not depend on the number of threads. A shard ([`Shard`]) is the cells whose index
//! is K modulo N; [`run::merge`] joins the shards into the files a single run writes.
//!
//! - [`run`]: running a study (or a shard) into a directory, and merging shard directories;
//! - [`table`]: `push.csv`, its rows written and read back;
//! - [`map`]: the map figure of a variant, `push-<variant>.png`.

pub mod map;
pub mod run;
pub mod table;

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::error::StudyError;
use super::plan::Shard;
use crate::config::{
    file, CompensationMode, PushDirection, PushSize, PushTrigger, Variant, WalkConfig,
};
use crate::run::walk::{TerrainSpec, WalkSpec};
use crate::world::scene::RobotModel;
use crate::SimError;

/// The `format` field of `push.json`.
pub const FORMAT: &str = "sim-push 1";
/// The definition of the study in a study directory.
pub const PUSH_JSON: &str = "push.json";
/// The table of the cells.
pub const PUSH_CSV: &str = "push.csv";
/// Largest `dv` of the bracket \[mm/s\]: the bound of `[push].magnitude` as a change of
/// velocity (5 m/s).
pub const MAX_DV_MMS: u32 = 5000;
/// Largest number of monotonicity checks per cell.
pub const MAX_CHECKS: usize = 10;
/// Largest number of cells (3 variants x 3 modes x 6 directions x 101 single-support phases
/// and the double support).
pub const MAX_CELLS: usize = 3 * 3 * 6 * 102;

/// Section II.A in a cell: off, or the force that enters `paux = -f z_h / (M g)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Compensation {
    Off,
    Known,
    Estimated,
}

impl Compensation {
    /// Every mode, in table order.
    pub const ALL: [Compensation; 3] = [
        Compensation::Off,
        Compensation::Known,
        Compensation::Estimated,
    ];

    /// `off`, `known` or `estimated`.
    pub fn name(self) -> &'static str {
        match self {
            Compensation::Off => "off",
            Compensation::Known => "known",
            Compensation::Estimated => "estimated",
        }
    }

    /// The mode of a name.
    pub fn from_name(name: &str) -> Option<Compensation> {
        Compensation::ALL.into_iter().find(|c| c.name() == name)
    }

    /// Sets `[force_compensation]` of `config` to this mode (the time constant stays).
    fn apply(self, config: &mut WalkConfig) {
        let fc = &mut config.force_compensation;
        match self {
            Compensation::Off => fc.enabled = false,
            Compensation::Known => {
                fc.enabled = true;
                fc.mode = CompensationMode::Known;
            }
            Compensation::Estimated => {
                fc.enabled = true;
                fc.mode = CompensationMode::Estimated;
            }
        }
    }
}

/// The gait phase of a push: a percentage of the single support of the pushed step, or the
/// middle of the double support that ends it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Phase {
    /// Percent of the single support, [0, 100].
    Single(u8),
    /// The middle of the double support.
    Double,
}

impl Phase {
    /// The phases of the issue: 20, 50 and 80 % of single support, and the double support.
    pub const DEFAULT: [Phase; 4] = [
        Phase::Single(20),
        Phase::Single(50),
        Phase::Single(80),
        Phase::Double,
    ];

    /// `ss20` (20 % of single support) or `ds`.
    pub fn name(self) -> String {
        match self {
            Phase::Single(p) => format!("ss{p}"),
            Phase::Double => "ds".into(),
        }
    }

    /// The phase of a name ([`Phase::name`]).
    pub fn from_name(name: &str) -> Option<Phase> {
        if name == "ds" {
            return Some(Phase::Double);
        }
        let percent: u8 = name.strip_prefix("ss")?.parse().ok()?;
        (percent <= 100 && name == format!("ss{percent}")).then_some(Phase::Single(percent))
    }
}

/// A speed of the bracket as written in files and messages: m/s with up to three decimals.
pub fn mms_text(mms: u32) -> String {
    (f64::from(mms) / 1000.0).to_string()
}

/// One cell of the study.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Cell {
    pub variant: Variant,
    pub compensation: Compensation,
    pub direction: PushDirection,
    pub phase: Phase,
}

/// A push-recovery study, as data: the source of truth, written as `push.json`.
#[derive(Debug, Clone, PartialEq)]
pub struct PushDefinition {
    /// The build of `sim` ([`super::build_version`]).
    pub version: String,
    /// Which robot model, by content ([`super::model_id`]).
    pub model: String,
    /// The configuration of every walk before the push and the cell's settings; its `[push]`
    /// gives the duration and the point of application.
    pub base: WalkConfig,
    /// At least one, distinct, in [`Variant::ALL`] order.
    pub variants: Vec<Variant>,
    /// At least one, distinct, in [`Compensation::ALL`] order.
    pub compensations: Vec<Compensation>,
    /// At least one, distinct, in [`PushDirection::ALL`] order.
    pub directions: Vec<PushDirection>,
    /// At least one, distinct, ascending (single-support percentages, then the double support).
    pub phases: Vec<Phase>,
    /// The pushed step, [1, `plan.steps`].
    pub step: usize,
    /// The bracket's low end \[mm/s\], [1, `high`).
    pub low: u32,
    /// The bracket's high end \[mm/s\], (`low`, [`MAX_DV_MMS`]].
    pub high: u32,
    /// The resolution \[mm/s\]: at least 1, dividing `high - low`.
    pub resolution: u32,
    /// Monotonicity checks per cell, [0, [`MAX_CHECKS`]].
    pub checks: usize,
    /// The shard these files hold, `None` for the whole study.
    pub shard: Option<Shard>,
}

/// `push.json`: the definition, numbers as text so that the file reads back exactly.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Wire {
    format: String,
    version: String,
    model: String,
    base_config: String,
    variants: Vec<String>,
    compensations: Vec<String>,
    directions: Vec<String>,
    phases: Vec<String>,
    step: usize,
    /// m/s.
    low: String,
    /// m/s.
    high: String,
    /// m/s.
    resolution: String,
    checks: usize,
    /// Number of cells of the whole study.
    cells: usize,
    shard: Option<Shard>,
}

fn ordered<T: PartialOrd>(items: &[T]) -> bool {
    !items.is_empty() && items.windows(2).all(|w| w[0] < w[1])
}

impl PushDefinition {
    /// Checks every field against its documented range. Errors: [`StudyError::Invalid`]
    /// naming the field.
    pub fn validate(&self) -> Result<(), StudyError> {
        let invalid = |field, reason: String| Err(StudyError::Invalid { field, reason });
        if !ordered(&self.variants) {
            return invalid(
                "variants",
                "not one or more of tau, no-tau, open-loop in that order".into(),
            );
        }
        if !ordered(&self.compensations) {
            return invalid(
                "compensations",
                "not one or more of off, known, estimated in that order".into(),
            );
        }
        let index = |d: &PushDirection| PushDirection::ALL.iter().position(|a| a == d);
        let directions: Vec<_> = self.directions.iter().map(index).collect();
        if !ordered(&directions) {
            return invalid(
                "directions",
                "not one or more of forward, backward, left, right, inward, outward in that \
                 order"
                    .into(),
            );
        }
        if let Some(Phase::Single(p)) = self.phases.iter().find(|p| **p > Phase::Single(100)) {
            return invalid(
                "phases",
                format!("ss{p} is more than 100 % of single support"),
            );
        }
        if !ordered(&self.phases) {
            return invalid(
                "phases",
                "not one or more of ssP (P percent of single support) ascending, then ds".into(),
            );
        }
        let steps = self.base.plan.steps;
        if !(1..=steps).contains(&self.step) {
            return invalid(
                "step",
                format!("{} is not a step of the plan, 1 to {steps}", self.step),
            );
        }
        if self.low == 0 || self.low >= self.high || self.high > MAX_DV_MMS {
            return invalid(
                "bracket",
                format!(
                    "{}..{} is not LOW..HIGH m/s with 0 < LOW < HIGH <= {}",
                    mms_text(self.low),
                    mms_text(self.high),
                    mms_text(MAX_DV_MMS)
                ),
            );
        }
        if self.resolution == 0 || !(self.high - self.low).is_multiple_of(self.resolution) {
            return invalid(
                "resolution",
                format!(
                    "{} m/s does not divide the bracket's width {} m/s",
                    mms_text(self.resolution),
                    mms_text(self.high - self.low)
                ),
            );
        }
        if self.checks > MAX_CHECKS {
            return invalid(
                "checks",
                format!("{} is not in 0..={MAX_CHECKS}", self.checks),
            );
        }
        if let Some(Err(reason)) = self.shard.map(Shard::check) {
            return invalid("shard", reason);
        }
        self.base
            .validate()
            .or_else(|e| invalid("base_config", format!("{}: {}", e.key, e.reason)))
    }
}

/// A valid push-recovery study.
#[derive(Debug, Clone, PartialEq)]
pub struct PushStudy {
    definition: PushDefinition,
}

impl PushStudy {
    /// The study of `definition`, if it is valid ([`PushDefinition::validate`]).
    pub fn new(definition: PushDefinition) -> Result<PushStudy, StudyError> {
        definition.validate()?;
        Ok(PushStudy { definition })
    }

    /// The definition.
    pub fn definition(&self) -> &PushDefinition {
        &self.definition
    }

    /// The number of cells of the whole study.
    pub fn cells(&self) -> usize {
        let d = &self.definition;
        d.variants.len() * d.compensations.len() * d.directions.len() * d.phases.len()
    }

    /// Cell `i` (`i < cells()`), in table order: variant, compensation, direction, phase.
    pub fn cell(&self, i: usize) -> Cell {
        let d = &self.definition;
        let (np, nd, nc) = (d.phases.len(), d.directions.len(), d.compensations.len());
        Cell {
            phase: d.phases[i % np],
            direction: d.directions[(i / np) % nd],
            compensation: d.compensations[(i / (np * nd)) % nc],
            variant: d.variants[i / (np * nd * nc)],
        }
    }

    /// The indices of the cells of its shard (all cells without one).
    pub fn indices(&self) -> Vec<usize> {
        match self.definition.shard {
            Some(s) => (s.index..self.cells()).step_by(s.count).collect(),
            None => (0..self.cells()).collect(),
        }
    }

    /// The same study, whole (without a shard): the definition a merge writes.
    pub fn whole(&self) -> PushStudy {
        let mut whole = self.clone();
        whole.definition.shard = None;
        whole
    }

    /// The walk of `cell` pushed with `dv_mms` \[mm/s\] on `model`.
    pub fn walk_spec(&self, cell: &Cell, dv_mms: u32, model: &RobotModel) -> WalkSpec {
        let d = &self.definition;
        let mut config = d.base.clone();
        let push = &mut config.push;
        push.enabled = true;
        push.direction = cell.direction;
        push.trigger = PushTrigger::Phase;
        push.step = d.step;
        match cell.phase {
            Phase::Single(p) => {
                push.phase = f64::from(p) / 100.0;
                push.double_support = false;
            }
            Phase::Double => push.double_support = true,
        }
        push.sized_by = PushSize::DeltaV;
        push.magnitude = f64::from(dv_mms) / 1000.0;
        cell.compensation.apply(&mut config);
        WalkSpec {
            terrain: TerrainSpec::Flat,
            config,
            variant: cell.variant,
            model: model.clone(),
        }
    }

    /// Cell `i` in words, for messages.
    pub fn describe(&self, i: usize) -> String {
        let c = self.cell(i);
        format!(
            "{}, II.A {}, {}, {}",
            c.variant.name(),
            c.compensation.name(),
            c.direction.name(),
            c.phase.name()
        )
    }

    fn wire(&self) -> Result<Wire, StudyError> {
        let d = &self.definition;
        Ok(Wire {
            format: FORMAT.into(),
            version: d.version.clone(),
            model: d.model.clone(),
            base_config: file::to_toml(&d.base)?,
            variants: d.variants.iter().map(|v| v.name().to_owned()).collect(),
            compensations: d.compensations.iter().map(|c| c.name().into()).collect(),
            directions: d.directions.iter().map(|v| v.name().to_owned()).collect(),
            phases: d.phases.iter().map(|p| p.name()).collect(),
            step: d.step,
            low: mms_text(d.low),
            high: mms_text(d.high),
            resolution: mms_text(d.resolution),
            checks: d.checks,
            cells: self.cells(),
            shard: d.shard,
        })
    }

    /// `push.json`: pretty JSON with a final line break.
    pub fn to_json(&self) -> Result<String, StudyError> {
        serde_json::to_string_pretty(&self.wire()?)
            .map(|s| s + "\n")
            .map_err(|e| {
                SimError::Encode {
                    what: "push.json",
                    reason: e.to_string(),
                }
                .into()
            })
    }

    /// The study of `text`, the contents of the `push.json` at `path`: every field parsed and
    /// checked like an input, and the file checked to be what this build writes for it.
    /// Errors: [`StudyError::File`] naming the field.
    pub fn from_json(path: &Path, text: &str) -> Result<PushStudy, StudyError> {
        let bad = |location: &str, reason: String| StudyError::file(path, location, reason);
        let wire: Wire = serde_json::from_str(text).map_err(|e| bad("file", e.to_string()))?;
        if wire.format != FORMAT {
            return Err(bad(
                "format",
                format!("{:?} is not {FORMAT:?}", wire.format),
            ));
        }
        fn names<T>(
            bad: &dyn Fn(&str, String) -> StudyError,
            field: &str,
            items: &[String],
            parse: impl Fn(&str) -> Option<T>,
        ) -> Result<Vec<T>, StudyError> {
            items
                .iter()
                .map(|n| parse(n).ok_or_else(|| bad(field, format!("unknown name {n:?}"))))
                .collect()
        }
        let speed = |field: &str, text: &str| {
            parse_mms(text).ok_or_else(|| bad(field, format!("{text:?} is not a speed in m/s")))
        };
        let definition = PushDefinition {
            version: wire.version.clone(),
            model: wire.model.clone(),
            base: file::parse(path, &wire.base_config)?,
            variants: names(&bad, "variants", &wire.variants, Variant::from_name)?,
            compensations: names(
                &bad,
                "compensations",
                &wire.compensations,
                Compensation::from_name,
            )?,
            directions: names(
                &bad,
                "directions",
                &wire.directions,
                PushDirection::from_name,
            )?,
            phases: names(&bad, "phases", &wire.phases, Phase::from_name)?,
            step: wire.step,
            low: speed("low", &wire.low)?,
            high: speed("high", &wire.high)?,
            resolution: speed("resolution", &wire.resolution)?,
            checks: wire.checks,
            shard: wire.shard,
        };
        let study = PushStudy::new(definition).map_err(|e| match e {
            StudyError::Invalid { field, reason } => bad(field, reason),
            other => other,
        })?;
        if study.wire()? != wire {
            return Err(bad(
                "file",
                "not what this build of sim writes for the definition it holds".into(),
            ));
        }
        Ok(study)
    }
}

/// A speed in m/s with at most three decimals as mm/s (`None` for anything else, negative
/// numbers and more than [`MAX_DV_MMS`] included).
pub fn parse_mms(text: &str) -> Option<u32> {
    let v: f64 = text.trim().parse().ok()?;
    let mms = (v * 1000.0).round();
    ((v * 1000.0 - mms).abs() < 1e-6 && (0.0..=f64::from(MAX_DV_MMS)).contains(&mms))
        .then_some(mms as u32)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::{build_version, model_id};

    pub(crate) fn definition() -> PushDefinition {
        PushDefinition {
            version: build_version(),
            model: model_id(&RobotModel::Embedded).unwrap(),
            base: WalkConfig::default(),
            variants: vec![Variant::Tau, Variant::OpenLoop],
            compensations: vec![Compensation::Off, Compensation::Estimated],
            directions: vec![PushDirection::Forward, PushDirection::Inward],
            phases: Phase::DEFAULT.to_vec(),
            step: 4,
            low: 50,
            high: 1550,
            resolution: 10,
            checks: 1,
            shard: Some(Shard { index: 1, count: 3 }),
        }
    }

    #[test]
    fn cells_are_in_table_order_and_the_file_reads_back() {
        let study = PushStudy::new(definition()).unwrap();
        assert_eq!(study.cells(), 2 * 2 * 2 * 4);
        assert_eq!(
            study.cell(5),
            Cell {
                variant: Variant::Tau,
                compensation: Compensation::Off,
                direction: PushDirection::Inward,
                phase: Phase::Single(50),
            }
        );
        assert_eq!(study.cell(31).variant, Variant::OpenLoop);
        assert_eq!(study.cell(31).phase, Phase::Double);
        assert_eq!(study.indices(), (1..32).step_by(3).collect::<Vec<_>>());
        let json = study.to_json().unwrap();
        assert!(json.contains("\"low\": \"0.05\""), "{json}");
        let back = PushStudy::from_json(Path::new("push.json"), &json).unwrap();
        assert_eq!(back, study);
        let e = PushStudy::from_json(
            Path::new("d/push.json"),
            &json.replace("\"ss50\"", "\"s5\""),
        )
        .unwrap_err()
        .to_string();
        assert!(e.starts_with("d/push.json: phases: "), "{e}");
        // A spec pushes the cell's way.
        let spec = study.walk_spec(&study.cell(7), 300, &RobotModel::Embedded);
        let push = spec.config.push;
        assert!(push.enabled && push.double_support && push.step == 4);
        assert_eq!(push.magnitude, 0.3);
        assert_eq!(push.direction, PushDirection::Inward);
        assert!(!spec.config.force_compensation.enabled);
        let spec = study.walk_spec(&study.cell(8), 300, &RobotModel::Embedded);
        assert!(spec.config.force_compensation.enabled);
        assert_eq!(spec.config.push.phase, 0.2);
    }

    #[test]
    fn names_and_speeds_parse_exactly() {
        for p in Phase::DEFAULT {
            assert_eq!(Phase::from_name(&p.name()), Some(p));
        }
        for bad in ["ss", "ss101", "ss050", "s50", "ss-1", "dd"] {
            assert_eq!(Phase::from_name(bad), None, "{bad}");
        }
        assert_eq!(parse_mms("0.3"), Some(300));
        assert_eq!(parse_mms("1.55"), Some(1550));
        assert_eq!(parse_mms("0.0005"), None);
        assert_eq!(parse_mms("-0.1"), None);
        assert_eq!(parse_mms("6"), None);
        assert_eq!(mms_text(50), "0.05");
    }

    #[test]
    fn a_definition_out_of_range_is_refused_naming_the_field() {
        type Change = fn(&mut PushDefinition);
        let cases: [(Change, &str); 10] = [
            (|d| d.variants.clear(), "variants"),
            (|d| d.compensations.reverse(), "compensations"),
            (|d| d.directions.reverse(), "directions"),
            (|d| d.phases.reverse(), "phases"),
            (|d| d.phases = vec![Phase::Single(101)], "phases"),
            (|d| d.step = 11, "step"),
            (|d| d.low = 0, "bracket"),
            (|d| d.high = 5001, "bracket"),
            (|d| d.resolution = 7, "resolution"),
            (|d| d.checks = MAX_CHECKS + 1, "checks"),
        ];
        for (change, field) in cases {
            let mut d = definition();
            change(&mut d);
            let e = PushStudy::new(d).unwrap_err();
            assert!(
                matches!(&e, StudyError::Invalid { field: f, .. } if *f == field),
                "{field}: {e}"
            );
        }
    }
}
