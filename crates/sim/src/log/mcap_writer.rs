//! Run logs for Foxglove (docs/method.md#run-logs): an MCAP file, a live view, or both.
//!
//! A [`RunLogger`] writes one closed-loop run to its [`LogOutputs`]: an MCAP file
//! (zstd-compressed chunks, with a summary and index so Foxglove can seek) and/or a
//! [`LiveView`] over the Foxglove WebSocket protocol, with the same channels and messages. Every
//! message is JSON with a `jsonschema` schema. Foxglove recognises its well-known types by the
//! schema *name* and reads their fields from the schema, so those channels carry Foxglove's
//! official schemas (`super::schemas`) under their names `foxglove.FrameTransforms`,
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
use serde::Serialize;

use super::foxglove::*;
use super::frames::{body_names, relative_pose};
use super::live::LiveView;
use super::record::{check_state, LogEvent, StateFields, StateRecord};
use super::scene::{marker_scene, robot_geometry_scene, terrain_scene};
use super::schemas::*;
use super::urdf::robot_urdf;
use crate::log::LogError;
use crate::world::terrain::Terrain;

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
    /// The live view's teleoperation warnings, logged on `/events` with the next cycle.
    warnings: Vec<String>,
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
    /// Errors: [`LogError::Io`] if the file cannot be created or written, [`LogError::Record`]
    /// if the model cannot be described (an unnamed body or joint is named from its id; a body
    /// with more than one joint has no URDF form).
    pub fn create(
        outputs: LogOutputs,
        model: &mujoco::Model,
        terrain: &Terrain,
    ) -> Result<RunLogger, LogError> {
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
            warnings: Vec::new(),
        })
    }

    /// The live view, if the log has one.
    pub fn live(&self) -> Option<&LiveView> {
        self.out.live.as_ref()
    }

    /// Writes the metadata record `name` with `entries` to the MCAP file (the live view has no
    /// metadata). Errors: [`LogError::Io`] or [`LogError::Mcap`] if writing fails.
    pub fn metadata(
        &mut self,
        name: &str,
        entries: BTreeMap<String, String>,
    ) -> Result<(), LogError> {
        match &mut self.out.mcap {
            Some(file) => file.metadata(name, entries),
            None => Ok(()),
        }
    }

    /// Logs one control cycle at log time `state.t`: `/tf` from the body poses in `data`,
    /// `/markers` and `/state` from `state`. With a live view, first waits until `state.t` is
    /// due ([`LiveView`]'s pacing), and then logs the live view's teleoperation warnings on
    /// `/events` ([`LogEvent::Warning`]).
    ///
    /// `data` must belong to the model given to [`RunLogger::create`] and have up-to-date
    /// kinematics (`xpos`/`xquat`). Errors: [`LogError::Record`] for a negative or non-finite
    /// time, a non-finite number in `state` or in the body poses, a support polygon longer than
    /// [`super::record::SUPPORT_POLYGON_MAX`]; [`LogError::Io`] if writing fails.
    pub fn log_cycle(&mut self, data: &mujoco::Data, state: &StateRecord) -> Result<(), LogError> {
        let time = log_time(state.t)?;
        check_state(state)?;
        let (xpos, xquat) = (data.xpos(), data.xquat());
        if xpos.len() != self.body_names.len() {
            return Err(LogError::Record(format!(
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
            return Err(LogError::Record(
                "non-finite body pose in the simulation state".into(),
            ));
        }
        if let Some(live) = &mut self.out.live {
            live.pace(state.t, time);
            live.take_warnings(&mut self.warnings);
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
        self.out.write(&mut self.state, time, &StateFields(state))?;
        for message in std::mem::take(&mut self.warnings) {
            self.event(state.t, &LogEvent::Warning { message })?;
        }
        Ok(())
    }

    /// Logs `event` at simulation time `t` on `/events` as a `foxglove.Log` message (levels as
    /// in [`LogEvent`]). Errors as [`RunLogger::log_cycle`].
    pub fn event(&mut self, t: f64, event: &LogEvent) -> Result<(), LogError> {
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
                    return Err(LogError::Record(format!(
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
                return Err(LogError::Record(format!("non-finite {what} {force:?}")));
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
            LogEvent::Warning { message } => (LOG_WARNING, message.clone()),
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
    pub fn finish(mut self) -> Result<(), LogError> {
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
    ) -> Result<Channel, LogError> {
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
    ) -> Result<(), LogError> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg).map_err(|e| LogError::Encode {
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
    fn close(&mut self) -> Result<(), LogError> {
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
    fn create(path: &Path) -> Result<McapFile, LogError> {
        let file = File::create(path).map_err(|source| LogError::Io {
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

    fn writer(&mut self) -> Result<&mut mcap::Writer<BufWriter<File>>, LogError> {
        self.writer.as_mut().ok_or_else(|| LogError::Mcap {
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
    ) -> Result<u16, LogError> {
        let path = self.path.clone();
        let writer = self.writer()?;
        let schema_id = writer
            .add_schema(schema_name, "jsonschema", schema)
            .map_err(|e| mcap_error(&path, e))?;
        writer
            .add_channel(schema_id, topic, "json", &Default::default())
            .map_err(|e| mcap_error(&path, e))
    }

    fn write(&mut self, channel: &Channel, time: u64, data: &[u8]) -> Result<(), LogError> {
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

    fn metadata(&mut self, name: &str, entries: BTreeMap<String, String>) -> Result<(), LogError> {
        let path = self.path.clone();
        let record = Metadata {
            name: name.to_owned(),
            metadata: entries,
        };
        self.writer()?
            .write_metadata(&record)
            .map_err(|e| mcap_error(&path, e))
    }

    fn close(&mut self) -> Result<(), LogError> {
        let Some(mut writer) = self.writer.take() else {
            return Ok(());
        };
        writer.finish().map_err(|e| mcap_error(&self.path, e))?;
        let file = writer.into_inner().into_inner().map_err(|e| LogError::Io {
            path: self.path.clone(),
            source: e.into_error(),
        })?;
        file.sync_all().map_err(|source| LogError::Io {
            path: self.path.clone(),
            source,
        })
    }
}

fn json_bytes(value: &serde_json::Value) -> Result<Vec<u8>, LogError> {
    serde_json::to_vec(value).map_err(|e| LogError::Encode {
        what: "JSON schema",
        reason: e.to_string(),
    })
}

fn mcap_error(path: &Path, e: mcap::McapError) -> LogError {
    match e {
        mcap::McapError::Io(source) => LogError::Io {
            path: path.to_owned(),
            source,
        },
        other => LogError::Mcap {
            path: path.to_owned(),
            reason: other.to_string(),
        },
    }
}

/// Simulation time `t` (s) as MCAP log time (ns).
fn log_time(t: f64) -> Result<u64, LogError> {
    let ns = (t * 1e9).round();
    // 1.8e19 ns is beyond u64; 1e19 is a safe bound far past any run.
    if !t.is_finite() || t < 0.0 || ns >= 1e19 {
        return Err(LogError::Record(format!(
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
}
