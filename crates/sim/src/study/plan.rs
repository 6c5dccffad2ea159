//! The run list of a study ([`Plan`]), one run of it ([`RunSpec`]), the stable id of a run
//! ([`RunId`]) and the shard of the list a process runs ([`Shard`]).

use std::fmt;
use std::ops::Range;

use serde::{Deserialize, Serialize, Serializer};
use sha2::{Digest, Sha256};

use super::error::StudyError;
use crate::config::Variant;

/// Largest number of runs of one sweep (amplitudes x configurations x seeds x variants).
pub const MAX_RUNS: usize = 1_000_000;

/// Largest number of shards (a shard holds at least one run of the largest study).
pub const MAX_SHARDS: usize = MAX_RUNS;

/// One run of the sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunSpec {
    pub amplitude: f64,
    /// Index of the configuration in the grid ([`super::grid::Grid::configs`]).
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

/// As its 16 hex digits.
impl Serialize for RunId {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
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
    /// The plan, if it has at most [`MAX_RUNS`] runs; else [`StudyError::TooManyRuns`], which
    /// names the four factors.
    pub fn new(
        amplitudes: Vec<f64>,
        configs: usize,
        seeds: Range<u64>,
        variants: Vec<Variant>,
    ) -> Result<Plan, StudyError> {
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
            return Err(StudyError::TooManyRuns {
                amplitudes: amplitudes.len(),
                configs,
                seeds: seed_count,
                variants: variants.len(),
            });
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

    /// The number of runs of `shard` (all runs without one).
    pub fn count(&self, shard: Option<Shard>) -> usize {
        match shard {
            Some(s) => self.len().saturating_sub(s.index).div_ceil(s.count.max(1)),
            None => self.len(),
        }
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

impl Shard {
    /// Why this is not shard K of N with K < N <= [`MAX_SHARDS`], if it is not.
    pub fn check(self) -> Result<(), String> {
        if self.count == 0 || self.count > MAX_SHARDS || self.index >= self.count {
            return Err(format!(
                "{}/{} is not shard K of N with K < N <= {MAX_SHARDS}",
                self.index, self.count
            ));
        }
        Ok(())
    }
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
        for index in 0..7 {
            let shard = Some(Shard { index, count: 7 });
            assert_eq!(p.count(shard), p.indices(shard).len());
        }
        assert_eq!(p.count(None), p.len());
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
            matches!(e, StudyError::TooManyRuns { seeds: 10_001, .. }),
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
