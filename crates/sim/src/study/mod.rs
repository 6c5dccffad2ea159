//! Studies: many closed-loop walks run as one, and their results. Today's kind is the sweep of
//! `sim sweep` — every (plate height amplitude, configuration, seed, variant) — and the success
//! rate of each variant and configuration against the amplitude.
//!
//! A study is defined by data, not by command-line flags: a [`StudyDefinition`] (amplitudes,
//! seeds, variants, the base configuration and the axes swept over it, the robot model by
//! content, the shard) is validated into a [`Study`] with its [`Grid`] of configurations and
//! its run list ([`Plan`]: amplitude ascending, configuration in grid order, seed ascending,
//! variant; at most [`MAX_RUNS`] runs). Each run has a stable id ([`RunId`]): a hash of its
//! terrain, seed, amplitude, variant and configuration. A shard ([`Shard`]) is the runs whose
//! index is K modulo N; the shards of one study are joined by [`merge()`] into the same bytes
//! one machine writes.
//!
//! - [`definition`]: the definition, the study, and `sweep.json` (the definition's serde form,
//!   read back without the command line);
//! - [`grid`], [`plan`]: the configurations, the run list, run ids and shards;
//! - [`exec`]: the parallel executor (rayon, deterministic), reporting to a [`Progress`];
//! - [`stats`], [`report`]: success rates with Wilson intervals, and `success.png`;
//! - [`table`], [`journal`], [`store`]: the rows and their CSV tables, the journal of a running
//!   study, and a study directory written and read back;
//! - [`session`], [`merge()`]: running (and resuming) a study into a directory, and merging
//!   shard directories;
//! - [`pairing`]: two variants of a sweep compared seed by seed (median difference, sign test).
//!
//! [`push`] is the push-recovery study (`sim push`): the largest push survived per cell, by
//! bisection, with its own definition (`push.json`), table (`push.csv`), maps and merge; it
//! uses the executor's pool, the shards and the output files of the sweep.
//!
//! Nothing here prints or parses flags; errors are [`StudyError`]s, which the command line
//! turns into its own.

pub mod definition;
pub mod error;
pub mod exec;
pub mod grid;
pub mod journal;
pub mod merge;
pub mod pairing;
pub mod plan;
pub mod push;
pub mod report;
pub mod session;
pub mod stats;
pub mod store;
pub mod table;

pub use definition::{build_version, model_id, Study, StudyDefinition};
pub use error::StudyError;
pub use exec::{NoProgress, Progress, MAX_JOBS};
pub use grid::{Axis, Grid, MAX_CONFIGS};
pub use merge::{merge, MergeOptions, Merged};
pub use plan::{Plan, RunId, RunSpec, Shard, MAX_RUNS, MAX_SHARDS};
pub use session::Session;
pub use stats::{wilson_interval, SuccessRate, Z_95};
pub use store::Report;
pub use table::{Metrics, NodeInfo, Row, RunResult};
