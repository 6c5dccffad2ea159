//! Preview input gp(tau) (eq. 25) and the virtual-time search (eq. 28).
#![forbid(unsafe_code)]

mod common;

use zmp_core::{
    preview_input, AxisGenerator, CartState, PreviewGains, PreviewParams, ReferenceTrack,
    TauOutcome, TauSearch,
};

fn setup() -> (PreviewGains, ReferenceTrack) {
    let gains = PreviewGains::new(&PreviewParams::default()).unwrap();
    let plan = common::fig5_plan();
    let track = ReferenceTrack::from_fn(0.005, 6.0, |t| plan.sagittal(t)).unwrap();
    (gains, track)
}

/// eq. (25) evaluated term by term with the track's interpolation, plus the remainder of the
/// infinite preview on the last previewed value.
fn naive_gp(gains: &PreviewGains, track: &ReferenceTrack, tau: f64) -> f64 {
    let dt = gains.params().dt;
    let n = gains.f().len();
    gains
        .f()
        .iter()
        .enumerate()
        .map(|(j, f)| f * track.value(tau + (j + 1) as f64 * dt))
        .sum::<f64>()
        + gains.f_tail() * track.value(tau + n as f64 * dt)
}

#[test]
fn preview_input_matches_the_term_by_term_sum() {
    let (gains, track) = setup();
    for i in 0..1500 {
        let tau = -0.3 + i as f64 * 0.00437;
        let fast = preview_input(&gains, &track, tau);
        let slow = naive_gp(&gains, &track, tau);
        assert!(
            (fast - slow).abs() <= 1e-11 * slow.abs().max(1.0),
            "tau {tau}: {fast} vs {slow}"
        );
    }
}

/// The pattern of a plan moved by `offset` is the pattern moved by `offset`: the preview input
/// weighs the reference like the state feedback weighs a standing state, so nothing depends on
/// where the origin of the world frame is. Checked for the paper's horizon and a short one,
/// 30 m and 1 km away (a long walk), on the track's grid and between its samples.
#[test]
fn the_pattern_is_the_same_wherever_the_walk_is() {
    let plan = common::fig5_plan();
    for horizon in [320, 100] {
        let gains = PreviewGains::new(&PreviewParams {
            horizon,
            ..PreviewParams::default()
        })
        .unwrap();
        for offset in [30.0, 1000.0] {
            let here = ReferenceTrack::from_fn(0.005, 8.0, |t| plan.sagittal(t)).unwrap();
            let there = ReferenceTrack::from_fn(0.005, 8.0, |t| offset + plan.sagittal(t)).unwrap();
            let start = |x: f64| CartState { x, xd: 0.0, p: x };
            let mut a = AxisGenerator::new(&gains, start(0.0));
            let mut b = AxisGenerator::new(&gains, start(offset));
            let mut worst = 0.0f64;
            for k in 0..1600 {
                // Every third sample between grid points, as after a jump of virtual time.
                let tau = k as f64 * 0.005 + if k % 3 == 0 { 0.0021 } else { 0.0 };
                a.step(preview_input(&gains, &here, tau));
                b.step(preview_input(&gains, &there, tau));
                let (sa, sb) = (a.state(), b.state());
                worst = worst
                    .max((sb.x - offset - sa.x).abs())
                    .max((sb.p - offset - sa.p).abs())
                    .max((sb.xd - sa.xd).abs());
            }
            assert!(
                worst < 1e-9 * offset,
                "N = {horizon}, {offset} m away: the pattern differs by {worst} m"
            );
        }
    }
}

#[test]
fn reference_track_interpolates_and_holds() {
    let track = ReferenceTrack::from_samples(0.5, vec![1.0, 3.0, 2.0]).unwrap();
    assert_eq!(track.value(-1.0), 1.0);
    assert_eq!(track.value(0.25), 2.0);
    assert_eq!(track.value(0.75), 2.5);
    assert_eq!(track.value(1.0), 2.0);
    assert_eq!(track.value(10.0), 2.0);
    assert_eq!(track.final_value(), 2.0);
    assert!(ReferenceTrack::from_samples(0.5, vec![]).is_err());
    assert!(ReferenceTrack::from_samples(0.0, vec![1.0]).is_err());
    assert!(ReferenceTrack::from_samples(0.5, vec![1.0, f64::NAN]).is_err());
}

#[test]
fn tau_search_hits_the_target() {
    let (gains, track) = setup();
    let search = TauSearch {
        window: 1.0,
        backward: 0.0,
    };
    let mut found = 0;
    for i in 0..200 {
        let tau = 0.5 + i as f64 * 0.0071;
        let target = preview_input(&gains, &track, tau + 0.0123 + (i % 7) as f64 * 0.05);
        match search.find(&gains, &track, tau, target) {
            TauOutcome::Found(ts) => {
                found += 1;
                assert!(ts >= tau && ts <= tau + 1.0);
                let got = preview_input(&gains, &track, ts);
                assert!(
                    (got - target).abs() <= 1e-9 * target.abs(),
                    "{got} vs {target}"
                );
            }
            TauOutcome::NoRoot => panic!("a root exists by construction at tau {tau}"),
        }
    }
    assert_eq!(found, 200);
}

#[test]
fn tau_search_takes_the_root_nearest_tau_plus_dt() {
    let (gains, track) = setup();
    let search = TauSearch {
        window: 3.0,
        backward: 0.0,
    };
    let dt = 0.005;
    // Scan gp on a fine grid and collect all crossings of a target, then compare.
    let tau = 1.0;
    let target = preview_input(&gains, &track, 1.8);
    let mut crossings = Vec::new();
    let n = 30000;
    let mut prev = preview_input(&gains, &track, tau) - target;
    for i in 1..=n {
        let t = tau + 3.0 * i as f64 / n as f64;
        let h = preview_input(&gains, &track, t) - target;
        if (h < 0.0) != (prev < 0.0) {
            crossings.push(t);
        }
        prev = h;
    }
    println!("crossings of gp = gp(1.8) in [1, 4]: {crossings:?}");
    assert!(crossings.len() >= 2, "need several roots for this test");
    let nearest = crossings
        .iter()
        .copied()
        .min_by(|a, b| (a - tau - dt).abs().total_cmp(&(b - tau - dt).abs()))
        .unwrap();
    match search.find(&gains, &track, tau, target) {
        TauOutcome::Found(ts) => assert!(
            (ts - nearest).abs() < 3.0 / n as f64 + 1e-12,
            "{ts} vs {nearest}"
        ),
        TauOutcome::NoRoot => panic!("expected a root"),
    }
}

#[test]
fn tau_search_reports_no_root_out_of_range() {
    let (gains, track) = setup();
    let search = TauSearch {
        window: 1.0,
        backward: 0.0,
    };
    let (lo, hi) = (0..=1000).fold((f64::MAX, f64::MIN), |(lo, hi), i| {
        let g = preview_input(&gains, &track, i as f64 * 0.006);
        (lo.min(g), hi.max(g))
    });
    let span = hi - lo;
    assert_eq!(
        search.find(&gains, &track, 0.5, hi + span),
        TauOutcome::NoRoot
    );
    assert_eq!(
        search.find(&gains, &track, 0.5, lo - span),
        TauOutcome::NoRoot
    );
    assert_eq!(
        search.find(&gains, &track, 0.5, f64::NAN),
        TauOutcome::NoRoot
    );
}

#[test]
fn tau_search_is_fast_enough() {
    let (gains, track) = setup();
    let search = TauSearch {
        window: 1.0,
        backward: 0.0,
    };
    let target = preview_input(&gains, &track, 0.0) - 1.0; // no root: full scan
    let start = std::time::Instant::now();
    let reps = 200;
    for i in 0..reps {
        let out = search.find(&gains, &track, 0.5 + i as f64 * 1e-4, target);
        assert_eq!(out, TauOutcome::NoRoot);
    }
    let per = start.elapsed().as_secs_f64() / reps as f64;
    println!(
        "TauSearch::find over a 1 s window, full scan: {:.1} us",
        per * 1e6
    );
    assert!(per < 1e-3);
}

#[test]
fn least_squares_finds_the_minimum_of_one_and_two_tracks() {
    let (gains, x) = setup();
    let y = ReferenceTrack::from_fn(0.005, 6.0, |t| 0.08 * (t * 4.0).sin()).unwrap();
    let search = TauSearch {
        window: 0.3,
        backward: 0.1,
    };
    for i in 0..40 {
        let tau = 0.4 + i as f64 * 0.0513;
        let targets = [
            preview_input(&gains, &x, tau) + 3.0 * ((i % 5) as f64 - 2.0),
            preview_input(&gains, &y, tau) - 2.0 * ((i % 3) as f64 - 1.0),
        ];
        let cost1 = |t: f64| (preview_input(&gains, &x, t) - targets[0]).powi(2);
        let cost2 = |t: f64| cost1(t) + (preview_input(&gains, &y, t) - targets[1]).powi(2);
        let fine = |cost: &dyn Fn(f64) -> f64| {
            (0..=4_000)
                .map(|j| tau - 0.1 + j as f64 * 1e-4)
                .map(cost)
                .fold(f64::INFINITY, f64::min)
        };
        let (t1, r1) = search
            .least_squares(&gains, [&x], tau, [targets[0]])
            .unwrap();
        assert!((tau - 0.1..=tau + 0.3).contains(&t1));
        assert!((r1[0].powi(2) - cost1(t1)).abs() < 1e-9);
        assert!(cost1(t1) <= fine(&cost1) + 1e-9, "tau {tau}");
        // Where eq. (28) has a root, the least squares is a root.
        if let TauOutcome::Found(_) = search.find(&gains, &x, tau, targets[0]) {
            assert!(r1[0].abs() < 1e-9);
        }
        let (t2, r2) = search
            .least_squares(&gains, [&x, &y], tau, targets)
            .unwrap();
        assert!((r2[0].powi(2) + r2[1].powi(2) - cost2(t2)).abs() < 1e-9);
        assert!(cost2(t2) <= fine(&cost2) + 1e-9, "tau {tau}");
    }
    assert_eq!(search.least_squares(&gains, [&x], 1.0, [f64::NAN]), None);
}
