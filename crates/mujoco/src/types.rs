//! Typed versions of MuJoCo's object, joint, geom and warning enums.

use mujoco_sys::{mjtGeom_, mjtJoint_, mjtObj_, mjtWarning_};

/// Kinds of named model objects (`mjtObj`), for [`crate::Model::name2id`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ObjType {
    Body,
    Joint,
    Dof,
    Geom,
    Site,
    Camera,
    Light,
    Mesh,
    HField,
    Material,
    Equality,
    Tendon,
    Actuator,
    Sensor,
    Numeric,
    Text,
    Key,
}

impl ObjType {
    pub(crate) fn raw(self) -> i32 {
        let t = match self {
            ObjType::Body => mjtObj_::mjOBJ_BODY,
            ObjType::Joint => mjtObj_::mjOBJ_JOINT,
            ObjType::Dof => mjtObj_::mjOBJ_DOF,
            ObjType::Geom => mjtObj_::mjOBJ_GEOM,
            ObjType::Site => mjtObj_::mjOBJ_SITE,
            ObjType::Camera => mjtObj_::mjOBJ_CAMERA,
            ObjType::Light => mjtObj_::mjOBJ_LIGHT,
            ObjType::Mesh => mjtObj_::mjOBJ_MESH,
            ObjType::HField => mjtObj_::mjOBJ_HFIELD,
            ObjType::Material => mjtObj_::mjOBJ_MATERIAL,
            ObjType::Equality => mjtObj_::mjOBJ_EQUALITY,
            ObjType::Tendon => mjtObj_::mjOBJ_TENDON,
            ObjType::Actuator => mjtObj_::mjOBJ_ACTUATOR,
            ObjType::Sensor => mjtObj_::mjOBJ_SENSOR,
            ObjType::Numeric => mjtObj_::mjOBJ_NUMERIC,
            ObjType::Text => mjtObj_::mjOBJ_TEXT,
            ObjType::Key => mjtObj_::mjOBJ_KEY,
        };
        // The enum values are small (< 30), so the conversion is exact.
        t as i32
    }

    /// Lower-case name used in error messages.
    pub fn label(self) -> &'static str {
        match self {
            ObjType::Body => "body",
            ObjType::Joint => "joint",
            ObjType::Dof => "dof",
            ObjType::Geom => "geom",
            ObjType::Site => "site",
            ObjType::Camera => "camera",
            ObjType::Light => "light",
            ObjType::Mesh => "mesh",
            ObjType::HField => "hfield",
            ObjType::Material => "material",
            ObjType::Equality => "equality",
            ObjType::Tendon => "tendon",
            ObjType::Actuator => "actuator",
            ObjType::Sensor => "sensor",
            ObjType::Numeric => "numeric",
            ObjType::Text => "text",
            ObjType::Key => "keyframe",
        }
    }
}

/// Joint types (`mjtJoint`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum JointType {
    /// 7 qpos (position, unit quaternion w x y z), 6 dofs.
    Free,
    /// 4 qpos (unit quaternion), 3 dofs.
    Ball,
    /// 1 qpos, 1 dof, translation.
    Slide,
    /// 1 qpos, 1 dof, rotation.
    Hinge,
}

impl JointType {
    /// From the raw `jnt_type` value; `None` for a value MuJoCo 2.2.2 does not define.
    pub fn from_raw(t: i32) -> Option<JointType> {
        match u32::try_from(t).ok()? {
            mjtJoint_::mjJNT_FREE => Some(JointType::Free),
            mjtJoint_::mjJNT_BALL => Some(JointType::Ball),
            mjtJoint_::mjJNT_SLIDE => Some(JointType::Slide),
            mjtJoint_::mjJNT_HINGE => Some(JointType::Hinge),
            _ => None,
        }
    }

    /// Number of `qpos` entries of this joint type.
    pub fn nq(self) -> usize {
        match self {
            JointType::Free => 7,
            JointType::Ball => 4,
            JointType::Slide | JointType::Hinge => 1,
        }
    }

    /// Number of degrees of freedom (`qvel` entries) of this joint type.
    pub fn nv(self) -> usize {
        match self {
            JointType::Free => 6,
            JointType::Ball => 3,
            JointType::Slide | JointType::Hinge => 1,
        }
    }
}

/// Geometric primitive types (`mjtGeom`), for drawing model geometry.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum GeomType {
    Plane,
    HField,
    Sphere,
    Capsule,
    Ellipsoid,
    Cylinder,
    Box,
    Mesh,
}

impl GeomType {
    /// From the raw `geom_type` value; `None` for a value that is not a model geom type.
    pub fn from_raw(t: i32) -> Option<GeomType> {
        match u32::try_from(t).ok()? {
            mjtGeom_::mjGEOM_PLANE => Some(GeomType::Plane),
            mjtGeom_::mjGEOM_HFIELD => Some(GeomType::HField),
            mjtGeom_::mjGEOM_SPHERE => Some(GeomType::Sphere),
            mjtGeom_::mjGEOM_CAPSULE => Some(GeomType::Capsule),
            mjtGeom_::mjGEOM_ELLIPSOID => Some(GeomType::Ellipsoid),
            mjtGeom_::mjGEOM_CYLINDER => Some(GeomType::Cylinder),
            mjtGeom_::mjGEOM_BOX => Some(GeomType::Box),
            mjtGeom_::mjGEOM_MESH => Some(GeomType::Mesh),
            _ => None,
        }
    }
}

/// Warnings MuJoCo counts in `mjData.warning` (`mjtWarning`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Warning {
    /// (Near) singular inertia matrix.
    Inertia,
    /// Too many contacts for the contact buffer.
    ContactFull,
    /// Too many constraints for the constraint buffer.
    ConstraintFull,
    /// Too many visual geoms.
    VGeomFull,
    /// Bad number in `qpos` (MuJoCo resets the data).
    BadQpos,
    /// Bad number in `qvel` (MuJoCo resets the data).
    BadQvel,
    /// Bad number in `qacc`: the simulation diverged (MuJoCo resets the data).
    BadQacc,
    /// Bad number in `ctrl` (MuJoCo zeroes the controls).
    BadCtrl,
}

impl Warning {
    pub(crate) fn index(self) -> usize {
        let w = match self {
            Warning::Inertia => mjtWarning_::mjWARN_INERTIA,
            Warning::ContactFull => mjtWarning_::mjWARN_CONTACTFULL,
            Warning::ConstraintFull => mjtWarning_::mjWARN_CNSTRFULL,
            Warning::VGeomFull => mjtWarning_::mjWARN_VGEOMFULL,
            Warning::BadQpos => mjtWarning_::mjWARN_BADQPOS,
            Warning::BadQvel => mjtWarning_::mjWARN_BADQVEL,
            Warning::BadQacc => mjtWarning_::mjWARN_BADQACC,
            Warning::BadCtrl => mjtWarning_::mjWARN_BADCTRL,
        };
        // All values are < mjNWARNING = 8.
        w as usize
    }
}
