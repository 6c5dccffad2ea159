//! `[load_transfer]`, beyond the paper (docs/walk-quality.md#the-load-transfer): each foot's
//! vertical force follows the plan's share of the robot's weight, by the height difference of
//! the two sole targets (a foot force difference control). With `dz` the left sole target's
//! height minus the right one's (each moved by half of it), `df` the measured left minus right
//! vertical force and `df_ref` the same for the plan's share,
//!
//! ```text
//! d dz/dt = (df - df_ref) / damping - dz / time_constant,   |dz| <= limit.
//! ```
//!
//! A foot that carries less than the plan gives it is pressed down, the other lifted. Only the
//! legs' targets move; the plan's footholds stay as they are.

use crate::config::LoadTransferConfig;
use crate::world::side::Feet;

/// The state of `[load_transfer]`: the feet's height difference `dz` \[m\].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct LoadTransfer {
    dz: f64,
}

impl LoadTransfer {
    /// One control period `dt` of the law of the module doc, from the plan's share of the
    /// weight on the left foot `left_share` (in [0, 1]) and the measured vertical forces
    /// `foot_fz` \[N\]; moves the sole targets' heights of `targets` by `±dz / 2`. Without a
    /// vertical force the force error is 0; a non-finite `dz` is reset to 0.
    pub fn apply(
        &mut self,
        config: &LoadTransferConfig,
        dt: f64,
        left_share: f64,
        foot_fz: Feet<f64>,
        targets: &mut Feet<[f64; 3]>,
    ) {
        let total = foot_fz.sum();
        let excess = if total > 0.0 {
            (foot_fz.left - foot_fz.right) - (2.0 * left_share - 1.0) * total
        } else {
            0.0
        };
        let dz = self.dz + dt * (excess / config.damping - self.dz / config.time_constant);
        self.dz = if dz.is_finite() {
            dz.clamp(-config.limit, config.limit)
        } else {
            0.0
        };
        targets.left[2] += 0.5 * self.dz;
        targets.right[2] -= 0.5 * self.dz;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_foot_that_carries_too_little_is_pressed_down() {
        let config = LoadTransferConfig {
            enabled: true,
            ..LoadTransferConfig::default()
        };
        let mut transfer = LoadTransfer::default();
        let mut targets = Feet::<[f64; 3]>::default();
        // The plan puts all the weight on the left foot; the right one carries it.
        let fz = Feet {
            right: 580.0,
            left: 0.0,
        };
        transfer.apply(&config, 0.005, 1.0, fz, &mut targets);
        assert!(targets.left[2] < 0.0 && targets.right[2] > 0.0);
        assert_eq!(targets.left[2], -targets.right[2]);
    }
}
