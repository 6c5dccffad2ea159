//! Issue 22's leftovers, as a hostile user would try them: an `--out` that is a dangling
//! symbolic link (refused on one line, exit status 2, nothing written through it); a FIFO or a
//! device named by a `<include file=...>` of a `--model` (refused without blocking), includes
//! nested without end, and an include found beside the model file; SIGINT, SIGTERM and SIGHUP
//! while `sim pattern`, `sim figures` and `sim config` work (exit status 128 + N within a
//! second, no file written).
#![forbid(unsafe_code)]

use std::path::Path;
use std::process::{Child, Command, ExitStatus, Output, Stdio};
use std::time::{Duration, Instant};

fn sim(dir: &Path, args: &[&str]) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_sim"));
    cmd.args(args).current_dir(dir).stdin(Stdio::null());
    cmd
}

/// Waits up to `limit` for `child`; kills it and fails the test if it is still running then.
fn wait_at_most(child: &mut Child, limit: Duration, case: &str) -> ExitStatus {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return status;
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            let _ = child.wait();
            panic!("{case}: still running after {limit:?}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Runs `cmd` to its end, failing the test if that takes longer than `limit`.
fn output_within(cmd: &mut Command, limit: Duration, case: &str) -> Output {
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let status = wait_at_most(&mut child, limit, case);
    let read = |r: Option<&mut dyn std::io::Read>| {
        let mut v = Vec::new();
        if let Some(r) = r {
            r.read_to_end(&mut v).unwrap();
        }
        v
    };
    let stdout = read(child.stdout.as_mut().map(|s| s as _));
    let stderr = read(child.stderr.as_mut().map(|s| s as _));
    Output {
        status,
        stdout,
        stderr,
    }
}

/// Exit status 2 and one line on stderr containing every one of `needles`.
fn assert_bad_input(out: &Output, needles: &[&str], case: &str) {
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{case}: {err}");
    assert_eq!(err.trim_end().lines().count(), 1, "{case}: one line: {err}");
    for needle in needles {
        assert!(err.contains(needle), "{case}: {err:?} lacks {needle:?}");
    }
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn an_out_directory_that_is_a_dangling_link_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let target = dir.path().join("gone");
    std::os::unix::fs::symlink(&target, dir.path().join("link")).unwrap();
    let says = format!(
        "link is a symbolic link to {}, which does not exist",
        target.display()
    );
    let sweep = [
        "sweep",
        "--amplitudes",
        "0.03",
        "--seeds",
        "0..1",
        "--jobs",
        "1",
        "--out",
    ];
    let fig5 = "scenarios/paper/fig5.toml";
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .join(fig5);
    let scenario = scenario.to_str().unwrap();
    for (args, case) in [
        (vec!["figures", "--out"], "figures"),
        (vec!["pattern", scenario, "--out"], "pattern"),
        (sweep.to_vec(), "sweep"),
    ] {
        for out in ["link", "link/sub"] {
            let mut args = args.clone();
            args.push(out);
            // Refused before any work: figures and sweep would walk for many seconds first.
            let out = output_within(&mut sim(dir.path(), &args), Duration::from_secs(10), case);
            assert_bad_input(&out, &[&says], case);
        }
    }
    assert!(!target.exists(), "nothing was written through the link");
    assert_eq!(names(dir.path()), ["link"]);
}

/// A `--model` file: the built-in model with `includes` (`<include file=...>` elements) put
/// at the top of `<mujoco>`.
fn model_with(path: &Path, includes: &[&str]) {
    let xml = sim::world::scene::ROBOT_XML;
    let at = xml.find("<mujoco").unwrap();
    let at = at + xml[at..].find('>').unwrap() + 1;
    let elements: String = includes
        .iter()
        .map(|f| format!("\n<include file=\"{f}\"/>"))
        .collect();
    std::fs::write(path, format!("{}{elements}{}", &xml[..at], &xml[at..])).unwrap();
}

#[test]
fn files_included_by_the_model_are_checked_before_mujoco_reads_them() {
    let dir = tempfile::tempdir().unwrap();
    let models = dir.path().join("models");
    std::fs::create_dir(&models).unwrap();
    let fifo = models.join("pipe.xml");
    assert!(Command::new("mkfifo")
        .arg(&fifo)
        .status()
        .unwrap()
        .success());
    let fifo_abs = fifo.to_str().unwrap().to_owned();
    // An include chain deeper than the bound: deep0.xml includes deep1.xml ... deep9.xml.
    for i in 0..10 {
        std::fs::write(
            models.join(format!("deep{i}.xml")),
            format!(
                "<mujocoinclude><include file=\"deep{}.xml\"/></mujocoinclude>",
                i + 1
            ),
        )
        .unwrap();
    }
    std::fs::create_dir(models.join("other")).unwrap();
    std::fs::write(
        models.join("extra.xml"),
        "<mujocoinclude><custom><numeric name=\"probe\" data=\"1\"/></custom></mujocoinclude>",
    )
    .unwrap();
    std::fs::copy(models.join("extra.xml"), models.join("other/extra.xml")).unwrap();
    let cases: [(&str, Vec<&str>, Vec<String>); 6] = [
        (
            "fifo",
            vec![&fifo_abs],
            vec![
                format!("<include file=\"{fifo_abs}\">"),
                "not a regular file".into(),
            ],
        ),
        (
            "fifo_beside",
            vec!["pipe.xml"],
            vec![
                "models/fifo_beside.xml: <include file=\"pipe.xml\">".into(),
                "not a regular file".into(),
            ],
        ),
        (
            "device",
            vec!["/dev/zero"],
            vec![
                "<include file=\"/dev/zero\">".into(),
                "not a regular file".into(),
            ],
        ),
        (
            "deep",
            vec!["deep0.xml"],
            vec![
                "deep7.xml: <include file=\"deep8.xml\">".into(),
                "includes nested deeper than 8 levels".into(),
            ],
        ),
        (
            "same_name",
            vec!["extra.xml", "other/extra.xml"],
            vec!["have the same file name".into()],
        ),
        (
            "missing",
            vec!["none.xml"],
            vec!["<include file=\"none.xml\">".into(), "No such file".into()],
        ),
    ];
    for (name, includes, needles) in &cases {
        let model = models.join(format!("{name}.xml"));
        model_with(&model, includes);
        let model = model.to_str().unwrap();
        let needles: Vec<&str> = needles.iter().map(String::as_str).collect();
        // Refused before MuJoCo is given the model: a FIFO would block it without end.
        let out = output_within(
            &mut sim(dir.path(), &["--model", model, "--steps", "1"]),
            Duration::from_secs(10),
            name,
        );
        assert_bad_input(&out, &needles, name);
    }
    // An include is found beside the model file, whatever the current directory.
    let model = models.join("good.xml");
    model_with(&model, &["extra.xml"]);
    let elsewhere = tempfile::tempdir().unwrap();
    let out = output_within(
        &mut sim(
            elsewhere.path(),
            &["--model", model.to_str().unwrap(), "--steps", "1"],
        ),
        Duration::from_secs(60),
        "good",
    );
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// Sends `signal` (`INT`, `TERM`, `HUP`) to `child` after `after`; returns the exit status and
/// how long the child took to end once signalled.
fn signal_after(child: &mut Child, signal: &str, after: Duration) -> (ExitStatus, Duration) {
    std::thread::sleep(after);
    assert!(
        child.try_wait().unwrap().is_none(),
        "ended before the signal"
    );
    let sent = Instant::now();
    let killed = Command::new("kill")
        .args(["-s", signal, &child.id().to_string()])
        .status()
        .unwrap();
    assert!(killed.success());
    let status = wait_at_most(child, Duration::from_secs(5), signal);
    (status, sent.elapsed())
}

/// Asserts a command stopped by a signal: exit status `code`, within a second, one line on
/// stderr naming the signal.
fn assert_stopped(child: &mut Child, status: ExitStatus, took: Duration, code: i32, name: &str) {
    let mut err = String::new();
    std::io::Read::read_to_string(child.stderr.as_mut().unwrap(), &mut err).unwrap();
    assert_eq!(
        status.code(),
        Some(code),
        "{name}: {status:?}, stderr {err}"
    );
    assert!(took < Duration::from_secs(1), "{name}: took {took:?}");
    assert_eq!(err, format!("error: interrupted by {name}\n"));
}

#[test]
fn pattern_figures_and_config_stop_on_signals_without_writing() {
    let dir = tempfile::tempdir().unwrap();
    // An offline run of a million samples with the longest preview: several seconds of work.
    let scenario = dir.path().join("slow.toml");
    std::fs::write(
        &scenario,
        "[preview]\ndt = 0.0001\nhorizon = 4000\n[reference]\nstart = 0.8\n\
         single_support = 0.7\ndouble_support = 0.1\nstep_length = 0.3\nsteps = 100\n\
         duration = 100.0\n",
    )
    .unwrap();
    let mut child = sim(dir.path(), &["pattern", "slow.toml", "--out", "pattern"])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (status, took) = signal_after(&mut child, "INT", Duration::from_millis(800));
    assert_stopped(&mut child, status, took, 130, "SIGINT");

    // The figures: offline runs (a few tenths of a second), then walks (about 2 s on an idle
    // core): a signal in each phase.
    for (after, signal, code, name) in [
        (Duration::from_millis(300), "TERM", 143, "SIGTERM"),
        (Duration::from_millis(1200), "HUP", 129, "SIGHUP"),
    ] {
        let mut child = sim(dir.path(), &["figures", "--out", "figures"])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let (status, took) = signal_after(&mut child, signal, after);
        assert_stopped(&mut child, status, took, code, name);
    }

    // `sim config` blocked on its output: a pipe already full (a shell writes 64 KiB into it,
    // the pipe's capacity, then becomes sim) that nobody reads.
    let mut child = Command::new("sh")
        .args([
            "-c",
            r#"head -c 65536 /dev/zero && exec "$0" config"#,
            env!("CARGO_BIN_EXE_sim"),
        ])
        .current_dir(dir.path())
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (status, took) = signal_after(&mut child, "TERM", Duration::from_millis(500));
    assert_stopped(&mut child, status, took, 143, "SIGTERM");

    assert_eq!(
        names(dir.path()),
        ["slow.toml"],
        "no output, no temporary file"
    );
}
