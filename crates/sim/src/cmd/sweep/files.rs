//! The files of a sweep directory, and reading them back.
//!
//! - `runs.csv`: [`runs_header`], one line per finished run in run-list order ([`Row::line`]).
//!   Only what the run computed is there, so the file is the same on every machine.
//! - `nodes.csv`: [`NODES_HEADER`], one line per finished run in the same order: where it ran
//!   (host, CPU model, MuJoCo version) and its wall time.
//! - `runs.partial.csv`, the journal: while a sweep runs, each run is appended as it finishes
//!   (in completion order, written through to disk), with its `runs.csv` columns followed by the
//!   `nodes.csv` ones. The sweep removes it once the ordered files are written; it is left only
//!   when the process was killed, and then holds every run that finished.
//!
//! A partial `runs.csv` or `success.csv` (interrupted sweep, merge with `--allow-partial`)
//! starts with one comment line `# partial: ...` before the header. Every file is written to a
//! temporary file in the same directory and renamed, so no half-written file is ever left under
//! a final name.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::fs::{self, File, OpenOptions};
use std::io::{BufRead, BufReader, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use super::definition::{Plan, RunId, RunSpec};
use super::{Grid, RUNS_COLUMNS};
use crate::run::outcome::Outcome;
use crate::run::walk::WalkResult;
use crate::SimError;

/// The ordered result of the finished runs.
pub const RUNS_CSV: &str = "runs.csv";
/// Where each finished run ran.
pub const NODES_CSV: &str = "nodes.csv";
/// The journal of the runs that finished, in completion order, while a sweep runs.
pub const JOURNAL: &str = "runs.partial.csv";
/// The sweep definition.
pub const SWEEP_JSON: &str = "sweep.json";
/// The success rates.
pub const SUCCESS_CSV: &str = "success.csv";
/// The plot of the success rates.
pub const SUCCESS_PNG: &str = "success.png";

/// Columns of `nodes.csv` after `run_id` (and of the journal after the `runs.csv` ones).
pub const NODE_COLUMNS: &str = "host,cpu_model,mujoco_version,wall_time_s";
/// Header of `nodes.csv`.
pub const NODES_HEADER: &str = "run_id,host,cpu_model,mujoco_version,wall_time_s";

/// Largest line read back from a sweep file [bytes].
pub const MAX_LINE_BYTES: usize = 1 << 20;
/// Largest `sweep.json` read [bytes].
pub const MAX_JSON_BYTES: u64 = 64 << 20;

/// How a finished run ended, for the success rates.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RowOutcome {
    Walked,
    Fell,
    Error,
}

/// A finished run as it is written: its index in the run list, its id, how it ended, its
/// `runs.csv` line and its `nodes.csv` fields.
#[derive(Debug, Clone, PartialEq)]
pub struct Row {
    /// Index of the run in the [`Plan`].
    pub index: usize,
    pub id: RunId,
    pub outcome: RowOutcome,
    /// The run's single-support ZMP tracking error median [m] (`ss_zmp_error_median`).
    pub ss_zmp_error_median: Option<f64>,
    /// The `runs.csv` line, without line break.
    pub line: String,
    /// The `nodes.csv` fields after `run_id` ([`NODE_COLUMNS`]), without line break.
    pub node: String,
    /// The MuJoCo version of the node (the `mujoco_version` field).
    pub mujoco: String,
}

/// Where runs are computed: host name, CPU model and MuJoCo version of this process.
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

/// A CSV field: quoted (with doubled quotes) when it holds a comma or quote; line breaks become
/// spaces. Reading a field back and writing it again gives the same text.
pub fn csv_field(text: &str) -> String {
    let text = text.replace(['\n', '\r'], " ");
    if text.contains([',', '"']) {
        format!("\"{}\"", text.replace('"', "\"\""))
    } else {
        text
    }
}

/// The fields of one CSV line as [`csv_field`] writes them; `None` if a quote is not closed or
/// text follows a closing quote.
pub fn split_csv(line: &str) -> Option<Vec<String>> {
    let mut fields = Vec::new();
    let mut chars = line.chars().peekable();
    loop {
        let mut field = String::new();
        if chars.peek() == Some(&'"') {
            chars.next();
            loop {
                match chars.next()? {
                    '"' if chars.peek() == Some(&'"') => {
                        chars.next();
                        field.push('"');
                    }
                    '"' => break,
                    c => field.push(c),
                }
            }
            match chars.next() {
                None => {
                    fields.push(field);
                    return Some(fields);
                }
                Some(',') => fields.push(field),
                Some(_) => return None,
            }
        } else {
            loop {
                match chars.next() {
                    None => {
                        fields.push(field);
                        return Some(fields);
                    }
                    Some(',') => break,
                    Some('"') => return None,
                    Some(c) => field.push(c),
                }
            }
            fields.push(field);
        }
    }
}

fn join_fields(fields: &[String]) -> String {
    fields
        .iter()
        .map(|f| csv_field(f))
        .collect::<Vec<_>>()
        .join(",")
}

/// Header row of `runs.csv`: `run_id`, `amplitude`, the swept keys, [`RUNS_COLUMNS`].
pub fn runs_header(grid: &Grid) -> String {
    let mut h = String::from("run_id,amplitude,");
    for k in &grid.keys {
        h.push_str(&csv_field(k));
        h.push(',');
    }
    h.push_str(RUNS_COLUMNS);
    h
}

/// Header of the journal: the `runs.csv` columns, then [`NODE_COLUMNS`].
pub fn journal_header(grid: &Grid) -> String {
    format!("{},{NODE_COLUMNS}", runs_header(grid))
}

/// The start of the `runs.csv` line of run `spec`: its id, amplitude, swept values, seed and
/// variant, each followed by a comma.
fn line_prefix(grid: &Grid, id: RunId, spec: &RunSpec) -> String {
    format!(
        "{id},{},{}{},{},",
        spec.amplitude,
        grid.fields(spec.config),
        spec.seed,
        spec.variant.name()
    )
}

impl Row {
    /// The row of run `index` of the plan (`spec`), which ended with `result` after
    /// `wall_time_s` seconds on `node`. Numbers in Rust's shortest round-trip form.
    pub fn new(
        grid: &Grid,
        (index, id, spec): (usize, RunId, &RunSpec),
        result: &Result<WalkResult, String>,
        node: &NodeInfo,
        wall_time_s: f64,
    ) -> Row {
        let mut line = line_prefix(grid, id, spec);
        // Writing to a String cannot fail.
        let outcome = match result {
            Ok(r) => {
                let (outcome, name, fall_time) = match r.outcome {
                    Outcome::Fell { time, .. } => (RowOutcome::Fell, "fell", time.to_string()),
                    _ => (RowOutcome::Walked, "walked", String::new()),
                };
                let t = &r.tracking;
                let [median, p95, edge, drift, landing] = [
                    t.ss_zmp_error_median,
                    t.ss_zmp_error_p95,
                    t.sole_edge_fraction,
                    t.com_drift_last,
                    t.landing_error_max,
                ]
                .map(|v| v.map_or(String::new(), |v| v.to_string()));
                let _ = write!(
                    line,
                    "{name},{fall_time},{},{},{},{median},{p95},{edge},{drift},{landing},",
                    r.steps_completed, r.time_shift, r.resets
                );
                outcome
            }
            Err(e) => {
                let _ = write!(line, "error,,,,,,,,,,{}", csv_field(e));
                RowOutcome::Error
            }
        };
        Row {
            index,
            id,
            outcome,
            ss_zmp_error_median: result
                .as_ref()
                .ok()
                .and_then(|r| r.tracking.ss_zmp_error_median),
            line,
            node: format!(
                "{},{},{},{wall_time_s:.3}",
                csv_field(&node.host),
                csv_field(&node.cpu_model),
                node.mujoco
            ),
            mujoco: node.mujoco.clone(),
        }
    }
}

/// `runs.csv` of `rows` (in run-list order), with the comment line `note` first when given.
pub fn runs_csv(grid: &Grid, rows: &[Row], note: Option<&str>) -> String {
    let mut csv = String::new();
    if let Some(note) = note {
        csv.push_str(note);
        csv.push('\n');
    }
    csv.push_str(&runs_header(grid));
    csv.push('\n');
    for row in rows {
        csv.push_str(&row.line);
        csv.push('\n');
    }
    csv
}

/// `nodes.csv` of `rows` (in run-list order).
pub fn nodes_csv(rows: &[Row]) -> String {
    let mut csv = format!("{NODES_HEADER}\n");
    for row in rows {
        let _ = writeln!(csv, "{},{}", row.id, row.node);
    }
    csv
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> SimError + '_ {
    move |source| SimError::Io {
        path: path.to_owned(),
        source,
    }
}

/// Writes `bytes` to `path` through a temporary file in the same directory, synced and then
/// renamed; on failure the temporary file is removed and `path` is untouched.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SimError> {
    let name = path
        .file_name()
        .map_or_else(|| "output".into(), |n| n.to_string_lossy().into_owned());
    let tmp = path.with_file_name(format!(".{name}.tmp-{}", std::process::id()));
    let result = File::create(&tmp)
        .and_then(|mut f| {
            f.write_all(bytes)?;
            f.sync_all()
        })
        .and_then(|()| fs::rename(&tmp, path));
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result.map_err(io_error(path))
}

/// Creates `dir` if needed and checks that a file can be written in it (a probe file is
/// created, written, synced and removed).
pub fn check_writable(dir: &Path) -> Result<(), SimError> {
    fs::create_dir_all(dir).map_err(io_error(dir))?;
    let probe = dir.join(format!(".sim-sweep-probe-{}", std::process::id()));
    let written = File::create(&probe).and_then(|mut f| {
        f.write_all(b"probe\n")?;
        f.sync_all()
    });
    let removed = fs::remove_file(&probe);
    written.and(removed).map_err(io_error(dir))
}

/// Removes the sweep files of an earlier sweep from `dir` (a sweep without `--resume` starts
/// afresh); missing files are fine.
pub fn remove_outputs(dir: &Path) -> Result<(), SimError> {
    for name in [
        JOURNAL,
        RUNS_CSV,
        NODES_CSV,
        SUCCESS_CSV,
        SUCCESS_PNG,
        SWEEP_JSON,
    ] {
        let path = dir.join(name);
        match fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(io_error(&path)(e));
            }
            _ => {}
        }
    }
    Ok(())
}

/// The journal of a running sweep (`runs.partial.csv`): each finished run is appended as one
/// line and synced to disk before the next run is recorded.
#[derive(Debug)]
pub struct Journal {
    path: PathBuf,
    file: Mutex<File>,
}

impl Journal {
    /// Starts the journal in `dir` with `header` and the `rows` already finished (a resumed
    /// sweep), written atomically.
    pub fn start(dir: &Path, header: &str, rows: &[Row]) -> Result<Journal, SimError> {
        let path = dir.join(JOURNAL);
        let mut text = format!("{header}\n");
        for row in rows {
            let _ = writeln!(text, "{},{}", row.line, row.node);
        }
        write_atomic(&path, text.as_bytes())?;
        let file = OpenOptions::new()
            .append(true)
            .open(&path)
            .map_err(io_error(&path))?;
        Ok(Journal {
            path,
            file: Mutex::new(file),
        })
    }

    /// Appends `row` and syncs it to disk.
    pub fn append(&self, row: &Row) -> Result<(), SimError> {
        let line = format!("{},{}\n", row.line, row.node);
        let mut file = self.file.lock().unwrap_or_else(|p| p.into_inner());
        file.write_all(line.as_bytes())
            .and_then(|()| file.sync_data())
            .map_err(io_error(&self.path))
    }

    /// Removes the journal (once the ordered files are written).
    pub fn remove(self) -> Result<(), SimError> {
        fs::remove_file(&self.path).map_err(io_error(&self.path))
    }
}

/// Reads `sweep.json` of `dir` as JSON text; `None` if there is none.
pub fn read_definition_text(dir: &Path) -> Result<Option<String>, SimError> {
    let path = dir.join(SWEEP_JSON);
    let file = match File::open(&path) {
        Ok(f) => f,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
        Err(e) => return Err(io_error(&path)(e)),
    };
    let mut text = String::new();
    file.take(MAX_JSON_BYTES + 1)
        .read_to_string(&mut text)
        .map_err(io_error(&path))?;
    if text.len() as u64 > MAX_JSON_BYTES {
        return Err(SimError::InputFile {
            path,
            location: "file".into(),
            reason: format!("longer than the limit of {MAX_JSON_BYTES} bytes"),
        });
    }
    Ok(Some(text))
}

/// What the rows read back must belong to: the grid, the plan and the ids of the runs that may
/// appear (the shard's for `--resume`, the whole plan's for a merge).
pub struct Expected<'a> {
    pub grid: &'a Grid,
    pub plan: &'a Plan,
    pub ids: &'a HashMap<RunId, usize>,
}

/// The lines of a sweep file after its comment lines: `(line number, text)`, each at most
/// [`MAX_LINE_BYTES`]. A last line without line break (a write cut short by a kill) is left
/// out with a warning when `may_be_cut` is set, else it is an error.
fn lines(path: &Path, may_be_cut: bool) -> Result<Vec<(usize, String)>, SimError> {
    let file = File::open(path).map_err(io_error(path))?;
    let mut reader = BufReader::new(file);
    let mut out = Vec::new();
    let mut number = 0;
    loop {
        let mut line = String::new();
        let n = reader
            .by_ref()
            .take(MAX_LINE_BYTES as u64 + 1)
            .read_line(&mut line)
            .map_err(io_error(path))?;
        if n == 0 {
            return Ok(out);
        }
        number += 1;
        if n > MAX_LINE_BYTES {
            return Err(SimError::InputFile {
                path: path.to_owned(),
                location: format!("line {number}"),
                reason: format!("longer than {MAX_LINE_BYTES} bytes"),
            });
        }
        if !line.ends_with('\n') {
            if may_be_cut {
                eprintln!(
                    "warning: {}: line {number} is incomplete (the sweep was killed while \
                     writing it); that run is done again",
                    path.display()
                );
                return Ok(out);
            }
            return Err(SimError::InputFile {
                path: path.to_owned(),
                location: format!("line {number}"),
                reason: "the file ends inside this line".into(),
            });
        }
        line.pop();
        if !line.starts_with('#') {
            out.push((number, line));
        }
    }
}

/// Parses the data lines of one file into `(line number, id, fields)`, after checking the
/// header and the field count.
fn records(
    path: &Path,
    header: &str,
    may_be_cut: bool,
) -> Result<Vec<(usize, RunId, Vec<String>)>, SimError> {
    let bad = |number: usize, reason: String| SimError::InputFile {
        path: path.to_owned(),
        location: format!("line {number}"),
        reason,
    };
    let mut lines = lines(path, may_be_cut)?.into_iter();
    match lines.next() {
        Some((_, h)) if h == header => {}
        Some((n, _)) => {
            return Err(bad(
                n,
                format!("the header is not the one of this sweep, {header:?}"),
            ))
        }
        None => {
            return Err(SimError::InputFile {
                path: path.to_owned(),
                location: "file".into(),
                reason: "empty (no header)".into(),
            })
        }
    }
    let width = header.split(',').count();
    lines
        .map(|(n, line)| {
            let fields = split_csv(&line)
                .filter(|f| f.len() == width)
                .ok_or_else(|| bad(n, format!("not a CSV line of {width} fields")))?;
            let id = RunId::parse(&fields[0])
                .ok_or_else(|| bad(n, format!("{:?} is not a run id", fields[0])))?;
            Ok((n, id, fields))
        })
        .collect()
}

/// The runs already finished in `dir`: from the journal if there is one (a sweep that was
/// killed, or is still running), else from `runs.csv` and `nodes.csv`; none if neither exists.
/// Every line must be a run of `expected`, at most once, and agree with it (amplitude, swept
/// values, seed, variant); the rows come in run-list order.
pub fn read_rows(dir: &Path, expected: &Expected) -> Result<Vec<Row>, SimError> {
    let journal = dir.join(JOURNAL);
    let runs = dir.join(RUNS_CSV);
    let header = runs_header(expected.grid);
    let width = header.split(',').count();
    let outcome_column = 4 + expected.grid.keys.len();
    let median_column = header
        .split(',')
        .position(|c| c == "ss_zmp_error_median")
        .unwrap_or(width);
    // (file, line number, id, runs.csv fields, nodes.csv fields after the id)
    type Entry = (PathBuf, usize, RunId, Vec<String>, Vec<String>);
    let mut entries: Vec<Entry> = Vec::new();
    if journal.exists() {
        for (n, id, mut fields) in records(&journal, &journal_header(expected.grid), true)? {
            let node = fields.split_off(width);
            entries.push((journal.clone(), n, id, fields, node));
        }
    } else if runs.exists() {
        let nodes_path = dir.join(NODES_CSV);
        let mut nodes: HashMap<RunId, Vec<String>> = HashMap::new();
        for (n, id, mut fields) in records(&nodes_path, NODES_HEADER, false)? {
            if nodes.insert(id, fields.split_off(1)).is_some() {
                return Err(SimError::InputFile {
                    path: nodes_path,
                    location: format!("line {n}"),
                    reason: format!("run {id} is listed twice"),
                });
            }
        }
        let mut listed = std::collections::HashSet::new();
        for (n, id, fields) in records(&runs, &header, false)? {
            if !listed.insert(id) {
                return Err(SimError::InputFile {
                    path: runs,
                    location: format!("line {n}"),
                    reason: format!("run {id} is listed twice"),
                });
            }
            let node = nodes.remove(&id).ok_or_else(|| SimError::InputFile {
                path: nodes_path.clone(),
                location: "file".into(),
                reason: format!("no line for run {id} of {} line {n}", runs.display()),
            })?;
            entries.push((runs.clone(), n, id, fields, node));
        }
        if let Some(id) = nodes.keys().next() {
            return Err(SimError::InputFile {
                path: nodes_path,
                location: "file".into(),
                reason: format!("run {id} is not in {}", runs.display()),
            });
        }
    }
    let mut seen = vec![false; expected.plan.len()];
    let mut rows = Vec::with_capacity(entries.len());
    for (path, n, id, fields, node) in entries {
        let bad = |reason: String| SimError::InputFile {
            path: path.clone(),
            location: format!("line {n}"),
            reason,
        };
        let index = *expected
            .ids
            .get(&id)
            .ok_or_else(|| bad(format!("run {id} is not a run of this sweep")))?;
        if std::mem::replace(&mut seen[index], true) {
            return Err(bad(format!("run {id} is listed twice")));
        }
        let line = join_fields(&fields);
        let spec = expected.plan.spec(index);
        let prefix = line_prefix(expected.grid, id, &spec);
        if !line.starts_with(&prefix) {
            return Err(bad(format!(
                "run {id} should start with {prefix:?} (amplitude, swept values, seed, variant)"
            )));
        }
        let outcome = match fields[outcome_column].as_str() {
            "walked" => RowOutcome::Walked,
            "fell" => RowOutcome::Fell,
            "error" => RowOutcome::Error,
            other => return Err(bad(format!("unknown outcome {other:?}"))),
        };
        let median = fields.get(median_column).map_or("", String::as_str);
        let ss_zmp_error_median = if median.is_empty() {
            None
        } else {
            Some(
                median
                    .parse()
                    .map_err(|_| bad(format!("ss_zmp_error_median {median:?} is not a number")))?,
            )
        };
        rows.push(Row {
            index,
            id,
            outcome,
            ss_zmp_error_median,
            line,
            mujoco: node[2].clone(),
            node: join_fields(&node),
        });
    }
    rows.sort_by_key(|r| r.index);
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_fields_read_back_to_the_same_text() {
        for text in [
            "",
            "plain",
            "a,b",
            "say \"hi\"",
            "\"",
            ",\",",
            "[0.9, 0.9, 0]",
            "line\nbreak",
        ] {
            let written = csv_field(text);
            let line = format!("x,{written},{written}");
            let fields = split_csv(&line).unwrap();
            assert_eq!(fields.len(), 3, "{text:?}");
            assert_eq!(fields[1], text.replace('\n', " "), "{text:?}");
            assert_eq!(join_fields(&fields), line, "{text:?}");
        }
        assert_eq!(split_csv("a,,b,").unwrap(), ["a", "", "b", ""]);
        for bad in ["\"open", "\"closed\"x", "a\"b"] {
            assert_eq!(split_csv(bad), None, "{bad}");
        }
    }

    #[test]
    fn an_atomic_write_replaces_the_file_or_leaves_it_alone() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.csv");
        write_atomic(&path, b"one").unwrap();
        write_atomic(&path, b"two").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"two");
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
        // A directory in the way: the write fails and leaves no temporary file.
        let blocked = dir.path().join("blocked");
        fs::create_dir(&blocked).unwrap();
        assert!(write_atomic(&blocked, b"x").is_err());
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 2);
        assert!(check_writable(dir.path()).is_ok());
        assert!(check_writable(Path::new("/proc/no-such-dir")).is_err());
    }

    #[test]
    fn the_node_is_described() {
        let node = NodeInfo::current();
        assert!(!node.host.is_empty() && !node.cpu_model.is_empty());
        assert_eq!(node.mujoco, mujoco::library_version().to_string());
    }
}
