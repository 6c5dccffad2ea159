//! Loading, name lookup and error paths.

use mujoco::{Data, JointType, MjError, Model, ObjType};

const PENDULUM: &str = r#"
<mujoco model="pendulum">
  <compiler angle="radian"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="arm" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0" range="-2 2" limited="true" damping="0.5"/>
      <geom name="rod" type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02" mass="1"/>
      <site name="tip" pos="0 0 -0.5"/>
    </body>
  </worldbody>
  <actuator>
    <position name="servo" joint="hinge" kp="50"/>
  </actuator>
  <sensor>
    <jointpos name="angle" joint="hinge"/>
    <framepos name="tip_pos" objtype="site" objname="tip"/>
  </sensor>
  <keyframe>
    <key name="tilted" qpos="0.3"/>
  </keyframe>
</mujoco>
"#;

#[test]
fn loads_pendulum_with_expected_sizes() {
    let m = Model::from_xml_str(PENDULUM).expect("pendulum loads");
    assert_eq!((m.nq(), m.nv(), m.nu(), m.na()), (1, 1, 1, 0));
    assert_eq!((m.nbody(), m.njnt(), m.ngeom(), m.nsite()), (2, 1, 1, 1));
    assert_eq!((m.nsensor(), m.nsensordata(), m.nkey()), (2, 4, 1));
    assert_eq!(m.timestep(), 0.002);
    assert_eq!(m.gravity(), [0.0, 0.0, -9.81]);
    assert_eq!(m.joint_type(0), Some(JointType::Hinge));
    assert_eq!(m.jnt_range(), &[[-2.0, 2.0]]);
    assert_eq!(m.jnt_bodyid(), &[1]);
    assert_eq!(m.body_parentid(), &[0, 0]);
    assert!((m.body_mass()[1] - 1.0).abs() < 1e-12);
    assert_eq!(m.actuator_trnid(), &[[0, -1]]);
    assert_eq!(m.sensor_dim(), &[1, 3]);
    assert_eq!(m.sensor_adr(), &[0, 1]);
    assert_eq!(m.key_qpos(0).unwrap(), &[0.3]);
    assert!(matches!(
        m.key_qpos(1),
        Err(MjError::IndexOutOfRange {
            index: 1,
            count: 1,
            ..
        })
    ));
}

#[test]
fn name_lookups_round_trip_and_unknown_names_are_errors() {
    let m = Model::from_xml_str(PENDULUM).unwrap();
    for (kind, name, id) in [
        (ObjType::Body, "arm", 1),
        (ObjType::Joint, "hinge", 0),
        (ObjType::Geom, "rod", 0),
        (ObjType::Site, "tip", 0),
        (ObjType::Actuator, "servo", 0),
        (ObjType::Sensor, "tip_pos", 1),
        (ObjType::Key, "tilted", 0),
    ] {
        assert_eq!(m.name2id(kind, name).unwrap(), id, "{name}");
        assert_eq!(m.id2name(kind, id), Some(name));
    }
    assert_eq!(m.id2name(ObjType::Body, 0), Some("world"));
    assert_eq!(m.id2name(ObjType::Body, 2), None);
    match m.name2id(ObjType::Joint, "elbow") {
        Err(MjError::UnknownName { kind, name }) => {
            assert_eq!((kind, name.as_str()), ("joint", "elbow"));
        }
        other => panic!("expected UnknownName, got {other:?}"),
    }
    // A body name is not a joint name.
    assert!(m.name2id(ObjType::Joint, "arm").is_err());
    assert!(m.name2id(ObjType::Body, "a\0rm").is_err());
}

#[test]
fn malformed_xml_gives_mujocos_message() {
    let err = Model::from_xml_str("<mujoco><worldbody><body></worldbody></mujoco>").unwrap_err();
    match &err {
        MjError::Load {
            path_or_name,
            message,
        } => {
            assert_eq!(path_or_name, "<xml string>");
            assert!(!message.is_empty());
            // MuJoCo's text has several lines (the error, the element and its line); one here.
            assert_eq!(message.lines().count(), 1, "{message:?}");
            assert!(message.to_lowercase().contains("line"), "{message}");
            println!("parse error: {message}");
        }
        other => panic!("expected Load, got {other:?}"),
    }
    // A compile-time (not parse-time) error: an actuator on a joint that does not exist.
    let bad_ref = r#"<mujoco><worldbody><body><joint name="j"/><geom size="0.1"/></body>
        </worldbody><actuator><motor joint="nope"/></actuator></mujoco>"#;
    match Model::from_xml_str(bad_ref).unwrap_err() {
        MjError::Load { message, .. } => {
            println!("compile error: {message}");
            assert!(message.contains("nope"), "{message}");
        }
        other => panic!("expected Load, got {other:?}"),
    }
    assert!(matches!(Model::from_xml_str(""), Err(MjError::Load { .. })));
}

#[test]
fn missing_file_is_an_io_error_and_bad_file_a_load_error() {
    let missing = std::env::temp_dir().join("mujoco-wrapper-test-does-not-exist.xml");
    assert!(matches!(
        Model::from_xml_file(&missing),
        Err(MjError::Io { .. })
    ));
    let dir = std::env::temp_dir().join(format!("mujoco-wrapper-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.xml");
    std::fs::write(&bad, "<mujoco><worldbody><geom type=\"box\"/>").unwrap();
    let err = Model::from_xml_file(&bad).unwrap_err();
    assert!(
        matches!(&err, MjError::Load { path_or_name, .. } if path_or_name.ends_with("bad.xml"))
    );
    let good = dir.join("good.xml");
    std::fs::write(&good, PENDULUM).unwrap();
    assert_eq!(Model::from_xml_file(&good).unwrap().nq(), 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn included_files_come_from_the_virtual_file_system() {
    let main = r#"<mujoco><include file="robot.xml"/></mujoco>"#;
    let robot = br#"<mujoco><worldbody><body name="b"><freejoint/><geom size="0.1"/></body>
        </worldbody></mujoco>"#;
    let m = Model::from_xml_str_with_files(main, &[("robot.xml", robot)]).unwrap();
    assert_eq!((m.nq(), m.nv()), (7, 6));
    assert_eq!(m.name2id(ObjType::Body, "b").unwrap(), 1);
    match Model::from_xml_str_with_files(main, &[]) {
        Err(MjError::Load { message, .. }) => {
            assert_eq!(message.lines().count(), 1, "{message:?}");
            assert!(message.contains("robot.xml"), "{message}");
        }
        other => panic!("expected Load, got {other:?}"),
    }
}

#[test]
fn settings_change_only_on_a_unique_handle() {
    let mut m = Model::from_xml_str(PENDULUM).unwrap();
    m.set_timestep(0.001).unwrap();
    assert_eq!(m.timestep(), 0.001);
    assert!(matches!(
        m.set_timestep(f64::NAN),
        Err(MjError::InvalidValue { .. })
    ));
    assert!(m.set_timestep(0.0).is_err());
    m.set_gravity([0.0, 0.0, -1.0]).unwrap();
    let d = Data::new(&m);
    assert!(matches!(m.set_timestep(0.002), Err(MjError::ModelShared)));
    drop(d);
    m.set_timestep(0.002).unwrap();
}

#[test]
fn step_moves_time_and_ctrl_is_writable() {
    let m = Model::from_xml_str(PENDULUM).unwrap();
    let mut d = Data::new(&m);
    assert_eq!(d.qpos(), &[0.0]);
    d.ctrl_mut()[0] = 0.5;
    for _ in 0..10 {
        d.step();
    }
    assert!((d.time() - 0.02).abs() < 1e-12);
    assert!(
        d.qpos()[0] > 0.0,
        "servo pulls towards +0.5: {:?}",
        d.qpos()
    );
    d.reset_keyframe(0).unwrap();
    assert_eq!(d.qpos(), &[0.3]);
    assert!(d.reset_keyframe(1).is_err());
    d.reset();
    assert_eq!((d.qpos()[0], d.time()), (0.0, 0.0));
}

#[test]
fn concurrent_loads_keep_their_own_results() {
    let bad_ref = r#"<mujoco><worldbody><body><joint name="j"/><geom size="0.1"/></body>
        </worldbody><actuator><motor joint="nope"/></actuator></mujoco>"#;
    let threads: Vec<_> = (0..4)
        .map(|_| {
            std::thread::spawn(move || {
                for _ in 0..20 {
                    assert_eq!(Model::from_xml_str(PENDULUM).unwrap().nq(), 1);
                    assert!(matches!(
                        Model::from_xml_str(bad_ref),
                        Err(MjError::Load { .. })
                    ));
                }
            })
        })
        .collect();
    for t in threads {
        t.join().unwrap();
    }
}
