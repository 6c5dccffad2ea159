//! The walk command (`sim` without a subcommand): exit status and messages for bad input, the
//! JSON summary, determinism, the `--mcap` run log, and a log that survives an error in the
//! middle of a run. Signals (SIGINT, SIGTERM, SIGHUP) are tested in `hostile_input.rs`.
#![forbid(unsafe_code)]

mod common;

use common::{read_json, sim_in, BEFORE_TOUCHDOWN_DEFAULTS, IN_THE_STABILISED_LOOP};
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Output;
use std::sync::atomic::AtomicBool;

use clap::Parser;
use mujoco::Data;
use serde_json::Value;
use sim::cmd::cli::Cli;
use sim::log::mcap_writer::LogOutputs;
use sim::log::walk_log::WalkLog;
use sim::run::walk::{prepare, CycleRecord, ObserverError, WalkEvent, WalkObserver};
use sim::SimError;

/// The control period of the walk (s).
const DT: f64 = 0.005;

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Asserts a bad-input failure: exit status 2, nothing on stdout (no simulation ran, as the
/// walk prints its summary line only after simulating), and one error line on stderr that
/// contains `needle`.
fn assert_bad_input(out: &Output, needle: &str) {
    let err = stderr(out);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(
        out.stdout.is_empty(),
        "stdout: {}",
        String::from_utf8_lossy(&out.stdout)
    );
    assert_eq!(err.lines().count(), 1, "one line expected: {err}");
    assert!(err.starts_with("error: ") && err.contains(needle), "{err}");
}

/// Messages of an MCAP file by topic: (log time, JSON payload).
fn messages_by_topic(bytes: &[u8]) -> BTreeMap<String, Vec<(u64, Value)>> {
    let mut topics: BTreeMap<String, Vec<(u64, Value)>> = BTreeMap::new();
    for msg in mcap::MessageStream::new(bytes).unwrap() {
        let msg = msg.unwrap();
        let value: Value = serde_json::from_slice(&msg.data).unwrap();
        topics
            .entry(msg.channel.topic.clone())
            .or_default()
            .push((msg.log_time, value));
    }
    topics
}

/// Asserts that `bytes` is a complete MCAP file (footer, summary and statistics) and returns
/// its messages by topic; the statistics count every message that reads back.
fn complete_mcap(bytes: &[u8]) -> BTreeMap<String, Vec<(u64, Value)>> {
    mcap::read::footer(bytes).expect("has a footer");
    let summary = mcap::Summary::read(bytes).unwrap().expect("has a summary");
    let stats = summary.stats.expect("has statistics");
    let topics = messages_by_topic(bytes);
    let total: usize = topics.values().map(Vec::len).sum();
    assert_eq!(stats.message_count as usize, total);
    topics
}

#[test]
fn bad_flag_is_exit_status_2() {
    let dir = tempfile::tempdir().unwrap();
    let out = sim_in(dir.path(), &["--no-such-flag"]);
    assert_eq!(out.status.code(), Some(2), "{}", stderr(&out));
    assert!(out.stdout.is_empty());
    assert!(stderr(&out).contains("--no-such-flag"));
}

#[test]
fn bad_amplitude_is_one_clear_line() {
    let dir = tempfile::tempdir().unwrap();
    for value in ["-0.01", "nan", "inf"] {
        let out = sim_in(dir.path(), &["--terrain", "random", "--amplitude", value]);
        assert_bad_input(
            &out,
            "--amplitude: plate height amplitude must be in [0, 0.2] m",
        );
    }
}

#[test]
fn unwritable_outputs_fail_before_simulating() {
    let dir = tempfile::tempdir().unwrap();
    let out = sim_in(dir.path(), &["--summary", "/nonexistent/x.json"]);
    assert_bad_input(&out, "/nonexistent/x.json");
    let out = sim_in(dir.path(), &["--mcap", "/nonexistent/x.mcap"]);
    assert_bad_input(&out, "/nonexistent/x.mcap");
    // The default log directory cannot be created under a file.
    std::fs::write(dir.path().join("runs"), "not a directory").unwrap();
    let out = sim_in(dir.path(), &["--mcap"]);
    assert_bad_input(&out, "runs");
}

/// Runs a 2-step flat walk of the default variant; returns the exit status and the summary.
fn flat_walk(dir: &Path) -> (Option<i32>, BTreeMap<String, Value>) {
    let path = dir.join("summary.json");
    let out = sim_in(dir, &["--steps", "2", "--summary", path.to_str().unwrap()]);
    assert!(
        stderr(&out).is_empty(),
        "stderr of a walk: {}",
        stderr(&out)
    );
    (out.status.code(), read_json(&path))
}

#[test]
fn flat_walk_exits_0() {
    let dir = tempfile::tempdir().unwrap();
    let (code, summary) = flat_walk(dir.path());
    assert_eq!(code, Some(0), "summary: {summary:?}");
    assert_eq!(summary["outcome"], "walked");
    assert_eq!(summary["fall_time"], Value::Null);
    assert_eq!(summary["steps_completed"], 2);
}

#[test]
fn walk_summary_has_every_key() {
    let dir = tempfile::tempdir().unwrap();
    let (code, summary) = flat_walk(dir.path());
    // The exit status follows the outcome.
    let expected_code = match summary["outcome"].as_str() {
        Some("walked") => 0,
        Some("fell") => 1,
        other => panic!("outcome {other:?}"),
    };
    assert_eq!(code, Some(expected_code));
    for key in [
        "outcome",
        "fall_time",
        "steps_completed",
        "sim_time",
        "time_shift",
        "resets",
        "max_zmp_error_all_phases",
        "ss_zmp_error_median",
        "ss_zmp_error_p95",
        "sole_edge_fraction",
        "com_drift_first",
        "com_drift_last",
        "com_drift_per_step",
        "ss_zmp_error_p95_first",
        "ss_zmp_error_p95_last",
        "ss_zmp_error_p95_per_step",
        "landing_error_median",
        "landing_error_max",
        "step_durations",
        "step_duration_min",
        "step_duration_median",
        "step_duration_max",
        "step_duration_std",
        "plate_index",
        "plate_height",
        "ik_clamps",
        "seed",
        "amplitude",
        "variant",
        "wall_time_s",
        "physics_steps_per_s",
    ] {
        assert!(summary.contains_key(key), "missing {key}: {summary:?}");
    }
    assert_eq!(summary["fall_time"].is_null(), expected_code == 0);
    assert_eq!(summary["variant"], "tau");
    assert_eq!(summary["terrain"], "flat");
    assert_eq!(summary["amplitude"], 0.0);
    assert!(summary["physics_steps_per_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn plate_terrain_checks_its_plate_and_records_it() {
    let dir = tempfile::tempdir().unwrap();
    // Ten steps lay plates 0 to 11; plate 0 carries the initial stance.
    for (flag, value, needle) in [
        ("--plate-height", "0.25", "plate height"),
        ("--plate-height", "nan", "plate height"),
        ("--plate-index", "0", "plate index"),
        ("--plate-index", "12", "plate index"),
    ] {
        let out = sim_in(dir.path(), &["--terrain", "plate", flag, value]);
        assert_bad_input(&out, needle);
    }
    let path = dir.path().join("plate.json");
    let out = sim_in(
        dir.path(),
        &[
            "--terrain",
            "plate",
            "--plate-index",
            "1",
            "--plate-height",
            "-0.02",
            "--steps",
            "2",
            "--seed",
            "3",
            "--summary",
            path.to_str().unwrap(),
        ],
    );
    assert!(
        stderr(&out).contains("--seed has no effect with --terrain plate"),
        "{}",
        stderr(&out)
    );
    let summary = read_json(&path);
    assert_eq!(summary["terrain"], "plate");
    assert_eq!(summary["plate_index"], 1);
    assert_eq!(summary["plate_height"], -0.02);
    assert_eq!(summary["amplitude"], 0.02);
    if summary["outcome"] == "walked" {
        assert_eq!(summary["step_durations"].as_array().unwrap().len(), 2);
    }
    // The plate flags describe --terrain plate only.
    let out = sim_in(
        dir.path(),
        &[
            "--steps",
            "1",
            "--plate-height",
            "-0.02",
            "--summary",
            path.to_str().unwrap(),
        ],
    );
    assert!(
        stderr(&out).contains("--plate-height has no effect with --terrain flat"),
        "{}",
        stderr(&out)
    );
    assert_eq!(read_json(&path)["plate_height"], Value::Null);
}

#[test]
fn same_seed_and_flags_give_the_same_summary() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str| {
        let path = dir.path().join(name);
        let out = sim_in(
            dir.path(),
            &[
                "--terrain",
                "random",
                "--seed",
                "7",
                "--steps",
                "3",
                "--no-tau-adjust",
                "--summary",
                path.to_str().unwrap(),
            ],
        );
        assert!(matches!(out.status.code(), Some(0 | 1)), "{}", stderr(&out));
        let mut summary = read_json(&path);
        for timing in ["wall_time_s", "physics_steps_per_s"] {
            assert!(summary.remove(timing).is_some());
        }
        summary
    };
    // Floats are written in their shortest round-trip form and read back exactly, so equal
    // JSON values are equal bits.
    assert_eq!(run("a.json"), run("b.json"));
}

#[test]
fn mcap_log_has_one_tf_and_state_per_cycle_and_is_reproducible() {
    let dir = tempfile::tempdir().unwrap();
    let summary_path = dir.path().join("summary.json");
    let args = [
        "--terrain",
        "random",
        "--seed",
        "3",
        "--steps",
        "2",
        "--mcap",
        "--summary",
        summary_path.to_str().unwrap(),
    ];
    let out = sim_in(dir.path(), &args);
    assert!(matches!(out.status.code(), Some(0 | 1)), "{}", stderr(&out));
    // The default name: runs/<terrain>-seed<N>-a<amplitude mm>-<variant>.mcap.
    let log = dir.path().join("runs/random-seed3-a30-tau.mcap");
    let bytes = std::fs::read(&log).expect("default log file");
    let topics = complete_mcap(&bytes);
    let summary = read_json(&summary_path);

    let tf = &topics["/tf"];
    let state = &topics["/state"];
    let markers = &topics["/markers"];
    assert_eq!(tf.len(), state.len());
    assert_eq!(markers.len(), state.len());
    // One record per control cycle: simulation time advances by one period from message to
    // message, and the last cycle is the one the run ended on.
    let times: Vec<f64> = state
        .iter()
        .map(|(_, v)| v["t"].as_f64().unwrap())
        .collect();
    for pair in times.windows(2) {
        assert!((pair[1] - pair[0] - DT).abs() < 1e-9, "{pair:?}");
    }
    assert_eq!(times.last().copied(), summary["sim_time"].as_f64());
    let cycles = ((times[times.len() - 1] - times[0]) / DT).round() as usize + 1;
    assert_eq!(state.len(), cycles);
    for ((tf_time, _), (state_time, _)) in tf.iter().zip(state) {
        assert_eq!(tf_time, state_time);
    }
    // Every cycle has a support polygon while the robot stands or walks.
    let first = &state[0].1;
    assert_eq!(first["phase"], 0.0);
    assert_eq!(
        state.last().unwrap().1["resets"].as_f64(),
        summary["resets"].as_f64()
    );
    // The log starts at t = 0 with the settling; the controller starts at the first record with
    // the pattern's fields.
    let start = state
        .iter()
        .position(|(_, v)| v.get("tau").is_some())
        .unwrap();
    let polygon = &markers[start].1["entities"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["id"] == "support_polygon")
        .unwrap()["lines"][0]["points"];
    // Both soles on the ground, side by side, when the controller starts: a rectangle.
    assert_eq!(polygon.as_array().unwrap().len(), 4, "{polygon}");
    // Phase changes were logged as events.
    assert!(topics["/events"]
        .iter()
        .any(|(_, e)| e["message"].as_str().unwrap().starts_with("phase 0 -> ")));

    // The same run again gives the same bytes.
    let again = dir.path().join("again.mcap");
    let mut args2: Vec<&str> = args[..6].to_vec();
    args2.extend(["--mcap", again.to_str().unwrap()]);
    let out = sim_in(dir.path(), &args2);
    assert!(matches!(out.status.code(), Some(0 | 1)), "{}", stderr(&out));
    assert!(std::fs::read(&again).unwrap() == bytes, "logs differ");
}

/// Forwards to a [`WalkLog`] and fails at cycle `fail_at`.
struct FailingObserver {
    log: WalkLog,
    cycles: usize,
    fail_at: usize,
}

impl WalkObserver for FailingObserver {
    fn cycle(&mut self, data: &Data, record: &CycleRecord) -> Result<(), ObserverError> {
        if self.cycles == self.fail_at {
            return Err(SimError::Diverged { time: 0.25 }.into());
        }
        self.cycles += 1;
        self.log.cycle(data, record)
    }
    fn event(&mut self, t: f64, event: &WalkEvent) -> Result<(), ObserverError> {
        self.log.event(t, event)
    }
}

#[test]
fn error_mid_run_leaves_a_complete_log() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("failed.mcap");
    let cli = Cli::try_parse_from(["sim", "--steps", "2"]).unwrap();
    let walk = prepare(&sim::cmd::walk::spec(&cli.walk).unwrap()).unwrap();
    let mut observer = FailingObserver {
        log: WalkLog::create(LogOutputs::mcap(&path), &walk).unwrap(),
        cycles: 0,
        fail_at: 50,
    };
    let stop = AtomicBool::new(false);
    let err = walk.run(&mut observer, &stop).unwrap_err();
    assert!(matches!(err, SimError::Diverged { .. }), "{err}");
    drop(observer);
    let topics = complete_mcap(&std::fs::read(&path).unwrap());
    assert_eq!(topics["/state"].len(), 50);
    assert_eq!(topics["/tf"].len(), 50);
}

/// The foot placement feedback lands the feet on their plates: on the ±30 mm plates of seed 10
/// every foot stands within 3 cm of its planned foothold with it (the margin of a 0.24 m sole
/// in the middle of a 0.30 m plate, so the whole sole is on its plate), and at least one foot
/// beyond that margin without it. The contrast is measured in the configuration the test was
/// written for, in both walks: the stabilised loop (`configs/walk/stabilised.toml`), the load
/// transfer off, the waist height at once
/// (`touchdown.height_follow = 0`) and the search at 0.3 m/s. In the default configuration
/// seed 10's feet land within 2 cm without the placement feedback too (1.9 cm), so this seed
/// shows no contrast there (docs/ablation.md measures the placement feedback on the full
/// seeds). With the placement feedback the feet also land within the margin in the default
/// configuration.
#[test]
fn placement_feedback_keeps_the_soles_on_their_plates() {
    let dir = tempfile::tempdir().unwrap();
    let landing = |placement: &str, written_for: bool| {
        let path = dir.path().join(format!("{placement}-{written_for}.json"));
        let set = format!("placement.enabled={placement}");
        let mut args = vec![
            "--terrain",
            "random",
            "--seed",
            "10",
            "--amplitude",
            "0.03",
            "--set",
            &set,
            "--summary",
            path.to_str().unwrap(),
        ];
        if written_for {
            args.extend(IN_THE_STABILISED_LOOP);
            args.extend(BEFORE_TOUCHDOWN_DEFAULTS);
        }
        let out = sim_in(dir.path(), &args);
        assert!(out.status.code().is_some(), "{}", stderr(&out));
        read_json(&path)["landing_error_max"].as_f64().unwrap()
    };
    let margin = 0.15 - 0.12;
    let (with, without) = (landing("true", true), landing("false", true));
    assert!(with < margin, "with placement feedback: {with} m");
    assert!(without > margin, "without placement feedback: {without} m");
    let default = landing("true", false);
    assert!(
        default < margin,
        "with placement feedback, default: {default} m"
    );
}

/// A long walk on flat ground keeps the gait of its first steps (docs/walk-quality.md#long-walks):
/// the single-support error's p95 over the last ten steps is not above that of the first ten
/// (1 mm of slack, a tenth of the change it guards against), and the walk meets issue 19's flat
/// target (median <= 1.5 cm, p95 <= 4 cm), with and without feedback. Before a sample on a
/// phase boundary closed the phase before it (`control::gait`), the rounding of virtual time
/// changed the gait from step 12 on: 4.8 cm over the last ten of 50 steps against 3.7 cm.
#[test]
fn long_flat_walk_keeps_its_gait() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("long.json");
    for flags in [&[][..], &["--no-feedback"][..]] {
        let mut args = vec!["--steps", "60", "--summary", path.to_str().unwrap()];
        args.extend_from_slice(flags);
        let out = sim_in(dir.path(), &args);
        assert_eq!(out.status.code(), Some(0), "{flags:?}: {}", stderr(&out));
        let summary = read_json(&path);
        let get = |key: &str| summary[key].as_f64().unwrap();
        let (first, last) = (get("ss_zmp_error_p95_first"), get("ss_zmp_error_p95_last"));
        assert!(
            last <= first + 1e-3,
            "{flags:?}: p95 first {first}, last {last}"
        );
        let (median, p95) = (get("ss_zmp_error_median"), get("ss_zmp_error_p95"));
        assert!(
            median <= 0.015 && p95 <= 0.04,
            "{flags:?}: median {median}, p95 {p95}"
        );
    }
}
