//! The ZMP of a whole-body motion given as a sequence of link poses (no contacts, no servos):
//! what the cart-table model of the pattern generator leaves out (the swing leg, the vertical
//! motion of the links, the upper body's motion relative to the CoM).
//!
//! With the links as point masses `m_i` at their centres of mass `r_i = (x_i, y_i, z_i)` and
//! accelerations from second differences of the sampled positions, the ZMP on the plane
//! `z = z0` is (Kajita et al., *Introduction to Humanoid Robotics*, eq. 3.64 without the
//! rotational inertia of the links)
//!
//! `p_x = sum m_i ((g + z_i'') x_i - x_i'' (z_i - z0)) / sum m_i (g + z_i'')`,
//! `p_y = sum m_i ((g + z_i'') y_i - y_i'' (z_i - z0)) / sum m_i (g + z_i'')`.
//!
//! The links' own rotational inertia is left out: the commanded waist stays upright and the
//! leg links' angular momentum about their own centres is of the order of a millimetre of ZMP.
//! The same computation serves the online diagnostic (ZMP of the commanded motion, one sample
//! late) and the offline multibody correction of the reference ZMP
//! ([`crate::config::MultibodyCorrectionConfig`]).

use mujoco::Model;

/// Finite-difference ZMP of a sampled whole-body motion. Allocation-free after construction.
#[derive(Debug, Clone)]
pub struct MultibodyZmp {
    /// Mass of each body of the robot's tree, 0 for the other bodies (the world).
    mass: Vec<f64>,
    /// Sum of `mass`: the robot's mass.
    total_mass: f64,
    /// Link CoM positions of the last three samples, oldest first.
    history: [Vec<[f64; 3]>; 3],
    /// Number of samples pushed since the last [`MultibodyZmp::clear`] (saturates at 3).
    count: usize,
    dt: f64,
    g: f64,
}

impl MultibodyZmp {
    /// For the bodies of the tree of `model` whose top body is `root` (the robot's waist),
    /// samples `dt` apart, gravity from the model.
    pub fn new(model: &Model, root: usize, dt: f64) -> MultibodyZmp {
        let mass: Vec<f64> = model
            .body_mass()
            .iter()
            .zip(model.body_rootid())
            .map(|(m, r)| if *r as usize == root { *m } else { 0.0 })
            .collect();
        let n = mass.len();
        MultibodyZmp {
            total_mass: mass.iter().sum(),
            mass,
            history: [vec![[0.0; 3]; n], vec![[0.0; 3]; n], vec![[0.0; 3]; n]],
            count: 0,
            dt,
            g: -model.gravity()[2],
        }
    }

    /// Whole-body centre of mass `sum m_i r_i / sum m_i` of the link CoM positions `xipos` (one
    /// row per body), over the robot's tree: MuJoCo's `subtree_com` of the root body, without
    /// the rest of `mj_comPos`.
    pub fn com(&self, xipos: &[[f64; 3]]) -> [f64; 3] {
        let mut sum = [0.0; 3];
        for (m, r) in self.mass.iter().zip(xipos) {
            for k in 0..3 {
                sum[k] += m * r[k];
            }
        }
        sum.map(|s| s / self.total_mass)
    }

    /// Forgets the samples (e.g. after a jump of the motion).
    pub fn clear(&mut self) {
        self.count = 0;
    }

    /// Adds the link CoM positions `xipos` (one row per body) of the next sample and returns
    /// the ZMP `[x, y]` on `z = z0` of the previous sample (the middle of the last three), or
    /// `None` until three samples are in.
    pub fn push(&mut self, xipos: &[[f64; 3]], z0: f64) -> Option<[f64; 2]> {
        self.history.rotate_left(1);
        let newest = &mut self.history[2];
        let n = newest.len().min(xipos.len());
        newest[..n].copy_from_slice(&xipos[..n]);
        self.count = (self.count + 1).min(3);
        if self.count < 3 {
            return None;
        }
        let inv_dt2 = 1.0 / (self.dt * self.dt);
        let (mut den, mut num_x, mut num_y) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let m = self.mass[i];
            if m <= 0.0 {
                continue;
            }
            let (a, r, c) = (self.history[0][i], self.history[1][i], self.history[2][i]);
            let acc = [0, 1, 2].map(|k| (c[k] - 2.0 * r[k] + a[k]) * inv_dt2);
            let w = m * (self.g + acc[2]);
            den += w;
            num_x += w * r[0] - m * acc[0] * (r[2] - z0);
            num_y += w * r[1] - m * acc[1] * (r[2] - z0);
        }
        (den > 0.0).then(|| [num_x / den, num_y / den])
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::robot::RobotIndex;
    use crate::world::scene::{load_scene, RobotModel};
    use crate::world::terrain::Terrain;

    /// The CoM of [`MultibodyZmp::com`] is MuJoCo's, on plates too (their geoms are the world's).
    #[test]
    fn com_is_the_subtree_com_of_the_waist() {
        for terrain in [Terrain::flat(), Terrain::random(7, 0.03, 0.2, 12).unwrap()] {
            let model = load_scene(&RobotModel::Embedded, &terrain).unwrap();
            let robot = RobotIndex::new(&model).unwrap();
            let mut data = mujoco::Data::new(&model);
            data.reset_keyframe(robot.half_sitting_key).unwrap();
            data.qpos_mut()[robot.joint_qpos[3]] += 0.4;
            data.kinematics_and_com();
            let zmp = MultibodyZmp::new(&model, robot.waist_body, 0.005);
            let com = zmp.com(data.xipos());
            let expected = data.subtree_com()[robot.waist_body];
            for k in 0..3 {
                assert!((com[k] - expected[k]).abs() < 1e-12, "{com:?} {expected:?}");
            }
        }
    }
}
