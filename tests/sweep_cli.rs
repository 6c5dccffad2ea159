//! `sim sweep` and `sim figures` as commands: the files they write, determinism of the sweep
//! across thread counts, shards and their merge (byte for byte the single-machine files),
//! `--resume`, an interrupted sweep, errored runs, and exit status 2 with one line for bad
//! input.
#![forbid(unsafe_code)]

mod common;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

const RUNS_HEADER: &str = "run_id,amplitude,seed,variant,outcome,fall_time,steps_completed,\
                           time_shift,resets,ss_zmp_error_median,ss_zmp_error_p95,\
                           sole_edge_fraction,com_drift_last,landing_error_max,error";
const SUCCESS_HEADER: &str =
    "amplitude,variant,runs,walked,rate,ci_low,ci_high,ss_zmp_error_median";

/// The fields of every run line of `dir/runs.csv`.
fn runs_csv_rows(dir: &Path) -> Vec<Vec<String>> {
    std::fs::read_to_string(dir.join("runs.csv"))
        .unwrap()
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect()
}

fn sim(args: &[&str], out: Option<&Path>) -> Output {
    let mut cmd = common::sim(&[]);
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
    // Ordered by amplitude, seed, variant; every run id distinct.
    let keys: Vec<(String, String, String)> = lines[1..]
        .iter()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 15, "{l}");
            assert_eq!(f[0].len(), 16, "{l}");
            assert!(["walked", "fell"].contains(&f[4]), "{l}");
            // A fall time exactly when the robot fell.
            assert_eq!(f[4] == "fell", !f[5].is_empty(), "{l}");
            // Tracking: median <= p95, the edge share a fraction.
            if !f[9].is_empty() {
                let [median, p95, edge]: [f64; 3] = [9, 10, 11].map(|i| f[i].parse().unwrap());
                assert!(0.0 <= median && median <= p95, "{l}");
                assert!((0.0..=1.0).contains(&edge), "{l}");
            }
            // A walk that walked landed every foot within a sole half-length of its foothold.
            if f[4] == "walked" {
                let landing: f64 = f[13].parse().unwrap();
                assert!((0.0..0.12).contains(&landing), "{l}");
            }
            (f[1].to_owned(), f[2].to_owned(), f[3].to_owned())
        })
        .collect();
    assert_eq!(ids(&two).len(), 8);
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
        // The group's tracking median is the median (nearest rank, the lower of two) of the
        // medians of its walks that walked, recomputed here from runs.csv.
        let mut medians: Vec<f64> = runs_csv_rows(&two)
            .into_iter()
            .filter(|r| r[1] == f[0] && r[3] == f[1] && r[4] == "walked" && !r[9].is_empty())
            .map(|r| r[9].parse().unwrap())
            .collect();
        medians.sort_by(f64::total_cmp);
        let expected = medians.get(medians.len().saturating_sub(1) / 2);
        assert_eq!(f[7].parse::<f64>().ok().as_ref(), expected, "{line}");
    }
    let png = std::fs::read(two.join("success.png")).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}

#[test]
fn bad_sweep_input_exits_2_with_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("never");
    for (flag, value, named) in [
        ("--seeds", "5..2", "--seeds"),
        ("--seeds", "0-10", "--seeds"),
        ("--amplitudes", "-0.01", "--amplitudes"),
        ("--amplitudes", "nan", "--amplitudes"),
        ("--seeds", "-1..3", "--seeds"),
        ("--variants", "tau,fast", "--variants"),
        // More than 1,000,000 runs: refused before anything is built.
        ("--seeds", "0..1000001", "--seeds/--amplitudes/--set"),
        ("--jobs", "0", "--jobs"),
        ("--jobs", "257", "--jobs"),
        ("--shard", "3/3", "--shard"),
        ("--shard", "1", "--shard"),
        ("--shard", "auto", "SLURM_ARRAY_TASK_ID"),
        (
            "--set",
            "feedback.x.k3=0.1,0.10",
            "--set feedback.x.k3=0.10",
        ),
    ] {
        let mut args = vec![
            "sweep",
            "--amplitudes",
            "0.03",
            "--seeds",
            "0..2",
            "--variants",
            "tau",
            "--jobs",
            "1",
            "--shard",
            "0/1",
            "--set",
            "feedback.x.k3=0.1",
        ];
        let i = args.iter().position(|a| *a == flag).unwrap();
        args[i + 1] = value;
        let output = common::sim(&[])
            .args(&args)
            .arg("--out")
            .arg(&out)
            .env_remove("SLURM_ARRAY_TASK_ID")
            .env_remove("SLURM_ARRAY_TASK_COUNT")
            .env_remove("JOB_COMPLETION_INDEX")
            .output()
            .unwrap();
        assert_eq!(output.status.code(), Some(2), "{flag} {value}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(stderr.lines().count(), 1, "{flag} {value}: {stderr}");
        assert!(stderr.contains(named), "{flag} {value}: {stderr}");
        assert!(!out.exists(), "{flag} {value}: wrote output");
    }
    // An output directory that cannot be made fails before any walk.
    let file = dir.path().join("a-file");
    std::fs::write(&file, "x").unwrap();
    let start = Instant::now();
    let output = tiny_sweep("1", &file.join("out"));
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains("a-file/out"), "{stderr}");
    assert!(start.elapsed() < Duration::from_secs(5), "it walked first");
}

#[test]
fn figures_writes_the_fifteen_pngs() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("figures");
    let output = sim(&["figures", "--steps", "2"], Some(&out));
    assert_success(&output);
    for name in [
        "fig05",
        "fig07",
        "fig09a",
        "fig09b",
        "fig10",
        "fig12",
        "fig13",
        "fig15",
        "fig16",
        "fig17",
        "fig18",
        "zmp_tracking",
        "step_durations",
        "fig16_force",
        "step_durations_force",
    ] {
        let png = std::fs::read(out.join(format!("{name}.png")))
            .unwrap_or_else(|e| panic!("{name}.png: {e}"));
        assert_eq!(&png[1..4], b"PNG", "{name}");
    }
    assert_eq!(std::fs::read_dir(&out).unwrap().count(), 15);
}

/// The sweep of the shard, merge, resume and interruption tests: 2 amplitudes x 3 seeds x
/// 2 variants of 2 steps.
const DEFINITION: [&str; 9] = [
    "sweep",
    "--amplitudes",
    "0,0.03",
    "--seeds",
    "0..3",
    "--variants",
    "tau,open-loop",
    "--steps",
    "2",
];

/// The files a merge must reproduce byte for byte.
const SAME_FILES: [&str; 4] = ["runs.csv", "success.csv", "success.png", "sweep.json"];

fn sweep_into(extra: &[&str], out: &Path) -> Output {
    let mut args = DEFINITION.to_vec();
    args.extend_from_slice(extra);
    sim(&args, Some(out))
}

fn read(path: impl AsRef<Path>) -> Vec<u8> {
    let path = path.as_ref();
    std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

fn text(path: impl AsRef<Path>) -> String {
    String::from_utf8(read(path)).unwrap()
}

/// The run ids of DIR/runs.csv (comment lines and header skipped).
fn ids(dir: &Path) -> Vec<String> {
    text(dir.join("runs.csv"))
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| l.split(',').next().unwrap().to_owned())
        .collect()
}

/// A fresh directory under the test target directory.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("sweep_cli")
        .join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// The single-machine sweep of [`DEFINITION`] and its three shards, computed once.
struct Reference {
    single: PathBuf,
    shards: [PathBuf; 3],
}

fn reference() -> &'static Reference {
    static REFERENCE: OnceLock<Reference> = OnceLock::new();
    REFERENCE.get_or_init(|| {
        let root = scratch("reference");
        let single = root.join("single");
        assert_success(&sweep_into(&["--jobs", "2"], &single));
        let shards = [0, 1, 2].map(|k| {
            let dir = root.join(format!("shard-{k}"));
            assert_success(&sweep_into(
                &["--jobs", "2", "--shard", &format!("{k}/3")],
                &dir,
            ));
            dir
        });
        Reference { single, shards }
    })
}

fn merge(dirs: &[&Path], extra: &[&str], out: &Path) -> Output {
    let mut cmd = common::sim(&[]);
    cmd.args(["sweep", "merge"])
        .args(dirs)
        .args(extra)
        .arg("--out")
        .arg(out);
    cmd.output().unwrap()
}

#[test]
fn shards_cover_every_run_once_and_merge_to_the_single_machine_files() {
    let r = reference();
    let all = ids(&r.single);
    assert_eq!(all.len(), 12);
    let mut seen = BTreeSet::new();
    for (k, shard) in r.shards.iter().enumerate() {
        let mine = ids(shard);
        // Interleaved: shard k holds runs k, k + 3, ... of the list, in order.
        let expected: Vec<String> = all.iter().skip(k).step_by(3).cloned().collect();
        assert_eq!(mine, expected, "shard {k}");
        for id in mine {
            assert!(seen.insert(id), "shard {k}: a run in two shards");
        }
        // A shard writes no success rates of its own.
        assert!(!shard.join("success.csv").exists());
        assert!(!shard.join("runs.partial.csv").exists());
    }
    assert_eq!(seen.len(), 12);

    let out = scratch("merged").join("merged");
    // The shards in any order.
    let output = merge(&[&r.shards[2], &r.shards[0], &r.shards[1]], &[], &out);
    assert_success(&output);
    for f in SAME_FILES {
        assert!(
            read(r.single.join(f)) == read(out.join(f)),
            "merged {f} differs from the single-machine sweep"
        );
    }
    // nodes.csv: the same runs in the same order, with where each ran.
    let nodes = text(out.join("nodes.csv"));
    let mut lines = nodes.lines();
    assert_eq!(
        lines.next(),
        Some("run_id,host,cpu_model,mujoco_version,wall_time_s")
    );
    let node_ids: Vec<&str> = lines.map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(node_ids, all);
}

#[test]
fn merge_refuses_missing_duplicate_and_foreign_shards() {
    let r = reference();
    let root = scratch("refused");
    let out = root.join("out");
    let refused = |dirs: &[&Path], extra: &[&str], needle: &str| {
        let output = merge(dirs, extra, &out);
        assert_eq!(output.status.code(), Some(2), "{needle}");
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(stderr.lines().count(), 1, "{stderr}");
        assert!(stderr.contains(needle), "{needle}: {stderr}");
        assert!(!out.exists(), "{needle}: wrote output");
    };
    refused(
        &[&r.shards[0], &r.shards[1]],
        &[],
        "4 of 12 runs are missing",
    );
    // A copy of shard 0 under another name: its runs twice.
    let copy = root.join("copy-of-0");
    std::fs::create_dir(&copy).unwrap();
    for f in ["runs.csv", "nodes.csv", "sweep.json"] {
        std::fs::copy(r.shards[0].join(f), copy.join(f)).unwrap();
    }
    refused(
        &[&r.shards[0], &r.shards[1], &r.shards[2], &copy],
        &["--allow-partial"],
        "is in both",
    );
    refused(&[&r.shards[0], &r.shards[0]], &[], "given twice");
    // Another sweep: the same flags but 3 steps.
    let other = root.join("other");
    let output = sim(
        &[
            "sweep",
            "--amplitudes",
            "0,0.03",
            "--seeds",
            "0..3",
            "--variants",
            "tau,open-loop",
            "--steps",
            "3",
            "--shard",
            "5/6",
            "--set",
            "feedback.x.k3=0",
        ],
        Some(&other),
    );
    assert_success(&output);
    refused(
        &[&r.shards[0], &other],
        &["--allow-partial"],
        "hold different sweeps",
    );
    // A run that was tampered with.
    let tampered = root.join("tampered");
    std::fs::create_dir(&tampered).unwrap();
    for f in ["nodes.csv", "sweep.json"] {
        std::fs::copy(r.shards[1].join(f), tampered.join(f)).unwrap();
    }
    let runs = text(r.shards[1].join("runs.csv")).replacen(",0,0,open-loop,", ",0,2,open-loop,", 1);
    std::fs::write(tampered.join("runs.csv"), runs).unwrap();
    refused(&[&r.shards[0], &tampered], &["--allow-partial"], "line 2");
    // Not a sweep directory.
    refused(&[&root], &[], "sweep.json");

    // With --allow-partial the shards that are there are merged, and the files say so.
    let output = merge(&[&r.shards[0], &r.shards[2]], &["--allow-partial"], &out);
    assert_success(&output);
    for f in ["runs.csv", "success.csv"] {
        let t = text(out.join(f));
        assert!(
            t.starts_with("# partial: 8 of 12 runs (merged with --allow-partial)\n"),
            "{f}: {t}"
        );
    }
    assert_eq!(ids(&out).len(), 8);
}

#[test]
fn resume_skips_the_finished_runs_and_completes_the_files() {
    let r = reference();
    let dir = scratch("resume").join("out");
    std::fs::create_dir(&dir).unwrap();
    for f in ["runs.csv", "nodes.csv", "sweep.json"] {
        std::fs::copy(r.single.join(f), dir.join(f)).unwrap();
    }
    // Drop runs 3 and 8 of 12, as if they had never run.
    for f in ["runs.csv", "nodes.csv"] {
        let kept: String = text(dir.join(f))
            .lines()
            .enumerate()
            .filter(|(i, _)| *i != 4 && *i != 9)
            .map(|(_, l)| format!("{l}\n"))
            .collect();
        std::fs::write(dir.join(f), kept).unwrap();
    }
    let output = sweep_into(&["--jobs", "2", "--resume"], &dir);
    assert_success(&output);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains("resuming: 10 of 12 runs already in") && stdout.contains("2 to run"),
        "{stdout}"
    );
    assert!(stdout.contains("2 ran now"), "{stdout}");
    for f in SAME_FILES {
        assert!(
            read(r.single.join(f)) == read(dir.join(f)),
            "resumed {f} differs"
        );
    }
    // Resuming a finished sweep runs nothing and changes nothing.
    let output = sweep_into(&["--jobs", "2", "--resume"], &dir);
    assert_success(&output);
    assert!(String::from_utf8_lossy(&output.stdout).contains("0 ran now"));
    for f in SAME_FILES {
        assert!(
            read(r.single.join(f)) == read(dir.join(f)),
            "re-resumed {f} differs"
        );
    }
    // Another definition into the same directory is refused, naming what differs.
    let output = sim(
        &[
            "sweep",
            "--amplitudes",
            "0,0.03",
            "--seeds",
            "0..4",
            "--variants",
            "tau,open-loop",
            "--steps",
            "2",
            "--resume",
        ],
        Some(&dir),
    );
    assert_eq!(output.status.code(), Some(2));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        stderr.starts_with("error: --resume: ") && stderr.contains("seeds"),
        "{stderr}"
    );
}

/// Starts the sweep of [`DEFINITION`] on one thread into `dir` and waits until `rows` runs are
/// in its journal.
fn sweep_with_rows(dir: &Path, rows: usize) -> std::process::Child {
    let mut args = DEFINITION.to_vec();
    args.extend_from_slice(&["--jobs", "1", "--out"]);
    let mut child = common::sim(&[])
        .args(&args)
        .arg(dir)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The journal: a header and one line per finished run.
    let journal = dir.join("runs.partial.csv");
    let deadline = Instant::now() + Duration::from_secs(120);
    while std::fs::read_to_string(&journal).map_or(0, |t| t.lines().count()) < 1 + rows {
        assert!(
            Instant::now() < deadline,
            "{rows} runs not finished within 120 s"
        );
        assert!(child.try_wait().unwrap().is_none(), "sim sweep ended early");
        std::thread::sleep(Duration::from_millis(20));
    }
    child
}

/// Starts the sweep of [`DEFINITION`] on one thread into `dir`, waits until `rows` runs are in
/// its journal, sends it `signal` (a `kill` name) and returns its output.
fn signal_after_rows(dir: &Path, rows: usize, signal: &str) -> Output {
    let child = sweep_with_rows(dir, rows);
    let killed = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    child.wait_with_output().unwrap()
}

#[test]
fn sigterm_keeps_the_finished_runs_marks_the_files_partial_and_exits_143() {
    let r = reference();
    let dir = scratch("sigterm").join("out");
    let journal = dir.join("runs.partial.csv");
    let output = signal_after_rows(&dir, 1, "TERM");
    assert_eq!(output.status.code(), Some(143));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("interrupted by SIGTERM"), "{stderr}");

    let finished = ids(&dir);
    assert!((1..12).contains(&finished.len()), "{finished:?}");
    let note = format!(
        "# partial: {} of 12 runs (interrupted by SIGTERM)\n",
        finished.len()
    );
    for f in ["runs.csv", "success.csv"] {
        let t = text(dir.join(f));
        assert!(t.starts_with(&note), "{f}: {t}");
    }
    // The finished rows are exactly the reference's rows of those runs.
    let reference_rows = text(r.single.join("runs.csv"));
    for line in text(dir.join("runs.csv")).lines().skip(2) {
        assert!(reference_rows.lines().any(|l| l == line), "{line}");
    }
    assert!(
        !journal.exists(),
        "the journal is removed once the files are written"
    );

    // --resume finishes the sweep: the files of an uninterrupted one.
    let output = sweep_into(&["--jobs", "2", "--resume"], &dir);
    assert_success(&output);
    for f in SAME_FILES {
        assert!(
            read(r.single.join(f)) == read(dir.join(f)),
            "{f} differs after resume"
        );
    }
}

#[test]
fn after_sigkill_the_journal_holds_the_finished_runs_and_resume_completes_them() {
    let r = reference();
    let dir = scratch("sigkill").join("out");
    let output = signal_after_rows(&dir, 2, "KILL");
    assert_eq!(output.status.code(), None, "killed, so no exit status");
    // No ordered files yet, but the journal: its rows are the reference's (with node columns
    // and the line's check).
    assert!(!dir.join("runs.csv").exists());
    let journal = text(dir.join("runs.partial.csv"));
    let lines: Vec<&str> = journal.lines().collect();
    assert!(lines.len() >= 3, "{journal}");
    assert_eq!(
        lines[0],
        format!("{RUNS_HEADER},host,cpu_model,mujoco_version,wall_time_s,check")
    );
    let reference_rows = text(r.single.join("runs.csv"));
    for line in &lines[1..] {
        assert!(
            reference_rows
                .lines()
                .any(|l| line.starts_with(&format!("{l},"))),
            "{line}"
        );
    }
    let output = sweep_into(&["--jobs", "2", "--resume"], &dir);
    assert_success(&output);
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(
        stdout.contains(&format!("resuming: {} of 12 runs already", lines.len() - 1)),
        "{stdout}"
    );
    for f in SAME_FILES {
        assert!(
            read(r.single.join(f)) == read(dir.join(f)),
            "{f} differs after resume"
        );
    }
    assert!(!dir.join("runs.partial.csv").exists());
}

#[test]
fn errored_runs_exit_3_and_say_how_many() {
    let root = scratch("errored");
    // A control period that is not a multiple of the physics timestep: the configuration is
    // valid, but the walk refuses it when it starts, so that run errors.
    let run = |set: &str, out: &Path| {
        sim(
            &[
                "sweep",
                "--amplitudes",
                "0.02",
                "--seeds",
                "0..1",
                "--variants",
                "tau",
                "--steps",
                "2",
                "--set",
                set,
            ],
            Some(out),
        )
    };
    let some = root.join("some");
    let output = run("preview.dt=0.005,0.0015", &some);
    assert_eq!(output.status.code(), Some(3));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("error: 1 of 2 runs errored"), "{stderr}");
    let runs = text(some.join("runs.csv"));
    assert!(runs.lines().nth(1).unwrap().contains(",walked,"), "{runs}");
    assert!(runs.lines().nth(2).unwrap().contains(",error,"), "{runs}");
    assert!(runs.contains("control period"), "{runs}");

    // Every run errored: not a success either, and no rate to report.
    let all = root.join("all");
    let output = run("preview.dt=0.0015", &all);
    assert_eq!(output.status.code(), Some(3));
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(stderr.contains("error: 1 of 1 runs errored"), "{stderr}");
    assert_eq!(
        text(all.join("success.csv")).lines().nth(1),
        Some("0.02,0.0015,tau,0,0,,,,")
    );
}

/// The output of `command`, which must end within `limit` (else it is killed and the test
/// fails: it blocked).
fn within(command: &mut Command, limit: Duration) -> Output {
    let mut child = command
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + limit;
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            let output = child.wait_with_output().unwrap();
            panic!(
                "{command:?} still running after {limit:?}; stderr: {}",
                String::from_utf8_lossy(&output.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    child.wait_with_output().unwrap()
}

/// Asserts exit status 2 and one line on stderr holding every needle.
fn assert_refused(output: &Output, needles: &[&str], case: &str) {
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{case}: {stderr}");
    assert_eq!(stderr.lines().count(), 1, "{case}: {stderr}");
    for needle in needles {
        assert!(
            stderr.contains(needle),
            "{case}: {stderr} should hold {needle:?}"
        );
    }
}

/// A copy of the files `names` of `from` in a new directory `to`.
fn copy_dir(from: &Path, to: &Path, names: &[&str]) {
    std::fs::create_dir_all(to).unwrap();
    for f in names {
        std::fs::copy(from.join(f), to.join(f)).unwrap();
    }
}

#[test]
fn resume_and_merge_refuse_a_fifo_named_like_a_sweep_file_without_blocking() {
    let r = reference();
    let root = scratch("fifo");
    for name in ["runs.partial.csv", "runs.csv", "nodes.csv", "sweep.json"] {
        let dir = root.join(name.replace('.', "-"));
        let others: Vec<&str> = ["runs.csv", "nodes.csv", "sweep.json"]
            .into_iter()
            .filter(|f| *f != name)
            .collect();
        copy_dir(&r.single, &dir, &others);
        let made = Command::new("mkfifo").arg(dir.join(name)).status().unwrap();
        assert!(made.success());
        let mut resume = common::sim(&[]);
        resume
            .args(DEFINITION)
            .args(["--jobs", "1", "--resume", "--out"])
            .arg(&dir);
        let output = within(&mut resume, Duration::from_secs(60));
        assert_refused(&output, &[name, "not a regular file"], name);
        let merged = root.join(format!("merged-{name}"));
        let mut merge = common::sim(&[]);
        merge
            .args(["sweep", "merge"])
            .arg(&dir)
            .arg("--out")
            .arg(&merged);
        let output = within(&mut merge, Duration::from_secs(60));
        assert_refused(&output, &[name, "not a regular file"], name);
        assert!(!merged.exists(), "{name}: wrote output");
    }
}

#[test]
fn merge_refuses_values_that_are_not_results_naming_file_line_and_column() {
    let r = reference();
    let root = scratch("values");
    let out = root.join("out");
    let tampered = root.join("tampered");
    copy_dir(&r.shards[1], &tampered, &["nodes.csv", "sweep.json"]);
    let runs = text(r.shards[1].join("runs.csv"));
    // Line 2 is the first run of shard 1, a walk of 2 steps that walked.
    let line = runs.lines().nth(1).unwrap();
    let fields: Vec<&str> = line.split(',').collect();
    assert_eq!(
        (fields[4], fields[5], fields[6]),
        ("walked", "", "2"),
        "{line}"
    );
    let mut cases: Vec<(Vec<(usize, &str)>, &str)> = Vec::new();
    for (column, name) in [
        (5, "fall_time"),
        (6, "steps_completed"),
        (8, "resets"),
        (9, "ss_zmp_error_median"),
        (10, "ss_zmp_error_p95"),
        (11, "sole_edge_fraction"),
        (12, "com_drift_last"),
        (13, "landing_error_max"),
    ] {
        for value in ["abc", "NaN", "inf", "-1"] {
            cases.push((vec![(column, value)], name));
        }
    }
    for value in ["abc", "NaN", "-inf"] {
        cases.push((vec![(7, value)], "time_shift"));
    }
    // Contradictions: a fall time of a walk that walked, one that fell without one, 99 of 2
    // steps, an edge share above 1, a median above the 95th percentile, a message of a run
    // that did not error.
    cases.push((vec![(5, "1.5")], "fall_time"));
    cases.push((vec![(4, "fell")], "fall_time"));
    cases.push((vec![(6, "99")], "steps_completed"));
    cases.push((vec![(11, "1.5")], "sole_edge_fraction"));
    cases.push((vec![(9, "1"), (10, "0.5")], "ss_zmp_error_median"));
    cases.push((vec![(14, "boom")], "error"));
    cases.push((vec![(4, "error")], "steps_completed"));
    for (changes, column) in cases {
        let mut changed = fields.clone();
        for (i, value) in &changes {
            changed[*i] = value;
        }
        std::fs::write(
            tampered.join("runs.csv"),
            runs.replacen(line, &changed.join(","), 1),
        )
        .unwrap();
        let output = merge(&[&r.shards[0], &tampered, &r.shards[2]], &[], &out);
        let case = format!("{changes:?}");
        assert_refused(
            &output,
            &["tampered/runs.csv: line 2, column ", column],
            &case,
        );
        assert!(!out.exists(), "{case}: wrote output");
    }
}

#[test]
fn resume_refuses_an_edited_journal_row() {
    let dir = scratch("edited").join("out");
    let output = signal_after_rows(&dir, 2, "KILL");
    assert_eq!(output.status.code(), None, "killed");
    let journal = text(dir.join("runs.partial.csv"));
    let second = journal.lines().nth(1).unwrap();
    // A consistent row, but not what the run computed: it walked.
    let edited = second.replacen(",walked,,", ",fell,1.25,", 1);
    assert_ne!(edited, second);
    std::fs::write(
        dir.join("runs.partial.csv"),
        journal.replacen(second, &edited, 1),
    )
    .unwrap();
    let output = sweep_into(&["--jobs", "1", "--resume"], &dir);
    assert_refused(&output, &["runs.partial.csv: line 2"], "edited journal");
}

#[test]
fn a_second_sweep_into_the_directory_of_a_running_one_is_refused() {
    let r = reference();
    let root = scratch("locked");
    let dir = root.join("out");
    let first = sweep_with_rows(&dir, 1);
    let output = sweep_into(&["--jobs", "1"], &dir);
    assert_refused(&output, &["--out: ", "another sim"], "second sweep");
    let output = merge(&[&dir], &["--allow-partial"], &root.join("merged"));
    assert_refused(&output, &["sweep merge: ", "another sim"], "merge of it");
    let output = merge(&[&r.shards[0], &r.shards[1], &r.shards[2]], &[], &dir);
    assert_refused(&output, &["--out: ", "another sim"], "merge into it");
    // The first sweep was not disturbed, and the directory is free once it ended.
    let output = first.wait_with_output().unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    for f in SAME_FILES {
        assert!(read(r.single.join(f)) == read(dir.join(f)), "{f} differs");
    }
    let output = sweep_into(&["--jobs", "1", "--resume"], &dir);
    assert_success(&output);
    assert!(String::from_utf8_lossy(&output.stdout).contains("0 ran now"));
}

#[test]
fn a_complete_runs_csv_is_preferred_to_a_stale_journal() {
    let r = reference();
    let root = scratch("stale");
    let dir = root.join("out");
    let output = signal_after_rows(&dir, 1, "KILL");
    assert_eq!(output.status.code(), None, "killed");
    // The complete files of the same sweep beside the journal of the killed one.
    copy_dir(&r.single, &dir, &["runs.csv", "nodes.csv"]);
    assert!(dir.join("runs.partial.csv").exists());
    let merged = root.join("merged");
    let output = merge(&[&dir], &[], &merged);
    assert_success(&output);
    for f in SAME_FILES {
        assert!(
            read(r.single.join(f)) == read(merged.join(f)),
            "merged {f} differs"
        );
    }
    let output = sweep_into(&["--jobs", "1", "--resume"], &dir);
    assert_success(&output);
    assert!(String::from_utf8_lossy(&output.stdout).contains("0 ran now"));
    for f in SAME_FILES {
        assert!(
            read(r.single.join(f)) == read(dir.join(f)),
            "resumed {f} differs"
        );
    }
}

#[test]
fn merge_refuses_shards_of_different_builds_unless_allowed() {
    let r = reference();
    let json = text(r.single.join("sweep.json"));
    let version = format!("\"version\": \"{}", env!("CARGO_PKG_VERSION"));
    assert!(json.contains(&version), "{json}");
    let root = scratch("versions");
    let other = root.join("other-build");
    copy_dir(
        &r.shards[0],
        &other,
        &["runs.csv", "nodes.csv", "sweep.json"],
    );
    let edited = text(other.join("sweep.json")).replacen(
        "\"version\": \"",
        "\"version\": \"0.0.0 other ",
        1,
    );
    std::fs::write(other.join("sweep.json"), edited).unwrap();
    let out = root.join("out");
    let dirs = [other.as_path(), &r.shards[1], &r.shards[2]];
    let output = merge(&dirs, &[], &out);
    assert_refused(
        &output,
        &["sweep merge: ", "builds", "--allow-mixed-versions"],
        "mixed",
    );
    assert!(!out.exists());
    let output = merge(&dirs, &["--allow-mixed-versions"], &out);
    assert_success(&output);
    for f in ["runs.csv", "success.csv"] {
        assert!(read(r.single.join(f)) == read(out.join(f)), "{f} differs");
    }
    assert!(text(out.join("sweep.json")).contains("0.0.0 other"));
    // Nor is a directory of another build resumed.
    let resume = root.join("resume");
    copy_dir(&r.single, &resume, &["runs.csv", "nodes.csv", "sweep.json"]);
    let edited = text(resume.join("sweep.json")).replacen(
        "\"version\": \"",
        "\"version\": \"0.0.0 other ",
        1,
    );
    std::fs::write(resume.join("sweep.json"), edited).unwrap();
    let output = sweep_into(&["--jobs", "1", "--resume"], &resume);
    assert_refused(
        &output,
        &["--resume: ", "0.0.0 other"],
        "resume of another build",
    );
}

#[test]
fn pair_compares_two_variants_seed_by_seed_as_runs_csv_gives_them() {
    let out = scratch("pair");
    let sweep = sim(
        &[
            "sweep",
            "--amplitudes",
            "0.03,0.05",
            "--seeds",
            "0..5",
            "--variants",
            "tau,open-loop",
            "--steps",
            "2",
            "--jobs",
            "2",
        ],
        Some(&out),
    );
    assert_success(&sweep);
    let dir = out.to_str().unwrap();
    let pair = sim(
        &[
            "sweep",
            "pair",
            dir,
            "--baseline",
            "open-loop",
            "--metric",
            "ss_zmp_error_p95",
        ],
        None,
    );
    assert_success(&pair);
    let printed = String::from_utf8(pair.stdout).unwrap();
    let lines: Vec<&str> = printed.lines().skip(1).collect();
    assert_eq!(lines.len(), 2, "{printed}");
    // The same numbers from runs.csv: columns amplitude 1, seed 2, variant 3, outcome 4,
    // ss_zmp_error_p95 10.
    let rows = runs_csv_rows(&out);
    for (line, amplitude) in lines.iter().zip(["0.03", "0.05"]) {
        let value = |variant: &str, seed: &str| {
            rows.iter()
                .find(|r| r[1] == amplitude && r[2] == seed && r[3] == variant && r[4] == "walked")
                .and_then(|r| r[10].parse::<f64>().ok())
        };
        let mut d: Vec<f64> = (0..5)
            .filter_map(|s| {
                let s = s.to_string();
                Some(value("tau", &s)? - value("open-loop", &s)?)
            })
            .collect();
        d.sort_by(f64::total_cmp);
        let lower = d.iter().filter(|&&x| x < 0.0).count();
        let higher = d.iter().filter(|&&x| x > 0.0).count();
        let median = if d.len() % 2 == 1 {
            d[d.len() / 2]
        } else {
            0.5 * (d[d.len() / 2 - 1] + d[d.len() / 2])
        };
        // Two-sided sign test over the non-zero differences, by direct summation.
        let n = (lower + higher) as u32;
        let k = lower.min(higher) as u64;
        let choose = |n: u64, i: u64| (0..i).fold(1u64, |c, j| c * (n - j) / (j + 1));
        let p = if n == 0 {
            1.0
        } else {
            let tail: u64 = (0..=k).map(|i| choose(u64::from(n), i)).sum();
            (2.0 * tail as f64 / 2f64.powi(n as i32)).min(1.0)
        };
        let want = format!(
            "{amplitude} - {} {median:+.6} {lower} / {higher} / {} p={p:.2e}",
            d.len(),
            d.len() - lower - higher
        );
        assert_eq!(*line, want);
        assert!(lower + higher > 0, "the variants differ: {line}");
    }
    // A variant the sweep does not have: exit 2, one line naming it.
    let bad = sim(
        &[
            "sweep",
            "pair",
            dir,
            "--baseline",
            "no-time-shift",
            "--metric",
            "resets",
        ],
        None,
    );
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8(bad.stderr).unwrap();
    assert_eq!(err.lines().count(), 1, "{err}");
    assert!(err.contains("no no-time-shift runs"), "{err}");
}
