//! Foxglove message types, serialised as JSON with the field names of Foxglove's schemas
//! (`foxglove.FrameTransforms`, `foxglove.SceneUpdate`, `foxglove.Log`, `std_msgs/msg/String`).

use serde::Serialize;

/// `foxglove.Log` levels.
pub const LOG_INFO: u8 = 2;
pub const LOG_WARNING: u8 = 3;
pub const LOG_ERROR: u8 = 4;

/// `foxglove.LinePrimitive` type: closed polygon.
pub const LINE_LOOP: u8 = 1;

/// A never-used primitive type, for the primitive lists this logger leaves empty.
#[derive(Serialize)]
pub enum Unused {}

#[derive(Serialize, Clone, Copy)]
pub struct Time {
    pub sec: u64,
    pub nsec: u32,
}

impl Time {
    pub const ZERO: Time = Time { sec: 0, nsec: 0 };

    pub fn from_ns(ns: u64) -> Time {
        Time {
            sec: ns / 1_000_000_000,
            // The remainder is below 1e9 and fits.
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

#[derive(Serialize, Clone, Copy)]
pub struct Vector3 {
    pub x: f64,
    pub y: f64,
    pub z: f64,
}

impl From<[f64; 3]> for Vector3 {
    fn from([x, y, z]: [f64; 3]) -> Vector3 {
        Vector3 { x, y, z }
    }
}

#[derive(Serialize, Clone, Copy)]
pub struct Quaternion {
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub w: f64,
}

impl From<[f64; 4]> for Quaternion {
    /// From a MuJoCo quaternion (w x y z).
    fn from([w, x, y, z]: [f64; 4]) -> Quaternion {
        Quaternion { x, y, z, w }
    }
}

#[derive(Serialize, Clone, Copy)]
pub struct Pose {
    pub position: Vector3,
    pub orientation: Quaternion,
}

impl Pose {
    pub fn new(position: [f64; 3], quat: [f64; 4]) -> Pose {
        Pose {
            position: position.into(),
            orientation: quat.into(),
        }
    }

    pub fn at(position: [f64; 3]) -> Pose {
        Pose::new(position, [1.0, 0.0, 0.0, 0.0])
    }
}

#[derive(Serialize, Clone, Copy)]
pub struct Color {
    pub r: f64,
    pub g: f64,
    pub b: f64,
    pub a: f64,
}

impl Color {
    pub fn new(r: f64, g: f64, b: f64, a: f64) -> Color {
        Color { r, g, b, a }
    }
}

#[derive(Serialize)]
pub struct FrameTransform<'a> {
    pub timestamp: Time,
    pub parent_frame_id: &'a str,
    pub child_frame_id: &'a str,
    pub translation: Vector3,
    pub rotation: Quaternion,
}

#[derive(Serialize)]
pub struct FrameTransforms<'a> {
    pub transforms: Vec<FrameTransform<'a>>,
}

#[derive(Serialize)]
pub struct Cube {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

#[derive(Serialize)]
pub struct Sphere {
    pub pose: Pose,
    pub size: Vector3,
    pub color: Color,
}

#[derive(Serialize)]
pub struct Cylinder {
    pub pose: Pose,
    pub size: Vector3,
    pub bottom_scale: f64,
    pub top_scale: f64,
    pub color: Color,
}

impl Cylinder {
    /// A MuJoCo cylinder (radius, half-length) at `pose`, axis along its z.
    pub fn new(pose: Pose, size: [f64; 3], color: Color) -> Cylinder {
        Cylinder {
            pose,
            size: [2.0 * size[0], 2.0 * size[0], 2.0 * size[1]].into(),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color,
        }
    }
}

/// `foxglove.ArrowPrimitive`: the tail at the pose's position, pointing along its `+x`.
#[derive(Serialize)]
pub struct Arrow {
    pub pose: Pose,
    pub shaft_length: f64,
    pub shaft_diameter: f64,
    pub head_length: f64,
    pub head_diameter: f64,
    pub color: Color,
}

#[derive(Serialize)]
pub struct Line {
    #[serde(rename = "type")]
    pub line_type: u8,
    pub pose: Pose,
    pub thickness: f64,
    pub scale_invariant: bool,
    pub points: Vec<Vector3>,
    pub color: Color,
    pub colors: &'static [Color],
    pub indices: &'static [u32],
}

#[derive(Serialize)]
pub struct KeyValuePair {
    pub key: String,
    pub value: String,
}

#[derive(Serialize)]
pub struct SceneEntity {
    pub timestamp: Time,
    pub frame_id: String,
    pub id: String,
    pub lifetime: Time,
    pub frame_locked: bool,
    pub metadata: Vec<KeyValuePair>,
    pub arrows: Vec<Arrow>,
    pub cubes: Vec<Cube>,
    pub spheres: Vec<Sphere>,
    pub cylinders: Vec<Cylinder>,
    pub lines: Vec<Line>,
    pub triangles: &'static [Unused],
    pub texts: &'static [Unused],
    pub models: &'static [Unused],
}

impl SceneEntity {
    /// An empty entity that lives until replaced (lifetime 0).
    pub fn new(
        id: impl Into<String>,
        frame_id: impl Into<String>,
        timestamp: Time,
        frame_locked: bool,
    ) -> SceneEntity {
        SceneEntity {
            timestamp,
            frame_id: frame_id.into(),
            id: id.into(),
            lifetime: Time::ZERO,
            frame_locked,
            metadata: Vec::new(),
            arrows: Vec::new(),
            cubes: Vec::new(),
            spheres: Vec::new(),
            cylinders: Vec::new(),
            lines: Vec::new(),
            triangles: &[],
            texts: &[],
            models: &[],
        }
    }
}

#[derive(Serialize)]
pub struct SceneUpdate {
    pub deletions: &'static [Unused],
    pub entities: Vec<SceneEntity>,
}

impl SceneUpdate {
    pub fn one(entity: SceneEntity) -> SceneUpdate {
        SceneUpdate {
            deletions: &[],
            entities: vec![entity],
        }
    }
}

#[derive(Serialize)]
pub struct Log<'a> {
    pub timestamp: Time,
    pub level: u8,
    pub message: &'a str,
    pub name: &'a str,
    pub file: &'a str,
    pub line: u32,
}

#[derive(Serialize)]
pub struct StringMessage<'a> {
    pub data: &'a str,
}
