//! What a sweep is, as data: the run list ([`Plan`]), the stable id of a run ([`RunId`]), the
//! shard ([`Shard`]) and the definition written to `sweep.json` ([`Definition`]), which lets
//! `--resume` and `sim sweep merge` check that files belong to one sweep.

use std::fmt;
use std::ops::Range;

use serde::{Deserialize, Serialize};
use sha2::{Digest, Sha256};

use super::Grid;
use crate::config::Variant;
use crate::SimError;

/// Largest number of runs of one sweep (amplitudes x configurations x seeds x variants).
pub const MAX_RUNS: usize = 1_000_000;

/// The `format` field of `sweep.json`.
pub const FORMAT: &str = "sim-sweep 1";

/// One run of the sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSpec {
    pub amplitude: f64,
    /// Index of the configuration in the grid ([`Grid::configs`]).
    pub config: usize,
    pub seed: u64,
    pub variant: Variant,
}

/// The stable id of a run: the first 8 bytes of the SHA-256 of its terrain, seed, amplitude,
/// variant and configuration hash ([`crate::config::file::short_hash`]); written as 16 hex
/// digits. The same run has the same id on every machine, in every shard and in every sweep
/// that contains it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct RunId(pub u64);

impl RunId {
    /// The id of `spec`, whose configuration has the short hash `config_hash`.
    pub fn of(spec: &RunSpec, config_hash: &str) -> RunId {
        let text = format!(
            "terrain=random\nseed={}\namplitude={}\nvariant={}\nconfig={config_hash}\n",
            spec.seed,
            spec.amplitude,
            spec.variant.name()
        );
        let digest = Sha256::digest(text.as_bytes());
        let mut bytes = [0u8; 8];
        bytes.copy_from_slice(&digest[..8]);
        RunId(u64::from_be_bytes(bytes))
    }

    /// Parses 16 lower-case hex digits.
    pub fn parse(text: &str) -> Option<RunId> {
        let hex = text.len() == 16 && text.bytes().all(|b| matches!(b, b'0'..=b'9' | b'a'..=b'f'));
        if hex {
            u64::from_str_radix(text, 16).ok().map(RunId)
        } else {
            None
        }
    }
}

impl fmt::Display for RunId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:016x}", self.0)
    }
}

/// The run list of a sweep: every (amplitude, configuration, seed, variant), in output order
/// (amplitude ascending, configuration in grid order, seed ascending, variant in
/// [`Variant::ALL`] order). Run `i` is [`Plan::spec`]`(i)`; it is not stored, so a plan of
/// [`MAX_RUNS`] costs nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub amplitudes: Vec<f64>,
    pub configs: usize,
    pub seeds: Range<u64>,
    pub variants: Vec<Variant>,
}

impl Plan {
    /// The plan, if it has at most [`MAX_RUNS`] runs; else a `--seeds` error that names the
    /// four factors.
    pub fn new(
        amplitudes: Vec<f64>,
        configs: usize,
        seeds: Range<u64>,
        variants: Vec<Variant>,
    ) -> Result<Plan, SimError> {
        let seed_count = seeds.end.saturating_sub(seeds.start);
        let runs = [
            amplitudes.len() as u64,
            configs as u64,
            variants.len() as u64,
        ]
        .into_iter()
        .try_fold(seed_count, u64::checked_mul)
        .filter(|&n| n <= MAX_RUNS as u64);
        if runs.is_none() {
            return Err(SimError::flag(
                "--seeds/--amplitudes/--set",
                format!(
                    "the sweep has {} amplitudes x {configs} configurations x {seed_count} seeds \
                     x {} variants, more than the limit of {MAX_RUNS} runs",
                    amplitudes.len(),
                    variants.len()
                ),
            ));
        }
        Ok(Plan {
            amplitudes,
            configs,
            seeds,
            variants,
        })
    }

    fn seed_count(&self) -> usize {
        // At most MAX_RUNS (checked in `new`).
        (self.seeds.end - self.seeds.start) as usize
    }

    /// The number of runs.
    pub fn len(&self) -> usize {
        self.amplitudes.len() * self.configs * self.seed_count() * self.variants.len()
    }

    /// Whether the plan has no run.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Run `i` (`i < len()`).
    pub fn spec(&self, i: usize) -> RunSpec {
        let nv = self.variants.len();
        let ns = self.seed_count();
        let v = i % nv;
        let s = (i / nv) % ns;
        let c = (i / (nv * ns)) % self.configs;
        let a = i / (nv * ns * self.configs);
        RunSpec {
            amplitude: self.amplitudes[a],
            config: c,
            seed: self.seeds.start + s as u64,
            variant: self.variants[v],
        }
    }

    /// The (amplitude, configuration, variant) cell of run `i`, as an index in the order of
    /// `success.csv` (amplitude, configuration, variant).
    pub fn cell(&self, i: usize) -> usize {
        let nv = self.variants.len();
        let ns = self.seed_count();
        let v = i % nv;
        let ac = i / (nv * ns);
        ac * nv + v
    }

    /// The number of cells ([`Plan::cell`]).
    pub fn cells(&self) -> usize {
        self.amplitudes.len() * self.configs * self.variants.len()
    }

    /// The indices of the runs of `shard` (all runs without one).
    pub fn indices(&self, shard: Option<Shard>) -> Vec<usize> {
        match shard {
            Some(s) => (s.index..self.len()).step_by(s.count).collect(),
            None => (0..self.len()).collect(),
        }
    }
}

/// Shard `index` of `count`: the runs whose index in the run list is `index` modulo `count`.
/// Interleaving gives every shard the same mix of amplitudes, configurations and variants, so
/// shards cost about the same.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    pub index: usize,
    pub count: usize,
}

/// One configuration of the grid in `sweep.json`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ConfigEntry {
    /// The values of the swept keys, as given.
    pub values: Vec<String>,
    /// [`crate::config::file::short_hash`] of the configuration.
    pub hash: String,
}

/// The definition of a sweep, `sweep.json`. Numbers are written as `sim` prints them (strings),
/// so that the file reads back exactly. Everything here but `shard` is the same for every shard
/// of one sweep, on every machine; it holds nothing that depends on the node or the time.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Definition {
    /// [`FORMAT`].
    pub format: String,
    pub amplitudes: Vec<String>,
    /// `A..B`.
    pub seeds: String,
    pub variants: Vec<String>,
    /// Steps of each walk.
    pub steps: usize,
    /// `built-in sha256:<hex>` or `file sha256:<hex>`: which robot model, by content.
    pub model: String,
    /// The base configuration (file and `--steps` applied) as TOML.
    pub base_config: String,
    /// The grid as `key=V1,V2,...`, one per swept key, in order.
    pub sets: Vec<String>,
    /// The swept keys.
    pub keys: Vec<String>,
    /// Every configuration of the grid, in grid order.
    pub configs: Vec<ConfigEntry>,
    /// Number of runs of the whole sweep.
    pub runs: usize,
    /// The shard these files hold, `null` for the whole sweep.
    pub shard: Option<Shard>,
}

impl Definition {
    /// The definition of `plan` over `grid`, whose base configuration is `base_config` (TOML)
    /// with `steps` steps.
    pub fn new(
        plan: &Plan,
        grid: &Grid,
        model: String,
        (base_config, steps): (String, usize),
        shard: Option<Shard>,
    ) -> Definition {
        let sets = grid
            .keys
            .iter()
            .enumerate()
            .map(|(k, key)| {
                let mut values: Vec<&str> = Vec::new();
                for (given, _) in &grid.configs {
                    if !values.contains(&given[k].as_str()) {
                        values.push(&given[k]);
                    }
                }
                format!("{key}={}", values.join(","))
            })
            .collect();
        Definition {
            format: FORMAT.into(),
            amplitudes: plan.amplitudes.iter().map(|a| a.to_string()).collect(),
            seeds: format!("{}..{}", plan.seeds.start, plan.seeds.end),
            variants: plan.variants.iter().map(|v| v.name().to_owned()).collect(),
            steps,
            model,
            base_config,
            sets,
            keys: grid.keys.clone(),
            configs: grid
                .configs
                .iter()
                .zip(&grid.hashes)
                .map(|((values, _), hash)| ConfigEntry {
                    values: values.clone(),
                    hash: hash.clone(),
                })
                .collect(),
            runs: plan.len(),
            shard,
        }
    }

    /// The fields in which `self` and `other` differ (`shard` included), by name.
    pub fn differences(&self, other: &Definition) -> Vec<&'static str> {
        let mut d = Vec::new();
        let mut check = |name, same: bool| {
            if !same {
                d.push(name);
            }
        };
        check("format", self.format == other.format);
        check("amplitudes", self.amplitudes == other.amplitudes);
        check("seeds", self.seeds == other.seeds);
        check("variants", self.variants == other.variants);
        check("steps", self.steps == other.steps);
        check("model", self.model == other.model);
        check("base_config", self.base_config == other.base_config);
        check("sets", self.sets == other.sets);
        check("keys", self.keys == other.keys);
        check("configs", self.configs == other.configs);
        check("runs", self.runs == other.runs);
        check("shard", self.shard == other.shard);
        d
    }

    /// `sweep.json`: pretty JSON with a final line break.
    pub fn to_json(&self) -> Result<String, SimError> {
        serde_json::to_string_pretty(self)
            .map(|s| s + "\n")
            .map_err(|e| SimError::Encode {
                what: "sweep.json",
                reason: e.to_string(),
            })
    }
}

/// The model field of [`Definition`] for the MJCF text `xml`.
pub fn model_id(built_in: bool, xml: &str) -> String {
    let digest = Sha256::digest(xml.as_bytes());
    let hex: String = digest[..8].iter().map(|b| format!("{b:02x}")).collect();
    format!(
        "{} sha256:{hex}",
        if built_in { "built-in" } else { "file" }
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plan() -> Plan {
        Plan::new(
            vec![0.0, 0.02],
            3,
            5..9,
            vec![Variant::Tau, Variant::OpenLoop],
        )
        .unwrap()
    }

    #[test]
    fn the_plan_enumerates_runs_in_output_order() {
        let p = plan();
        assert_eq!(p.len(), 2 * 3 * 4 * 2);
        let mut expected = Vec::new();
        for a in [0.0, 0.02] {
            for config in 0..3 {
                for seed in 5..9 {
                    for variant in [Variant::Tau, Variant::OpenLoop] {
                        expected.push(RunSpec {
                            amplitude: a,
                            config,
                            seed,
                            variant,
                        });
                    }
                }
            }
        }
        let got: Vec<RunSpec> = (0..p.len()).map(|i| p.spec(i)).collect();
        assert_eq!(got, expected);
        // Cells in (amplitude, configuration, variant) order.
        assert_eq!(p.cells(), 12);
        for i in 0..p.len() {
            let s = p.spec(i);
            let a = usize::from(s.amplitude > 0.0);
            let v = usize::from(s.variant == Variant::OpenLoop);
            assert_eq!(p.cell(i), (a * 3 + s.config) * 2 + v);
        }
    }

    #[test]
    fn shards_partition_the_plan_interleaved() {
        let p = plan();
        let mut seen = vec![0; p.len()];
        for index in 0..5 {
            let shard = Shard { index, count: 5 };
            let mine = p.indices(Some(shard));
            assert!(mine.iter().all(|i| i % 5 == index));
            for i in mine {
                seen[i] += 1;
            }
        }
        assert!(seen.iter().all(|&n| n == 1));
        assert_eq!(p.indices(None), (0..p.len()).collect::<Vec<_>>());
        // More shards than runs: the last ones are empty.
        assert!(p
            .indices(Some(Shard {
                index: 60,
                count: 61
            }))
            .is_empty());
    }

    #[test]
    fn too_many_runs_are_refused_before_anything_is_built() {
        let e = Plan::new(vec![0.0; 10], 10, 0..10_001, vec![Variant::Tau]).unwrap_err();
        assert!(
            e.to_string().starts_with("--seeds/--amplitudes/--set: "),
            "{e}"
        );
        assert!(e.to_string().contains("1000000"), "{e}");
        let e = Plan::new(vec![0.0], 1, 0..u64::MAX, Variant::ALL.to_vec()).unwrap_err();
        assert!(e.to_string().contains("limit"), "{e}");
        assert_eq!(
            Plan::new(vec![0.0; 10], 10, 0..10_000, vec![Variant::Tau])
                .unwrap()
                .len(),
            MAX_RUNS
        );
    }

    #[test]
    fn run_ids_are_stable_and_distinct() {
        let spec = RunSpec {
            amplitude: 0.02,
            config: 0,
            seed: 3,
            variant: Variant::Tau,
        };
        let id = RunId::of(&spec, "0123456789ab");
        // The config index is not part of the id: only what the run is.
        assert_eq!(
            id,
            RunId::of(&RunSpec { config: 7, ..spec }, "0123456789ab")
        );
        assert_ne!(id, RunId::of(&spec, "0123456789ac"));
        assert_ne!(id, RunId::of(&RunSpec { seed: 4, ..spec }, "0123456789ab"));
        assert_ne!(
            id,
            RunId::of(
                &RunSpec {
                    amplitude: 0.03,
                    ..spec
                },
                "0123456789ab"
            )
        );
        assert_ne!(
            id,
            RunId::of(
                &RunSpec {
                    variant: Variant::NoTau,
                    ..spec
                },
                "0123456789ab"
            )
        );
        let text = id.to_string();
        assert_eq!(text.len(), 16);
        assert_eq!(RunId::parse(&text), Some(id));
        for bad in [
            "",
            "0123",
            "0123456789abcdeg",
            "0123456789ABCDEF",
            "+123456789abcdef",
        ] {
            assert_eq!(RunId::parse(bad), None, "{bad}");
        }
    }
}
