//! How a run ends (docs/method.md#closed-loop): walked, fell (and why), interrupted, diverged;
//! the outcome in words for every output ([`OutcomeName`]); and the fall test.

use mujoco::{Data, Model};
use serde::Serialize;

use crate::config::FallConfig;
use crate::run::walk::WalkResult;
use crate::world::robot::RobotIndex;
use crate::world::sensing::Measurement;

/// Why a run counts as a fall.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FallReason {
    WaistDropped,
    BodyTilted,
    BodyOnGround,
    /// The soles stopped carrying the robot ([`SupportWatch`]): it does not stand on its feet.
    NoSupport,
}

impl FallReason {
    /// The reason in words, for messages and logs.
    pub fn describe(self) -> &'static str {
        match self {
            FallReason::WaistDropped => "waist dropped",
            FallReason::BodyTilted => "body tilted",
            FallReason::BodyOnGround => "body on the ground",
            FallReason::NoSupport => "not standing on its feet",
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
    /// `walked`, `fell`, `interrupted` or `diverged` ([`OutcomeName`]).
    pub fn name(&self) -> &'static str {
        OutcomeName::from(self).as_str()
    }
}

/// A walk's outcome in one word, as every output writes it (the walk summary, the study
/// tables, the run log, the figures' titles): the [`Outcome`] of a walk that ended, or `error`
/// for one that could not run to its end. [`OutcomeName::of`] is the one projection of a run
/// into this word.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum OutcomeName {
    Walked,
    Fell,
    Interrupted,
    Diverged,
    /// The run failed with an error (or, in a study, diverged: see
    /// [`crate::study::table::RunResult`]).
    Error,
}

impl OutcomeName {
    /// Every outcome name.
    pub const ALL: [OutcomeName; 5] = [
        OutcomeName::Walked,
        OutcomeName::Fell,
        OutcomeName::Interrupted,
        OutcomeName::Diverged,
        OutcomeName::Error,
    ];

    /// The outcome of a run: its result's [`Outcome`], or [`OutcomeName::Error`] for a run that
    /// failed.
    pub fn of<E>(result: Result<&WalkResult, E>) -> OutcomeName {
        match result {
            Ok(r) => OutcomeName::from(&r.outcome),
            Err(_) => OutcomeName::Error,
        }
    }

    /// `walked`, `fell`, `interrupted`, `diverged` or `error`.
    pub fn as_str(self) -> &'static str {
        match self {
            OutcomeName::Walked => "walked",
            OutcomeName::Fell => "fell",
            OutcomeName::Interrupted => "interrupted",
            OutcomeName::Diverged => "diverged",
            OutcomeName::Error => "error",
        }
    }

    /// The outcome named `name` ([`OutcomeName::as_str`]), if any.
    pub fn parse(name: &str) -> Option<OutcomeName> {
        OutcomeName::ALL.into_iter().find(|o| o.as_str() == name)
    }
}

impl From<&Outcome> for OutcomeName {
    fn from(outcome: &Outcome) -> OutcomeName {
        match outcome {
            Outcome::Walked => OutcomeName::Walked,
            Outcome::Fell { .. } => OutcomeName::Fell,
            Outcome::Interrupted => OutcomeName::Interrupted,
            Outcome::Diverged { .. } => OutcomeName::Diverged,
        }
    }
}

impl std::fmt::Display for OutcomeName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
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

/// Share of the robot's weight that its soles must carry to count as standing on its feet.
pub const SUPPORT_SHARE: f64 = 0.5;
/// Longest time \[s\] the soles may carry less than [`SUPPORT_SHARE`] of the weight. A robot that
/// stands on its feet is never unsupported this long: in free fall it would drop 1.2 m in that
/// time (walks on flat ground and on plates up to ±50 mm lose support for at most 80 ms, at
/// touchdowns).
pub const SUPPORT_LOSS_TIME: f64 = 0.5;

/// Whether the robot stands on its feet through the walk: a walk only counts as walked if the
/// vertical ground force on its soles stays at [`SUPPORT_SHARE`] of its weight (its mass times
/// the magnitude of the model's gravity) or more, but for stretches shorter than
/// [`SUPPORT_LOSS_TIME`]. A robot in zero or upward gravity, or held off the ground, never
/// stands. Allocation-free.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SupportWatch {
    /// The least total sole force that counts as support [N] (positive).
    required: f64,
    /// Time of the first cycle of the current stretch without support.
    unsupported_since: Option<f64>,
}

impl SupportWatch {
    /// The watch for the robot of `robot` in `model`.
    pub fn new(model: &Model, robot: &RobotIndex) -> SupportWatch {
        let mass: f64 = model
            .body_mass()
            .iter()
            .zip(model.body_rootid())
            .filter(|(_, root)| **root as usize == robot.waist_body)
            .map(|(m, _)| m)
            .sum();
        let g = model.gravity();
        let weight = mass * g.iter().map(|v| v * v).sum::<f64>().sqrt();
        SupportWatch {
            // Strictly positive, so that a robot without weight is never supported.
            required: (SUPPORT_SHARE * weight).max(f64::MIN_POSITIVE),
            unsupported_since: None,
        }
    }

    /// Takes the measurement `m` of the cycle at simulation time `t`; [`FallReason::NoSupport`]
    /// once the soles have carried less than the required force for [`SUPPORT_LOSS_TIME`].
    pub fn update(&mut self, t: f64, m: &Measurement) -> Option<FallReason> {
        if m.foot_fz.right + m.foot_fz.left >= self.required {
            self.unsupported_since = None;
            return None;
        }
        let since = *self.unsupported_since.get_or_insert(t);
        (t - since >= SUPPORT_LOSS_TIME).then_some(FallReason::NoSupport)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::side::Feet;

    fn loaded(fz: f64) -> Measurement {
        Measurement {
            foot_fz: Feet {
                right: fz / 2.0,
                left: fz / 2.0,
            },
            ..Measurement::default()
        }
    }

    #[test]
    fn every_outcome_name_reads_back_and_an_error_is_one() {
        for name in OutcomeName::ALL {
            assert_eq!(OutcomeName::parse(name.as_str()), Some(name));
            assert_eq!(
                serde_json::to_value(name).unwrap(),
                serde_json::Value::from(name.as_str())
            );
        }
        assert_eq!(OutcomeName::parse("Walked"), None);
        assert_eq!(OutcomeName::of::<&str>(Err("no model")), OutcomeName::Error);
        let fell = Outcome::Fell {
            time: 1.0,
            reason: FallReason::BodyTilted,
        };
        assert_eq!(fell.name(), "fell");
        assert_eq!(Outcome::Diverged { time: 1.0 }.name(), "diverged");
    }

    #[test]
    fn support_is_lost_after_the_loss_time_without_half_the_weight() {
        let mut watch = SupportWatch {
            required: 300.0,
            unsupported_since: None,
        };
        // Short stretches without support (touchdowns) are fine.
        for k in 0..400 {
            let fz = if k % 50 < 20 { 0.0 } else { 600.0 };
            assert_eq!(watch.update(k as f64 * 0.005, &loaded(fz)), None);
        }
        // Less than half the weight for the loss time is not standing.
        let t0 = 2.0;
        for k in 0..100 {
            assert_eq!(watch.update(t0 + k as f64 * 0.005, &loaded(299.0)), None);
        }
        assert_eq!(
            watch.update(t0 + SUPPORT_LOSS_TIME, &loaded(0.0)),
            Some(FallReason::NoSupport)
        );
    }

    #[test]
    fn a_robot_without_weight_never_stands() {
        let model = crate::world::scene::load_scene(
            &crate::world::scene::RobotModel::Embedded,
            &crate::world::terrain::Terrain::flat(),
        )
        .unwrap();
        let robot = RobotIndex::new(&model).unwrap();
        let watch = SupportWatch::new(&model, &robot);
        // The robot's own weight, about 58 kg under 9.81 m/s^2.
        assert!(
            (watch.required / (SUPPORT_SHARE * 9.81) - 58.0).abs() < 5.0,
            "{watch:?}"
        );
        let mut model = model;
        model.set_gravity([0.0; 3]).unwrap();
        let mut weightless = SupportWatch::new(&model, &robot);
        assert!(weightless.required > 0.0);
        assert_eq!(weightless.update(0.0, &loaded(0.0)), None);
        assert_eq!(
            weightless.update(SUPPORT_LOSS_TIME, &loaded(0.0)),
            Some(FallReason::NoSupport)
        );
    }
}
