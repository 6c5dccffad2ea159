//! The cluster image without a container engine: `cluster/Containerfile` installs the packages
//! of `cluster/runtime-packages.txt` on Debian 12 and copies `sim` to `/usr/local/bin`. This
//! test makes the same root filesystem with `debootstrap --variant=minbase --include=<that
//! list> bookworm` (Debian's own packages; container registries are not needed), copies the
//! `sim` under test to `/usr/local/bin/sim`, and runs in it, as the pods would, the commands of
//! both Kubernetes manifests (`cluster/k8s/sweep-job.yaml` for shards 0 and 1 of a small study,
//! then `merge-job.yaml`): in a private mount and PID namespace with its own `/proc`
//! (`unshare`), `chroot`, and only the manifest's environment. The merged files must be the same
//! bytes as a single-machine `sim sweep` of the study on the host, `success.png` included (it
//! needs the fonts of the list).
//!
//! debootstrap downloads about 190 packages and takes a minute or two; the root filesystem is
//! kept under the target directory (`CARGO_TARGET_TMPDIR`), keyed by a hash of the package list
//! and the debootstrap arguments, so later runs take seconds. It needs root and `debootstrap`
//! (`install-deps.sh` installs it); `SIM_CLUSTER_TESTS=0` skips it, like the tests of
//! `tests/cluster.rs`, with a line on stderr.
#![forbid(unsafe_code)]

mod common;

use std::fs;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use sha2::{Digest, Sha256};

/// The Debian release of the image (`FROM debian:12` in the Containerfile).
const SUITE: &str = "bookworm";
/// The smallest debootstrap variant: the essential packages and apt, as in `debian:12`.
const VARIANT: &str = "minbase";
/// `PATH` of a process in the image (that of the Debian images).
const IMAGE_PATH: &str = "/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin";
/// The study the shards run: small, on plates, one run per shard.
const SWEEP_ARGS: &str = "--amplitudes 0.03 --seeds 0..2 --variants tau --steps 2";
/// Shards of the study (`completions` and `SHARD_COUNT` of the sweep Job).
const SHARDS: usize = 2;
/// The study directory inside the image (`OUT` of both Jobs; the volume is mounted at /data).
const OUT: &str = "/data/study";
/// What to do when the test cannot run here.
const HINT: &str = "install debootstrap with ./install-deps.sh and run as root; \
                    SIM_CLUSTER_TESTS=0 skips this test";
/// The files a merge writes that must equal a single-machine sweep's, byte for byte.
const COMPARED: [&str; 4] = ["runs.csv", "success.csv", "success.png", "sweep.json"];

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The package names of `cluster/runtime-packages.txt`: one a line, `#` starts a comment (the
/// Containerfile reads it the same way, with `sed -e 's/#.*//'`).
fn runtime_packages() -> Vec<String> {
    let path = repo().join("cluster/runtime-packages.txt");
    let text = fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let packages: Vec<String> = text
        .lines()
        .map(|line| line.split('#').next().unwrap_or("").trim())
        .filter(|name| !name.is_empty())
        .map(str::to_owned)
        .collect();
    assert!(!packages.is_empty(), "{}: no package", path.display());
    for name in &packages {
        assert!(
            name.chars()
                .all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || "+-.".contains(c)),
            "{}: {name:?} is not one Debian package name",
            path.display()
        );
    }
    packages
}

/// Whether the cluster tests are switched off (`SIM_CLUSTER_TESTS=0`), said on stderr.
fn skipped() -> bool {
    let off = std::env::var("SIM_CLUSTER_TESTS").is_ok_and(|v| v == "0");
    if off {
        eprintln!("cluster image: SKIPPED (SIM_CLUSTER_TESTS=0)");
    }
    off
}

fn output_text(output: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        output.status,
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

/// The root filesystem of the image's packages, made once per package list and kept: built
/// beside its final path and renamed when debootstrap has finished, so that an interrupted
/// build is never taken for a finished one. Root filesystems of other package lists are removed.
fn image_root(packages: &[String]) -> PathBuf {
    let include = packages.join(",");
    let args = [
        format!("--variant={VARIANT}"),
        format!("--include={include}"),
        SUITE.to_owned(),
    ];
    let key: String = Sha256::digest(args.join("\n").as_bytes())
        .iter()
        .take(8)
        .map(|b| format!("{b:02x}"))
        .collect();
    let cache = Path::new(env!("CARGO_TARGET_TMPDIR")).join("cluster-image");
    let root = cache.join(format!("rootfs-{key}"));
    if root.join("usr/bin").is_dir() {
        return root;
    }
    let partial = cache.join(format!("rootfs-{key}.partial"));
    if partial.exists() {
        fs::remove_dir_all(&partial).unwrap();
    }
    fs::create_dir_all(&cache).unwrap();
    // No mirror argument: debootstrap's default, Debian's own mirror.
    let output = Command::new("debootstrap")
        .args(&args)
        .arg(&partial)
        .output()
        .unwrap_or_else(|e| panic!("debootstrap: {e} ({HINT})"));
    assert!(
        output.status.success(),
        "debootstrap {} {} failed (it needs Debian's mirror; {HINT})\n{}",
        args.join(" "),
        partial.display(),
        output_text(&output)
    );
    fs::rename(&partial, &root).unwrap();
    for entry in fs::read_dir(&cache).unwrap() {
        let path = entry.unwrap().path();
        if path != root
            && path
                .file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("rootfs-"))
        {
            fs::remove_dir_all(&path).unwrap();
        }
    }
    root
}

/// The command of the one container of a Kubernetes manifest: `command:` (a flow sequence)
/// followed by the one item of `args:`, a folded block scalar (`- >-`) whose lines all have
/// the same indentation, so that YAML joins them with single spaces. Anything else in that
/// place fails the test rather than being read another way.
fn pod_command(manifest: &str) -> Vec<String> {
    let path = repo().join(manifest);
    let text = fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let lines: Vec<&str> = text.lines().collect();
    let indent = |line: &str| line.len() - line.trim_start().len();
    let only = |key: &str| {
        let found: Vec<usize> = (0..lines.len())
            .filter(|&i| lines[i].trim_start().starts_with(key))
            .collect();
        assert_eq!(found.len(), 1, "{manifest}: expected one `{key}` line");
        found[0]
    };
    let c = only("command:");
    let flow = lines[c].trim_start()["command:".len()..].trim();
    let mut command: Vec<String> = serde_json::from_str(flow)
        .unwrap_or_else(|e| panic!("{manifest}: `command: {flow}` is not a list of strings: {e}"));
    let a = only("args:");
    assert_eq!(a, c + 1, "{manifest}: `args:` must follow `command:`");
    let item = lines.get(a + 1).copied().unwrap_or("");
    assert_eq!(
        item.trim(),
        "- >-",
        "{manifest}: `args:` must be one folded scalar"
    );
    let block: Vec<&str> = lines[a + 2..]
        .iter()
        .copied()
        .take_while(|line| !line.trim().is_empty() && indent(line) > indent(item))
        .collect();
    assert!(!block.is_empty(), "{manifest}: empty args");
    assert!(
        block.iter().all(|line| indent(line) == indent(block[0])),
        "{manifest}: the args lines must have one indentation"
    );
    let next = lines.get(a + 2 + block.len()).copied().unwrap_or("");
    assert!(
        !(next.trim_start().starts_with("- ") && indent(next) == indent(item)),
        "{manifest}: `args:` must have one item"
    );
    let script: Vec<&str> = block.iter().map(|line| line.trim()).collect();
    command.push(script.join(" "));
    command
}

/// Runs `command` in the image as a pod would: its own mount and PID namespaces with a fresh
/// `/proc`, the image as root directory, and only `PATH` and `env` in the environment.
fn run_in_image(root: &Path, command: &[String], env: &[(&str, String)]) -> Output {
    let mut mount_proc = std::ffi::OsString::from("--mount-proc=");
    mount_proc.push(root.join("proc"));
    Command::new("unshare")
        .args(["--mount", "--pid", "--fork"])
        .arg(mount_proc)
        .arg("chroot")
        .arg(root)
        .args(command)
        .env_clear()
        .env("PATH", IMAGE_PATH)
        .envs(env.iter().map(|(k, v)| (*k, v)))
        .output()
        .unwrap_or_else(|e| panic!("unshare: {e}"))
}

#[test]
fn the_image_packages_run_the_kubernetes_shards_and_merge() {
    if skipped() {
        return;
    }
    let root = image_root(&runtime_packages());
    let sim = root.join("usr/local/bin/sim");
    fs::copy(common::SIM, &sim).unwrap();
    let data = root.join("data");
    if data.exists() {
        fs::remove_dir_all(&data).unwrap();
    }
    fs::create_dir(&data).unwrap();

    let sweep = pod_command("cluster/k8s/sweep-job.yaml");
    for index in 0..SHARDS {
        let output = run_in_image(
            &root,
            &sweep,
            &[
                ("OUT", OUT.to_owned()),
                ("SHARD_COUNT", SHARDS.to_string()),
                ("SWEEP_ARGS", SWEEP_ARGS.to_owned()),
                ("JOB_COMPLETION_INDEX", index.to_string()),
            ],
        );
        assert!(
            output.status.success(),
            "shard {index} in the image (missing package? see cluster/runtime-packages.txt)\n{}",
            output_text(&output)
        );
    }
    let merge = pod_command("cluster/k8s/merge-job.yaml");
    let output = run_in_image(&root, &merge, &[("OUT", OUT.to_owned())]);
    assert!(
        output.status.success(),
        "merge in the image\n{}",
        output_text(&output)
    );

    let host = tempfile::tempdir().unwrap();
    let output = common::sim(&[])
        .arg("sweep")
        .args(SWEEP_ARGS.split(' '))
        .args(["--jobs", "1", "--out"])
        .arg(host.path())
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "the sweep on the host\n{}",
        output_text(&output)
    );
    let merged = data.join(OUT.trim_start_matches("/data/")).join("merged");
    for file in COMPARED {
        let image = fs::read(merged.join(file))
            .unwrap_or_else(|e| panic!("{file} of the merge in the image: {e}"));
        let expected = fs::read(host.path().join(file)).unwrap();
        assert!(
            image == expected,
            "{file} of the merge in the image differs from the single-machine sweep's"
        );
    }
}
