<!--
  rabbit, for MuJoCo: written by hzd_mj.engine.mujoco.robot_mjcf from robots/rabbit.json
  (python -m hzd_mj.engine.mujoco.robot_mjcf rabbit writes it again; tests/test_robot_mjcf.py
  checks that this file is what the generator writes, and that its mass matrix and bias forces
  are the analytic model's). Do not edit by hand: edit the description.

  Rest pose (qpos = 0): torso upright, every other link hanging straight down, both feet on the
  floor. Hinge angles are relative to that pose, every hinge about -y (anticlockwise as the
  camera sees it). Contact: solref 0.001 10 on floor and feet alike, timestep 2.5e-05 s (the
  validation preset's unless asked otherwise), the floor frictionless with condim 1, the feet
  carrying friction 1 and condim 3 (MuJoCo takes the larger of the two).
-->

<mujoco model="rabbit">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="2.5e-05" integrator="implicitfast" cone="elliptic" impratio="1" tolerance="1e-10" iterations="200" gravity="0 0 -9.81">
    <flag energy="enable"/>
  </option>

  <visual>
    <global offwidth="1280" offheight="720"/>
    <quality shadowsize="2048"/>
  </visual>

  <default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" mass="0" density="0"/>
    </default>
    <default class="collision">
      <geom condim="3" group="3" solref="0.001 10" solimp="0.99 0.99 0.001 0.5 2" margin="0"/>
      <default class="floor">
        <geom contype="1" conaffinity="2" condim="1" friction="0 0.005 0.0001"/>
      </default>
      <default class="foot">
        <geom type="sphere" contype="2" conaffinity="1" friction="1 0.005 0.0001" size="0.002"/>
      </default>
    </default>
    <joint damping="0" armature="0" frictionloss="0"/>
    <motor ctrllimited="false"/>
  </default>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.75 0.85 0.95" rgb2="0.35 0.45 0.6" width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.82 0.84 0.86" rgb2="0.68 0.70 0.73" width="512" height="512"/>
    <material name="grid" texture="grid" texrepeat="2 2" texuniform="true" reflectance="0"/>
    <material name="side_a" rgba="0.85 0.35 0.25 1"/>
    <material name="side_b" rgba="0.25 0.45 0.85 1"/>
    <material name="body" rgba="0.3 0.3 0.3 1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 -3 5" dir="0 0.5 -1" directional="true"/>
    <geom name="floor" class="floor" type="plane" size="0 0 0.05" material="grid" group="0"/>
    <body name="torso" pos="0 0 0.8">
      <joint name="root_x" type="slide" axis="1 0 0"/>
      <joint name="root_z" type="slide" axis="0 0 1"/>
      <joint name="root_pitch" type="hinge" axis="0 -1 0"/>
      <camera name="track" mode="trackcom" pos="0 -3.5 0.1" xyaxes="1 0 0 0 0 1"/>
      <inertial pos="0 0 0.24" mass="12" diaginertia="1.33 1.33 1.33"/>
      <geom name="torso_link" class="visual" type="capsule" fromto="0 0 0 0 0 0.625" size="0.02" material="body"/>
      <body name="femur_a" pos="0 0 0">
        <joint name="hip_a" type="hinge" axis="0 -1 0" armature="0.83"/>
        <inertial pos="0 0 -0.11" mass="6.8" diaginertia="0.47 0.47 0.47"/>
        <geom name="femur_a_link" class="visual" type="capsule" fromto="0 0 0 0 0 -0.4" size="0.02" material="side_a"/>
        <body name="tibia_a" pos="0 0 -0.4">
          <joint name="knee_a" type="hinge" axis="0 -1 0" armature="0.83"/>
          <inertial pos="0 0 -0.24" mass="3.2" diaginertia="0.2 0.2 0.2"/>
          <geom name="tibia_a_link" class="visual" type="capsule" fromto="0 0 0 0 0 -0.398" size="0.02" material="side_a"/>
          <geom name="foot_a" class="foot" pos="0 0 -0.398" material="side_a"/>
          <site name="foot_a_tip" pos="0 0 -0.4" size="0.005"/>
        </body>
      </body>
      <body name="femur_b" pos="0 0 0">
        <joint name="hip_b" type="hinge" axis="0 -1 0" armature="0.83"/>
        <inertial pos="0 0 -0.11" mass="6.8" diaginertia="0.47 0.47 0.47"/>
        <geom name="femur_b_link" class="visual" type="capsule" fromto="0 0 0 0 0 -0.4" size="0.02" material="side_b"/>
        <body name="tibia_b" pos="0 0 -0.4">
          <joint name="knee_b" type="hinge" axis="0 -1 0" armature="0.83"/>
          <inertial pos="0 0 -0.24" mass="3.2" diaginertia="0.2 0.2 0.2"/>
          <geom name="tibia_b_link" class="visual" type="capsule" fromto="0 0 0 0 0 -0.398" size="0.02" material="side_b"/>
          <geom name="foot_b" class="foot" pos="0 0 -0.398" material="side_b"/>
          <site name="foot_b_tip" pos="0 0 -0.4" size="0.005"/>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="hip_a_motor" joint="hip_a" gear="1"/>
    <motor name="hip_b_motor" joint="hip_b" gear="1"/>
    <motor name="knee_a_motor" joint="knee_a" gear="1"/>
    <motor name="knee_b_motor" joint="knee_b" gear="1"/>
  </actuator>

  <sensor>
    <contact name="grf_foot_a" geom1="floor" geom2="foot_a" data="found force" reduce="netforce"/>
    <contact name="grf_foot_b" geom1="floor" geom2="foot_b" data="found force" reduce="netforce"/>
  </sensor>

  <keyframe>
    <key name="rest" qpos="0 0 0 0 0 0 0" qvel="0 0 0 0 0 0 0"/>
  </keyframe>
</mujoco>
