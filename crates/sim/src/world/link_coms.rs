//! The centres of mass of the robot's links for a waist pose and the 30 joint targets: the part
//! of MuJoCo's `mj_kinematics` that gives `xipos` for the bodies of the robot's tree, without
//! `mjData`, geoms, sites, rotation matrices or the rest of the scene. The controller's
//! whole-body CoM solve and the multibody ZMP ([`crate::control::multibody`]) need nothing else.
//!
//! Built once from the compiled model: for each body of the robot's tree (the bodies whose top
//! body is the waist, in model order, parents first) its frame in its parent's (`body_pos`,
//! `body_quat`), its joints and its centre of mass (`body_ipos`). As in `mj_kinematics`, a
//! hinge turns the body by `q - qpos0` about `jnt_axis` through `jnt_pos`, a slide moves it by
//! `q - qpos0` along `jnt_axis` (both in the body frame, after the body's earlier joints), and
//! the waist's free joint is the waist pose itself (`body_pos` and `body_quat` of the waist
//! play no part). A joint of the tree that is not one of the 30 of
//! [`crate::world::robot::JOINT_NAMES`] (none in the built-in model) stays where the `qpos`
//! given at construction puts it.
//!
//! Cheap by caching: each body's pose in the waist frame is kept from the last call and
//! recomputed only when a joint target between it and the waist changed (compared bit for bit).
//! During a walk only the twelve leg joints change (the controller holds chest, head and arms
//! at their half-sitting targets), so a call recomputes the two leg chains and moves every
//! link CoM by the waist pose. The result does not depend on that: any change of any target is
//! seen and recomputed, only the cost grows. Allocation-free after construction.
//!
//! Units: metres, radians (metres for a slide), world frame.

use std::ops::Range;

use mujoco::{JointType, Model};
use nalgebra::{Isometry3, Point3, Quaternion, Translation3, Unit, UnitQuaternion, Vector3};

use crate::world::error::WorldError;
use crate::world::robot::RobotIndex;

/// How one joint moves the body that carries it (body frame, after the body's earlier joints).
#[derive(Debug, Clone, Copy)]
enum LinkJoint {
    /// Rotation by `q - zero` about `axis` through `anchor`, `q` the joint target `target`.
    Hinge {
        target: usize,
        axis: Unit<Vector3<f64>>,
        anchor: Vector3<f64>,
        zero: f64,
    },
    /// A [`LinkJoint::Hinge`] whose axis passes through the body's origin (`jnt_pos` zero, as
    /// for every joint of the built-in model): the motion is the rotation alone, so the body's
    /// translation stays as it is (the general form would add `R 0` to it).
    Pivot {
        target: usize,
        axis: Unit<Vector3<f64>>,
        zero: f64,
    },
    /// Translation by `q - zero` along `axis`, `q` the joint target `target`.
    Slide {
        target: usize,
        axis: Vector3<f64>,
        zero: f64,
    },
    /// A joint that is not driven by a target: fixed at its construction-time displacement.
    Fixed(Isometry3<f64>),
}

/// One body of the robot's tree.
#[derive(Debug, Clone)]
struct Link {
    /// Body id in the model (row of the output).
    body: usize,
    /// Index in [`LinkComs::links`] of the parent link; `None` for the waist.
    parent: Option<usize>,
    /// The body frame in the parent's frame before the body's joints (identity for the waist).
    parent_from_body: Isometry3<f64>,
    /// The body's joints, a range of [`LinkComs::joints`].
    joints: Range<usize>,
    /// Centre of mass in the body frame.
    ipos: Point3<f64>,
}

/// Forward kinematics of the link centres of mass of the robot (see the module documentation).
#[derive(Debug, Clone)]
pub struct LinkComs {
    /// The robot's bodies, parents before children; the waist first.
    links: Vec<Link>,
    /// The joints of all links, link after link.
    joints: Vec<LinkJoint>,
    /// Pose of each link in the waist frame, from the targets in `cached`.
    waist_from_link: Vec<Isometry3<f64>>,
    /// Centre of mass of each link in the waist frame, from the targets in `cached`.
    waist_com: Vec<Point3<f64>>,
    /// Whether each link's waist-frame pose must be recomputed in the current call.
    stale: Vec<bool>,
    /// The joint targets `waist_from_link` was computed for; `None` before the first call.
    cached: Option<[f64; 30]>,
    /// Link CoM positions in the world frame, one row per body of the model (`Data::xipos`
    /// layout); rows of bodies outside the robot's tree stay zero.
    xipos: Vec<[f64; 3]>,
}

impl LinkComs {
    /// The link CoM kinematics of the robot `robot` of `model`. `qpos` (length `nq`, e.g. the
    /// settled state) holds the joints of the robot's tree that are not among the 30 targets.
    ///
    /// Errors ([`WorldError::RobotModel`]): `qpos` has the wrong length, the waist's only joint
    /// is not the free joint at [`RobotIndex::root_qpos`], a target joint is not a hinge or a
    /// slide, or another free joint lies in the tree.
    pub fn new(model: &Model, robot: &RobotIndex, qpos: &[f64]) -> Result<LinkComs, WorldError> {
        let bad = |reason: String| WorldError::RobotModel(reason);
        if qpos.len() != model.nq() {
            return Err(bad(format!(
                "link CoM kinematics: qpos has {} entries, the model {}",
                qpos.len(),
                model.nq()
            )));
        }
        let waist = robot.waist_body;
        let (parent_id, root_id) = (model.body_parentid(), model.body_rootid());
        let (jnt_adr, jnt_num) = (model.body_jntadr(), model.body_jntnum());
        let qpos_adr = model.jnt_qposadr();
        let index = |adr: i32| usize::try_from(adr).map_err(|_| WorldError::ModelAddress(adr));
        let mut links: Vec<Link> = Vec::new();
        let mut joints = Vec::new();
        // Link index of each body of the tree.
        let mut link_of = vec![None; model.nbody()];
        for body in 0..model.nbody() {
            if index(root_id[body])? != waist {
                continue;
            }
            let first = index(jnt_adr[body])?;
            let count = index(jnt_num[body])?;
            let body_joints = first..first + count;
            let start = joints.len();
            let (parent, parent_from_body) = if body == waist {
                let free = count == 1
                    && model.joint_type(first) == Some(JointType::Free)
                    && index(qpos_adr[first])? == robot.root_qpos;
                if !free {
                    return Err(bad(
                        "link CoM kinematics: the waist's only joint must be the free joint \
                         \"root\""
                            .into(),
                    ));
                }
                (None, Isometry3::identity())
            } else {
                let parent = link_of
                    .get(index(parent_id[body])?)
                    .copied()
                    .flatten()
                    .ok_or_else(|| bad(format!("body {body} comes before its parent")))?;
                let [w, x, y, z] = model.body_quat()[body];
                let offset = Isometry3::from_parts(
                    Translation3::from(Vector3::from(model.body_pos()[body])),
                    UnitQuaternion::from_quaternion(Quaternion::new(w, x, y, z)),
                );
                for j in body_joints {
                    let adr = index(qpos_adr[j])?;
                    let target = robot.joint_qpos.iter().position(|a| *a == adr);
                    joints.push(link_joint(model, j, adr, target, qpos)?);
                }
                (Some(parent), offset)
            };
            link_of[body] = Some(links.len());
            links.push(Link {
                body,
                parent,
                parent_from_body,
                joints: start..joints.len(),
                ipos: Point3::from(model.body_ipos()[body]),
            });
        }
        let n = links.len();
        Ok(LinkComs {
            links,
            joints,
            waist_from_link: vec![Isometry3::identity(); n],
            waist_com: vec![Point3::origin(); n],
            stale: vec![true; n],
            cached: None,
            xipos: vec![[0.0; 3]; model.nbody()],
        })
    }

    /// The link CoM positions (one row per body of the model, as `Data::xipos` after
    /// `mj_kinematics`; rows outside the robot's tree zero) with the waist at `waist` (world
    /// frame) and the joints at `targets` ([`crate::world::robot::JOINT_NAMES`] order).
    /// Allocation-free; never panics (non-finite input gives non-finite positions).
    pub fn update(&mut self, waist: &Isometry3<f64>, targets: &[f64; 30]) -> &[[f64; 3]] {
        let mut changed = [true; 30];
        if let Some(cached) = &self.cached {
            for ((c, t), old) in changed.iter_mut().zip(targets).zip(cached) {
                *c = t.to_bits() != old.to_bits();
            }
        }
        for i in 0..self.links.len() {
            let link = &self.links[i];
            let parent_stale = link.parent.is_some_and(|p| self.stale[p]);
            let moved = self.joints[link.joints.clone()].iter().any(|j| match j {
                LinkJoint::Hinge { target, .. }
                | LinkJoint::Pivot { target, .. }
                | LinkJoint::Slide { target, .. } => changed[*target],
                LinkJoint::Fixed(_) => false,
            });
            let stale = self.cached.is_none() || parent_stale || moved;
            self.stale[i] = stale;
            if !stale {
                continue;
            }
            let mut pose = match link.parent {
                Some(p) => self.waist_from_link[p] * link.parent_from_body,
                None => link.parent_from_body,
            };
            for joint in &self.joints[link.joints.clone()] {
                move_by(&mut pose, joint, targets);
            }
            self.waist_from_link[i] = pose;
            self.waist_com[i] = pose * link.ipos;
        }
        self.cached = Some(*targets);
        let rotation = waist.rotation.to_rotation_matrix();
        let shift = waist.translation.vector;
        for (link, com) in self.links.iter().zip(&self.waist_com) {
            let p = rotation * com.coords + shift;
            if let Some(row) = self.xipos.get_mut(link.body) {
                *row = [p.x, p.y, p.z];
            }
        }
        &self.xipos
    }

    /// The link CoM positions of the last [`LinkComs::update`] (zero before the first).
    pub fn xipos(&self) -> &[[f64; 3]] {
        &self.xipos
    }
}

/// How joint `j` of `model` (first `qpos` entry `adr`) moves its body: driven by joint target
/// `target` if it is one of the 30, else fixed where `qpos` puts it.
fn link_joint(
    model: &Model,
    j: usize,
    adr: usize,
    target: Option<usize>,
    qpos: &[f64],
) -> Result<LinkJoint, WorldError> {
    let axis = Vector3::from(model.jnt_axis()[j]);
    let anchor = Vector3::from(model.jnt_pos()[j]);
    let zero = model.qpos0().get(adr).copied().unwrap_or(0.0);
    let q = qpos.get(adr).copied().unwrap_or(0.0);
    let unsupported = |what: &str| {
        WorldError::RobotModel(format!(
            "link CoM kinematics: joint {j} of the robot's tree is {what}"
        ))
    };
    Ok(match (model.joint_type(j), target) {
        (Some(JointType::Hinge), Some(target)) if anchor == Vector3::zeros() => LinkJoint::Pivot {
            target,
            axis: Unit::new_normalize(axis),
            zero,
        },
        (Some(JointType::Hinge), Some(target)) => LinkJoint::Hinge {
            target,
            axis: Unit::new_normalize(axis),
            anchor,
            zero,
        },
        (Some(JointType::Slide), Some(target)) => LinkJoint::Slide { target, axis, zero },
        (Some(JointType::Hinge), None) => LinkJoint::Fixed(turn_about(
            anchor,
            UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis), q - zero),
        )),
        (Some(JointType::Slide), None) => LinkJoint::Fixed(shift_along(axis, q - zero)),
        (Some(JointType::Ball), None) => {
            let [w, x, y, z] = match qpos.get(adr..adr + 4) {
                Some(&[w, x, y, z]) => [w, x, y, z],
                _ => return Err(WorldError::ModelAddress(i32::try_from(adr).unwrap_or(-1))),
            };
            let quat = Quaternion::new(w, x, y, z);
            // As mju_normalize4: a vanishing quaternion is the identity.
            let rotation = if quat.norm() < 1e-15 {
                UnitQuaternion::identity()
            } else {
                UnitQuaternion::from_quaternion(quat)
            };
            LinkJoint::Fixed(turn_about(anchor, rotation))
        }
        (Some(JointType::Ball), Some(_)) => return Err(unsupported("a ball joint with a target")),
        (Some(JointType::Free), _) => return Err(unsupported("a free joint")),
        (None, _) => return Err(unsupported("of an unknown type")),
    })
}

/// Rotation by `rotation` about the point `anchor` (which stays where it is).
fn turn_about(anchor: Vector3<f64>, rotation: UnitQuaternion<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(Translation3::from(anchor - rotation * anchor), rotation)
}

/// Translation by `distance` along `axis`.
fn shift_along(axis: Vector3<f64>, distance: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::from(axis * distance),
        UnitQuaternion::identity(),
    )
}

/// Moves the body frame `pose` by `joint` at `targets` (`pose` times the joint's motion).
fn move_by(pose: &mut Isometry3<f64>, joint: &LinkJoint, targets: &[f64; 30]) {
    let value = |target: usize| targets.get(target).copied().unwrap_or(f64::NAN);
    match *joint {
        LinkJoint::Hinge {
            target,
            axis,
            anchor,
            zero,
        } => {
            *pose *= turn_about(
                anchor,
                UnitQuaternion::from_axis_angle(&axis, value(target) - zero),
            );
        }
        LinkJoint::Pivot { target, axis, zero } => {
            pose.rotation *= UnitQuaternion::from_axis_angle(&axis, value(target) - zero);
        }
        LinkJoint::Slide { target, axis, zero } => *pose *= shift_along(axis, value(target) - zero),
        LinkJoint::Fixed(motion) => *pose *= motion,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::multibody::MultibodyZmp;
    use crate::world::kinematics::random_waist;
    use crate::world::robot::RobotIndex;
    use crate::world::scene::{load_scene, scene_xml, RobotModel, ROBOT_XML};
    use crate::world::terrain::Terrain;
    use mujoco::Data;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// Sets the waist pose and the joint targets in `data`'s `qpos`.
    fn set_qpos(data: &mut Data, robot: &RobotIndex, waist: &Isometry3<f64>, q: &[f64; 30]) {
        let root = robot.root_qpos;
        let qpos = data.qpos_mut();
        qpos[root..root + 3].copy_from_slice(waist.translation.vector.as_slice());
        let r = waist.rotation;
        qpos[root + 3..root + 7].copy_from_slice(&[r.w, r.i, r.j, r.k]);
        for (adr, v) in robot.joint_qpos.iter().zip(q) {
            qpos[*adr] = *v;
        }
    }

    /// Puts the robot in `data` at the waist pose and joint targets of `pose`, updates `links`
    /// for the same and checks them against MuJoCo ([`assert_matches_mujoco`]).
    fn check_pose(
        data: &mut Data,
        links: &mut LinkComs,
        zmp: &MultibodyZmp,
        robot: &RobotIndex,
        (waist, q): (&Isometry3<f64>, &[f64; 30]),
        call: usize,
    ) {
        set_qpos(data, robot, waist, q);
        data.kinematics_and_com();
        links.update(waist, q);
        assert_matches_mujoco(links, zmp, data, robot.waist_body, call);
    }

    /// Largest coordinate difference of two points.
    fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    }

    /// The link CoMs of the last update are MuJoCo's `xipos` in `data` (after
    /// `kinematics_and_com`) for the robot's bodies and zero for the others, and their
    /// whole-body CoM is MuJoCo's `subtree_com` of the waist, to 1e-12 m.
    fn assert_matches_mujoco(
        links: &LinkComs,
        zmp: &MultibodyZmp,
        data: &Data,
        waist: usize,
        call: usize,
    ) {
        let model = data.model();
        let rows = links.xipos().iter().zip(data.xipos()).enumerate();
        for (body, (ours, theirs)) in rows {
            let expected = if model.body_rootid()[body] as usize == waist {
                *theirs
            } else {
                [0.0; 3]
            };
            let error = distance(ours, &expected);
            assert!(
                error < 1e-12,
                "call {call}, body {body}: {ours:?} {expected:?}"
            );
        }
        assert_eq!(links.xipos().len(), model.nbody());
        let (com, expected) = (zmp.com(links.xipos()), data.subtree_com()[waist]);
        assert!(distance(&com, &expected) < 1e-12, "{com:?} {expected:?}");
    }

    /// Every robot body's CoM and the whole-body CoM against MuJoCo's `mj_kinematics` and
    /// `mj_comPos`, for random waist poses and joint angles over the joint ranges; between
    /// fully random configurations, calls that change only the legs (the cached path of a
    /// walk) or one upper-body joint.
    fn check_against_mujoco(model: &mujoco::Model, seed: u64) {
        let robot = RobotIndex::new(model).unwrap();
        let mut data = Data::new(model);
        data.reset_keyframe(robot.half_sitting_key).unwrap();
        let mut links = LinkComs::new(model, &robot, data.qpos()).unwrap();
        let zmp = MultibodyZmp::new(model, robot.waist_body, 0.005);
        let tree = model.body_rootid().iter();
        let bodies = tree.filter(|r| **r as usize == robot.waist_body).count();
        assert_eq!(links.links.len(), bodies);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut q = robot.half_sitting;
        for k in 0..60 {
            let joints = match k % 3 {
                0 => 0..30,
                1 => 0..12,
                _ => {
                    let j = rng.random_range(12..30);
                    j..j + 1
                }
            };
            for j in joints {
                let [lo, hi] = robot.joint_range[j];
                q[j] = rng.random_range(lo..hi);
            }
            let waist = random_waist(&mut rng, 0.8);
            check_pose(&mut data, &mut links, &zmp, &robot, (&waist, &q), k);
        }
    }

    #[test]
    fn link_coms_are_mujocos_xipos() {
        for terrain in [Terrain::flat(), Terrain::random(7, 0.03, 0.2, 12).unwrap()] {
            let model = load_scene(&RobotModel::Embedded, &terrain).unwrap();
            check_against_mujoco(&model, 20240611);
        }
    }

    /// Joints with a reference angle, a driven hinge whose axis does not pass through its
    /// body's origin (`RLEG_JOINT3`: the general [`LinkJoint::Hinge`], the other driven hinges
    /// are [`LinkJoint::Pivot`]s), a joint the controller does not drive (held at the
    /// construction's `qpos`), a body with two joints (hinge and slide) and a ball joint.
    #[test]
    fn link_coms_follow_references_and_undriven_joints() {
        let extra = r#"<body name="EXTRA_LINK0" pos="0.1 0.05 0.2" quat="0.9 0.1 0.3 -0.2">
              <joint name="EXTRA_HINGE" type="hinge" limited="false" axis="0.3 1 0.2" pos="0.02 -0.01 0.03" ref="0.4"/>
              <joint name="EXTRA_SLIDE" type="slide" limited="false" axis="0 0.6 0.8" ref="0.01"/>
              <geom type="box" size="0.02 0.02 0.02" pos="0.05 0 0" mass="0.7"/>
              <body name="EXTRA_LINK1" pos="0 0 -0.1">
                <joint name="EXTRA_BALL" type="ball" limited="false" pos="0.01 0.02 0"/>
                <geom type="box" size="0.02 0.02 0.02" pos="0.03 0.01 -0.05" mass="0.4"/>
              </body>
            </body>
          <body name="HEAD_LINK0""#;
        let xml = ROBOT_XML
            .replacen(r#"<body name="HEAD_LINK0""#, extra, 1)
            .replacen(
                r#"<joint name="RLEG_JOINT3" class="leg""#,
                r#"<joint name="RLEG_JOINT3" class="leg" ref="0.3" pos="0.01 0 0.02""#,
                1,
            )
            .replacen(
                r#"<joint name="CHEST_JOINT1" class="chest""#,
                r#"<joint name="CHEST_JOINT1" class="chest" ref="-0.2""#,
                1,
            );
        // The keyframe gets the undriven joints' values (after the chest's in qpos order),
        // away from their references.
        let key = xml.find(r#"<key name="half_sitting""#).unwrap();
        let start = key + xml[key..].find(r#"qpos=""#).unwrap() + 6;
        let end = start + xml[start..].find('"').unwrap();
        let mut key_qpos: Vec<&str> = xml[start..end].split_whitespace().collect();
        let held_extra = ["-0.3", "0.05", "0.8", "-0.2", "0.4", "0.1"];
        key_qpos.splice(21..21, held_extra);
        let xml = format!("{}{}{}", &xml[..start], key_qpos.join(" "), &xml[end..]);
        let model =
            mujoco::Model::from_xml_str(&scene_xml(&xml, &Terrain::flat()).unwrap()).unwrap();
        let hinge = model
            .name2id(mujoco::ObjType::Joint, "EXTRA_HINGE")
            .unwrap();
        let hinge_adr = model.jnt_qposadr()[hinge] as usize;
        assert_eq!(hinge_adr, 21);
        assert_eq!(model.qpos0()[hinge_adr], 0.4);
        let robot = RobotIndex::new(&model).unwrap();
        let mut data = Data::new(&model);
        data.reset_keyframe(robot.half_sitting_key).unwrap();
        assert_eq!(data.qpos()[hinge_adr], -0.3);
        let held: Vec<f64> = data.qpos().to_vec();
        let mut links = LinkComs::new(&model, &robot, &held).unwrap();
        let general = links.joints.iter();
        let general = general.filter(|j| matches!(j, LinkJoint::Hinge { .. }));
        assert_eq!(
            general.count(),
            1,
            "RLEG_JOINT3 alone turns about an anchor"
        );
        let zmp = MultibodyZmp::new(&model, robot.waist_body, 0.005);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for k in 0..20 {
            let mut q = robot.half_sitting;
            for (j, v) in q.iter_mut().enumerate() {
                let [lo, hi] = robot.joint_range[j];
                *v = rng.random_range(lo..hi);
            }
            let waist = random_waist(&mut rng, 0.8);
            data.qpos_mut().copy_from_slice(&held);
            check_pose(&mut data, &mut links, &zmp, &robot, (&waist, &q), k);
        }
    }

    #[test]
    fn a_qpos_of_the_wrong_length_is_refused() {
        let model = load_scene(&RobotModel::Embedded, &Terrain::flat()).unwrap();
        let robot = RobotIndex::new(&model).unwrap();
        let short = vec![0.0; model.nq() - 1];
        assert!(matches!(
            LinkComs::new(&model, &robot, &short),
            Err(WorldError::RobotModel(_))
        ));
    }
}
