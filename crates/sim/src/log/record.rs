//! The log's record of a run: the state of one control cycle ([`StateRecord`]), its `/state`
//! fields by name, and the events of a run ([`LogEvent`]). The bottom of `log/`: the sinks (the
//! MCAP file and the live view, [`super::mcap_writer`]) write it, the walk's logger
//! ([`super::walk_log`]) fills it, and it knows neither.

use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};

use crate::log::LogError;
use crate::world::side::Feet;

/// Maximum number of support polygon vertices in a [`StateRecord`].
pub const SUPPORT_POLYGON_MAX: usize = 8;

/// An external force drawn as an arrow: its point of application and the force (world).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ForceArrow {
    /// Point of application (m).
    pub point: [f64; 3],
    /// Force (N).
    pub force: [f64; 3],
}

/// One control cycle of a run, in SI units and the world frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StateRecord {
    /// Simulation time (s).
    pub t: f64,
    /// Time since the controller started (s), the clock `tau` is compared with; `None` while
    /// the robot settles before the controller starts. Then the pattern's values (`tau`,
    /// `com_ref`, `zmp_ref`, `zmp_expected`, `paux`, `uaux`, `footholds`) are not logged.
    pub t_control: Option<f64>,
    /// Virtual time of the pattern generator (s), Section V.
    pub tau: f64,
    /// Measured whole-body centre of mass.
    pub com: [f64; 3],
    /// Pattern CoM x/y.
    pub com_ref: [f64; 2],
    /// Measured ZMP (centre of pressure).
    pub zmp: [f64; 2],
    /// Reference ZMP `pref(tau)`.
    pub zmp_ref: [f64; 2],
    /// ZMP the pattern expects: `pref + paux`.
    pub zmp_expected: [f64; 2],
    /// Auxiliary ZMP `paux` (eq. (15)).
    pub paux: [f64; 2],
    /// Auxiliary input `uaux`.
    pub uaux: [f64; 2],
    /// Body pitch (rad).
    pub pitch: f64,
    /// Body roll (rad).
    pub roll: f64,
    /// Body pitch rate (rad/s).
    pub pitch_rate: f64,
    /// Body roll rate (rad/s).
    pub roll_rate: f64,
    /// Vertical foot forces (N).
    pub foot_fz: Feet<f64>,
    /// Support phase: 0 double support (also while settling), 1 right foot swinging, 2 left
    /// foot swinging.
    pub phase: u8,
    /// Number of resets so far.
    pub resets: u32,
    /// Current targets of the sole centres.
    pub footholds: Feet<[f64; 3]>,
    /// Convex polygon of the soles in contact; the first `support_polygon_len` entries are used.
    pub support_polygon: [[f64; 2]; SUPPORT_POLYGON_MAX],
    /// Number of used vertices of `support_polygon`.
    pub support_polygon_len: usize,
    /// External force acting on the robot `[fx, fy]` (N, world; 0 when none acts).
    pub applied_force: [f64; 2],
    /// The controller's estimate of the external force `[fx, fy]` (N).
    pub force_estimate: [f64; 2],
    /// The Section II.A term of `paux` `[x, y]` (m).
    pub paux_force: [f64; 2],
    /// The external forces acting (push, sustained force), for the arrows of `/markers`;
    /// `None` in a walk without external forces (no arrow entity at all).
    pub forces: Option<[Option<ForceArrow>; 2]>,
}

/// Something that happened during a run, for the `/events` channel.
#[derive(Debug, Clone, PartialEq)]
pub enum LogEvent {
    /// The run's settings in words, logged first (INFO).
    Start { settings: String },
    /// The support phase changed (codes as in [`StateRecord::phase`]; INFO).
    Phase { from: u8, to: u8 },
    /// A reset of the pattern (Section V); the virtual time jumped by `tau_jump` (s; WARNING).
    Reset { tau_jump: f64 },
    /// An external force (`what`: `push` or `external force`) starts acting with `force`
    /// `[fx, fy]` (N; WARNING).
    ForceStart { what: &'static str, force: [f64; 2] },
    /// An external force stops acting after applying `impulse` `[x, y]` (N s; INFO).
    ForceEnd {
        what: &'static str,
        impulse: [f64; 2],
    },
    /// The robot fell; the run stops (ERROR).
    Fall { reason: String },
    /// A warning of the live view (a velocity command clamped or refused, a client request
    /// ignored; [`crate::log::teleop`]), logged as it is (WARNING).
    Warning { message: String },
    /// How the run ended, logged last: `outcome` is `walked` (INFO), `interrupted` (WARNING),
    /// `fell` or `error` (ERROR); `summary` says more.
    End {
        outcome: &'static str,
        summary: String,
    },
}

/// The `/state` values of every cycle, by name, in the order they are written.
pub(super) fn state_fields(s: &StateRecord) -> [(&'static str, f64); 16] {
    [
        ("t", s.t),
        ("com_x", s.com[0]),
        ("com_y", s.com[1]),
        ("com_z", s.com[2]),
        ("zmp_x", s.zmp[0]),
        ("zmp_y", s.zmp[1]),
        ("pitch", s.pitch),
        ("roll", s.roll),
        ("pitch_rate", s.pitch_rate),
        ("roll_rate", s.roll_rate),
        ("fz_right", s.foot_fz.right),
        ("fz_left", s.foot_fz.left),
        ("phase", f64::from(s.phase)),
        ("resets", f64::from(s.resets)),
        ("force_x", s.applied_force[0]),
        ("force_y", s.applied_force[1]),
    ]
}

/// The `/state` values of the pattern, written once the controller runs (`t_control` is
/// [`StateRecord::t_control`]), by name, in the order they are written.
pub(super) fn pattern_fields(s: &StateRecord, t_control: f64) -> [(&'static str, f64); 19] {
    [
        ("t_control", t_control),
        ("tau", s.tau),
        ("tau_minus_t", s.tau - t_control),
        ("com_ref_x", s.com_ref[0]),
        ("com_ref_y", s.com_ref[1]),
        ("zmp_ref_x", s.zmp_ref[0]),
        ("zmp_ref_y", s.zmp_ref[1]),
        ("zmp_exp_x", s.zmp_expected[0]),
        ("zmp_exp_y", s.zmp_expected[1]),
        ("paux_x", s.paux[0]),
        ("paux_y", s.paux[1]),
        ("uaux_x", s.uaux[0]),
        ("uaux_y", s.uaux[1]),
        ("foothold_right_x", s.footholds.right[0]),
        ("foothold_left_x", s.footholds.left[0]),
        ("force_est_x", s.force_estimate[0]),
        ("force_est_y", s.force_estimate[1]),
        ("paux_force_x", s.paux_force[0]),
        ("paux_force_y", s.paux_force[1]),
    ]
}

/// The `/state` values of a record as one JSON object.
pub(super) struct StateFields<'a>(pub(super) &'a StateRecord);

impl Serialize for StateFields<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let s = self.0;
        let pattern = s.t_control.map(|t| pattern_fields(s, t));
        let fields = state_fields(s);
        let len = fields.len() + pattern.map_or(0, |p| p.len());
        let mut map = serializer.serialize_map(Some(len))?;
        for (name, value) in fields.iter().chain(pattern.iter().flatten()) {
            map.serialize_entry(name, value)?;
        }
        map.end()
    }
}

/// Checks that `s` can be logged: every logged number finite, a support polygon of at most
/// [`SUPPORT_POLYGON_MAX`] vertices.
pub(super) fn check_state(s: &StateRecord) -> Result<(), LogError> {
    if s.support_polygon_len > SUPPORT_POLYGON_MAX {
        return Err(LogError::Record(format!(
            "support polygon has {} vertices, at most {SUPPORT_POLYGON_MAX}",
            s.support_polygon_len
        )));
    }
    let pattern = s.t_control.map(|t| pattern_fields(s, t));
    let footholds = s.t_control.map(|_| s.footholds);
    let arrows = s
        .forces
        .iter()
        .flatten()
        .flatten()
        .flat_map(|a| a.point.into_iter().chain(a.force));
    let mut numbers = state_fields(s)
        .into_iter()
        .chain(pattern.into_iter().flatten())
        .map(|(_, v)| v)
        .chain(footholds.iter().flat_map(|f| [f.right, f.left]).flatten())
        .chain(
            s.support_polygon[..s.support_polygon_len]
                .iter()
                .flatten()
                .copied(),
        )
        .chain(arrows);
    match numbers.find(|v| !v.is_finite()) {
        Some(v) => Err(LogError::Record(format!(
            "non-finite value {v} in the state record at t = {}",
            s.t
        ))),
        None => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_state_is_rejected() {
        let mut s = StateRecord {
            support_polygon_len: 4,
            ..StateRecord::default()
        };
        assert!(check_state(&s).is_ok());
        s.support_polygon[3][1] = f64::INFINITY;
        assert!(check_state(&s).is_err());
        s.support_polygon[3][1] = 0.0;
        s.support_polygon_len = SUPPORT_POLYGON_MAX + 1;
        assert!(check_state(&s).is_err());
    }
}
