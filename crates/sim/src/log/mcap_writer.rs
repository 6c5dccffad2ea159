//! Run logs for Foxglove (SPEC section 6): an MCAP file, a live view, or both.
//!
//! A [`RunLogger`] writes one closed-loop run to its [`LogOutputs`]: an MCAP file
//! (zstd-compressed chunks, with a summary and index so Foxglove can seek) and/or a
//! [`LiveView`] over the Foxglove WebSocket protocol, with the same channels and messages. Every
//! message is JSON with a `jsonschema` schema. Foxglove recognises its well-known types by the
//! schema *name* and reads their fields from the schema, so those channels carry Foxglove's
//! official schemas ([`super::schemas`]) under their names `foxglove.FrameTransforms`,
//! `foxglove.SceneUpdate` and `foxglove.Log`.
//!
//! Topics, from t = 0 (the settling before the controller starts included):
//! - `/robot_description` (`std_msgs/msg/String`, once): a URDF made from the loaded model, one
//!   link per MuJoCo body (the world body included, as link `world`).
//! - `/terrain` (`foxglove.SceneUpdate`, once): the ground plates as boxes in frame `world`.
//! - `/robot_geometry` (`foxglove.SceneUpdate`, once): the robot's geoms as primitives locked to
//!   the body frames (`frame_locked`, `frame_id` = body name, lifetime 0 = forever), so the robot
//!   moves with `/tf`.
//! - `/tf` (`foxglove.FrameTransforms`, every cycle): every body relative to its parent body,
//!   computed from the world poses `xpos`/`xquat` of `Data` (the free body's parent is `world`).
//! - `/markers` (`foxglove.SceneUpdate`, every cycle): measured CoM and ZMP and the support
//!   polygon as a closed line; once the controller runs, also the pattern CoM, the expected
//!   (`pref + paux`, eq. (15) of the paper) and reference ZMP, and the footstep targets as flat
//!   boxes; in a walk with external forces, an arrow per force acting, ending at its point of
//!   application ([`StateRecord::forces`]).
//! - `/state` (`sim.State`, every cycle): one JSON object of named numbers for the Plot panel;
//!   the pattern's fields only once the controller runs ([`StateRecord::t_control`]).
//! - `/events` (`foxglove.Log`): the run's settings first, then phase changes, resets
//!   (Section V), external forces starting and ending, falls, and last how the run ended
//!   ([`LogEvent`]).
//!
//! The MCAP file also holds metadata records ([`RunLogger::metadata`]; the walk writes `run` and
//! `outcome`, see [`super::walk_log`]).
//!
//! Log time is simulation time in nanoseconds, never the wall clock, and the zstd compressor runs
//! single-threaded, so identical runs give byte-identical files on any machine.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use mcap::records::{MessageHeader, Metadata};
use mujoco::ObjType;
use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};

use super::foxglove::*;
use super::frames::relative_pose;
use super::live::LiveView;
use super::scene::{marker_scene, robot_geometry_scene, terrain_scene};
use super::schemas::*;
use super::urdf::robot_urdf;
use crate::world::side::Feet;
use crate::world::terrain::Terrain;
use crate::SimError;

/// Maximum number of support polygon vertices in a [`StateRecord`].
pub const SUPPORT_POLYGON_MAX: usize = 8;

/// An external force drawn as an arrow: its point of application and the force (world).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ForceArrow {
    /// Point of application [m].
    pub point: [f64; 3],
    /// Force [N].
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
    /// External force acting on the robot `[fx, fy]` [N] (world; 0 when none acts).
    pub applied_force: [f64; 2],
    /// The controller's estimate of the external force `[fx, fy]` [N].
    pub force_estimate: [f64; 2],
    /// The Section II.A term of `paux` `[x, y]` [m].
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
    /// How the run ended, logged last: `outcome` is `walked` (INFO), `interrupted` (WARNING),
    /// `fell` or `error` (ERROR); `summary` says more.
    End {
        outcome: &'static str,
        summary: String,
    },
}

/// Where a [`RunLogger`] writes: an MCAP file, a live view, or both.
pub struct LogOutputs<'a> {
    /// The MCAP file to create.
    pub mcap: Option<&'a Path>,
    /// A started live view server.
    pub live: Option<LiveView>,
}

impl<'a> LogOutputs<'a> {
    /// Only an MCAP file at `path`.
    pub fn mcap(path: &'a Path) -> LogOutputs<'a> {
        LogOutputs {
            mcap: Some(path),
            live: None,
        }
    }
}

/// Writes one run to its outputs; see the module documentation for the topics.
///
/// The outputs are finalised (the file's summary, index and footer; the server stopped) by
/// [`RunLogger::finish`], or on drop.
pub struct RunLogger {
    out: Outputs,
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

/// The outputs of a [`RunLogger`] and the buffer each message is serialised into once.
struct Outputs {
    mcap: Option<McapFile>,
    live: Option<LiveView>,
    /// Serialised message, reused across messages.
    buf: Vec<u8>,
}

/// An MCAP file being written; `writer` is `None` once finished.
struct McapFile {
    writer: Option<mcap::Writer<BufWriter<File>>>,
    path: PathBuf,
}

/// A channel's ids in each output, its message counter, and whether the live view keeps its
/// last message for late subscribers.
struct Channel {
    mcap: u16,
    live: usize,
    sequence: u32,
    latched: bool,
}

impl RunLogger {
    /// Opens the outputs and writes the data of the whole run at t = 0: the URDF on
    /// `/robot_description`, the terrain on `/terrain` and the robot geometry on
    /// `/robot_geometry`.
    ///
    /// Errors: [`SimError::Io`] if the file cannot be created or written, [`SimError::LogRecord`]
    /// if the model cannot be described (an unnamed body or joint is named from its id; a body
    /// with more than one joint has no URDF form).
    pub fn create(
        outputs: LogOutputs,
        model: &mujoco::Model,
        terrain: &Terrain,
    ) -> Result<RunLogger, SimError> {
        let urdf = robot_urdf(model)?;
        let mut out = Outputs {
            mcap: outputs.mcap.map(McapFile::create).transpose()?,
            live: outputs.live,
            buf: Vec::new(),
        };
        let string = json_bytes(&string_schema())?;
        let state = json_bytes(&state_schema())?;
        let scene = (SCENE_UPDATE.0, SCENE_UPDATE.1.as_bytes());
        let mut description =
            out.add_channel("/robot_description", (STRING_NAME, &string), true)?;
        let mut terrain_channel = out.add_channel("/terrain", scene, true)?;
        let mut geometry = out.add_channel("/robot_geometry", scene, true)?;
        let tf = out.add_channel(
            "/tf",
            (FRAME_TRANSFORMS.0, FRAME_TRANSFORMS.1.as_bytes()),
            false,
        )?;
        let markers = out.add_channel("/markers", scene, false)?;
        let state = out.add_channel("/state", (STATE_NAME, &state), false)?;
        let events = out.add_channel("/events", (LOG.0, LOG.1.as_bytes()), false)?;

        let body_names = body_names(model);
        let parents = model
            .body_parentid()
            .iter()
            .map(|&p| usize::try_from(p).unwrap_or(0))
            .collect();
        out.write(&mut description, 0, &StringMessage { data: &urdf })?;
        out.write(&mut terrain_channel, 0, &terrain_scene(terrain))?;
        out.write(&mut geometry, 0, &robot_geometry_scene(model, &body_names))?;
        Ok(RunLogger {
            out,
            tf,
            markers,
            state,
            events,
            body_names,
            parents,
            terrain: terrain.clone(),
        })
    }

    /// The live view, if the log has one.
    pub fn live(&self) -> Option<&LiveView> {
        self.out.live.as_ref()
    }

    /// Writes the metadata record `name` with `entries` to the MCAP file (the live view has no
    /// metadata). Errors: [`SimError::Io`] or [`SimError::Mcap`] if writing fails.
    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), SimError> {
        match &mut self.out.mcap {
            Some(file) => file.metadata(name, entries),
            None => Ok(()),
        }
    }

    /// Logs one control cycle at log time `state.t`: `/tf` from the body poses in `data`,
    /// `/markers` and `/state` from `state`. With a live view, first waits until `state.t` is
    /// due ([`LiveView`]'s pacing).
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
        if let Some(live) = &mut self.out.live {
            live.pace(state.t, time);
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
        self.out.write(&mut self.state, time, &StateFields(state))
    }

    /// Logs `event` at simulation time `t` on `/events` as a `foxglove.Log` message (levels as
    /// in [`LogEvent`]). Errors as [`RunLogger::log_cycle`].
    pub fn event(&mut self, t: f64, event: &LogEvent) -> Result<(), SimError> {
        let time = log_time(t)?;
        let (level, message) = match event {
            LogEvent::Start { settings } => (LOG_INFO, format!("run: {settings}")),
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
            LogEvent::ForceStart { what, force }
            | LogEvent::ForceEnd {
                what,
                impulse: force,
            } if force.iter().any(|v| !v.is_finite()) => {
                return Err(SimError::LogRecord(format!("non-finite {what} {force:?}")));
            }
            LogEvent::ForceStart { what, force } => (
                LOG_WARNING,
                format!("{what} starts: force ({:.1}, {:.1}) N", force[0], force[1]),
            ),
            LogEvent::ForceEnd { what, impulse } => (
                LOG_INFO,
                format!(
                    "{what} ends: impulse ({:.2}, {:.2}) N s",
                    impulse[0], impulse[1]
                ),
            ),
            LogEvent::Fall { reason } => (LOG_ERROR, format!("fall: {reason}")),
            LogEvent::End { outcome, summary } => {
                let level = match *outcome {
                    "walked" => LOG_INFO,
                    "interrupted" => LOG_WARNING,
                    _ => LOG_ERROR,
                };
                (level, format!("end: {outcome}: {summary}"))
            }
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

    /// Finalises the outputs: the file's last chunk, summary, index and footer, flushed to
    /// disk; then the live view is stopped.
    pub fn finish(mut self) -> Result<(), SimError> {
        self.out.close()
    }
}

impl Drop for RunLogger {
    /// Finalises the outputs if [`RunLogger::finish`] was not called; errors are ignored.
    fn drop(&mut self) {
        let _ = self.out.close();
    }
}

impl Outputs {
    /// Adds a channel on `topic` with the schema `(name, JSON schema)` to every output.
    fn add_channel(
        &mut self,
        topic: &str,
        (schema_name, schema): (&str, &[u8]),
        latched: bool,
    ) -> Result<Channel, SimError> {
        let mcap = match &mut self.mcap {
            Some(file) => file.add_channel(topic, schema_name, schema)?,
            None => 0,
        };
        let live = match &mut self.live {
            Some(live) => live.add_channel(topic, schema_name, schema),
            None => 0,
        };
        Ok(Channel {
            mcap,
            live,
            sequence: 0,
            latched,
        })
    }

    /// Serialises `msg` once and writes it on `channel` at `time` (ns) to every output.
    fn write<M: Serialize>(
        &mut self,
        channel: &mut Channel,
        time: u64,
        msg: &M,
    ) -> Result<(), SimError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg).map_err(|e| SimError::Encode {
            what: "log message",
            reason: e.to_string(),
        })?;
        if let Some(file) = &mut self.mcap {
            file.write(channel, time, &self.buf)?;
        }
        if let Some(live) = &self.live {
            live.write(channel.live, time, &self.buf, channel.latched);
        }
        channel.sequence = channel.sequence.wrapping_add(1);
        Ok(())
    }

    /// Finalises the file, then stops the live view.
    fn close(&mut self) -> Result<(), SimError> {
        let file = match &mut self.mcap {
            Some(file) => file.close(),
            None => Ok(()),
        };
        if let Some(live) = &mut self.live {
            live.close();
        }
        file
    }
}

impl McapFile {
    fn create(path: &Path) -> Result<McapFile, SimError> {
        let file = File::create(path).map_err(|source| SimError::Io {
            path: path.to_owned(),
            source,
        })?;
        let options = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            .compression_threads(0);
        let writer = options
            .create(BufWriter::new(file))
            .map_err(|e| mcap_error(path, e))?;
        Ok(McapFile {
            writer: Some(writer),
            path: path.to_owned(),
        })
    }

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, SimError> {
        self.writer.as_mut().ok_or_else(|| SimError::Mcap {
            path: self.path.clone(),
            reason: "run log already finished".into(),
        })
    }

    /// Adds the schema (once per distinct schema) and a JSON channel on `topic`.
    fn add_channel(
        &mut self,
        topic: &str,
        schema_name: &str,
        schema: &[u8],
    ) -> Result<u16, SimError> {
        let path = self.path.clone();
        let writer = self.writer()?;
        let schema_id = writer
            .add_schema(schema_name, "jsonschema", schema)
            .map_err(|e| mcap_error(&path, e))?;
        writer
            .add_channel(schema_id, topic, "json", &Default::default())
            .map_err(|e| mcap_error(&path, e))
    }

    fn write(&mut self, channel: &Channel, time: u64, data: &[u8]) -> Result<(), SimError> {
        let path = self.path.clone();
        let header = MessageHeader {
            channel_id: channel.mcap,
            sequence: channel.sequence,
            log_time: time,
            publish_time: time,
        };
        self.writer()?
            .write_to_known_channel(&header, data)
            .map_err(|e| mcap_error(&path, e))
    }

    fn metadata(&mut self, name: &str, entries: BTreeMap<String, String>) -> Result<(), SimError> {
        let path = self.path.clone();
        let record = Metadata {
            name: name.to_owned(),
            metadata: entries,
        };
        self.writer()?
            .write_metadata(&record)
            .map_err(|e| mcap_error(&path, e))
    }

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
}

fn json_bytes(value: &serde_json::Value) -> Result<Vec<u8>, SimError> {
    serde_json::to_vec(value).map_err(|e| SimError::Encode {
        what: "JSON schema",
        reason: e.to_string(),
    })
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
        Some(v) => Err(SimError::LogRecord(format!(
            "non-finite value {v} in the state record at t = {}",
            s.t
        ))),
        None => Ok(()),
    }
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
struct StateFields<'a>(&'a StateRecord);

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
