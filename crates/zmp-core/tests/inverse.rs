//! Inverse system (eq. 20-24): exact inversion, pole placement, reset.
#![forbid(unsafe_code)]

use zmp_core::{AxisGenerator, CartState, InverseSystem, PreviewGains, PreviewParams, ZmpError};

fn gains() -> PreviewGains {
    PreviewGains::new(&PreviewParams::default()).unwrap()
}

#[test]
fn plain_inverse_realises_paux_with_one_sample_delay() {
    let g = gains();
    let mut inv = InverseSystem::plain(&g);
    let mut gen = AxisGenerator::new(&g, CartState::default());
    let mut prev = 0.0;
    for k in 0..200 {
        let paux = 0.02 * (0.1 * k as f64).sin() + 0.01;
        let uaux = inv.step(paux);
        gen.step(uaux);
        // p[k+1] = paux[k] when pref = 0 and the start is at rest.
        let p = gen.state().p;
        assert!((p - paux).abs() < 1e-9, "k {k}: {p} vs {paux}");
        prev = paux;
    }
    assert!(prev != 0.0);
    // A1 has the unstable eigenvalue exp(w dt) (zero of eq. 16).
    let w = (9.8f64 / 0.8).sqrt() * 0.005;
    let eig = inv.a1().complex_eigenvalues();
    assert!(eig
        .iter()
        .any(|z| (z.re - w.exp()).abs() < 1e-6 && z.im.abs() < 1e-6));
}

#[test]
fn stabilised_inverse_has_the_requested_poles() {
    let g = gains();
    for poles in [[0.95, 0.951, 0.0], [0.5, -0.3, 0.9], [0.2, 0.2, 0.2]] {
        let inv = InverseSystem::stabilized(&g, poles).unwrap();
        let acl = inv.a1() + inv.b1() * inv.kinv();
        let mut got: Vec<f64> = acl.complex_eigenvalues().iter().map(|z| z.re).collect();
        let mut want = poles.to_vec();
        got.sort_by(f64::total_cmp);
        want.sort_by(f64::total_cmp);
        println!("poles {want:?}: got {got:?}, Kinv {}", inv.kinv());
        // Characteristic polynomial z^3 + s2 z^2 + s1 z + s0 against the request.
        let [p1, p2, p3] = poles;
        let want_coeffs = [-(p1 + p2 + p3), p1 * p2 + p1 * p3 + p2 * p3, -p1 * p2 * p3];
        let sq = acl * acl;
        let got_coeffs = [
            -acl.trace(),
            0.5 * (acl.trace().powi(2) - sq.trace()),
            -acl.determinant(),
        ];
        for (a, b) in got_coeffs.iter().zip(want_coeffs) {
            assert!((a - b).abs() < 1e-9, "{got_coeffs:?} vs {want_coeffs:?}");
        }
        // Eigenvalues: distinct poles to 1e-9; a triple pole is only determined to ~eps^(1/3)
        // times the matrix scale.
        let tol = if p1 == p3 { 1e-3 } else { 1e-9 };
        for (a, b) in got.iter().zip(&want) {
            assert!((a - b).abs() < tol, "{got:?} vs {want:?}");
        }
    }
}

#[test]
fn poles_outside_the_unit_circle_are_rejected() {
    let g = gains();
    assert_eq!(
        InverseSystem::stabilized(&g, [0.5, 1.0, 0.2]).unwrap_err(),
        ZmpError::PoleOutsideUnitCircle {
            index: 1,
            pole: 1.0
        }
    );
    assert!(matches!(
        InverseSystem::stabilized(&g, [-1.5, 0.0, 0.2]),
        Err(ZmpError::PoleOutsideUnitCircle { index: 0, .. })
    ));
    assert!(matches!(
        InverseSystem::stabilized(&g, [0.1, 0.0, f64::NAN]),
        Err(ZmpError::NonFinite { .. })
    ));
}

#[test]
fn stabilised_inverse_stays_bounded_and_reset_zeroes_the_state() {
    let g = gains();
    let mut inv = InverseSystem::stabilized(&g, [0.95, 0.951, 0.0]).unwrap();
    let mut max_u: f64 = 0.0;
    for _ in 0..2000 {
        max_u = max_u.max(inv.step(-0.05).abs());
    }
    assert!(max_u.is_finite() && max_u < 100.0);
    assert!(inv.state().norm() > 0.0);
    inv.reset();
    assert_eq!(inv.state(), nalgebra::Vector3::zeros());
    // After a reset with paux = 0, uaux = 0.
    assert_eq!(inv.step(0.0), 0.0);
}
