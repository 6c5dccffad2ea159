//! The MCAP run logger (`sim::log::record`, `sim::log::mcap_writer`, `sim::log::walk_log`):
//! files written from a stepped MuJoCo model and from real walks read back with the `mcap` crate as the Foxglove data
//! the logger promises (docs/method.md#run-logs): Foxglove's official schemas (as published in
//! `foxglove/schemas/`), every message valid against its channel's schema, data from t = 0, the
//! `run` and `outcome` metadata and a final event for every outcome.
#![forbid(unsafe_code)]

mod common;

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

use mujoco::{Data, Model, ObjType};
use serde_json::Value;
use sha2::{Digest, Sha256};
use sim::cmd::cli::Cli;
use sim::log::mcap_writer::{LogOutputs, RunLogger};
use sim::log::record::{LogEvent, StateRecord};
use sim::log::walk_log::WalkLog;
use sim::log::LogError;
use sim::run::walk::{prepare, CycleRecord, ObserverError, WalkEvent, WalkObserver};
use sim::world::side::Feet;
use sim::world::terrain::Terrain;
use sim::SimError;

/// Cycles of the made-up runs that are "settling" (no controller, no pattern fields).
const SETTLE_CYCLES: usize = 20;

/// Physics steps per control cycle (1 ms physics, 200 cycles/s).
const STEPS_PER_CYCLE: usize = 5;

fn model() -> Model {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/hrp2c/scene_flat.xml");
    Model::from_xml_file(path).expect("robot scene loads")
}

fn body_names(model: &Model) -> Vec<String> {
    (0..model.nbody())
        .map(|i| model.id2name(ObjType::Body, i).unwrap().to_owned())
        .collect()
}

/// A made-up but varying record for cycle `k` at time `t`, from the simulated CoM.
fn record(k: usize, t: f64, data: &Data) -> StateRecord {
    let c = data.subtree_com()[0];
    let s = (k as f64 * 0.05).sin();
    StateRecord {
        t,
        t_control: (k >= SETTLE_CYCLES).then_some(t - 0.1),
        tau: t - 0.001 * k as f64 / 10.0,
        com: c,
        com_ref: [c[0] + 0.001, c[1] - 0.001],
        zmp: [0.01 * s, 0.05 * s],
        zmp_ref: [0.0, 0.05 * s],
        zmp_expected: [0.002, 0.05 * s + 0.001],
        paux: [0.002, 0.001],
        uaux: [0.1 * s, -0.1 * s],
        pitch: 0.01 * s,
        roll: -0.01 * s,
        pitch_rate: 0.1,
        roll_rate: -0.1,
        foot_fz: Feet {
            right: 280.0 + s,
            left: 290.0 - s,
        },
        phase: ((k / 40) % 3) as u8,
        resets: (k / 100) as u32,
        footholds: Feet {
            right: [0.0, -0.06, 0.0],
            left: [0.0, 0.06, 0.0],
        },
        support_polygon: {
            let mut p = [[0.0; 2]; 8];
            p[..4].copy_from_slice(&[[-0.12, -0.13], [0.12, -0.13], [0.12, 0.13], [-0.12, 0.13]]);
            p
        },
        support_polygon_len: 4,
        ..StateRecord::default()
    }
}

/// Simulates `cycles` control cycles from the half-sitting keyframe and logs each one (the first
/// [`SETTLE_CYCLES`] as settling, and an event every 40 cycles). Returns the last cycle's body positions and orientations and its
/// state record.
fn run(
    logger: &mut RunLogger,
    model: &Model,
    cycles: usize,
) -> (Vec<[f64; 3]>, Vec<[f64; 4]>, StateRecord) {
    let mut data = Data::new(model);
    data.reset_keyframe(0).unwrap();
    data.forward();
    let mut last = StateRecord::default();
    for k in 0..cycles {
        for _ in 0..STEPS_PER_CYCLE {
            data.step();
        }
        data.forward();
        last = record(k, data.time(), &data);
        logger.log_cycle(&data, &last).unwrap();
        if k % 40 == 39 {
            let event = if k % 80 == 39 {
                LogEvent::Phase { from: 0, to: 1 }
            } else {
                LogEvent::Reset { tau_jump: -0.0125 }
            };
            logger.event(data.time(), &event).unwrap();
        }
    }
    (data.xpos().to_vec(), data.xquat().to_vec(), last)
}

fn write_run(path: &Path, cycles: usize) -> (Vec<[f64; 3]>, Vec<[f64; 4]>, StateRecord) {
    let model = model();
    let mut logger = RunLogger::create(LogOutputs::mcap(path), &model, &Terrain::flat()).unwrap();
    let out = run(&mut logger, &model, cycles);
    logger.finish().unwrap();
    out
}

/// Messages by topic: (log time, JSON payload).
fn messages_by_topic(bytes: &[u8]) -> BTreeMap<String, Vec<(u64, Value)>> {
    let mut topics: BTreeMap<String, Vec<(u64, Value)>> = BTreeMap::new();
    for msg in mcap::MessageStream::new(bytes).unwrap() {
        let msg = msg.unwrap();
        assert_eq!(msg.channel.message_encoding, "json");
        let value: Value = serde_json::from_slice(&msg.data).unwrap();
        topics
            .entry(msg.channel.topic.clone())
            .or_default()
            .push((msg.log_time, value));
    }
    topics
}

fn temp_path(dir: &tempfile::TempDir, name: &str) -> PathBuf {
    dir.path().join(name)
}

fn xyz(v: &Value) -> [f64; 3] {
    [
        v["x"].as_f64().unwrap(),
        v["y"].as_f64().unwrap(),
        v["z"].as_f64().unwrap(),
    ]
}

/// Rotates `v` by the quaternion `{x, y, z, w}` in `q`.
fn rotate(q: &Value, v: [f64; 3]) -> [f64; 3] {
    let [x, y, z] = xyz(q);
    let w = q["w"].as_f64().unwrap();
    // v' = v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    let u = [x, y, z];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let t = cross(u, v);
    let tt = cross(u, t);
    [0, 1, 2].map(|i| v[i] + 2.0 * w * t[i] + 2.0 * tt[i])
}

fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    // x y z w order
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

#[test]
fn log_reads_back_as_foxglove_channels() {
    let dir = tempfile::tempdir().unwrap();
    let path = temp_path(&dir, "run.mcap");
    let cycles = 300;
    let (xpos, xquat, last) = write_run(&path, cycles);
    let bytes = std::fs::read(&path).unwrap();
    let model = model();
    let names = body_names(&model);

    // Schema names (the only thing Foxglove identifies its types by), one per topic.
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("file has a summary");
    let schema_of: BTreeMap<String, (String, String)> = summary
        .channels
        .values()
        .map(|c| {
            let s = c.schema.as_ref().unwrap();
            (c.topic.clone(), (s.name.clone(), s.encoding.clone()))
        })
        .collect();
    let expected = [
        ("/robot_description", "std_msgs/msg/String"),
        ("/terrain", "foxglove.SceneUpdate"),
        ("/robot_geometry", "foxglove.SceneUpdate"),
        ("/tf", "foxglove.FrameTransforms"),
        ("/markers", "foxglove.SceneUpdate"),
        ("/state", "sim.State"),
        ("/events", "foxglove.Log"),
    ];
    assert_eq!(schema_of.len(), expected.len());
    for (topic, schema) in expected {
        assert_eq!(
            schema_of[topic],
            (schema.to_owned(), "jsonschema".to_owned()),
            "{topic}"
        );
    }

    // One message per cycle on each per-cycle topic, at nondecreasing log times equal to the
    // simulation time; the statistics agree.
    let topics = messages_by_topic(&bytes);
    let dt_ns = (STEPS_PER_CYCLE as f64 * model.timestep() * 1e9).round() as u64;
    for topic in ["/tf", "/markers", "/state"] {
        let msgs = &topics[topic];
        assert_eq!(msgs.len(), cycles, "{topic}");
        for (k, (time, _)) in msgs.iter().enumerate() {
            let expected = (k as u64 + 1) * dt_ns;
            assert!(
                time.abs_diff(expected) <= 1,
                "{topic} cycle {k}: {time} vs {expected}"
            );
        }
        assert!(
            msgs.windows(2).all(|w| w[0].0 < w[1].0),
            "{topic} times increase"
        );
    }
    for topic in ["/robot_description", "/terrain", "/robot_geometry"] {
        assert_eq!(topics[topic].len(), 1, "{topic}");
        assert_eq!(topics[topic][0].0, 0, "{topic} at time 0");
    }
    assert_eq!(topics["/events"].len(), cycles / 40);
    let stats = summary.stats.unwrap();
    assert_eq!(
        stats.message_count,
        3 * cycles as u64 + 3 + (cycles / 40) as u64
    );
    assert_eq!(stats.message_start_time, 0);
    assert_eq!(stats.message_end_time, (last.t * 1e9).round() as u64);

    // The frame tree: exactly one transform per non-world body, children named as the bodies,
    // every frame connected to `world`; composing the last cycle's transforms up the tree gives
    // back MuJoCo's world positions of the bodies.
    let (_, tf) = topics["/tf"].last().unwrap();
    let transforms = tf["transforms"].as_array().unwrap();
    let mut parent_of: BTreeMap<String, &Value> = BTreeMap::new();
    for t in transforms {
        let child = t["child_frame_id"].as_str().unwrap().to_owned();
        assert!(
            parent_of.insert(child, t).is_none(),
            "duplicate child frame"
        );
    }
    let children: BTreeSet<&str> = parent_of.keys().map(String::as_str).collect();
    let bodies: BTreeSet<&str> = names[1..].iter().map(String::as_str).collect();
    assert_eq!(children, bodies);
    assert_eq!(parent_of["WAIST"]["parent_frame_id"], "world");
    for (i, name) in names.iter().enumerate().skip(1) {
        // World pose of `name` by walking up to the root.
        let (mut pos, mut quat) = ([0.0; 3], [0.0, 0.0, 0.0, 1.0]);
        let mut frame = name.as_str();
        let mut hops = 0;
        while frame != "world" {
            // Child pose in the parent frame: p' = R p + t, q' = r q.
            let t = parent_of[frame];
            let tr = xyz(&t["translation"]);
            let r = &t["rotation"];
            let rp = rotate(r, pos);
            pos = [0, 1, 2].map(|k| rp[k] + tr[k]);
            let rq = [&r["x"], &r["y"], &r["z"], &r["w"]].map(|v| v.as_f64().unwrap());
            quat = quat_mul(rq, quat);
            frame = t["parent_frame_id"].as_str().unwrap();
            hops += 1;
            assert!(hops <= names.len(), "cycle in the frame tree at {name}");
        }
        for k in 0..3 {
            assert!(
                (pos[k] - xpos[i][k]).abs() < 1e-9,
                "{name}: {pos:?} vs {:?}",
                xpos[i]
            );
        }
        // Same rotation as MuJoCo's (w x y z) quaternion, up to the sign of q.
        let [w, x, y, z] = xquat[i];
        let dot = quat[0] * x + quat[1] * y + quat[2] * z + quat[3] * w;
        assert!(
            (dot.abs() - 1.0).abs() < 1e-9,
            "{name}: {quat:?} vs {:?}",
            xquat[i]
        );
    }
    assert_eq!(transforms[0]["timestamp"]["sec"], (last.t as u64));

    // The URDF parses and names exactly the bodies as links, with a floating root.
    let urdf_text = topics["/robot_description"][0].1["data"].as_str().unwrap();
    let robot = urdf_rs::read_from_string(urdf_text).expect("URDF parses");
    let links: Vec<&str> = robot.links.iter().map(|l| l.name.as_str()).collect();
    assert_eq!(links, names.iter().map(String::as_str).collect::<Vec<_>>());
    assert_eq!(robot.joints.len(), names.len() - 1);
    let floating: Vec<_> = robot
        .joints
        .iter()
        .filter(|j| j.joint_type == urdf_rs::JointType::Floating)
        .collect();
    assert_eq!(floating.len(), 1);
    assert_eq!(
        (
            floating[0].parent.link.as_str(),
            floating[0].child.link.as_str()
        ),
        ("world", "WAIST")
    );
    let knee = robot
        .joints
        .iter()
        .find(|j| j.name == "RLEG_JOINT3")
        .unwrap();
    assert_eq!(knee.joint_type, urdf_rs::JointType::Revolute);
    assert_eq!(knee.axis.xyz.0, [0.0, 1.0, 0.0]);
    assert_eq!((knee.limit.lower, knee.limit.upper), (-0.0349, 2.618));
    let visuals: usize = robot.links.iter().map(|l| l.visual.len()).sum();
    assert!(
        visuals >= names.len() - 1,
        "every robot link has some geometry"
    );

    // Robot geometry: entities locked to body frames, kept forever.
    let geometry = &topics["/robot_geometry"][0].1["entities"];
    for e in geometry.as_array().unwrap() {
        assert!(bodies.contains(e["frame_id"].as_str().unwrap()));
        assert_eq!(e["frame_locked"], true);
        assert_eq!(e["lifetime"], serde_json::json!({ "sec": 0, "nsec": 0 }));
    }

    // The last /state message holds the last record's numbers under their names.
    let (_, state) = topics["/state"].last().unwrap();
    assert_eq!(state["com_x"].as_f64().unwrap(), last.com[0]);
    assert_eq!(state["zmp_exp_y"].as_f64().unwrap(), last.zmp_expected[1]);
    let t_control = last.t_control.unwrap();
    assert_eq!(state["t_control"].as_f64().unwrap(), t_control);
    assert_eq!(state["tau_minus_t"].as_f64().unwrap(), last.tau - t_control);
    // While settling: the measured values only, no pattern and no footstep targets.
    let (_, settling) = &topics["/state"][0];
    assert!(settling["com_x"].is_f64() && settling["fz_left"].is_f64());
    for absent in [
        "tau",
        "tau_minus_t",
        "t_control",
        "zmp_ref_x",
        "foothold_left_x",
    ] {
        assert!(settling.get(absent).is_none(), "{absent} while settling");
    }
    let ids = |m: &Value| -> Vec<String> {
        m["entities"]
            .as_array()
            .unwrap()
            .iter()
            .map(|e| e["id"].as_str().unwrap().to_owned())
            .collect()
    };
    assert_eq!(
        ids(&topics["/markers"][0].1),
        ["com", "zmp", "support_polygon"]
    );
    assert_eq!(
        ids(&topics["/markers"][SETTLE_CYCLES].1),
        ["com", "zmp", "support_polygon", "footholds"]
    );
    assert_eq!(state["fz_left"].as_f64().unwrap(), last.foot_fz.left);
    assert_eq!(state["phase"].as_f64().unwrap(), f64::from(last.phase));

    // Markers: the support polygon is a closed line with its 4 vertices on the ground.
    let (_, markers) = topics["/markers"].last().unwrap();
    let polygon = markers["entities"]
        .as_array()
        .unwrap()
        .iter()
        .find(|e| e["id"] == "support_polygon")
        .unwrap();
    let line = &polygon["lines"][0];
    assert_eq!(line["type"], 1, "LINE_LOOP");
    assert_eq!(line["points"].as_array().unwrap().len(), 4);
    assert!(line["points"][0]["z"].as_f64().unwrap().abs() < 0.01);

    // Events are Log messages with a level and text.
    let (_, first_event) = &topics["/events"][0];
    assert_eq!(first_event["level"], 2, "INFO");
    assert!(first_event["message"]
        .as_str()
        .unwrap()
        .contains("phase 0 -> 1"));
    assert_eq!(topics["/events"][1].1["level"], 3, "WARNING");
}

#[test]
fn dropped_logger_leaves_a_complete_file() {
    let dir = tempfile::tempdir().unwrap();
    let path = temp_path(&dir, "dropped.mcap");
    let model = model();
    {
        let mut logger =
            RunLogger::create(LogOutputs::mcap(&path), &model, &Terrain::flat()).unwrap();
        run(&mut logger, &model, 50);
        // dropped here without finish()
    }
    let bytes = std::fs::read(&path).unwrap();
    assert_eq!(
        &bytes[bytes.len() - 8..],
        b"\x89MCAP0\r\n",
        "ends with the magic"
    );
    mcap::read::footer(&bytes).expect("has a footer");
    let summary = mcap::Summary::read(&bytes).unwrap().expect("has a summary");
    assert_eq!(summary.stats.unwrap().message_count, 3 * 50 + 3 + 1);
    assert_eq!(messages_by_topic(&bytes)["/tf"].len(), 50);
}

#[test]
fn identical_runs_give_identical_files() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (temp_path(&dir, "a.mcap"), temp_path(&dir, "b.mcap"));
    write_run(&a, 120);
    // A pause, so that any wall-clock time written would differ.
    std::thread::sleep(std::time::Duration::from_millis(1100));
    write_run(&b, 120);
    let (a, b) = (std::fs::read(a).unwrap(), std::fs::read(b).unwrap());
    assert!(a == b, "files differ ({} and {} bytes)", a.len(), b.len());
}

#[test]
fn random_terrain_plates_are_drawn_at_their_heights() {
    let dir = tempfile::tempdir().unwrap();
    let path = temp_path(&dir, "terrain.mcap");
    let model = model();
    let terrain = Terrain::random(5, 0.02, 0.3, 6).unwrap();
    RunLogger::create(LogOutputs::mcap(&path), &model, &terrain)
        .unwrap()
        .finish()
        .unwrap();
    let topics = messages_by_topic(&std::fs::read(&path).unwrap());
    let cubes = topics["/terrain"][0].1["entities"][0]["cubes"]
        .as_array()
        .unwrap()
        .clone();
    // Run-out, six plates, run-out; each box's top is the plate's surface.
    assert_eq!(cubes.len(), terrain.plates.len() + 2);
    for (cube, plate) in cubes[1..].iter().zip(&terrain.plates) {
        let z = cube["pose"]["position"]["z"].as_f64().unwrap();
        let h = cube["size"]["z"].as_f64().unwrap();
        assert!((z + h / 2.0 - plate.height).abs() < 1e-12);
        let x = cube["pose"]["position"]["x"].as_f64().unwrap();
        assert!((x - 0.5 * (plate.x_min + plate.x_max)).abs() < 1e-12);
    }
}

#[test]
fn unwritable_path_fails_at_create() {
    let model = model();
    let err = RunLogger::create(
        LogOutputs::mcap(Path::new("/nonexistent/dir/x.mcap")),
        &model,
        &Terrain::flat(),
    )
    .err()
    .expect("cannot create");
    assert!(matches!(err, LogError::Io { .. }), "{err}");
}

#[test]
fn non_finite_state_is_an_error_and_the_file_stays_valid() {
    let dir = tempfile::tempdir().unwrap();
    let path = temp_path(&dir, "nan.mcap");
    let model = model();
    let mut data = Data::new(&model);
    data.forward();
    let mut logger = RunLogger::create(LogOutputs::mcap(&path), &model, &Terrain::flat()).unwrap();
    let good = record(SETTLE_CYCLES, 0.005, &data);
    logger.log_cycle(&data, &good).unwrap();
    let bad = StateRecord {
        zmp: [f64::NAN, 0.0],
        ..good.clone()
    };
    assert!(matches!(
        logger.log_cycle(&data, &bad),
        Err(LogError::Record(_))
    ));
    let negative_time = StateRecord { t: -1.0, ..good };
    assert!(logger.log_cycle(&data, &negative_time).is_err());
    logger.finish().unwrap();
    let topics = messages_by_topic(&std::fs::read(&path).unwrap());
    assert_eq!(topics["/state"].len(), 1);
}

/// 2000 cycles (10 s at 200 cycles/s) must stay under the 20 MB budget; prints the size.
#[test]
fn ten_second_run_fits_the_size_budget() {
    let dir = tempfile::tempdir().unwrap();
    let path = temp_path(&dir, "ten_seconds.mcap");
    write_run(&path, 2000);
    let size = std::fs::metadata(&path).unwrap().len();
    println!("run log of 2000 cycles: {size} bytes");
    assert!(size < 20_000_000, "{size} bytes");
}

#[test]
fn interrupt_flag_is_set_by_sigint() {
    let signals = sim::cmd::signals::install();
    assert!(std::ptr::eq(signals, sim::cmd::signals::install()));
    let flag = signals.stop_flag();
    assert!(!flag.load(std::sync::atomic::Ordering::SeqCst));
    let status = std::process::Command::new("kill")
        .args(["-INT", &std::process::id().to_string()])
        .status()
        .unwrap();
    assert!(status.success());
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(5);
    while !flag.load(std::sync::atomic::Ordering::SeqCst) {
        assert!(
            std::time::Instant::now() < deadline,
            "flag not set after SIGINT"
        );
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    assert_eq!(signals.exit_status(), Some(130));
}

/// The directory of the vendored official Foxglove schemas.
fn published_schemas() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../foxglove/schemas")
}

/// Checks `value` against the JSON schema `schema`, for the keywords the schemas of the log use
/// (`type`, `properties`, `required`, `items`, `oneOf`, `const`, `minimum`, `maximum`,
/// `contentEncoding`; `title`, `description` and `$comment` are annotations). Any other keyword
/// is an error, so nothing is skipped unchecked, and so is a property the schema does not name.
/// Returns the path and cause of the first mismatch.
fn validate(schema: &Value, value: &Value, path: &str) -> Result<(), String> {
    let fail = |why: String| Err(format!("{path}: {why}"));
    let Some(schema) = schema.as_object() else {
        return fail(format!("schema is not an object: {schema}"));
    };
    for (keyword, arg) in schema {
        match keyword.as_str() {
            "title" | "description" | "$comment" => {}
            "type" => {
                let ok = match arg.as_str() {
                    Some("object") => value.is_object(),
                    Some("array") => value.is_array(),
                    Some("string") => value.is_string(),
                    Some("number") => value.is_number(),
                    Some("integer") => value.is_i64() || value.is_u64(),
                    Some("boolean") => value.is_boolean(),
                    _ => return fail(format!("unknown type {arg}")),
                };
                if !ok {
                    return fail(format!("{value} is not of type {arg}"));
                }
            }
            "properties" => {
                let (Some(props), Some(obj)) = (arg.as_object(), value.as_object()) else {
                    continue; // "type" reports a non-object
                };
                for (key, v) in obj {
                    match props.get(key) {
                        Some(sub) => validate(sub, v, &format!("{path}.{key}"))?,
                        None => return fail(format!("property {key} is not in the schema")),
                    }
                }
            }
            "required" => {
                for key in arg.as_array().unwrap() {
                    if value.get(key.as_str().unwrap()).is_none() {
                        return fail(format!("required property {key} is missing"));
                    }
                }
            }
            "items" => {
                for (i, v) in value.as_array().into_iter().flatten().enumerate() {
                    validate(arg, v, &format!("{path}[{i}]"))?;
                }
            }
            "oneOf" => {
                let matching = arg
                    .as_array()
                    .unwrap()
                    .iter()
                    .filter(|sub| validate(sub, value, path).is_ok())
                    .count();
                if matching != 1 {
                    return fail(format!("{value} matches {matching} of oneOf"));
                }
            }
            "const" => {
                if value != arg {
                    return fail(format!("{value} is not {arg}"));
                }
            }
            "minimum" | "maximum" => {
                let (Some(v), Some(bound)) = (value.as_f64(), arg.as_f64()) else {
                    continue;
                };
                if (keyword == "minimum" && v < bound) || (keyword == "maximum" && v > bound) {
                    return fail(format!("{v} is beyond the {keyword} {bound}"));
                }
            }
            "contentEncoding" => {
                let base64 = |c: char| c.is_ascii_alphanumeric() || "+/=".contains(c);
                if arg != "base64" || !value.as_str().is_some_and(|s| s.chars().all(base64)) {
                    return fail(format!("{value} is not {arg}"));
                }
            }
            other => return fail(format!("unchecked schema keyword {other}")),
        }
    }
    Ok(())
}

/// Checks a whole log: every Foxglove channel carries the published schema (equal as parsed
/// JSON) and every message validates against its channel's schema. Returns the messages by
/// topic.
fn check_schemas_and_messages(bytes: &[u8]) -> BTreeMap<String, Vec<(u64, Value)>> {
    let summary = mcap::Summary::read(bytes)
        .unwrap()
        .expect("file has a summary");
    let mut schemas: BTreeMap<u16, Value> = BTreeMap::new();
    for channel in summary.channels.values() {
        let schema = channel.schema.as_ref().unwrap();
        assert_eq!(schema.encoding, "jsonschema");
        let parsed: Value = serde_json::from_slice(&schema.data).unwrap();
        if let Some(name) = schema.name.strip_prefix("foxglove.") {
            let file = published_schemas().join(format!("{name}.json"));
            let published: Value =
                serde_json::from_str(&std::fs::read_to_string(&file).unwrap()).unwrap();
            assert_eq!(
                parsed,
                published,
                "{} differs from {}",
                schema.name,
                file.display()
            );
            assert_eq!(parsed["title"], schema.name.as_str());
        }
        schemas.insert(channel.id, parsed);
    }
    let mut checked = 0;
    for msg in mcap::MessageStream::new(bytes).unwrap() {
        let msg = msg.unwrap();
        let value: Value = serde_json::from_slice(&msg.data).unwrap();
        let topic = &msg.channel.topic;
        if let Err(e) = validate(&schemas[&msg.channel.id], &value, topic) {
            panic!("message at {} ns: {e}", msg.log_time);
        }
        checked += 1;
    }
    assert!(checked > 0);
    messages_by_topic(bytes)
}

/// The metadata records of a log by name.
fn metadata(bytes: &[u8]) -> BTreeMap<String, BTreeMap<String, String>> {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    summary
        .metadata_indexes
        .iter()
        .map(|index| {
            let m = mcap::read::metadata(bytes, index).unwrap();
            (m.name, m.metadata)
        })
        .collect()
}

#[test]
fn foxglove_channels_carry_the_published_schemas_and_every_message_validates() {
    // The validator itself rejects what Foxglove would not read.
    let log_schema: Value = serde_json::from_str(
        &std::fs::read_to_string(published_schemas().join("Log.json")).unwrap(),
    )
    .unwrap();
    let good = serde_json::json!({
        "timestamp": { "sec": 1, "nsec": 5 }, "level": 2, "message": "m", "name": "sim",
        "file": "", "line": 0
    });
    assert!(validate(&log_schema, &good, "log").is_ok());
    for (key, bad) in [
        ("level", serde_json::json!(9)),
        ("line", serde_json::json!(-1)),
        ("message", serde_json::json!(3)),
        ("extra", serde_json::json!(0)),
    ] {
        let mut v = good.clone();
        v[key] = bad;
        assert!(validate(&log_schema, &v, "log").is_err(), "{key}");
    }
    let mut missing = good.clone();
    missing.as_object_mut().unwrap().remove("name");
    assert!(validate(&log_schema, &missing, "log").is_err());

    // A made-up run with every kind of message, on random plates.
    let dir = tempfile::tempdir().unwrap();
    let path = temp_path(&dir, "schemas.mcap");
    let model = model();
    let terrain = Terrain::random(2, 0.03, 0.3, 6).unwrap();
    let mut logger = RunLogger::create(LogOutputs::mcap(&path), &model, &terrain).unwrap();
    logger
        .event(
            0.0,
            &LogEvent::Start {
                settings: "s".into(),
            },
        )
        .unwrap();
    run(&mut logger, &model, 100);
    logger
        .event(0.5, &LogEvent::Fall { reason: "r".into() })
        .unwrap();
    logger
        .event(
            0.5,
            &LogEvent::End {
                outcome: "fell",
                summary: "x".into(),
            },
        )
        .unwrap();
    logger.finish().unwrap();
    let topics = check_schemas_and_messages(&std::fs::read(&path).unwrap());
    let levels: Vec<u64> = topics["/events"]
        .iter()
        .map(|(_, e)| e["level"].as_u64().unwrap())
        .collect();
    // Start INFO, phase INFO, reset WARNING, fall and end ERROR.
    assert_eq!(levels, [2, 2, 3, 4, 4]);
}

/// Runs the `sim` binary in `dir` with `args`; returns the exit code.
fn sim(dir: &Path, args: &[&str]) -> Option<i32> {
    let out = common::sim(&[])
        .args(args)
        .current_dir(dir)
        .output()
        .unwrap();
    assert!(
        out.stderr.is_empty(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.status.code()
}

fn last_event(topics: &BTreeMap<String, Vec<(u64, Value)>>) -> (u64, String, u64) {
    let (time, e) = topics["/events"].last().unwrap();
    (
        *time,
        e["message"].as_str().unwrap().to_owned(),
        e["level"].as_u64().unwrap(),
    )
}

#[test]
fn walk_log_covers_the_run_from_t0_with_its_settings_and_outcome() {
    let dir = tempfile::tempdir().unwrap();
    // A walk with resets that shift virtual time back: seed 5 in the configuration this test
    // was written for, the stabilised loop with the load transfer off and the touchdown handling
    // and the swing profile of that time (in the stabilised loop of today these three steps
    // have no reset, and with the default swing their resets shift it by only -0.002 s; in the
    // default loop, which resets every 0.2 s, virtual time ends ahead).
    let mut args = common::IN_THE_STABILISED_LOOP.to_vec();
    args.extend(common::BEFORE_TOUCHDOWN_DEFAULTS);
    args.extend(common::BEFORE_SWING_DEFAULTS);
    args.extend([
        "--terrain",
        "random",
        "--seed",
        "5",
        "--steps",
        "3",
        "--mcap",
        "walk.mcap",
        "--summary",
        "summary.json",
    ]);
    let code = sim(dir.path(), &args);
    let bytes = std::fs::read(dir.path().join("walk.mcap")).unwrap();
    let summary: Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("summary.json")).unwrap()).unwrap();
    assert_eq!(code, Some(0), "{summary}");
    let topics = check_schemas_and_messages(&bytes);
    let dt = 0.005;
    let settle = 0.3;

    // /tf, /markers and /state from t = 0, one control period apart, through the settling
    // into the control cycles.
    for topic in ["/tf", "/markers", "/state"] {
        let times: Vec<u64> = topics[topic].iter().map(|(t, _)| *t).collect();
        assert_eq!(times[0], 0, "{topic} starts at t = 0");
        for pair in times.windows(2) {
            assert!(
                pair[1].abs_diff(pair[0] + 5_000_000) <= 1,
                "{topic}: {pair:?}"
            );
        }
    }
    let state = &topics["/state"];
    let control: Vec<&Value> = state
        .iter()
        .map(|(_, v)| v)
        .filter(|v| v.get("tau").is_some())
        .collect();
    let settling = state.len() - control.len();
    assert_eq!(settling, (settle / dt) as usize, "settling cycles");
    let first = control[0];
    assert!((first["t"].as_f64().unwrap() - settle).abs() < 1e-9);
    assert_eq!(first["t_control"], 0.0);
    assert_eq!(
        first["tau_minus_t"], 0.0,
        "tau - t counts from the start of control"
    );
    // The plot of tau - t ends where the summary's time shift is (within one cycle).
    let last = control.last().unwrap();
    let shift = summary["time_shift"].as_f64().unwrap();
    assert!(
        (last["tau_minus_t"].as_f64().unwrap() - shift).abs() <= dt,
        "{} vs {shift}",
        last["tau_minus_t"]
    );
    assert!(
        summary["resets"].as_u64().unwrap() > 0,
        "the walk has resets"
    );
    assert!(shift < -0.01, "the resets shifted virtual time: {shift}");

    // The run metadata: the settings and the configuration, as the summary reports them.
    let meta = metadata(&bytes);
    let run = &meta["run"];
    assert_eq!(run["terrain"], "random");
    assert_eq!(run["seed"], "5");
    assert_eq!(run["amplitude_m"], summary["amplitude"].to_string());
    assert_eq!(run["variant"], "tau");
    assert_eq!(run["steps"], "3");
    assert_eq!(run["model"], "built-in");
    assert_eq!(run["sim_version"], env!("CARGO_PKG_VERSION"));
    assert_eq!(run["control_start_s"], "0.3");
    assert_eq!(run["config_hash"], summary["config_hash"].as_str().unwrap());
    let digest = Sha256::digest(run["config"].as_bytes());
    let hash: String = digest[..6].iter().map(|b| format!("{b:02x}")).collect();
    assert_eq!(hash, run["config_hash"], "config is the hashed TOML");
    let config: toml::Table = run["config"].parse().unwrap();
    assert_eq!(config["plan"]["steps"].as_integer(), Some(3));
    // ... and the outcome.
    let outcome = &meta["outcome"];
    assert_eq!(outcome["outcome"], "walked");
    assert_eq!(
        outcome["steps_completed"],
        summary["steps_completed"].to_string()
    );
    assert_eq!(outcome["sim_time_s"], summary["sim_time"].to_string());
    assert_eq!(outcome["resets"], summary["resets"].to_string());

    // /events: the settings first, the outcome last.
    let (t0, e0) = &topics["/events"][0];
    assert_eq!(*t0, 0);
    assert!(
        e0["message"]
            .as_str()
            .unwrap()
            .starts_with("run: random terrain, seed 5, amplitude 0.03 m, tau variant, 3 steps"),
        "{e0}"
    );
    let (time, message, level) = last_event(&topics);
    assert!(
        message.starts_with("end: walked: 3 of 3 steps"),
        "{message}"
    );
    assert_eq!(level, 2);
    assert_eq!(time, state.last().unwrap().0);
}

#[test]
fn a_fall_ends_the_log_with_the_fall_and_the_outcome() {
    let dir = tempfile::tempdir().unwrap();
    // A waist drop of 0.1 mm counts as a fall at once.
    let args = [
        "--steps",
        "2",
        "--set",
        "fall.waist_drop=0.0001",
        "--mcap",
        "fall.mcap",
    ];
    assert_eq!(sim(dir.path(), &args), Some(1));
    let bytes = std::fs::read(dir.path().join("fall.mcap")).unwrap();
    let topics = check_schemas_and_messages(&bytes);
    let events = &topics["/events"];
    let fall = &events[events.len() - 2].1;
    assert!(
        fall["message"].as_str().unwrap().starts_with("fall: "),
        "{fall}"
    );
    let (_, message, level) = last_event(&topics);
    assert!(message.starts_with("end: fell: at t = "), "{message}");
    assert_eq!(level, 4, "ERROR");
    let outcome = &metadata(&bytes)["outcome"];
    assert_eq!(outcome["outcome"], "fell");
    assert_eq!(outcome["fall_reason"], "waist-dropped");
    assert!(outcome["fall_time_s"].parse::<f64>().unwrap() >= 0.3);
}

/// Forwards to a [`WalkLog`] and fails at control cycle `fail_at`.
struct FailingObserver {
    log: WalkLog,
    cycles: usize,
    fail_at: usize,
}

impl WalkObserver for FailingObserver {
    fn settle(&mut self, data: &Data, t: f64) -> Result<(), ObserverError> {
        self.log.settle(data, t)
    }
    fn cycle(&mut self, data: &Data, record: &CycleRecord) -> Result<(), ObserverError> {
        if self.cycles == self.fail_at {
            return Err(SimError::Diverged { time: record.t }.into());
        }
        self.cycles += 1;
        self.log.cycle(data, record)
    }
    fn event(&mut self, t: f64, event: &WalkEvent) -> Result<(), ObserverError> {
        self.log.event(t, event)
    }
}

#[test]
fn an_interrupted_or_failed_run_ends_the_log_with_its_outcome() {
    let dir = tempfile::tempdir().unwrap();
    let cli = <Cli as clap::Parser>::try_parse_from(["sim", "--steps", "2"]).unwrap();
    let walk = prepare(&sim::cmd::walk::spec(&cli.walk).unwrap()).unwrap();

    // Stopped before the settling: nothing ran, the log holds the outcome.
    let path = temp_path(&dir, "interrupted.mcap");
    let mut log = WalkLog::create(LogOutputs::mcap(&path), &walk).unwrap();
    let result = walk.run(&mut log, &AtomicBool::new(true));
    log.finish(result.as_ref()).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let topics = check_schemas_and_messages(&bytes);
    assert_eq!(topics.get("/state").map_or(0, Vec::len), 0, "no cycle ran");
    let (_, message, level) = last_event(&topics);
    assert!(
        message.starts_with("end: interrupted: at t = 0.000 s, 0 of 2 steps"),
        "{message}"
    );
    assert_eq!(level, 3, "WARNING");
    assert_eq!(metadata(&bytes)["outcome"]["outcome"], "interrupted");

    // An error mid-run: the log ends with it.
    let path = temp_path(&dir, "failed.mcap");
    let mut observer = FailingObserver {
        log: WalkLog::create(LogOutputs::mcap(&path), &walk).unwrap(),
        cycles: 0,
        fail_at: 50,
    };
    let result = walk.run(&mut observer, &AtomicBool::new(false));
    let err = result.as_ref().unwrap_err();
    assert!(matches!(err, SimError::Diverged { .. }), "{err}");
    observer.log.finish(result.as_ref()).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let topics = check_schemas_and_messages(&bytes);
    assert_eq!(topics["/state"].len(), 60 + 50);
    let (time, message, level) = last_event(&topics);
    assert_eq!(message, format!("end: error: {err}"));
    assert_eq!(level, 4, "ERROR");
    assert_eq!(time, topics["/state"].last().unwrap().0);
    let outcome = &metadata(&bytes)["outcome"];
    assert_eq!(outcome["outcome"], "error");
    assert_eq!(outcome["error"], err.to_string());
}
