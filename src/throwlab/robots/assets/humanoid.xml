<!--
  humanoid: a "Chuck"-like 12-DoF humanoid (Munn et al.) with a soft three-finger hand on the right
  (throwing) arm. Chuck is unpublished, so every number here is a documented choice:

  Joints: per leg hip pitch, knee, ankle pitch (no hip abduction, as on Chuck); per arm shoulder
  pitch, shoulder roll, elbow; one servo for the right hand's three FinRay-style fingers (two
  fingers coupled to the first by joint equalities). 13 actuators.

  Masses (11.1 kg in all): twelve MIT-Cheetah-style actuators of ~0.48 kg each (Katz et al. 2019,
  mini cheetah actuator) make ~5.8 kg; the rest is structure, battery and computer.
    torso 4.0 kg (battery, computer, IMU, four arm-pitch/roll actuators' housings are on the arms)
    thigh 1.2 kg (hip-pitch and knee actuators sit at the hip)    shank 0.6 kg (ankle actuator, belt)
    foot 0.3 kg    upper arm 0.8 kg (shoulder-roll and elbow actuators)    forearm 0.4 kg
    right hand 0.25 kg (servo + fingers)    left hand 0.15 kg (passive)
  Lengths: thigh 0.25 m, shank 0.25 m, foot 0.20 x 0.10 m, torso 0.30 m tall, hips 0.16 m apart,
  shoulders 0.32 m apart, upper arm 0.22 m, forearm 0.22 m; standing height ~0.85 m, in the range
  of small research humanoids built from mini-cheetah actuators.
  Joint axes: every pitch joint turns about +y (positive pitch moves the distal link backwards),
  shoulder roll about +x. Ranges are mechanical stops a frame of this kind allows.

  Ball: a tennis ball, 58 g and 67 mm diameter, held at the right hand by the point constraint "ball_hold" until release.
  Actuators and the home keyframe are added by throwlab from the RobotSpec.

  Collision filtering: floor contype 1 conaffinity 0; body contype 2 conaffinity 5; arms contype 4
  conaffinity 3 (arms touch torso and legs); ball contype 8 conaffinity 1 (floor only).
-->
<mujoco model="humanoid">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" cone="pyramidal" impratio="100" solver="Newton" iterations="20" noslip_iterations="2"
    ls_iterations="8"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.35 0.35 0.35" specular="0 0 0"/>
    <global offwidth="1280" offheight="960"/>
  </visual>

  <default>
    <default class="robot">
      <joint damping="0.1" armature="0.01"/>
      <geom contype="2" conaffinity="5" condim="3" friction="0.9 0.02 0.01" rgba="0.25 0.45 0.75 1"/>
      <default class="foot">
        <geom type="box" size="0.10 0.05 0.012" priority="1" rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="arm">
        <joint damping="0.05" armature="0.005"/>
        <geom contype="4" conaffinity="3" type="capsule" rgba="0.75 0.75 0.78 1"/>
        <default class="finger">
          <joint axis="1 0 0" range="0 1.2" damping="0.005" armature="0.0005"/>
          <geom type="capsule" size="0.007" rgba="0.95 0.45 0.2 1"/>
        </default>
      </default>
    </default>
  </default>

  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.65 0.78" rgb2="0.12 0.14 0.18" width="256" height="256"/>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.32 0.36 0.40" rgb2="0.24 0.27 0.30" width="512"
      height="512"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.05"/>
  </asset>

  <worldbody>
    <light pos="0 0 4" dir="0 0 -1" directional="true"/>
    <geom name="floor" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="0"/>

    <body name="torso" pos="0 0 0.8" childclass="robot">
      <freejoint name="root"/>
      <inertial mass="4.0" pos="0 0 0.15" diaginertia="0.040 0.034 0.014"/>
      <geom name="torso" type="box" size="0.06 0.12 0.15" pos="0 0 0.15"/>
      <geom name="head" type="sphere" size="0.06" pos="0 0 0.36" rgba="0.15 0.15 0.15 1"/>
      <site name="imu" pos="0 0 0.1"/>

      <body name="left_thigh" pos="0 0.08 0">
        <inertial mass="1.2" pos="0 0 -0.06" diaginertia="0.0080 0.0080 0.0015"/>
        <joint name="left_hip_pitch" axis="0 1 0" range="-2.2 0.6"/>
        <geom name="left_thigh" fromto="0 0 -0.02 0 0 -0.23" size="0.035" type="capsule"/>
        <body name="left_shank" pos="0 0 -0.25">
          <inertial mass="0.6" pos="0 0 -0.08" diaginertia="0.0040 0.0040 0.0006"/>
          <joint name="left_knee" axis="0 1 0" range="0 2.4"/>
          <geom name="left_shank" fromto="0 0 -0.02 0 0 -0.21" size="0.03" type="capsule"/>
          <body name="left_foot" pos="0 0 -0.25">
            <inertial mass="0.3" pos="0.02 0 -0.012" diaginertia="0.0003 0.0011 0.0012"/>
            <joint name="left_ankle_pitch" axis="0 1 0" range="-1.4 1.0"/>
            <geom name="left_foot" class="foot" pos="0.02 0 -0.012"/>
          </body>
        </body>
      </body>
      <body name="right_thigh" pos="0 -0.08 0">
        <inertial mass="1.2" pos="0 0 -0.06" diaginertia="0.0080 0.0080 0.0015"/>
        <joint name="right_hip_pitch" axis="0 1 0" range="-2.2 0.6"/>
        <geom name="right_thigh" fromto="0 0 -0.02 0 0 -0.23" size="0.035" type="capsule"/>
        <body name="right_shank" pos="0 0 -0.25">
          <inertial mass="0.6" pos="0 0 -0.08" diaginertia="0.0040 0.0040 0.0006"/>
          <joint name="right_knee" axis="0 1 0" range="0 2.4"/>
          <geom name="right_shank" fromto="0 0 -0.02 0 0 -0.21" size="0.03" type="capsule"/>
          <body name="right_foot" pos="0 0 -0.25">
            <inertial mass="0.3" pos="0.02 0 -0.012" diaginertia="0.0003 0.0011 0.0012"/>
            <joint name="right_ankle_pitch" axis="0 1 0" range="-1.4 1.0"/>
            <geom name="right_foot" class="foot" pos="0.02 0 -0.012"/>
          </body>
        </body>
      </body>

      <body name="left_upper_arm" pos="0 0.16 0.27" childclass="arm">
        <inertial mass="0.8" pos="0 0.01 -0.08" diaginertia="0.0040 0.0040 0.0006"/>
        <joint name="left_shoulder_pitch" axis="0 1 0" range="-3.1 1.0"/>
        <joint name="left_shoulder_roll" axis="1 0 0" range="-0.2 2.8"/>
        <geom name="left_upper_arm" fromto="0 0.03 -0.02 0 0.03 -0.2" size="0.03"/>
        <body name="left_forearm" pos="0 0.03 -0.22">
          <inertial mass="0.4" pos="0 0 -0.09" diaginertia="0.0018 0.0018 0.0002"/>
          <joint name="left_elbow" axis="0 1 0" range="-2.5 0"/>
          <geom name="left_forearm" fromto="0 0 -0.02 0 0 -0.19" size="0.025"/>
          <body name="left_hand" pos="0 0 -0.22">
            <inertial mass="0.15" pos="0 0 -0.02" diaginertia="0.0001 0.0001 0.0001"/>
            <geom name="left_hand" type="sphere" size="0.03" pos="0 0 -0.02"/>
          </body>
        </body>
      </body>
      <body name="right_upper_arm" pos="0 -0.16 0.27" childclass="arm">
        <inertial mass="0.8" pos="0 -0.01 -0.08" diaginertia="0.0040 0.0040 0.0006"/>
        <joint name="right_shoulder_pitch" axis="0 1 0" range="-3.1 1.0"/>
        <joint name="right_shoulder_roll" axis="1 0 0" range="-2.8 0.2"/>
        <geom name="right_upper_arm" fromto="0 -0.03 -0.02 0 -0.03 -0.2" size="0.03"/>
        <body name="right_forearm" pos="0 -0.03 -0.22">
          <inertial mass="0.4" pos="0 0 -0.09" diaginertia="0.0018 0.0018 0.0002"/>
          <joint name="right_elbow" axis="0 1 0" range="-2.5 0"/>
          <geom name="right_forearm" fromto="0 0 -0.02 0 0 -0.19" size="0.025"/>
          <body name="right_hand" pos="0 0 -0.21">
            <inertial mass="0.1" pos="0 0 -0.01" diaginertia="0.00005 0.00005 0.00005"/>
            <geom name="right_palm" type="cylinder" fromto="0 0 0 0 0 -0.03" size="0.03"/>
            <site name="hand" pos="0 0 -0.07" size="0.01"/>
            <body name="finger_1" pos="0.025 0 -0.03" quat="0.707107 0 0 0.707107">
              <inertial mass="0.05" pos="0 0 -0.03" diaginertia="1e-5 1e-5 2e-6"/>
              <joint name="finger_1" class="finger" axis="1 0 0"/>
              <geom name="finger_1" class="finger" fromto="0 0 0 0 0 -0.06"/>
            </body>
            <body name="finger_2" pos="-0.0125 0.0217 -0.03" quat="0.258819 0 0 -0.965926">
              <inertial mass="0.05" pos="0 0 -0.03" diaginertia="1e-5 1e-5 2e-6"/>
              <joint name="finger_2" class="finger" axis="1 0 0"/>
              <geom name="finger_2" class="finger" fromto="0 0 0 0 0 -0.06"/>
            </body>
            <body name="finger_3" pos="-0.0125 -0.0217 -0.03" quat="0.965926 0 0 -0.258819">
              <inertial mass="0.05" pos="0 0 -0.03" diaginertia="1e-5 1e-5 2e-6"/>
              <joint name="finger_3" class="finger" axis="1 0 0"/>
              <geom name="finger_3" class="finger" fromto="0 0 0 0 0 -0.06"/>
            </body>
          </body>
        </body>
      </body>
    </body>

    <body name="ball" pos="0 0 1.5">
      <freejoint name="ball"/>
      <geom name="ball" type="sphere" size="0.0335" mass="0.058" contype="8" conaffinity="1" condim="3"
        rgba="0.80 0.95 0.20 1"/>
      <site name="ball_center" size="0.005"/>
    </body>
  </worldbody>

  <equality>
    <!-- The ball's centre is held at the hand site until release (a point constraint: the ball's
         spin is free, and a rotational weld on its tiny inertia, 2.6e-5 kg m^2, can go unstable).
         solref time constant 0.02 s >= 2 physics steps. -->
    <connect name="ball_hold" site1="hand" site2="ball_center" solref="0.02 1"/>
    <joint joint1="finger_2" joint2="finger_1" polycoef="0 1 0 0 0"/>
    <joint joint1="finger_3" joint2="finger_1" polycoef="0 1 0 0 0"/>
  </equality>

  <sensor>
    <velocimeter name="base_lin_vel_b" site="imu"/>
    <gyro name="base_ang_vel_b" site="imu"/>
    <framepos name="hand_pos_w" objtype="site" objname="hand"/>
    <framequat name="hand_quat_w" objtype="site" objname="hand"/>
    <framelinvel name="hand_lin_vel_w" objtype="site" objname="hand"/>
    <contact name="robot_floor_contacts" geom1="floor" subtree2="torso" data="found"/>
    <contact name="left_foot_contacts" geom1="floor" geom2="left_foot" data="found"/>
    <contact name="right_foot_contacts" geom1="floor" geom2="right_foot" data="found"/>
    <framequat name="left_foot_quat_w" objtype="geom" objname="left_foot"/>
    <framequat name="right_foot_quat_w" objtype="geom" objname="right_foot"/>
  </sensor>
</mujoco>
