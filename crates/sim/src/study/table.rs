//! The rows of a study and the CSV tables that hold them (csv + serde).
//!
//! - `runs.csv`: the header ([`runs_header`]: `run_id`, `amplitude`, the swept keys,
//!   [`RUN_COLUMNS`]), one line per finished run in run-list order. Only what the run computed
//!   is there, so the file is the same on every machine. `outcome` is `walked`, `fell` or
//!   `error`; `fall_time` (simulation time \[s\]) is empty unless the robot fell; the tracking
//!   numbers are empty where the walk has none; for `error` the numbers are empty and `error`
//!   holds the message.
//! - `nodes.csv`: `run_id` and [`NODE_COLUMNS`], one line per finished run in the same order:
//!   where it ran (host, CPU model, MuJoCo version) and its wall time.
//! - the journal `runs.partial.csv`: the `runs.csv` columns followed by the `nodes.csv` ones
//!   and a check of the line ([`CHECK_COLUMN`]), one line per run in the order the runs
//!   finished.
//! - `success.csv`: `amplitude`, the swept keys and [`SUCCESS_COLUMNS`], one line per
//!   (amplitude, configuration, variant).
//!
//! Numbers are written in Rust's shortest round-trip form (`wall_time_s` with 3 decimals);
//! a field is quoted (with doubled quotes) when it holds a comma or a quote, and line breaks in
//! text become spaces, so that every run is one line. A partial `runs.csv` or `success.csv`
//! starts with one comment line `# partial: ...` before the header.
//!
//! Reading a table back ([`read_table`]) refuses anything but a regular file, checks its
//! header, every line's width and length (at most [`MAX_LINE_BYTES`]) and refuses carriage
//! returns, empty lines and a byte order mark; lines starting with `#` are comments. Every
//! value of a run read back is checked like an input ([`parse_run`]): numbers finite and in
//! range, the columns consistent with the outcome.

use std::fmt;
use std::fs::File;
use std::io::{self, Read, Seek, SeekFrom};
use std::path::Path;

use csv::StringRecord;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use sha2::{Digest, Sha256};

use super::error::StudyError;
use super::grid::Grid;
use super::plan::{Plan, RunId, RunSpec};
use super::stats::SuccessRate;
use crate::config::Variant;
use crate::fsutil;
use crate::run::outcome::{Outcome, OutcomeName};
use crate::run::walk::WalkResult;
use crate::SimError;

/// The ordered result of the finished runs.
pub const RUNS_CSV: &str = "runs.csv";
/// Where each finished run ran.
pub const NODES_CSV: &str = "nodes.csv";
/// The journal of the runs that finished, in completion order, while a study runs.
pub const JOURNAL: &str = "runs.partial.csv";
/// The study definition.
pub const SWEEP_JSON: &str = "sweep.json";
/// The success rates.
pub const SUCCESS_CSV: &str = "success.csv";
/// The plot of the success rates.
pub const SUCCESS_PNG: &str = "success.png";

/// Columns of `runs.csv` after `run_id`, the amplitude and the swept keys.
pub const RUN_COLUMNS: [&str; 13] = [
    "seed",
    "variant",
    "outcome",
    "fall_time",
    "steps_completed",
    "time_shift",
    "resets",
    "ss_zmp_error_median",
    "ss_zmp_error_p95",
    "sole_edge_fraction",
    "com_drift_last",
    "landing_error_max",
    "error",
];

/// Columns of `nodes.csv` after `run_id` (and of the journal after the `runs.csv` ones).
pub const NODE_COLUMNS: [&str; 4] = ["host", "cpu_model", "mujoco_version", "wall_time_s"];

/// Columns of `success.csv` after the amplitude and the swept keys.
pub const SUCCESS_COLUMNS: [&str; 7] = [
    "variant",
    "runs",
    "walked",
    "rate",
    "ci_low",
    "ci_high",
    "ss_zmp_error_median",
];

/// Largest line read back from a table \[bytes\].
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// The numbers of a finished walk that the tables keep (see
/// [`crate::run::tracking::TrackingMetrics`] for the tracking ones).
#[derive(Debug, Clone, PartialEq)]
pub struct Metrics {
    pub steps_completed: usize,
    /// Final virtual time minus controller time \[s\].
    pub time_shift: f64,
    pub resets: usize,
    /// Median of the single-support ZMP tracking error \[m\].
    pub ss_zmp_error_median: Option<f64>,
    /// 95th percentile of the same \[m\].
    pub ss_zmp_error_p95: Option<f64>,
    /// Share of single-support cycles with the CoP near the sole edge.
    pub sole_edge_fraction: Option<f64>,
    /// Largest per-step CoM drift over the last steps \[m\].
    pub com_drift_last: Option<f64>,
    /// How far a foot stood from its planned foothold at worst \[m\].
    pub landing_error_max: Option<f64>,
}

/// How a finished run ended, as the tables record it.
#[derive(Debug, Clone, PartialEq)]
pub enum RunResult {
    Walked(Metrics),
    Fell {
        time: f64,
        metrics: Metrics,
    },
    /// The run could not complete (a run that fails does not stop the study); the message.
    Error(String),
}

impl RunResult {
    /// The result of a walk that ended, or the message of one that failed; `None` for a walk
    /// that was interrupted (it did not finish, so it is not a result).
    pub fn of(result: Result<&WalkResult, String>) -> Option<RunResult> {
        let r = match result {
            Ok(r) => r,
            Err(message) => return Some(RunResult::Error(message)),
        };
        let t = &r.tracking;
        let metrics = Metrics {
            steps_completed: r.steps_completed,
            time_shift: r.time_shift,
            resets: r.resets,
            ss_zmp_error_median: t.ss_zmp_error_median,
            ss_zmp_error_p95: t.ss_zmp_error_p95,
            sole_edge_fraction: t.sole_edge_fraction,
            com_drift_last: t.com_drift_last,
            landing_error_max: t.landing_error_max,
        };
        match r.outcome {
            Outcome::Walked => Some(RunResult::Walked(metrics)),
            Outcome::Fell { time, .. } => Some(RunResult::Fell { time, metrics }),
            // A study counts a diverged run as one that errored: it could not complete.
            Outcome::Diverged { time } => Some(RunResult::Error(
                crate::SimError::Diverged { time }.to_string(),
            )),
            Outcome::Interrupted => None,
        }
    }

    /// The outcome in the tables: `walked`, `fell` or `error` ([`OutcomeName`]).
    pub fn outcome(&self) -> &'static str {
        self.outcome_name().as_str()
    }

    /// [`RunResult::outcome`] as its [`OutcomeName`].
    pub fn outcome_name(&self) -> OutcomeName {
        match self {
            RunResult::Walked(_) => OutcomeName::Walked,
            RunResult::Fell { .. } => OutcomeName::Fell,
            RunResult::Error(_) => OutcomeName::Error,
        }
    }

    /// Whether the run errored.
    pub fn is_error(&self) -> bool {
        matches!(self, RunResult::Error(_))
    }

    /// The numbers of a walk that walked or fell.
    pub fn metrics(&self) -> Option<&Metrics> {
        match self {
            RunResult::Walked(m) | RunResult::Fell { metrics: m, .. } => Some(m),
            RunResult::Error(_) => None,
        }
    }
}

/// Where runs are computed: host name, CPU model and MuJoCo version.
#[derive(Debug, Clone, PartialEq)]
pub struct NodeInfo {
    pub host: String,
    pub cpu_model: String,
    /// `mujoco::library_version()` (222 for 2.2.2).
    pub mujoco: String,
}

impl NodeInfo {
    /// This machine: `/proc/sys/kernel/hostname`, the first `model name` of `/proc/cpuinfo`,
    /// `unknown` where they cannot be read.
    pub fn current() -> NodeInfo {
        let read = |path: &str| {
            let mut text = String::new();
            File::open(path)
                .and_then(|f| f.take(1 << 20).read_to_string(&mut text))
                .map(|_| text)
                .ok()
        };
        let host = read("/proc/sys/kernel/hostname")
            .map(|h| h.trim().to_owned())
            .filter(|h| !h.is_empty());
        let cpu = read("/proc/cpuinfo").and_then(|text| {
            text.lines()
                .filter_map(|l| l.split_once(':'))
                .find(|(k, _)| k.trim() == "model name")
                .map(|(_, v)| v.split_whitespace().collect::<Vec<_>>().join(" "))
        });
        NodeInfo {
            host: host.unwrap_or_else(|| "unknown".into()),
            cpu_model: cpu.unwrap_or_else(|| "unknown".into()),
            mujoco: mujoco::library_version().to_string(),
        }
    }
}

/// A finished run: its index in the run list, its id, its result, and where and how long it
/// ran.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Index of the run in the [`Plan`].
    pub index: usize,
    pub id: RunId,
    pub result: RunResult,
    pub node: NodeInfo,
    /// Wall time of the run \[s\].
    pub wall_time_s: f64,
}

/// A number as Rust prints it (shortest round trip), read back exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Num(f64);

impl Serialize for Num {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&self.0)
    }
}

impl<'de> Deserialize<'de> for Num {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Num, D::Error> {
        f64::deserialize(d).map(Num)
    }
}

/// A wall time [s] with 3 decimals.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Seconds(f64);

impl Serialize for Seconds {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&format_args!("{:.3}", self.0))
    }
}

impl<'de> Deserialize<'de> for Seconds {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Seconds, D::Error> {
        Num::deserialize(d).map(|n| Seconds(n.0))
    }
}

/// Text on one line: line breaks become spaces.
fn one_line(text: &str) -> String {
    text.replace(['\n', '\r'], " ")
}

/// The [`RUN_COLUMNS`] of a run.
#[derive(Debug, Serialize, Deserialize)]
struct RunColumns {
    seed: u64,
    variant: String,
    outcome: String,
    fall_time: Option<Num>,
    steps_completed: Option<usize>,
    time_shift: Option<Num>,
    resets: Option<usize>,
    ss_zmp_error_median: Option<Num>,
    ss_zmp_error_p95: Option<Num>,
    sole_edge_fraction: Option<Num>,
    com_drift_last: Option<Num>,
    landing_error_max: Option<Num>,
    error: String,
}

impl RunColumns {
    fn of(spec: &RunSpec, result: &RunResult) -> RunColumns {
        let metrics = result.metrics();
        let num = |f: fn(&Metrics) -> Option<f64>| metrics.and_then(f).map(Num);
        RunColumns {
            seed: spec.seed,
            variant: spec.variant.name().into(),
            outcome: result.outcome().into(),
            fall_time: match result {
                RunResult::Fell { time, .. } => Some(Num(*time)),
                _ => None,
            },
            steps_completed: metrics.map(|m| m.steps_completed),
            time_shift: num(|m| Some(m.time_shift)),
            resets: metrics.map(|m| m.resets),
            ss_zmp_error_median: num(|m| m.ss_zmp_error_median),
            ss_zmp_error_p95: num(|m| m.ss_zmp_error_p95),
            sole_edge_fraction: num(|m| m.sole_edge_fraction),
            com_drift_last: num(|m| m.com_drift_last),
            landing_error_max: num(|m| m.landing_error_max),
            error: match result {
                RunResult::Error(e) => one_line(e),
                _ => String::new(),
            },
        }
    }

    /// The result these columns record, checked like an input: every number finite and in
    /// its range, and the columns consistent with the outcome (a run that fell has a fall
    /// time, one that walked has none, one that errored has its message and no numbers, the
    /// median tracking error is at most the 95th percentile). `Err` with the column and the
    /// reason.
    fn result(&self) -> Result<RunResult, (&'static str, String)> {
        let numbers: [(&'static str, Option<f64>); 9] = [
            ("fall_time", self.fall_time.map(|n| n.0)),
            ("steps_completed", self.steps_completed.map(|n| n as f64)),
            ("time_shift", self.time_shift.map(|n| n.0)),
            ("resets", self.resets.map(|n| n as f64)),
            ("ss_zmp_error_median", self.ss_zmp_error_median.map(|n| n.0)),
            ("ss_zmp_error_p95", self.ss_zmp_error_p95.map(|n| n.0)),
            ("sole_edge_fraction", self.sole_edge_fraction.map(|n| n.0)),
            ("com_drift_last", self.com_drift_last.map(|n| n.0)),
            ("landing_error_max", self.landing_error_max.map(|n| n.0)),
        ];
        let outcome = self.outcome.as_str();
        let name = OutcomeName::parse(outcome);
        if name == Some(OutcomeName::Error) {
            if let Some((column, _)) = numbers.iter().find(|(_, v)| v.is_some()) {
                return Err((column, "must be empty for a run that errored".into()));
            }
            if self.error.is_empty() {
                return Err(("error", "is empty for a run that errored".into()));
            }
            return Ok(RunResult::Error(self.error.clone()));
        }
        if !matches!(name, Some(OutcomeName::Walked | OutcomeName::Fell)) {
            return Err(("outcome", format!("unknown outcome {outcome:?}")));
        }
        if !self.error.is_empty() {
            return Err(("error", format!("must be empty for a run that {outcome}")));
        }
        for (column, value) in numbers {
            match value {
                Some(v) if !v.is_finite() => {
                    return Err((column, format!("{v} is not a finite number")));
                }
                Some(v) if v < 0.0 && column != "time_shift" => {
                    return Err((column, format!("{v} is negative")));
                }
                _ => {}
            }
        }
        let required = |v: Option<usize>, column| v.ok_or((column, "is empty".to_owned()));
        let median = self.ss_zmp_error_median.map(|n| n.0);
        let p95 = self.ss_zmp_error_p95.map(|n| n.0);
        match (median, p95) {
            (Some(m), Some(p)) if m > p => {
                return Err((
                    "ss_zmp_error_median",
                    format!("{m} exceeds ss_zmp_error_p95 {p}"),
                ))
            }
            (Some(_), None) | (None, Some(_)) => {
                return Err((
                    "ss_zmp_error_p95",
                    "is given without ss_zmp_error_median, or the reverse".into(),
                ))
            }
            _ => {}
        }
        if let Some(f) = self.sole_edge_fraction.map(|n| n.0).filter(|f| *f > 1.0) {
            return Err((
                "sole_edge_fraction",
                format!("{f} is not a share in [0, 1]"),
            ));
        }
        let metrics = Metrics {
            steps_completed: required(self.steps_completed, "steps_completed")?,
            time_shift: self
                .time_shift
                .ok_or(("time_shift", "is empty".to_owned()))?
                .0,
            resets: required(self.resets, "resets")?,
            ss_zmp_error_median: median,
            ss_zmp_error_p95: p95,
            sole_edge_fraction: self.sole_edge_fraction.map(|n| n.0),
            com_drift_last: self.com_drift_last.map(|n| n.0),
            landing_error_max: self.landing_error_max.map(|n| n.0),
        };
        match (name, self.fall_time) {
            (Some(OutcomeName::Walked), None) => Ok(RunResult::Walked(metrics)),
            (Some(OutcomeName::Walked), Some(_)) => {
                Err(("fall_time", "must be empty for a run that walked".into()))
            }
            (_, Some(Num(time))) => Ok(RunResult::Fell { time, metrics }),
            (_, None) => Err(("fall_time", "is empty for a run that fell".into())),
        }
    }
}

/// The [`NODE_COLUMNS`] of a run.
#[derive(Debug, Serialize, Deserialize)]
struct NodeColumns {
    host: String,
    cpu_model: String,
    mujoco_version: String,
    wall_time_s: Seconds,
}

impl NodeColumns {
    fn of(row: &Row) -> NodeColumns {
        NodeColumns {
            host: one_line(&row.node.host),
            cpu_model: one_line(&row.node.cpu_model),
            mujoco_version: one_line(&row.node.mujoco),
            wall_time_s: Seconds(row.wall_time_s),
        }
    }
}

/// The [`SUCCESS_COLUMNS`] of a rate.
#[derive(Debug, Serialize)]
struct SuccessColumns {
    variant: &'static str,
    runs: usize,
    walked: usize,
    rate: Option<Num>,
    ci_low: Option<Num>,
    ci_high: Option<Num>,
    ss_zmp_error_median: Option<Num>,
}

fn header(first: &[&str], grid: &Grid, last: &[&str]) -> Vec<String> {
    first
        .iter()
        .map(|c| (*c).to_owned())
        .chain(grid.keys.iter().map(|k| one_line(k)))
        .chain(last.iter().map(|c| (*c).to_owned()))
        .collect()
}

/// Header row of `runs.csv`: `run_id`, `amplitude`, the swept keys, [`RUN_COLUMNS`].
pub fn runs_header(grid: &Grid) -> Vec<String> {
    header(&["run_id", "amplitude"], grid, &RUN_COLUMNS)
}

/// Header of the journal: the `runs.csv` columns, then [`NODE_COLUMNS`].
pub fn journal_header(grid: &Grid) -> Vec<String> {
    let mut h = runs_header(grid);
    h.extend(NODE_COLUMNS.iter().map(|c| (*c).to_owned()));
    h.push(CHECK_COLUMN.to_owned());
    h
}

/// The last column of the journal: `line_check` of the line before it.
pub const CHECK_COLUMN: &str = "check";

/// The check of a journal line: the first 8 bytes of the SHA-256 of its text before the
/// check column, as 16 hex digits. A line edited by hand (or damaged) no longer matches it.
fn line_check(text: &[u8]) -> String {
    Sha256::digest(text)[..8]
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// Checks the [`CHECK_COLUMN`] of the journal `record` at `line` of `path`.
pub fn verify_journal_record(
    path: &Path,
    line: u64,
    record: &StringRecord,
) -> Result<(), StudyError> {
    let n = record.len();
    let mut writer = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    writer
        .write_record(record.iter().take(n.saturating_sub(1)))
        .map_err(|e| encode(JOURNAL, e))?;
    let mut text = writer
        .into_inner()
        .map_err(|e| encode(JOURNAL, e.into_error()))?;
    text.pop();
    if record.get(n.wrapping_sub(1)) != Some(line_check(&text).as_str()) {
        return Err(at(
            path,
            line,
            Some(CHECK_COLUMN),
            "the line does not match its check (it was edited or damaged)".into(),
        ));
    }
    Ok(())
}

/// Header of `nodes.csv`: `run_id`, [`NODE_COLUMNS`].
pub fn nodes_header() -> Vec<String> {
    std::iter::once("run_id")
        .chain(NODE_COLUMNS)
        .map(str::to_owned)
        .collect()
}

/// Header row of `success.csv`: `amplitude`, the swept keys, [`SUCCESS_COLUMNS`].
pub fn success_header(grid: &Grid) -> Vec<String> {
    header(&["amplitude"], grid, &SUCCESS_COLUMNS)
}

/// A table being written: the comment line `note` when given, then `header`.
struct Table {
    what: &'static str,
    writer: csv::Writer<Vec<u8>>,
}

impl Table {
    fn new(what: &'static str, note: Option<&str>, header: &[String]) -> Result<Table, StudyError> {
        let mut start = Vec::new();
        if let Some(note) = note {
            start.extend_from_slice(one_line(note).as_bytes());
            start.push(b'\n');
        }
        let mut table = Table {
            what,
            writer: csv::WriterBuilder::new()
                .has_headers(false)
                .from_writer(start),
        };
        if !header.is_empty() {
            table
                .writer
                .write_record(header)
                .map_err(|e| encode(what, e))?;
        }
        Ok(table)
    }

    fn row(&mut self, record: impl Serialize) -> Result<(), StudyError> {
        self.writer
            .serialize(record)
            .map_err(|e| encode(self.what, e))
    }

    fn bytes(self) -> Result<Vec<u8>, StudyError> {
        let what = self.what;
        self.writer
            .into_inner()
            .map_err(|e| encode(what, e.into_error()))
    }
}

fn encode(what: &'static str, e: impl fmt::Display) -> StudyError {
    SimError::Encode {
        what,
        reason: e.to_string(),
    }
    .into()
}

/// The run `row` of `spec` as its `runs.csv` record (with its node's columns for the journal).
fn run_record(grid: &Grid, spec: &RunSpec, row: &Row) -> (RunId, Num, Vec<String>, RunColumns) {
    (
        row.id,
        Num(spec.amplitude),
        grid.values(spec.config)
            .iter()
            .map(|v| one_line(v))
            .collect(),
        RunColumns::of(spec, &row.result),
    )
}

/// The first fields of the `runs.csv` line of run `index` of `plan` over `grid` (its id,
/// amplitude, swept values, seed and variant), each followed by a comma, for messages.
pub fn run_prefix(grid: &Grid, plan: &Plan, id: RunId, index: usize) -> String {
    let spec = plan.spec(index);
    let values: Vec<String> = grid
        .values(spec.config)
        .iter()
        .map(|v| one_line(v))
        .collect();
    let mut table = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(Vec::new());
    // Writing to memory cannot fail; an empty prefix only makes the message shorter.
    let _ = table.serialize((
        id,
        Num(spec.amplitude),
        values,
        spec.seed,
        spec.variant.name(),
    ));
    let line = table
        .into_inner()
        .map(|b| String::from_utf8_lossy(&b).into_owned())
        .unwrap_or_default();
    format!("{},", line.trim_end_matches('\n'))
}

/// `runs.csv` of `rows` (in run-list order) of runs of `plan` over `grid`, with the comment
/// line `note` first when given.
pub fn runs_csv(
    grid: &Grid,
    plan: &Plan,
    rows: &[Row],
    note: Option<&str>,
) -> Result<Vec<u8>, StudyError> {
    let mut table = Table::new(RUNS_CSV, note, &runs_header(grid))?;
    for row in rows {
        table.row(run_record(grid, &plan.spec(row.index), row))?;
    }
    table.bytes()
}

/// `nodes.csv` of `rows` (in run-list order).
pub fn nodes_csv(rows: &[Row]) -> Result<Vec<u8>, StudyError> {
    let mut table = Table::new(NODES_CSV, None, &nodes_header())?;
    for row in rows {
        table.row((row.id, NodeColumns::of(row)))?;
    }
    table.bytes()
}

/// The journal's lines of `rows`, without header (`with_header`: with it first).
pub fn journal_lines(
    grid: &Grid,
    plan: &Plan,
    rows: &[Row],
    with_header: bool,
) -> Result<Vec<u8>, StudyError> {
    let header = if with_header {
        journal_header(grid)
    } else {
        Vec::new()
    };
    let mut bytes = Table::new(JOURNAL, None, &header)?.bytes()?;
    for row in rows {
        let (id, amplitude, values, run) = run_record(grid, &plan.spec(row.index), row);
        let mut line = Table::new(JOURNAL, None, &[])?;
        line.row((id, amplitude, values, run, NodeColumns::of(row)))?;
        let mut line = line.bytes()?;
        line.pop();
        let check = line_check(&line);
        bytes.extend_from_slice(&line);
        bytes.push(b',');
        bytes.extend_from_slice(check.as_bytes());
        bytes.push(b'\n');
    }
    Ok(bytes)
}

/// `success.csv`: the comment line `note` when given, [`success_header`] and one line per rate.
pub fn success_csv(
    grid: &Grid,
    rates: &[SuccessRate],
    note: Option<&str>,
) -> Result<Vec<u8>, StudyError> {
    let mut table = Table::new(SUCCESS_CSV, note, &success_header(grid))?;
    for r in rates {
        let values: Vec<String> = grid.values(r.config).iter().map(|v| one_line(v)).collect();
        table.row((
            Num(r.amplitude),
            values,
            SuccessColumns {
                variant: r.variant.name(),
                runs: r.runs,
                walked: r.walked,
                rate: r.rate.map(|(rate, _)| Num(rate)),
                ci_low: r.rate.map(|(_, (lo, _))| Num(lo)),
                ci_high: r.rate.map(|(_, (_, hi))| Num(hi)),
                ss_zmp_error_median: r.ss_zmp_error_median.map(Num),
            },
        ))?;
    }
    table.bytes()
}

/// Why a line of a table cannot be read, carried through the CSV reader's I/O error.
#[derive(Debug)]
struct LineError {
    line: u64,
    reason: String,
}

impl fmt::Display for LineError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}: {}", self.line, self.reason)
    }
}

impl std::error::Error for LineError {}

/// A reader that counts lines, notes the comment lines and fails on an empty line, a line
/// longer than [`MAX_LINE_BYTES`] or a carriage return, before the CSV reader buffers them.
struct CheckedLines<R> {
    inner: R,
    /// Complete lines read.
    lines: u64,
    /// Bytes of the current line.
    length: usize,
    /// The numbers of the lines that start with `#`.
    comments: Vec<u64>,
}

impl<R> CheckedLines<R> {
    fn new(inner: R) -> CheckedLines<R> {
        CheckedLines {
            inner,
            lines: 0,
            length: 0,
            comments: Vec::new(),
        }
    }

    /// The line of a record that the CSV reader says starts at `line`: the reader counts from
    /// the end of the previous record, so the comment lines in between are skipped here.
    fn record_line(&self, mut line: u64) -> u64 {
        while self.comments.contains(&line) {
            line += 1;
        }
        line
    }
}

impl<R: Read> Read for CheckedLines<R> {
    fn read(&mut self, buf: &mut [u8]) -> io::Result<usize> {
        let n = self.inner.read(buf)?;
        for &b in &buf[..n] {
            let reason = match b {
                b'\n' if self.length == 0 => "an empty line".to_owned(),
                b'\n' => {
                    self.lines += 1;
                    self.length = 0;
                    continue;
                }
                b'\r' => "a carriage return (lines end with a line feed alone)".to_owned(),
                _ if self.length >= MAX_LINE_BYTES => {
                    format!("longer than {MAX_LINE_BYTES} bytes")
                }
                _ => {
                    if self.length == 0 && b == b'#' {
                        self.comments.push(self.lines + 1);
                    }
                    self.length += 1;
                    continue;
                }
            };
            return Err(io::Error::new(
                io::ErrorKind::InvalidData,
                LineError {
                    line: self.lines + 1,
                    reason,
                },
            ));
        }
        Ok(n)
    }
}

/// The data records of a table read back.
#[derive(Debug)]
pub struct Records {
    /// `(line number, record)` of every line after the header that is not a comment.
    pub records: Vec<(u64, StringRecord)>,
    /// The line number of a last line that was left out because it had no line break (a write
    /// cut short by a kill), if there was one.
    pub cut: Option<u64>,
}

/// Where the complete lines of `file` (`len` bytes) end: after its last line feed.
fn complete_length(file: &mut File, len: u64) -> io::Result<u64> {
    let mut tail = Vec::new();
    let start = len.saturating_sub(MAX_LINE_BYTES as u64 + 1);
    file.seek(SeekFrom::Start(start))?;
    file.by_ref().take(len - start).read_to_end(&mut tail)?;
    file.seek(SeekFrom::Start(0))?;
    Ok(match tail.iter().rposition(|&b| b == b'\n') {
        Some(p) => start + p as u64 + 1,
        // No line feed in the tail: the last line is too long, which the reader reports.
        None if start > 0 => len,
        None => 0,
    })
}

/// Reads the table `path`: its header must be `header`, each line a record of as many fields.
/// A last line without line break is left out when `may_be_cut` ([`Records::cut`]), else it is
/// an error.
pub fn read_table(path: &Path, header: &[String], may_be_cut: bool) -> Result<Records, StudyError> {
    let io_error = |source| -> StudyError {
        SimError::Io {
            path: path.to_owned(),
            source,
        }
        .into()
    };
    let mut file = fsutil::open_regular(path)?;
    let len = file.metadata().map_err(io_error)?.len();
    let complete = complete_length(&mut file, len).map_err(io_error)?;
    // The CSV reader would skip a byte order mark; the tables are written without one.
    let mut start = [0u8; 3];
    let n = file.read(&mut start).map_err(io_error)?;
    if start[..n] == [0xef, 0xbb, 0xbf] {
        return Err(StudyError::file(
            path,
            "line 1",
            "starts with a byte order mark (the tables are written without one)",
        ));
    }
    file.seek(SeekFrom::Start(0)).map_err(io_error)?;
    let checked = CheckedLines::new(file.take(complete));
    let mut reader = csv::ReaderBuilder::new()
        .has_headers(false)
        .flexible(true)
        .comment(Some(b'#'))
        .from_reader(checked);
    let mut records = Vec::new();
    let mut header_seen = false;
    let mut record = StringRecord::new();
    loop {
        match reader.read_record(&mut record) {
            Ok(false) => break,
            Ok(true) => {}
            Err(e) => return Err(read_error(path, e)),
        }
        let line = reader
            .get_ref()
            .record_line(record.position().map_or(0, |p| p.line()));
        if !header_seen {
            if record.iter().ne(header.iter().map(String::as_str)) {
                return Err(StudyError::file(
                    path,
                    format!("line {line}"),
                    format!(
                        "the header is not the one of this sweep, {:?}",
                        header.join(",")
                    ),
                ));
            }
            header_seen = true;
            continue;
        }
        if record.len() != header.len() {
            return Err(StudyError::file(
                path,
                format!("line {line}"),
                format!("not a CSV line of {} fields", header.len()),
            ));
        }
        records.push((line, record.clone()));
    }
    let lines = reader.into_inner().lines;
    let cut = (complete < len).then_some(lines + 1);
    if let (Some(line), false) = (cut, may_be_cut) {
        return Err(StudyError::file(
            path,
            format!("line {line}"),
            "the file ends inside this line",
        ));
    }
    if !header_seen {
        return Err(StudyError::file(path, "file", "empty (no header)"));
    }
    Ok(Records { records, cut })
}

fn read_error(path: &Path, e: csv::Error) -> StudyError {
    let line = e.position().map(|p| p.line());
    match e.into_kind() {
        csv::ErrorKind::Io(io) => match io.get_ref().and_then(|x| x.downcast_ref::<LineError>()) {
            Some(l) => StudyError::file(path, format!("line {}", l.line), l.reason.clone()),
            None => SimError::Io {
                path: path.to_owned(),
                source: io,
            }
            .into(),
        },
        kind => StudyError::file(
            path,
            line.map_or("file".to_owned(), |l| format!("line {l}")),
            match kind {
                csv::ErrorKind::Utf8 { .. } => "not UTF-8 text".to_owned(),
                other => format!("{other:?}"),
            },
        ),
    }
}

/// What a `runs.csv` (or journal) record says of its run: its id, amplitude, swept values,
/// seed and variant name, its result, and for the journal its node and wall time.
#[derive(Debug)]
pub struct ParsedRun {
    pub id: RunId,
    pub amplitude: f64,
    pub values: Vec<String>,
    pub seed: u64,
    pub variant: Option<Variant>,
    pub result: RunResult,
    pub node: Option<(NodeInfo, f64)>,
}

/// An error at `line` of `path`, in `column` when known.
fn at(path: &Path, line: u64, column: Option<&str>, reason: String) -> StudyError {
    let location = match column {
        Some(c) => format!("line {line}, column {c}"),
        None => format!("line {line}"),
    };
    StudyError::file(path, location, reason)
}

/// Parses the run `record` at `line` of `path`, a table of `keys` swept keys (with the node
/// columns when `with_node`). The width was checked by [`read_table`].
pub fn parse_run(
    path: &Path,
    line: u64,
    record: &StringRecord,
    keys: usize,
    with_node: bool,
) -> Result<ParsedRun, StudyError> {
    let field = |i: usize| record.get(i).unwrap_or("");
    let id = RunId::parse(field(0))
        .ok_or_else(|| at(path, line, None, format!("{:?} is not a run id", field(0))))?;
    let amplitude = field(1).parse::<f64>().map_err(|_| {
        at(
            path,
            line,
            Some("amplitude"),
            format!("{:?} is not a number", field(1)),
        )
    })?;
    let values = (0..keys).map(|k| field(2 + k).to_owned()).collect();
    let fixed = 2 + keys;
    let tail = |from: usize, to: usize| -> StringRecord { (from..to).map(field).collect() };
    let run_fields = tail(fixed, fixed + RUN_COLUMNS.len());
    let run: RunColumns = run_fields
        .deserialize(None)
        .map_err(|e| column_error(path, line, e, &run_fields, &RUN_COLUMNS))?;
    let result = run
        .result()
        .map_err(|(column, reason)| at(path, line, Some(column), reason))?;
    let node = if with_node {
        let from = fixed + RUN_COLUMNS.len();
        let node_fields = tail(from, from + NODE_COLUMNS.len());
        let n: NodeColumns = node_fields
            .deserialize(None)
            .map_err(|e| column_error(path, line, e, &node_fields, &NODE_COLUMNS))?;
        Some(node_of(path, line, n)?)
    } else {
        None
    };
    Ok(ParsedRun {
        id,
        amplitude,
        values,
        seed: run.seed,
        variant: Variant::from_name(&run.variant),
        result,
        node,
    })
}

/// The error of deserializing `fields` (named `names`) at `line` of `path`, naming the column
/// and quoting its value.
fn column_error(
    path: &Path,
    line: u64,
    e: csv::Error,
    fields: &StringRecord,
    names: &[&str],
) -> StudyError {
    match e.into_kind() {
        csv::ErrorKind::Deserialize { err, .. } => {
            let field = err.field().map(|f| f as usize);
            let value = field.and_then(|f| fields.get(f)).unwrap_or("");
            at(
                path,
                line,
                field.and_then(|f| names.get(f).copied()),
                format!("{value:?}: {}", err.kind()),
            )
        }
        other => at(path, line, None, format!("{other:?}")),
    }
}

/// The node and wall time these columns record, checked: a MuJoCo version, and a wall time
/// that is a finite number of seconds, not negative.
fn node_of(path: &Path, line: u64, n: NodeColumns) -> Result<(NodeInfo, f64), StudyError> {
    let wall = n.wall_time_s.0;
    if !(wall.is_finite() && wall >= 0.0) {
        return Err(at(
            path,
            line,
            Some("wall_time_s"),
            format!("{wall} is not a number of seconds"),
        ));
    }
    if n.mujoco_version.is_empty() {
        return Err(at(path, line, Some("mujoco_version"), "is empty".into()));
    }
    Ok((
        NodeInfo {
            host: n.host,
            cpu_model: n.cpu_model,
            mujoco: n.mujoco_version,
        },
        wall,
    ))
}

/// Parses the `nodes.csv` record at `line` of `path`: the run id, its node and wall time.
pub fn parse_node(
    path: &Path,
    line: u64,
    record: &StringRecord,
) -> Result<(RunId, NodeInfo, f64), StudyError> {
    let first = record.get(0).unwrap_or("");
    let id = RunId::parse(first)
        .ok_or_else(|| at(path, line, None, format!("{first:?} is not a run id")))?;
    let rest: StringRecord = record.iter().skip(1).collect();
    let n: NodeColumns = rest
        .deserialize(None)
        .map_err(|e| column_error(path, line, e, &rest, &NODE_COLUMNS))?;
    let (node, wall) = node_of(path, line, n)?;
    Ok((id, node, wall))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::WalkConfig;
    use crate::study::grid::Axis;

    fn metrics() -> Metrics {
        Metrics {
            steps_completed: 2,
            time_shift: -0.25,
            resets: 4,
            ss_zmp_error_median: Some(0.125),
            ss_zmp_error_p95: Some(0.5),
            sole_edge_fraction: None,
            com_drift_last: None,
            landing_error_max: Some(1e-7),
        }
    }

    fn node() -> NodeInfo {
        NodeInfo {
            host: "h".into(),
            cpu_model: "cpu, \"fast\"".into(),
            mujoco: "222".into(),
        }
    }

    fn grid() -> Grid {
        Grid::new(
            &WalkConfig::default(),
            &[Axis {
                key: "inverse.poles".into(),
                values: vec!["[0.9, 0.9, 0]".into()],
            }],
        )
        .unwrap()
    }

    fn rows(plan: &Plan) -> Vec<Row> {
        let results = [
            RunResult::Walked(metrics()),
            RunResult::Error("encoding boom: \"diverged\"\nsecond line".into()),
            RunResult::Fell {
                time: 1.5,
                metrics: metrics(),
            },
        ];
        results
            .into_iter()
            .enumerate()
            .map(|(index, result)| Row {
                index,
                id: RunId::of(&plan.spec(index), "x"),
                result,
                node: node(),
                wall_time_s: 0.1234,
            })
            .collect()
    }

    #[test]
    fn the_tables_have_the_documented_bytes() {
        let plan = Plan::new(vec![0.0], 1, 0..3, vec![Variant::Tau]).unwrap();
        let grid = grid();
        let rows = rows(&plan);
        let id = |i: usize| rows[i].id.to_string();
        let runs = String::from_utf8(runs_csv(&grid, &plan, &rows, Some("# partial: x")).unwrap())
            .unwrap();
        assert_eq!(
            runs,
            format!(
                "# partial: x\n\
                 run_id,amplitude,inverse.poles,seed,variant,outcome,fall_time,steps_completed,\
                 time_shift,resets,ss_zmp_error_median,ss_zmp_error_p95,sole_edge_fraction,\
                 com_drift_last,landing_error_max,error\n\
                 {},0,\"[0.9, 0.9, 0]\",0,tau,walked,,2,-0.25,4,0.125,0.5,,,0.0000001,\n\
                 {},0,\"[0.9, 0.9, 0]\",1,tau,error,,,,,,,,,,\
                 \"encoding boom: \"\"diverged\"\" second line\"\n\
                 {},0,\"[0.9, 0.9, 0]\",2,tau,fell,1.5,2,-0.25,4,0.125,0.5,,,0.0000001,\n",
                id(0),
                id(1),
                id(2)
            )
        );
        let nodes = String::from_utf8(nodes_csv(&rows[..1]).unwrap()).unwrap();
        assert_eq!(
            nodes,
            format!(
                "run_id,host,cpu_model,mujoco_version,wall_time_s\n{},h,\"cpu, \"\"fast\"\"\",222,0.123\n",
                id(0)
            )
        );
        let journal =
            String::from_utf8(journal_lines(&grid, &plan, &rows[2..], false).unwrap()).unwrap();
        let line = format!(
            "{},0,\"[0.9, 0.9, 0]\",2,tau,fell,1.5,2,-0.25,4,0.125,0.5,,,0.0000001,,h,\
             \"cpu, \"\"fast\"\"\",222,0.123",
            id(2)
        );
        let check = line_check(line.as_bytes());
        assert_eq!(check.len(), 16);
        assert_eq!(journal, format!("{line},{check}\n"));
        assert_eq!(
            journal_header(&grid).last().map(String::as_str),
            Some(CHECK_COLUMN)
        );
    }

    #[test]
    fn tables_read_back_to_the_same_rows() {
        let plan = Plan::new(vec![0.0], 1, 0..3, vec![Variant::Tau]).unwrap();
        let grid = grid();
        let rows = rows(&plan);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(JOURNAL);
        let mut text = journal_lines(&grid, &plan, &rows, true).unwrap();
        text.extend_from_slice(b"0123456789abcdef,0,\"[0.9");
        std::fs::write(&path, &text).unwrap();
        let read = read_table(&path, &journal_header(&grid), true).unwrap();
        assert_eq!(read.cut, Some(5));
        assert_eq!(read.records.len(), 3);
        for ((line, record), row) in read.records.iter().zip(&rows) {
            verify_journal_record(&path, *line, record).unwrap();
            let mut edited = record.clone();
            edited.truncate(0);
            edited.extend(
                record
                    .iter()
                    .enumerate()
                    .map(|(i, f)| if i == 8 { "-0.5" } else { f }),
            );
            let e = verify_journal_record(&path, *line, &edited)
                .unwrap_err()
                .to_string();
            assert!(e.ends_with(&format!("line {line}, column check: the line does not match its check (it was edited or damaged)")), "{e}");
            let run = parse_run(&path, *line, record, 1, true).unwrap();
            assert_eq!(run.id, row.id);
            assert_eq!(run.values, ["[0.9, 0.9, 0]"]);
            let expected = match &row.result {
                RunResult::Error(e) => RunResult::Error(one_line(e)),
                other => other.clone(),
            };
            assert_eq!(run.result, expected);
            assert_eq!(run.node, Some((node(), 0.123)));
        }
        let e = read_table(&path, &journal_header(&grid), false)
            .unwrap_err()
            .to_string();
        assert!(e.ends_with("line 5: the file ends inside this line"), "{e}");

        // Comment lines count as lines; a bad header, width, CR or length is refused.
        let runs = runs_csv(&grid, &plan, &rows, Some("# partial")).unwrap();
        std::fs::write(&path, &runs).unwrap();
        let read = read_table(&path, &runs_header(&grid), false).unwrap();
        assert_eq!(read.records[0].0, 3);
        let text = String::from_utf8(runs.clone()).unwrap();
        let commented = text.replacen("\n", "\n# one\n# two\n", 3);
        std::fs::write(&path, &commented).unwrap();
        let read = read_table(&path, &runs_header(&grid), false).unwrap();
        let lines: Vec<u64> = read.records.iter().map(|(l, _)| *l).collect();
        assert_eq!(lines, [7, 10, 11], "{commented}");
        let bad = |text: &[u8], needle: &str| {
            std::fs::write(&path, text).unwrap();
            let e = read_table(&path, &runs_header(&grid), false)
                .expect_err(needle)
                .to_string();
            assert!(e.contains(needle), "{needle}: {e}");
        };
        let text = String::from_utf8(runs.clone()).unwrap();
        bad(
            text.replace("\n", "\r\n").as_bytes(),
            "line 1: a carriage return",
        );
        bad(
            format!("\u{feff}{text}").as_bytes(),
            "line 1: starts with a byte order mark",
        );
        bad(
            text.replacen("run_id", "id", 1).as_bytes(),
            "line 2: the header is not",
        );
        bad(
            text.replacen(",tau,", ",tau,x,", 1).as_bytes(),
            "line 3: not a CSV line of 16",
        );
        bad(b"", "file: empty (no header)");
        bad(
            text.replacen("\n", "\n\n", 3).as_bytes(),
            "line 2: an empty line",
        );
        let long = format!("{}\n", "x".repeat(MAX_LINE_BYTES + 1));
        bad(
            long.as_bytes(),
            &format!("line 1: longer than {MAX_LINE_BYTES}"),
        );
        bad(&[0xff, b'\n'], "line 1: not UTF-8");

        // A record whose columns do not describe a result names the column.
        let record = |text: &str| StringRecord::from(text.split(',').collect::<Vec<_>>());
        let id = RunId(7).to_string();
        for (fields, needle) in [
            (
                "0,v,0,tau,fell,,2,0,0,,,,,,",
                "line 9, column fall_time: is empty",
            ),
            (
                "0,v,0,tau,walked,,x,0,0,,,,,,",
                "line 9, column steps_completed: ",
            ),
            (
                "0,v,0,tau,walked,,2,abc,0,,,,,,",
                "line 9, column time_shift: \"abc\": ",
            ),
            (
                "0,v,0,tau,ran,,2,0,0,,,,,,",
                "line 9, column outcome: unknown outcome",
            ),
            (
                "x,v,0,tau,walked,,2,0,0,,,,,,",
                "line 9, column amplitude: ",
            ),
        ] {
            let e = parse_run(&path, 9, &record(&format!("{id},{fields}")), 1, false)
                .unwrap_err()
                .to_string();
            assert!(e.contains(needle), "{fields}: {e}");
        }
    }
}
