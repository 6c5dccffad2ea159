//! JSON schemas of the messages of [`super::foxglove`] (JSON Schema, as Foxglove reads them),
//! embedded in the MCAP file with each channel.

use serde_json::{json, Value};

use super::foxglove::{LINE_LOOP, LOG_ERROR, LOG_INFO, LOG_WARNING};
use super::mcap_writer::{state_fields, StateRecord};

pub fn number() -> Value {
    json!({ "type": "number" })
}

pub fn object(title: &str, properties: &[(&str, Value)]) -> Value {
    let props: serde_json::Map<String, Value> = properties
        .iter()
        .map(|(k, v)| ((*k).to_owned(), v.clone()))
        .collect();
    json!({ "title": title, "type": "object", "properties": props })
}

pub fn array(items: Value) -> Value {
    json!({ "type": "array", "items": items })
}

pub fn time_schema(title: &str) -> Value {
    json!({
        "title": title,
        "type": "object",
        "properties": {
            "sec": { "type": "integer", "minimum": 0 },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 }
        }
    })
}

pub fn vector3_schema() -> Value {
    object(
        "foxglove.Vector3",
        &[("x", number()), ("y", number()), ("z", number())],
    )
}

pub fn quaternion_schema() -> Value {
    object(
        "foxglove.Quaternion",
        &[
            ("x", number()),
            ("y", number()),
            ("z", number()),
            ("w", number()),
        ],
    )
}

pub fn pose_schema() -> Value {
    object(
        "foxglove.Pose",
        &[
            ("position", vector3_schema()),
            ("orientation", quaternion_schema()),
        ],
    )
}

pub fn color_schema() -> Value {
    object(
        "foxglove.Color",
        &[
            ("r", number()),
            ("g", number()),
            ("b", number()),
            ("a", number()),
        ],
    )
}

pub fn enum_schema(title: &str, values: &[(&str, u8)]) -> Value {
    let one_of: Vec<Value> = values
        .iter()
        .map(|(name, v)| json!({ "title": name, "const": v }))
        .collect();
    json!({ "title": title, "oneOf": one_of })
}

pub fn string_schema() -> Value {
    object(
        "std_msgs/msg/String",
        &[("data", json!({ "type": "string" }))],
    )
}

pub fn frame_transforms_schema() -> Value {
    let transform = object(
        "foxglove.FrameTransform",
        &[
            ("timestamp", time_schema("time")),
            ("parent_frame_id", json!({ "type": "string" })),
            ("child_frame_id", json!({ "type": "string" })),
            ("translation", vector3_schema()),
            ("rotation", quaternion_schema()),
        ],
    );
    object(
        "foxglove.FrameTransforms",
        &[("transforms", array(transform))],
    )
}

pub fn scene_update_schema() -> Value {
    let shaped = |title: &str| {
        object(
            title,
            &[
                ("pose", pose_schema()),
                ("size", vector3_schema()),
                ("color", color_schema()),
            ],
        )
    };
    let cylinder = object(
        "foxglove.CylinderPrimitive",
        &[
            ("pose", pose_schema()),
            ("size", vector3_schema()),
            ("bottom_scale", number()),
            ("top_scale", number()),
            ("color", color_schema()),
        ],
    );
    let line = object(
        "foxglove.LinePrimitive",
        &[
            (
                "type",
                enum_schema(
                    "foxglove.LineType",
                    &[
                        ("LINE_STRIP", 0),
                        ("LINE_LOOP", LINE_LOOP),
                        ("LINE_LIST", 2),
                    ],
                ),
            ),
            ("pose", pose_schema()),
            ("thickness", number()),
            ("scale_invariant", json!({ "type": "boolean" })),
            ("points", array(vector3_schema())),
            ("color", color_schema()),
            ("colors", array(color_schema())),
            ("indices", array(json!({ "type": "integer", "minimum": 0 }))),
        ],
    );
    let key_value = object(
        "foxglove.KeyValuePair",
        &[
            ("key", json!({ "type": "string" })),
            ("value", json!({ "type": "string" })),
        ],
    );
    let entity = object(
        "foxglove.SceneEntity",
        &[
            ("timestamp", time_schema("time")),
            ("frame_id", json!({ "type": "string" })),
            ("id", json!({ "type": "string" })),
            ("lifetime", time_schema("duration")),
            ("frame_locked", json!({ "type": "boolean" })),
            ("metadata", array(key_value)),
            ("arrows", array(json!({ "type": "object" }))),
            ("cubes", array(shaped("foxglove.CubePrimitive"))),
            ("spheres", array(shaped("foxglove.SpherePrimitive"))),
            ("cylinders", array(cylinder)),
            ("lines", array(line)),
            ("triangles", array(json!({ "type": "object" }))),
            ("texts", array(json!({ "type": "object" }))),
            ("models", array(json!({ "type": "object" }))),
        ],
    );
    let deletion = object(
        "foxglove.SceneEntityDeletion",
        &[
            ("timestamp", time_schema("time")),
            (
                "type",
                enum_schema(
                    "foxglove.SceneEntityDeletionType",
                    &[("MATCHING_ID", 0), ("ALL", 1)],
                ),
            ),
            ("id", json!({ "type": "string" })),
        ],
    );
    object(
        "foxglove.SceneUpdate",
        &[("deletions", array(deletion)), ("entities", array(entity))],
    )
}

pub fn log_schema() -> Value {
    object(
        "foxglove.Log",
        &[
            ("timestamp", time_schema("time")),
            (
                "level",
                enum_schema(
                    "foxglove.LogLevel",
                    &[
                        ("UNKNOWN", 0),
                        ("DEBUG", 1),
                        ("INFO", LOG_INFO),
                        ("WARNING", LOG_WARNING),
                        ("ERROR", LOG_ERROR),
                        ("FATAL", 5),
                    ],
                ),
            ),
            ("message", json!({ "type": "string" })),
            ("name", json!({ "type": "string" })),
            ("file", json!({ "type": "string" })),
            ("line", json!({ "type": "integer", "minimum": 0 })),
        ],
    )
}

pub fn state_schema() -> Value {
    let fields: Vec<(&str, Value)> = state_fields(&StateRecord::default())
        .iter()
        .map(|(name, _)| (*name, number()))
        .collect();
    object("sim.State", &fields)
}
