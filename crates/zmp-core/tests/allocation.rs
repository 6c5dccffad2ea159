//! The per-cycle calls allocate nothing (counted by a global allocator in this test binary).
#![forbid(unsafe_code)]

mod common;

use zmp_core::{
    preview_input, AxisGenerator, BipedPattern, CartState, InverseSystem, PreviewGains,
    PreviewParams, ReferenceTrack, TauSearch,
};

// dhat's counting allocator (no `unsafe` of ours); one test per binary, as dhat requires.
#[global_allocator]
static ALLOC: dhat::Alloc = dhat::Alloc;

fn main() {
    control_cycle_calls_do_not_allocate();
    println!("control_cycle_calls_do_not_allocate: ok");
}

fn control_cycle_calls_do_not_allocate() {
    let gains = PreviewGains::new(&PreviewParams::default()).unwrap();
    let plan = common::fig5_plan();
    let track = ReferenceTrack::from_fn(0.005, 6.0, |t| plan.sagittal(t)).unwrap();
    let mut gen = AxisGenerator::new(&gains, CartState::default());
    let mut inv = InverseSystem::stabilized(&gains, [0.95, 0.951, 0.0]).unwrap();
    let search = TauSearch {
        window: 1.0,
        backward: 0.0,
    };
    let y_track = ReferenceTrack::from_fn(0.005, 6.0, |t| 0.08 * (t * 4.0).sin()).unwrap();
    let mut biped = BipedPattern::new(
        gains.clone(),
        [track.clone(), y_track],
        [0.0, 0.0],
        zmp_core::AuxConfig {
            inverse: zmp_core::InverseKind::Stabilised([0.95, 0.951, 0.0]),
            reset: Some(zmp_core::ResetPolicy::uaux_threshold(2.0)),
            tau_window: 0.25,
            tau_backward: 0.1,
        },
    )
    .unwrap();
    // The plain inverse with the other policies: every trigger, no-root policy and coupling.
    let policies = [
        zmp_core::ResetPolicy {
            trigger: zmp_core::ResetTrigger::Divergent(0.004),
            time_shift: true,
            no_root: zmp_core::NoRoot::Defer(0.05),
            coupling: zmp_core::Coupling::Joint,
            tolerance: 0.5,
        },
        zmp_core::ResetPolicy {
            trigger: zmp_core::ResetTrigger::Periodic(0.3),
            time_shift: true,
            no_root: zmp_core::NoRoot::Nearest,
            coupling: zmp_core::Coupling::ShiftOutput,
            tolerance: 0.0,
        },
        zmp_core::ResetPolicy {
            trigger: zmp_core::ResetTrigger::UauxState(0.5),
            time_shift: false,
            no_root: zmp_core::NoRoot::InPlace,
            coupling: zmp_core::Coupling::ShiftOutput,
            tolerance: 0.0,
        },
    ];
    let mut plain: Vec<BipedPattern> = policies
        .iter()
        .map(|&policy| {
            BipedPattern::new(
                gains.clone(),
                biped.tracks().clone(),
                [0.0, 0.0],
                zmp_core::AuxConfig {
                    inverse: zmp_core::InverseKind::Plain,
                    reset: Some(policy),
                    tau_window: 0.25,
                    tau_backward: 0.1,
                },
            )
            .unwrap()
        })
        .collect();
    let _profiler = dhat::Profiler::builder().testing().build();
    let mut checksum = 0.0;
    let before = dhat::HeapStats::get().total_blocks;
    for k in 0..2000 {
        let tau = k as f64 * 0.005;
        let uref = preview_input(&gains, &track, tau);
        let uaux = inv.step(0.01 * (k as f64 * 0.05).sin());
        gen.step(uref + uaux);
        checksum += track.value(tau) + gen.state().x;
        let cycle = biped.step([0.02 * (k as f64 * 0.1).sin(), 0.01]);
        checksum += cycle.next[0].x + cycle.uaux[1];
        for p in &mut plain {
            let c = p.step([0.02 * (k as f64 * 0.1).sin(), 0.01]);
            checksum += c.next[1].x;
        }
        if k % 100 == 0 {
            inv.reset();
            if let zmp_core::TauOutcome::Found(t) = search.find(&gains, &track, tau, uref + uaux) {
                checksum += t;
            }
        }
    }
    let after = dhat::HeapStats::get().total_blocks;
    assert!(checksum.is_finite());
    assert!(
        biped.resets() > 0,
        "the two-axis pattern reset at least once"
    );
    assert!(plain.iter().all(|p| p.resets() > 0), "every policy reset");
    assert_eq!(after - before, 0, "allocations during the control cycle");
}
