//! Speed of the closed loop against bare physics, side by side in one group on the flat scene,
//! all reported as physics steps per second:
//! - `bare`: the robot from the `half_sitting` keyframe with its servo targets held, stepped
//!   with `Data::step` for as many steps as the walk below takes;
//! - `closed_loop`: a whole 2-step walk through `run_walk` (controller, IK and physics every
//!   5 ms, setup and settling included) without an observer;
//! - `closed_loop_mcap`: the same walk writing its MCAP run log to a temporary file.
//!
//! `cargo bench -p sim --bench closed_loop`; the ratio closed_loop / bare is the speed
//! requirement (at least 85 %), closed_loop_mcap / closed_loop the logging overhead.

use std::hint::black_box;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use clap::Parser;
use criterion::{criterion_group, criterion_main, BatchSize, Criterion, Throughput};
use mujoco::Data;
use sim::cli::Cli;
use sim::robot::RobotIndex;
use sim::walk::{run_walk, NoObserver};
use sim::walk_cmd::{setup, WalkSetup};
use sim::walk_log::WalkLog;

fn walk_setup() -> WalkSetup {
    let cli = Cli::try_parse_from(["sim", "--terrain", "flat", "--steps", "2"]).unwrap();
    setup(&cli.walk).unwrap()
}

fn closed_loop(c: &mut Criterion) {
    let s = walk_setup();
    let stop = AtomicBool::new(false);
    let steps = run_walk(&s.model, s.config.clone(), &mut NoObserver, &stop)
        .unwrap()
        .physics_steps;
    let robot = RobotIndex::new(&s.model).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let log_path = dir.path().join("bench.mcap");

    let mut group = c.benchmark_group("flat_scene");
    group
        .sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(5))
        .throughput(Throughput::Elements(steps));
    group.bench_function("bare", |b| {
        b.iter_batched_ref(
            || {
                let mut data = Data::new(&s.model);
                data.reset_keyframe(robot.half_sitting_key).unwrap();
                for (i, act) in robot.actuator.iter().enumerate() {
                    data.ctrl_mut()[*act] = robot.half_sitting[i];
                }
                data
            },
            |data| {
                for _ in 0..steps {
                    data.step();
                }
                black_box(data.time())
            },
            BatchSize::PerIteration,
        )
    });
    group.bench_function("closed_loop", |b| {
        b.iter(|| {
            let r = run_walk(&s.model, s.config.clone(), &mut NoObserver, &stop).unwrap();
            assert_eq!(r.physics_steps, steps);
            black_box(r)
        })
    });
    group.bench_function("closed_loop_mcap", |b| {
        b.iter(|| {
            let mut log = WalkLog::create(&log_path, &s.model, &s.terrain).unwrap();
            let r = run_walk(&s.model, s.config.clone(), &mut log, &stop).unwrap();
            log.finish().unwrap();
            assert_eq!(r.physics_steps, steps);
            black_box(r)
        })
    });
    group.finish();
}

criterion_group!(benches, closed_loop);
criterion_main!(benches);
