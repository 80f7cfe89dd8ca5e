<!--
  The seed's planar three-link biped with torso, for MuJoCo 4.

  Point masses exactly as hzd_mj.BipedParams() (r = 1, l = 0.5, m = 5, Mh = 15, Mt = 10):
  Mh at the hip (body "hip"), Mt at distance l above it (body "torso"), m at the middle of each
  leg. Each point mass has a tiny explicit inertia (1e-8 kg m^2, 1e-8 relative to the legs'
  inertia about the hip) so that mass matrices equal the analytic ones to ~1e-8. All other geoms
  are massless visuals. A sphere foot of radius rho (2 mm) ends each leg, centred r - rho from the
  hip so that its lowest point is at leg length r when the leg is vertical; a larger massless
  sphere (foot_*_visual) only shows it.

  Angles (all hinge axes are -y, so a positive angle is anticlockwise seen from the camera):
    root_pitch  torso angle from upright       (seed: q1 + q3 = pi + root_pitch)
    hip_a/b     leg angle relative to the torso (seed stance leg: q1 = root_pitch + hip_stance)

  Contact: the floor has zero sliding friction and condim 1, and the feet carry friction and
  condim 3, because MuJoCo takes the larger friction and condim of the two geoms (so one
  foot can be made frictionless at run time by its condim alone); solref/solimp are the same on floor and feet (default
  class "collision"), so MuJoCo's averaging of the two geoms leaves them as written.
  hzd_mj edits this file with mujoco.MjSpec for other parameters and contact settings.
-->
<mujoco model="biped3">
  <compiler angle="radian" autolimits="true"/>

  <option timestep="0.000025" integrator="implicitfast" cone="elliptic" impratio="1">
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
    <material name="leg_a" rgba="0.85 0.35 0.25 1"/>
    <material name="leg_b" rgba="0.25 0.45 0.85 1"/>
    <material name="body" rgba="0.3 0.3 0.3 1"/>
  </asset>

  <worldbody>
    <light name="sun" pos="0 -3 5" dir="0 0.5 -1" directional="true"/>
    <geom name="floor" class="floor" type="plane" size="0 0 0.05" material="grid" group="0"/>
    <body name="hip" pos="0 0 1">
      <joint name="root_x" type="slide" axis="1 0 0"/>
      <joint name="root_z" type="slide" axis="0 0 1"/>
      <joint name="root_pitch" type="hinge" axis="0 -1 0"/>
      <inertial pos="0 0 0" mass="15" diaginertia="1e-8 1e-8 1e-8"/>
      <camera name="track" mode="trackcom" pos="0 -3.5 0.1" xyaxes="1 0 0 0 0 1"/>
      <geom name="hip_visual" class="visual" type="sphere" size="0.06" material="body"/>
      <body name="torso" pos="0 0 0.5">
        <inertial pos="0 0 0" mass="10" diaginertia="1e-8 1e-8 1e-8"/>
        <geom name="torso_link" class="visual" type="capsule" fromto="0 0 -0.5 0 0 0" size="0.025" material="body"/>
        <geom name="torso_visual" class="visual" type="sphere" size="0.07" material="body"/>
      </body>
      <body name="leg_a">
        <joint name="hip_a" type="hinge" axis="0 -1 0"/>
        <inertial pos="0 0 -0.5" mass="5" diaginertia="1e-8 1e-8 1e-8"/>
        <geom name="leg_a_link" class="visual" type="capsule" fromto="0 0 0 0 0 -0.998" size="0.02" material="leg_a"/>
        <geom name="leg_a_mass_visual" class="visual" type="sphere" pos="0 0 -0.5" size="0.04" material="leg_a"/>
        <geom name="foot_a" class="foot" pos="0 0 -0.998" material="leg_a"/>
        <geom name="foot_a_visual" class="visual" type="sphere" pos="0 0 -0.98" size="0.02" material="leg_a"/>
        <site name="foot_a_tip" pos="0 0 -1" size="0.005"/>
      </body>
      <body name="leg_b">
        <joint name="hip_b" type="hinge" axis="0 -1 0"/>
        <inertial pos="0 0 -0.5" mass="5" diaginertia="1e-8 1e-8 1e-8"/>
        <geom name="leg_b_link" class="visual" type="capsule" fromto="0 0 0 0 0 -0.998" size="0.02" material="leg_b"/>
        <geom name="leg_b_mass_visual" class="visual" type="sphere" pos="0 0 -0.5" size="0.04" material="leg_b"/>
        <geom name="foot_b" class="foot" pos="0 0 -0.998" material="leg_b"/>
        <geom name="foot_b_visual" class="visual" type="sphere" pos="0 0 -0.98" size="0.02" material="leg_b"/>
        <site name="foot_b_tip" pos="0 0 -1" size="0.005"/>
      </body>
    </body>
  </worldbody>

  <actuator>
    <motor name="hip_a_motor" joint="hip_a" gear="1"/>
    <motor name="hip_b_motor" joint="hip_b" gear="1"/>
  </actuator>

  <sensor>
    <!-- net ground force on each foot, world frame, fixed-size (read by the batched walker,
         hzd_mj.fleet, where mjData.contact is not available); no effect on the dynamics -->
    <contact name="grf_a" geom1="floor" geom2="foot_a" data="found force" reduce="netforce"/>
    <contact name="grf_b" geom1="floor" geom2="foot_b" data="found force" reduce="netforce"/>
  </sensor>

  <keyframe>
    <!-- the hip body sits at height r, so qpos = 0 stands upright on both feet; hzd_mj writes the
         gait's post-impact state here when it builds a run's model (hip z = r + root_z) -->
    <key name="post_impact" qpos="0 0 0 0 0" qvel="0 0 0 0 0"/>
  </keyframe>
</mujoco>
