//! The real-viewer test: a fresh walk log, opened with `foxglove/layout.json` in Foxglove Studio
//! 1.48 in headless Chromium (`tests/viewer/run.sh`), renders with an empty Problems list and no
//! unknown panel, and the 3D panel is captured mid-walk. With `UPDATE_SCREENSHOT=1` the capture
//! replaces `docs/figures/foxglove-3d.png` (the README's picture). Then the same for the live
//! view: Studio connects to `sim --live --teleop` (Foxglove WebSocket protocol) while the walk
//! runs, and the robot is steered from the layout's Teleop panel: holding its left button
//! turns the robot left (checked in the walk's MCAP log).
//!
//! The viewer must be set up (Debian's Chromium and `npm ci` in tests/viewer: `./install-deps.sh`
//! or `tests/viewer/setup.sh`); without it the test fails and says so.
#![forbid(unsafe_code)]

mod common;

use std::io::{BufRead, BufReader};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// What the viewer test lacks, if anything.
fn missing_setup(viewer: &Path) -> Vec<String> {
    let chromium = std::env::var("CHROMIUM").unwrap_or_else(|_| "/usr/bin/chromium".into());
    let mut missing = Vec::new();
    if !Path::new(&chromium).is_file() {
        missing.push(format!("Chromium ({chromium})"));
    }
    if Command::new("node").arg("--version").output().is_err() {
        missing.push("node".into());
    }
    if !viewer
        .join("node_modules/@foxglove/studio-base/assets")
        .is_dir()
    {
        missing.push("the npm packages (tests/viewer/node_modules)".into());
    }
    missing
}

#[test]
fn foxglove_studio_shows_a_fresh_log_and_the_live_view_cleanly() {
    let root = root();
    let viewer = root.join("tests/viewer");
    let missing = missing_setup(&viewer);
    assert!(
        missing.is_empty(),
        "the real-viewer test is not set up: missing {}. Run tests/viewer/setup.sh (or \
         ./install-deps.sh), which installs Debian's chromium and runs npm ci in tests/viewer.",
        missing.join(", ")
    );

    let dir = tempfile::tempdir().unwrap();
    let log = dir.path().join("walk.mcap");
    let out = common::sim(&[])
        .args([
            "--terrain",
            "random",
            "--seed",
            "0",
            "--steps",
            "4",
            "--mcap",
        ])
        .arg(&log)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "the walk: {}",
        String::from_utf8_lossy(&out.stderr)
    );

    let png = dir.path().join("foxglove-3d.png");
    let out = Command::new(viewer.join("run.sh"))
        .arg(&log)
        .arg(root.join("foxglove/layout.json"))
        .arg(&png)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.starts_with("PASS"),
        "the viewer: {stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    println!("{}", stdout.trim());
    let image = std::fs::read(&png).expect("the 3D panel's screenshot");
    assert!(image.starts_with(b"\x89PNG\r\n\x1a\n"), "a PNG");

    if std::env::var("UPDATE_SCREENSHOT").as_deref() == Ok("1") {
        // Written whole or not at all: a temporary file in the same folder, then renamed.
        let dest = root.join("docs/figures/foxglove-3d.png");
        let tmp = tempfile::NamedTempFile::new_in(dest.parent().unwrap()).unwrap();
        std::fs::write(tmp.path(), &image).unwrap();
        std::fs::set_permissions(tmp.path(), std::fs::Permissions::from_mode(0o644)).unwrap();
        tmp.persist(&dest).unwrap();
        println!("updated {}", dest.display());
    }

    // The live view, steered from the layout's Teleop panel: the walk (slowed to a quarter of
    // real time so that the viewer's checks fit in it) steps in place until the first command,
    // the driver holds the panel's left button (yaw rate +0.3 rad/s on /cmd_vel) for 12 s of
    // wall clock (3 s of walk), and once the commands stop the robot stops in place and the
    // walk ends by itself. Its MCAP log must show the robot turned left.
    let live_log = dir.path().join("live.mcap");
    let mut walk = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args([
            "--terrain",
            "flat",
            "--steps",
            "40",
            "--teleop",
            "--live",
            "127.0.0.1:0",
            "--rate",
            "0.25",
            "--mcap",
        ])
        .arg(&live_log)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stderr = BufReader::new(walk.stderr.take().unwrap()).lines();
    let line = stderr.next().unwrap().unwrap();
    let url = line
        .strip_prefix("live view: ")
        .and_then(|rest| rest.split(' ').next())
        .unwrap_or_else(|| panic!("unexpected stderr: {line}"))
        .to_owned();
    let live_png = dir.path().join("foxglove-live-3d.png");
    let out = Command::new(viewer.join("run.sh"))
        .arg(&url)
        .arg(root.join("foxglove/layout.json"))
        .arg(&live_png)
        .env("VIEWER_TELEOP", "left:12000")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !(out.status.success() && stdout.starts_with("PASS")) {
        let _ = walk.kill();
        panic!(
            "the viewer on the live view {url}: {stdout}\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    println!("live: {}", stdout.trim());
    // The walk ends by itself after the commands stop (bounded: a kill after 120 s).
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(120);
    let status = loop {
        if let Some(status) = walk.try_wait().unwrap() {
            break status;
        }
        if std::time::Instant::now() > deadline {
            let _ = walk.kill();
            panic!("the steered walk did not stop by itself");
        }
        std::thread::sleep(std::time::Duration::from_millis(200));
    };
    let rest: Vec<String> = stderr.map_while(Result::ok).collect();
    assert_eq!(status.code(), Some(0), "the steered walk: {rest:?}");
    let yaw = final_waist_yaw(&std::fs::read(&live_log).unwrap());
    println!("the robot turned by {yaw:.3} rad");
    assert!(
        yaw > 0.3,
        "the robot turned left from the Teleop panel: waist yaw {yaw} rad at the end"
    );
}

/// The yaw of the waist (the body whose parent frame is the world) in the last `/tf` message
/// of an MCAP log (rad).
fn final_waist_yaw(bytes: &[u8]) -> f64 {
    let last = mcap::MessageStream::new(bytes)
        .unwrap()
        .map(Result::unwrap)
        .filter(|m| m.channel.topic == "/tf")
        .last()
        .expect("a /tf message");
    let tf: serde_json::Value = serde_json::from_slice(&last.data).unwrap();
    let waist = tf["transforms"]
        .as_array()
        .unwrap()
        .iter()
        .find(|t| t["parent_frame_id"] == "world")
        .expect("the waist's transform");
    let q = &waist["rotation"];
    let [x, y, z, w] = ["x", "y", "z", "w"].map(|k| q[k].as_f64().unwrap());
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}
