//! Per-cycle cost of the pattern generator: (a) one two-axis control cycle, (b) one virtual-time
//! search over a 1 s window, (c) a naive baseline that rebuilds the previewed reference in a
//! fresh `Vec` every cycle.
#![forbid(unsafe_code)]

use std::hint::black_box;
use std::time::Duration;

use criterion::{criterion_group, criterion_main, Criterion};
use zmp_core::{
    preview_input, AxisGenerator, CartState, InverseSystem, PreviewGains, PreviewParams,
    ReferenceTrack, StepPlan, TauOutcome, TauSearch,
};

/// |uaux| above which the controller would reset and adjust tau.
const UAUX_THRESHOLD: f64 = 50.0;

fn tracks() -> (ReferenceTrack, ReferenceTrack) {
    // The timing of the paper's Fig. 5, with eight steps.
    let plan = StepPlan {
        start: 0.8,
        single_support: 0.7,
        double_support: 0.1,
        step_length: 0.3,
        steps: 8,
    };
    let x = ReferenceTrack::from_fn(0.005, 10.0, |t| plan.sagittal(t)).unwrap();
    let y = ReferenceTrack::from_fn(0.005, 10.0, |t| {
        if t < plan.start {
            0.0
        } else if (((t - plan.start) / 0.8) as usize).is_multiple_of(2) {
            0.1
        } else {
            -0.1
        }
    })
    .unwrap();
    (x, y)
}

fn bench(c: &mut Criterion) {
    let gains = PreviewGains::new(&PreviewParams::default()).unwrap();
    let (track_x, track_y) = tracks();
    let poles = [0.95, 0.951, 0.0];
    let mut gen = [
        AxisGenerator::new(&gains, CartState::default()),
        AxisGenerator::new(&gains, CartState::default()),
    ];
    let mut inv = [
        InverseSystem::stabilized(&gains, poles).unwrap(),
        InverseSystem::stabilized(&gains, poles).unwrap(),
    ];
    let tracks = [&track_x, &track_y];
    let search = TauSearch {
        window: 1.0,
        backward: 0.0,
    };
    let mut group = c.benchmark_group("zmp-core");
    group
        .measurement_time(Duration::from_secs(3))
        .warm_up_time(Duration::from_millis(500))
        .sample_size(30);

    let mut k = 0usize;
    group.bench_function("two_axis_cycle", |b| {
        b.iter(|| {
            let tau = (k % 1000) as f64 * 0.005 + 0.0013;
            k += 1;
            let mut reset = false;
            for axis in 0..2 {
                let uref = preview_input(&gains, tracks[axis], black_box(tau));
                let uaux = inv[axis].step(black_box(0.001));
                reset |= uaux.abs() > UAUX_THRESHOLD;
                gen[axis].step(uref + uaux);
            }
            black_box((reset, gen[0].state(), gen[1].state()))
        })
    });

    let target = preview_input(&gains, &track_x, 2.0);
    group.bench_function("tau_search_1s", |b| {
        b.iter(|| search.find(&gains, &track_x, black_box(1.3), black_box(target)))
    });
    assert!(matches!(
        search.find(&gains, &track_x, 1.3, target),
        TauOutcome::Found(_)
    ));
    let no_root = preview_input(&gains, &track_x, 0.0) - 1.0;
    group.bench_function("tau_search_1s_no_root", |b| {
        b.iter(|| search.find(&gains, &track_x, black_box(1.3), black_box(no_root)))
    });

    let dt = gains.params().dt;
    let mut k = 0usize;
    group.bench_function("naive_two_axis_cycle", |b| {
        b.iter(|| {
            let tau = (k % 1000) as f64 * 0.005 + 0.0013;
            k += 1;
            let mut reset = false;
            for axis in 0..2 {
                let window: Vec<f64> = (1..=gains.f().len())
                    .map(|j| tracks[axis].value(black_box(tau) + j as f64 * dt))
                    .collect();
                let uref: f64 = gains
                    .f()
                    .iter()
                    .zip(&window)
                    .map(|(f, p)| f * p)
                    .sum::<f64>()
                    + gains.f_tail() * window[window.len() - 1];
                let uaux = inv[axis].step(black_box(0.001));
                reset |= uaux.abs() > UAUX_THRESHOLD;
                gen[axis].step(uref + uaux);
            }
            black_box((reset, gen[0].state(), gen[1].state()))
        })
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
