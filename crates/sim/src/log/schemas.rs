//! The JSON schemas embedded in the log with each channel.
//!
//! Foxglove's types use the official schemas as Foxglove publishes them (npm package
//! `@foxglove/schemas`, vendored in `foxglove/schemas/` with their version), byte for byte, so
//! that no viewer depends on a copy of ours. Only the two types that are not Foxglove's are
//! written here: `sim.State` and `std_msgs/msg/String`.

use serde_json::{json, Map, Value};

use super::record::{pattern_fields, state_fields, StateRecord};

/// Schema name and JSON schema of `foxglove.FrameTransforms`.
pub const FRAME_TRANSFORMS: (&str, &str) = (
    "foxglove.FrameTransforms",
    include_str!("../../../../foxglove/schemas/FrameTransforms.json"),
);

/// Schema name and JSON schema of `foxglove.SceneUpdate`.
pub const SCENE_UPDATE: (&str, &str) = (
    "foxglove.SceneUpdate",
    include_str!("../../../../foxglove/schemas/SceneUpdate.json"),
);

/// Schema name and JSON schema of `foxglove.Log`.
pub const LOG: (&str, &str) = (
    "foxglove.Log",
    include_str!("../../../../foxglove/schemas/Log.json"),
);

/// Schema name of the `/robot_description` messages (as in ROS 2, which Foxglove's URDF
/// support recognises).
pub const STRING_NAME: &str = "std_msgs/msg/String";

/// Schema name of the `/state` messages.
pub const STATE_NAME: &str = "sim.State";

/// JSON schema of `std_msgs/msg/String`: one string `data`.
pub fn string_schema() -> Value {
    json!({
        "title": STRING_NAME,
        "type": "object",
        "properties": { "data": { "type": "string" } },
        "required": ["data"]
    })
}

/// JSON schema of `sim.State`: one number per field of [`state_fields`] (always present) and
/// [`pattern_fields`] (present once the controller runs).
pub fn state_schema() -> Value {
    let record = StateRecord::default();
    let always = state_fields(&record);
    let pattern = pattern_fields(&record, 0.0);
    let properties: Map<String, Value> = always
        .iter()
        .chain(&pattern)
        .map(|(name, _)| ((*name).to_owned(), json!({ "type": "number" })))
        .collect();
    let required: Vec<&str> = always.iter().map(|(name, _)| *name).collect();
    json!({
        "title": STATE_NAME,
        "description": "One control period of a walk, SI units, world frame. The pattern \
            fields (tau, tau_minus_t, t_control, *_ref_*, zmp_exp_*, paux_*, uaux_*, \
            foothold_*, force_est_*) are absent while the robot settles before the controller \
            starts; t_control is the time since the controller started and tau_minus_t = tau - \
            t_control. force_* is the external force applied, force_est_* the controller's \
            estimate of it, paux_force_* the Section II.A term of paux.",
        "type": "object",
        "properties": properties,
        "required": required
    })
}
