//! The hrp2c robot model (models/hrp2c/hrp2c.xml) checked against the robot contract (models/hrp2c/ROBOT.md)
//! and the HRP-2 figures of docs/method.md#closed-loop: mass, height, joints, actuators, sensors, leg
//! geometry, standing on flat ground and on random plates, and clear errors for bad models.
#![forbid(unsafe_code)]

use mujoco::{Data, GeomType, MjError, Model, ObjType};
use sim::world::error::WorldError;
use sim::world::scene::{load_scene, RobotModel, SOLE_GEOMS};
use sim::world::terrain::Terrain;
use sim::SimError;

const G: f64 = 9.81;

/// The 30 actuated joints in the contract's order (= qpos[7..37] = actuator order).
use sim::world::robot::JOINT_NAMES as JOINTS;

/// Half-sitting leg angles of the contract: hip pitch, knee, ankle pitch (rad).
const HALF_SITTING: [f64; 3] = [-0.454, 0.873, -0.419];

fn flat_model() -> Model {
    load_scene(&RobotModel::Embedded, &Terrain::flat()).expect("the robot model loads")
}

/// A state in the keyframe `half_sitting` with the servo targets at its joint angles and the
/// kinematics (and CoM) computed.
fn half_sitting(model: &Model) -> Data {
    let key = model.name2id(ObjType::Key, "half_sitting").unwrap();
    let mut data = Data::new(model);
    data.reset_keyframe(key).unwrap();
    let target = model.key_ctrl(key).unwrap().to_vec();
    data.ctrl_mut().copy_from_slice(&target);
    data.forward();
    data
}

fn id(model: &Model, kind: ObjType, name: &str) -> usize {
    model.name2id(kind, name).unwrap()
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn assert_close(actual: [f64; 3], expected: [f64; 3], tol: f64, what: &str) {
    for k in 0..3 {
        assert!(
            (actual[k] - expected[k]).abs() <= tol,
            "{what}: {actual:?} vs {expected:?}"
        );
    }
}

/// Highest point of a box or cylinder geom in the current state.
fn geom_top(model: &Model, data: &Data, g: usize) -> f64 {
    let r = data.geom_xmat()[g];
    let s = model.geom_size()[g];
    let z = data.geom_xpos()[g][2];
    match model.geom_type_of(g) {
        Some(GeomType::Box) => z + r[6].abs() * s[0] + r[7].abs() * s[1] + r[8].abs() * s[2],
        Some(GeomType::Cylinder) => z + s[0] * r[6].hypot(r[7]) + s[1] * r[8].abs(),
        other => panic!("head geom {g} of unexpected type {other:?}"),
    }
}

#[test]
fn total_mass_is_58_kg() {
    let model = flat_model();
    let mass: f64 = model.body_mass().iter().sum();
    assert!((mass - 58.0).abs() <= 0.58, "mass {mass} kg");
}

#[test]
fn half_sitting_is_1_54_m_tall_with_the_soles_on_the_ground() {
    let model = flat_model();
    let data = half_sitting(&model);
    let heads = [
        id(&model, ObjType::Body, "HEAD_LINK0"),
        id(&model, ObjType::Body, "HEAD_LINK1"),
    ];
    let top = (0..model.ngeom())
        .filter(|&g| heads.contains(&(model.geom_bodyid()[g] as usize)))
        .map(|g| geom_top(&model, &data, g))
        .fold(f64::NEG_INFINITY, f64::max);
    assert!((top - 1.54).abs() <= 0.02, "height {top} m");

    // Soles flat on z = 0 under the ankles, ankle centres at x = 0, feet at y = -+0.06.
    for (site, y) in [("RLEG_SOLE", -0.06), ("LLEG_SOLE", 0.06)] {
        let s = id(&model, ObjType::Site, site);
        assert_close(data.site_xpos()[s], [0.0, y, 0.0], 1e-6, site);
        let r = data.site_xmat()[s];
        assert!((r[8] - 1.0).abs() < 1e-9, "{site} not flat: {r:?}");
    }
    // The waist 0.3 cos .454 + 0.3 cos .419 + 0.105 above the soles.
    let waist = data.xpos()[id(&model, ObjType::Body, "WAIST")];
    let expected = 0.3 * 0.454f64.cos() + 0.3 * 0.419f64.cos() + 0.105;
    assert!((waist[2] - expected).abs() < 1e-6, "waist z {}", waist[2]);
}

#[test]
fn centre_of_mass_in_half_sitting_is_near_the_walking_height_over_the_ankles() {
    let model = flat_model();
    let data = half_sitting(&model);
    let com = data.subtree_com()[0];
    // HRP-2: walking CoM height about 0.8 m.
    assert!((com[2] - 0.8).abs() <= 0.03, "CoM height {} m", com[2]);
    assert!(com[0].abs() <= 0.02 && com[1].abs() <= 1e-9, "CoM {com:?}");
}

#[test]
fn thirty_hinges_after_one_free_joint_in_contract_order() {
    let model = flat_model();
    assert_eq!(model.njnt(), 31);
    assert_eq!(model.nq(), 37);
    assert_eq!(model.nv(), 36);
    assert_eq!(model.joint_type(0), Some(mujoco::JointType::Free));
    assert_eq!(model.id2name(ObjType::Joint, 0), Some("root"));
    assert_eq!(
        model.jnt_bodyid()[0] as usize,
        id(&model, ObjType::Body, "WAIST")
    );
    for (i, name) in JOINTS.iter().enumerate() {
        let j = i + 1;
        assert_eq!(model.id2name(ObjType::Joint, j), Some(*name));
        assert_eq!(
            model.joint_type(j),
            Some(mujoco::JointType::Hinge),
            "{name}"
        );
        assert_eq!(model.jnt_qposadr()[j] as usize, 7 + i, "{name}");
        assert_eq!(model.jnt_limited()[j], 1, "{name} has no range");
    }
}

#[test]
fn thirty_servos_named_as_their_joints_with_range_and_torque_limits() {
    let model = flat_model();
    assert_eq!(model.nu(), 30);
    for (i, name) in JOINTS.iter().enumerate() {
        assert_eq!(model.id2name(ObjType::Actuator, i), Some(*name));
        assert_eq!(
            model.actuator_trnid()[i][0] as usize,
            i + 1,
            "{name} drives another joint"
        );
        assert_eq!(
            model.actuator_ctrlrange()[i],
            model.jnt_range()[i + 1],
            "{name}"
        );
        let [lo, hi] = model.actuator_forcerange()[i];
        assert!(
            lo < 0.0 && hi > 0.0 && hi <= 300.0,
            "{name} torque limits {lo} {hi}"
        );
    }
}

#[test]
fn sensors_present_with_their_dimensions() {
    let model = flat_model();
    let expected = [
        ("rfoot_force", 3, Some("RLEG_SOLE")),
        ("rfoot_torque", 3, Some("RLEG_SOLE")),
        ("lfoot_force", 3, Some("LLEG_SOLE")),
        ("lfoot_torque", 3, Some("LLEG_SOLE")),
        ("waist_gyro", 3, Some("imu")),
        ("waist_quat", 4, None),
        ("waist_acc", 3, Some("imu")),
    ];
    for (name, dim, site) in expected {
        let s = id(&model, ObjType::Sensor, name);
        assert_eq!(model.sensor_dim()[s], dim, "{name}");
        if let Some(site) = site {
            assert_eq!(
                model.sensor_objid()[s] as usize,
                id(&model, ObjType::Site, site),
                "{name}"
            );
        }
    }
    let imu = id(&model, ObjType::Site, "imu");
    assert_eq!(
        model.site_bodyid()[imu] as usize,
        id(&model, ObjType::Body, "WAIST")
    );
    for (site, body) in [("RLEG_SOLE", "RLEG_LINK5"), ("LLEG_SOLE", "LLEG_LINK5")] {
        let s = id(&model, ObjType::Site, site);
        assert_eq!(
            model.site_bodyid()[s] as usize,
            id(&model, ObjType::Body, body)
        );
    }
}

/// The leg geometry the closed-form IK assumes, measured on the compiled model at qpos0 and in
/// a bent pose: hip axes through the hip centre, thigh and shank 0.30 m, sole 0.105 m below the
/// ankle, sole 0.24 x 0.14 m centred under the ankle.
#[test]
fn leg_geometry_follows_the_contract() {
    let model = flat_model();
    let mut data = Data::new(&model);
    data.qpos_mut()[7..37].fill(0.0);
    for (side, y, q0) in [("RLEG", -0.06, 7), ("LLEG", 0.06, 13)] {
        // A bent pose with every joint moved checks that the axes pass through the centres.
        let bent = [
            0.2,
            -0.1,
            HALF_SITTING[0],
            HALF_SITTING[1],
            HALF_SITTING[2],
            0.15,
        ];
        data.qpos_mut()[q0..q0 + 6].copy_from_slice(&bent);
        data.kinematics();
        let waist = data.xpos()[id(&model, ObjType::Body, "WAIST")];
        let p = |link: usize| data.xpos()[id(&model, ObjType::Body, &format!("{side}_LINK{link}"))];
        let hip = sub(p(0), waist);
        assert_close(hip, [0.0, y, 0.0], 1e-12, "hip centre");
        for link in 1..=2 {
            assert_close(p(link), p(0), 1e-12, "hip axes meet");
        }
        let dist = |a: [f64; 3], b: [f64; 3]| {
            let d = sub(a, b);
            (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt()
        };
        assert!((dist(p(3), p(2)) - 0.30).abs() < 1e-12, "thigh");
        assert!((dist(p(4), p(3)) - 0.30).abs() < 1e-12, "shank");
        assert_close(p(5), p(4), 1e-12, "ankle axes meet");
        let sole = data.site_xpos()[id(&model, ObjType::Site, &format!("{side}_SOLE"))];
        assert!((dist(sole, p(5)) - 0.105).abs() < 1e-12, "ankle to sole");
        let g = id(&model, ObjType::Geom, &format!("{side}_SOLE_BOX"));
        let [hx, hy, hz] = model.geom_size()[g];
        assert_eq!([hx, hy], [0.12, 0.07], "sole size");
        // The box bottom is the sole plane, centred under the ankle.
        let foot_pos = model.geom_pos()[g];
        assert_close(
            [foot_pos[0], foot_pos[1], foot_pos[2] - hz],
            [0.0, 0.0, -0.105],
            1e-12,
            "sole",
        );
    }
    // Joint axes of one leg: yaw z, roll x, pitch y, y, y, roll x.
    for (k, axis) in [
        [0., 0., 1.],
        [1., 0., 0.],
        [0., 1., 0.],
        [0., 1., 0.],
        [0., 1., 0.],
        [1., 0., 0.],
    ]
    .into_iter()
    .enumerate()
    {
        for j in [1 + k, 7 + k] {
            assert_eq!(
                model.jnt_axis()[j],
                axis,
                "{:?}",
                model.id2name(ObjType::Joint, j)
            );
            assert_eq!(
                model.jnt_pos()[j],
                [0.0; 3],
                "joint anchors at the body origins"
            );
        }
    }
}

/// Steps `seconds` with the servos holding half-sitting. Returns the largest WAIST displacement
/// from its start and fails if any contact with the ground (world geoms) is not a sole's.
fn stand(model: &Model, seconds: f64) -> (Data, f64) {
    let mut data = half_sitting(model);
    let soles = [SOLE_GEOMS.right, SOLE_GEOMS.left].map(|n| id(model, ObjType::Geom, n));
    let start = [data.qpos()[0], data.qpos()[1], data.qpos()[2]];
    let is_ground = |g: usize| model.geom_bodyid()[g] == 0;
    let mut drift: f64 = 0.0;
    let steps = (seconds / model.timestep()).round() as usize;
    for step in 0..steps {
        data.step();
        for c in data.contacts() {
            let other = if is_ground(c.geom1) {
                c.geom2
            } else if is_ground(c.geom2) {
                c.geom1
            } else {
                continue;
            };
            assert!(
                soles.contains(&other),
                "t = {:.3} s: {:?} touches the ground",
                step as f64 * model.timestep(),
                model.id2name(ObjType::Geom, other)
            );
        }
        let q = data.qpos();
        let d = sub([q[0], q[1], q[2]], start);
        drift = drift.max((d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt());
    }
    assert!(!data.diverged());
    (data, drift)
}

#[test]
fn stands_5_s_in_half_sitting_on_flat_ground() {
    let model = flat_model();
    let (data, drift) = stand(&model, 5.0);
    assert!(drift < 0.01, "WAIST drifted {drift} m");
    // The leg servos are stiff: the joints hold their targets to within 0.01 rad under load.
    for (j, name) in JOINTS.iter().enumerate().take(12) {
        let error = data.qpos()[7 + j] - data.ctrl()[j];
        assert!(error.abs() < 0.01, "{name} off by {error} rad");
    }
    // Both soles carry the robot.
    let feet = [SOLE_GEOMS.right, SOLE_GEOMS.left].map(|n| id(&model, ObjType::Geom, n));
    let load = |g: usize| -> f64 {
        data.contacts()
            .filter(|c| c.geom1 == g || c.geom2 == g)
            .map(|c| c.world_force()[2].abs())
            .sum()
    };
    let mass: f64 = model.body_mass().iter().sum();
    for g in feet {
        let l = load(g);
        assert!(
            (l - 0.5 * mass * G).abs() < 0.05 * mass * G,
            "sole {g} carries {l} N"
        );
    }
}

#[test]
fn stands_5_s_on_random_plates_seed_0() {
    let terrain = Terrain::random(0, 0.03, 0.30, 10).unwrap();
    let model = load_scene(&RobotModel::Embedded, &terrain).unwrap();
    let z0 = half_sitting(&model).qpos()[2];
    let (data, drift) = stand(&model, 5.0);
    assert!(
        (data.qpos()[2] - z0).abs() < 0.02,
        "waist height {} m",
        data.qpos()[2]
    );
    assert!(drift < 0.01, "WAIST drifted {drift} m");
}

/// The sole force/torque sensors give the wrench the ankle exerts on the foot in the sole
/// frame: after settling, the centre of pressure `(-tau_y / f_z, tau_x / f_z)` from the sensor
/// matches the one computed from the contact forces, and the sensed loads plus the feet's weight
/// carry the whole robot.
#[test]
fn sole_sensors_measure_the_centre_of_pressure() {
    let model = flat_model();
    let (data, _) = stand(&model, 1.0);
    let mut data = data;
    data.forward();
    let mass: f64 = model.body_mass().iter().sum();
    let mut sensed = 0.0;
    for (side, prefix) in [("RLEG", "r"), ("LLEG", "l")] {
        let f = data
            .sensor(id(&model, ObjType::Sensor, &format!("{prefix}foot_force")))
            .unwrap()
            .to_vec();
        let t = data
            .sensor(id(&model, ObjType::Sensor, &format!("{prefix}foot_torque")))
            .unwrap()
            .to_vec();
        let foot_mass = model.body_mass()[id(&model, ObjType::Body, &format!("{side}_LINK5"))];
        sensed += -f[2] + foot_mass * G;
        // CoP from the contacts, in the sole frame (the sole is flat: only a translation).
        let sole = id(&model, ObjType::Geom, &format!("{side}_SOLE_BOX"));
        let site = data.site_xpos()[id(&model, ObjType::Site, &format!("{side}_SOLE"))];
        let (mut fz, mut mx, mut my) = (0.0, 0.0, 0.0);
        for c in data
            .contacts()
            .filter(|c| c.geom1 == sole || c.geom2 == sole)
        {
            let n = c.world_force()[2].abs();
            fz += n;
            mx += n * (c.pos[0] - site[0]);
            my += n * (c.pos[1] - site[1]);
        }
        let cop_contacts = [mx / fz, my / fz];
        let cop_sensor = [-t[1] / f[2], t[0] / f[2]];
        for k in 0..2 {
            assert!(
                (cop_sensor[k] - cop_contacts[k]).abs() < 1e-3,
                "{side}: {cop_sensor:?} vs {cop_contacts:?}"
            );
        }
    }
    assert!(
        (sensed - mass * G).abs() < 0.01 * mass * G,
        "sensed {sensed} N"
    );
}

#[test]
fn a_missing_model_file_is_an_io_error() {
    let err = SimError::from(
        load_scene(
            &RobotModel::File("/nonexistent/hrp2c.xml".into()),
            &Terrain::flat(),
        )
        .unwrap_err(),
    );
    assert!(matches!(err, SimError::Io { .. }), "{err}");
    assert!(err.to_string().contains("/nonexistent/hrp2c.xml"));
}

#[test]
fn a_malformed_model_file_is_a_model_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("broken.xml");
    std::fs::write(
        &path,
        "<mujoco><worldbody><!-- TERRAIN --><body><geom type=\"box\"",
    )
    .unwrap();
    let err =
        SimError::from(load_scene(&RobotModel::File(path.clone()), &Terrain::flat()).unwrap_err());
    assert!(
        matches!(err, SimError::Model(MjError::Load { .. })),
        "{err}"
    );

    // Well-formed MJCF without the terrain marker is rejected before MuJoCo sees it.
    std::fs::write(&path, "<mujoco><worldbody/></mujoco>").unwrap();
    let err =
        SimError::from(load_scene(&RobotModel::File(path.clone()), &Terrain::flat()).unwrap_err());
    assert!(
        matches!(err, SimError::World(WorldError::TerrainMarker { .. })),
        "{err}"
    );
    assert!(err.to_string().contains("TERRAIN"));
}

#[test]
fn an_unknown_joint_name_is_an_error() {
    let model = flat_model();
    let err = model.name2id(ObjType::Joint, "RLEG_JOINT6").unwrap_err();
    assert!(matches!(err, MjError::UnknownName { .. }));
    let err = SimError::from(err);
    assert!(err.to_string().contains("RLEG_JOINT6"), "{err}");
}
