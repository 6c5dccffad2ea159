//! Stepping checked against independent computations: free fall, a servoed pendulum,
//! a box resting on a plane, centre-of-mass kinematics and divergence detection.

use mujoco::{Data, GeomType, MjError, Model, ObjType, Warning};

const G: f64 = 9.81;

const FALLING_BOX: &str = r#"
<mujoco>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="box" pos="0 0 1">
      <freejoint/>
      <geom type="box" size="0.1 0.1 0.1" mass="2"/>
    </body>
  </worldbody>
</mujoco>
"#;

const BOX_ON_PLANE: &str = r#"
<mujoco>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <body name="box" pos="0 0 0.1">
      <freejoint/>
      <geom name="box" type="box" size="0.1 0.1 0.1" mass="2" rgba="0.8 0.2 0.2 1"/>
    </body>
  </worldbody>
</mujoco>
"#;

const SERVO_PENDULUM: &str = r#"
<mujoco>
  <compiler angle="radian"/>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="arm" pos="0 0 1">
      <joint name="hinge" type="hinge" axis="0 1 0" damping="0.5"/>
      <geom type="capsule" fromto="0 0 0 0 0 -0.5" size="0.02" mass="1"/>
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
</mujoco>
"#;

fn assert_close(a: f64, b: f64, tol: f64, what: &str) {
    assert!((a - b).abs() <= tol, "{what}: {a} vs {b} (tol {tol})");
}

#[test]
fn free_fall_matches_semi_implicit_euler_and_g_t2_over_2() {
    let m = Model::from_xml_str(FALLING_BOX).unwrap();
    assert_eq!((m.nq(), m.nv()), (7, 6));
    let mut d = Data::new(&m);
    let h = m.timestep();
    let n = 250; // 0.5 s
    for _ in 0..n {
        d.step();
    }
    let t = d.time();
    assert_close(t, n as f64 * h, 1e-12, "time");
    let z = d.qpos()[2];
    // MuJoCo's default integrator is semi-implicit Euler: v += g h, then z += v h.
    let nf = n as f64;
    let z_discrete = 1.0 - G * h * h * nf * (nf + 1.0) / 2.0;
    assert_close(z, z_discrete, 1e-9, "z (discrete)");
    // ... which is g t^2 / 2 up to g h t / 2.
    assert_close(
        z,
        1.0 - G * t * t / 2.0,
        G * h * t / 2.0 + 1e-9,
        "z (continuous)",
    );
    assert_close(d.qvel()[2], -G * t, 1e-9, "vz");
    // After mj_step, positions derived by kinematics (xpos, ...) belong to the state at the
    // start of that step; the integration moved qpos by one more step.
    let z_prev = 1.0 - G * h * h * (nf - 1.0) * nf / 2.0;
    assert_close(d.xpos()[1][2], z_prev, 1e-9, "body xpos z lags one step");
    d.kinematics();
    assert_close(d.xpos()[1][2], z, 1e-12, "body xpos z after kinematics");
    assert_eq!(d.ncon(), 0);
    assert!(!d.diverged());
}

/// Steady state of `kp (target - q) = m g l sin q` by Newton's method.
fn servo_equilibrium(kp: f64, target: f64, mgl: f64) -> f64 {
    let mut q = target;
    for _ in 0..50 {
        let f = kp * (target - q) - mgl * q.sin();
        let df = -kp - mgl * q.cos();
        q -= f / df;
    }
    q
}

#[test]
fn position_servo_settles_where_spring_balances_gravity() {
    let m = Model::from_xml_str(SERVO_PENDULUM).unwrap();
    let mut d = Data::new(&m);
    let servo = m.name2id(ObjType::Actuator, "servo").unwrap();
    let target = 0.5;
    d.ctrl_mut()[servo] = target;
    for _ in 0..5000 {
        d.step();
    }
    // Rod of 1 kg with its centre of mass 0.25 m below the hinge.
    let q_eq = servo_equilibrium(50.0, target, 1.0 * G * 0.25);
    let q = d.qpos()[0];
    assert_close(q, q_eq, 1e-6, "settled angle");
    assert!(d.qvel()[0].abs() < 1e-6);
    // Actuator force = kp (ctrl - q).
    assert_close(
        d.actuator_force()[0],
        50.0 * (target - q),
        1e-6,
        "servo force",
    );

    // Sensors after the last step, recomputed for the current state.
    d.forward();
    let angle = m.name2id(ObjType::Sensor, "angle").unwrap();
    let tip = m.name2id(ObjType::Sensor, "tip_pos").unwrap();
    assert_eq!(d.sensor(angle).unwrap(), &[q]);
    let expected_tip = [-0.5 * q.sin(), 0.0, 1.0 - 0.5 * q.cos()];
    let tip_pos = d.sensor(tip).unwrap();
    for k in 0..3 {
        assert_close(tip_pos[k], expected_tip[k], 1e-12, "tip sensor");
        assert_close(d.site_xpos()[0][k], expected_tip[k], 1e-12, "site_xpos");
    }
    assert_eq!(d.sensordata().len(), 4);
    assert!(matches!(d.sensor(2), Err(MjError::IndexOutOfRange { .. })));
}

#[test]
fn resting_box_is_carried_by_contact_forces_summing_to_m_g() {
    let m = Model::from_xml_str(BOX_ON_PLANE).unwrap();
    let floor = m.name2id(ObjType::Geom, "floor").unwrap();
    let boxg = m.name2id(ObjType::Geom, "box").unwrap();
    assert_eq!(m.geom_type_of(floor), Some(GeomType::Plane));
    assert_eq!(m.geom_type_of(boxg), Some(GeomType::Box));
    assert_eq!(m.geom_size()[boxg], [0.1, 0.1, 0.1]);
    assert_eq!(m.geom_rgba()[boxg], [0.8, 0.2, 0.2, 1.0]);
    assert_eq!(m.geom_bodyid(), &[0, 1]);
    let mass = m.body_mass()[1];
    assert_close(mass, 2.0, 1e-12, "box mass");

    let mut d = Data::new(&m);
    for _ in 0..1000 {
        d.step();
    }
    assert!(d.ncon() >= 3, "box rests on several corners: {}", d.ncon());
    let mut normal_sum = 0.0;
    let mut on_box = [0.0; 3];
    for c in d.contacts() {
        assert!(
            (c.geom1, c.geom2) == (floor, boxg) || (c.geom1, c.geom2) == (boxg, floor),
            "unexpected pair {c:?}"
        );
        assert!(c.force[0] > 0.0, "normal force pushes apart: {c:?}");
        assert_close(c.pos[2], 0.0, 2e-3, "contact on the floor");
        normal_sum += c.force[0];
        // world_force is what geom1 exerts on geom2.
        let sign = if c.geom2 == boxg { 1.0 } else { -1.0 };
        let f = c.world_force();
        for k in 0..3 {
            on_box[k] += sign * f[k];
        }
    }
    let weight = mass * G;
    assert_close(normal_sum, weight, 1e-3 * weight, "sum of normal forces");
    assert_close(
        on_box[2],
        weight,
        1e-3 * weight,
        "vertical force on the box",
    );
    assert!(on_box[0].abs() < 1e-6 && on_box[1].abs() < 1e-6);
    // The box sinks only by the contact softness (millimetres).
    assert_close(d.qpos()[2], 0.1, 2e-3, "box height");
    assert_eq!(d.contacts().count(), d.ncon());
    assert!(d.contact(d.ncon()).is_none());
}

#[test]
fn kinematics_and_com_follow_a_set_posture() {
    let m = Model::from_xml_str(SERVO_PENDULUM).unwrap();
    let mut d = Data::new(&m);
    let q = 0.7;
    d.qpos_mut()[0] = q;
    d.kinematics_and_com();
    let com = [-0.25 * q.sin(), 0.0, 1.0 - 0.25 * q.cos()];
    for (k, &c) in com.iter().enumerate() {
        assert_close(d.xipos()[1][k], c, 1e-12, "xipos");
        assert_close(d.subtree_com()[1][k], c, 1e-12, "subtree_com");
        // The world body's subtree is the whole model; here just the rod.
        assert_close(d.subtree_com()[0][k], c, 1e-12, "whole-model com");
    }
    // xmat of the arm is a rotation by q about y.
    let r = d.xmat()[1];
    assert_close(r[0], q.cos(), 1e-12, "xmat[0]");
    assert_close(r[2], q.sin(), 1e-12, "xmat[2]");
    assert_close(d.xquat()[1][0], (q / 2.0).cos(), 1e-12, "xquat w");
    assert_close(d.xquat()[1][2], (q / 2.0).sin(), 1e-12, "xquat y");
    // Kinematics does not advance time.
    assert_eq!(d.time(), 0.0);
}

#[test]
fn applied_forces_act_and_persist() {
    let m = Model::from_xml_str(FALLING_BOX).unwrap();
    let mut d = Data::new(&m);
    // Cancel gravity with an applied upward force at the CoM: the box hovers.
    d.xfrc_applied_mut()[1] = [0.0, 0.0, 2.0 * G, 0.0, 0.0, 0.0];
    for _ in 0..100 {
        d.step();
    }
    assert_close(d.qpos()[2], 1.0, 1e-9, "hovering box");
    d.xfrc_applied_mut()[1] = [0.0; 6];
    // A generalised force along x on the free joint: a = F / m.
    d.qfrc_applied_mut()[0] = 4.0;
    d.step();
    assert_close(d.qacc()[0], 2.0, 1e-9, "qacc from qfrc_applied");
}

#[test]
fn bad_numbers_are_detected_after_mujoco_resets() {
    let m = Model::from_xml_str(FALLING_BOX).unwrap();
    let mut d = Data::new(&m);
    assert!(!d.diverged());
    d.qvel_mut()[2] = f64::NAN;
    assert!(!d.is_finite());
    d.step();
    println!("after NaN: qvel {:?}, time {}", d.qvel(), d.time());
    assert!(d.warning_count(Warning::BadQvel) >= 1);
    assert!(d.diverged());
    d.reset();
    assert!(!d.diverged());
}

#[test]
fn data_moves_to_another_thread() {
    fn assert_send<T: Send>() {}
    fn assert_send_sync<T: Send + Sync>() {}
    assert_send::<Data>();
    assert_send_sync::<Model>();
    let m = Model::from_xml_str(FALLING_BOX).unwrap();
    let mut d = Data::new(&m);
    let z = std::thread::spawn(move || {
        d.step();
        d.qpos()[2]
    })
    .join()
    .unwrap();
    assert!(z < 1.0);
}
