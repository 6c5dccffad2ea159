//! A URDF of the loaded model, published on `/robot_description`.

use mujoco::{GeomType, JointType, ObjType};

use super::frames::{body_names, rpy};
use crate::log::LogError;

/// A URDF of `model`: one link per body (mass and CoM, visual boxes, cylinders, spheres and
/// capsules from the geoms), one joint per non-world body. The joint origin is the body frame in
/// its parent at the reference configuration (`body_pos`/`body_quat`); hinge joints become
/// revolute (continuous if unlimited) with `jnt_axis` and `jnt_range`, slides prismatic, the free
/// joint floating, a ball joint spherical and a body without joint fixed. The effort limit is the
/// force range of the joint's actuator (0 if none); the velocity limit is unknown to the model
/// and written as 0. URDF rotates about the link origin, so a MuJoCo joint anchor (`jnt_pos`)
/// away from the body origin is not represented; it only matters without `/tf`.
pub fn robot_urdf(model: &mujoco::Model) -> Result<String, LogError> {
    let names = body_names(model);
    let mut links: Vec<urdf_rs::Link> = names
        .iter()
        .enumerate()
        .map(|(i, name)| urdf_rs::Link {
            name: name.clone(),
            inertial: urdf_rs::Inertial {
                origin: urdf_rs::Pose {
                    xyz: urdf_rs::Vec3(model.body_ipos()[i]),
                    rpy: urdf_rs::Vec3([0.0; 3]),
                },
                mass: urdf_rs::Mass {
                    value: model.body_mass()[i],
                },
                inertia: urdf_rs::Inertia::default(),
            },
            visual: Vec::new(),
            collision: Vec::new(),
        })
        .collect();
    for g in 0..model.ngeom() {
        let body = usize::try_from(model.geom_bodyid()[g]).unwrap_or(0);
        if body == 0 {
            continue; // ground and other world geoms are drawn on /terrain
        }
        let size = model.geom_size()[g];
        let geometry = match model.geom_type_of(g) {
            Some(GeomType::Box) => urdf_rs::Geometry::Box {
                size: urdf_rs::Vec3([2.0 * size[0], 2.0 * size[1], 2.0 * size[2]]),
            },
            Some(GeomType::Sphere) => urdf_rs::Geometry::Sphere { radius: size[0] },
            Some(GeomType::Cylinder) => urdf_rs::Geometry::Cylinder {
                radius: size[0],
                length: 2.0 * size[1],
            },
            Some(GeomType::Capsule) => urdf_rs::Geometry::Capsule {
                radius: size[0],
                length: 2.0 * size[1],
            },
            _ => continue,
        };
        let rgba = model.geom_rgba()[g].map(decimal_f64);
        links[body].visual.push(urdf_rs::Visual {
            name: model.id2name(ObjType::Geom, g).map(str::to_owned),
            origin: urdf_rs::Pose {
                xyz: urdf_rs::Vec3(model.geom_pos()[g]),
                rpy: urdf_rs::Vec3(rpy(model.geom_quat()[g])),
            },
            geometry,
            material: Some(urdf_rs::Material {
                name: format!("geom{g}"),
                color: Some(urdf_rs::Color {
                    rgba: urdf_rs::Vec4(rgba),
                }),
                texture: None,
            }),
        });
    }
    let mut joints = Vec::with_capacity(names.len().saturating_sub(1));
    for (i, child) in names.iter().enumerate().skip(1) {
        let parent = usize::try_from(model.body_parentid()[i]).unwrap_or(0);
        let jnt_count = usize::try_from(model.body_jntnum()[i]).unwrap_or(0);
        let origin = urdf_rs::Pose {
            xyz: urdf_rs::Vec3(model.body_pos()[i]),
            rpy: urdf_rs::Vec3(rpy(model.body_quat()[i])),
        };
        let mut joint = urdf_rs::Joint {
            name: format!("{child}_fixed"),
            joint_type: urdf_rs::JointType::Fixed,
            origin,
            parent: urdf_rs::LinkName {
                link: names[parent].clone(),
            },
            child: urdf_rs::LinkName {
                link: child.clone(),
            },
            axis: urdf_rs::Axis::default(),
            limit: urdf_rs::JointLimit::default(),
            calibration: None,
            dynamics: None,
            mimic: None,
            safety_controller: None,
        };
        match jnt_count {
            0 => {}
            1 => {
                let j = usize::try_from(model.body_jntadr()[i]).unwrap_or(0);
                joint.name = model
                    .id2name(ObjType::Joint, j)
                    .map_or_else(|| format!("joint{j}"), str::to_owned);
                joint.axis = urdf_rs::Axis {
                    xyz: urdf_rs::Vec3(model.jnt_axis()[j]),
                };
                let limited = model.jnt_limited()[j] != 0;
                joint.joint_type = match model.joint_type(j) {
                    Some(JointType::Free) => urdf_rs::JointType::Floating,
                    Some(JointType::Ball) => urdf_rs::JointType::Spherical,
                    Some(JointType::Slide) => urdf_rs::JointType::Prismatic,
                    Some(JointType::Hinge) if limited => urdf_rs::JointType::Revolute,
                    Some(JointType::Hinge) => urdf_rs::JointType::Continuous,
                    None => {
                        return Err(LogError::Record(format!(
                            "joint {} has an unknown type",
                            joint.name
                        )))
                    }
                };
                if limited {
                    let [lower, upper] = model.jnt_range()[j];
                    joint.limit.lower = lower;
                    joint.limit.upper = upper;
                }
                joint.limit.effort = joint_effort(model, j);
            }
            n => {
                return Err(LogError::Record(format!(
                    "body {child} has {n} joints; a URDF link has one"
                )))
            }
        }
        joints.push(joint);
    }
    let robot = urdf_rs::Robot {
        name: "robot".to_owned(),
        version: None,
        links,
        joints,
        materials: Vec::new(),
    };
    urdf_rs::write_to_string(&robot).map_err(|e| LogError::Encode {
        what: "URDF",
        reason: e.to_string(),
    })
}

/// `x` as the `f64` of its shortest decimal form, so a colour written as 0.8 in the model
/// stays 0.8 in the log instead of 0.800000011920929.
pub fn decimal_f64(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

/// Largest force magnitude of the actuator driving joint `j`, 0 if none drives it.
fn joint_effort(model: &mujoco::Model, j: usize) -> f64 {
    model
        .actuator_trnid()
        .iter()
        .zip(model.actuator_forcerange())
        .filter(|(trn, _)| usize::try_from(trn[0]).ok() == Some(j))
        .map(|(_, range)| range[0].abs().max(range[1].abs()))
        .find(|v| v.is_finite())
        .unwrap_or(0.0)
}
