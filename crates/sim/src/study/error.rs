//! The errors of a study, one variant per cause. The command line turns them into
//! [`SimError`]s that name its flags (`cmd::sweep`); the layers below keep their own errors,
//! carried in [`StudyError::Sim`].

use std::path::PathBuf;

use super::grid::MAX_CONFIGS;
use super::plan::{RunId, MAX_RUNS};
use crate::config::ConfigError;
use crate::SimError;

/// Everything that can go wrong in defining, running, resuming or merging a study.
#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    /// A layer below failed: a configuration value, the robot model, a walk that cannot be
    /// prepared, a file that cannot be read or written.
    #[error(transparent)]
    Sim(#[from] SimError),
    /// A field of the definition is out of its range (`field` names it as `sweep.json` does).
    #[error("{field}: {reason}")]
    Invalid { field: &'static str, reason: String },
    /// A key is swept by two axes (`axis` as `key=V1,V2,...`).
    #[error("{axis}: this key is already swept by an earlier axis")]
    DuplicateAxis { axis: String },
    /// The grid would hold more than [`MAX_CONFIGS`] configurations.
    #[error("{axis}: the grid would exceed {MAX_CONFIGS} configurations")]
    TooManyConfigurations { axis: String },
    /// Two configurations of the grid are the same walk (`label` and `other` as `key=value`).
    #[error("{label}: gives the same configuration as {other}")]
    SameConfiguration { label: String, other: String },
    /// The run list would hold more than [`MAX_RUNS`] runs.
    #[error(
        "the sweep has {amplitudes} amplitudes x {configs} configurations x {seeds} seeds x \
         {variants} variants, more than the limit of {MAX_RUNS} runs"
    )]
    TooManyRuns {
        amplitudes: usize,
        configs: usize,
        seeds: u64,
        variants: usize,
    },
    /// A file of a study directory does not hold what it should: `location` is `line N`,
    /// `line N, column C`, a field of `sweep.json`, or `file`.
    #[error("{path}: {location}: {reason}")]
    File {
        path: PathBuf,
        location: String,
        reason: String,
    },
    /// A directory to resume holds runs but no definition.
    #[error(
        "{dir} holds runs but no sweep.json, so they cannot be matched to this sweep",
        dir = dir.display()
    )]
    RunsWithoutDefinition { dir: PathBuf },
    /// A directory to resume was written by another build of `sim`.
    #[error(
        "{dir} was written by sim {theirs}, this is sim {ours}; its runs would mix results of \
         two builds",
        dir = dir.display()
    )]
    OtherBuild {
        dir: PathBuf,
        theirs: String,
        ours: String,
    },
    /// A directory to resume holds another study.
    #[error(
        "{dir} holds another sweep (its {d} differ; see sweep.json)",
        dir = dir.display(),
        d = differences.join(", ")
    )]
    AnotherStudy {
        dir: PathBuf,
        differences: Vec<&'static str>,
    },
    /// A run to resume was computed with another MuJoCo version.
    #[error(
        "run {id} in {dir} was computed with MuJoCo {theirs}, this is MuJoCo {ours}",
        dir = dir.display()
    )]
    OtherMujoco {
        id: RunId,
        dir: PathBuf,
        theirs: String,
        ours: String,
    },
    /// A directory to merge holds no definition.
    #[error(
        "{dir} has no sweep.json (not the output of sim sweep)",
        dir = dir.display()
    )]
    NoDefinition { dir: PathBuf },
    /// A variant to compare (`sim sweep pair`) is not one of the sweep's.
    #[error("the sweep in {dir} has no {variant} runs", dir = dir.display())]
    VariantNotSwept { dir: PathBuf, variant: &'static str },
    /// Two directories to merge hold different studies.
    #[error(
        "{first} and {other} hold different sweeps (their {d} differ)",
        first = first.display(),
        other = other.display(),
        d = differences.join(", ")
    )]
    DifferentStudies {
        first: PathBuf,
        other: PathBuf,
        differences: Vec<&'static str>,
    },
    /// A directory is given twice to a merge (`also`: under another name).
    #[error("{dir} is given twice{also}", dir = dir.display(), also = match also {
        Some(a) => format!(" (also as {})", a.display()),
        None => String::new(),
    })]
    GivenTwice { dir: PathBuf, also: Option<PathBuf> },
    /// A run is in two directories of a merge (`run` describes it).
    #[error(
        "run {id} ({run}) is in both {first} and {second}",
        first = first.display(),
        second = second.display()
    )]
    InTwoDirectories {
        id: RunId,
        run: String,
        first: PathBuf,
        second: PathBuf,
    },
    /// The directories of a merge were written by different builds of `sim` (`versions`:
    /// each version with the first directory of it).
    #[error(
        "the directories were written by different builds of sim ({v}); their results may \
         differ",
        v = versions
            .iter()
            .map(|(v, d)| format!("{v} in {}", d.display()))
            .collect::<Vec<_>>()
            .join(", ")
    )]
    MixedBuilds { versions: Vec<(String, PathBuf)> },
    /// A directory is being written by another process (it holds the directory's lock).
    #[error(
        "{dir} is being written by another sim process (a sweep, or a merge into it)",
        dir = dir.display()
    )]
    Locked { dir: PathBuf },
    /// A directory to merge is being written by another process.
    #[error(
        "{dir} is being written by another sim process; merge it once that has ended",
        dir = dir.display()
    )]
    InputLocked { dir: PathBuf },
    /// The runs of a merge were computed with different MuJoCo versions.
    #[error(
        "the runs were computed with different MuJoCo versions ({v}); their results are not \
         comparable",
        v = versions.join(", ")
    )]
    MixedMujoco { versions: Vec<String> },
    /// Runs of the study are in none of the directories of a merge.
    #[error(
        "{missing} of {total} runs are missing, the first run {first_id} ({first_run}, run \
         {first_index} of the list); the directories hold shards [{s}]",
        s = shards.join(", ")
    )]
    Missing {
        missing: usize,
        total: usize,
        first_id: RunId,
        first_run: String,
        first_index: usize,
        shards: Vec<String>,
    },
    /// The output directory of a merge is one of its inputs.
    #[error(
        "{dir} is one of the shard directories; merge into another one",
        dir = dir.display()
    )]
    OutputIsInput { dir: PathBuf },
    /// A walk of a push-recovery cell could not run (not a fall: an error of the run).
    #[error("cell {cell}: a walk could not run: {reason}")]
    CellFailed { cell: String, reason: String },
    /// The worker threads could not be started.
    #[error("cannot start the worker threads: {0}")]
    Threads(String),
}

/// A configuration error met by a study (a `--set` axis, the base configuration) is the
/// layer's own, carried in [`StudyError::Sim`].
impl From<ConfigError> for StudyError {
    fn from(e: ConfigError) -> StudyError {
        StudyError::Sim(e.into())
    }
}

impl StudyError {
    /// A [`StudyError::File`] error.
    pub fn file(
        path: impl Into<PathBuf>,
        location: impl Into<String>,
        reason: impl Into<String>,
    ) -> StudyError {
        StudyError::File {
            path: path.into(),
            location: location.into(),
            reason: reason.into(),
        }
    }
}
