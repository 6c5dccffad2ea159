//! Walk outcome regression: a fixed list of terrains, seeds and variants, each walked with the
//! default 10-step plan, against the committed expectations in `tests/regression/expected.csv`
//! (outcome and completed steps). Every changed case is named in the failure.
//!
//! Cases, with the default configuration (the paper's Section V.A loop with Section II.A; its
//! no-tau variant runs the stabilised inverse): flat ground with the three variants, and random
//! plates of +-30 mm with seeds 0..20 and the three variants (63 walks of 10 steps); long walks:
//! 200 steps (160 s) on flat ground and 100 steps on the plates of seed 0 with the three
//! variants, and 30 steps on the plates of seeds 0..3 with and without tau adjust (a slow
//! divergence of the closed loop, or an error that grows with the distance walked, shows only in
//! long walks).
//! The paper's loops and their Fig. 18 baseline (`--no-time-shift`), with the configuration
//! files of `configs/walk/` (docs/paper-loop.md): the plain-inverse loop with the product's
//! additions on flat ground (10 and 50 steps) and on the +-30 mm plates of seeds 0..4, and the
//! paper's loops without the additions (`paper.toml`, `paper-plain-inverse.toml`) on the plates
//! of seeds 0..4, where they fall; the stabilised loop (`stabilised.toml`, the default until the
//! Section V.A loop replaced it) on flat ground with the three variants and on those plates; and
//! the default configuration on +-80 mm plates of seeds 0..4, beyond what it always survives.
//! External forces on flat ground with the three variants
//! (docs/external-force.md): one push per direction (0.1 s at the waist at half of step 3's
//! single support, 0.3 m/s forward and backward, 0.15 m/s inward and outward) and a sustained
//! 50 N forward through the walk, with Section II.A off, known and estimated (the default; column
//! `disturbance`: the flags, `none` without). A fall is expected with its step. All run on two
//! threads.
//!
//! After an intended change of the controller, regenerate the file with
//! `UPDATE_EXPECTED=1 cargo test --release -p sim --test regression` and commit it.
#![forbid(unsafe_code)]

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::Mutex;

use clap::Parser;
use sim::cmd::cli::Cli;
use sim::run::walk::{run, NoObserver};

const HEADER: &str =
    "terrain,seed,amplitude,config,variant,steps,disturbance,outcome,steps_completed";
const AMPLITUDE: &str = "0.03";
const SEEDS: std::ops::Range<u64> = 0..20;
/// The variants of the default configuration's cases, with their flags.
const VARIANTS: [(&str, &[&str]); 3] = [
    ("tau", &[]),
    ("no-tau", &["--no-tau-adjust"]),
    ("open-loop", &["--no-feedback"]),
];
/// The Fig. 18 baseline.
const NO_TIME_SHIFT: (&str, &[&str]) = ("no-time-shift", &["--no-time-shift"]);
/// Seeds of the paper's loops and of the hard plates.
const PAPER_SEEDS: std::ops::Range<u64> = 0..4;
/// Amplitude of the hard plates.
const HARD: &str = "0.08";
/// Steps of the paper's plain-inverse loop on flat ground.
const PAPER_FLAT: usize = 50;
/// Steps of the long walk on flat ground.
const LONG_FLAT: usize = 200;
/// Steps and seeds of the long walks on plates.
const LONG_PLATES: usize = 30;
const LONG_SEEDS: std::ops::Range<u64> = 0..3;
/// Steps of the longest walk on plates (seed 0, every variant).
const LONGEST_PLATES: usize = 100;
/// Worker threads (CI has two cores).
const THREADS: usize = 2;
/// The external forces walked on flat ground: (label in the file, flags).
const DISTURBANCES: [(&str, &[&str]); 7] = [
    (
        "push=forward:0.3@step3:0.5",
        &["--push", "forward:0.3@step3:0.5"],
    ),
    (
        "push=backward:0.3@step3:0.5",
        &["--push", "backward:0.3@step3:0.5"],
    ),
    (
        "push=inward:0.15@step3:0.5",
        &["--push", "inward:0.15@step3:0.5"],
    ),
    (
        "push=outward:0.15@step3:0.5",
        &["--push", "outward:0.15@step3:0.5"],
    ),
    (
        "force=50:0+off",
        &[
            "--external-force",
            "50,0",
            "--set",
            "force_compensation.enabled=false",
        ],
    ),
    (
        "force=50:0+known",
        &["--external-force", "50,0", "--compensate", "known"],
    ),
    ("force=50:0+estimated", &["--external-force", "50,0"]),
];

/// One walk: terrain, seed, amplitude, configuration (`default` or a file of
/// `configs/walk/` by its stem) and variant as written in the file.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
struct Case {
    terrain: &'static str,
    seed: u64,
    amplitude: &'static str,
    config: &'static str,
    variant: &'static str,
    steps: usize,
    /// Label of the external force (`none`, or one of [`DISTURBANCES`]).
    disturbance: &'static str,
}

impl Case {
    fn key(&self) -> String {
        format!(
            "{},{},{},{},{},{},{}",
            self.terrain,
            self.seed,
            self.amplitude,
            self.config,
            self.variant,
            self.steps,
            self.disturbance
        )
    }

    fn describe(&self) -> String {
        format!(
            "terrain {} seed {} amplitude {} config {} variant {} steps {} disturbance {}",
            self.terrain,
            self.seed,
            self.amplitude,
            self.config,
            self.variant,
            self.steps,
            self.disturbance
        )
    }

    /// Walks this case; returns (outcome, steps completed).
    fn run(&self) -> (String, usize) {
        let seed = self.seed.to_string();
        let steps = self.steps.to_string();
        let mut args = vec![
            "sim",
            "--terrain",
            self.terrain,
            "--seed",
            &seed,
            "--amplitude",
            self.amplitude,
            "--steps",
            &steps,
        ];
        let flags = VARIANTS
            .iter()
            .chain([&NO_TIME_SHIFT])
            .find(|(v, _)| *v == self.variant)
            .unwrap()
            .1;
        args.extend_from_slice(flags);
        let file = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join(format!("../../configs/walk/{}.toml", self.config));
        let file = file.to_str().unwrap().to_owned();
        if self.config != "default" {
            args.extend_from_slice(&["--config", &file]);
        }
        if let Some((_, forces)) = DISTURBANCES.iter().find(|(d, _)| *d == self.disturbance) {
            args.extend_from_slice(forces);
        }
        let cli = Cli::try_parse_from(&args).unwrap();
        let spec = sim::cmd::walk::spec(&cli.walk).unwrap();
        assert_eq!(spec.variant.name(), self.variant);
        let result = run(&spec, &mut NoObserver, &AtomicBool::new(false))
            .unwrap_or_else(|e| panic!("{}: {e}", self.describe()));
        (result.outcome.name().to_owned(), result.steps_completed)
    }
}

fn cases() -> Vec<Case> {
    let flat = |config, variant, steps| Case {
        terrain: "flat",
        seed: 0,
        amplitude: "0",
        config,
        variant,
        steps,
        disturbance: "none",
    };
    let plates = |seed, amplitude, config, variant, steps| Case {
        terrain: "random",
        seed,
        amplitude,
        config,
        variant,
        steps,
        disturbance: "none",
    };
    let names = VARIANTS.map(|(v, _)| v);
    let mut cases: Vec<Case> = names.iter().map(|&v| flat("default", v, 10)).collect();
    for seed in SEEDS {
        cases.extend(
            names
                .iter()
                .map(|&v| plates(seed, AMPLITUDE, "default", v, 10)),
        );
    }
    cases.extend(names.iter().map(|&v| flat("default", v, LONG_FLAT)));
    for seed in LONG_SEEDS {
        cases.extend(
            names[..2]
                .iter()
                .map(|&v| plates(seed, AMPLITUDE, "default", v, LONG_PLATES)),
        );
    }
    cases.extend(
        names
            .iter()
            .map(|&v| plates(0, AMPLITUDE, "default", v, LONGEST_PLATES)),
    );
    // The stabilised loop, the paper's loops and the Fig. 18 baseline.
    cases.extend(names.iter().map(|&v| flat("stabilised", v, 10)));
    let paper = [names[0], NO_TIME_SHIFT.0];
    cases.extend(paper.iter().map(|&v| flat("plain-inverse", v, 10)));
    cases.push(flat("plain-inverse", names[0], PAPER_FLAT));
    for seed in PAPER_SEEDS {
        for config in [
            "plain-inverse",
            "paper",
            "paper-plain-inverse",
            "stabilised",
        ] {
            cases.extend(
                paper
                    .iter()
                    .map(|&v| plates(seed, AMPLITUDE, config, v, 10)),
            );
        }
        cases.push(plates(seed, HARD, "default", names[0], 10));
    }
    for (disturbance, _) in DISTURBANCES {
        cases.extend(names.iter().map(|&v| Case {
            disturbance,
            ..flat("default", v, 10)
        }));
    }
    cases
}

fn expected_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/regression/expected.csv")
}

/// Runs every case on [`THREADS`] threads; results in case order.
fn run_all(cases: &[Case]) -> Vec<(String, usize)> {
    let next = AtomicUsize::new(0);
    let results = Mutex::new(vec![None; cases.len()]);
    std::thread::scope(|scope| {
        for _ in 0..THREADS {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, Ordering::Relaxed);
                let Some(case) = cases.get(i) else { break };
                let r = case.run();
                results.lock().unwrap()[i] = Some(r);
            });
        }
    });
    results
        .into_inner()
        .unwrap()
        .into_iter()
        .map(|r| r.expect("every case ran"))
        .collect()
}

fn write_expected(cases: &[Case], results: &[(String, usize)]) {
    let mut text = String::from(
        "# Expected walk outcomes of tests/regression.rs.\n\
         # Regenerate after an intended controller change with\n\
         #   UPDATE_EXPECTED=1 cargo test --release -p sim --test regression\n",
    );
    text.push_str(HEADER);
    text.push('\n');
    for (case, (outcome, steps)) in cases.iter().zip(results) {
        text.push_str(&format!("{},{outcome},{steps}\n", case.key()));
    }
    std::fs::write(expected_path(), text).unwrap();
}

/// The expectations by case key: (outcome, steps completed).
fn read_expected() -> BTreeMap<String, (String, usize)> {
    let text = std::fs::read_to_string(expected_path()).unwrap_or_else(|e| {
        panic!(
            "{}: {e} (generate it with UPDATE_EXPECTED=1)",
            expected_path().display()
        )
    });
    let mut lines = text.lines().filter(|l| !l.starts_with('#'));
    assert_eq!(lines.next(), Some(HEADER), "header of expected.csv");
    lines
        .map(|line| {
            let fields: Vec<&str> = line.split(',').collect();
            assert_eq!(fields.len(), 9, "bad line in expected.csv: {line}");
            let steps = fields[8]
                .parse()
                .unwrap_or_else(|e| panic!("bad steps in {line}: {e}"));
            (fields[..7].join(","), (fields[7].to_owned(), steps))
        })
        .collect()
}

#[test]
fn walk_outcomes_match_the_expectations() {
    let cases = cases();
    let results = run_all(&cases);
    if std::env::var_os("UPDATE_EXPECTED").is_some_and(|v| v == "1") {
        write_expected(&cases, &results);
        return;
    }
    let mut expected = read_expected();
    let mut mismatches = Vec::new();
    for (case, got) in cases.iter().zip(&results) {
        match expected.remove(&case.key()) {
            None => mismatches.push(format!("{}: no expectation", case.describe())),
            Some(want) if want != *got => mismatches.push(format!(
                "{}: expected {} after {} steps, got {} after {} steps",
                case.describe(),
                want.0,
                want.1,
                got.0,
                got.1
            )),
            Some(_) => {}
        }
    }
    for key in expected.keys() {
        mismatches.push(format!("{key}: expected but not in the case list"));
    }
    assert!(
        mismatches.is_empty(),
        "{} of {} walks changed:\n{}",
        mismatches.len(),
        cases.len(),
        mismatches.join("\n")
    );
}
