//! Offline runs of the paper's figures (Fig. 5, 7, 9a, 9b, 10, 12): sanity numbers.
#![forbid(unsafe_code)]

mod common;

use zmp_core::{run, AuxSignal, InverseMode, OfflineConfig, OfflineRun, PreviewParams};

const POLES: [f64; 3] = [0.95, 0.951, 0.0];

fn config(aux: AuxSignal, inverse: InverseMode) -> OfflineConfig {
    OfflineConfig {
        params: PreviewParams::default(),
        plan: common::fig5_plan(),
        duration: 5.0,
        aux,
        inverse,
    }
}

fn step_aux() -> AuxSignal {
    AuxSignal::Step {
        start: 1.0,
        end: 1.3,
        magnitude: -0.05,
    }
}

fn report(name: &str, r: &OfflineRun) {
    println!(
        "{name}: max_abs_com {:.6} max_zmp_error_after {:.6e} finish {:?} shift {:?} resets {} failures {}",
        r.max_abs_com,
        r.max_zmp_error_after,
        r.finish_time,
        r.time_shift,
        r.resets,
        r.tau_adjust_failures
    );
}

/// `p[k+1] - pref(tau[k+1])` for the samples `k` with `paux` active (one-sample delay).
fn realised(r: &OfflineRun) -> Vec<(f64, f64, f64)> {
    r.samples
        .windows(2)
        .filter(|w| w[0].t >= 1.0 && w[0].t < 1.3)
        .map(|w| (w[0].t, w[0].paux, w[1].p - w[1].pref))
        .collect()
}

#[test]
fn fig5_tracks_the_reference_within_millimetres() {
    let r = run(&config(AuxSignal::None, InverseMode::None)).unwrap();
    report("fig5", &r);
    let max_err = r
        .samples
        .iter()
        .map(|s| (s.p - s.pref).abs())
        .fold(0.0, f64::max);
    println!("fig5: max |p - pref| = {max_err:.6e}");
    assert!(max_err < 0.010);
    assert_eq!(r.samples.len(), 1001);
    assert!(r.time_shift.unwrap().abs() <= 0.005 + 1e-12);
    // The CoM ends near the final ZMP.
    assert!((r.samples.last().unwrap().com - 0.6).abs() < 0.01);
}

#[test]
fn fig7_plain_inverse_realises_paux_but_the_com_diverges() {
    let r = run(&config(step_aux(), InverseMode::Plain)).unwrap();
    report("fig7", &r);
    let first_past = r.samples.iter().find(|s| s.com.abs() > 1.0).map(|s| s.t);
    println!("fig7: CoM passes 1 m at {first_past:?}");
    assert!(r.max_abs_com > 1.0);
    for (_, paux, got) in realised(&r) {
        assert!((got - paux).abs() < 0.005, "{got} vs {paux}");
    }
}

#[test]
fn fig9a_stabilised_inverse_realises_little_of_a_constant_paux() {
    let r = run(&config(
        step_aux(),
        InverseMode::Stabilized { poles: POLES },
    ))
    .unwrap();
    report("fig9a", &r);
    let rs = realised(&r);
    let fraction = rs.iter().map(|(_, paux, got)| got / paux).sum::<f64>() / rs.len() as f64;
    let (first, last) = (rs[0].2 / rs[0].1, rs[rs.len() - 1].2 / rs[rs.len() - 1].1);
    // DC gain paux -> p: z^-1 det(zI - A1) / phi(z) at z = 1 (the inverse keeps G's numerator).
    let w = (9.8f64 / 0.8).sqrt() * 0.005;
    let dc = (1.0 - w.exp()) * (1.0 - (-w).exp()) / ((1.0 - 0.95) * (1.0 - 0.951));
    println!(
        "fig9a: realised fraction first {first:.4}, window mean {fraction:.4}, last {last:.4}, DC gain {dc:.4}"
    );
    assert!(r.max_abs_com < 1.0);
    assert!((first - 1.0).abs() < 0.1);
    assert!((dc + 0.125).abs() < 0.002);
    assert!(last < 0.0 && last > -0.2);
}

#[test]
fn fig9b_stabilised_inverse_realises_a_fast_sine() {
    let aux = AuxSignal::Sine {
        start: 1.0,
        end: 1.3,
        amplitude: 0.05,
        frequency: 50.0,
    };
    let r = run(&config(aux, InverseMode::Stabilized { poles: POLES })).unwrap();
    report("fig9b", &r);
    // Least-squares fit got = a sin(50 t) + b cos(50 t) + c over the aux window.
    let rs = realised(&r);
    let rows: Vec<[f64; 3]> = rs
        .iter()
        .map(|(t, _, _)| [(50.0 * t).sin(), (50.0 * t).cos(), 1.0])
        .collect();
    let mut ata = nalgebra::Matrix3::<f64>::zeros();
    let mut atb = nalgebra::Vector3::<f64>::zeros();
    for (row, (_, _, got)) in rows.iter().zip(&rs) {
        let v = nalgebra::Vector3::from_column_slice(row);
        ata += v * v.transpose();
        atb += v * *got;
    }
    let x = ata.lu().solve(&atb).unwrap();
    let ratio = x[0].hypot(x[1]) / 0.05;
    let phase = x[1].atan2(x[0]);
    println!(
        "fig9b: amplitude ratio {ratio:.4}, phase {phase:.4} rad, offset {:.5}",
        x[2]
    );
    assert!(r.max_abs_com < 1.0);
    assert!((ratio - 1.0).abs() < 0.2);
}

#[test]
fn fig10_reset_without_tau_adjust_gives_a_large_zmp_error() {
    let inverse = InverseMode::Reset {
        reset_at: 1.3,
        poles: None,
    };
    let r = run(&config(step_aux(), inverse)).unwrap();
    report("fig10", &r);
    assert_eq!(r.resets, 1);
    assert!(r.max_abs_com < 1.0);
    assert!(r.max_zmp_error_after > 0.1);
}

#[test]
fn fig12_tau_adjust_keeps_the_error_small_and_finishes_early() {
    let inverse = InverseMode::Tau {
        reset_at: 1.3,
        poles: None,
        window: 1.0,
    };
    let r = run(&config(step_aux(), inverse)).unwrap();
    report("fig12", &r);
    let jump = r
        .samples
        .windows(2)
        .find(|w| w[1].t >= 1.3)
        .map(|w| (w[0].tau, w[1].tau))
        .unwrap();
    println!(
        "fig12: tau jumps {:.4} -> {:.4} at the reset",
        jump.0, jump.1
    );
    assert_eq!(r.resets, 1);
    assert_eq!(r.tau_adjust_failures, 0);
    assert!(r.time_shift.unwrap() > 0.0);
    // The ZMP cannot jump back from pref + paux while u is continuous (p[k+1] - p[k] is
    // c b = dt times a continuous u): the error decays with the closed loop's 0.9827 poles.
    let late = r
        .samples
        .iter()
        .filter(|s| s.t >= 2.3)
        .map(|s| (s.p - s.pref).abs())
        .fold(0.0, f64::max);
    println!("fig12: max |p - pref(tau)| from 2.3 s: {late:.6e}");
    assert!(r.max_zmp_error_after < 0.05);
    assert!(late < 0.010);
    // u stays continuous across the reset: u[k] = uref[k] + uaux[k].
    let w = r.samples.windows(2).find(|w| w[1].t >= 1.3).unwrap();
    let (u0, u1) = (w[0].uref + w[0].uaux, w[1].uref + w[1].uaux);
    assert!((u0 - u1).abs() <= 1e-9 * u0.abs().max(1.0));
}
