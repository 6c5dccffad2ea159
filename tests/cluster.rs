//! The cluster scripts on the real engines: `cluster/slurm/local-test.sh` brings up a private
//! single-node Slurm (munged, slurmctld, slurmd), runs a 4-shard sweep through `sbatch` as a
//! throttled job array with the merge chained by `--dependency=afterok`, and checks that the
//! merged files equal a single-machine `sim sweep` byte for byte; `cluster/k8s/validate.sh`
//! checks the Kubernetes manifests against the Kubernetes schemas (strict) and against each
//! other.
//!
//! Both need what `install-deps.sh` installs (slurmctld, slurmd, slurm-client, munge,
//! python3-venv) and local-test.sh needs root; validate.sh fetches the pinned PyPI package
//! `kubernetes-validate` into a cached virtualenv the first time. Without them the tests fail
//! and say what is missing. `SIM_CLUSTER_TESTS=0` skips them on a machine that cannot have
//! them, with a line on stderr.
#![forbid(unsafe_code)]

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// Whether the cluster tests are switched off (`SIM_CLUSTER_TESTS=0`), said on stderr.
fn skipped(name: &str) -> bool {
    let off = std::env::var("SIM_CLUSTER_TESTS").is_ok_and(|v| v == "0");
    if off {
        eprintln!("{name}: SKIPPED (SIM_CLUSTER_TESTS=0)");
    }
    off
}

/// Runs `script` with `args`; panics with its output unless it exits 0 and prints `pass`.
fn run_script(script: &str, args: &[&str], pass: &str) {
    let path = repo().join(script);
    let output = Command::new("bash")
        .arg(&path)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let stdout = String::from_utf8_lossy(&output.stdout);
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(
        output.status.success() && format!("{stdout}{stderr}").contains(pass),
        "{script} exited {:?}\nstdout:\n{stdout}\nstderr:\n{stderr}\n(install the packages \
         with ./install-deps.sh, run as root; SIM_CLUSTER_TESTS=0 skips these tests)",
        output.status
    );
}

#[test]
fn a_sharded_sweep_through_slurm_merges_to_the_single_machine_files() {
    if skipped("slurm local-test") {
        return;
    }
    run_script(
        "cluster/slurm/local-test.sh",
        &[common::SIM],
        "local-test.sh: PASS",
    );
}

#[test]
fn the_kubernetes_manifests_pass_the_schema_and_consistency_check() {
    if skipped("k8s validate") {
        return;
    }
    run_script("cluster/k8s/validate.sh", &[], "validate.sh: OK");
}
