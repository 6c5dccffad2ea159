//! The robot as the controller sees it: ids and addresses resolved once from the loaded model
//! (joints, actuators, feet, sensors) and the half-sitting posture.

use mujoco::{Model, ObjType};

use crate::world::error::WorldError;
use crate::world::scene::SOLE_GEOMS;
use crate::world::side::{Feet, Side};

/// The 30 actuated joints in model order (HRP-2 names; the actuators share them).
pub const JOINT_NAMES: [&str; 30] = [
    "RLEG_JOINT0",
    "RLEG_JOINT1",
    "RLEG_JOINT2",
    "RLEG_JOINT3",
    "RLEG_JOINT4",
    "RLEG_JOINT5",
    "LLEG_JOINT0",
    "LLEG_JOINT1",
    "LLEG_JOINT2",
    "LLEG_JOINT3",
    "LLEG_JOINT4",
    "LLEG_JOINT5",
    "CHEST_JOINT0",
    "CHEST_JOINT1",
    "HEAD_JOINT0",
    "HEAD_JOINT1",
    "RARM_JOINT0",
    "RARM_JOINT1",
    "RARM_JOINT2",
    "RARM_JOINT3",
    "RARM_JOINT4",
    "RARM_JOINT5",
    "RARM_JOINT6",
    "LARM_JOINT0",
    "LARM_JOINT1",
    "LARM_JOINT2",
    "LARM_JOINT3",
    "LARM_JOINT4",
    "LARM_JOINT5",
    "LARM_JOINT6",
];

/// Index in [`JOINT_NAMES`] of the first joint of each leg, `[right, left]`.
const LEG_FIRST_JOINT: Feet<usize> = Feet { right: 0, left: 6 };

/// Ids and addresses of everything the controller reads or drives.
#[derive(Debug, Clone)]
pub struct RobotIndex {
    /// The free-floating base body.
    pub waist_body: usize,
    /// The upper torso (`CHEST_LINK1`), where a force can act at the chest.
    pub chest_body: usize,
    /// Total mass of the robot (the waist's subtree) \[kg\].
    pub mass: f64,
    /// `qpos` address of the free joint (position then quaternion).
    pub root_qpos: usize,
    /// `qpos` address of each of the 30 joints, in [`JOINT_NAMES`] order.
    pub joint_qpos: [usize; 30],
    /// `qvel` (degree of freedom) address of each of the 30 joints, in [`JOINT_NAMES`] order.
    pub joint_dof: [usize; 30],
    /// Actuator id driving each of the 30 joints.
    pub actuator: [usize; 30],
    /// Ankle-roll body of each foot.
    pub foot_body: Feet<usize>,
    /// Sole geom of each foot.
    pub sole_geom: Feet<usize>,
    /// Sole-centre site of each foot.
    pub sole_site: Feet<usize>,
    /// Waist orientation sensor (framequat, w x y z).
    pub imu_quat: usize,
    /// Waist gyro (body-frame angular velocity).
    pub imu_gyro: usize,
    /// Keyframe of the half-sitting posture.
    pub half_sitting_key: usize,
    /// Joint angles of the half-sitting posture, in [`JOINT_NAMES`] order.
    pub half_sitting: [f64; 30],
    /// Joint limits `[lo, hi]` in [`JOINT_NAMES`] order.
    pub joint_range: [[f64; 2]; 30],
    /// `kv / kp` of each joint's position servo \[s\], in [`JOINT_NAMES`] order: the servo force
    /// `kp (ctrl - q) - kv q'` lags a moving target by this time (0 for another actuator kind).
    pub servo_lag: [f64; 30],
}

impl RobotIndex {
    /// Resolves every name; an unknown name is an error naming it.
    pub fn new(model: &Model) -> Result<RobotIndex, WorldError> {
        let id = |kind, name| model.name2id(kind, name).map_err(WorldError::from);
        let mut joint_qpos = [0; 30];
        let mut joint_dof = [0; 30];
        let mut actuator = [0; 30];
        let mut joint_range = [[0.0; 2]; 30];
        let mut servo_lag = [0.0; 30];
        for (i, name) in JOINT_NAMES.iter().enumerate() {
            let j = id(ObjType::Joint, name)?;
            joint_qpos[i] = to_index(model.jnt_qposadr()[j])?;
            joint_dof[i] = to_index(model.jnt_dofadr()[j])?;
            joint_range[i] = model.jnt_range()[j];
            actuator[i] = id(ObjType::Actuator, name)?;
            let (gain, bias) = (
                model.actuator_gainprm()[actuator[i]],
                model.actuator_biasprm()[actuator[i]],
            );
            let kp = gain[0];
            if kp > 0.0 && bias[1] == -kp && bias[2] <= 0.0 {
                servo_lag[i] = -bias[2] / kp;
            }
        }
        let root = id(ObjType::Joint, "root")?;
        let key = id(ObjType::Key, "half_sitting")?;
        let key_qpos = model.key_qpos(key)?;
        let mut half_sitting = [0.0; 30];
        for (q, adr) in half_sitting.iter_mut().zip(joint_qpos) {
            *q = key_qpos[adr];
        }
        let waist_body = id(ObjType::Body, "WAIST")?;
        Ok(RobotIndex {
            waist_body,
            chest_body: id(ObjType::Body, "CHEST_LINK1")?,
            mass: model.body_subtreemass()[waist_body],
            root_qpos: to_index(model.jnt_qposadr()[root])?,
            joint_qpos,
            joint_dof,
            actuator,
            foot_body: Feet {
                right: id(ObjType::Body, "RLEG_LINK5")?,
                left: id(ObjType::Body, "LLEG_LINK5")?,
            },
            sole_geom: Feet {
                right: id(ObjType::Geom, SOLE_GEOMS.right)?,
                left: id(ObjType::Geom, SOLE_GEOMS.left)?,
            },
            sole_site: Feet {
                right: id(ObjType::Site, "RLEG_SOLE")?,
                left: id(ObjType::Site, "LLEG_SOLE")?,
            },
            imu_quat: id(ObjType::Sensor, "waist_quat")?,
            imu_gyro: id(ObjType::Sensor, "waist_gyro")?,
            half_sitting_key: key,
            half_sitting,
            joint_range,
            servo_lag,
        })
    }

    /// Index range in [`JOINT_NAMES`] of the six joints of a leg.
    pub fn leg_joints(side: Side) -> std::ops::Range<usize> {
        let first = LEG_FIRST_JOINT[side];
        first..first + 6
    }

    /// Joint limits of a leg, in leg joint order.
    pub fn leg_limits(&self, side: Side) -> [[f64; 2]; 6] {
        let mut out = [[0.0; 2]; 6];
        out.copy_from_slice(&self.joint_range[Self::leg_joints(side)]);
        out
    }
}

fn to_index(adr: i32) -> Result<usize, WorldError> {
    usize::try_from(adr).map_err(|_| WorldError::ModelAddress(adr))
}

/// Half-size `[x, y]` of each sole \[m\], from the size of its box geom (the outline the
/// sole-edge fraction and the `zmp_tracking.png` figure use). Errors if a half-size is not
/// finite and positive.
pub fn sole_half_sizes(model: &Model, robot: &RobotIndex) -> Result<Feet<[f64; 2]>, WorldError> {
    let sizes = model.geom_size();
    let sole_half = robot.sole_geom.map(|g| [sizes[g][0], sizes[g][1]]);
    if sole_half
        .iter()
        .flat_map(|(_, h)| h)
        .any(|v| !(v.is_finite() && *v > 0.0))
    {
        return Err(WorldError::RobotModel(format!(
            "sole geoms must be boxes with positive half-sizes, got {sole_half:?}"
        )));
    }
    Ok(sole_half)
}
