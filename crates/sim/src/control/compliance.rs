//! Foot compliance: what HRP-2's rubber ankle bushes do for a stiff position-servoed robot,
//! as a small correction of the sole targets (docs/method.md#closed-loop allows such additions when they
//! are switchable and applied to every variant alike).
//!
//! Ankle damping control, per foot in contact: the sole target is tilted about its pitch and
//! roll axes by angles that integrate the error between the measured and the desired ankle
//! torque and relax back to zero, `d angle/dt = (tau - tau_ref) / D - angle / T`. The torque is
//! that of the foot's centre of pressure about the sole centre; the desired torque puts the
//! centre of pressure at the commanded ZMP `pref + paux` (the point of the sole nearest it, see
//! [`crate::control::controller`]), so the foot yields where the pressure strays from where the
//! pattern wants it and stays flat on the ground.
//!
//! A foot that carries no load returns towards flat with its own time constant (`air_return`),
//! so that it does not land with the tilt it built up in its last stance.
//!
//! Gains (docs/walk-quality.md#the-ankle-compliance-in-the-default-loop): per 5 ms cycle the
//! loop removes about `K dt / D` of its torque error (`K`, the ankle servo and contact
//! stiffness, a few 10^4 N m/rad); near `D = 100 N m s/rad` that passes 2 and the loop rings
//! until the robot falls; below about `D = 500` sustained external forces push the centre of
//! pressure onto the sole edges. `D = 500` with `T = 0.5 s` in stance and 0.2 s in the air is the
//! default; the stabilised loop of an earlier default used `D = 1000` and 0.5 s throughout.

use crate::config::ComplianceConfig;
use crate::world::sensing::Measurement;
use crate::world::side::{Feet, Side};

/// Below this vertical force [N] a foot does not count as in contact.
const CONTACT_FORCE: f64 = 30.0;

/// State of the foot compliance.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FootCompliance {
    /// `[pitch, roll]` correction of each foot [rad].
    angles: Feet<[f64; 2]>,
}

impl FootCompliance {
    /// One update. `cop_ref` is the desired centre of pressure of each foot relative to its
    /// sole centre `[x, y]`, in the sole's own frame; `yaw` the commanded yaw of each sole,
    /// which turns the measured centre of pressure (world axes) into that frame.
    pub fn update(
        &mut self,
        gains: &ComplianceConfig,
        dt: f64,
        m: &Measurement,
        cop_ref: Feet<[f64; 2]>,
        yaw: Feet<f64>,
    ) {
        for (foot, a) in self.angles.iter_mut() {
            let fz = m.foot_fz[foot];
            let ((err_pitch, err_roll), back) = match m.foot_cop[foot] {
                Some(world) if fz > CONTACT_FORCE => {
                    let cop = to_sole(world, yaw[foot]);
                    // Torque of the pressure about the sole centre: tau_y = -x fz, tau_x = y fz.
                    let tau_y = -cop[0] * fz;
                    let tau_x = cop[1] * fz;
                    let ref_y = -cop_ref[foot][0] * fz;
                    let ref_x = cop_ref[foot][1] * fz;
                    ((tau_y - ref_y, tau_x - ref_x), gains.ankle_return)
                }
                // In the air the sole returns towards flat, to land as the plan expects.
                _ => ((0.0, 0.0), gains.air_return),
            };
            a[0] += dt * (err_pitch / gains.ankle_damping - a[0] / back);
            a[1] += dt * (err_roll / gains.ankle_damping - a[1] / back);
            for v in a.iter_mut() {
                *v = v.clamp(-gains.ankle_limit, gains.ankle_limit);
            }
        }
    }

    /// `[pitch, roll]` tilt of the sole target of `foot` \[rad\], about its own `y` and `x`
    /// axes.
    pub fn tilt(&self, foot: Side) -> [f64; 2] {
        self.angles[foot]
    }
}

/// A horizontal vector `v` (world axes) in the axes of a sole turned by `yaw`.
pub fn to_sole(v: [f64; 2], yaw: f64) -> [f64; 2] {
    let (s, c) = yaw.sin_cos();
    [c * v[0] + s * v[1], c * v[1] - s * v[0]]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn measurement(fz: [f64; 2], cop: [[f64; 2]; 2]) -> Measurement {
        Measurement {
            foot_fz: Feet {
                right: fz[0],
                left: fz[1],
            },
            foot_cop: Feet {
                right: Some(cop[0]),
                left: Some(cop[1]),
            },
            ..Default::default()
        }
    }

    #[test]
    fn pressure_at_the_toe_tilts_the_toe_up() {
        let mut c = FootCompliance::default();
        let m = measurement([0.0, 500.0], [[0.0; 2], [0.1, 0.0]]);
        for _ in 0..10 {
            c.update(
                &ComplianceConfig::default(),
                0.005,
                &m,
                Feet::default(),
                Feet::default(),
            );
        }
        // Negative pitch about +y raises the toe, which moves the pressure back.
        assert!(c.tilt(Side::Left)[0] < 0.0);
        assert_eq!(c.tilt(Side::Right), [0.0, 0.0]);
    }

    #[test]
    fn corrections_relax_without_load() {
        let gains = ComplianceConfig::default();
        let mut c = FootCompliance::default();
        let loaded = measurement([300.0, 300.0], [[0.1, 0.05]; 2]);
        c.update(&gains, 0.005, &loaded, Feet::default(), Feet::default());
        let before = c.tilt(Side::Right)[0].abs();
        let free = measurement([0.0, 0.0], [[0.0; 2]; 2]);
        for _ in 0..400 {
            c.update(&gains, 0.005, &free, Feet::default(), Feet::default());
        }
        assert!(before > 0.0 && c.tilt(Side::Right)[0].abs() < 0.05 * before);
    }

    /// Without load the tilt decays with `air_return`, not with `ankle_return`: one cycle of
    /// explicit Euler takes the share `dt / air_return` of it.
    #[test]
    fn in_the_air_the_tilt_returns_with_its_own_time_constant() {
        let gains = ComplianceConfig {
            ankle_return: 100.0,
            air_return: 0.05,
            ..ComplianceConfig::default()
        };
        let mut c = FootCompliance::default();
        let loaded = measurement([300.0, 300.0], [[0.1, 0.05]; 2]);
        c.update(&gains, 0.005, &loaded, Feet::default(), Feet::default());
        let before = c.tilt(Side::Right)[0];
        let free = measurement([0.0, 0.0], [[0.0; 2]; 2]);
        c.update(&gains, 0.005, &free, Feet::default(), Feet::default());
        let after = c.tilt(Side::Right)[0];
        assert!(before != 0.0);
        assert!((after - before * (1.0 - 0.005 / 0.05)).abs() < 1e-12 * before.abs());
    }

    #[test]
    fn a_sole_turned_left_sees_pressure_at_world_plus_y_at_its_toe() {
        let mut c = FootCompliance::default();
        // The left foot faces +y (yaw 90 deg); its pressure is 0.1 m towards world +y.
        let m = measurement([0.0, 500.0], [[0.0; 2], [0.0, 0.1]]);
        let yaw = Feet {
            right: 0.0,
            left: std::f64::consts::FRAC_PI_2,
        };
        for _ in 0..10 {
            c.update(
                &ComplianceConfig::default(),
                0.005,
                &m,
                Feet::default(),
                yaw,
            );
        }
        let [pitch, roll] = c.tilt(Side::Left);
        assert!(pitch < 0.0 && roll.abs() < 1e-9 * pitch.abs());
    }
}
