//! The frames of the log, one per MuJoCo body: their names, and poses between them for `/tf`
//! and the URDF, with nalgebra. MuJoCo quaternions are `[w, x, y, z]`.

use mujoco::ObjType;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// Body names by id; an unnamed body is called `body<id>`.
pub(super) fn body_names(model: &mujoco::Model) -> Vec<String> {
    (0..model.nbody())
        .map(|i| match model.id2name(ObjType::Body, i) {
            Some(name) => name.to_owned(),
            None if i == 0 => "world".to_owned(),
            None => format!("body{i}"),
        })
        .collect()
}

fn unit(q: [f64; 4]) -> UnitQuaternion<f64> {
    // MuJoCo keeps its quaternions normalised.
    UnitQuaternion::new_unchecked(Quaternion::new(q[0], q[1], q[2], q[3]))
}

fn wxyz(q: &UnitQuaternion<f64>) -> [f64; 4] {
    [q.w, q.i, q.j, q.k]
}

/// `v` rotated by the unit quaternion `q`.
pub fn rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    (unit(q) * Vector3::from(v)).into()
}

/// Pose of a child frame in its parent frame from both world poses: `parent_from_child`.
pub fn relative_pose(
    parent_pos: [f64; 3],
    parent_quat: [f64; 4],
    pos: [f64; 3],
    quat: [f64; 4],
) -> ([f64; 3], [f64; 4]) {
    let world_from_parent =
        Isometry3::from_parts(Translation3::from(parent_pos), unit(parent_quat));
    let world_from_child = Isometry3::from_parts(Translation3::from(pos), unit(quat));
    let parent_from_child = world_from_parent.inverse() * world_from_child;
    (
        parent_from_child.translation.vector.into(),
        wxyz(&parent_from_child.rotation),
    )
}

/// URDF roll-pitch-yaw (rotation `Rz(yaw) Ry(pitch) Rx(roll)`) of a unit quaternion.
pub fn rpy(q: [f64; 4]) -> [f64; 3] {
    let (roll, pitch, yaw) = unit(q).euler_angles();
    [roll, pitch, yaw]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    #[test]
    fn relative_pose_inverts_composition() {
        // Parent rotated 90 degrees about z at (1, 2, 3); child 1 m along the parent's x.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let parent_q = [h, 0.0, 0.0, h];
        let (t, q) = relative_pose([1.0, 2.0, 3.0], parent_q, [1.0, 3.0, 3.0], parent_q);
        assert!(close(&t, &[1.0, 0.0, 0.0]), "{t:?}");
        assert!(close(&q, &[1.0, 0.0, 0.0, 0.0]), "{q:?}");
    }

    #[test]
    fn rpy_of_single_axis_rotations() {
        let a: f64 = 0.3;
        let (c, s) = ((a / 2.0).cos(), (a / 2.0).sin());
        assert!(close(&rpy([c, s, 0.0, 0.0]), &[a, 0.0, 0.0]));
        assert!(close(&rpy([c, 0.0, s, 0.0]), &[0.0, a, 0.0]));
        assert!(close(&rpy([c, 0.0, 0.0, s]), &[0.0, 0.0, a]));
    }
}
