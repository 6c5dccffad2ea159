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
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, OnceLock};

use mcap::records::MessageHeader;
use mujoco::{GeomType, JointType, ObjType};
use serde::ser::SerializeMap;
use serde::{Serialize, Serializer};
use serde_json::{json, Value};

use crate::world::terrain::{Terrain, PLATE_HALF_WIDTH, RUN_OUT_LENGTH};
use crate::SimError;

/// Sole size (length, width) of the robot (models/hrp2c/ROBOT.md: 0.24 m x 0.14 m), for the footstep boxes.
const SOLE_SIZE: [f64; 2] = [0.24, 0.14];

/// Height of the ground markers above the ground, so they are not hidden inside it (m).
const GROUND_MARKER_LIFT: f64 = 0.002;

/// Depth of the terrain boxes below the lowest plate (m).
const TERRAIN_BASE_DEPTH: f64 = 0.05;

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
    /// Errors: [`SimError::Io`] if the file cannot be created or written, [`SimError::BadInput`]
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
    /// kinematics (`xpos`/`xquat`). Errors: [`SimError::BadInput`] for a negative or non-finite
    /// time, a non-finite number in `state` or in the body poses, a support polygon longer than
    /// [`SUPPORT_POLYGON_MAX`]; [`SimError::Io`] if writing fails.
    pub fn log_cycle(&mut self, data: &mujoco::Data, state: &StateRecord) -> Result<(), SimError> {
        let time = log_time(state.t)?;
        check_state(state)?;
        let (xpos, xquat) = (data.xpos(), data.xquat());
        if xpos.len() != self.body_names.len() {
            return Err(SimError::BadInput(format!(
                "run log: data has {} bodies, the logged model {}",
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
            return Err(SimError::BadInput(
                "run log: non-finite body pose in the simulation state".into(),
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
                    return Err(SimError::BadInput(format!(
                        "run log: non-finite reset jump {tau_jump}"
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
        let writer = self.writer.as_mut().ok_or_else(|| {
            SimError::Failed(format!("{}: run log already finished", self.path.display()))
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

/// The terrain as boxes: every plate from a common base up to its height, plus the flat
/// run-outs (or one flat slab for flat ground).
fn terrain_scene(terrain: &Terrain) -> SceneUpdate {
    let base = terrain.min_height() - TERRAIN_BASE_DEPTH;
    let mut strips: Vec<(f64, f64, f64)> = Vec::new();
    match (terrain.plates.first(), terrain.plates.last()) {
        (Some(first), Some(last)) => {
            strips.push((first.x_min - RUN_OUT_LENGTH, first.x_min, 0.0));
            strips.extend(terrain.plates.iter().map(|p| (p.x_min, p.x_max, p.height)));
            strips.push((last.x_max, last.x_max + RUN_OUT_LENGTH, 0.0));
        }
        _ => strips.push((-RUN_OUT_LENGTH, RUN_OUT_LENGTH, 0.0)),
    }
    let cubes = strips
        .iter()
        .enumerate()
        .map(|(i, &(x0, x1, top))| {
            let shade = if i % 2 == 0 { 0.55 } else { 0.45 };
            Cube {
                pose: Pose::at([0.5 * (x0 + x1), 0.0, 0.5 * (top + base)]),
                size: [x1 - x0, 2.0 * PLATE_HALF_WIDTH, top - base].into(),
                color: Color::new(shade, shade, shade + 0.05, 1.0),
            }
        })
        .collect();
    SceneUpdate::one(SceneEntity {
        cubes,
        ..SceneEntity::new("terrain", "world", Time::ZERO, false)
    })
}

/// The per-cycle markers, all in frame `world`; ground markers at the terrain height.
fn marker_scene(terrain: &Terrain, stamp: Time, s: &StateRecord) -> SceneUpdate {
    let on_ground = |p: [f64; 2]| [p[0], p[1], terrain.height_at(p[0]) + GROUND_MARKER_LIFT];
    let ball = |c: [f64; 3], d: f64, color: Color| Sphere {
        pose: Pose::at(c),
        size: [d, d, d].into(),
        color,
    };
    let disc = |p: [f64; 2], d: f64, color: Color| Sphere {
        pose: Pose::at(on_ground(p)),
        size: [d, d, 0.004].into(),
        color,
    };
    let entity = |id: &'static str| SceneEntity::new(id, "world", stamp, false);
    let com = SceneEntity {
        spheres: vec![
            ball(s.com, 0.06, Color::new(0.9, 0.1, 0.1, 1.0)),
            ball(
                [s.com_ref[0], s.com_ref[1], s.com[2]],
                0.04,
                Color::new(0.9, 0.5, 0.5, 0.6),
            ),
        ],
        ..entity("com")
    };
    let zmp = SceneEntity {
        spheres: vec![
            disc(s.zmp, 0.04, Color::new(0.1, 0.8, 0.1, 1.0)),
            disc(s.zmp_expected, 0.035, Color::new(1.0, 0.6, 0.0, 1.0)),
            disc(s.zmp_ref, 0.03, Color::new(0.1, 0.3, 1.0, 1.0)),
        ],
        ..entity("zmp")
    };
    let polygon = &s.support_polygon[..s.support_polygon_len];
    let support = SceneEntity {
        lines: vec![Line {
            line_type: LINE_LOOP,
            pose: Pose::at([0.0; 3]),
            thickness: 0.006,
            scale_invariant: false,
            points: polygon.iter().map(|&p| on_ground(p).into()).collect(),
            color: Color::new(0.2, 0.6, 1.0, 1.0),
            colors: &[],
            indices: &[],
        }],
        ..entity("support_polygon")
    };
    let footholds = SceneEntity {
        cubes: s
            .footholds
            .iter()
            .map(|&f| Cube {
                pose: Pose::at([f[0], f[1], f[2] + GROUND_MARKER_LIFT]),
                size: [SOLE_SIZE[0], SOLE_SIZE[1], 0.004].into(),
                color: Color::new(1.0, 0.9, 0.2, 0.5),
            })
            .collect(),
        ..entity("footholds")
    };
    SceneUpdate {
        deletions: &[],
        entities: vec![com, zmp, support, footholds],
    }
}

impl Channel {
    fn new(id: u16) -> Channel {
        Channel { id, sequence: 0 }
    }
}

/// A flag that becomes `true` on Ctrl-C (SIGINT), for a run loop to poll so it can stop and
/// finish its log cleanly. The handler is installed on the first call; later calls return the
/// same flag. If another handler is already installed, a warning is printed and the flag never
/// becomes set.
pub fn install_interrupt_flag() -> Arc<AtomicBool> {
    static FLAG: OnceLock<Arc<AtomicBool>> = OnceLock::new();
    FLAG.get_or_init(|| {
        let flag = Arc::new(AtomicBool::new(false));
        let handler_flag = Arc::clone(&flag);
        if let Err(e) = ctrlc::set_handler(move || handler_flag.store(true, Ordering::SeqCst)) {
            eprintln!("warning: cannot install the Ctrl-C handler: {e}");
        }
        flag
    })
    .clone()
}

fn mcap_error(path: &Path, e: mcap::McapError) -> SimError {
    match e {
        mcap::McapError::Io(source) => SimError::Io {
            path: path.to_owned(),
            source,
        },
        other => SimError::Failed(format!("{}: MCAP: {other}", path.display())),
    }
}

fn json_error(path: &Path, e: serde_json::Error) -> SimError {
    SimError::Failed(format!("{}: JSON: {e}", path.display()))
}

/// Simulation time `t` (s) as MCAP log time (ns).
fn log_time(t: f64) -> Result<u64, SimError> {
    let ns = (t * 1e9).round();
    // 1.8e19 ns is beyond u64; 1e19 is a safe bound far past any run.
    if !t.is_finite() || t < 0.0 || ns >= 1e19 {
        return Err(SimError::BadInput(format!(
            "run log: time must be finite and >= 0, got {t}"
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
        return Err(SimError::BadInput(format!(
            "run log: support polygon has {} vertices, at most {SUPPORT_POLYGON_MAX}",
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
        Some(v) => Err(SimError::BadInput(format!(
            "run log: non-finite value {v} in the state record at t = {}",
            s.t
        ))),
        None => Ok(()),
    }
}

/// Number of named values on `/state`.
const STATE_FIELD_COUNT: usize = 28;

/// The `/state` values by name, in the order they are written.
fn state_fields(s: &StateRecord) -> [(&'static str, f64); STATE_FIELD_COUNT] {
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
fn body_names(model: &mujoco::Model) -> Vec<String> {
    (0..model.nbody())
        .map(|i| match model.id2name(ObjType::Body, i) {
            Some(name) => name.to_owned(),
            None if i == 0 => "world".to_owned(),
            None => format!("body{i}"),
        })
        .collect()
}

// ---------------------------------------------------------------------------------------------
// Rotations (MuJoCo quaternions are w x y z).

fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    [
        a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
        a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
        a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
        a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0],
    ]
}

fn quat_conj(q: [f64; 4]) -> [f64; 4] {
    [q[0], -q[1], -q[2], -q[3]]
}

/// `v` rotated by the unit quaternion `q`.
fn quat_rotate(q: [f64; 4], v: [f64; 3]) -> [f64; 3] {
    let r = quat_mul(quat_mul(q, [0.0, v[0], v[1], v[2]]), quat_conj(q));
    [r[1], r[2], r[3]]
}

/// Pose of a child frame in its parent frame from both world poses.
fn relative_pose(
    parent_pos: [f64; 3],
    parent_quat: [f64; 4],
    pos: [f64; 3],
    quat: [f64; 4],
) -> ([f64; 3], [f64; 4]) {
    let inv = quat_conj(parent_quat);
    let d = [
        pos[0] - parent_pos[0],
        pos[1] - parent_pos[1],
        pos[2] - parent_pos[2],
    ];
    (quat_rotate(inv, d), quat_mul(inv, quat))
}

/// URDF roll-pitch-yaw (rotation `Rz(yaw) Ry(pitch) Rx(roll)`) of a unit quaternion.
fn quat_to_rpy(q: [f64; 4]) -> [f64; 3] {
    let [w, x, y, z] = q;
    let roll = (2.0 * (w * x + y * z)).atan2(1.0 - 2.0 * (x * x + y * y));
    let pitch = (2.0 * (w * y - z * x)).clamp(-1.0, 1.0).asin();
    let yaw = (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z));
    [roll, pitch, yaw]
}

// ---------------------------------------------------------------------------------------------
// Robot description (URDF) and geometry.

/// A URDF of `model`: one link per body (mass and CoM, visual boxes, cylinders, spheres and
/// capsules from the geoms), one joint per non-world body. The joint origin is the body frame in
/// its parent at the reference configuration (`body_pos`/`body_quat`); hinge joints become
/// revolute (continuous if unlimited) with `jnt_axis` and `jnt_range`, slides prismatic, the free
/// joint floating, a ball joint spherical and a body without joint fixed. The effort limit is the
/// force range of the joint's actuator (0 if none); the velocity limit is unknown to the model
/// and written as 0. URDF rotates about the link origin, so a MuJoCo joint anchor (`jnt_pos`)
/// away from the body origin is not represented; it only matters without `/tf`.
fn robot_urdf(model: &mujoco::Model) -> Result<String, SimError> {
    let names = body_names(model);
    let mut links: Vec<urdf_rs::Link> = names
        .iter()
        .enumerate()
        .map(|(i, name)| urdf_rs::Link {
            name: name.clone(),
            inertial: urdf_rs::Inertial {
                origin: urdf_rs::Pose {
                    xyz: urdf_rs::Vec3(model.body_ipos()[i]),
                    rpy: urdf_rs::Vec3([0.0; 3]),
                },
                mass: urdf_rs::Mass {
                    value: model.body_mass()[i],
                },
                inertia: urdf_rs::Inertia::default(),
            },
            visual: Vec::new(),
            collision: Vec::new(),
        })
        .collect();
    for g in 0..model.ngeom() {
        let body = usize::try_from(model.geom_bodyid()[g]).unwrap_or(0);
        if body == 0 {
            continue; // ground and other world geoms are drawn on /terrain
        }
        let size = model.geom_size()[g];
        let geometry = match model.geom_type_of(g) {
            Some(GeomType::Box) => urdf_rs::Geometry::Box {
                size: urdf_rs::Vec3([2.0 * size[0], 2.0 * size[1], 2.0 * size[2]]),
            },
            Some(GeomType::Sphere) => urdf_rs::Geometry::Sphere { radius: size[0] },
            Some(GeomType::Cylinder) => urdf_rs::Geometry::Cylinder {
                radius: size[0],
                length: 2.0 * size[1],
            },
            Some(GeomType::Capsule) => urdf_rs::Geometry::Capsule {
                radius: size[0],
                length: 2.0 * size[1],
            },
            _ => continue,
        };
        let rgba = model.geom_rgba()[g].map(decimal_f64);
        links[body].visual.push(urdf_rs::Visual {
            name: model.id2name(ObjType::Geom, g).map(str::to_owned),
            origin: urdf_rs::Pose {
                xyz: urdf_rs::Vec3(model.geom_pos()[g]),
                rpy: urdf_rs::Vec3(quat_to_rpy(model.geom_quat()[g])),
            },
            geometry,
            material: Some(urdf_rs::Material {
                name: format!("geom{g}"),
                color: Some(urdf_rs::Color {
                    rgba: urdf_rs::Vec4(rgba),
                }),
                texture: None,
            }),
        });
    }
    let mut joints = Vec::with_capacity(names.len().saturating_sub(1));
    for (i, child) in names.iter().enumerate().skip(1) {
        let parent = usize::try_from(model.body_parentid()[i]).unwrap_or(0);
        let jnt_count = usize::try_from(model.body_jntnum()[i]).unwrap_or(0);
        let origin = urdf_rs::Pose {
            xyz: urdf_rs::Vec3(model.body_pos()[i]),
            rpy: urdf_rs::Vec3(quat_to_rpy(model.body_quat()[i])),
        };
        let mut joint = urdf_rs::Joint {
            name: format!("{child}_fixed"),
            joint_type: urdf_rs::JointType::Fixed,
            origin,
            parent: urdf_rs::LinkName {
                link: names[parent].clone(),
            },
            child: urdf_rs::LinkName {
                link: child.clone(),
            },
            axis: urdf_rs::Axis::default(),
            limit: urdf_rs::JointLimit::default(),
            calibration: None,
            dynamics: None,
            mimic: None,
            safety_controller: None,
        };
        match jnt_count {
            0 => {}
            1 => {
                let j = usize::try_from(model.body_jntadr()[i]).unwrap_or(0);
                joint.name = model
                    .id2name(ObjType::Joint, j)
                    .map_or_else(|| format!("joint{j}"), str::to_owned);
                joint.axis = urdf_rs::Axis {
                    xyz: urdf_rs::Vec3(model.jnt_axis()[j]),
                };
                let limited = model.jnt_limited()[j] != 0;
                joint.joint_type = match model.joint_type(j) {
                    Some(JointType::Free) => urdf_rs::JointType::Floating,
                    Some(JointType::Ball) => urdf_rs::JointType::Spherical,
                    Some(JointType::Slide) => urdf_rs::JointType::Prismatic,
                    Some(JointType::Hinge) if limited => urdf_rs::JointType::Revolute,
                    Some(JointType::Hinge) => urdf_rs::JointType::Continuous,
                    None => {
                        return Err(SimError::BadInput(format!(
                            "run log: joint {} has an unknown type",
                            joint.name
                        )))
                    }
                };
                if limited {
                    let [lower, upper] = model.jnt_range()[j];
                    joint.limit.lower = lower;
                    joint.limit.upper = upper;
                }
                joint.limit.effort = joint_effort(model, j);
            }
            n => {
                return Err(SimError::BadInput(format!(
                    "run log: body {child} has {n} joints; a URDF link has one"
                )))
            }
        }
        joints.push(joint);
    }
    let robot = urdf_rs::Robot {
        name: "robot".to_owned(),
        version: None,
        links,
        joints,
        materials: Vec::new(),
    };
    urdf_rs::write_to_string(&robot)
        .map_err(|e| SimError::Failed(format!("run log: cannot write the URDF: {e}")))
}

/// `x` as the `f64` of its shortest decimal form, so a colour written as 0.8 in the model
/// stays 0.8 in the log instead of 0.800000011920929.
fn decimal_f64(x: f32) -> f64 {
    x.to_string().parse().unwrap_or(f64::from(x))
}

/// Largest force magnitude of the actuator driving joint `j`, 0 if none drives it.
fn joint_effort(model: &mujoco::Model, j: usize) -> f64 {
    model
        .actuator_trnid()
        .iter()
        .zip(model.actuator_forcerange())
        .filter(|(trn, _)| usize::try_from(trn[0]).ok() == Some(j))
        .map(|(_, range)| range[0].abs().max(range[1].abs()))
        .find(|v| v.is_finite())
        .unwrap_or(0.0)
}

/// The robot's geoms as one scene entity per body, locked to the body frame.
fn robot_geometry_scene(model: &mujoco::Model, names: &[String]) -> SceneUpdate {
    let mut entities: Vec<SceneEntity> = names
        .iter()
        .map(|name| SceneEntity::new(name.clone(), name.clone(), Time::ZERO, true))
        .collect();
    for g in 0..model.ngeom() {
        let body = usize::try_from(model.geom_bodyid()[g]).unwrap_or(0);
        if body == 0 {
            continue;
        }
        let [r, gr, b, a] = model.geom_rgba()[g].map(decimal_f64);
        let color = Color::new(r, gr, b, a);
        let (pos, quat, size) = (
            model.geom_pos()[g],
            model.geom_quat()[g],
            model.geom_size()[g],
        );
        let pose = Pose::new(pos, quat);
        let e = &mut entities[body];
        match model.geom_type_of(g) {
            Some(GeomType::Box) => e.cubes.push(Cube {
                pose,
                size: [2.0 * size[0], 2.0 * size[1], 2.0 * size[2]].into(),
                color,
            }),
            Some(GeomType::Sphere) => e.spheres.push(Sphere {
                pose,
                size: [2.0 * size[0]; 3].into(),
                color,
            }),
            Some(GeomType::Ellipsoid) => e.spheres.push(Sphere {
                pose,
                size: [2.0 * size[0], 2.0 * size[1], 2.0 * size[2]].into(),
                color,
            }),
            Some(GeomType::Cylinder) => e.cylinders.push(Cylinder::new(pose, size, color)),
            Some(GeomType::Capsule) => {
                e.cylinders.push(Cylinder::new(pose, size, color));
                for end in [-size[1], size[1]] {
                    let offset = quat_rotate(quat, [0.0, 0.0, end]);
                    e.spheres.push(Sphere {
                        pose: Pose::new(
                            [pos[0] + offset[0], pos[1] + offset[1], pos[2] + offset[2]],
                            quat,
                        ),
                        size: [2.0 * size[0]; 3].into(),
                        color,
                    });
                }
            }
            _ => {}
        }
    }
    entities.retain(|e| !(e.cubes.is_empty() && e.spheres.is_empty() && e.cylinders.is_empty()));
    SceneUpdate {
        deletions: &[],
        entities,
    }
}

// ---------------------------------------------------------------------------------------------
// Foxglove message types, serialised as JSON (field names as in Foxglove's schemas).

/// `foxglove.Log` levels.
const LOG_INFO: u8 = 2;
const LOG_WARNING: u8 = 3;
const LOG_ERROR: u8 = 4;

/// `foxglove.LinePrimitive` type: closed polygon.
const LINE_LOOP: u8 = 1;

/// A never-used primitive type, for the primitive lists this logger leaves empty.
#[derive(Serialize)]
enum Unused {}

#[derive(Serialize, Clone, Copy)]
struct Time {
    sec: u64,
    nsec: u32,
}

impl Time {
    const ZERO: Time = Time { sec: 0, nsec: 0 };

    fn from_ns(ns: u64) -> Time {
        Time {
            sec: ns / 1_000_000_000,
            // The remainder is below 1e9 and fits.
            nsec: (ns % 1_000_000_000) as u32,
        }
    }
}

#[derive(Serialize, Clone, Copy)]
struct Vector3 {
    x: f64,
    y: f64,
    z: f64,
}

impl From<[f64; 3]> for Vector3 {
    fn from([x, y, z]: [f64; 3]) -> Vector3 {
        Vector3 { x, y, z }
    }
}

#[derive(Serialize, Clone, Copy)]
struct Quaternion {
    x: f64,
    y: f64,
    z: f64,
    w: f64,
}

impl From<[f64; 4]> for Quaternion {
    /// From a MuJoCo quaternion (w x y z).
    fn from([w, x, y, z]: [f64; 4]) -> Quaternion {
        Quaternion { x, y, z, w }
    }
}

#[derive(Serialize, Clone, Copy)]
struct Pose {
    position: Vector3,
    orientation: Quaternion,
}

impl Pose {
    fn new(position: [f64; 3], quat: [f64; 4]) -> Pose {
        Pose {
            position: position.into(),
            orientation: quat.into(),
        }
    }

    fn at(position: [f64; 3]) -> Pose {
        Pose::new(position, [1.0, 0.0, 0.0, 0.0])
    }
}

#[derive(Serialize, Clone, Copy)]
struct Color {
    r: f64,
    g: f64,
    b: f64,
    a: f64,
}

impl Color {
    fn new(r: f64, g: f64, b: f64, a: f64) -> Color {
        Color { r, g, b, a }
    }
}

#[derive(Serialize)]
struct FrameTransform<'a> {
    timestamp: Time,
    parent_frame_id: &'a str,
    child_frame_id: &'a str,
    translation: Vector3,
    rotation: Quaternion,
}

#[derive(Serialize)]
struct FrameTransforms<'a> {
    transforms: Vec<FrameTransform<'a>>,
}

#[derive(Serialize)]
struct Cube {
    pose: Pose,
    size: Vector3,
    color: Color,
}

#[derive(Serialize)]
struct Sphere {
    pose: Pose,
    size: Vector3,
    color: Color,
}

#[derive(Serialize)]
struct Cylinder {
    pose: Pose,
    size: Vector3,
    bottom_scale: f64,
    top_scale: f64,
    color: Color,
}

impl Cylinder {
    /// A MuJoCo cylinder (radius, half-length) at `pose`, axis along its z.
    fn new(pose: Pose, size: [f64; 3], color: Color) -> Cylinder {
        Cylinder {
            pose,
            size: [2.0 * size[0], 2.0 * size[0], 2.0 * size[1]].into(),
            bottom_scale: 1.0,
            top_scale: 1.0,
            color,
        }
    }
}

#[derive(Serialize)]
struct Line {
    #[serde(rename = "type")]
    line_type: u8,
    pose: Pose,
    thickness: f64,
    scale_invariant: bool,
    points: Vec<Vector3>,
    color: Color,
    colors: &'static [Color],
    indices: &'static [u32],
}

#[derive(Serialize)]
struct KeyValuePair {
    key: String,
    value: String,
}

#[derive(Serialize)]
struct SceneEntity {
    timestamp: Time,
    frame_id: String,
    id: String,
    lifetime: Time,
    frame_locked: bool,
    metadata: Vec<KeyValuePair>,
    arrows: &'static [Unused],
    cubes: Vec<Cube>,
    spheres: Vec<Sphere>,
    cylinders: Vec<Cylinder>,
    lines: Vec<Line>,
    triangles: &'static [Unused],
    texts: &'static [Unused],
    models: &'static [Unused],
}

impl SceneEntity {
    /// An empty entity that lives until replaced (lifetime 0).
    fn new(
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
            arrows: &[],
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
struct SceneUpdate {
    deletions: &'static [Unused],
    entities: Vec<SceneEntity>,
}

impl SceneUpdate {
    fn one(entity: SceneEntity) -> SceneUpdate {
        SceneUpdate {
            deletions: &[],
            entities: vec![entity],
        }
    }
}

#[derive(Serialize)]
struct Log<'a> {
    timestamp: Time,
    level: u8,
    message: &'a str,
    name: &'a str,
    file: &'a str,
    line: u32,
}

#[derive(Serialize)]
struct StringMessage<'a> {
    data: &'a str,
}

// ---------------------------------------------------------------------------------------------
// JSON schemas of the messages above (JSON Schema, as Foxglove reads them).

fn number() -> Value {
    json!({ "type": "number" })
}

fn object(title: &str, properties: &[(&str, Value)]) -> Value {
    let props: serde_json::Map<String, Value> = properties
        .iter()
        .map(|(k, v)| ((*k).to_owned(), v.clone()))
        .collect();
    json!({ "title": title, "type": "object", "properties": props })
}

fn array(items: Value) -> Value {
    json!({ "type": "array", "items": items })
}

fn time_schema(title: &str) -> Value {
    json!({
        "title": title,
        "type": "object",
        "properties": {
            "sec": { "type": "integer", "minimum": 0 },
            "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 }
        }
    })
}

fn vector3_schema() -> Value {
    object(
        "foxglove.Vector3",
        &[("x", number()), ("y", number()), ("z", number())],
    )
}

fn quaternion_schema() -> Value {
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

fn pose_schema() -> Value {
    object(
        "foxglove.Pose",
        &[
            ("position", vector3_schema()),
            ("orientation", quaternion_schema()),
        ],
    )
}

fn color_schema() -> Value {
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

fn enum_schema(title: &str, values: &[(&str, u8)]) -> Value {
    let one_of: Vec<Value> = values
        .iter()
        .map(|(name, v)| json!({ "title": name, "const": v }))
        .collect();
    json!({ "title": title, "oneOf": one_of })
}

fn string_schema() -> Value {
    object(
        "std_msgs/msg/String",
        &[("data", json!({ "type": "string" }))],
    )
}

fn frame_transforms_schema() -> Value {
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

fn scene_update_schema() -> Value {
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

fn log_schema() -> Value {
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

fn state_schema() -> Value {
    let fields: Vec<(&str, Value)> = state_fields(&StateRecord::default())
        .iter()
        .map(|(name, _)| (*name, number()))
        .collect();
    object("sim.State", &fields)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-12)
    }

    #[test]
    fn relative_pose_inverts_composition() {
        // Parent rotated 90 degrees about z at (1, 2, 3); child 1 m along the parent's x.
        let h = std::f64::consts::FRAC_1_SQRT_2;
        let parent_q = [h, 0.0, 0.0, h];
        let (t, q) = relative_pose([1.0, 2.0, 3.0], parent_q, [1.0, 3.0, 3.0], parent_q);
        assert!(close(&t, &[1.0, 0.0, 0.0]), "{t:?}");
        assert!(close(&q, &[1.0, 0.0, 0.0, 0.0]), "{q:?}");
    }

    #[test]
    fn rpy_of_single_axis_rotations() {
        let a: f64 = 0.3;
        let (c, s) = ((a / 2.0).cos(), (a / 2.0).sin());
        assert!(close(&quat_to_rpy([c, s, 0.0, 0.0]), &[a, 0.0, 0.0]));
        assert!(close(&quat_to_rpy([c, 0.0, s, 0.0]), &[0.0, a, 0.0]));
        assert!(close(&quat_to_rpy([c, 0.0, 0.0, s]), &[0.0, 0.0, a]));
    }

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
