//! What the controller measures each cycle: the ZMP as the centre of pressure of the sole
//! contacts, the ground force on each foot, the body lean and orientation from the waist IMU,
//! the joint angles (encoders), the force of a force sensor at the point where an external
//! force acts, and whether a body other than a foot touches the ground.

use mujoco::Data;
use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::world::robot::RobotIndex;
use crate::world::side::{Feet, Side};

/// Below this total vertical force [N] the centre of pressure is not defined (robot airborne).
const MIN_SUPPORT_FORCE: f64 = 20.0;

/// One cycle's measurements.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Measurement {
    /// Centre of pressure of all sole contacts `(x, y)`, `None` without support.
    pub zmp: Option<[f64; 2]>,
    /// Height of the centre of pressure (the ground under the support).
    pub zmp_z: f64,
    /// Vertical ground force on each foot \[N\].
    pub foot_fz: Feet<f64>,
    /// Ground force on each foot `[fx, fy, fz]` \[N\], world axes (the foot force sensors).
    pub foot_force: Feet<[f64; 3]>,
    /// Force-weighted height of each foot's contact points (the ground under it), `None`
    /// when the foot carries no load.
    pub foot_ground_z: Feet<Option<f64>>,
    /// Each foot's centre of pressure relative to its sole centre `(x, y)` (world axes),
    /// `None` when the foot carries no load.
    pub foot_cop: Feet<Option<[f64; 2]>>,
    /// Horizontal position of each sole centre `[right, left]`.
    pub sole_xy: Feet<[f64; 2]>,
    /// Yaw of each sole (rotation of its `x` axis about the vertical) \[rad\].
    pub sole_yaw: Feet<f64>,
    /// Body lean `[pitch, lean_y]` \[rad\]: forward lean about `y` (the sagittal `theta` of
    /// eq. 29), and sideways lean towards `+y` (minus the roll about `x`, the lateral `theta`).
    pub lean: [f64; 2],
    /// Time derivatives of `lean` [rad/s] from the gyro.
    pub lean_rate: [f64; 2],
    /// A robot geom other than a sole touches the ground.
    pub body_on_ground: bool,
    /// Waist orientation from the IMU `(w, x, y, z)`, world from body.
    pub imu_quat: [f64; 4],
    /// Joint angles (encoders) \[rad\], in [`crate::world::robot::JOINT_NAMES`] order.
    pub joint_q: [f64; 30],
    /// The same joint angles at the instant of the IMU and the foot force sensors. The
    /// measurement is read after a physics step: `joint_q` is the integrated state, while the
    /// IMU, the contacts and the sites are those of the step's forward pass, one physics step
    /// `h` earlier; these are `joint_q - h q'` (the joint velocities of the integrated state),
    /// exact for MuJoCo's Euler integrator, which integrates positions with the new velocity.
    pub joint_q_synced: [f64; 30],
    /// The horizontal ground force of both feet `[fx, fy]` \[N\] (world axes) of each physics
    /// step since the last measurement, weighted by the two halves of a triangle
    /// ([`GroundForceSampler`]): `[rising, falling]`. Zero when no physics step sampled it.
    pub ground_force_ramps: [[f64; 2]; 2],
    /// Force `[fx, fy, fz]` \[N\] (world axes) measured by a force sensor at the point where an
    /// external force acts on the waist or the chest (as the robot's hands would measure
    /// the force of a cart they push): the force the simulation applies there in its last
    /// physics step ([`crate::run::disturbance`]), zero when none acts.
    pub applied_force: [f64; 3],
}

/// Reads the measurement from the current state (positions, contacts and sensors must be
/// up to date, as after `Data::forward`). Allocation-free.
pub fn measure(data: &Data, robot: &RobotIndex) -> Measurement {
    let model = data.model();
    let geom_body = model.geom_bodyid();
    let is_ground = |g: usize| geom_body[g] == 0;
    let mut fz_sum = 0.0;
    let mut moment = [0.0; 3];
    let mut foot_fz = Feet::<f64>::default();
    let mut foot_force = Feet::<[f64; 3]>::default();
    let mut foot_moment = Feet::<[f64; 3]>::default();
    let mut body_on_ground = false;
    for c in data.contacts() {
        let (robot_geom, sign) = match (is_ground(c.geom1), is_ground(c.geom2)) {
            // Force is what geom1 exerts on geom2: on the robot when the ground is geom1.
            (true, false) => (c.geom2, 1.0),
            (false, true) => (c.geom1, -1.0),
            _ => continue,
        };
        let foot = robot
            .sole_geom
            .iter()
            .find_map(|(side, &g)| (g == robot_geom).then_some(side));
        match foot {
            Some(f) => {
                let force = c.world_force();
                for (sum, v) in foot_force[f].iter_mut().zip(force) {
                    *sum += sign * v;
                }
                let fz = sign * force[2];
                foot_fz[f] += fz;
                for (m, p) in foot_moment[f].iter_mut().zip(c.pos) {
                    *m += fz * p;
                }
                fz_sum += fz;
                for (m, p) in moment.iter_mut().zip(c.pos) {
                    *m += fz * p;
                }
            }
            None => body_on_ground = true,
        }
    }
    let zmp = (fz_sum > MIN_SUPPORT_FORCE).then(|| [moment[0] / fz_sum, moment[1] / fz_sum]);
    let zmp_z = if fz_sum > MIN_SUPPORT_FORCE {
        moment[2] / fz_sum
    } else {
        0.0
    };
    let quat = data.sensor(robot.imu_quat).unwrap_or(&[1.0, 0.0, 0.0, 0.0]);
    let (lean, lean_rate) = lean_from_imu(quat, data.sensor(robot.imu_gyro).unwrap_or(&[0.0; 3]));
    let imu_quat = match quat.get(..4) {
        Some(&[w, x, y, z]) => [w, x, y, z],
        _ => [1.0, 0.0, 0.0, 0.0],
    };
    let qpos = data.qpos();
    let joint_q = robot
        .joint_qpos
        .map(|adr| qpos.get(adr).copied().unwrap_or(0.0));
    let qvel = data.qvel();
    let h = model.timestep();
    let mut joint_q_synced = joint_q;
    for (q, dof) in joint_q_synced.iter_mut().zip(robot.joint_dof) {
        *q -= h * qvel.get(dof).copied().unwrap_or(0.0);
    }
    let xfrc = data.xfrc_applied();
    let mut applied_force = [0.0; 3];
    for body in [robot.waist_body, robot.chest_body] {
        if let Some(w) = xfrc.get(body) {
            for (sum, v) in applied_force.iter_mut().zip(w) {
                *sum += v;
            }
        }
    }
    let loaded = |f: Side| foot_fz[f] > 1.0;
    let foot_ground_z = Feet::from_fn(|f| loaded(f).then(|| foot_moment[f][2] / foot_fz[f]));
    let foot_cop = Feet::from_fn(|f| {
        let centre = data.site_xpos()[robot.sole_site[f]];
        loaded(f).then(|| {
            [
                foot_moment[f][0] / foot_fz[f] - centre[0],
                foot_moment[f][1] / foot_fz[f] - centre[1],
            ]
        })
    });
    let sole_xy = robot.sole_site.map(|s| {
        let p = data.site_xpos()[s];
        [p[0], p[1]]
    });
    // Row-major world-from-site matrix: the sole's x axis is the first column.
    let sole_yaw = robot.sole_site.map(|s| {
        let r = data.site_xmat()[s];
        r[3].atan2(r[0])
    });
    Measurement {
        zmp,
        sole_xy,
        sole_yaw,
        zmp_z,
        foot_fz,
        foot_force,
        foot_ground_z,
        foot_cop,
        lean,
        lean_rate,
        body_on_ground,
        imu_quat,
        joint_q,
        joint_q_synced,
        ground_force_ramps: [[0.0; 2]; 2],
        applied_force,
    }
}

/// The horizontal ground force on the soles (both feet, world axes) of the current contacts
/// \[N\]: after a physics step, those of its forward pass, i.e. the force that acted in it.
pub fn sole_ground_force(data: &Data, robot: &RobotIndex) -> [f64; 2] {
    let geom_body = data.model().geom_bodyid();
    let mut sum = [0.0; 2];
    for c in data.contacts() {
        let sign = match (geom_body[c.geom1] == 0, geom_body[c.geom2] == 0) {
            (true, false) if robot.sole_geom.iter().any(|(_, &g)| g == c.geom2) => 1.0,
            (false, true) if robot.sole_geom.iter().any(|(_, &g)| g == c.geom1) => -1.0,
            _ => continue,
        };
        let force = c.world_force();
        sum[0] += sign * force[0];
        sum[1] += sign * force[1];
    }
    sum
}

/// The foot force sensors sampled at every physics step (1 kHz), summed over a control period
/// of `n` physics steps with the weights of the two halves of a triangle: the step `i` (0 to
/// `n - 1`) of the period with `(i + 1) / n^2` (rising) and `(n - 1 - i) / n^2` (falling). The
/// rising sum of one period plus the falling sum of the next is the ground force weighted by
/// the triangle `(n - |j|) / n^2` centred on the state between them, the kernel through which
/// the second difference of the CoM over two control periods sees the forces of the physics
/// steps (`c(t + dt) - 2 c(t) + c(t - dt)` sums `h^2 F_j / M` with those weights, `dt = n h`):
/// the force estimator ([`crate::control::force_compensation`]) pairs the two exactly, so an
/// impact that lasts a few physics steps cancels instead of being sampled once per period.
/// Allocation-free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundForceSampler {
    ramps: [[f64; 2]; 2],
    step: usize,
    steps: usize,
}

impl GroundForceSampler {
    /// A sampler for a control period of `steps` physics steps (at least 1).
    pub fn new(steps: usize) -> GroundForceSampler {
        GroundForceSampler {
            ramps: [[0.0; 2]; 2],
            step: 0,
            steps: steps.max(1),
        }
    }

    /// Samples the ground force of the physics step just taken.
    pub fn sample(&mut self, data: &Data, robot: &RobotIndex) {
        let n = self.steps as f64;
        let i = self.step.min(self.steps - 1) as f64;
        let f = sole_ground_force(data, robot);
        let (rise, fall) = ((i + 1.0) / (n * n), (n - 1.0 - i) / (n * n));
        for (a, f) in f.into_iter().enumerate() {
            self.ramps[0][a] += rise * f;
            self.ramps[1][a] += fall * f;
        }
        self.step += 1;
    }

    /// The sums of the period since the last call, `[rising, falling]`, and a new period.
    pub fn take(&mut self) -> [[f64; 2]; 2] {
        self.step = 0;
        std::mem::replace(&mut self.ramps, [[0.0; 2]; 2])
    }
}

/// Lean angles and rates from an orientation quaternion `(w, x, y, z)` and a body-frame gyro.
///
/// The lean angles are those of the body's `z` axis in the world: `atan2(z_x, z_z)` forward
/// and `atan2(z_y, z_z)` sideways. Their rates are the world-frame angular velocity about `y`
/// and minus that about `x`.
pub fn lean_from_imu(quat: &[f64], gyro: &[f64]) -> ([f64; 2], [f64; 2]) {
    let (Some(&[w, x, y, z]), Some(&[gx, gy, gz])) = (quat.get(..4), gyro.get(..3)) else {
        return ([0.0; 2], [0.0; 2]);
    };
    // MuJoCo's framequat sensor gives a unit quaternion.
    let world_from_body = UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z));
    let up = world_from_body * Vector3::z();
    let omega = world_from_body * Vector3::new(gx, gy, gz);
    ([up.x.atan2(up.z), up.y.atan2(up.z)], [omega.y, -omega.x])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lean_of_a_pitched_and_a_rolled_body() {
        // 0.1 rad about +y: the top moves to +x (forward lean).
        let h = 0.05_f64;
        let (lean, _) = lean_from_imu(&[h.cos(), 0.0, h.sin(), 0.0], &[0.0; 3]);
        assert!((lean[0] - 0.1).abs() < 1e-12 && lean[1].abs() < 1e-12);
        // 0.1 rad about +x: the top moves to -y, a lean towards -y.
        let (lean, rate) = lean_from_imu(&[h.cos(), h.sin(), 0.0, 0.0], &[0.0, 0.0, 0.0]);
        assert!((lean[1] + 0.1).abs() < 1e-12 && lean[0].abs() < 1e-12);
        assert_eq!(rate, [0.0, 0.0]);
        // Upright body turning about +y at 1 rad/s: forward lean rate 1.
        let (_, rate) = lean_from_imu(&[1.0, 0.0, 0.0, 0.0], &[0.0, 1.0, 0.0]);
        assert_eq!(rate, [1.0, 0.0]);
        let (_, rate) = lean_from_imu(&[1.0, 0.0, 0.0, 0.0], &[1.0, 0.0, 0.0]);
        assert_eq!(rate, [0.0, -1.0]);
    }
}
