<!-- hrp2c on flat ground, for a look: mujoco-simulate models/hrp2c/scene_flat.xml
     (load the keyframe "half_sitting" from the simulate panel to start from the walking pose). -->
<mujoco model="hrp2c_flat">
  <include file="hrp2c.xml"/>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.2 0.3 0.4" rgb2="0.3 0.4 0.5"
             width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
  </asset>
  <worldbody>
    <geom name="ground" type="plane" size="10 10 0.1" material="grid" contype="0" conaffinity="1"
          condim="3" friction="1 0.005 0.0001"/>
  </worldbody>
</mujoco>
