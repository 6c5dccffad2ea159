//! Run logs as MCAP files for Foxglove (SPEC section 6).
//!
//! A [`RunLogger`] writes one closed-loop run to one MCAP file (zstd-compressed chunks, with a
//! summary and index so Foxglove can seek). Every message is JSON with a `jsonschema` schema;
//! Foxglove recognises its well-known types by the schema *name*, so the names here are exactly
//! `foxglove.FrameTransforms`, `foxglove.SceneUpdate`, `foxglove.Log` and `std_msgs/msg/String`.
//!
//! Topics:
//! - `/robot_description` (`std_msgs/msg/String`, once): a URDF made from the loaded model, one
//!   link per MuJoCo body (the world body included, as link `world`).
//! - `/terrain` (`foxglove.SceneUpdate`, once): the ground plates as boxes in frame `world`.
//! - `/robot_geometry` (`foxglove.SceneUpdate`, once): the robot's geoms as primitives locked to
//!   the body frames (`frame_locked`, `frame_id` = body name, lifetime 0 = forever), so the robot
//!   moves with `/tf`.
//! - `/tf` (`foxglove.FrameTransforms`, every cycle): every body relative to its parent body,
//!   computed from the world poses `xpos`/`xquat` of `Data` (the free body's parent is `world`).
//! - `/markers` (`foxglove.SceneUpdate`, every cycle): CoM and pattern CoM, measured, expected
//!   (`pref + paux`, eq. (15) of the paper) and reference ZMP on the ground, the support polygon
//!   as a closed line, the footstep targets as flat boxes.
//! - `/state` (`sim.State`, every cycle): one JSON object of named numbers for the Plot panel.
//! - `/events` (`foxglove.Log`): phase changes, resets (Section V) and falls.
//!
//! Log time is simulation time in nanoseconds, never the wall clock, and the zstd compressor runs
//! single-threaded, so identical runs give byte-identical files on any machine.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::MessageHeader;
use mujoco::ObjType;
use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};
use serde_json::Value;

use super::foxglove::*;
use super::frames::relative_pose;
use super::scene::{marker_scene, robot_geometry_scene, terrain_scene};
use super::schemas::*;
use super::urdf::robot_urdf;
use crate::world::terrain::Terrain;
use crate::SimError;

/// Maximum number of support polygon vertices in a [`StateRecord`].
pub const SUPPORT_POLYGON_MAX: usize = 8;

/// One control cycle of a run, in SI units and the world frame.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct StateRecord {
    /// Simulation time (s).
    pub t: f64,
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
    /// Vertical foot forces `[right, left]` (N).
    pub foot_fz: [f64; 2],
    /// Support phase: 0 double support, 1 right foot swinging, 2 left foot swinging.
    pub phase: u8,
    /// Number of resets so far.
    pub resets: u32,
    /// Current targets of the right and left sole centres.
    pub footholds: [[f64; 3]; 2],
    /// Convex polygon of the soles in contact; the first `support_polygon_len` entries are used.
    pub support_polygon: [[f64; 2]; SUPPORT_POLYGON_MAX],
    /// Number of used vertices of `support_polygon`.
    pub support_polygon_len: usize,
}

/// Something that happened during a run, for the `/events` channel.
#[derive(Debug, Clone, PartialEq)]
pub enum LogEvent {
    /// The support phase changed (codes as in [`StateRecord::phase`]).
    Phase { from: u8, to: u8 },
    /// A reset of the pattern (Section V); the virtual time jumped by `tau_jump` (s).
    Reset { tau_jump: f64 },
    /// The robot fell; the run stops.
    Fall { reason: String },
}

/// Writes one run to an MCAP file; see the module documentation for the topics.
///
/// The file is finalised (summary, index, footer) by [`RunLogger::finish`], or on drop.
pub struct RunLogger {
    out: Output,
    tf: Channel,
    markers: Channel,
    state: Channel,
    events: Channel,
    /// Body names by id (`world` first).
    body_names: Vec<String>,
    /// Parent body of each body.
    parents: Vec<usize>,
    terrain: Terrain,
}

/// The MCAP writer of a [`RunLogger`]; `None` once finished.
struct Output {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    path: PathBuf,
    /// Serialised message, reused across messages.
    buf: Vec<u8>,
}

/// A channel id and its message counter.
struct Channel {
    id: u16,
    sequence: u32,
}

impl RunLogger {
    /// Opens `path` for writing and writes the data of the whole run: the URDF on
    /// `/robot_description`, the terrain on `/terrain` and the robot geometry on
    /// `/robot_geometry`.
    ///
    /// Errors: [`SimError::Io`] if the file cannot be created or written, [`SimError::LogRecord`]
    /// if the model cannot be described (an unnamed body or joint is named from its id; a body
    /// with more than one joint has no URDF form).
    pub fn create(
        path: &Path,
        model: &mujoco::Model,
        terrain: &Terrain,
    ) -> Result<RunLogger, SimError> {
        let urdf = robot_urdf(model)?;
        let file = File::create(path).map_err(|source| SimError::Io {
            path: path.to_owned(),
            source,
        })?;
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0);
        let mut writer = options
            .create(BufWriter::new(file))
            .map_err(|e| mcap_error(path, e))?;
        let mut add = |schema_name: &str, schema: &Value, topic: &str| -> Result<u16, SimError> {
            let data = serde_json::to_vec(schema).map_err(|e| json_error(path, e))?;
            let schema_id = writer
                .add_schema(schema_name, "jsonschema", &data)
                .map_err(|e| mcap_error(path, e))?;
            writer
                .add_channel(schema_id, topic, "json", &Default::default())
                .map_err(|e| mcap_error(path, e))
        };
        let description = add(
            "std_msgs/msg/String",
            &string_schema(),
            "/robot_description",
        )?;
        let scene = scene_update_schema();
        let terrain_channel = add("foxglove.SceneUpdate", &scene, "/terrain")?;
        let geometry = add("foxglove.SceneUpdate", &scene, "/robot_geometry")?;
        let tf = add(
            "foxglove.FrameTransforms",
            &frame_transforms_schema(),
            "/tf",
        )?;
        let markers = add("foxglove.SceneUpdate", &scene, "/markers")?;
        let state = add("sim.State", &state_schema(), "/state")?;
        let events = add("foxglove.Log", &log_schema(), "/events")?;

        let body_names = body_names(model);
        let parents = model
            .body_parentid()
            .iter()
            .map(|&p| usize::try_from(p).unwrap_or(0))
            .collect();
        let mut out = Output {
            writer: Some(writer),
            path: path.to_owned(),
            buf: Vec::new(),
        };
        out.write(
            &mut Channel::new(description),
            0,
            &StringMessage { data: &urdf },
        )?;
        out.write(
            &mut Channel::new(terrain_channel),
            0,
            &terrain_scene(terrain),
        )?;
        out.write(
            &mut Channel::new(geometry),
            0,
            &robot_geometry_scene(model, &body_names),
        )?;
        Ok(RunLogger {
            out,
            tf: Channel::new(tf),
            markers: Channel::new(markers),
            state: Channel::new(state),
            events: Channel::new(events),
            body_names,
            parents,
            terrain: terrain.clone(),
        })
    }

    /// Logs one control cycle at log time `state.t`: `/tf` from the body poses in `data`,
    /// `/markers` and `/state` from `state`.
    ///
    /// `data` must belong to the model given to [`RunLogger::create`] and have up-to-date
    /// kinematics (`xpos`/`xquat`). Errors: [`SimError::LogRecord`] for a negative or non-finite
    /// time, a non-finite number in `state` or in the body poses, a support polygon longer than
    /// [`SUPPORT_POLYGON_MAX`]; [`SimError::Io`] if writing fails.
    pub fn log_cycle(&mut self, data: &mujoco::Data, state: &StateRecord) -> Result<(), SimError> {
        let time = log_time(state.t)?;
        check_state(state)?;
        let (xpos, xquat) = (data.xpos(), data.xquat());
        if xpos.len() != self.body_names.len() {
            return Err(SimError::LogRecord(format!(
                "data has {} bodies, the logged model {}",
                xpos.len(),
                self.body_names.len()
            )));
        }
        if xpos
            .iter()
            .flatten()
            .chain(xquat.iter().flatten())
            .any(|v| !v.is_finite())
        {
            return Err(SimError::LogRecord(
                "non-finite body pose in the simulation state".into(),
            ));
        }
        let stamp = Time::from_ns(time);
        let transforms: Vec<FrameTransform> = (1..self.body_names.len())
            .map(|i| {
                let p = self.parents[i];
                let (translation, rotation) = relative_pose(xpos[p], xquat[p], xpos[i], xquat[i]);
                FrameTransform {
                    timestamp: stamp,
                    parent_frame_id: &self.body_names[p],
                    child_frame_id: &self.body_names[i],
                    translation: translation.into(),
                    rotation: rotation.into(),
                }
            })
            .collect();
        self.out
            .write(&mut self.tf, time, &FrameTransforms { transforms })?;
        let markers = marker_scene(&self.terrain, stamp, state);
        self.out.write(&mut self.markers, time, &markers)?;
        let fields = state_fields(state);
        self.out.write(&mut self.state, time, &StateFields(&fields))
    }

    /// Logs `event` at simulation time `t` on `/events` as a `foxglove.Log` message (phase
    /// changes INFO, resets WARNING, falls ERROR). Errors as [`RunLogger::log_cycle`].
    pub fn event(&mut self, t: f64, event: &LogEvent) -> Result<(), SimError> {
        let time = log_time(t)?;
        let (level, message) = match event {
            LogEvent::Phase { from, to } => (
                LOG_INFO,
                format!(
                    "phase {from} -> {to} ({} -> {})",
                    phase_name(*from),
                    phase_name(*to)
                ),
            ),
            LogEvent::Reset { tau_jump } => {
                if !tau_jump.is_finite() {
                    return Err(SimError::LogRecord(format!(
                        "non-finite reset jump {tau_jump}"
                    )));
                }
                (
                    LOG_WARNING,
                    format!("reset: virtual time jumps by {tau_jump:+.4} s"),
                )
            }
            LogEvent::Fall { reason } => (LOG_ERROR, format!("fall: {reason}")),
        };
        let log = Log {
            timestamp: Time::from_ns(time),
            level,
            message: &message,
            name: "sim",
            file: "",
            line: 0,
        };
        self.out.write(&mut self.events, time, &log)
    }

    /// Finalises the file: last chunk, summary, index and footer, then flushes it to disk.
    pub fn finish(mut self) -> Result<(), SimError> {
        self.out.close()
    }
}

impl Drop for RunLogger {
    /// Finalises the file if [`RunLogger::finish`] was not called; errors are ignored.
    fn drop(&mut self) {
        let _ = self.out.close();
    }
}

impl Output {
    fn close(&mut self) -> Result<(), SimError> {
        let Some(mut writer) = self.writer.take() else {
            return Ok(());
        };
        writer.finish().map_err(|e| mcap_error(&self.path, e))?;
        let file = writer.into_inner().into_inner().map_err(|e| SimError::Io {
            path: self.path.clone(),
            source: e.into_error(),
        })?;
        file.sync_all().map_err(|source| SimError::Io {
            path: self.path.clone(),
            source,
        })
    }

    /// Serialises `msg` into the reused buffer and writes it on `channel` at `time` (ns).
    fn write<M: Serialize>(
        &mut self,
        channel: &mut Channel,
        time: u64,
        msg: &M,
    ) -> Result<(), SimError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg).map_err(|e| json_error(&self.path, e))?;
        let writer = self.writer.as_mut().ok_or_else(|| SimError::Mcap {
            path: self.path.clone(),
            reason: "run log already finished".into(),
        })?;
        let header = MessageHeader {
            channel_id: channel.id,
            sequence: channel.sequence,
            log_time: time,
            publish_time: time,
        };
        writer
            .write_to_known_channel(&header, &self.buf)
            .map_err(|e| mcap_error(&self.path, e))?;
        channel.sequence = channel.sequence.wrapping_add(1);
        Ok(())
    }
}
impl Channel {
    fn new(id: u16) -> Channel {
        Channel { id, sequence: 0 }
    }
}

fn mcap_error(path: &Path, e: mcap::McapError) -> SimError {
    match e {
        mcap::McapError::Io(source) => SimError::Io {
            path: path.to_owned(),
            source,
        },
        other => SimError::Mcap {
            path: path.to_owned(),
            reason: other.to_string(),
        },
    }
}

fn json_error(path: &Path, e: serde_json::Error) -> SimError {
    SimError::Mcap {
        path: path.to_owned(),
        reason: format!("JSON: {e}"),
    }
}

/// Simulation time `t` (s) as MCAP log time (ns).
fn log_time(t: f64) -> Result<u64, SimError> {
    let ns = (t * 1e9).round();
    // 1.8e19 ns is beyond u64; 1e19 is a safe bound far past any run.
    if !t.is_finite() || t < 0.0 || ns >= 1e19 {
        return Err(SimError::LogRecord(format!(
            "time must be finite and >= 0, got {t}"
        )));
    }
    Ok(ns as u64)
}

fn phase_name(phase: u8) -> &'static str {
    match phase {
        0 => "double support",
        1 => "right swinging",
        2 => "left swinging",
        _ => "unknown",
    }
}

fn check_state(s: &StateRecord) -> Result<(), SimError> {
    if s.support_polygon_len > SUPPORT_POLYGON_MAX {
        return Err(SimError::LogRecord(format!(
            "support polygon has {} vertices, at most {SUPPORT_POLYGON_MAX}",
            s.support_polygon_len
        )));
    }
    let extra = s
        .footholds
        .iter()
        .flatten()
        .chain(s.support_polygon[..s.support_polygon_len].iter().flatten());
    let mut numbers = state_fields(s)
        .into_iter()
        .map(|(_, v)| v)
        .chain(extra.copied());
    match numbers.find(|v| !v.is_finite()) {
        Some(v) => Err(SimError::LogRecord(format!(
            "non-finite value {v} in the state record at t = {}",
            s.t
        ))),
        None => Ok(()),
    }
}

/// Number of named values on `/state`.
const STATE_FIELD_COUNT: usize = 28;

/// The `/state` values by name, in the order they are written.
pub(super) fn state_fields(s: &StateRecord) -> [(&'static str, f64); STATE_FIELD_COUNT] {
    [
        ("t", s.t),
        ("tau", s.tau),
        ("tau_minus_t", s.tau - s.t),
        ("com_x", s.com[0]),
        ("com_y", s.com[1]),
        ("com_z", s.com[2]),
        ("com_ref_x", s.com_ref[0]),
        ("com_ref_y", s.com_ref[1]),
        ("zmp_x", s.zmp[0]),
        ("zmp_y", s.zmp[1]),
        ("zmp_ref_x", s.zmp_ref[0]),
        ("zmp_ref_y", s.zmp_ref[1]),
        ("zmp_exp_x", s.zmp_expected[0]),
        ("zmp_exp_y", s.zmp_expected[1]),
        ("paux_x", s.paux[0]),
        ("paux_y", s.paux[1]),
        ("uaux_x", s.uaux[0]),
        ("uaux_y", s.uaux[1]),
        ("pitch", s.pitch),
        ("roll", s.roll),
        ("pitch_rate", s.pitch_rate),
        ("roll_rate", s.roll_rate),
        ("fz_right", s.foot_fz[0]),
        ("fz_left", s.foot_fz[1]),
        ("phase", f64::from(s.phase)),
        ("resets", f64::from(s.resets)),
        ("foothold_right_x", s.footholds[0][0]),
        ("foothold_left_x", s.footholds[1][0]),
    ]
}

/// The `/state` values as one JSON object.
struct StateFields<'a>(&'a [(&'static str, f64)]);

impl Serialize for StateFields<'_> {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for (name, value) in self.0 {
            map.serialize_entry(name, value)?;
        }
        map.end()
    }
}

/// Body names by id; an unnamed body is called `body<id>`.
pub(super) fn body_names(model: &mujoco::Model) -> Vec<String> {
    (0..model.nbody())
        .map(|i| match model.id2name(ObjType::Body, i) {
            Some(name) => name.to_owned(),
            None if i == 0 => "world".to_owned(),
            None => format!("body{i}"),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_time_is_nanoseconds_of_simulation_time() {
        assert_eq!(log_time(0.0).unwrap(), 0);
        assert_eq!(log_time(1.005).unwrap(), 1_005_000_000);
        assert!(log_time(-0.001).is_err());
        assert!(log_time(f64::NAN).is_err());
        let t = Time::from_ns(12_345_678_901);
        assert_eq!((t.sec, t.nsec), (12, 345_678_901));
    }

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
