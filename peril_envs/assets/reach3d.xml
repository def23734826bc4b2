<!--
  Reach3D: a point effector on three slide joints, driven by velocity actuators.

  World frame: z up, floor at z = 0, the arm's base (shoulder) at (0, 0, 0.2) m. The effector body sits at the
  base, so its slide-joint positions are the effector position relative to the base; the joint ranges are the
  workspace. No gravity, no contacts: the effector only obeys its actuators and its joint limits.
  The goal is a mocap body with a visual-only geom (contype = conaffinity = 0), moved by set_task.
  Keep the joint ranges, the base position and the actuator ctrlrange in sync with peril_envs/reach3d.py.
-->
<mujoco model="reach3d">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.02" gravity="0 0 0" integrator="implicitfast">
    <flag contact="disable"/>
  </option>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.6 0.6 0.6" specular="0.1 0.1 0.1"/>
    <quality shadowsize="2048"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.72 0.74 0.77" width="256" height="256"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.05"/>
  </asset>
  <worldbody>
    <light pos="0.3 -0.6 1.5" dir="0 0.3 -1" diffuse="0.5 0.5 0.5"/>
    <camera name="side" pos="0.3 -1.2 0.8" xyaxes="1 0 0 0 0.387 0.922" fovy="45"/>
    <geom name="floor" type="plane" size="2 2 0.01" material="grid" contype="0" conaffinity="0"/>
    <!-- the base: a pedestal under the shoulder -->
    <geom name="base" type="cylinder" pos="0 0 0.1" size="0.05 0.1" rgba="0.25 0.25 0.3 1" contype="0" conaffinity="0"/>
    <geom name="shoulder" type="sphere" pos="0 0 0.2" size="0.04" rgba="0.25 0.25 0.3 1" contype="0" conaffinity="0"/>
    <body name="effector" pos="0 0 0.2">
      <joint name="x" type="slide" axis="1 0 0" range="0.1 0.6"/>
      <joint name="y" type="slide" axis="0 1 0" range="-0.3 0.3"/>
      <joint name="z" type="slide" axis="0 0 1" range="-0.15 0.35"/>
      <geom name="effector" type="sphere" size="0.022" mass="0.1" rgba="0.1 0.45 0.9 1" contype="0" conaffinity="0"/>
    </body>
    <body name="goal" mocap="true" pos="0.35 0 0.3">
      <geom name="goal" type="sphere" size="0.03" rgba="0.9 0.1 0.1 0.45" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
  <actuator>
    <velocity name="vx" joint="x" kv="10" ctrlrange="-0.1 0.1"/>
    <velocity name="vy" joint="y" kv="10" ctrlrange="-0.1 0.1"/>
    <velocity name="vz" joint="z" kv="10" ctrlrange="-0.1 0.1"/>
  </actuator>
</mujoco>
