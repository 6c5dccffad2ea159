//! What a study is, as data: its definition ([`StudyDefinition`], the source of truth), and the
//! study it defines ([`Study`]: the definition with its grid and run list). `sweep.json` is the
//! definition's serde form; `--resume` and `sim sweep merge` read it back into a
//! [`StudyDefinition`] and check that what it records (configuration hashes, run count) is
//! what this build derives from it.

use std::collections::HashMap;
use std::ops::Range;
use std::path::Path;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::error::StudyError;
use super::grid::{axes_of, Axis, Grid};
use super::plan::{Plan, RunId, RunSpec, Shard};
use crate::config::{file, Variant, WalkConfig};
use crate::run::walk::{TerrainSpec, WalkSpec};
use crate::world::scene::RobotModel;
use crate::world::terrain::MAX_AMPLITUDE;
use crate::SimError;

/// The `format` field of `sweep.json`.
pub const FORMAT: &str = "sim-sweep 2";

/// The version of this build of `sim`: the crate version, and the git commit it was built from
/// when the build could read it.
pub fn build_version() -> String {
    match option_env!("SIM_BUILD_COMMIT") {
        Some(commit) => format!("{} (git {commit})", env!("CARGO_PKG_VERSION")),
        None => env!("CARGO_PKG_VERSION").to_owned(),
    }
}

/// A study of closed-loop walks on random plates: every (amplitude, configuration, seed,
/// variant), the configurations being the base with every combination of the axes' values.
///
/// Every run is the walk of `sim --terrain random --amplitude A --seed S` with the variant's
/// preset over its configuration: random plates of the step length whose heights are uniform in
/// `[-A, A]`. Amplitude 0 is the same kind of scene with every plate at height 0 (not the
/// flat-ground scene), so the only thing that changes along the amplitude axis is the plate
/// heights.
#[derive(Debug, Clone, PartialEq)]
pub struct StudyDefinition {
    /// The build of `sim` that computes the runs ([`build_version`]); runs of two builds are
    /// not mixed unless asked for.
    pub version: String,
    /// Plate height amplitudes \[m\]: at least one, ascending, distinct, each in
    /// `[0, MAX_AMPLITUDE]`.
    pub amplitudes: Vec<f64>,
    /// Terrain seeds: a non-empty half-open range.
    pub seeds: Range<u64>,
    /// The variants: at least one, distinct, in [`Variant::EVERY`] order.
    pub variants: Vec<Variant>,
    /// Which robot model, by content ([`model_id`]).
    pub model: String,
    /// The base configuration (every walk's steps included), valid.
    pub base: WalkConfig,
    /// The swept keys and their values.
    pub axes: Vec<Axis>,
    /// The shard of the run list these files hold; `None` for the whole study.
    pub shard: Option<Shard>,
}

/// The model field of [`StudyDefinition`]: `built-in sha256:<hex>` or `file sha256:<hex>`,
/// the first 8 bytes of the SHA-256 of the model's MJCF text.
pub fn model_id(model: &RobotModel) -> Result<String, SimError> {
    let digest = Sha256::digest(model.xml()?.as_bytes());
    let hex: String = digest[..8].iter().map(|b| format!("{b:02x}")).collect();
    let kind = match model {
        RobotModel::Embedded => "built-in",
        RobotModel::File(_) => "file",
    };
    Ok(format!("{kind} sha256:{hex}"))
}

/// Checks that `model` is the study's, whose [`model_id`] is `expected`: a study is resumed,
/// merged or run with the model it was defined with. Errors: [`StudyError::Invalid`] (`model`).
pub fn check_model(model: &RobotModel, expected: &str) -> Result<(), StudyError> {
    let id = model_id(model)?;
    if id != expected {
        return Err(StudyError::Invalid {
            field: "model",
            reason: format!("the model given is {id}, the study's is {expected}"),
        });
    }
    Ok(())
}

impl StudyDefinition {
    /// Checks every field against its documented range (the axes are checked by
    /// [`Grid::new`]). Errors: [`StudyError::Invalid`] naming the field.
    pub fn validate(&self) -> Result<(), StudyError> {
        let invalid = |field, reason: String| Err(StudyError::Invalid { field, reason });
        if self.amplitudes.is_empty() {
            return invalid("amplitudes", "no amplitude".into());
        }
        if let Some(a) = self
            .amplitudes
            .iter()
            .find(|a| !(0.0..=MAX_AMPLITUDE).contains(*a))
        {
            return invalid(
                "amplitudes",
                format!("{a} is not a number of metres in [0, {MAX_AMPLITUDE}]"),
            );
        }
        if self.amplitudes.windows(2).any(|w| w[0] >= w[1]) {
            return invalid("amplitudes", "not ascending without duplicates".into());
        }
        if self.seeds.start >= self.seeds.end {
            return invalid(
                "seeds",
                format!(
                    "{}..{} is empty: A..B holds the seeds A to B - 1, so B must exceed A",
                    self.seeds.start, self.seeds.end
                ),
            );
        }
        if self.variants.is_empty() || self.variants.windows(2).any(|w| w[0] >= w[1]) {
            return invalid(
                "variants",
                "not one or more of tau, no-time-shift, no-tau, open-loop in that order".into(),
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

/// A valid study: its definition, the grid of its configurations and its run list.
#[derive(Debug, Clone)]
pub struct Study {
    definition: StudyDefinition,
    grid: Grid,
    plan: Plan,
}

/// One configuration of the grid in `sweep.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
struct ConfigEntry {
    /// The values of the swept keys, as given.
    values: Vec<String>,
    /// [`file::short_hash`] of the configuration.
    hash: String,
}

/// `sweep.json`: the definition, with numbers written as `sim` prints them (strings) so that
/// the file reads back exactly, and what follows from it (the configurations with their
/// hashes, the number of runs) so that another build can tell whether it derives the same.
/// Everything but `shard` is the same for every shard of one study, on every machine; it holds
/// nothing that depends on the node or the time.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Wire {
    /// [`FORMAT`].
    format: String,
    /// [`StudyDefinition::version`].
    version: String,
    amplitudes: Vec<String>,
    /// `A..B`.
    seeds: String,
    variants: Vec<String>,
    /// Steps of each walk.
    steps: usize,
    /// [`model_id`].
    model: String,
    /// The base configuration as TOML.
    base_config: String,
    /// The axes as `key=V1,V2,...`, in order.
    sets: Vec<String>,
    /// The swept keys.
    keys: Vec<String>,
    /// Every configuration of the grid, in grid order.
    configs: Vec<ConfigEntry>,
    /// Number of runs of the whole study.
    runs: usize,
    /// The shard these files hold, `null` for the whole study.
    shard: Option<Shard>,
}

/// The names of the fields of `sweep.json` in which `a` and `b` differ.
fn wire_differences(a: &Wire, b: &Wire) -> Vec<&'static str> {
    [
        ("format", a.format == b.format),
        ("version", a.version == b.version),
        ("amplitudes", a.amplitudes == b.amplitudes),
        ("seeds", a.seeds == b.seeds),
        ("variants", a.variants == b.variants),
        ("steps", a.steps == b.steps),
        ("model", a.model == b.model),
        ("base_config", a.base_config == b.base_config),
        ("sets", a.sets == b.sets),
        ("keys", a.keys == b.keys),
        ("configs", a.configs == b.configs),
        ("runs", a.runs == b.runs),
        ("shard", a.shard == b.shard),
    ]
    .into_iter()
    .filter_map(|(name, same)| (!same).then_some(name))
    .collect()
}

/// `A..B` as [`Wire::seeds`] writes it.
fn parse_seed_range(text: &str) -> Option<Range<u64>> {
    let (a, b) = text.split_once("..")?;
    Some(a.parse().ok()?..b.parse().ok()?)
}

impl Study {
    /// The study of `definition`, if it is valid ([`StudyDefinition::validate`],
    /// [`Grid::new`], [`Plan::new`]).
    pub fn new(definition: StudyDefinition) -> Result<Study, StudyError> {
        definition.validate()?;
        let grid = Grid::new(&definition.base, &definition.axes)?;
        let plan = Plan::new(
            definition.amplitudes.clone(),
            grid.len(),
            definition.seeds.clone(),
            definition.variants.clone(),
        )?;
        Ok(Study {
            definition,
            grid,
            plan,
        })
    }

    /// The definition.
    pub fn definition(&self) -> &StudyDefinition {
        &self.definition
    }

    /// The configurations.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// The run list of the whole study.
    pub fn plan(&self) -> &Plan {
        &self.plan
    }

    /// The shard these files hold, `None` for the whole study.
    pub fn shard(&self) -> Option<Shard> {
        self.definition.shard
    }

    /// Steps of each walk.
    pub fn steps(&self) -> usize {
        self.definition.base.plan.steps
    }

    /// The same study, whole (without a shard) and computed by `version`: the definition a
    /// merge writes.
    pub fn whole(&self, version: String) -> Study {
        let mut whole = self.clone();
        whole.definition.shard = None;
        whole.definition.version = version;
        whole
    }

    /// The indices of the runs of its shard (all runs without one), in run-list order.
    pub fn indices(&self) -> Vec<usize> {
        self.plan.indices(self.definition.shard)
    }

    /// The id of `spec`, a run of this study.
    pub fn run_id(&self, spec: &RunSpec) -> RunId {
        RunId::of(spec, &self.grid.hashes[spec.config])
    }

    /// The ids of the runs `indices`, mapped to their index.
    pub fn ids(&self, indices: &[usize]) -> HashMap<RunId, usize> {
        indices
            .iter()
            .map(|&i| (self.run_id(&self.plan.spec(i)), i))
            .collect()
    }

    /// The walk of `spec` on `model`: its plates and its configuration (the variant is applied
    /// by the walk).
    pub fn walk_spec(&self, spec: &RunSpec, model: &RobotModel) -> WalkSpec {
        WalkSpec {
            terrain: TerrainSpec::Random {
                seed: spec.seed,
                amplitude: spec.amplitude,
            },
            config: self.grid.config(spec.config).clone(),
            variant: spec.variant,
            model: model.clone(),
        }
    }

    /// Run `index` in words, for messages: `amplitude A, key=value, seed S, variant`.
    pub fn describe(&self, index: usize) -> String {
        let spec = self.plan.spec(index);
        let label = self.grid.label(spec.config);
        format!(
            "amplitude {}, {label}{}seed {}, {}",
            spec.amplitude,
            if label.is_empty() { "" } else { ", " },
            spec.seed,
            spec.variant.name()
        )
    }

    fn wire(&self) -> Result<Wire, StudyError> {
        let d = &self.definition;
        Ok(Wire {
            format: FORMAT.into(),
            version: d.version.clone(),
            amplitudes: d.amplitudes.iter().map(f64::to_string).collect(),
            seeds: format!("{}..{}", d.seeds.start, d.seeds.end),
            variants: d.variants.iter().map(|v| v.name().to_owned()).collect(),
            steps: self.steps(),
            model: d.model.clone(),
            base_config: file::to_toml(&d.base)?,
            sets: d.axes.iter().map(Axis::to_string).collect(),
            keys: self.grid.keys.clone(),
            configs: self
                .grid
                .configs
                .iter()
                .zip(&self.grid.hashes)
                .map(|((values, _), hash)| ConfigEntry {
                    values: values.clone(),
                    hash: hash.clone(),
                })
                .collect(),
            runs: self.plan.len(),
            shard: d.shard,
        })
    }

    /// The fields of `sweep.json` in which `self` and `other` differ (`shard` included).
    pub fn differences(&self, other: &Study) -> Result<Vec<&'static str>, StudyError> {
        Ok(wire_differences(&self.wire()?, &other.wire()?))
    }

    /// `sweep.json`: pretty JSON with a final line break.
    pub fn to_json(&self) -> Result<String, StudyError> {
        serde_json::to_string_pretty(&self.wire()?)
            .map(|s| s + "\n")
            .map_err(|e| {
                SimError::Encode {
                    what: "sweep.json",
                    reason: e.to_string(),
                }
                .into()
            })
    }

    /// The study of `text`, the contents of the `sweep.json` at `path`: every field parsed and
    /// checked like an input, and what the file records of the grid and the run count checked
    /// against what this build derives. Errors: [`StudyError::File`] naming the field.
    pub fn from_json(path: &Path, text: &str) -> Result<Study, StudyError> {
        let bad = |location: &str, reason: String| StudyError::file(path, location, reason);
        // The format first, so that the file of another format is named as such.
        #[derive(Deserialize)]
        struct Format {
            format: String,
        }
        let format: Format = serde_json::from_str(text).map_err(|e| bad("file", e.to_string()))?;
        if format.format != FORMAT {
            return Err(bad(
                "format",
                format!(
                    "{:?} is not {FORMAT:?} (written by another version of sim)",
                    format.format
                ),
            ));
        }
        let wire: Wire = serde_json::from_str(text).map_err(|e| bad("file", e.to_string()))?;
        if wire.version.is_empty() {
            return Err(bad("version", "is empty".into()));
        }
        let amplitudes = wire
            .amplitudes
            .iter()
            .map(|a| {
                a.parse::<f64>()
                    .map_err(|_| bad("amplitudes", format!("{a:?} is not a number")))
            })
            .collect::<Result<Vec<f64>, _>>()?;
        let seeds = parse_seed_range(&wire.seeds)
            .ok_or_else(|| bad("seeds", format!("{:?} is not a range A..B", wire.seeds)))?;
        let variants = wire
            .variants
            .iter()
            .map(|v| {
                Variant::from_name(v)
                    .ok_or_else(|| bad("variants", format!("unknown variant {v:?}")))
            })
            .collect::<Result<Vec<Variant>, _>>()?;
        let base = file::parse(path, &wire.base_config)?;
        if wire.steps != base.plan.steps {
            return Err(bad(
                "steps",
                format!(
                    "{} is not the steps of base_config ({})",
                    wire.steps, base.plan.steps
                ),
            ));
        }
        if let Some(c) = wire
            .configs
            .iter()
            .find(|c| c.values.len() != wire.keys.len())
        {
            return Err(bad(
                "configs",
                format!(
                    "{:?} does not hold one value per key ({})",
                    c.values,
                    wire.keys.len()
                ),
            ));
        }
        let values: Vec<&[String]> = wire.configs.iter().map(|c| c.values.as_slice()).collect();
        let definition = StudyDefinition {
            version: wire.version.clone(),
            amplitudes,
            seeds,
            variants,
            model: wire.model.clone(),
            base,
            axes: axes_of(&wire.keys, &values),
            shard: wire.shard,
        };
        let study = Study::new(definition).map_err(|e| match e {
            StudyError::Invalid { field, reason } => bad(field, reason),
            other => bad("configs", other.to_string()),
        })?;
        let again = study.wire()?;
        if again.configs != wire.configs || again.keys != wire.keys {
            return Err(bad(
                "configs",
                "the configurations rebuilt from base_config and the values do not have the \
                 recorded hashes (written by another version of sim?)"
                    .into(),
            ));
        }
        for (field, same) in [
            ("sets", again.sets == wire.sets),
            ("runs", again.runs == wire.runs),
            ("amplitudes", again.amplitudes == wire.amplitudes),
        ] {
            if !same {
                return Err(bad(
                    field,
                    format!("not what the definition gives (see {})", path.display()),
                ));
            }
        }
        Ok(study)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn axis(key: &str, values: &[&str]) -> Axis {
        Axis {
            key: key.into(),
            values: values.iter().map(|v| (*v).to_owned()).collect(),
        }
    }

    fn definition() -> StudyDefinition {
        let mut base = WalkConfig::default();
        base.plan.steps = 4;
        StudyDefinition {
            version: build_version(),
            amplitudes: vec![0.0, 0.02],
            seeds: 0..3,
            variants: Variant::ALL.to_vec(),
            model: model_id(&RobotModel::Embedded).unwrap(),
            base,
            axes: vec![
                axis("feedback.x.k3", &["0", "0.1"]),
                axis("plan.steps", &["3", "4"]),
            ],
            shard: Some(Shard { index: 1, count: 3 }),
        }
    }

    #[test]
    fn the_definition_writes_and_reads_back_the_same_study() {
        let study = Study::new(definition()).unwrap();
        assert_eq!(study.plan().len(), 2 * 4 * 3 * 3);
        let json = study.to_json().unwrap();
        assert!(
            json.contains("\"sets\": [\n    \"feedback.x.k3=0,0.1\",\n    \"plan.steps=3,4\"\n  ]")
        );
        let back = Study::from_json(Path::new("sweep.json"), &json).unwrap();
        assert_eq!(back.definition(), study.definition());
        assert_eq!(back.grid().hashes, study.grid().hashes);
        assert_eq!(back.to_json().unwrap(), json);
        assert!(back.differences(&study).unwrap().is_empty());
        let whole = study.whole(build_version());
        assert_eq!(whole.differences(&study).unwrap(), ["shard"]);
        let other = study.whole("0.0.0".into());
        assert_eq!(other.differences(&study).unwrap(), ["version", "shard"]);
        assert_eq!(
            study.describe(1),
            "amplitude 0, feedback.x.k3=0 plan.steps=3, seed 0, no-tau"
        );
    }

    #[test]
    fn a_definition_out_of_range_is_refused_naming_the_field() {
        type Change = fn(&mut StudyDefinition);
        let cases: [(Change, &str); 6] = [
            (|d| d.amplitudes = vec![], "amplitudes"),
            (|d| d.amplitudes = vec![0.02, 0.01], "amplitudes"),
            (|d| d.amplitudes = vec![f64::NAN], "amplitudes"),
            (|d| d.seeds = 3..3, "seeds"),
            (
                |d| d.variants = vec![Variant::OpenLoop, Variant::Tau],
                "variants",
            ),
            (|d| d.shard = Some(Shard { index: 3, count: 3 }), "shard"),
        ];
        for (change, field) in cases {
            let mut d = definition();
            change(&mut d);
            let e = Study::new(d).unwrap_err();
            assert!(
                matches!(&e, StudyError::Invalid { field: f, .. } if *f == field),
                "{field}: {e}"
            );
        }
    }

    #[test]
    fn an_edited_definition_file_is_refused_naming_the_field() {
        let json = Study::new(definition()).unwrap().to_json().unwrap();
        let path = Path::new("dir/sweep.json");
        let version = format!("\"{}\"", build_version());
        for (from, to, location) in [
            ("\"0.02\"", "\"x\"", "amplitudes"),
            ("\"0.02\"", "\"0.9\"", "amplitudes"),
            ("\"0..3\"", "\"3..0\"", "seeds"),
            ("\"0..3\"", "\"0-3\"", "seeds"),
            ("\"no-tau\"", "\"fast\"", "variants"),
            ("\"steps\": 4", "\"steps\": 5", "steps"),
            ("\"runs\": 72", "\"runs\": 71", "runs"),
            ("\"plan.steps=3,4\"", "\"plan.steps=3\"", "sets"),
            ("\"sim-sweep 2\"", "\"sim-sweep 1\"", "format"),
            (version.as_str(), "\"\"", "version"),
        ] {
            assert!(json.contains(from), "{from}");
            let e = Study::from_json(path, &json.replacen(from, to, 1))
                .unwrap_err()
                .to_string();
            assert!(
                e.starts_with(&format!("dir/sweep.json: {location}: ")),
                "{from} -> {to}: {e}"
            );
        }
        // A hash that this build does not derive.
        let hash = Study::new(definition()).unwrap().grid().hashes[0].clone();
        let e = Study::from_json(path, &json.replacen(&hash, "000000000000", 1))
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("configs: ") && e.contains("recorded hashes"),
            "{e}"
        );
        let e = Study::from_json(path, "{}").unwrap_err().to_string();
        assert!(e.starts_with("dir/sweep.json: file: "), "{e}");
    }
}
