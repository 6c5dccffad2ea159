//! Hostile input and faults (issue 11), as a careless user or script would give them: generated
//! hostile values for every numeric flag of the walk and every numeric key of a walk
//! configuration and of a scenario file, each refused before any work with exit status 2 and
//! one line naming the flag or key (never a panic, 101, or an abort, 134/139); SIGINT, SIGTERM
//! and SIGHUP in every phase of a walk; full disks (`/dev/full`, a small tmpfs); the same file
//! given for two outputs; inputs that would be read or waited on without end (devices, FIFOs);
//! model options out of their bounds and a simulation that diverges.
//!
//! Most cases fail during validation, before any simulation, so the whole file runs in a few
//! seconds; the signal and full-disk cases run walks of one step or stop a walk after ~0.3 s.
#![forbid(unsafe_code)]

mod common;

use common::sim_in;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Asserts a bad-input failure: exit status 2, nothing on stdout (no walk ran), and exactly
/// one line on stderr, an error that contains every one of `needles`.
fn assert_bad_input(out: &Output, needles: &[&str], case: &str) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(2), "{case}: stderr: {err}");
    assert!(
        out.stdout.is_empty(),
        "{case}: stdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert_eq!(err.lines().count(), 1, "{case}: one line expected: {err}");
    assert!(err.starts_with("error: "), "{case}: {err}");
    for needle in needles {
        assert!(err.contains(needle), "{case}: {err:?} lacks {needle:?}");
    }
}

/// The names in `dir`, sorted.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

// ---------------------------------------------------------------------------------------------
// Generated hostile values

/// A numeric input with its documented range: `[lo, hi]`, or `(lo, hi]` when `open_lo`.
#[derive(Debug, Clone, Copy)]
struct Range {
    lo: f64,
    hi: f64,
    open_lo: bool,
    integer: bool,
}

const fn float(lo: f64, hi: f64, open_lo: bool) -> Range {
    Range {
        lo,
        hi,
        open_lo,
        integer: false,
    }
}

const fn count(lo: f64, hi: f64) -> Range {
    Range {
        lo,
        hi,
        open_lo: false,
        integer: true,
    }
}

impl Range {
    /// Whether the number `v` is inside.
    fn contains(&self, v: f64) -> bool {
        (if self.open_lo {
            v > self.lo
        } else {
            v >= self.lo
        }) && v <= self.hi
    }
}

/// Values outside `range`, as text: NaN, infinities, huge and u64::MAX-like values, negative
/// values, zero and -0 where they are outside, and the nearest values just beyond each limit
/// (only those outside the range are kept). The flag says whether the message must state the
/// limit (the value has the right type).
fn hostile(range: Range) -> Vec<(String, bool)> {
    let mut v = candidates(range);
    // The counts' candidates are all hostile by type or value (1.5 is not a count).
    if !range.integer {
        v.retain(|(s, _)| !s.parse::<f64>().is_ok_and(|x| range.contains(x)));
    }
    v
}

fn candidates(range: Range) -> Vec<(String, bool)> {
    let mut v: Vec<(String, bool)> = Vec::new();
    if range.integer {
        v.push(("18446744073709551615".into(), false));
        v.push(("1e308".into(), false));
        v.push(("1.5".into(), false));
        v.push(("nan".into(), false));
        v.push(("-1".into(), false));
        v.push((format!("{}", range.hi as i64 + 1), true));
        if range.lo >= 1.0 {
            v.push((format!("{}", range.lo as i64 - 1), true));
        }
        return v;
    }
    for s in [
        "nan",
        "inf",
        "-inf",
        "1e308",
        "-1e308",
        "1.7976931348623157e308",
    ] {
        v.push((s.into(), true));
    }
    v.push((format!("{:?}", range.hi.next_up()), true));
    v.push((format!("{:?}", range.hi * 2.0 + 1.0), true));
    if range.open_lo {
        v.push((format!("{:?}", range.lo), true));
        if range.lo == 0.0 {
            v.push(("-0.0".into(), true));
        }
    } else {
        v.push((format!("{:?}", range.lo.next_down()), true));
    }
    if range.lo >= 0.0 {
        v.push(("-1".into(), true));
    }
    v
}

#[test]
fn generated_values_cover_the_limits() {
    let v: Vec<String> = hostile(float(0.0, 0.3, false))
        .into_iter()
        .map(|(s, _)| s)
        .collect();
    assert!(v.contains(&"0.30000000000000004".to_owned()), "{v:?}");
    assert!(v.contains(&"-5e-324".to_owned()), "{v:?}");
    let v: Vec<String> = hostile(float(0.0, 1.0, true))
        .into_iter()
        .map(|(s, _)| s)
        .collect();
    assert!(v.contains(&"0.0".to_owned()) && v.contains(&"-0.0".to_owned()));
    let v: Vec<String> = hostile(count(1.0, 1000.0))
        .into_iter()
        .map(|(s, _)| s)
        .collect();
    assert!(v.contains(&"1001".to_owned()) && v.contains(&"0".to_owned()));
}

/// Every numeric key of the walk configuration with its documented range (configs/walk/
/// default.toml and `WalkConfig`).
const CONFIG_KEYS: &[(&str, Range)] = &[
    ("preview.g", float(0.0, 100.0, true)),
    ("preview.zc", float(0.0, 10.0, true)),
    ("preview.dt", float(1e-4, 0.1, false)),
    ("preview.q", float(0.0, 1e12, true)),
    ("preview.r", float(0.0, 1e12, true)),
    ("preview.horizon", count(1.0, 4000.0)),
    ("plan.steps", count(1.0, 1000.0)),
    ("plan.step_length", float(0.0, 1.0, true)),
    ("plan.step_width", float(0.1, 0.5, false)),
    ("plan.single_support", float(0.1, 10.0, false)),
    ("plan.double_support", float(0.01, 10.0, false)),
    // The lower limit is [plan].double_support, 0.1 by default.
    ("plan.start", float(0.1, 10.0, false)),
    ("feedback.x.k1", float(-10.0, 10.0, false)),
    ("feedback.x.k2", float(-10.0, 10.0, false)),
    ("feedback.x.k3", float(-10.0, 10.0, false)),
    ("feedback.y.k1", float(-10.0, 10.0, false)),
    ("feedback.y.k2", float(-10.0, 10.0, false)),
    ("feedback.y.k3", float(-10.0, 10.0, false)),
    ("tau_adjust.threshold", float(0.0, 1000.0, true)),
    ("tau_adjust.period", float(0.005, 10.0, false)),
    ("tau_adjust.deadline", float(0.0, 5.0, false)),
    ("tau_adjust.tolerance", float(0.0, 1000.0, false)),
    ("tau_adjust.window_forward", float(0.0, 5.0, false)),
    ("tau_adjust.window_backward", float(0.0, 5.0, false)),
    ("tau_adjust.feet_rejoin", float(0.0, 10.0, true)),
    ("support_polygon.margin", float(0.0, 0.07, false)),
    ("support_polygon.load", float(0.0, 2000.0, true)),
    ("support_polygon.time_constant", float(0.0, 1.0, false)),
    ("late_foot.rate", float(0.0, 1.0, false)),
    ("late_foot.load", float(0.0, 2000.0, true)),
    ("late_foot.max_hold", float(0.0, 1.0, false)),
    ("zmp_filter.time_constant", float(0.0, 1.0, true)),
    ("swing.clearance", float(0.0, 0.3, false)),
    ("swing.descent", float(0.05, 0.7, false)),
    ("swing.landing_depth", float(0.0, 0.1, false)),
    ("touchdown.force", float(0.0, 2000.0, true)),
    ("touchdown.search_speed", float(0.0, 2.0, true)),
    ("touchdown.search_depth", float(0.0, 0.3, false)),
    ("touchdown.height_follow", float(0.0, 1.0, false)),
    ("compliance.ankle_damping", float(0.0, 1e6, true)),
    ("compliance.ankle_return", float(0.0, 100.0, true)),
    ("compliance.air_return", float(0.0, 100.0, true)),
    ("compliance.ankle_limit", float(0.0, 1.0, false)),
    ("whole_body.com_iterations", count(0.0, 10.0)),
    ("fall.settle_time", float(0.0, 10.0, false)),
    ("fall.stand_after", float(0.0, 60.0, false)),
    ("fall.waist_drop", float(0.0, 1.0, true)),
    ("fall.lean", float(0.0, 1.5, true)),
    // The plan's steps bound `push.step` only while the push is on.
    ("push.step", count(1.0, 1000.0)),
    ("push.phase", float(0.0, 1.0, false)),
    ("push.time", float(0.0, 1000.0, false)),
    // With the default `sized_by = "delta_v"`.
    ("push.magnitude", float(0.0, 5.0, true)),
    ("push.duration", float(0.001, 1.0, false)),
    ("external_force.start", float(0.0, 1000.0, false)),
    ("external_force.duration", float(0.0, 1000.0, false)),
    ("force_compensation.time_constant", float(0.0, 1.0, true)),
    ("force_compensation.auxiliary_share", float(0.0, 1.0, false)),
];

/// Hostile arrays for the array keys of the walk configuration.
const CONFIG_ARRAYS: &[(&str, &[&str])] = &[
    (
        "inverse.poles",
        &[
            "[1.0, 0.0, 0.0]",
            "[0.9, 0.9, nan]",
            "[0.0, -1.0, 0.0]",
            "[inf, 0.0, 0.0]",
            "[0.95, 0.951, 0.0, 7.0]",
            "[0.9]",
            "[]",
        ],
    ),
    (
        "compliance.cop_margin",
        &[
            "[0.3, 0.0]",
            "[0.0, nan]",
            "[-0.1, 0.0]",
            "[0.1, 0.1, 5.0]",
            "[0.1]",
        ],
    ),
    (
        "external_force.force",
        &[
            "[2000.5, 0.0]",
            "[0.0, nan]",
            "[-inf, 0.0]",
            "[1.0]",
            "[1.0, 2.0, 3.0]",
        ],
    ),
    (
        "external_force.profile",
        &[
            "[[0.0, 0.0]]",
            "[[0.0, 0.0, 0.0, 0.0]]",
            "[[1.0, 0.0, 0.0], [0.5, 0.0, 0.0]]",
            "[[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]",
            "[[-0.5, 0.0, 0.0]]",
            "[[1000.5, 0.0, 0.0]]",
            "[[0.0, nan, 0.0]]",
            "[[0.0, 0.0, 2000.5]]",
            "[0.0, 0.0, 0.0]",
        ],
    ),
];

/// The shipped configuration file.
const DEFAULT_CONFIG: &str = include_str!("../configs/walk/default.toml");

/// `text` with the value of `key` in `[section]` replaced by `value` (comments dropped from
/// that line), and the 1-based line of the key.
fn with_value(text: &str, section: &str, key: &str, value: &str) -> (String, usize) {
    let mut current = String::new();
    let mut found = None;
    let lines: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, line)| {
            let content = line.split('#').next().unwrap().trim();
            if let Some(h) = content.strip_prefix('[').and_then(|h| h.strip_suffix(']')) {
                current = h.to_owned();
            } else if current == section && content.split('=').next().map(str::trim) == Some(key) {
                found = Some(i + 1);
                return format!("{key} = {value}");
            }
            line.to_owned()
        })
        .collect();
    let line = found.unwrap_or_else(|| panic!("[{section}].{key} not found"));
    (lines.join("\n") + "\n", line)
}

/// The shipped configuration with one value replaced, and the line of that key.
fn default_config_with(section: &str, key: &str, value: &str) -> (String, usize) {
    with_value(DEFAULT_CONFIG, section, key, value)
}

#[test]
fn every_numeric_walk_flag_refuses_hostile_values() {
    let dir = tempfile::tempdir().unwrap();
    let steps = count(1.0, 1000.0);
    let mut cases: Vec<(Vec<&str>, String, &str, bool)> = Vec::new();
    let steps_values = hostile(steps);
    for (value, limit) in &steps_values {
        cases.push((vec!["--steps"], value.clone(), "--steps", *limit));
    }
    // The seed is any u64: only values that are not one are hostile.
    for value in [
        "-1",
        "-0",
        "18446744073709551616",
        "1e308",
        "1.5",
        "nan",
        "inf",
    ] {
        cases.push((vec!["--seed"], value.into(), "--seed", false));
    }
    // The amplitude is checked on both terrains (on flat ground it has no effect).
    for (value, limit) in hostile(float(0.0, 0.2, false)) {
        cases.push((vec!["--amplitude"], value.clone(), "--amplitude", limit));
        cases.push((
            vec!["--terrain", "random", "--amplitude"],
            value,
            "--amplitude",
            limit,
        ));
    }
    // The single plate of --terrain plate: its height, and its index among the 12 plates of
    // the default 10 steps (plate 0 carries the initial stance).
    for (value, limit) in hostile(float(-0.2, 0.2, false)) {
        cases.push((
            vec!["--terrain", "plate", "--plate-height"],
            value,
            "--plate-height",
            limit,
        ));
    }
    for (value, limit) in hostile(count(1.0, 11.0)) {
        cases.push((
            vec!["--terrain", "plate", "--plate-index"],
            value,
            "--plate-index",
            limit,
        ));
    }
    for (flags, value, name, limit) in &cases {
        let mut args = flags.clone();
        args.push(value);
        let out = sim_in(dir.path(), &args);
        let limit_text = match *name {
            "--steps" => "[1, 1000]",
            "--plate-height" => "[-0.2, 0.2]",
            "--plate-index" => "[1, 11]",
            _ => "[0, 0.2]",
        };
        let mut needles = vec![*name];
        if *limit {
            needles.push(limit_text);
        }
        assert_bad_input(&out, &needles, &format!("{args:?}"));
    }
    // The largest u64 is not read as "no steps": the message states the limit.
    let out = sim_in(dir.path(), &["--steps", "18446744073709551615"]);
    assert_bad_input(
        &out,
        &["--steps: must be in [1, 1000], got 18446744073709551615"],
        "u64::MAX steps",
    );
    assert!(names(dir.path()).is_empty(), "{:?}", names(dir.path()));
}

#[test]
fn every_numeric_config_key_refuses_hostile_values() {
    let dir = tempfile::tempdir().unwrap();
    let config = dir.path().join("c.toml");
    for (key, range) in CONFIG_KEYS {
        let (section, name) = key.rsplit_once('.').unwrap();
        for (value, limit) in hostile(*range) {
            // As an override: the error names the override and the range.
            let set = format!("{key}={value}");
            let out = sim_in(dir.path(), &["--set", &set]);
            let hi = format!("{}]", range.hi);
            let mut needles = vec![format!("--set {set}: ")];
            if limit {
                needles.push(hi.clone());
            }
            let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
            assert_bad_input(&out, &needles, &set);
            // In a configuration file: the error names the file, the key and its line.
            let (text, line) = default_config_with(section, name, &value);
            std::fs::write(&config, text).unwrap();
            let out = sim_in(dir.path(), &["--config", "c.toml"]);
            let place = format!("c.toml: [{section}].{name} (line {line}): ");
            let mut needles = vec![place.as_str()];
            if limit {
                needles.push(&hi);
            }
            assert_bad_input(&out, &needles, &format!("{key} = {value} in a file"));
        }
    }
    for (key, values) in CONFIG_ARRAYS {
        let (section, name) = key.rsplit_once('.').unwrap();
        for value in *values {
            let set = format!("{key}={value}");
            let out = sim_in(dir.path(), &["--set", &set]);
            assert_bad_input(&out, &[&format!("--set {set}: ")], &set);
            let (text, line) = default_config_with(section, name, value);
            std::fs::write(&config, text).unwrap();
            let out = sim_in(dir.path(), &["--config", "c.toml"]);
            let place = format!("c.toml: [{section}].{name} (line {line}): ");
            assert_bad_input(&out, &[&place], &format!("{key} = {value} in a file"));
        }
    }
    assert_eq!(names(dir.path()), ["c.toml"]);
}

#[test]
fn weights_without_a_stabilising_controller_name_the_override() {
    let dir = tempfile::tempdir().unwrap();
    let out = sim_in(dir.path(), &["--set", "preview.q=1e-30"]);
    assert_bad_input(
        &out,
        &["--set preview.q=1e-30: no stabilising preview controller"],
        "q = 1e-30",
    );
}

// ---------------------------------------------------------------------------------------------
// Scenario files

/// A scenario that uses every key (a sine auxiliary ZMP, the tau mode with poles).
const SCENARIO: &str = "\
[preview]
g = 9.8
zc = 0.8
dt = 0.005
q = 1.0
r = 1e-10
horizon = 320

[reference]
start = 0.8
single_support = 0.7
double_support = 0.1
step_length = 0.3
steps = 2
duration = 5.0

[aux]
kind = \"sine\"
start = 1.0
end = 1.3
magnitude = 0.05
frequency = 50.0

[inverse]
mode = \"tau\"
reset_at = 1.3
poles = [0.95, 0.951, 0.0]
tau_window = 1.0
";

/// Every numeric key of a scenario with its documented range (`sim::offline::scenario`), as
/// far as it does not depend on another key; `extra` are further hostile values: the ones
/// beyond limits set by other keys.
const SCENARIO_KEYS: &[(&str, &str, Range, &[&str])] = &[
    ("preview", "g", float(0.0, 100.0, true), &[]),
    ("preview", "zc", float(0.0, 10.0, true), &[]),
    ("preview", "dt", float(1e-4, 0.1, false), &[]),
    ("preview", "q", float(0.0, 1e12, true), &[]),
    ("preview", "r", float(0.0, 1e12, true), &[]),
    ("preview", "horizon", count(1.0, 4000.0), &["1000000000000"]),
    // [0, duration): 5.0 and 10.0 start at or after the end of the run.
    (
        "reference",
        "start",
        float(0.0, 5.0, false),
        &["5.0", "10.0"],
    ),
    ("reference", "single_support", float(0.0, 10.0, true), &[]),
    ("reference", "double_support", float(0.0, 10.0, false), &[]),
    (
        "reference",
        "step_length",
        float(-10.0, 10.0, false),
        &["0.0", "-0.0"],
    ),
    ("reference", "steps", count(1.0, 1000.0), &[]),
    // >= dt, at most 1e6 samples, and covering the plan (which ends at 2.4 s).
    (
        "reference",
        "duration",
        float(0.0, 5000.0, true),
        &["0.001", "2.0", "1e7"],
    ),
    // [0, duration).
    (
        "aux",
        "start",
        float(0.0, 4.999999999999999, false),
        &["5.0", "7.0"],
    ),
    // > start (1.0), finite.
    ("aux", "end", float(1.0, f64::MAX, true), &["0.5"]),
    ("aux", "magnitude", float(-1.0, 1.0, false), &[]),
    ("aux", "frequency", float(-1e4, 1e4, false), &[]),
    // (0, duration).
    (
        "inverse",
        "reset_at",
        float(0.0, 4.999999999999999, true),
        &["5.0", "7.0"],
    ),
    (
        "inverse",
        "tau_window",
        float(0.0, 5.0, true),
        &["1e7", "5.000001"],
    ),
];

/// `SCENARIO` with `key` of `[section]` set to `value`.
fn scenario_with(section: &str, key: &str, value: &str) -> String {
    with_value(SCENARIO, section, key, value).0
}

#[test]
fn every_numeric_scenario_key_refuses_hostile_values() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("s.toml");
    let out_dir = dir.path().join("out");
    // The scenario itself is good.
    std::fs::write(&path, SCENARIO).unwrap();
    let good = sim_in(dir.path(), &["pattern", "s.toml", "--out", "out"]);
    assert_eq!(good.status.code(), Some(0), "{}", stderr(&good));
    std::fs::remove_dir_all(&out_dir).unwrap();

    let poles = [
        "[1.0, 0.0, 0.0]",
        "[0.9, 0.9, nan]",
        "[inf, 0.0, 0.0]",
        "[0.95, 0.951, 0.0, 7.0]",
        "[0.9]",
    ];
    let mut cases: Vec<(&str, &str, String)> = Vec::new();
    for (section, key, range, extra) in SCENARIO_KEYS {
        let mut values: Vec<String> = hostile(*range).into_iter().map(|(v, _)| v).collect();
        values.extend(extra.iter().map(|v| v.to_string()));
        for v in values {
            cases.push((section, key, v));
        }
    }
    for p in poles {
        cases.push(("inverse", "poles", p.to_owned()));
    }
    for (section, key, value) in &cases {
        std::fs::write(&path, scenario_with(section, key, value)).unwrap();
        let out = sim_in(dir.path(), &["pattern", "s.toml", "--out", "out"]);
        let place = format!("s.toml: [{section}].{key}");
        assert_bad_input(&out, &[&place], &format!("[{section}].{key} = {value}"));
        assert!(
            !out_dir.exists(),
            "[{section}].{key} = {value}: out/ created"
        );
    }
}

#[test]
fn q_zero_is_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("s.toml"),
        scenario_with("preview", "q", "0.0"),
    )
    .unwrap();
    let out = sim_in(dir.path(), &["pattern", "s.toml", "--out", "out"]);
    assert_bad_input(
        &out,
        &["s.toml: [preview].q: must be > 0, got 0: with Q = 0"],
        "q = 0",
    );
}

#[test]
fn endless_inputs_are_refused_quickly() {
    let dir = tempfile::tempdir().unwrap();
    let start = Instant::now();
    let out = sim_in(dir.path(), &["pattern", "/dev/zero", "--out", "out"]);
    assert_bad_input(&out, &["/dev/zero: file: not a regular file"], "pattern");
    let out = sim_in(dir.path(), &["--config", "/dev/zero"]);
    assert_bad_input(&out, &["/dev/zero: file: not a regular file"], "config");
    let out = sim_in(dir.path(), &["--model", "/dev/zero"]);
    assert_bad_input(&out, &["--model: /dev/zero is not a regular file"], "model");
    assert!(start.elapsed() < Duration::from_secs(10));
    assert!(names(dir.path()).is_empty());
}

// ---------------------------------------------------------------------------------------------
// Output paths

#[test]
fn the_same_file_for_two_outputs_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    for (mcap, summary) in [
        ("same.out", "same.out"),
        ("sub/../same.out", "./same.out"),
        ("same.out", &*dir.path().join("same.out").to_string_lossy()),
    ] {
        let out = sim_in(dir.path(), &["--mcap", mcap, "--summary", summary]);
        assert_bad_input(
            &out,
            &["--summary: ", "is the same file as --mcap"],
            &format!("{mcap} and {summary}"),
        );
    }
    // An output over an input.
    std::fs::write(dir.path().join("c.toml"), "[plan]\nsteps = 2\n").unwrap();
    let out = sim_in(dir.path(), &["--config", "c.toml", "--summary", "c.toml"]);
    assert_bad_input(
        &out,
        &["--summary: c.toml is the same file as --config"],
        "config",
    );
    // An existing file, the same through a symbolic link.
    std::fs::write(dir.path().join("real.out"), "keep").unwrap();
    std::os::unix::fs::symlink("real.out", dir.path().join("link.out")).unwrap();
    let out = sim_in(dir.path(), &["--mcap", "real.out", "--summary", "link.out"]);
    assert_bad_input(&out, &["is the same file as --mcap"], "symlink");
    assert_eq!(
        std::fs::read_to_string(dir.path().join("real.out")).unwrap(),
        "keep"
    );
    // A scenario in the pattern's output directory, under an output's name.
    std::fs::write(dir.path().join("sub/series.csv"), SCENARIO).unwrap();
    let out = sim_in(dir.path(), &["pattern", "sub/series.csv", "--out", "sub"]);
    assert_bad_input(
        &out,
        &["--out: ", "is the same file as SCENARIO"],
        "pattern",
    );
    assert_eq!(
        std::fs::read_to_string(dir.path().join("sub/series.csv")).unwrap(),
        SCENARIO
    );
    assert_eq!(names(dir.path()), ["c.toml", "link.out", "real.out", "sub"]);
}

#[test]
fn figures_refuse_an_amplitude_out_of_range_before_any_walk() {
    let dir = tempfile::tempdir().unwrap();
    let start = Instant::now();
    for bad in ["0.3", "-0.01", "NaN", "inf"] {
        let out = sim_in(
            dir.path(),
            &["figures", "--amplitude", bad, "--out", "figs"],
        );
        assert_bad_input(&out, &["--amplitude", "[0, 0.2]"], "figures --amplitude");
    }
    assert!(
        start.elapsed() < Duration::from_secs(2),
        "{:?}",
        start.elapsed()
    );
    assert!(names(dir.path()).is_empty(), "{:?}", names(dir.path()));
}

#[test]
fn bad_output_directories_fail_before_any_walk() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("file"), "").unwrap();
    let start = Instant::now();
    let out = sim_in(dir.path(), &["figures", "--out", "file"]);
    assert_bad_input(
        &out,
        &["--out: file exists and is not a directory"],
        "figures",
    );
    let out = sim_in(dir.path(), &["figures", "--out", "file/sub"]);
    assert_bad_input(&out, &["file/sub"], "figures under a file");
    // The figures' walks take seconds: failing this fast means none ran.
    assert!(
        start.elapsed() < Duration::from_secs(2),
        "{:?}",
        start.elapsed()
    );
    let out = sim_in(
        dir.path(),
        &["pattern", "/nonexistent.toml", "--out", "file"],
    );
    assert_eq!(out.status.code(), Some(2));
    std::fs::write(dir.path().join("s.toml"), SCENARIO).unwrap();
    let out = sim_in(dir.path(), &["pattern", "s.toml", "--out", "file"]);
    assert_bad_input(
        &out,
        &["--out: file exists and is not a directory"],
        "pattern",
    );
    let out = sim_in(dir.path(), &["--summary", "."]);
    assert_bad_input(&out, &["is a directory"], "summary");
    assert_eq!(names(dir.path()), ["file", "s.toml"]);
}

/// Asserts that a run that failed on a full disk left nothing but `keep` in `dir`.
fn assert_failed_cleanly(out: &Output, dir: &Path, keep: &[&str], case: &str) {
    let err = stderr(out);
    assert!(
        matches!(out.status.code(), Some(2 | 3)),
        "{case}: status {:?}, stderr: {err}",
        out.status
    );
    assert_eq!(err.lines().count(), 1, "{case}: {err}");
    assert!(err.starts_with("error: "), "{case}: {err}");
    assert_eq!(names(dir), keep, "{case}: stderr {err}");
}

#[test]
fn a_full_device_leaves_no_partial_file() {
    let dir = tempfile::tempdir().unwrap();
    let out = sim_in(
        dir.path(),
        &[
            "--steps",
            "1",
            "--summary",
            "new.json",
            "--mcap",
            "/dev/full",
        ],
    );
    assert_failed_cleanly(&out, dir.path(), &[], "--mcap /dev/full");
    assert!(stderr(&out).contains("/dev/full"), "{}", stderr(&out));
    let out = sim_in(dir.path(), &["--steps", "1", "--summary", "/dev/full"]);
    assert_failed_cleanly(&out, dir.path(), &[], "--summary /dev/full");
    assert!(stderr(&out).contains("/dev/full: "), "{}", stderr(&out));
}

/// A tmpfs of `size` mounted on a new directory, unmounted on drop; `None` where mounting is
/// not permitted (not root, no CAP_SYS_ADMIN).
struct SmallDisk {
    dir: tempfile::TempDir,
}

impl SmallDisk {
    fn mount(size: &str) -> Option<SmallDisk> {
        let dir = tempfile::tempdir().unwrap();
        let mounted = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir.path())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success());
        mounted.then_some(SmallDisk { dir })
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.dir.path()).status();
    }
}

#[test]
fn a_full_disk_leaves_no_partial_file() {
    let Some(disk) = SmallDisk::mount("64k") else {
        eprintln!("skipped: cannot mount a tmpfs here (needs root)");
        return;
    };
    let d = disk.path();
    // The scenario's series.csv (~90 kB) does not fit.
    std::fs::write(d.join("s.toml"), SCENARIO).unwrap();
    let out = sim_in(d, &["pattern", "s.toml", "--out", "out"]);
    assert_failed_cleanly(&out, &d.join("out"), &[], "pattern");
    // Nor does the MCAP log of a one-step walk; no summary is written after a failed log.
    let out = sim_in(
        d,
        &["--steps", "1", "--mcap", "run.mcap", "--summary", "s.json"],
    );
    assert_failed_cleanly(&out, d, &["out", "s.toml"], "walk");
    // A previous complete output survives a failed run unchanged.
    std::fs::write(d.join("run.mcap"), "previous").unwrap();
    let out = sim_in(d, &["--steps", "1", "--mcap", "run.mcap"]);
    assert_failed_cleanly(&out, d, &["out", "run.mcap", "s.toml"], "walk over a file");
    assert_eq!(std::fs::read(d.join("run.mcap")).unwrap(), b"previous");
}

// ---------------------------------------------------------------------------------------------
// Honest status

#[test]
fn ignored_flags_warn_and_negative_zero_is_zero() {
    let dir = tempfile::tempdir().unwrap();
    let out = sim_in(
        dir.path(),
        &["--steps", "1", "--seed", "99", "--amplitude", "0.05"],
    );
    assert!(matches!(out.status.code(), Some(0 | 1)), "{}", stderr(&out));
    let err = stderr(&out);
    assert!(
        err.contains("warning: --seed has no effect with --terrain flat")
            && err.contains("warning: --amplitude has no effect with --terrain flat"),
        "{err}"
    );
    let out = sim_in(
        dir.path(),
        &["config", "--no-feedback", "--set", "feedback.x.k1=-2"],
    );
    assert_eq!(out.status.code(), Some(0));
    assert!(
        stderr(&out).contains("--set feedback.x.k1=-2 has no effect: [feedback] is off"),
        "{}",
        stderr(&out)
    );

    let out = sim_in(
        dir.path(),
        &[
            "--terrain",
            "random",
            "--amplitude",
            "-0",
            "--steps",
            "1",
            "--mcap",
            "--summary",
            "s.json",
        ],
    );
    assert!(matches!(out.status.code(), Some(0 | 1)), "{}", stderr(&out));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("amplitude 0 m"), "{stdout}");
    let summary = std::fs::read_to_string(dir.path().join("s.json")).unwrap();
    assert!(summary.contains("\"amplitude\": 0.0,"), "{summary}");
    assert!(dir.path().join("runs/random-seed0-a0-tau.mcap").exists());

    let out = sim_in(dir.path(), &["config", "--set", "swing.clearance=-0.0"]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("\nclearance = 0.0\n"), "{stdout}");
    let plain = sim_in(dir.path(), &["config", "--set", "swing.clearance=0.0"]);
    assert_eq!(out.stdout, plain.stdout, "-0 and 0 differ");
}

// ---------------------------------------------------------------------------------------------
// Signals

/// Asserts that `bytes` is a complete MCAP file (footer, summary and statistics that count
/// every message that reads back) and returns its number of `/state` messages.
fn complete_mcap_states(bytes: &[u8]) -> usize {
    mcap::read::footer(bytes).expect("has a footer");
    let summary = mcap::Summary::read(bytes).unwrap().expect("has a summary");
    let stats = summary.stats.expect("has statistics");
    let mut total = 0;
    let mut states = 0;
    for msg in mcap::MessageStream::new(bytes).unwrap() {
        let msg = msg.unwrap();
        total += 1;
        states += usize::from(msg.channel.topic == "/state");
    }
    assert_eq!(stats.message_count as usize, total);
    states
}

/// Starts a long walk, sends `signal` once its log is being written, and checks the exit
/// status, the summary and the log.
fn signal_stops_the_walk_cleanly(signal: &str, status: i32) {
    let dir = tempfile::tempdir().unwrap();
    let mut child = common::sim(&[])
        .args(["--steps", "60", "--no-feedback", "--mcap", "run.mcap"])
        .args(["--summary", "summary.json"])
        .current_dir(dir.path())
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    // The log's temporary file exists once the handlers are installed and the walk starts.
    let start = Instant::now();
    while !names(dir.path())
        .iter()
        .any(|n| n.starts_with(".run.mcap.") && n.ends_with(".part"))
    {
        assert!(start.elapsed() < Duration::from_secs(30), "no log started");
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(300));
    let kill = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let exit = child.wait().unwrap();
    assert_eq!(exit.code(), Some(status), "SIG{signal}: {exit:?}");
    let summary: BTreeMap<String, Value> =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["outcome"], "interrupted");
    let states = complete_mcap_states(&std::fs::read(dir.path().join("run.mcap")).unwrap());
    assert!(states > 0);
    // The walk stopped early: far fewer than the 60 steps.
    assert!(summary["steps_completed"].as_u64().unwrap() < 60);
    assert_eq!(names(dir.path()), ["run.mcap", "summary.json"]);
}

#[test]
fn sigint_stops_the_walk_cleanly() {
    signal_stops_the_walk_cleanly("INT", 130);
}

#[test]
fn sigterm_stops_the_walk_cleanly() {
    signal_stops_the_walk_cleanly("TERM", 143);
}

#[test]
fn sighup_stops_the_walk_cleanly() {
    signal_stops_the_walk_cleanly("HUP", 129);
}

/// Starts `sim` with `args` in `dir`, sends `signal` `delay` after the run's log has been
/// started (the outputs exist before any phase of the walk), and returns the exit status and
/// how long the process took to end after the signal.
fn signal_after(
    dir: &Path,
    args: &[&str],
    signal: &str,
    delay: Duration,
) -> (std::process::ExitStatus, Duration) {
    let mut child = common::sim(&[])
        .args(args)
        .current_dir(dir)
        .stdout(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !names(dir)
        .iter()
        .any(|n| n.starts_with(".run.mcap.") && n.ends_with(".part"))
    {
        assert!(start.elapsed() < Duration::from_secs(30), "no log started");
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(delay);
    let kill = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let sent = Instant::now();
    let exit = loop {
        if let Some(exit) = child.try_wait().unwrap() {
            break exit;
        }
        if sent.elapsed() > Duration::from_secs(20) {
            child.kill().unwrap();
            child.wait().unwrap();
            panic!("{args:?}: still running 20 s after SIG{signal}");
        }
        std::thread::sleep(Duration::from_millis(5));
    };
    (exit, sent.elapsed())
}

/// Every phase of a walk ends within a second of a signal, with a complete summary and log:
/// the settling before the controller starts (here 10 s of it), and the multibody correction
/// of a 1000-step plan before the first control cycle (seconds of work).
#[test]
fn signals_stop_every_phase_of_a_walk_within_a_second() {
    let outputs = ["--mcap", "run.mcap", "--summary", "summary.json"];
    for (phase, args, signal, status) in [
        (
            "settling",
            &["--set", "fall.settle_time=10"][..],
            "INT",
            130,
        ),
        ("correction", &["--steps", "1000"][..], "TERM", 143),
        ("correction", &["--steps", "1000"][..], "HUP", 129),
    ] {
        let dir = tempfile::tempdir().unwrap();
        let all: Vec<&str> = args.iter().chain(&outputs).copied().collect();
        let (exit, took) = signal_after(dir.path(), &all, signal, Duration::from_millis(300));
        assert_eq!(exit.code(), Some(status), "{phase}, SIG{signal}: {exit:?}");
        assert!(
            took < Duration::from_secs(1),
            "{phase}: SIG{signal} took {took:?} to end the run"
        );
        let summary: BTreeMap<String, Value> = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(summary["outcome"], "interrupted", "{phase}");
        assert_eq!(summary["steps_completed"], 0, "{phase}");
        complete_mcap_states(&std::fs::read(dir.path().join("run.mcap")).unwrap());
        assert_eq!(names(dir.path()), ["run.mcap", "summary.json"], "{phase}");
    }
}

/// A FIFO given as an input file is refused at once (it would be waited on for ever): as the
/// walk configuration, as a scenario and as the robot model.
#[test]
fn a_fifo_as_an_input_file_is_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let fifo = dir.path().join("input.fifo");
    let made = Command::new("mkfifo").arg(&fifo).status().unwrap();
    assert!(made.success());
    let start = Instant::now();
    let out = sim_in(dir.path(), &["--config", "input.fifo"]);
    assert_bad_input(&out, &["input.fifo: file: not a regular file"], "config");
    let out = sim_in(dir.path(), &["pattern", "input.fifo", "--out", "out"]);
    assert_bad_input(&out, &["input.fifo: file: not a regular file"], "pattern");
    let out = sim_in(dir.path(), &["--model", "input.fifo"]);
    assert_bad_input(
        &out,
        &["--model: input.fifo is not a regular file"],
        "model",
    );
    assert!(start.elapsed() < Duration::from_secs(10));
    assert_eq!(names(dir.path()), ["input.fifo"]);
}

// ---------------------------------------------------------------------------------------------
// Runaway physics and model options

/// The robot model with `from` replaced by `to` (which must occur once), written to `dir/name`.
fn model_variant(dir: &Path, name: &str, from: &str, to: &str) {
    let xml = include_str!("../models/hrp2c/hrp2c.xml");
    assert_eq!(xml.matches(from).count(), 1, "{from}");
    std::fs::write(dir.join(name), xml.replacen(from, to, 1)).unwrap();
}

/// Physics options out of their documented bounds are refused before any work, with one line
/// that names the model and the option, by the walk and by the sweep.
#[test]
fn model_options_out_of_their_bounds_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let gravity = r#"gravity="0 0 -9.81""#;
    for (name, from, to, needle) in [
        (
            "g.xml",
            gravity,
            r#"gravity="0 0 -1e30""#,
            "<option gravity>: [0.0, 0.0, -1e30]",
        ),
        (
            "t.xml",
            r#"timestep="0.001""#,
            r#"timestep="0.05""#,
            "<option timestep>: 0.05 s",
        ),
        (
            "i.xml",
            r#"iterations="50""#,
            r#"iterations="1000000""#,
            "<option iterations>: 1000000",
        ),
    ] {
        model_variant(dir.path(), name, from, to);
        let out = sim_in(dir.path(), &["--model", name]);
        assert_bad_input(&out, &[&format!("--model {name}: "), needle], name);
        let out = sim_in(
            dir.path(),
            &[
                "sweep",
                "--model",
                name,
                "--amplitudes",
                "0.03",
                "--seeds",
                "0..1",
                "--out",
                "sweep",
            ],
        );
        assert_bad_input(&out, &[&format!("--model {name}: "), needle], name);
    }
    // Nothing was written (the sweep may have made its empty output directory).
    let written: Vec<String> = names(dir.path())
        .into_iter()
        .filter(|n| !n.ends_with(".xml"))
        .collect();
    assert!(written.iter().all(|n| n == "sweep"), "{written:?}");
    if written.len() == 1 {
        assert!(names(&dir.path().join("sweep")).is_empty());
    }
}

/// A simulation that blows up (a head joint far too stiff for the explicit integrator; every
/// option within its bounds) ends the run at once with exit status 3, the error on one line
/// after MuJoCo's one warning, and a complete summary and log with the outcome `diverged`:
/// while the robot settles, and in the walk (no settling).
#[test]
fn a_diverging_simulation_ends_the_run_with_a_complete_summary() {
    let dir = tempfile::tempdir().unwrap();
    model_variant(
        dir.path(),
        "stiff.xml",
        r#"<joint armature="0.02"/>"#,
        r#"<joint armature="0.02" stiffness="1e9"/>"#,
    );
    for (phase, extra) in [("settling", None), ("walk", Some("fall.settle_time=0"))] {
        let mut args = vec!["--model", "stiff.xml", "--mcap", "run.mcap"];
        args.extend(["--summary", "summary.json"]);
        if let Some(set) = extra {
            args.extend(["--set", set]);
        }
        let mut child = common::sim(&[])
            .args(&args)
            .current_dir(dir.path())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let start = Instant::now();
        while child.try_wait().unwrap().is_none() {
            if start.elapsed() > Duration::from_secs(30) {
                child.kill().unwrap();
                child.wait().unwrap();
                panic!("{phase}: a diverged simulation still runs after 30 s");
            }
            std::thread::sleep(Duration::from_millis(10));
        }
        let out = child.wait_with_output().unwrap();
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(3), "{phase}: {err}");
        let lines: Vec<&str> = err.lines().collect();
        assert_eq!(lines.len(), 2, "{phase}: {err}");
        assert!(lines[0].starts_with("MuJoCo warning: "), "{phase}: {err}");
        assert!(
            lines[1].starts_with("error: the simulation diverged at t = "),
            "{phase}: {err}"
        );
        let summary: BTreeMap<String, Value> = serde_json::from_str(
            &std::fs::read_to_string(dir.path().join("summary.json")).unwrap(),
        )
        .unwrap();
        assert_eq!(summary["outcome"], "diverged", "{phase}");
        assert_eq!(summary["steps_completed"], 0, "{phase}");
        assert!(summary["sim_time"].as_f64().unwrap() < 0.3, "{phase}");
        complete_mcap_states(&std::fs::read(dir.path().join("run.mcap")).unwrap());
        assert_eq!(
            names(dir.path()),
            ["run.mcap", "stiff.xml", "summary.json"],
            "{phase}"
        );
    }
}

/// A robot that never stands on its feet does not walk: with the model's gravity pointing up
/// the robot rises off the ground, and the run ends as a fall (exit status 1, `no-support`)
/// half a second after the controller took over, with no step done; without gravity it drifts
/// and falls over (the soles carry nothing either).
#[test]
fn a_robot_that_never_touches_the_ground_does_not_walk() {
    let dir = tempfile::tempdir().unwrap();
    let gravity = r#"gravity="0 0 -9.81""#;
    model_variant(dir.path(), "none.xml", gravity, r#"gravity="0 0 0""#);
    let out = sim_in(dir.path(), &["--model", "none.xml", "--steps", "3"]);
    assert_eq!(out.status.code(), Some(1), "none.xml: {}", stderr(&out));
    let name = "up.xml";
    model_variant(dir.path(), name, gravity, r#"gravity="0 0 9.81""#);
    let out = sim_in(
        dir.path(),
        &["--model", name, "--steps", "3", "--summary", "summary.json"],
    );
    assert_eq!(out.status.code(), Some(1), "{name}: {}", stderr(&out));
    let summary: BTreeMap<String, Value> =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["outcome"], "fell");
    assert_eq!(summary["fall_reason"], "no-support");
    assert_eq!(summary["steps_completed"], 0);
    assert_eq!(summary["ss_cycles"], 0);
    // Settling (0.3 s) and the loss time (0.5 s).
    let t = summary["fall_time"].as_f64().unwrap();
    assert!((t - 0.8).abs() < 0.011, "fell at {t}");
}

// ---------------------------------------------------------------------------------------------
// Errors on one line

/// Malformed TOML whose parser messages have several lines (a duplicate table, a non-ASCII
/// table name, a table 5000 levels deep, arrays 5000 deep), in a walk configuration and in a
/// scenario, and a model whose include MuJoCo cannot find: each is one short line that names
/// the file (and the table or key where there is one).
#[test]
fn every_error_is_one_line_naming_its_file() {
    let dir = tempfile::tempdir().unwrap();
    let deep_table = format!("[{}]\n", vec!["a"; 5000].join("."));
    let deep_array = format!("a = {}{}\n", "[".repeat(5000), "]".repeat(5000));
    for (name, text, needle) in [
        (
            "dup.toml",
            "[plan]\nsteps = 3\n[plan]\nsteps = 4\n".to_owned(),
            "[plan] (line 3): invalid table header: duplicate key `plan`",
        ),
        (
            "unicode.toml",
            "[plän]\nsteps = 3\n".to_owned(),
            "[plän] (line 1): invalid table header",
        ),
        (
            "deep.toml",
            deep_table,
            "[a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a.a....] (line 1)",
        ),
        ("array.toml", deep_array, "a (line 1): recursion limit"),
    ] {
        std::fs::write(dir.path().join(name), text).unwrap();
        for args in [
            vec!["--config", name],
            vec!["pattern", name, "--out", "out"],
        ] {
            let out = sim_in(dir.path(), &args);
            assert_bad_input(&out, &[&format!("{name}: "), needle], name);
            assert!(stderr(&out).len() < 300, "{name}: {}", stderr(&out));
        }
    }
    model_variant(
        dir.path(),
        "include.xml",
        "<visual>",
        r#"<include file="missing-part.xml"/><visual>"#,
    );
    // Included files are read before MuJoCo sees the model (world::scene::RobotModel::source).
    let out = sim_in(dir.path(), &["--model", "include.xml"]);
    assert_bad_input(
        &out,
        &[
            "include.xml: <include file=\"missing-part.xml\">: ",
            "No such file",
        ],
        "include",
    );
}
