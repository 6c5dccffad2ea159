//! How a run ends (SPEC section 5): walked, fell (and why), interrupted, diverged; and the fall
//! test.

use mujoco::Data;
use serde::Serialize;

use crate::config::FallConfig;
use crate::world::robot::RobotIndex;
use crate::world::sensing::Measurement;

/// Why a run counts as a fall.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FallReason {
    WaistDropped,
    BodyTilted,
    BodyOnGround,
}

impl FallReason {
    /// The reason in words, for messages and logs.
    pub fn describe(self) -> &'static str {
        match self {
            FallReason::WaistDropped => "waist dropped",
            FallReason::BodyTilted => "body tilted",
            FallReason::BodyOnGround => "body on the ground",
        }
    }
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub enum Outcome {
    Walked,
    Fell {
        time: f64,
        reason: FallReason,
    },
    /// Stopped early by the user (a signal).
    Interrupted,
    /// The physics blew up in the step that ends at simulation time `time` (see
    /// [`mujoco::Data::diverged`]): the run could not complete.
    Diverged {
        time: f64,
    },
}

impl Outcome {
    /// `walked`, `fell`, `interrupted` or `diverged`.
    pub fn name(&self) -> &'static str {
        match self {
            Outcome::Walked => "walked",
            Outcome::Fell { .. } => "fell",
            Outcome::Interrupted => "interrupted",
            Outcome::Diverged { .. } => "diverged",
        }
    }
}

/// The fall test on the current state: the waist more than `fall.waist_drop` below its
/// starting height `waist_start` above the ground under the support, the body leaning more than
/// `fall.lean`, or a robot geom other than a sole on the ground.
pub fn fall(
    fall: &FallConfig,
    data: &Data,
    robot: &RobotIndex,
    m: &Measurement,
    waist_start: f64,
) -> Option<FallReason> {
    let waist_z = data.xpos()[robot.waist_body][2];
    let ground = if m.zmp.is_some() { m.zmp_z } else { 0.0 };
    if waist_z - ground < waist_start - fall.waist_drop {
        Some(FallReason::WaistDropped)
    } else if m.lean[0].abs() > fall.lean || m.lean[1].abs() > fall.lean {
        Some(FallReason::BodyTilted)
    } else if m.body_on_ground {
        Some(FallReason::BodyOnGround)
    } else {
        None
    }
}
