//! The walk configuration on the command line: `sim config`, `--config FILE`, `--set`, the
//! configuration and its hash in the summary, and a copied binary that runs without the source
//! tree (the model and the paper's scenarios are built in).
#![forbid(unsafe_code)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

use common::sim_in as sim;
use serde_json::Value;

const DEFAULT_TOML: &str = include_str!("../configs/walk/default.toml");

/// Runs the binary `bin` (a copy of `sim`) in `dir` with `args`.
fn run(bin: &Path, dir: &Path, args: &[&str]) -> Output {
    common::output(common::command(bin, args).current_dir(dir))
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

/// Exit status 2, one `error: ...` line on stderr containing `needle`, nothing on stdout.
fn assert_bad_input(out: &Output, needle: &str) {
    let err = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "stderr: {err}");
    assert!(out.stdout.is_empty(), "stdout: {}", text(&out.stdout));
    assert_eq!(err.lines().count(), 1, "one line expected: {err}");
    assert!(err.starts_with("error: ") && err.contains(needle), "{err}");
}

/// The TOML that `sim config ARGS` prints, parsed.
fn effective(dir: &Path, args: &[&str]) -> toml::Table {
    let mut all = vec!["config"];
    all.extend_from_slice(args);
    let out = sim(dir, &all);
    assert!(out.status.success(), "{}", text(&out.stderr));
    toml::from_str(&text(&out.stdout)).expect("sim config prints TOML")
}

fn key<'a>(table: &'a toml::Table, path: &str) -> &'a toml::Value {
    let mut parts = path.split('.');
    let mut value = &table[parts.next().unwrap()];
    for p in parts {
        value = &value[p];
    }
    value
}

#[test]
fn sim_config_prints_the_shipped_defaults_and_applies_overrides_and_variants() {
    let dir = tempfile::tempdir().unwrap();
    let defaults: toml::Table = toml::from_str(DEFAULT_TOML).unwrap();
    assert_eq!(effective(dir.path(), &[]), defaults);
    let changed = effective(
        dir.path(),
        &[
            "--set",
            "feedback.y.k3=0.1",
            "--set",
            "inverse.poles=[0.9, 0.91, 0]",
        ],
    );
    assert_eq!(key(&changed, "feedback.y.k3").as_float(), Some(0.1));
    assert_eq!(key(&changed, "feedback.x.k3").as_float(), Some(0.0));
    let poles = key(&changed, "inverse.poles").as_array().unwrap();
    assert_eq!(poles[1].as_float(), Some(0.91));
    let open = effective(dir.path(), &["--no-feedback"]);
    assert_eq!(key(&open, "feedback.enabled").as_bool(), Some(false));
    assert_eq!(key(&open, "tau_adjust.enabled").as_bool(), Some(false));
    let no_tau = effective(dir.path(), &["--no-tau-adjust"]);
    assert_eq!(key(&no_tau, "feedback.enabled").as_bool(), Some(true));
    assert_eq!(key(&no_tau, "tau_adjust.enabled").as_bool(), Some(false));
}

#[test]
fn a_config_file_sets_keys_and_bad_files_name_key_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("mine.toml");
    std::fs::write(&good, "[plan]\nsteps = 4\n\n[touchdown]\nenabled = false\n").unwrap();
    let mine = effective(dir.path(), &["--config", "mine.toml"]);
    assert_eq!(key(&mine, "plan.steps").as_integer(), Some(4));
    assert_eq!(key(&mine, "touchdown.enabled").as_bool(), Some(false));
    // Other keys keep their defaults; --set wins over the file.
    assert_eq!(key(&mine, "swing.clearance").as_float(), Some(0.09));
    let set = effective(
        dir.path(),
        &["--config", "mine.toml", "--set", "plan.steps=6"],
    );
    assert_eq!(key(&set, "plan.steps").as_integer(), Some(6));

    let cases: [(&str, &str); 4] = [
        (
            "[plan]\nsteps = \"ten\"\n",
            "bad.toml: [plan].steps (line 2): invalid type: string \"ten\"",
        ),
        (
            "[plan]\nsteps = 4\nstep_lenght = 0.3\n",
            "bad.toml: [plan].step_lenght (line 3): unknown field `step_lenght`",
        ),
        (
            "[inverse]\npoles = [0.95, 0.951, 0.0, 7.0]\n",
            "bad.toml: [inverse].poles (line 2): invalid length 4, expected exactly 3 numbers",
        ),
        (
            "[fall]\nlean = 0.6\n[tau_adjust]\nwindow_backward = -0.1\n",
            "bad.toml: [tau_adjust].window_backward (line 4): must be in [0, 5], got -0.1",
        ),
    ];
    let bad = dir.path().join("bad.toml");
    for (content, needle) in cases {
        std::fs::write(&bad, content).unwrap();
        assert_bad_input(&sim(dir.path(), &["--config", "bad.toml"]), needle);
        // Bad configurations are refused before a walk too.
        assert_bad_input(
            &sim(dir.path(), &["--config", "bad.toml", "--steps", "1"]),
            needle,
        );
    }
    assert_bad_input(
        &sim(dir.path(), &["--set", "feedback.x.k9=1"]),
        "--set feedback.x.k9=1: unknown key \"k9\"",
    );
    assert_bad_input(
        &sim(dir.path(), &["--set", "plan.steps=0"]),
        "--set plan.steps=0: must be in [1, 1000], got 0",
    );
    assert_bad_input(
        &sim(dir.path(), &["--set", "plan.steps"]),
        "--set plan.steps",
    );
    assert_bad_input(
        &sim(dir.path(), &["--config", "missing.toml"]),
        "missing.toml",
    );
}

#[test]
fn the_summary_records_the_effective_configuration_and_its_hash() {
    let dir = tempfile::tempdir().unwrap();
    let walk = |args: &[&str], name: &str| -> serde_json::Map<String, Value> {
        let mut all = vec!["--steps", "1", "--summary", name];
        all.extend_from_slice(args);
        let out = sim(dir.path(), &all);
        assert!(out.status.code() == Some(0) || out.status.code() == Some(1));
        let json: Value =
            serde_json::from_str(&std::fs::read_to_string(dir.path().join(name)).unwrap()).unwrap();
        assert!(text(&out.stdout).contains(json["config_hash"].as_str().unwrap()));
        json.as_object().unwrap().clone()
    };
    let a = walk(&[], "a.json");
    let b = walk(&["--set", "swing.clearance=0.06"], "b.json");
    let c = walk(&["--no-feedback"], "c.json");
    assert_eq!(a["config"]["plan"]["steps"], 1);
    assert_eq!(b["config"]["swing"]["clearance"], 0.06);
    assert_eq!(c["config"]["feedback"]["enabled"], false);
    let hashes: Vec<&str> = [&a, &b, &c]
        .iter()
        .map(|s| s["config_hash"].as_str().unwrap())
        .collect();
    assert!(hashes.iter().all(|h| h.len() == 12));
    assert!(hashes[0] != hashes[1] && hashes[0] != hashes[2] && hashes[1] != hashes[2]);
    // The printed configuration has the hash of the summary's.
    let printed = sim(dir.path(), &["config", "--steps", "1"]);
    assert!(!printed.status.success(), "sim config has no --steps");
    let printed = sim(dir.path(), &["config", "--set", "plan.steps=1"]);
    assert!(text(&printed.stdout).contains(hashes[0]));
}

/// A copy of the binary in a directory of its own.
fn copied_binary(dir: &Path) -> PathBuf {
    let bin = dir.join("sim");
    std::fs::copy(common::SIM, &bin).unwrap();
    bin
}

#[test]
fn a_copied_binary_walks_and_draws_without_the_source_tree() {
    let install = tempfile::tempdir().unwrap();
    let elsewhere = tempfile::tempdir().unwrap();
    let bin = copied_binary(install.path());
    let out = run(
        &bin,
        elsewhere.path(),
        &["--steps", "1", "--terrain", "random"],
    );
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    assert!(text(&out.stdout).starts_with("walked"));
    // The paper's scenarios are built in too: `sim figures` draws them all.
    let out = run(
        &bin,
        elsewhere.path(),
        &["figures", "--out", "figs", "--steps", "1"],
    );
    assert!(out.status.success(), "{}", text(&out.stderr));
    for name in [
        "fig05.png",
        "fig12.png",
        "fig13.png",
        "fig15.png",
        "fig18.png",
        "zmp_tracking.png",
    ] {
        assert!(elsewhere.path().join("figs").join(name).exists(), "{name}");
    }
    // --model: another file with the same names works, a missing one is one clear line.
    let model = elsewhere.path().join("robot.xml");
    std::fs::write(&model, include_str!("../models/hrp2c/hrp2c.xml")).unwrap();
    let out = run(
        &bin,
        elsewhere.path(),
        &["--steps", "1", "--model", "robot.xml"],
    );
    assert_eq!(out.status.code(), Some(0), "{}", text(&out.stderr));
    let out = run(&bin, elsewhere.path(), &["--model", "nowhere.xml"]);
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("nowhere.xml"), "{err}");
}

/// The eight additions beyond eq. (29), each as the paper's configurations switch it off (the
/// touchdown handling in two keys: its switch and its waist-height filter, which acts without it).
fn additions_off() -> [(&'static str, &'static str, toml::Value); 9] {
    [
        ("touchdown", "enabled", toml::Value::Boolean(false)),
        ("touchdown", "height_follow", toml::Value::Float(0.0)),
        ("load_transfer", "enabled", toml::Value::Boolean(false)),
        ("placement", "enabled", toml::Value::Boolean(false)),
        ("compliance", "enabled", toml::Value::Boolean(false)),
        ("tau_adjust", "window_backward", toml::Value::Float(0.0)),
        ("zmp_filter", "enabled", toml::Value::Boolean(false)),
        (
            "multibody_correction",
            "enabled",
            toml::Value::Boolean(false),
        ),
        ("servo", "interpolation", toml::Value::Boolean(false)),
    ]
}

fn config_file(stem: &str) -> String {
    format!(
        "{}/../../configs/walk/{stem}.toml",
        env!("CARGO_MANIFEST_DIR")
    )
}

/// Checks that `table` has `value` at each of `keys` and puts `base`'s value there instead.
fn restore(table: &mut toml::Table, base: &toml::Table, keys: &[(&str, &str, toml::Value)]) {
    for (section, name, value) in keys {
        let entry = table[*section]
            .as_table_mut()
            .unwrap()
            .get_mut(*name)
            .unwrap();
        assert_eq!(entry, value, "{section}.{name}");
        *entry = base[*section][*name].clone();
    }
}

/// `configs/walk/paper.toml`, the ablation's reference, differs from the stabilised loop
/// (`configs/walk/stabilised.toml`) in exactly the eight additions beyond eq. (29), each switched
/// off, and in nothing else.
#[test]
fn the_paper_configuration_switches_off_the_eight_additions_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let mut table = effective(dir.path(), &["--config", &config_file("paper")]);
    let stabilised = effective(dir.path(), &["--config", &config_file("stabilised")]);
    restore(&mut table, &stabilised, &additions_off());
    assert_eq!(table, stabilised);
}

/// Puts `base`'s value at each key of `sections` (`section` or `section.sub`, and its keys).
fn take_from(table: &mut toml::Table, base: &toml::Table, sections: &[(&str, &[&str])]) {
    for (section, keys) in sections {
        let (top, sub) = section.split_once('.').unwrap_or((section, ""));
        for k in *keys {
            let value = if sub.is_empty() {
                base[top][*k].clone()
            } else {
                base[top][sub][*k].clone()
            };
            let t = table[top].as_table_mut().unwrap();
            let t = if sub.is_empty() {
                t
            } else {
                t[sub].as_table_mut().unwrap()
            };
            t.insert((*k).to_owned(), value);
        }
    }
}

/// `configs/walk/stabilised.toml` (the default until the paper's Section V.A loop replaced it)
/// differs from the defaults only in the inverse system, the gains of eq. (29), the reset
/// policy, Section II.A and the ankle compliance of its day; `plain-inverse.toml` only in the
/// reset period, Section II.A and that compliance;
/// `paper-plain-inverse.toml` is `plain-inverse.toml` with the eight additions off, and nothing
/// else changed.
#[test]
fn the_loops_differ_from_the_defaults_where_they_say() {
    let dir = tempfile::tempdir().unwrap();
    let defaults: toml::Table = toml::from_str(DEFAULT_TOML).unwrap();
    assert_eq!(defaults["inverse"]["mode"].as_str(), Some("plain"));
    let mut stabilised = effective(dir.path(), &["--config", &config_file("stabilised")]);
    assert_eq!(stabilised["inverse"]["mode"].as_str(), Some("stabilised"));
    let policy = [
        "trigger",
        "threshold",
        "period",
        "no_root",
        "deadline",
        "tolerance",
        "other_axis",
        "window_forward",
        "window_backward",
    ];
    take_from(
        &mut stabilised,
        &defaults,
        &[
            ("feedback.x", &["k1", "k2", "k3"][..]),
            ("feedback.y", &["k1", "k2", "k3"]),
            ("inverse", &["mode"]),
            ("tau_adjust", &policy),
            ("force_compensation", &["enabled", "path"]),
            ("compliance", &["ankle_damping", "air_return"]),
        ],
    );
    assert_eq!(stabilised, defaults);

    let plain = effective(dir.path(), &["--config", &config_file("plain-inverse")]);
    let mut paper = effective(
        dir.path(),
        &["--config", &config_file("paper-plain-inverse")],
    );
    restore(&mut paper, &plain, &additions_off());
    assert_eq!(paper, plain);
    let mut changed = plain.clone();
    restore(
        &mut changed,
        &defaults,
        &[
            ("tau_adjust", "period", toml::Value::Float(0.4)),
            ("force_compensation", "enabled", toml::Value::Boolean(false)),
            (
                "force_compensation",
                "path",
                toml::Value::String("auxiliary".into()),
            ),
            ("compliance", "ankle_damping", toml::Value::Float(1000.0)),
            ("compliance", "air_return", toml::Value::Float(0.5)),
        ],
    );
    assert_eq!(changed, defaults);
}

/// `--set` takes one key and one value: a value with a line break (TOML would read what follows
/// as more tables and keys) is refused on one line, by every command that takes `--set`.
#[test]
fn a_set_with_a_line_break_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let set = "plan.steps=3\n[fall]\nlean=9";
    for args in [
        vec!["config", "--set", set],
        vec!["--set", set],
        vec![
            "sweep",
            "--amplitudes",
            "0.03",
            "--seeds",
            "0..1",
            "--out",
            "out",
            "--set",
            set,
        ],
    ] {
        let out = sim(dir.path(), &args);
        assert_bad_input(
            &out,
            r"--set plan.steps=3\n[fall]\nlean=9: contains a line break",
        );
    }
    assert!(!dir.path().join("out").join("runs.csv").exists());
}

/// The Fig. 18 variant sets `[tau_adjust].time_shift`; keys that the reset policy or the
/// inverse system does not use are named in a warning, and the run goes on.
#[test]
fn the_fig18_variant_and_unused_policy_keys() {
    let dir = tempfile::tempdir().unwrap();
    let table = effective(dir.path(), &["--no-time-shift"]);
    assert_eq!(key(&table, "tau_adjust.time_shift").as_bool(), Some(false));
    assert_eq!(key(&table, "tau_adjust.enabled").as_bool(), Some(true));
    let out = sim(
        dir.path(),
        &[
            "config",
            "--no-time-shift",
            "--set",
            "tau_adjust.time_shift=true",
            "--set",
            "inverse.mode=plain",
            "--set",
            "inverse.poles=[0.9,0.9,0]",
            "--set",
            "tau_adjust.threshold=3",
            "--set",
            "tau_adjust.tolerance=1",
        ],
    );
    assert!(out.status.success());
    let err = text(&out.stderr);
    for says in [
        "tau_adjust.time_shift=true has no effect: the variant (--no-time-shift) sets [tau_adjust].time_shift",
        "inverse.poles=[0.9,0.9,0] has no effect: [inverse].mode is plain",
        "tau_adjust.threshold=3 has no effect: [tau_adjust].trigger is periodic",
        "tau_adjust.tolerance=1 has no effect: virtual time is not shifted",
    ] {
        assert!(err.contains(says), "{says}: {err}");
    }
    let table: toml::Table = toml::from_str(&text(&out.stdout)).unwrap();
    assert_eq!(key(&table, "inverse.mode").as_str(), Some("plain"));
    // Conflicting variant flags are bad input.
    let out = sim(
        dir.path(),
        &["config", "--no-time-shift", "--no-tau-adjust"],
    );
    assert_eq!(out.status.code(), Some(2));
}

/// The variant without resets runs the stabilised inverse (a plain one diverges without
/// resets, the paper's Fig. 7) with the same gains; `--set inverse.mode` then has no effect and
/// says so.
#[test]
fn the_variant_without_resets_runs_the_stabilised_inverse() {
    let dir = tempfile::tempdir().unwrap();
    let table = effective(dir.path(), &["--no-tau-adjust"]);
    assert_eq!(key(&table, "tau_adjust.enabled").as_bool(), Some(false));
    assert_eq!(key(&table, "inverse.mode").as_str(), Some("stabilised"));
    let defaults: toml::Table = toml::from_str(DEFAULT_TOML).unwrap();
    assert_eq!(table["feedback"], defaults["feedback"]);
    let out = sim(
        dir.path(),
        &["config", "--no-tau-adjust", "--set", "inverse.mode=plain"],
    );
    assert!(out.status.success());
    let err = text(&out.stderr);
    assert!(
        err.contains(
            "--set inverse.mode=plain has no effect: the variant (--no-tau-adjust) sets [inverse].mode"
        ),
        "{err}"
    );
}
