//! A two-axis walking pattern with an auxiliary ZMP, tau adjust and virtual time.
//!
//! Four 0.3 m steps, feet 0.16 m apart; a sideways push is simulated by asking for
//! `paux = (-0.03, 0.02)` m during 0.3 s, which pushes `|uaux|` past the threshold and makes the
//! generator reset and shift virtual time (eq. 24, 28). Run with
//! `cargo run --release -p zmp-core --example two_axis`.

use zmp_core::{
    AuxConfig, BipedPattern, InverseKind, PreviewGains, PreviewParams, ReferenceTrack, ResetPolicy,
    ZmpError,
};

fn main() -> Result<(), ZmpError> {
    let params = PreviewParams::default(); // the paper's table: dt = 5 ms, N = 320, R = 1e-10
    let gains = PreviewGains::new(&params)?;
    // Reference ZMP of both axes as functions of (virtual) time: stand until 1 s, then four
    // steps of 0.8 s (0.7 s single support on alternating feet, 0.1 s double support).
    let (start, period, steps) = (1.0, 0.8, 4);
    let step_of = |t: f64| ((t - start) / period).floor().clamp(0.0, steps as f64) as usize;
    let x = move |t: f64| {
        if t < start {
            0.0
        } else {
            0.3 * step_of(t) as f64
        }
    };
    let y = move |t: f64| match t < start || step_of(t) >= steps {
        true => 0.0,
        false if step_of(t) % 2 == 0 => 0.08, // left foot supports
        false => -0.08,
    };
    let horizon = 12.0; // the tracks must cover the preview beyond the plan
    let tracks = [
        ReferenceTrack::from_fn(params.dt, horizon, x)?,
        ReferenceTrack::from_fn(params.dt, horizon, y)?,
    ];
    let config = AuxConfig {
        inverse: InverseKind::Stabilised([0.95, 0.951, 0.0]), // eq. (23)
        reset: Some(ResetPolicy::uaux_threshold(3.0)), // reset and tau adjust when |uaux| passes 3 (eq. 24, 28)
        tau_window: 0.25,
        tau_backward: 0.0, // virtual time never runs backwards
    };
    let mut pattern = BipedPattern::new(gains, tracks, [0.0, 0.0], config)?;
    let mut max_com_y: f64 = 0.0;
    for k in 0..1200 {
        let t = k as f64 * params.dt;
        let paux = if (2.0..2.3).contains(&t) {
            [-0.03, 0.02]
        } else {
            [0.0, 0.0]
        };
        let cycle = pattern.step(paux);
        max_com_y = max_com_y.max(cycle.next[1].x.abs());
        if let Some(reset) = cycle.reset.filter(|r| r.done()) {
            println!(
                "t = {t:.3} s: reset of axis {}, virtual time jumps by {:+.3} s",
                reset.axis, reset.tau_jump
            );
        }
    }
    let com = pattern.state();
    println!(
        "after 6 s: tau = {:.3} s, CoM = ({:.3}, {:.3}) m, {} resets, max |CoM y| = {max_com_y:.3} m",
        pattern.tau(),
        com[0].x,
        com[1].x,
        pattern.resets()
    );
    Ok(())
}
