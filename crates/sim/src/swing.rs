//! Swing-foot timing profile: how far along its step and how high the swing foot is at a
//! given phase of the single-support period.

/// Horizontal and vertical fractions of the swing at phase `s` (0 = lift-off, 1 = touchdown).
///
/// - Horizontal: the minimum-jerk quintic `10 s^3 - 15 s^4 + 6 s^5`, rising 0 -> 1 with zero
///   velocity and acceleration at both ends.
/// - Height: the bump `64 s^3 (1 - s)^3`, 0 -> 1 (at s = 0.5) -> 0, with zero velocity and
///   acceleration at lift-off and touchdown, so the foot lands with no vertical speed.
///
/// `s` is clamped to [0, 1], so the foot rests at its end points outside the swing. A NaN
/// phase gives NaN fractions; callers derive `s` from the validated controller clock.
pub fn swing_profile(s: f64) -> (f64, f64) {
    let s = s.clamp(0.0, 1.0);
    let horizontal = s * s * s * (10.0 + s * (-15.0 + 6.0 * s));
    let u = s * (1.0 - s);
    (horizontal, 64.0 * u * u * u)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central-difference derivative of one component.
    fn slope(f: impl Fn(f64) -> f64, s: f64) -> f64 {
        let h = 1e-5;
        (f(s + h) - f(s - h)) / (2.0 * h)
    }

    #[test]
    fn endpoints_and_peak() {
        assert_eq!(swing_profile(0.0), (0.0, 0.0));
        assert_eq!(swing_profile(1.0), (1.0, 0.0));
        assert_eq!(swing_profile(0.5), (0.5, 1.0));
        // Outside the swing the foot stays at the ends.
        assert_eq!(swing_profile(-0.3), (0.0, 0.0));
        assert_eq!(swing_profile(1.7), (1.0, 0.0));
    }

    #[test]
    fn horizontal_is_monotone_and_height_rises_then_falls() {
        let n = 1000;
        let mut prev = swing_profile(0.0);
        for i in 1..=n {
            let cur = swing_profile(i as f64 / n as f64);
            assert!(cur.0 > prev.0, "horizontal not increasing at step {i}");
            if i <= n / 2 {
                assert!(cur.1 > prev.1, "height not rising at step {i}");
            } else {
                assert!(cur.1 < prev.1, "height not falling at step {i}");
            }
            assert!((0.0..=1.0).contains(&cur.0) && (0.0..=1.0).contains(&cur.1));
            prev = cur;
        }
    }

    #[test]
    fn zero_velocity_at_lift_off_and_touchdown() {
        for s in [1e-4, 1.0 - 1e-4] {
            // Both profiles are cubic in the distance to the end: velocity ~ 3 * 1e-8 scale.
            assert!(slope(|s| swing_profile(s).0, s).abs() < 1e-6);
            assert!(slope(|s| swing_profile(s).1, s).abs() < 1e-5);
        }
        // Horizontal velocity peaks at mid-swing: 30 s^2 (1 - s)^2 = 1.875.
        assert!((slope(|s| swing_profile(s).0, 0.5) - 1.875).abs() < 1e-8);
    }

    #[test]
    fn symmetric_about_mid_swing() {
        for i in 0..=100 {
            let s = i as f64 / 100.0;
            let (x0, z0) = swing_profile(s);
            let (x1, z1) = swing_profile(1.0 - s);
            assert!((x0 + x1 - 1.0).abs() < 1e-14);
            assert!((z0 - z1).abs() < 1e-14);
        }
    }
}
