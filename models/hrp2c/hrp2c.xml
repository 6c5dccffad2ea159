<!--
  hrp2c: a 30-DOF HRP-2-class humanoid for MuJoCo 2.2.2 (see README.md in this directory).

  Geometry contract: ROBOT.md beside this file (hip centres at WAIST (0, -+0.06, 0), thigh 0.30 m,
  shank 0.30 m, ankle-to-sole 0.105 m, sole 0.24 x 0.14 m centred under the ankle). Zero joint
  angles = upright, straight legs, feet flat, arms down; every axis positive by the right-hand rule.
  The joint order below is the qpos[7..37] order and the actuator order.

  Sources of the numbers:
   - Total mass 58 kg and height 1.54 m: HRP-2 (Kaneko et al., "Humanoid robot HRP-2", ICRA 2004).
   - Leg lengths, sole size and half-sitting angles: the HRP-2 figures of the project SPEC.
   - Joint ranges: after the HRP-2 ranges (Kaneko et al. 2004, joint specification table) as far as
     known; ranges marked "plausible" are estimates.
   - Link masses: HRP-2 does not publish a per-link table in that paper; the per-link masses here are
     an estimated budget (motors + harmonic drives on each joint, the heavy part - computers and
     batteries - in the chest and waist, as on HRP-2) that adds up to 58 kg. Inertias are computed by
     the compiler from the geom shapes (boxes, capsules, cylinders) carrying the stated masses.
   - Armature: reflected rotor inertia N^2 J_rotor of a harmonic-drive joint (N ~ 100-160,
     J_rotor ~ 1-3e-5 kg m^2), plausible.

  Contact: robot geoms have contype 1 / conaffinity 0, ground geoms contype 0 / conaffinity 1, so the
  robot never collides with itself but every robot geom (not only the soles) can touch the ground.
  The ground is NOT in this file: the scene builder (crates/sim/src/scene.rs) replaces the TERRAIN
  marker in <worldbody> by a plane or by terrain plates; scene_flat.xml includes this file and adds
  a plane.
-->
<mujoco model="hrp2c">
  <compiler angle="radian" inertiafromgeom="true" autolimits="false"/>

  <!-- 1 ms physics; Newton solver with an elliptic friction cone for stiff, non-sliding soles. -->
  <option timestep="0.001" integrator="Euler" solver="Newton" iterations="50" tolerance="1e-10"
          cone="elliptic" gravity="0 0 -9.81"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <default>
    <joint type="hinge" limited="true" damping="0.5"/>
    <geom contype="1" conaffinity="0" condim="3" friction="1 0.005 0.0001" rgba="0.75 0.75 0.8 1"/>
    <!-- Position servo with velocity damping (MuJoCo 2.2 <position> has no kv):
         force = kp ctrl - kp q - kv qdot, clamped to forcerange. -->
    <general ctrllimited="true" forcelimited="true" gaintype="fixed" biastype="affine"/>
    <default class="leg">
      <joint armature="0.5"/>
      <general gainprm="20000" biasprm="0 -20000 -300"/>
    </default>
    <default class="chest">
      <joint armature="0.5"/>
      <general gainprm="4000" biasprm="0 -4000 -100"/>
    </default>
    <default class="head">
      <joint armature="0.02"/>
      <general gainprm="200" biasprm="0 -200 -5"/>
    </default>
    <default class="arm">
      <joint armature="0.1"/>
      <general gainprm="800" biasprm="0 -800 -20"/>
    </default>
    <default class="gripper">
      <joint armature="0.01" damping="0.05"/>
      <general gainprm="50" biasprm="0 -50 -1"/>
    </default>
    <!-- Soles: stiff, well damped contact (time constant 5 ms, damping ratio 1). priority 1 makes
         the sole's contact parameters win over the ground's. -->
    <default class="sole">
      <geom type="box" size="0.12 0.07 0.01" pos="0 0 -0.095" condim="4" priority="1"
            friction="1 0.02 0.0001" solref="0.015 1" solimp="0.9 0.95 0.001"
            rgba="0.3 0.3 0.35 1"/>
    </default>
    <!-- Mass-carrying geoms that never touch anything (inside a foot, above a sole). -->
    <default class="nocontact">
      <geom contype="0" conaffinity="0"/>
    </default>
  </default>

  <worldbody>
    <!-- TERRAIN -->
    <light name="sun" pos="0 0 4" dir="0 0 -1" directional="true"/>

    <!-- WAIST: free-floating base. Its frame origin is the midpoint of the two hip centres.
         qpos0 stands with straight legs (soles at z = 0); the keyframe half_sitting is the
         walking start. Mass 10 kg: pelvis with the hip-yaw motors, and the lower trunk. -->
    <body name="WAIST" pos="0 0 0.705">
      <freejoint name="root"/>
      <site name="imu" pos="0 0 0" size="0.01"/>
      <geom name="WAIST_pelvis" type="box" size="0.09 0.12 0.06" pos="0 0 0.02" mass="6.5"/>
      <geom name="WAIST_trunk" type="box" size="0.075 0.10 0.11" pos="0 0 0.19" mass="3.5"/>

      <!-- ================= right leg (10.5 kg) ================= -->
      <body name="RLEG_LINK0" pos="0 -0.06 0">
        <!-- hip yaw: HRP-2 -45..+30 deg (outward yaw of the right leg is negative) -->
        <joint name="RLEG_JOINT0" class="leg" axis="0 0 1" range="-0.785 0.524"/>
        <geom type="cylinder" size="0.045 0.03" pos="0 0 0.05" mass="0.9"/>
        <body name="RLEG_LINK1">
          <!-- hip roll: HRP-2 -35..+20 deg for the right leg (outward is negative) -->
          <joint name="RLEG_JOINT1" class="leg" axis="1 0 0" range="-0.611 0.349"/>
          <geom type="box" size="0.05 0.04 0.04" mass="1.4"/>
          <body name="RLEG_LINK2">
            <!-- hip pitch: HRP-2 -125..+42 deg -->
            <joint name="RLEG_JOINT2" class="leg" axis="0 1 0" range="-2.182 0.733"/>
            <geom name="RLEG_thigh" type="capsule" fromto="0 0 -0.04 0 0 -0.26" size="0.06" mass="3.8"/>
            <body name="RLEG_LINK3" pos="0 0 -0.30">
              <!-- knee: HRP-2 -2..+150 deg -->
              <joint name="RLEG_JOINT3" class="leg" axis="0 1 0" range="-0.0349 2.618"/>
              <geom name="RLEG_shank" type="capsule" fromto="0 0 -0.04 0 0 -0.26" size="0.05" mass="2.3"/>
              <body name="RLEG_LINK4" pos="0 0 -0.30">
                <!-- ankle pitch: HRP-2 -75..+42 deg -->
                <joint name="RLEG_JOINT4" class="leg" axis="0 1 0" range="-1.309 0.733"/>
                <geom type="box" size="0.04 0.04 0.035" mass="1.2"/>
                <body name="RLEG_LINK5">
                  <!-- ankle roll: HRP-2 -20..+35 deg for the right leg (plausible sign split) -->
                  <joint name="RLEG_JOINT5" class="leg" axis="1 0 0" range="-0.349 0.611"/>
                  <geom class="nocontact" type="box" size="0.06 0.05 0.025" pos="0 0 -0.06" mass="0.35"/>
                  <geom name="RLEG_SOLE_BOX" class="sole" mass="0.55"/>
                  <site name="RLEG_SOLE" pos="0 0 -0.105" size="0.01"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- ================= left leg (mirror of the right) ================= -->
      <body name="LLEG_LINK0" pos="0 0.06 0">
        <joint name="LLEG_JOINT0" class="leg" axis="0 0 1" range="-0.524 0.785"/>
        <geom type="cylinder" size="0.045 0.03" pos="0 0 0.05" mass="0.9"/>
        <body name="LLEG_LINK1">
          <joint name="LLEG_JOINT1" class="leg" axis="1 0 0" range="-0.349 0.611"/>
          <geom type="box" size="0.05 0.04 0.04" mass="1.4"/>
          <body name="LLEG_LINK2">
            <joint name="LLEG_JOINT2" class="leg" axis="0 1 0" range="-2.182 0.733"/>
            <geom name="LLEG_thigh" type="capsule" fromto="0 0 -0.04 0 0 -0.26" size="0.06" mass="3.8"/>
            <body name="LLEG_LINK3" pos="0 0 -0.30">
              <joint name="LLEG_JOINT3" class="leg" axis="0 1 0" range="-0.0349 2.618"/>
              <geom name="LLEG_shank" type="capsule" fromto="0 0 -0.04 0 0 -0.26" size="0.05" mass="2.3"/>
              <body name="LLEG_LINK4" pos="0 0 -0.30">
                <joint name="LLEG_JOINT4" class="leg" axis="0 1 0" range="-1.309 0.733"/>
                <geom type="box" size="0.04 0.04 0.035" mass="1.2"/>
                <body name="LLEG_LINK5">
                  <joint name="LLEG_JOINT5" class="leg" axis="1 0 0" range="-0.611 0.349"/>
                  <geom class="nocontact" type="box" size="0.06 0.05 0.025" pos="0 0 -0.06" mass="0.35"/>
                  <geom name="LLEG_SOLE_BOX" class="sole" mass="0.55"/>
                  <site name="LLEG_SOLE" pos="0 0 -0.105" size="0.01"/>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>

      <!-- ================= chest (15.3 kg), head (2.3 kg), arms (4.7 kg each) ================= -->
      <body name="CHEST_LINK0" pos="0.032 0 0.35">
        <!-- chest yaw: HRP-2 -45..+45 deg -->
        <joint name="CHEST_JOINT0" class="chest" axis="0 0 1" range="-0.785 0.785"/>
        <geom type="cylinder" size="0.05 0.02" mass="0.5"/>
        <body name="CHEST_LINK1">
          <!-- chest pitch: HRP-2 -5..+60 deg (forward bend positive) -->
          <joint name="CHEST_JOINT1" class="chest" axis="0 1 0" range="-0.087 1.047"/>
          <!-- torso with the on-board computers (front) and the batteries (back), as on HRP-2 -->
          <geom name="CHEST_torso" type="box" size="0.12 0.17 0.15" pos="-0.02 0 0.16" mass="10.8"/>
          <geom name="CHEST_battery" type="box" size="0.05 0.13 0.10" pos="-0.17 0 0.15" mass="4.0"/>

          <body name="HEAD_LINK0" pos="0 0 0.30">
            <!-- neck yaw: HRP-2 -45..+45 deg -->
            <joint name="HEAD_JOINT0" class="head" axis="0 0 1" range="-0.785 0.785"/>
            <geom type="cylinder" size="0.03 0.03" pos="0 0 0.03" mass="0.3"/>
            <body name="HEAD_LINK1">
              <!-- neck pitch: HRP-2 -30..+45 deg -->
              <joint name="HEAD_JOINT1" class="head" axis="0 1 0" range="-0.524 0.785"/>
              <!-- top of this box = 1.540 m above the soles in half_sitting -->
              <geom name="HEAD_box" type="box" size="0.10 0.085 0.10" pos="0.02 0 0.14134" mass="2.0"/>
            </body>
          </body>

          <!-- ---------- right arm ---------- -->
          <body name="RARM_LINK0" pos="0.008 -0.25 0.181">
            <!-- shoulder pitch: HRP-2 -180..+60 deg -->
            <joint name="RARM_JOINT0" class="arm" axis="0 1 0" range="-3.142 1.047"/>
            <geom type="sphere" size="0.05" mass="0.6"/>
            <body name="RARM_LINK1">
              <!-- shoulder roll: HRP-2 -95..+10 deg for the right arm (outward is negative) -->
              <joint name="RARM_JOINT1" class="arm" axis="1 0 0" range="-1.658 0.175"/>
              <geom type="box" size="0.035 0.035 0.035" pos="0 0 -0.03" mass="0.8"/>
              <body name="RARM_LINK2">
                <!-- shoulder yaw: HRP-2 -90..+90 deg -->
                <joint name="RARM_JOINT2" class="arm" axis="0 0 1" range="-1.571 1.571"/>
                <geom type="capsule" fromto="0 0 -0.06 0 0 -0.21" size="0.045" mass="1.3"/>
                <body name="RARM_LINK3" pos="0 0 -0.25">
                  <!-- elbow: HRP-2 -135..0 deg (bending forward is negative) -->
                  <joint name="RARM_JOINT3" class="arm" axis="0 1 0" range="-2.356 0"/>
                  <geom type="capsule" fromto="0 0 -0.03 0 0 -0.20" size="0.04" mass="1.0"/>
                  <body name="RARM_LINK4" pos="0 0 -0.25">
                    <!-- wrist yaw: -90..+90 deg, plausible -->
                    <joint name="RARM_JOINT4" class="arm" axis="0 0 1" range="-1.571 1.571"/>
                    <geom type="cylinder" size="0.03 0.02" mass="0.35"/>
                    <body name="RARM_LINK5">
                      <!-- wrist pitch: -90..+90 deg, plausible -->
                      <joint name="RARM_JOINT5" class="arm" axis="0 1 0" range="-1.571 1.571"/>
                      <geom type="box" size="0.03 0.04 0.05" pos="0 0 -0.06" mass="0.5"/>
                      <body name="RARM_LINK6" pos="0 0.02 -0.06">
                        <!-- gripper (one moving finger): HRP-2 -16..+60 deg -->
                        <joint name="RARM_JOINT6" class="gripper" axis="1 0 0" range="-0.279 1.047"/>
                        <geom type="box" size="0.01 0.01 0.04" pos="0 0.01 -0.04" mass="0.15"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>

          <!-- ---------- left arm (mirror of the right) ---------- -->
          <body name="LARM_LINK0" pos="0.008 0.25 0.181">
            <joint name="LARM_JOINT0" class="arm" axis="0 1 0" range="-3.142 1.047"/>
            <geom type="sphere" size="0.05" mass="0.6"/>
            <body name="LARM_LINK1">
              <joint name="LARM_JOINT1" class="arm" axis="1 0 0" range="-0.175 1.658"/>
              <geom type="box" size="0.035 0.035 0.035" pos="0 0 -0.03" mass="0.8"/>
              <body name="LARM_LINK2">
                <joint name="LARM_JOINT2" class="arm" axis="0 0 1" range="-1.571 1.571"/>
                <geom type="capsule" fromto="0 0 -0.06 0 0 -0.21" size="0.045" mass="1.3"/>
                <body name="LARM_LINK3" pos="0 0 -0.25">
                  <joint name="LARM_JOINT3" class="arm" axis="0 1 0" range="-2.356 0"/>
                  <geom type="capsule" fromto="0 0 -0.03 0 0 -0.20" size="0.04" mass="1.0"/>
                  <body name="LARM_LINK4" pos="0 0 -0.25">
                    <joint name="LARM_JOINT4" class="arm" axis="0 0 1" range="-1.571 1.571"/>
                    <geom type="cylinder" size="0.03 0.02" mass="0.35"/>
                    <body name="LARM_LINK5">
                      <joint name="LARM_JOINT5" class="arm" axis="0 1 0" range="-1.571 1.571"/>
                      <geom type="box" size="0.03 0.04 0.05" pos="0 0 -0.06" mass="0.5"/>
                      <body name="LARM_LINK6" pos="0 -0.02 -0.06">
                        <joint name="LARM_JOINT6" class="gripper" axis="1 0 0" range="-1.047 0.279"/>
                        <geom type="box" size="0.01 0.01 0.04" pos="0 -0.01 -0.04" mass="0.15"/>
                      </body>
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <!-- Torque limits (forcerange, N m): HRP-2-class leg joints 150-300, arms less. ctrlrange = the
       joint range. Order = joint order. -->
  <actuator>
    <general name="RLEG_JOINT0" joint="RLEG_JOINT0" class="leg" ctrlrange="-0.785 0.524" forcerange="-150 150"/>
    <general name="RLEG_JOINT1" joint="RLEG_JOINT1" class="leg" ctrlrange="-0.611 0.349" forcerange="-250 250"/>
    <general name="RLEG_JOINT2" joint="RLEG_JOINT2" class="leg" ctrlrange="-2.182 0.733" forcerange="-250 250"/>
    <general name="RLEG_JOINT3" joint="RLEG_JOINT3" class="leg" ctrlrange="-0.0349 2.618" forcerange="-300 300"/>
    <general name="RLEG_JOINT4" joint="RLEG_JOINT4" class="leg" ctrlrange="-1.309 0.733" forcerange="-250 250"/>
    <general name="RLEG_JOINT5" joint="RLEG_JOINT5" class="leg" ctrlrange="-0.349 0.611" forcerange="-150 150"/>
    <general name="LLEG_JOINT0" joint="LLEG_JOINT0" class="leg" ctrlrange="-0.524 0.785" forcerange="-150 150"/>
    <general name="LLEG_JOINT1" joint="LLEG_JOINT1" class="leg" ctrlrange="-0.349 0.611" forcerange="-250 250"/>
    <general name="LLEG_JOINT2" joint="LLEG_JOINT2" class="leg" ctrlrange="-2.182 0.733" forcerange="-250 250"/>
    <general name="LLEG_JOINT3" joint="LLEG_JOINT3" class="leg" ctrlrange="-0.0349 2.618" forcerange="-300 300"/>
    <general name="LLEG_JOINT4" joint="LLEG_JOINT4" class="leg" ctrlrange="-1.309 0.733" forcerange="-250 250"/>
    <general name="LLEG_JOINT5" joint="LLEG_JOINT5" class="leg" ctrlrange="-0.611 0.349" forcerange="-150 150"/>
    <general name="CHEST_JOINT0" joint="CHEST_JOINT0" class="chest" ctrlrange="-0.785 0.785" forcerange="-150 150"/>
    <general name="CHEST_JOINT1" joint="CHEST_JOINT1" class="chest" ctrlrange="-0.087 1.047" forcerange="-200 200"/>
    <general name="HEAD_JOINT0" joint="HEAD_JOINT0" class="head" ctrlrange="-0.785 0.785" forcerange="-20 20"/>
    <general name="HEAD_JOINT1" joint="HEAD_JOINT1" class="head" ctrlrange="-0.524 0.785" forcerange="-20 20"/>
    <general name="RARM_JOINT0" joint="RARM_JOINT0" class="arm" ctrlrange="-3.142 1.047" forcerange="-80 80"/>
    <general name="RARM_JOINT1" joint="RARM_JOINT1" class="arm" ctrlrange="-1.658 0.175" forcerange="-80 80"/>
    <general name="RARM_JOINT2" joint="RARM_JOINT2" class="arm" ctrlrange="-1.571 1.571" forcerange="-40 40"/>
    <general name="RARM_JOINT3" joint="RARM_JOINT3" class="arm" ctrlrange="-2.356 0" forcerange="-60 60"/>
    <general name="RARM_JOINT4" joint="RARM_JOINT4" class="arm" ctrlrange="-1.571 1.571" forcerange="-20 20"/>
    <general name="RARM_JOINT5" joint="RARM_JOINT5" class="arm" ctrlrange="-1.571 1.571" forcerange="-20 20"/>
    <general name="RARM_JOINT6" joint="RARM_JOINT6" class="gripper" ctrlrange="-0.279 1.047" forcerange="-10 10"/>
    <general name="LARM_JOINT0" joint="LARM_JOINT0" class="arm" ctrlrange="-3.142 1.047" forcerange="-80 80"/>
    <general name="LARM_JOINT1" joint="LARM_JOINT1" class="arm" ctrlrange="-0.175 1.658" forcerange="-80 80"/>
    <general name="LARM_JOINT2" joint="LARM_JOINT2" class="arm" ctrlrange="-1.571 1.571" forcerange="-40 40"/>
    <general name="LARM_JOINT3" joint="LARM_JOINT3" class="arm" ctrlrange="-2.356 0" forcerange="-60 60"/>
    <general name="LARM_JOINT4" joint="LARM_JOINT4" class="arm" ctrlrange="-1.571 1.571" forcerange="-20 20"/>
    <general name="LARM_JOINT5" joint="LARM_JOINT5" class="arm" ctrlrange="-1.571 1.571" forcerange="-20 20"/>
    <general name="LARM_JOINT6" joint="LARM_JOINT6" class="gripper" ctrlrange="-1.047 0.279" forcerange="-10 10"/>
  </actuator>

  <sensor>
    <force name="rfoot_force" site="RLEG_SOLE"/>
    <torque name="rfoot_torque" site="RLEG_SOLE"/>
    <force name="lfoot_force" site="LLEG_SOLE"/>
    <torque name="lfoot_torque" site="LLEG_SOLE"/>
    <gyro name="waist_gyro" site="imu"/>
    <framequat name="waist_quat" objtype="site" objname="imu"/>
    <accelerometer name="waist_acc" site="imu"/>
  </sensor>

  <keyframe>
    <!-- Half-sitting: leg (hip pitch, knee, ankle pitch) = (-0.454, 0.873, -0.419), feet flat,
         soles on z = 0 with the ankle centres at x = 0; WAIST at x = -(0.3 sin .454 - 0.3 sin .419),
         z = 0.3 cos .454 + 0.3 cos .419 + 0.105. Arms: shoulder pitch 15 deg back, roll 10 deg
         out, elbow 30 deg bent. ctrl = the joint angles (the servos hold the pose). -->
    <key name="half_sitting"
         qpos="-0.009515002 0 0.648658886 1 0 0 0
               0 0 -0.454 0.873 -0.419 0
               0 0 -0.454 0.873 -0.419 0
               0 0
               0 0
               0.2618 -0.1745 0 -0.5236 0 0 0
               0.2618 0.1745 0 -0.5236 0 0 0"
         ctrl="0 0 -0.454 0.873 -0.419 0
               0 0 -0.454 0.873 -0.419 0
               0 0
               0 0
               0.2618 -0.1745 0 -0.5236 0 0 0
               0.2618 0.1745 0 -0.5236 0 0 0"/>
  </keyframe>
</mujoco>
