//! Swing-foot trajectory over one single-support phase (phase `s` from 0 at lift-off to 1 at
//! touchdown).
//!
//! The foot rises first, travels at its peak height and comes down almost vertically, so that
//! on plates up to the clearance above nominal ground the sole never meets a plate edge:
//! - height: minimum-jerk rise from the lift-off height to the peak over `s` in `[0, 0.3]`,
//!   held, then minimum-jerk descent to the nominal touchdown height over `[0.7, 1]`;
//! - horizontal: minimum-jerk from the lift-off to the touchdown position over `[0, 0.9]`.
//!
//! Every piece has zero velocity and acceleration at its ends, so the foot lifts and lands
//! with no speed in the plan.

/// The minimum-jerk quintic `10 x^3 - 15 x^4 + 6 x^5` on `[0, 1]`, held at 0 and 1 outside.
pub fn min_jerk(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
}

/// Fraction of the horizontal distance covered at phase `s`.
pub fn swing_horizontal(s: f64) -> f64 {
    min_jerk(s / 0.9)
}

/// Sole height at phase `s`, lifting off at `z_start`, peaking at `z_peak`, landing at `z_end`.
pub fn swing_height(s: f64, z_start: f64, z_peak: f64, z_end: f64) -> f64 {
    if s < 0.5 {
        z_start + (z_peak - z_start) * min_jerk(s / 0.3)
    } else {
        z_peak + (z_end - z_peak) * min_jerk((s - 0.7) / 0.3)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_and_plateau() {
        assert_eq!(swing_horizontal(0.0), 0.0);
        assert_eq!(swing_horizontal(1.0), 1.0);
        assert_eq!(swing_height(0.0, -0.03, 0.07, 0.0), -0.03);
        assert_eq!(swing_height(0.5, -0.03, 0.07, 0.0), 0.07);
        assert_eq!(swing_height(1.0, -0.03, 0.07, 0.0), 0.0);
        // Outside the swing the foot stays at its ends.
        assert_eq!(swing_horizontal(-0.3), 0.0);
        assert_eq!(swing_horizontal(1.7), 1.0);
    }

    #[test]
    fn foot_is_high_until_it_is_over_the_target() {
        // Until the foot is within 2 % of the stride from its target (s = 0.8), the sole stays
        // above 3/4 of the peak.
        let mut s = 0.3;
        while s <= 0.8 {
            assert!(swing_height(s, 0.0, 0.07, 0.0) >= 0.07 * 0.75);
            s += 0.001;
        }
        assert!(swing_horizontal(0.8) > 0.98);
        assert_eq!(swing_horizontal(0.9), 1.0);
    }

    #[test]
    fn monotone_pieces_and_zero_end_slopes() {
        let n = 1000;
        for i in 1..=n {
            let (a, b) = ((i - 1) as f64 / n as f64, i as f64 / n as f64);
            assert!(swing_horizontal(b) >= swing_horizontal(a));
            assert!(min_jerk(b) >= min_jerk(a));
        }
        let h = 1e-6;
        for x in [0.0, 1.0] {
            let slope = (min_jerk(x + h) - min_jerk(x - h)) / (2.0 * h);
            assert!(slope.abs() < 1e-9);
        }
    }
}
