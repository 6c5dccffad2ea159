//! `sim push` as a command: a small push-recovery study (one variant, two directions, one
//! phase, a coarse bracket) writes its files, gives the same bytes with 1 and 2 threads and as
//! two shards merged, agrees with single `sim --push` walks at its result, and refuses bad
//! flags with exit status 2 and one line.
#![forbid(unsafe_code)]

use std::path::Path;
use std::process::{Command, Output};

fn sim(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(args)
        .output()
        .expect("run sim")
}

fn assert_success(output: &Output) {
    assert!(
        output.status.success(),
        "status {:?}, stderr: {}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
}

/// The small study: tau, II.A off, forward and inward at half of step 3's single support of a
/// 6-step walk, dv in [0.1, 1.7] m/s to 0.2 m/s, one check.
const STUDY: [&str; 17] = [
    "push",
    "--variants",
    "tau",
    "--compensation",
    "off",
    "--directions",
    "forward,inward",
    "--phases",
    "ss50",
    "--steps",
    "6",
    "--step",
    "3",
    "--bracket",
    "0.1..1.7",
    "--resolution",
    "0.2",
];

fn study(out: &Path, extra: &[&str]) -> Output {
    let mut args: Vec<&str> = STUDY.to_vec();
    args.extend(extra);
    args.extend(["--out", out.to_str().unwrap()]);
    sim(&args)
}

fn read(dir: &Path, name: &str) -> Vec<u8> {
    std::fs::read(dir.join(name)).unwrap_or_else(|e| panic!("{}: {e}", dir.join(name).display()))
}

#[test]
fn a_small_push_study_is_deterministic_sharded_and_agrees_with_single_walks() {
    let tmp = tempfile::tempdir().unwrap();
    let one = tmp.path().join("one");
    let two = tmp.path().join("two");
    let output = study(&one, &["--jobs", "1"]);
    assert_success(&output);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains("walks/s per thread"), "{stdout}");
    assert_success(&study(&two, &["--jobs", "2"]));
    for name in ["push.json", "push.csv", "push-tau.png"] {
        assert_eq!(read(&one, name), read(&two, name), "{name}, --jobs 1 and 2");
    }

    // Two shards merged are the single run, byte for byte; a shard draws no map.
    let shards: Vec<_> = (0..2).map(|k| tmp.path().join(format!("s{k}"))).collect();
    for (k, dir) in shards.iter().enumerate() {
        assert_success(&study(dir, &["--jobs", "1", "--shard", &format!("{k}/2")]));
        assert!(!dir.join("push-tau.png").exists());
    }
    let merged = tmp.path().join("merged");
    let output = sim(&[
        "push",
        "merge",
        shards[0].to_str().unwrap(),
        shards[1].to_str().unwrap(),
        "--out",
        merged.to_str().unwrap(),
    ]);
    assert_success(&output);
    for name in ["push.json", "push.csv", "push-tau.png"] {
        assert_eq!(
            read(&one, name),
            read(&merged, name),
            "{name}, merged shards"
        );
    }
    // One shard alone is refused: cells are missing.
    let output = sim(&[
        "push",
        "merge",
        shards[0].to_str().unwrap(),
        "--out",
        tmp.path().join("half").to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("missing"));

    // The table: one row per cell; each result agrees with `sim --push` at it.
    let csv = String::from_utf8(read(&one, "push.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(
        lines.next(),
        Some(
            "variant,compensation,direction,phase,dv_survived,dv_failed,walks,fail_outcome,\
             fail_reason,fail_time,check_failed"
        )
    );
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    assert_eq!(rows.len(), 2, "{csv}");
    for (row, direction) in rows.iter().zip(["forward", "inward"]) {
        assert_eq!(&row[..4], ["tau", "off", direction, "ss50"]);
        let survived: f64 = row[4].parse().unwrap();
        let failed: f64 = row[5].parse().unwrap();
        assert!(
            (failed - survived - 0.2).abs() < 1e-9,
            "one resolution apart: {row:?}"
        );
        assert_eq!(row[7], "fell", "{row:?}");
        for (dv, walks) in [(survived, true), (failed, false)] {
            let push = format!("{direction}:{dv}@step3:0.5");
            // The cell's walk: II.A off (`--compensation off`; on by default).
            let output = sim(&[
                "--steps",
                "6",
                "--push",
                &push,
                "--set",
                "force_compensation.enabled=false",
            ]);
            assert_eq!(output.status.success(), walks, "sim --push {push}");
        }
    }
    // Regression: the results of this build (the targets are 0.30 m/s forward and
    // 0.15 m/s inward; forward was 0.7 / 0.9 before the swing clearance,
    // docs/walk-quality.md#the-swing-clearance).
    assert_eq!(&rows[0][4..6], ["0.5", "0.7"], "{csv}");
    assert_eq!(&rows[1][4..6], ["0.3", "0.5"], "{csv}");
}

#[test]
fn bad_flags_are_refused_with_exit_status_2_and_one_line() {
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("out");
    for (flag, value, names) in [
        ("--variants", "fast", "--variants"),
        ("--compensation", "sometimes", "--compensation"),
        ("--directions", "up", "--directions"),
        ("--phases", "ss120", "--phases"),
        ("--phases", "mid", "--phases"),
        ("--step", "7", "--step"),
        ("--step", "0", "--step"),
        ("--bracket", "0..1", "--bracket"),
        ("--bracket", "1..0.5", "--bracket"),
        ("--bracket", "0.1..9", "--bracket"),
        ("--bracket", "0.1", "--bracket"),
        ("--resolution", "0.3", "--resolution"),
        ("--resolution", "0.0001", "--resolution"),
        ("--checks", "11", "--checks"),
        ("--jobs", "0", "--jobs"),
        ("--shard", "2/2", "--shard"),
        ("--set", "push.duration=5", "push.duration"),
    ] {
        let output = study(&out, &[flag, value]);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{flag} {value}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{flag} {value}: {stderr}");
        assert!(stderr.contains(names), "{flag} {value}: {stderr}");
        assert!(!out.join("push.json").exists(), "{flag} {value}");
    }
}
