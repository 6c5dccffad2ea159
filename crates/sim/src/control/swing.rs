//! Swing-foot trajectory over one single-support phase (phase `s` from 0 at lift-off to 1 at
//! touchdown).
//!
//! The foot rises first, travels at its peak height and comes down almost vertically:
//! - height: minimum-jerk rise from the lift-off height to the peak over `s` in `[0, 0.3]`,
//!   held, then minimum-jerk descent to the nominal touchdown height over `[1 - d, 1]`, with
//!   `d` the configuration's `swing.descent` (0.36 by default; in `[0.05, 0.7]`); the
//!   controller lowers that height by `swing.landing_depth` (0 by default) when it handles
//!   touchdowns, and searches on from there;
//! - horizontal: minimum-jerk from the lift-off to the touchdown position over `[0, 0.9]`.
//!
//! The rise and the travel overlap: the toe (12 cm ahead of the sole centre) passes the edge
//! of the next plate, 15 cm ahead of the lift-off position, at `s` = 0.17 of a 0.6 m stride,
//! when the sole is 63 % of the way up, and at `s` = 0.22 of the first, 0.3 m, step (89 %);
//! and the descent begins before the foot is over its own plate. The clearance must therefore
//! exceed the highest step-up by more than a centimetre: with the default 9 cm the robot steps
//! onto a single plate 7.5 cm up, with 7 cm not onto one 6.5 cm up
//! (docs/walk-quality.md#the-swing-clearance).
//!
//! Every piece has zero velocity and acceleration at its ends, so the foot lifts and lands
//! with no speed in the plan. A foot that meets a plate higher than the nominal ground does
//! so during the descent, at the descent's speed there: a longer `d` spreads the same drop
//! over a longer time and lowers that speed (docs/walk-quality.md#the-landing-speed).

/// The minimum-jerk quintic `10 x^3 - 15 x^4 + 6 x^5` on `[0, 1]`, held at 0 and 1 outside.
pub fn min_jerk(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * x * (10.0 + x * (-15.0 + 6.0 * x))
}

/// Fraction of the horizontal distance covered at phase `s`.
pub fn swing_horizontal(s: f64) -> f64 {
    min_jerk(s / 0.9)
}

/// End of the rise, as a swing phase.
const RISE_END: f64 = 0.3;

/// Sole height at phase `s`, lifting off at `z_start`, peaking at `z_peak`, landing at `z_end`,
/// the descent taking the last `descent` of the phase (in `(0, 1 - RISE_END]`).
pub fn swing_height(s: f64, z_start: f64, z_peak: f64, z_end: f64, descent: f64) -> f64 {
    let from = 1.0 - descent;
    if s < 0.5 * (RISE_END + from) {
        z_start + (z_peak - z_start) * min_jerk(s / RISE_END)
    } else {
        z_peak + (z_end - z_peak) * min_jerk((s - from) / descent)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn endpoints_and_plateau() {
        assert_eq!(swing_horizontal(0.0), 0.0);
        assert_eq!(swing_horizontal(1.0), 1.0);
        for d in [0.05, 0.3, 0.5, 0.7] {
            assert_eq!(swing_height(0.0, -0.03, 0.07, 0.0, d), -0.03);
            assert_eq!(swing_height(0.3, -0.03, 0.07, 0.0, d), 0.07);
            assert_eq!(swing_height(1.0 - d, -0.03, 0.07, 0.0, d), 0.07);
            assert_eq!(swing_height(1.0, -0.03, 0.07, 0.0, d), 0.0);
        }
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
            assert!(swing_height(s, 0.0, 0.07, 0.0, 0.3) >= 0.07 * 0.75);
            s += 0.001;
        }
        assert!(swing_horizontal(0.8) > 0.98);
        assert_eq!(swing_horizontal(0.9), 1.0);
    }

    #[test]
    fn a_longer_descent_meets_a_higher_plate_more_slowly() {
        // Sole speed where the descending foot passes 3 cm above the nominal ground (a +30 mm
        // plate), with a 0.7 s single support.
        let speed_at = |d: f64, z: f64| {
            let (mut s, ds) = (1.0 - d, 1e-5);
            while swing_height(s, 0.0, 0.07, 0.0, d) > z {
                s += ds;
            }
            (swing_height(s - ds, 0.0, 0.07, 0.0, d) - swing_height(s, 0.0, 0.07, 0.0, d))
                / (ds * 0.7)
        };
        let (late, early) = (speed_at(0.3, 0.03), speed_at(0.5, 0.03));
        assert!(late > 0.55 && early < 0.65 * late, "{late} {early}");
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
