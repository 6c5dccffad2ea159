//! The two-axis pattern with its inverse systems and reset policies (eq. 22-24, 28): each
//! trigger, the time shift on and off, every policy without a root, both couplings.
#![forbid(unsafe_code)]

mod common;

use zmp_core::{
    preview_input, AuxConfig, BipedPattern, Coupling, CycleInput, InverseKind, InverseSystem,
    NoRoot, PreviewGains, PreviewParams, ReferenceTrack, ResetKind, ResetPolicy, ResetTrigger,
    ZmpError,
};

const DT: f64 = 0.005;
const STABILISED: InverseKind = InverseKind::Stabilised([0.95, 0.951, 0.0]);

fn gains() -> PreviewGains {
    PreviewGains::new(&PreviewParams::default()).unwrap()
}

/// The Fig. 5 plan on x and a lateral sway onto each stance foot (+-0.08 m) on y.
fn tracks() -> [ReferenceTrack; 2] {
    let plan = common::fig5_plan();
    let x = ReferenceTrack::from_fn(DT, 6.0, |t| plan.sagittal(t)).unwrap();
    let corners = [
        (0.7, 0.0),
        (0.8, 0.08),
        (1.5, 0.08),
        (1.6, -0.08),
        (2.3, -0.08),
        (2.4, 0.0),
    ];
    let y = ReferenceTrack::from_fn(DT, 6.0, |t| {
        let i = corners
            .iter()
            .position(|c| c.0 > t)
            .unwrap_or(corners.len());
        if i == 0 || i == corners.len() {
            0.0
        } else {
            let ((t0, y0), (t1, y1)) = (corners[i - 1], corners[i]);
            y0 + (y1 - y0) * (t - t0) / (t1 - t0)
        }
    })
    .unwrap();
    [x, y]
}

fn policy(trigger: ResetTrigger) -> ResetPolicy {
    ResetPolicy {
        trigger,
        ..ResetPolicy::uaux_threshold(1.0)
    }
}

fn pattern(inverse: InverseKind, reset: Option<ResetPolicy>) -> BipedPattern {
    let config = AuxConfig {
        inverse,
        reset,
        tau_window: 0.25,
        tau_backward: 0.1,
    };
    BipedPattern::new(gains(), tracks(), [0.0, 0.0], config).unwrap()
}

/// Runs `cycles` cycles with `paux(k)`; returns the resets requested (cycle index, reset).
fn run(
    p: &mut BipedPattern,
    cycles: usize,
    paux: impl Fn(usize) -> [f64; 2],
) -> Vec<(usize, zmp_core::Reset)> {
    let mut out = Vec::new();
    for k in 0..cycles {
        let before = p.tau();
        let c = p.step(paux(k));
        assert_eq!(c.tau, before);
        if let Some(r) = c.reset {
            // tau[k+1] = tau[k] + dt + jump, exactly what the record says.
            assert!((p.tau() - (before + DT + r.tau_jump)).abs() < 1e-12);
            out.push((k, r));
        }
    }
    out
}

#[test]
fn the_plain_inverse_realises_a_sustained_paux_the_stabilised_one_does_not() {
    // Without a reset, the pattern ZMP moves by paux through the plain inverse (and its CoM
    // diverges, Fig. 7); the stabilised inverse keeps about -12 % of it (Fig. 9a).
    let mut free = pattern(STABILISED, None);
    let mut plain = pattern(InverseKind::Plain, None);
    let mut stab = pattern(STABILISED, None);
    let paux = |k: usize| if k >= 100 { [0.02, -0.01] } else { [0.0; 2] };
    let mut stabilised_shift = [0.0; 2];
    for k in 0..260 {
        let f = free.step([0.0; 2]);
        let a = plain.step(paux(k));
        let b = stab.step(paux(k));
        let moved = [0, 1].map(|axis| a.next[axis].p - f.next[axis].p);
        stabilised_shift = [0, 1].map(|axis| b.next[axis].p - f.next[axis].p);
        if k >= 100 {
            for (m, p) in moved.iter().zip(paux(k)) {
                assert!((m - p).abs() < 1e-9, "k {k}");
            }
        }
    }
    for (shift, p) in stabilised_shift.iter().zip(paux(200)) {
        let share = shift / p;
        assert!((-0.2..0.0).contains(&share), "stabilised share {share}");
    }
    assert_eq!(plain.resets(), 0);
    let [x, _] = plain.state();
    assert!(
        (x.x - free.state()[0].x).abs() > 0.05,
        "the plain inverse diverges"
    );
}

#[test]
fn a_shift_of_the_preview_reference_moves_the_pattern_by_it() {
    // A shift held over the horizon moves the pattern's CoM and ZMP by the shift once the
    // preview has taken it up (all gains together weigh a standing state exactly), with the
    // stabilised inverse too; a zero shift is `step` bit for bit, resets included.
    let reset = Some(ResetPolicy::uaux_threshold(1.0));
    let mut free = pattern(STABILISED, reset);
    let mut zero = pattern(STABILISED, reset);
    let mut shifted = pattern(STABILISED, None);
    let mut reference = pattern(STABILISED, None);
    let shift = [-0.069, 0.041];
    let paux = |k: usize| [0.002 * (k as f64 * 0.05).sin(), 0.001];
    for k in 0..800 {
        let f = free.step(paux(k));
        let z = zero.step_with(paux(k), CycleInput::default());
        assert_eq!(f, z, "k {k}");
        let r = reference.step([0.0; 2]);
        let s = shifted.step_with(
            [0.0; 2],
            CycleInput {
                reference_shift: shift,
                ..CycleInput::default()
            },
        );
        if k >= 600 {
            for (axis, want) in shift.iter().enumerate() {
                let (moved, zmp) = (
                    s.next[axis].x - r.next[axis].x,
                    s.next[axis].p - r.next[axis].p,
                );
                assert!((moved - want).abs() < 1e-4, "k {k} axis {axis}: {moved}");
                assert!((zmp - want).abs() < 1e-4, "k {k} axis {axis}: {zmp}");
            }
        }
    }
    assert_eq!(free.resets(), zero.resets());
}

#[test]
fn the_divergent_component_grows_by_the_unstable_pole() {
    let g = gains();
    let mut inv = InverseSystem::plain(&g);
    for _ in 0..20 {
        inv.step(0.01);
    }
    let lambda = ((9.8f64 / 0.8).sqrt() * DT).exp();
    let mut xi = inv.divergent_component();
    assert!(xi.abs() > 1e-5);
    for _ in 0..50 {
        inv.step(0.0);
        let next = inv.divergent_component();
        assert!((next - lambda * xi).abs() <= 1e-12 * next.abs().max(1e-3));
        xi = next;
    }
    // xi = dx + dx'/w + e dp: the capture-point deviation.
    let x = inv.state();
    let w = (9.8f64 / 0.8).sqrt();
    assert!((xi - (x[0] + x[1] / w)).abs() < 1e-2 * xi.abs() + 1e-12 * x[2].abs());
    inv.reset();
    assert_eq!(inv.divergent_component(), 0.0);
}

#[test]
fn the_uaux_trigger_fires_on_the_rising_edge_only() {
    // A constant paux of 3 cm makes |uaux| = d1 paux = 6 at once: one reset at 6 - epsilon,
    // none after while uaux stays above.
    let mut p = pattern(STABILISED, Some(ResetPolicy::uaux_threshold(5.9)));
    let resets = run(
        &mut p,
        400,
        |k| if k >= 250 { [0.03, 0.0] } else { [0.0; 2] },
    );
    assert_eq!(resets.len(), 1, "{resets:?}");
    assert_eq!(resets[0].0, 250);
    assert_eq!(resets[0].1.axis, 0);
}

#[test]
fn the_state_part_trigger_ignores_the_feedthrough() {
    // The same step: |uaux - d1 paux| is 0 at the step and grows with the state.
    let mut p = pattern(STABILISED, Some(policy(ResetTrigger::UauxState(5.9))));
    let resets = run(
        &mut p,
        252,
        |k| if k >= 250 { [0.03, 0.0] } else { [0.0; 2] },
    );
    assert!(resets.is_empty(), "{resets:?}");
    let mut p = pattern(
        InverseKind::Plain,
        Some(policy(ResetTrigger::UauxState(0.5))),
    );
    let resets = run(
        &mut p,
        400,
        |k| if k >= 250 { [0.03, 0.0] } else { [0.0; 2] },
    );
    assert!(!resets.is_empty() && resets[0].0 > 250);
}

#[test]
fn the_divergent_trigger_keeps_the_plain_inverse_bounded() {
    let threshold = 0.004;
    let mut p = pattern(
        InverseKind::Plain,
        Some(ResetPolicy {
            no_root: NoRoot::Nearest,
            coupling: Coupling::Joint,
            ..policy(ResetTrigger::Divergent(threshold))
        }),
    );
    let paux = |k: usize| [0.01 * (k as f64 * 0.02).sin(), 0.005];
    let mut resets = 0;
    for k in 0..1000 {
        let c = p.step(paux(k));
        let xi = [0, 1].map(|a| p.inverse()[a].divergent_component());
        if let Some(r) = c.reset {
            assert!(r.done() && r.axes == [true, true], "joint resets both axes");
            assert_eq!(xi, [0.0, 0.0]);
            resets += 1;
        }
        // A reset happens as soon as |xi| passes the threshold (one sample of growth above).
        for v in xi {
            assert!(v.abs() <= threshold * 1.05, "k {k}: xi {v}");
        }
    }
    assert!(resets >= 3 && resets == p.resets(), "{resets}");
    for s in p.state() {
        assert!(s.x.abs() < 1.0 && s.x.is_finite());
    }
}

#[test]
fn the_periodic_trigger_resets_each_axis_every_period() {
    // Joint: both axes every 0.2 s (40 cycles).
    let mut p = pattern(
        InverseKind::Plain,
        Some(ResetPolicy {
            coupling: Coupling::Joint,
            no_root: NoRoot::Nearest,
            ..policy(ResetTrigger::Periodic(0.2))
        }),
    );
    let resets = run(&mut p, 200, |_| [0.01, -0.01]);
    let at: Vec<usize> = resets.iter().map(|(k, _)| *k).collect();
    assert_eq!(at, [39, 79, 119, 159, 199]);
    // Shift output: each axis by its own clock; the axis not reset takes the shift.
    let mut p = pattern(
        STABILISED,
        Some(ResetPolicy {
            no_root: NoRoot::InPlace,
            ..policy(ResetTrigger::Periodic(0.2))
        }),
    );
    let resets = run(&mut p, 81, |_| [0.01, -0.01]);
    let axes: Vec<(usize, usize)> = resets
        .iter()
        .filter(|(_, r)| r.done())
        .map(|(k, r)| (*k, r.axis))
        .collect();
    assert_eq!(axes, [(39, 0), (40, 1), (79, 0), (80, 1)]);
}

#[test]
fn without_the_time_shift_the_reset_leaves_tau_and_makes_u_jump() {
    // The Fig. 18 baseline: same resets, virtual time runs on, u jumps by the state part.
    let reset = |time_shift| ResetPolicy {
        time_shift,
        ..policy(ResetTrigger::UauxState(0.5))
    };
    let paux = |k: usize| if k >= 150 { [0.03, 0.0] } else { [0.0; 2] };
    let mut with = pattern(STABILISED, Some(reset(true)));
    let mut without = pattern(STABILISED, Some(reset(false)));
    let a = run(&mut with, 400, paux);
    let b = run(&mut without, 400, paux);
    assert_eq!(a[0].0, b[0].0, "the same trigger");
    assert_eq!(a[0].1.kind, ResetKind::Shifted);
    assert!(a[0].1.u_jump.iter().all(|j| j.abs() < 1e-9));
    let r = b[0].1;
    assert_eq!(r.kind, ResetKind::InPlace);
    assert_eq!((r.tau_jump, r.axes), (0.0, [true, false]));
    assert!(r.u_jump[0].abs() >= 0.5, "u jumps by the state part: {r:?}");
    assert_eq!(without.tau_adjust_failures(), 0);
    assert!((without.tau() - 400.0 * DT).abs() < 1e-9);
}

/// A pattern on a flat reference (gp constant: eq. 28 never has a root for a state part),
/// with a sustained paux on x and `no_root`.
fn no_root_case(no_root: NoRoot) -> (BipedPattern, Vec<(usize, zmp_core::Reset)>) {
    let flat = || ReferenceTrack::from_fn(DT, 6.0, |_| 0.0).unwrap();
    let config = AuxConfig {
        inverse: STABILISED,
        reset: Some(ResetPolicy {
            no_root,
            ..policy(ResetTrigger::UauxState(0.5))
        }),
        tau_window: 0.25,
        tau_backward: 0.1,
    };
    let mut p = BipedPattern::new(gains(), [flat(), flat()], [0.0, 0.0], config).unwrap();
    let resets = run(&mut p, 200, |_| [0.03, 0.0]);
    (p, resets)
}

#[test]
fn each_policy_without_a_root_does_what_it_says() {
    let (p, skip) = no_root_case(NoRoot::Skip);
    assert_eq!(skip.len(), 1);
    assert_eq!(skip[0].1.kind, ResetKind::Skipped);
    assert!(!skip[0].1.done());
    assert_eq!((p.resets(), p.tau_adjust_failures()), (0, 1));

    let (p, in_place) = no_root_case(NoRoot::InPlace);
    assert_eq!(in_place[0].0, skip[0].0);
    let r = in_place[0].1;
    assert_eq!(
        (r.kind, r.axes, r.tau_jump),
        (ResetKind::InPlace, [true, false], 0.0)
    );
    assert_eq!(p.tau_adjust_failures(), in_place.len());
    assert_eq!(p.resets(), in_place.len());

    // gp is constant: every tau of the window is as near; the one nearest tau + dt is kept.
    let (_, nearest) = no_root_case(NoRoot::Nearest);
    let r = nearest[0].1;
    assert_eq!((r.kind, r.tau_jump), (ResetKind::Nearest, 0.0));

    // Deferred every cycle until the deadline of 0.05 s (10 cycles), then as nearest.
    let (p, defer) = no_root_case(NoRoot::Defer(0.05));
    let first = defer[0].0;
    assert_eq!(first, skip[0].0);
    for (i, (k, r)) in defer[..10].iter().enumerate() {
        assert_eq!((*k, r.kind), (first + i, ResetKind::Deferred));
    }
    assert_eq!(
        (defer[10].0, defer[10].1.kind),
        (first + 10, ResetKind::Nearest)
    );
    assert_eq!(
        p.tau_adjust_failures(),
        defer.iter().filter(|(_, r)| r.done()).count()
    );
}

#[test]
fn a_deferred_reset_takes_the_root_once_the_window_has_one() {
    // A plain inverse with a sustained positive paux needs gp to rise at its reset. In single
    // support gp falls slowly as the step approaches, so a window of 0.1 s ahead holds no root
    // until the double-support ramp at 1.5 s enters it: the reset waits for it.
    let [x, _] = tracks();
    let flat = ReferenceTrack::from_fn(DT, 6.0, |_| 0.0).unwrap();
    let config = AuxConfig {
        inverse: InverseKind::Plain,
        reset: Some(ResetPolicy {
            no_root: NoRoot::Defer(1.0),
            ..policy(ResetTrigger::UauxState(0.2))
        }),
        tau_window: 0.1,
        tau_backward: 0.0,
    };
    let mut p = BipedPattern::new(gains(), [x, flat], [0.0, 0.0], config).unwrap();
    let resets = run(
        &mut p,
        320,
        |k| if k >= 200 { [0.01, 0.0] } else { [0.0; 2] },
    );
    let done = resets.iter().position(|(_, r)| r.done()).unwrap();
    assert!(done >= 10, "{resets:?}");
    assert!(resets[..done]
        .iter()
        .all(|(_, r)| r.kind == ResetKind::Deferred));
    let (k, r) = resets[done];
    assert_eq!(r.kind, ResetKind::Shifted);
    assert!(r.u_jump[0].abs() < 1e-9, "an exact root keeps u continuous");
    let tau = k as f64 * DT;
    assert!(
        (1.39..1.5).contains(&tau) && r.tau_jump > 0.0,
        "{tau} {r:?}"
    );
    assert_eq!(p.tau_adjust_failures(), 0);
}

#[test]
fn a_residual_within_the_tolerance_counts_as_a_root() {
    let flat = || ReferenceTrack::from_fn(DT, 6.0, |_| 0.0).unwrap();
    let run_with = |tolerance| {
        let config = AuxConfig {
            inverse: STABILISED,
            reset: Some(ResetPolicy {
                tolerance,
                ..policy(ResetTrigger::UauxState(0.5))
            }),
            tau_window: 0.25,
            tau_backward: 0.1,
        };
        let mut p = BipedPattern::new(gains(), [flat(), flat()], [0.0, 0.0], config).unwrap();
        run(&mut p, 200, |_| [0.03, 0.0])[0].1
    };
    assert_eq!(run_with(0.0).kind, ResetKind::Skipped);
    let r = run_with(10.0);
    assert_eq!(r.kind, ResetKind::Shifted);
    assert!(r.u_jump[0].abs() > 0.5 && r.u_jump[0].abs() <= 10.0);
}

#[test]
fn the_joint_coupling_takes_the_least_squares_tau_of_both_axes() {
    let g = gains();
    let [x, y] = tracks();
    let mut p = pattern(
        InverseKind::Plain,
        Some(ResetPolicy {
            coupling: Coupling::Joint,
            no_root: NoRoot::Nearest,
            ..policy(ResetTrigger::Periodic(0.83))
        }),
    );
    let paux = |k: usize| [0.01 * (k as f64 * 0.03).cos(), -0.008];
    // Recompute the targets of the reset cycle: u - d1 paux = uref + c1 xinv.
    let mut shadow = [InverseSystem::plain(&g), InverseSystem::plain(&g)];
    let mut checked = 0;
    for k in 0..600 {
        let tau = p.tau();
        let c = p.step(paux(k));
        let mut targets = [0.0; 2];
        for a in 0..2 {
            let uaux = shadow[a].step(paux(k)[a]);
            assert!((uaux - c.uaux[a]).abs() < 1e-9);
            targets[a] = c.uref[a] + uaux - shadow[a].d1() * paux(k)[a];
        }
        let Some(r) = c.reset else { continue };
        assert_eq!(r.axes, [true, true]);
        shadow.iter_mut().for_each(InverseSystem::reset);
        // Brute force over the window on a fine grid.
        let cost = |t: f64| {
            (preview_input(&g, &x, t) - targets[0]).powi(2)
                + (preview_input(&g, &y, t) - targets[1]).powi(2)
        };
        let best = (0..=35_000)
            .map(|i| tau - 0.1 + i as f64 * 1e-5)
            .min_by(|a, b| cost(*a).total_cmp(&cost(*b)))
            .unwrap();
        let got = tau + DT + r.tau_jump;
        assert!(cost(got) <= cost(best) + 1e-9, "k {k}: {got} vs {best}");
        for ((track, target), jump) in [&x, &y].iter().zip(targets).zip(r.u_jump) {
            let residual = preview_input(&g, track, got) - target;
            assert!((residual - jump).abs() < 1e-9);
        }
        checked += 1;
    }
    assert!(checked >= 3);
}

#[test]
fn bad_policies_are_rejected_by_name() {
    let cases = [
        (policy(ResetTrigger::Uaux(0.0)), "reset_threshold"),
        (policy(ResetTrigger::Divergent(f64::NAN)), "reset_threshold"),
        (policy(ResetTrigger::Periodic(-1.0)), "reset_period"),
        (
            ResetPolicy {
                no_root: NoRoot::Defer(-0.1),
                ..ResetPolicy::uaux_threshold(1.0)
            },
            "defer_deadline",
        ),
        (
            ResetPolicy {
                tolerance: f64::INFINITY,
                ..ResetPolicy::uaux_threshold(1.0)
            },
            "tau_tolerance",
        ),
    ];
    for (reset, name) in cases {
        let config = AuxConfig {
            inverse: InverseKind::Plain,
            reset: Some(reset),
            tau_window: 0.25,
            tau_backward: 0.0,
        };
        match BipedPattern::new(gains(), tracks(), [0.0, 0.0], config) {
            Err(ZmpError::InvalidParameter { name: got, .. }) => assert_eq!(got, name),
            other => panic!("{name}: {other:?}"),
        }
    }
}

/// The rate of virtual time (`step_with`, beyond eq. 28): at rate 1 a cycle is `step`'s,
/// bit for bit; at rate 0 `tau` is held, the pattern runs on with the preview input of the
/// held `tau` (its state does not jump), and a reset while held does not move `tau` ahead.
#[test]
fn a_held_virtual_time_waits_and_the_pattern_does_not_jump() {
    let at = |rate| CycleInput {
        rate,
        ..CycleInput::default()
    };
    let reset = Some(policy(ResetTrigger::Uaux(1.0)));
    let mut a = pattern(STABILISED, reset);
    let mut b = pattern(STABILISED, reset);
    let paux = |k: usize| [0.02 * (k as f64 * 0.05).sin(), 0.01];
    for k in 0..300 {
        assert_eq!(a.step(paux(k)), b.step_with(paux(k), at(1.0)));
    }
    let (tau, start) = (b.tau(), b.state());
    for k in 300..340 {
        // The pattern does not jump: the held cycle steps the pattern exactly as a cycle at
        // full rate would (only the next cycle's tau differs).
        let full = b.clone().step_with(paux(k), at(1.0));
        let c = b.step_with(paux(k), at(0.0));
        if c.reset.is_none() {
            assert_eq!(c.next, full.next);
        }
        // The preview input is eq. (25) at the tau of the cycle, never ahead of the held one.
        assert!(c.tau <= tau);
        assert_eq!(c.uref[0], preview_input(&gains(), &b.tracks()[0], c.tau));
        if let Some(r) = c.reset.filter(|r| r.done()) {
            assert!(r.tau_jump <= 0.0, "{r:?}");
        }
    }
    assert_ne!(b.state()[0].x, start[0].x);
    // Half rate: tau advances by dt / 2 in a cycle without a reset.
    let t0 = b.tau();
    if b.step_with([0.0; 2], at(0.5)).reset.is_none() {
        assert!((b.tau() - (t0 + 0.5 * DT)).abs() < 1e-12);
    }
}

/// A requested reset (`CycleInput::reset`) is eq. (24) with eq. (28) by the policy, as if the
/// sagittal trigger had fired; without a reset policy nothing happens.
#[test]
fn a_requested_reset_follows_the_policy() {
    let paux = [0.01, 0.0];
    let ask = CycleInput {
        reset: true,
        ..CycleInput::default()
    };
    let mut p = pattern(STABILISED, Some(policy(ResetTrigger::Uaux(1000.0))));
    for _ in 0..200 {
        assert!(p.step(paux).reset.is_none());
    }
    let r = p.step_with(paux, ask).reset.expect("a reset was requested");
    assert_eq!(r.axis, 0);
    if r.done() {
        assert_eq!(p.resets(), 1);
    }
    let mut none = pattern(STABILISED, None);
    assert!(none.step_with(paux, ask).reset.is_none());
}
