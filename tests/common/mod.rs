//! What the integration tests share: running the `sim` binary built for the test run (or a copy
//! of it), and reading the JSON files it writes.
//!
//! Each test file includes this module (`mod common;`) and uses only part of it.
#![allow(dead_code)]

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::Path;
use std::process::{Child, Command, Output, Stdio};

use serde_json::Value;
use sim::config::{SwingConfig, WalkConfig};

pub mod plate_walk;

/// The `sim` binary built for this test run.
pub const SIM: &str = env!("CARGO_BIN_EXE_sim");

/// The flags that give the walk configuration as it was before the load transfer and the
/// touchdown defaults (docs/walk-quality.md#the-touchdown-defaults), for the tests whose walks
/// show what they test only there.
pub const BEFORE_TOUCHDOWN_DEFAULTS: [&str; 6] = [
    "--set",
    "load_transfer.enabled=false",
    "--set",
    "touchdown.height_follow=0",
    "--set",
    "touchdown.search_speed=0.3",
];

/// The swing profile as it was before the swing clearance
/// (docs/walk-quality.md#the-swing-clearance): 7 cm, descent 0.3 of the swing.
pub const SWING_BEFORE: SwingConfig = SwingConfig {
    clearance: 0.07,
    descent: 0.3,
    landing_depth: 0.0,
};

/// `configs/walk/stabilised.toml`: the stabilised loop (eq. 23, threshold resets, II.A off), the
/// default configuration until the paper's Section V.A loop replaced it, for the tests of
/// mechanisms measured in it.
pub const STABILISED: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/../../configs/walk/stabilised.toml"
);

/// [`STABILISED`] as flags.
pub const IN_THE_STABILISED_LOOP: [&str; 2] = ["--config", STABILISED];

/// The walk configuration of [`STABILISED`].
pub fn stabilised() -> WalkConfig {
    sim::config::file::load(Some(Path::new(STABILISED)), &[]).unwrap()
}

/// [`SWING_BEFORE`] as flags, for the tests whose walks were chosen with it.
pub const BEFORE_SWING_DEFAULTS: [&str; 4] = [
    "--set",
    "swing.clearance=0.07",
    "--set",
    "swing.descent=0.3",
];

/// A command that runs the `sim` binary with `args`, reading nothing (stdin is `/dev/null`).
pub fn sim(args: &[&str]) -> Command {
    command(Path::new(SIM), args)
}

/// A command that runs the binary `bin` (e.g. a copy of `sim`) with `args`, stdin `/dev/null`.
pub fn command(bin: &Path, args: &[&str]) -> Command {
    let mut cmd = Command::new(bin);
    cmd.args(args).stdin(Stdio::null());
    cmd
}

/// Runs `cmd` to completion and returns its output. A freshly copied binary can be "busy" for a
/// moment while a process that another test thread forked still holds the copy's write
/// descriptor (until it execs); the run is retried then.
pub fn output(cmd: &mut Command) -> Output {
    for _ in 0..50 {
        match cmd.output() {
            Err(e) if e.kind() == std::io::ErrorKind::ExecutableFileBusy => {
                std::thread::sleep(std::time::Duration::from_millis(20))
            }
            other => return other.expect("run sim"),
        }
    }
    panic!("{:?} stayed busy", cmd.get_program())
}

/// Runs `sim ARGS` in the directory `dir` to completion.
pub fn sim_in(dir: &Path, args: &[&str]) -> Output {
    output(sim(args).current_dir(dir))
}

/// The JSON object in the file `path` (a summary), by key.
pub fn read_json(path: &Path) -> BTreeMap<String, Value> {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Reads the stderr of a `sim --live` child until the line announcing the live view and
/// returns its address; the rest of stderr is drained, so that the child never blocks on it.
pub fn live_addr(child: &mut Child) -> SocketAddr {
    let stderr = child.stderr.take().unwrap();
    let mut lines = BufReader::new(stderr).lines();
    let line = lines
        .next()
        .expect("a line on stderr")
        .expect("readable stderr");
    let url = line
        .strip_prefix("live view: ws://")
        .unwrap_or_else(|| panic!("unexpected stderr: {line}"));
    let addr = url.split(' ').next().unwrap();
    std::thread::spawn(move || lines.for_each(drop));
    addr.parse().unwrap()
}
