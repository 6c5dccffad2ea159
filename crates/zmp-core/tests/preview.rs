//! Preview gains: discretisation, Riccati solution, K, f_i and the transfer function (eq. 4-16).
#![forbid(unsafe_code)]

use nalgebra::{Matrix3, Matrix4, RowVector3, SMatrix, SVector, Vector3};
use zmp_core::{cart, riccati, PreviewGains, PreviewParams, ZmpError};

fn with_r(r: f64) -> PreviewParams {
    PreviewParams {
        r,
        ..PreviewParams::default()
    }
}

fn round4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

#[test]
fn defaults_are_the_papers_table() {
    let p = PreviewParams::default();
    assert_eq!(
        (p.g, p.zc, p.dt, p.q, p.r, p.horizon),
        (9.8, 0.8, 0.005, 1.0, 1e-10, 320)
    );
    assert!(p.validate().is_ok());
}

#[test]
fn eq16_with_r_1e_3() {
    let gains = PreviewGains::new(&with_r(1e-3)).unwrap();
    let tf = gains.transfer_function();
    println!("R = 1e-3: {tf:?}");
    let w = (9.8f64 / 0.8).sqrt();
    let (zp, zm) = ((w * 0.005).exp(), (-w * 0.005).exp());
    assert!(tf.zeros.iter().chain(&tf.poles).all(|z| z.im.abs() < 1e-6));
    // The printed 1.018 is exp(+w dt) = 1.01765.. rounded to 3 decimals.
    assert_eq!(round4(tf.zeros[0].re), round4(zp));
    assert_eq!(round4(zp), 1.0177);
    assert!((tf.zeros[0].re - 1.018).abs() < 5e-4);
    assert_eq!(round4(tf.zeros[1].re), 0.9827);
    assert!((tf.zeros[1].re - zm).abs() < 1e-9);
    assert_eq!(round4(tf.poles[0].re), 0.9827);
    assert_eq!(round4(tf.poles[1].re), 0.9827);
    assert_eq!(round4(tf.poles[2].re), 0.8539);
    assert_eq!(round4(tf.gain), 0.005);
    assert!((tf.gain - 0.005).abs() < 1e-15);
}

#[test]
fn eq16_with_default_r_has_a_near_zero_third_pole() {
    let gains = PreviewGains::new(&PreviewParams::default()).unwrap();
    let tf = gains.transfer_function();
    println!("R = 1e-10: {tf:?}");
    assert_eq!(round4(tf.zeros[0].re), 1.0177);
    assert_eq!(round4(tf.zeros[1].re), 0.9827);
    assert_eq!(round4(tf.poles[0].re), 0.9827);
    assert_eq!(round4(tf.poles[1].re), 0.9827);
    let third = tf.poles[2].re;
    assert!(third.abs() < 1e-4 && third > 0.0, "third pole {third}");
}

/// exp of the augmented matrix [[Ac, bc], [0, 0]] * dt by a long Taylor series.
fn taylor_zoh(omega: f64, dt: f64) -> (Matrix3<f64>, Vector3<f64>) {
    let (ac, bc) = cart::continuous(omega);
    let mut m = Matrix4::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&(ac * dt));
    m.fixed_view_mut::<3, 1>(0, 3).copy_from(&(bc * dt));
    let mut sum = Matrix4::identity();
    let mut term = Matrix4::identity();
    for n in 1..40 {
        term = term * m / n as f64;
        sum += term;
    }
    (
        sum.fixed_view::<3, 3>(0, 0).into(),
        sum.fixed_view::<3, 1>(0, 3).into(),
    )
}

#[test]
fn discretisation_matches_taylor_matrix_exponential() {
    for &(omega, dt) in &[((9.8f64 / 0.8).sqrt(), 0.005), (3.0, 0.01), (5.0, 0.2)] {
        let (a0, b0) = cart::discretize(omega, dt);
        let (a_ref, b_ref) = taylor_zoh(omega, dt);
        assert!((a0 - a_ref).abs().max() < 1e-12, "{a0} vs {a_ref}");
        assert!((b0 - b_ref).abs().max() < 1e-12, "{b0} vs {b_ref}");
        // Relative accuracy of the tiny first entry of b0.
        assert!(((b0[0] - b_ref[0]) / b_ref[0]).abs() < 1e-10);
    }
}

#[test]
fn riccati_residual_is_small_and_closed_loop_stable() {
    for r in [1e-3, 1e-6, 1e-10] {
        let params = with_r(r);
        let gains = PreviewGains::new(&params).unwrap();
        let res = riccati::relative_residual(
            gains.riccati(),
            &gains.a0(),
            &gains.b0(),
            &gains.c(),
            params.q,
            params.r,
        );
        println!(
            "R = {r:e}: residual {res:e}, P = {}, K = {}",
            gains.riccati(),
            gains.k()
        );
        assert!(res < 1e-9);
        let rho = gains
            .a()
            .complex_eigenvalues()
            .iter()
            .map(|z| z.norm())
            .fold(0.0, f64::max);
        assert!(rho < 1.0);
    }
}

/// Hewer's (Newton-Kleinman) policy iteration for the stabilising DARE solution, started from a
/// stabilising gain by pole placement; each Lyapunov equation is solved via Kronecker products.
fn hewer_gain(
    a0: &Matrix3<f64>,
    b0: &Vector3<f64>,
    c: &RowVector3<f64>,
    q: f64,
    r: f64,
) -> RowVector3<f64> {
    // Initial stabilising K: poles 0.5, 0.6, 0.7 via Ackermann for A0 - b0 K.
    let ctrb = Matrix3::from_columns(&[*b0, a0 * b0, a0 * a0 * b0]);
    let (p1, p2, p3) = (0.5, 0.6, 0.7);
    let phi = (a0 - Matrix3::identity() * p1)
        * (a0 - Matrix3::identity() * p2)
        * (a0 - Matrix3::identity() * p3);
    let e3 = ctrb
        .transpose()
        .lu()
        .solve(&Vector3::new(0.0, 0.0, 1.0))
        .unwrap();
    let mut k = e3.transpose() * phi;
    let qm = c.transpose() * c * q;
    for _ in 0..60 {
        let acl = a0 - b0 * k;
        // P = acl' P acl + Q + K' R K  <=>  (I - acl' (x) acl') vec(P) = vec(Q + K'RK)
        let rhs = qm + k.transpose() * k * r;
        let mut big = SMatrix::<f64, 9, 9>::identity();
        let at = acl.transpose();
        for i in 0..3 {
            for j in 0..3 {
                for kk in 0..3 {
                    for l in 0..3 {
                        // vec is column-major: index = col * 3 + row
                        big[(j * 3 + i, l * 3 + kk)] -= at[(i, kk)] * at[(j, l)];
                    }
                }
            }
        }
        let v = SVector::<f64, 9>::from_column_slice(rhs.as_slice());
        let x = big.lu().solve(&v).unwrap();
        let p = Matrix3::from_column_slice(x.as_slice());
        let pb = p * b0;
        k = (a0.transpose() * pb).transpose() / (r + b0.dot(&pb));
    }
    k
}

#[test]
fn gain_k_matches_policy_iteration() {
    for r in [1e-3, 1e-6, 1e-10] {
        let gains = PreviewGains::new(&with_r(r)).unwrap();
        let k_ref = hewer_gain(&gains.a0(), &gains.b0(), &gains.c(), 1.0, r);
        let rel = (gains.k() - k_ref).norm() / k_ref.norm();
        println!(
            "R = {r:e}: K = {} Hewer K = {} rel {rel:e}",
            gains.k(),
            k_ref
        );
        assert!(rel < 1e-6, "R = {r}: rel diff {rel}");
    }
}

#[test]
fn preview_gains_follow_the_recurrence() {
    let gains = PreviewGains::new(&PreviewParams::default()).unwrap();
    let f = gains.f();
    assert_eq!(f.len(), 320);
    let p = gains.riccati();
    let b = gains.b0();
    let denom = 1e-10 + b.dot(&(p * b));
    let at = gains.a().transpose();
    for i in [1usize, 2, 10, 100, 320] {
        let v = at.pow((i - 1) as u32) * gains.c().transpose();
        let fi = b.dot(&v) / denom;
        assert!((f[i - 1] - fi).abs() <= 1e-9 * fi.abs().max(1e-12), "f_{i}");
    }
    // Steady state: a constant reference 1 gives p -> sum(f) G(1). With the infinite preview
    // (sum in closed form) this is 1; the N = 320 truncation loses the tail of f, which
    // `f_tail` restores.
    let g1 = (gains.c() * (Matrix3::identity() - gains.a()).try_inverse().unwrap() * b)[0];
    let infinite = (b.transpose()
        * (Matrix3::identity() - at).try_inverse().unwrap()
        * gains.c().transpose())[0]
        / denom;
    let total: f64 = f.iter().sum();
    println!(
        "sum f G(1) = {} (N = 320), {} (N = inf)",
        total * g1,
        infinite * g1
    );
    assert!((infinite * g1 - 1.0).abs() < 1e-3);
    assert!((total * g1 - 1.0).abs() < 1e-2);
    assert!(((total + gains.f_tail()) * g1 - 1.0).abs() < 1e-9);
    assert!((gains.f_tail() - (infinite - total)).abs() < 1e-9 * infinite.abs());
}

/// The gains within and beyond the horizon together weigh a standing state `[x, 0, x]` as the
/// state feedback does (`sum f_i + f_tail = K [1, 0, 1]'`), for any horizon: a pattern standing
/// on its reference stays there.
#[test]
fn preview_gains_with_their_tail_weigh_a_standing_state_like_k() {
    for horizon in [1, 50, 320, 1000, 4000] {
        let gains = PreviewGains::new(&PreviewParams {
            horizon,
            ..PreviewParams::default()
        })
        .unwrap();
        let k = gains.k();
        let standing = k[0] + k[2];
        let all = gains.f().iter().sum::<f64>() + gains.f_tail();
        assert!(
            (all - standing).abs() <= 1e-9 * standing.abs(),
            "N = {horizon}: {all} vs K [1, 0, 1]' = {standing}"
        );
    }
}

#[test]
fn invalid_parameters_name_the_field() {
    let base = PreviewParams::default();
    let cases: Vec<(PreviewParams, &str)> = vec![
        (PreviewParams { g: 0.0, ..base }, "g"),
        (PreviewParams { g: -9.8, ..base }, "g"),
        (
            PreviewParams {
                g: f64::NAN,
                ..base
            },
            "g",
        ),
        (PreviewParams { zc: 0.0, ..base }, "zc"),
        (
            PreviewParams {
                zc: f64::INFINITY,
                ..base
            },
            "zc",
        ),
        (PreviewParams { dt: 0.0, ..base }, "dt"),
        (PreviewParams { dt: -0.005, ..base }, "dt"),
        (
            PreviewParams {
                dt: f64::NAN,
                ..base
            },
            "dt",
        ),
        (PreviewParams { q: -1.0, ..base }, "q"),
        (
            PreviewParams {
                q: f64::NAN,
                ..base
            },
            "q",
        ),
        (PreviewParams { r: 0.0, ..base }, "r"),
        (PreviewParams { r: -1e-10, ..base }, "r"),
        (
            PreviewParams {
                r: f64::INFINITY,
                ..base
            },
            "r",
        ),
        (PreviewParams { horizon: 0, ..base }, "horizon"),
    ];
    for (params, field) in cases {
        for err in [
            params.validate().unwrap_err(),
            PreviewGains::new(&params).unwrap_err(),
        ] {
            match err {
                ZmpError::InvalidParameter { name, .. } => assert_eq!(name, field),
                other => panic!("{field}: unexpected {other:?}"),
            }
        }
    }
}

/// The pendulum modes are unobservable from the cost, so the third closed-loop pole is the
/// LQ pole of the scalar integrator `p[k+1] = p[k] + dt v`: `R / (R + dt^2 P)` with the scalar
/// DARE solution `P = (Q dt^2 + sqrt(Q^2 dt^4 + 4 dt^2 Q R)) / (2 dt^2)`; the other two are
/// `exp(-w dt)` (the stable pendulum mode and the mirror of the unstable one).
#[test]
fn closed_loop_poles_match_the_analytic_values() {
    for r in [1e-3, 1e-6, 1e-10] {
        let gains = PreviewGains::new(&with_r(r)).unwrap();
        let (q, dt) = (1.0f64, 0.005f64);
        let p =
            (q * dt * dt + (q * q * dt.powi(4) + 4.0 * dt * dt * q * r).sqrt()) / (2.0 * dt * dt);
        let third = r / (r + dt * dt * p);
        let zm = (-(9.8f64 / 0.8).sqrt() * dt).exp();
        let poles = gains.transfer_function().poles;
        println!("R = {r:e}: third pole {} (analytic {third})", poles[2].re);
        assert!((poles[2].re - third).abs() < 1e-9 * third.max(1e-3));
        // A double (defective) eigenvalue is only determined to ~sqrt(eps).
        assert!((poles[0].re - zm).abs() < 1e-7 && (poles[1].re - zm).abs() < 1e-7);
        let ch = gains.a().determinant();
        assert!((ch - zm * zm * third).abs() < 1e-12);
    }
}
