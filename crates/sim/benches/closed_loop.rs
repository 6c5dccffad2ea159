//! Speed of the closed loop against bare physics, side by side in one group on the flat scene,
//! all reported as physics steps per second:
//! - `bare`: the robot from the `half_sitting` keyframe with its servo targets held, stepped
//!   with `Data::step` for as many steps as the walk below takes;
//! - `replay`: the servo targets the walk below commanded, recorded once and replayed through
//!   `Data::step` (the same physics as the walk, without controller, IK and sensing);
//! - `closed_loop`: a whole 2-step walk through `PreparedWalk::run` (controller, IK and physics every
//!   5 ms, setup and settling included) without an observer;
//! - `closed_loop_mcap`: the same walk writing its MCAP run log to a temporary file;
//! - `closed_loop_force`: the same walk with a sustained external force of 30 N applied at the
//!   waist every physics step (each step split around the force, docs/external-force.md) and
//!   the estimated force fed into `paux` (Section II.A).
//!
//! Times are the benchmark thread's CPU time (`CLOCK_THREAD_CPUTIME_ID`), not wall time, so
//! that other processes on a shared machine distort the comparison less; the preparation of
//! each iteration (a fresh `Data`) is not timed. Everything here runs on that one thread
//! (the MCAP compressor too); the time the log waits for the disk is not counted.
//!
//! After the group, a paired run alternates bare and closed-loop walks and prints the median of
//! the per-pair speed ratios, which drifting machine speed distorts least; then the same for the
//! walk with the external force.
//!
//! `cargo bench -p sim --bench closed_loop`; the ratio closed_loop / bare is the speed
//! requirement (at least 85 %), closed_loop / replay the share of the controller alone (bare
//! stepping of a robot standing still is cheaper physics than a walk), closed_loop_mcap /
//! closed_loop the logging overhead.
#![forbid(unsafe_code)]

use std::hint::black_box;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use clap::Parser;
use criterion::{criterion_group, Criterion, Throughput};
use mujoco::Data;
use nix::time::{clock_gettime, ClockId};
use sim::cmd::cli::Cli;
use sim::log::mcap_writer::LogOutputs;
use sim::log::walk_log::WalkLog;
use sim::run::walk::{
    prepare, CycleRecord, NoObserver, ObserverError, PreparedWalk, WalkEvent, WalkObserver,
};
use sim::world::robot::RobotIndex;

/// Records the servo targets of every control cycle.
#[derive(Default)]
struct CtrlRecorder(Vec<Vec<f64>>);

impl WalkObserver for CtrlRecorder {
    fn cycle(&mut self, data: &Data, _: &CycleRecord) -> Result<(), ObserverError> {
        self.0.push(data.ctrl().to_vec());
        Ok(())
    }
    fn event(&mut self, _: f64, _: &WalkEvent) -> Result<(), ObserverError> {
        Ok(())
    }
}

fn walk_setup() -> PreparedWalk {
    walk_with(&[])
}

/// The bench's 2-step walk with the extra flags `extra`.
fn walk_with(extra: &[&str]) -> PreparedWalk {
    let mut args = vec!["sim", "--terrain", "flat", "--steps", "2"];
    args.extend_from_slice(extra);
    let cli = Cli::try_parse_from(args).unwrap();
    prepare(&sim::cmd::walk::spec(&cli.walk).unwrap()).unwrap()
}

/// The flags of the walk with an external force applied and estimated.
const FORCE: [&str; 4] = ["--external-force", "30,0", "--compensate", "estimated"];

/// The robot in the `half_sitting` keyframe with its servo targets.
fn half_sitting(s: &PreparedWalk, robot: &RobotIndex) -> Data {
    let mut data = Data::new(&s.model);
    data.reset_keyframe(robot.half_sitting_key).unwrap();
    for (i, act) in robot.actuator.iter().enumerate() {
        data.ctrl_mut()[*act] = robot.half_sitting[i];
    }
    data
}

/// CPU time of the calling thread.
fn cpu_now() -> Duration {
    Duration::from(clock_gettime(ClockId::CLOCK_THREAD_CPUTIME_ID).unwrap())
}

/// Total CPU time of `iters` runs of `routine`, each on a fresh, untimed `prepare()`.
fn cpu_time<T, R>(
    iters: u64,
    mut prepare: impl FnMut() -> T,
    mut routine: impl FnMut(T) -> R,
) -> Duration {
    let mut total = Duration::ZERO;
    for _ in 0..iters {
        let input = prepare();
        let start = cpu_now();
        black_box(routine(input));
        total += cpu_now() - start;
    }
    total
}

fn closed_loop(c: &mut Criterion) {
    let s = walk_setup();
    let stop = AtomicBool::new(false);
    let mut recorder = CtrlRecorder::default();
    let steps = s.run(&mut recorder, &stop).unwrap().physics_steps;
    let ctrl = recorder.0;
    let robot = RobotIndex::new(&s.model).unwrap();
    let substeps = (s.config.preview.dt / s.model.timestep()).round() as u64;
    // The walk settles, then steps after every cycle but the last.
    let settle = steps - substeps * (ctrl.len() as u64 - 1);
    let dir = tempfile::tempdir().unwrap();
    let log_path = dir.path().join("bench.mcap");

    let mut group = c.benchmark_group("flat_scene");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(6))
        .throughput(Throughput::Elements(steps));
    group.bench_function("bare", |b| {
        b.iter_custom(|iters| {
            cpu_time(
                iters,
                || half_sitting(&s, &robot),
                |mut data| {
                    for _ in 0..steps {
                        data.step();
                    }
                    data.time()
                },
            )
        })
    });
    group.bench_function("replay", |b| {
        b.iter_custom(|iters| {
            cpu_time(
                iters,
                || half_sitting(&s, &robot),
                |mut data| {
                    for _ in 0..settle {
                        data.step();
                    }
                    for (k, c) in ctrl.iter().enumerate() {
                        data.ctrl_mut().copy_from_slice(c);
                        if k + 1 < ctrl.len() {
                            for _ in 0..substeps {
                                data.step();
                            }
                        }
                    }
                    data.time()
                },
            )
        })
    });
    group.bench_function("closed_loop", |b| {
        b.iter_custom(|iters| {
            cpu_time(
                iters,
                || (),
                |()| {
                    let r = s.run(&mut NoObserver, &stop).unwrap();
                    assert_eq!(r.physics_steps, steps);
                    r
                },
            )
        })
    });
    group.bench_function("closed_loop_mcap", |b| {
        b.iter_custom(|iters| {
            cpu_time(
                iters,
                || (),
                |()| {
                    let mut log = WalkLog::create(LogOutputs::mcap(&log_path), &s).unwrap();
                    let r = s.run(&mut log, &stop).unwrap();
                    log.finish::<std::convert::Infallible>(Ok(&r)).unwrap();
                    assert_eq!(r.physics_steps, steps);
                    r
                },
            )
        })
    });
    let forced = walk_with(&FORCE);
    let forced_steps = forced.run(&mut NoObserver, &stop).unwrap().physics_steps;
    group.throughput(Throughput::Elements(forced_steps));
    group.bench_function("closed_loop_force", |b| {
        b.iter_custom(|iters| {
            cpu_time(
                iters,
                || (),
                |()| {
                    let r = forced.run(&mut NoObserver, &stop).unwrap();
                    assert_eq!(r.physics_steps, forced_steps);
                    r
                },
            )
        })
    });
    group.finish();
}

/// Bare stepping and the closed loop measured in alternation, pair after pair, so that a
/// machine whose speed drifts (shared cores) affects both alike; prints the medians and the
/// median of the per-pair ratios closed_loop / bare in physics steps per second.
fn paired_ratio(label: &str, s: PreparedWalk) {
    const PAIRS: usize = 21;
    let robot = RobotIndex::new(&s.model).unwrap();
    let stop = AtomicBool::new(false);
    let steps = s.run(&mut NoObserver, &stop).unwrap().physics_steps;
    let mut bare = Vec::with_capacity(PAIRS);
    let mut closed = Vec::with_capacity(PAIRS);
    for _ in 0..PAIRS {
        bare.push(cpu_time(
            1,
            || half_sitting(&s, &robot),
            |mut data| {
                for _ in 0..steps {
                    data.step();
                }
                data.time()
            },
        ));
        closed.push(cpu_time(
            1,
            || (),
            |()| s.run(&mut NoObserver, &stop).unwrap(),
        ));
    }
    let mut ratios: Vec<f64> = bare
        .iter()
        .zip(&closed)
        .map(|(b, c)| b.as_secs_f64() / c.as_secs_f64())
        .collect();
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let mut bare_s: Vec<f64> = bare.iter().map(Duration::as_secs_f64).collect();
    let mut closed_s: Vec<f64> = closed.iter().map(Duration::as_secs_f64).collect();
    println!(
        "paired, {label} ({PAIRS} pairs, {steps} physics steps each): bare median {:.1} ms, \
         closed loop median {:.1} ms, closed-loop speed / bare speed: median of pair ratios \
         {:.3}",
        1e3 * median(&mut bare_s),
        1e3 * median(&mut closed_s),
        median(&mut ratios)
    );
}

criterion_group!(benches, closed_loop);

fn main() {
    benches();
    paired_ratio("walk", walk_setup());
    paired_ratio(
        "walk with a 30 N force applied and estimated",
        walk_with(&FORCE),
    );
    Criterion::default().configure_from_args().final_summary();
}
