//! `sim pattern` as a command: the files it writes for a good scenario, and exit status 2 with a
//! message naming the file and the key (and nothing written) for bad ones.
#![forbid(unsafe_code)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

const CSV_HEADER: &str = "t,tau,pref,paux,p,com,uref,uaux";

const REFERENCE: &str = "\
[reference]
start = 0.8
single_support = 0.7
double_support = 0.1
step_length = 0.3
steps = 2
duration = 5.0
";

fn paper(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../scenarios/paper")
        .join(name)
}

fn sim_pattern(scenario: &Path, out: &Path) -> Output {
    common::sim(&[])
        .arg("pattern")
        .arg(scenario)
        .arg("--out")
        .arg(out)
        .output()
        .expect("run sim")
}

#[test]
fn good_scenario_writes_series_summary_and_plot() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("fig12");
    let result = sim_pattern(&paper("fig12.toml"), &out);
    assert!(
        result.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&result.stderr)
    );

    let csv = std::fs::read_to_string(out.join("series.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some(CSV_HEADER));
    let rows: Vec<Vec<f64>> = lines
        .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
        .collect();
    assert_eq!(rows.len(), 1001, "5 s at 5 ms, both ends included");
    assert!(rows.iter().all(|r| r.len() == 8));
    assert_eq!(rows[0][0], 0.0);
    assert_eq!(rows[1000][0], 5.0);

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    for key in [
        "planned_finish_time",
        "finish_time",
        "time_shift",
        "max_abs_com",
        "max_zmp_error_after",
        "resets",
        "tau_adjust_failures",
    ] {
        assert!(
            summary.get(key).is_some(),
            "summary.json lacks {key}: {summary}"
        );
    }
    assert_eq!(summary["resets"], 1);
    let shift = summary["time_shift"].as_f64().unwrap();
    let finish = summary["finish_time"].as_f64().unwrap();
    let planned = summary["planned_finish_time"].as_f64().unwrap();
    assert!((planned - finish - shift).abs() < 1e-12);

    let png = std::fs::read(out.join("plot.png")).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");

    // Same input, same output, bit for bit.
    let again = dir.path().join("again");
    assert!(sim_pattern(&paper("fig12.toml"), &again).status.success());
    for file in ["series.csv", "summary.json", "plot.png"] {
        assert_eq!(
            std::fs::read(out.join(file)).unwrap(),
            std::fs::read(again.join(file)).unwrap(),
            "{file} differs between two runs"
        );
    }
}

/// Runs a bad scenario and checks: exit status 2, stderr naming the file and `needle`, and no
/// output directory.
fn assert_rejected(text: &str, needle: &str) {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("bad.toml");
    std::fs::write(&scenario, text).unwrap();
    let out = dir.path().join("out");
    let result = sim_pattern(&scenario, &out);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(2), "stderr: {stderr}");
    assert!(
        stderr.contains(&scenario.display().to_string()),
        "stderr does not name the file: {stderr}"
    );
    assert!(stderr.contains(needle), "stderr lacks {needle:?}: {stderr}");
    assert!(!out.exists(), "the output directory was created");
}

#[test]
fn unknown_key_is_rejected() {
    assert_rejected(
        &format!("{REFERENCE}speed = 2.0\n"),
        "[reference].speed (line 8): unknown field `speed`",
    );
    assert_rejected(
        &format!("[physics]\ng = 9.8\n{REFERENCE}"),
        "[physics] (line 1): unknown field `physics`",
    );
}

#[test]
fn wrong_type_is_rejected() {
    assert_rejected(
        &REFERENCE.replace("steps = 2", "steps = \"two\""),
        "[reference].steps (line 6): invalid type",
    );
    assert_rejected(
        &format!("{REFERENCE}[aux]\nkind = 3\n"),
        "[aux].kind (line 9)",
    );
}

#[test]
fn out_of_range_values_are_rejected() {
    assert_rejected(
        &format!("[preview]\ndt = -1\n{REFERENCE}"),
        "[preview].dt: must be in [0.0001, 0.1], got -1",
    );
    assert_rejected(
        &REFERENCE.replace("steps = 2", "steps = 0"),
        "[reference].steps: must be in [1, 1000], got 0",
    );
    assert_rejected(
        &format!("{REFERENCE}[inverse]\nmode = \"stabilized\"\npoles = [0.95, 1.2, 0.0]\n"),
        "[inverse].poles[1]: must be inside the unit circle",
    );
    assert_rejected(
        &format!("{REFERENCE}[inverse]\nmode = \"tau\"\nreset_at = 7.0\n"),
        "[inverse].reset_at: must be > 0 and < [reference].duration",
    );
}

#[test]
fn keys_that_do_not_apply_are_rejected() {
    assert_rejected(
        &format!(
            "{REFERENCE}[aux]\nkind = \"step\"\nstart = 1.0\nend = 1.3\nmagnitude = -0.05\nfrequency = 50.0\n"
        ),
        "[aux].frequency: does not apply with kind = \"step\"",
    );
    assert_rejected(
        &format!("{REFERENCE}[inverse]\nmode = \"stabilized\"\n"),
        "[inverse].poles: missing; required with mode = \"stabilized\"",
    );
}

#[test]
fn missing_file_is_rejected_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("does-not-exist.toml");
    let out = dir.path().join("out");
    let result = sim_pattern(&scenario, &out);
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert_eq!(result.status.code(), Some(2), "stderr: {stderr}");
    assert!(stderr.contains(&scenario.display().to_string()), "{stderr}");
    assert!(!out.exists());
}

#[test]
fn existing_output_directory_is_left_untouched_on_error() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("bad.toml");
    std::fs::write(&scenario, REFERENCE.replace("steps = 2", "steps = -2")).unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let result = sim_pattern(&scenario, &out);
    assert_eq!(result.status.code(), Some(2));
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 0);
}
