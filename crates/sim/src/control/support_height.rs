//! The waist height over the supporting ground, beyond the paper
//! (docs/walk-quality.md#the-waist-height-at-a-landing). The waist stands `waist_height` above
//! the ground height of the support: in single support the stance foot's, in double support
//! the feet's heights weighted by the plan's share of each. On plates of different heights
//! that weighted height moves by the whole height difference within the double support,
//! with a step in its rate at either end; the waist then accelerates the body vertically and
//! the feet's forces jump (measured: more than twice the weight at the start of the double
//! support, and both feet off the ground after it).
//!
//! With `touchdown.height_follow = T > 0` the waist follows that height through two
//! first-order stages of time constant `T` each (a critically damped second-order filter:
//! its rate has no step), exactly discretised at the control period:
//!
//! ```text
//! h1 += (1 - exp(-dt / T)) (z - h1),   h2 += (1 - exp(-dt / T)) (h1 - h2),   waist = h2.
//! ```
//!
//! `T = 0` gives the height unfiltered (`h2 = z`); the default is 0.05 s
//! (docs/walk-quality.md#the-touchdown-defaults). Allocation-free; a non-finite state restarts
//! from `z`.

/// The filter's state: its two stages \[m\], `None` before the first cycle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SupportHeight {
    stages: Option<[f64; 2]>,
}

impl SupportHeight {
    /// One control period `dt` \[s\] towards the support's ground height `z` \[m\] with the
    /// time constant `time_constant` \[s\] (0: unfiltered); returns the height the waist
    /// stands on. The first call starts the filter at `z`.
    pub fn follow(&mut self, time_constant: f64, dt: f64, z: f64) -> f64 {
        if time_constant <= 0.0 {
            self.stages = Some([z, z]);
            return z;
        }
        let [mut h1, mut h2] = self.stages.unwrap_or([z, z]);
        let a = 1.0 - (-dt / time_constant).exp();
        h1 += a * (z - h1);
        h2 += a * (h1 - h2);
        if !(h1.is_finite() && h2.is_finite()) {
            (h1, h2) = (z, z);
        }
        self.stages = Some([h1, h2]);
        h2
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unfiltered_it_is_the_support_height() {
        let mut h = SupportHeight::default();
        assert_eq!(h.follow(0.0, 0.005, 0.03), 0.03);
        assert_eq!(h.follow(0.0, 0.005, -0.02), -0.02);
    }

    #[test]
    fn a_step_of_the_ground_is_followed_without_a_step_of_the_rate() {
        let (dt, t) = (0.005, 0.1);
        let mut h = SupportHeight::default();
        assert_eq!(h.follow(t, dt, 0.0), 0.0);
        // A 3 cm step: unfiltered the height would rise at 6 m/s in the first sample, through
        // one first-order stage at 0.29 m/s; through the two stages its first rate is second
        // order in dt / T. It rises monotonically and is within 1 mm of the step after 0.7 s.
        let mut last = 0.0;
        let mut first_rate = None;
        for _ in 0..140 {
            let z = h.follow(t, dt, 0.03);
            assert!(z >= last && z <= 0.03);
            first_rate.get_or_insert((z - last) / dt);
            last = z;
        }
        assert!(first_rate.unwrap() < 0.02, "{first_rate:?}");
        assert!((0.03 - last) < 1e-3, "{last}");
    }
}
