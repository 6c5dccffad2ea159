//! Leg kinematics of the HRP-2-class model: forward kinematics of the 6-joint leg and the
//! closed-form inverse kinematics that turns a waist pose and a sole pose into joint targets.
//!
//! The geometry is the contract of `models/hrp2c/ROBOT.md` (and `models/hrp2c/hrp2c.xml`): three hip axes
//! (yaw z, roll x, pitch y) through the hip centre, a knee pitch axis `thigh` below it, the
//! ankle centre `shank` below the knee with the ankle pitch (y) and roll (x) axes through it,
//! and the sole `ankle_to_sole` below the ankle centre. Zero angles are the straight, upright
//! leg with the foot flat.
//!
//! The inverse follows the analytic "ankle frame" solution popularised by Kajita et al.,
//! *Introduction to Humanoid Robotics*: the hip centre seen from the ankle, in foot
//! coordinates, fixes the knee (law of cosines), the ankle roll and the ankle pitch; the
//! remaining hip rotation `Rz(q0) Rx(q1) Ry(q2)` is then read off a rotation matrix.
//! Everything works on the stack: no allocation, so it can run in the control cycle.

use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};

pub use crate::world::side::Side;

/// Lengths of one leg, in metres. Both legs share them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LegGeometry {
    /// Lateral distance from the WAIST origin to each hip centre.
    pub hip_offset_y: f64,
    /// Hip centre to knee axis.
    pub thigh: f64,
    /// Knee axis to ankle centre.
    pub shank: f64,
    /// Ankle centre to sole (straight down in the foot frame).
    pub ankle_to_sole: f64,
}

impl Default for LegGeometry {
    /// The values of `models/hrp2c/ROBOT.md` (HRP-2: 0.30 m thigh and shank, 0.105 m ankle height).
    fn default() -> Self {
        Self {
            hip_offset_y: 0.06,
            thigh: 0.30,
            shank: 0.30,
            ankle_to_sole: 0.105,
        }
    }
}

impl LegGeometry {
    /// The hip centre of `side` in the WAIST frame.
    pub fn hip_centre(&self, side: Side) -> Vector3<f64> {
        Vector3::new(0.0, side.lateral_sign() * self.hip_offset_y, 0.0)
    }
}

/// Joint angles found by [`leg_ik`], in joint order (hip yaw, hip roll, hip pitch, knee,
/// ankle pitch, ankle roll).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Joint angles in radians.
    pub q: [f64; 6],
    /// True when the target was out of reach (or, for [`leg_ik_limited`], a joint hit its
    /// limit): the angles then give the nearest pose on the boundary, not the target.
    pub clamped: bool,
}

/// Why [`leg_ik`] refused to solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum IkError {
    /// A pose (or limit) contained NaN or an infinity.
    #[error("non-finite input to the leg inverse kinematics")]
    NonFinite,
    /// A joint limit pair has its lower bound above its upper bound.
    #[error("joint {joint}: lower limit above upper limit")]
    InvalidLimits { joint: usize },
}

fn rot_x(a: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::x_axis(), a)
}

fn rot_y(a: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::y_axis(), a)
}

fn rot_z(a: f64) -> Rotation3<f64> {
    Rotation3::from_axis_angle(&Vector3::z_axis(), a)
}

fn down(length: f64) -> Translation3<f64> {
    Translation3::new(0.0, 0.0, -length)
}

/// Forward kinematics: the sole pose in the WAIST frame for the joint angles `q` (hip yaw z,
/// hip roll x, hip pitch y, knee y, ankle pitch y, ankle roll x).
///
/// Chain: hip centre; `Rz(q0) Rx(q1) Ry(q2)`; down `thigh`; `Ry(q3)`; down `shank`;
/// `Ry(q4) Rx(q5)`; down `ankle_to_sole`.
pub fn leg_fk(geom: &LegGeometry, side: Side, q: &[f64; 6]) -> Isometry3<f64> {
    let iso = |t: Translation3<f64>, r: Rotation3<f64>| {
        Isometry3::from_parts(t, UnitQuaternion::from_rotation_matrix(&r))
    };
    let hip = iso(
        Translation3::from(geom.hip_centre(side)),
        rot_z(q[0]) * rot_x(q[1]) * rot_y(q[2]),
    );
    let knee = iso(down(geom.thigh), rot_y(q[3]));
    let ankle = iso(down(geom.shank), rot_y(q[4]) * rot_x(q[5]));
    hip * knee * ankle * iso(down(geom.ankle_to_sole), Rotation3::identity())
}

fn isometry_is_finite(p: &Isometry3<f64>) -> bool {
    p.translation.vector.iter().all(|v| v.is_finite())
        && p.rotation.coords.iter().all(|v| v.is_finite())
}

/// Wraps an angle to (-pi, pi].
fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

/// Closed-form inverse kinematics: joint angles that put the sole of `side` at `sole` when the
/// waist is at `waist` (both in the same, e.g. world, frame).
///
/// Branch: knee in [0, pi] (bending forward), ankle roll and hip roll in [-pi/2, pi/2], all
/// angles in (-pi, pi]; within it the solution is unique away from the singular poses
/// (hip roll at +-pi/2, hip centre level with the ankle in foot coordinates).
///
/// A target farther than `thigh + shank` from the hip centre (or closer than
/// `|thigh - shank|`) is replaced by the nearest reachable ankle position on the line from the
/// hip centre (straight, respectively fully folded, knee); the sole orientation is
/// still met exactly and `clamped` is set. Every angle is finite for finite input.
pub fn leg_ik(
    geom: &LegGeometry,
    side: Side,
    waist: &Isometry3<f64>,
    sole: &Isometry3<f64>,
) -> Result<IkSolution, IkError> {
    if !isometry_is_finite(waist) || !isometry_is_finite(sole) {
        return Err(IkError::NonFinite);
    }
    let (a, b) = (geom.thigh, geom.shank);
    // The sole in the WAIST frame; its rotation is the foot orientation relative to the waist.
    let foot = waist.inverse() * sole;
    let r_foot: Matrix3<f64> = foot.rotation.to_rotation_matrix().into_inner();
    let ankle = foot.translation.vector + r_foot * Vector3::new(0.0, 0.0, geom.ankle_to_sole);
    // Hip centre seen from the ankle centre, in foot coordinates.
    let r = r_foot.transpose() * (geom.hip_centre(side) - ankle);
    let dist = r.norm();
    let (reach_min, reach_max) = ((a - b).abs(), a + b);
    let clamped = dist > reach_max || dist < reach_min;
    let c = dist.max(reach_min).min(reach_max);

    // Knee: |r|^2 = a^2 + b^2 + 2ab cos(q3).
    // At the boundaries the knee is set exactly straight / folded (no acos rounding).
    let q3 = if dist >= reach_max {
        0.0
    } else if dist <= reach_min {
        std::f64::consts::PI
    } else {
        ((c * c - a * a - b * b) / (2.0 * a * b))
            .clamp(-1.0, 1.0)
            .acos()
    };
    // In the shank frame the hip centre sits at d = (-a sin q3, 0, b + a cos q3); the ankle
    // pitch turns d, the ankle roll then turns it onto r (whose length may differ from |d|
    // only when clamped, which leaves the direction unchanged).
    let beta = (-a * q3.sin()).atan2(b + a * q3.cos());
    // Ankle roll in [-pi/2, pi/2] (the sign(r_z) choice of the textbook solution): it leaves
    // the turned d at (r_x, 0, e_z) with e_z = sign(r_z) |(r_y, r_z)|, which the pitch must hit.
    let sign_z = if r.z < 0.0 { -1.0 } else { 1.0 };
    let q5 = (sign_z * r.y).atan2(sign_z * r.z);
    let q4 = wrap_angle(beta - r.x.atan2(sign_z * r.y.hypot(r.z)));

    // Hip: Rz(q0) Rx(q1) Ry(q2) = R_foot Rx(-q5) Ry(-q4 - q3).
    let rh = r_foot * (rot_x(-q5) * rot_y(-q4 - q3)).into_inner();
    let q0 = (-rh[(0, 1)]).atan2(rh[(1, 1)]);
    let q1 = rh[(2, 1)].atan2(-rh[(0, 1)] * q0.sin() + rh[(1, 1)] * q0.cos());
    let q2 = (-rh[(2, 0)]).atan2(rh[(2, 2)]);
    Ok(IkSolution {
        q: [q0, q1, q2, q3, q4, q5],
        clamped,
    })
}

/// [`leg_ik`] followed by clamping each angle to `limits[i] = [lower, upper]`; `clamped` is
/// also set when any joint was held at a limit. Limits must be finite with lower <= upper.
pub fn leg_ik_limited(
    geom: &LegGeometry,
    side: Side,
    waist: &Isometry3<f64>,
    sole: &Isometry3<f64>,
    limits: &[[f64; 2]; 6],
) -> Result<IkSolution, IkError> {
    for (joint, &[lo, hi]) in limits.iter().enumerate() {
        if !lo.is_finite() || !hi.is_finite() {
            return Err(IkError::NonFinite);
        }
        if lo > hi {
            return Err(IkError::InvalidLimits { joint });
        }
    }
    let mut sol = leg_ik(geom, side, waist, sole)?;
    for (q, &[lo, hi]) in sol.q.iter_mut().zip(limits) {
        let held = q.clamp(lo, hi);
        sol.clamped |= held != *q;
        *q = held;
    }
    Ok(sol)
}

/// A waist pose anywhere for tests: within 2 m horizontally, up to 1.5 m high, any heading,
/// and roll and pitch within `tilt` [rad].
#[cfg(test)]
pub(crate) fn random_waist(rng: &mut rand_chacha::ChaCha8Rng, tilt: f64) -> Isometry3<f64> {
    use rand::Rng;
    Isometry3::from_parts(
        Translation3::new(
            rng.random_range(-2.0..2.0),
            rng.random_range(-2.0..2.0),
            rng.random_range(0.0..1.5),
        ),
        UnitQuaternion::from_euler_angles(
            rng.random_range(-tilt..tilt),
            rng.random_range(-tilt..tilt),
            rng.random_range(-3.1..3.1),
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    const SIDES: [Side; 2] = [Side::Right, Side::Left];
    const HALF_SITTING: [f64; 6] = [0.0, 0.0, -0.454, 0.873, -0.419, 0.0];

    /// Largest position error and rotation angle between two poses.
    fn pose_error(p: &Isometry3<f64>, q: &Isometry3<f64>) -> (f64, f64) {
        let rel = p.inverse() * q;
        (
            (p.translation.vector - q.translation.vector).amax(),
            rel.rotation.angle(),
        )
    }

    /// Angles within the solver's branch (knee bent, rolls well inside +-pi/2).
    fn random_angles(rng: &mut ChaCha8Rng) -> [f64; 6] {
        [
            rng.random_range(-0.8..0.8),
            rng.random_range(-0.6..0.6),
            rng.random_range(-1.6..0.8),
            rng.random_range(0.05..2.4),
            rng.random_range(-1.2..1.0),
            rng.random_range(-0.6..0.6),
        ]
    }

    #[test]
    fn fk_ik_round_trip_random_poses() {
        let geom = LegGeometry::default();
        let mut rng = ChaCha8Rng::seed_from_u64(20060101);
        let (mut worst_pos, mut worst_rot, mut worst_q) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..5000 {
            let side = SIDES[i % 2];
            let q = random_angles(&mut rng);
            let waist = random_waist(&mut rng, 0.5);
            let sole = waist * leg_fk(&geom, side, &q);
            let sol = leg_ik(&geom, side, &waist, &sole).unwrap();
            assert!(!sol.clamped, "reachable pose flagged clamped: {q:?}");
            let back = waist * leg_fk(&geom, side, &sol.q);
            let (pos, rot) = pose_error(&sole, &back);
            worst_pos = worst_pos.max(pos);
            worst_rot = worst_rot.max(rot);
            for (a, b) in q.iter().zip(&sol.q) {
                worst_q = worst_q.max((a - b).abs());
            }
        }
        eprintln!("round trip: pos {worst_pos:e} m, rot {worst_rot:e} rad, angles {worst_q:e}");
        assert!(worst_pos < 1e-9, "position error {worst_pos}");
        assert!(worst_rot < 1e-9, "rotation error {worst_rot}");
        assert!(worst_q < 1e-9, "joint angle error {worst_q}");
    }

    #[test]
    fn half_sitting_fk_matches_hand_computation() {
        let geom = LegGeometry::default();
        // Thigh tilted by the hip pitch, shank by hip pitch + knee = 0.419, foot flat.
        let depth = 0.3 * 0.454f64.cos() + 0.3 * 0.419f64.cos() + 0.105;
        let ahead = 0.3 * 0.454f64.sin() - 0.3 * 0.419f64.sin();
        assert!((depth - 0.6487).abs() < 5e-5, "depth {depth}");
        for side in SIDES {
            let sole = leg_fk(&geom, side, &HALF_SITTING);
            let p = sole.translation.vector;
            let y = side.lateral_sign() * 0.06;
            assert!((p - Vector3::new(ahead, y, -depth)).amax() < 1e-12, "{p}");
            assert!(sole.rotation.angle() < 1e-12, "foot not flat");
        }
    }

    #[test]
    fn half_sitting_ik_returns_the_half_sitting_angles() {
        let geom = LegGeometry::default();
        let depth = 0.3 * 0.454f64.cos() + 0.3 * 0.419f64.cos() + 0.105;
        let ahead = 0.3 * 0.454f64.sin() - 0.3 * 0.419f64.sin();
        // World: soles flat on z = 0, waist straight above so that the ankle is at x = 0.
        let waist = Isometry3::translation(-ahead, 0.0, depth);
        for side in SIDES {
            let sole = Isometry3::translation(0.0, side.lateral_sign() * 0.06, 0.0);
            let sol = leg_ik(&geom, side, &waist, &sole).unwrap();
            assert!(!sol.clamped);
            for (a, b) in HALF_SITTING.iter().zip(&sol.q) {
                assert!((a - b).abs() < 1e-12, "{:?}", sol.q);
            }
        }
    }

    #[test]
    fn left_leg_mirrors_right_leg() {
        let geom = LegGeometry::default();
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for _ in 0..200 {
            let q = random_angles(&mut rng);
            // Mirroring in the sagittal plane negates yaw and roll angles.
            let m = [-q[0], -q[1], q[2], q[3], q[4], -q[5]];
            let r = leg_fk(&geom, Side::Right, &q);
            let l = leg_fk(&geom, Side::Left, &m);
            let (pr, pl) = (r.translation.vector, l.translation.vector);
            assert!((pr - Vector3::new(pl.x, -pl.y, pl.z)).amax() < 1e-12);
            let flip = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
            let rr = r.rotation.to_rotation_matrix().into_inner();
            let rl = l.rotation.to_rotation_matrix().into_inner();
            assert!((rr - flip * rl * flip).amax() < 1e-12);
        }
    }

    #[test]
    fn unreachable_target_is_clamped_along_the_same_direction() {
        let geom = LegGeometry::default();
        let waist = Isometry3::identity();
        for side in SIDES {
            let hip = geom.hip_centre(side);
            // Sole 1.2 m below and 0.3 m ahead, foot pitched and rolled a little.
            let foot_rot = UnitQuaternion::from_euler_angles(0.1, -0.2, 0.05);
            let sole = Isometry3::from_parts(Translation3::new(0.3, hip.y + 0.1, -1.2), foot_rot);
            let target_ankle = sole * nalgebra::Point3::new(0.0, 0.0, geom.ankle_to_sole);
            let sol = leg_ik(&geom, side, &waist, &sole).unwrap();
            assert!(sol.clamped);
            assert!(sol.q.iter().all(|v| v.is_finite()));
            assert!(
                sol.q[3].abs() < 1e-12,
                "knee should be straight: {}",
                sol.q[3]
            );
            let reached = leg_fk(&geom, side, &sol.q);
            let reached_ankle = reached * nalgebra::Point3::new(0.0, 0.0, geom.ankle_to_sole);
            let want = (target_ankle.coords - hip).normalize();
            let got = reached_ankle.coords - hip;
            assert!((got.norm() - 0.6).abs() < 1e-12);
            assert!((got.normalize() - want).amax() < 1e-12, "{got} vs {want}");
            // The foot orientation is still met.
            assert!((reached.rotation.angle_to(&foot_rot)) < 1e-12);
        }
    }

    #[test]
    fn target_at_the_hip_is_clamped_and_finite() {
        let geom = LegGeometry::default();
        for side in SIDES {
            // Ankle centre exactly at the hip centre: zero distance, fully folded knee.
            let sole = Isometry3::translation(0.0, side.lateral_sign() * 0.06, -0.105);
            let sol = leg_ik(&geom, side, &Isometry3::identity(), &sole).unwrap();
            assert!(sol.q.iter().all(|v| v.is_finite()), "{:?}", sol.q);
            assert!((sol.q[3] - std::f64::consts::PI).abs() < 1e-9);
            let reached = leg_fk(&geom, side, &sol.q).translation.vector;
            assert!((reached - sole.translation.vector).amax() < 1e-9);
        }
    }

    #[test]
    fn non_finite_input_is_an_error() {
        let geom = LegGeometry::default();
        let ok = Isometry3::translation(0.0, -0.06, -0.6);
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let p = Isometry3::translation(0.0, bad, -0.6);
            for side in SIDES {
                assert_eq!(
                    leg_ik(&geom, side, &Isometry3::identity(), &p),
                    Err(IkError::NonFinite)
                );
                assert_eq!(leg_ik(&geom, side, &p, &ok), Err(IkError::NonFinite));
            }
        }
    }

    #[test]
    fn joint_limits_hold_and_flag() {
        let geom = LegGeometry::default();
        let mut limits = [[-1.0, 1.0]; 6];
        limits[3] = [0.0, 0.5]; // knee cannot reach the half-sitting 0.873
        let waist = Isometry3::translation(0.0, 0.0, 0.6487);
        let sole = Isometry3::translation(0.0, -0.06, 0.0);
        let sol = leg_ik_limited(&geom, Side::Right, &waist, &sole, &limits).unwrap();
        assert!(sol.clamped);
        assert_eq!(sol.q[3], 0.5);
        let free = leg_ik(&geom, Side::Right, &waist, &sole).unwrap();
        assert!(!free.clamped);
        let wide = [[-3.2, 3.2]; 6];
        let same = leg_ik_limited(&geom, Side::Right, &waist, &sole, &wide).unwrap();
        assert_eq!(same, free);
        limits[2] = [0.1, -0.1];
        assert_eq!(
            leg_ik_limited(&geom, Side::Right, &waist, &sole, &limits),
            Err(IkError::InvalidLimits { joint: 2 })
        );
        limits[2] = [f64::NAN, 0.1];
        assert_eq!(
            leg_ik_limited(&geom, Side::Right, &waist, &sole, &limits),
            Err(IkError::NonFinite)
        );
    }
}
