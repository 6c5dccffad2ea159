//! `sim sweep` and `sim figures` as commands: the files they write, determinism of the sweep
//! across thread counts, and exit status 2 with one line for bad input.

use std::path::Path;
use std::process::{Command, Output};

const RUNS_HEADER: &str = "amplitude,seed,variant,outcome,fall_time,steps_completed,time_shift,\
                           resets,ss_zmp_error_median,error";
const SUCCESS_HEADER: &str = "amplitude,variant,runs,walked,rate,ci_low,ci_high";

fn sim(args: &[&str], out: Option<&Path>) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_sim"));
    cmd.args(args);
    if let Some(out) = out {
        cmd.arg("--out").arg(out);
    }
    cmd.output().expect("run sim")
}

fn tiny_sweep(jobs: &str, out: &Path) -> Output {
    sim(
        &[
            "sweep",
            "--amplitudes",
            "0,0.03",
            "--seeds",
            "0..2",
            "--variants",
            "tau,open-loop",
            "--steps",
            "2",
            "--jobs",
            jobs,
        ],
        Some(out),
    )
}

fn assert_success(output: &Output) {
    assert!(
        output.status.success(),
        "status {:?}, stderr: {}",
        output.status,
        String::from_utf8_lossy(&output.stderr)
    );
}

#[test]
fn a_tiny_sweep_writes_three_files_and_does_not_depend_on_jobs() {
    let dir = tempfile::tempdir().unwrap();
    let (one, two) = (dir.path().join("jobs1"), dir.path().join("jobs2"));
    assert_success(&tiny_sweep("2", &two));
    assert_success(&tiny_sweep("1", &one));

    let runs = std::fs::read_to_string(two.join("runs.csv")).unwrap();
    let lines: Vec<&str> = runs.lines().collect();
    assert_eq!(lines[0], RUNS_HEADER);
    assert_eq!(
        lines.len(),
        1 + 8,
        "2 amplitudes x 2 seeds x 2 variants:\n{runs}"
    );
    // Ordered by amplitude, seed, variant.
    let keys: Vec<(String, String, String)> = lines[1..]
        .iter()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 10, "{l}");
            assert!(["walked", "fell"].contains(&f[3]), "{l}");
            // A fall time exactly when the robot fell.
            assert_eq!(f[3] == "fell", !f[4].is_empty(), "{l}");
            (f[0].to_owned(), f[1].to_owned(), f[2].to_owned())
        })
        .collect();
    let mut expected = Vec::new();
    for a in ["0", "0.03"] {
        for s in ["0", "1"] {
            for v in ["tau", "open-loop"] {
                expected.push((a.to_owned(), s.to_owned(), v.to_owned()));
            }
        }
    }
    assert_eq!(keys, expected);
    assert_eq!(
        runs,
        std::fs::read_to_string(one.join("runs.csv")).unwrap(),
        "runs.csv differs between --jobs 1 and --jobs 2"
    );

    let success = std::fs::read_to_string(two.join("success.csv")).unwrap();
    let lines: Vec<&str> = success.lines().collect();
    assert_eq!(lines[0], SUCCESS_HEADER);
    assert_eq!(lines.len(), 1 + 4, "{success}");
    for line in &lines[1..] {
        let f: Vec<&str> = line.split(',').collect();
        let (runs, walked): (usize, usize) = (f[2].parse().unwrap(), f[3].parse().unwrap());
        let (rate, lo, hi): (f64, f64, f64) = (
            f[4].parse().unwrap(),
            f[5].parse().unwrap(),
            f[6].parse().unwrap(),
        );
        assert_eq!(runs, 2, "{line}");
        assert_eq!(rate, walked as f64 / 2.0, "{line}");
        assert!(0.0 <= lo && lo <= rate && rate <= hi && hi <= 1.0, "{line}");
    }
    let png = std::fs::read(two.join("success.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn bad_sweep_input_exits_2_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never");
    for (flag, value) in [
        ("--seeds", "5..2"),
        ("--seeds", "0-10"),
        ("--amplitudes", "-0.01"),
        ("--amplitudes", "nan"),
        ("--seeds", "-1..3"),
        ("--variants", "tau,fast"),
    ] {
        let mut args = vec![
            "sweep",
            "--amplitudes",
            "0.03",
            "--seeds",
            "0..2",
            "--variants",
            "tau",
        ];
        let i = args.iter().position(|a| *a == flag).unwrap();
        args[i + 1] = value;
        let output = sim(&args, Some(&out));
        assert_eq!(output.status.code(), Some(2), "{flag} {value}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(stderr.lines().count(), 1, "{flag} {value}: {stderr}");
        assert!(stderr.contains(flag), "{flag} {value}: {stderr}");
        assert!(!out.exists(), "{flag} {value}: wrote output");
    }
}

#[test]
fn figures_writes_the_eleven_pngs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("figures");
    let output = sim(&["figures", "--steps", "2"], Some(&out));
    assert_success(&output);
    for name in [
        "fig05", "fig07", "fig09a", "fig09b", "fig10", "fig12", "fig13", "fig15", "fig16", "fig17",
        "fig18",
    ] {
        let png = std::fs::read(out.join(format!("{name}.png")))
            .unwrap_or_else(|e| panic!("{name}.png: {e}"));
        assert_eq!(&png[1..4], b"PNG", "{name}");
    }
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 11);
}
