<!--
  quadruped_arm: ANYmal C with a Kinova Gen3 6-DoF arm and a three-finger gripper.

  Sources (kinematics and inertias copied as numbers; meshes replaced by primitives):
  - ANYmal C: google-deepmind/mujoco_menagerie, anybotics_anymal_c/anymal_c_mjx.xml (BSD-3-Clause,
    ANYbotics). Link frames, joint axes, ranges, masses and inertias are those of that file.
  - Kinova Gen3 6-DoF: Kinovarobotics/ros_kortex,
    kortex_description/arms/gen3/6dof/urdf/GEN3-6DOF_NO-VISION_URDF_ARM_V01.urdf (BSD-3-Clause).
    Joint origins (URDF rpy converted to quaternions), masses and inertias are those of that file.
    The URDF's continuous joints 1, 4, 6 get a range of +-pi so that targets can be clipped.
  - Gripper: a Kinova KG-3-like three-finger gripper, 0.73 kg in all (KG-3 datasheet mass);
    one actuated finger joint, the other two fingers coupled to it by joint equalities.
  - Ball: a tennis ball, 58 g and 67 mm diameter (ITF rules: 56.0-59.4 g, 65.4-68.6 mm), held in
    the hand by the point constraint "ball_hold" until the simulator deactivates it.

  Actuators (DC motors with PD) and the home keyframe are not in this file: throwlab adds them
  from the RobotSpec (throwlab.robots.specs) when it loads the model, so that the gains and motor
  parameters exist in one place only.

  Collision filtering (a pair collides if (contype_a & conaffinity_b) or (contype_b & conaffinity_a)):
    floor: contype 1, conaffinity 0      body (base + legs): contype 2, conaffinity 5
    arm + gripper: contype 4, conaffinity 3   ball: contype 8, conaffinity 1
  so every robot link and the ball touch the floor, the arm touches the base and legs, and there are
  no leg-leg or ball-robot contacts (the ball is welded to the hand until release).
-->
<mujoco model="quadruped_arm">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.005" integrator="implicitfast" cone="pyramidal" impratio="100" solver="Newton" iterations="20" noslip_iterations="2"
    ls_iterations="8"/>

  <visual>
    <headlight diffuse="0.6 0.6 0.6" ambient="0.35 0.35 0.35" specular="0 0 0"/>
    <global offwidth="1280" offheight="960"/>
  </visual>

  <default>
    <default class="robot">
      <joint damping="1" armature="0.01"/>
      <geom contype="2" conaffinity="5" condim="3" friction="0.8 0.02 0.01" rgba="0.85 0.55 0.15 1"/>
      <default class="foot">
        <geom type="sphere" size="0.03" priority="1" solimp="0.015 1 0.031" solref="0.02 1" rgba="0.1 0.1 0.1 1"/>
      </default>
      <default class="arm">
        <joint damping="0.1" armature="0.01"/>
        <geom contype="4" conaffinity="3" type="capsule" rgba="0.75 0.75 0.78 1"/>
        <default class="finger">
          <joint axis="1 0 0" range="0 1.2" damping="0.01" armature="0.001"/>
          <geom type="capsule" size="0.009" rgba="0.15 0.15 0.15 1"/>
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

    <body name="base" pos="0 0 0.62" childclass="robot">
      <freejoint name="root"/>
      <inertial mass="19.2035" pos="0.0025 0 0.0502071" quat="0.5 0.5 0.5 0.5"
        diaginertia="0.639559 0.624031 0.217374"/>
      <geom name="base_box" type="box" size="0.34 0.12 0.085" pos="0 0 0.02" rgba="0.85 0.55 0.15 1"/>
      <geom name="base_face_front" type="box" size="0.04 0.1 0.06" pos="0.38 0 0.01" rgba="0.15 0.15 0.15 1"/>
      <geom name="base_face_rear" type="box" size="0.04 0.1 0.06" pos="-0.38 0 0.01" rgba="0.15 0.15 0.15 1"/>
      <site name="imu" pos="0 0 0"/>

      <body name="LF_HIP" pos="0.2999 0.104 0" quat="0.258819 0.965926 0 0">
        <inertial mass="2.781" pos="0.0566606 -0.015294 -0.00829784" quat="-0.127978 0.709783 -0.135278 0.679359"
          diaginertia="0.00585729 0.00491868 0.00329081"/>
        <joint name="LF_HAA" axis="1 0 0" range="-0.72 0.49"/>
        <geom name="LF_hip" type="capsule" fromto="0 0 0 0.0599 -0.0726 -0.0419" size="0.05"/>
        <body name="LF_THIGH" pos="0.0599 -0.0725816 -0.041905" quat="0.183013 -0.683013 0.683013 0.183013">
          <inertial mass="3.071" pos="0.0308147 4.64995e-05 -0.245696" quat="0.993166 -0.00515309 -0.0806592 0.0841972"
            diaginertia="0.03025 0.0298943 0.00418465"/>
          <joint name="LF_HFE" axis="1 0 0" range="-9.42478 9.42478"/>
          <geom name="LF_thigh" type="capsule" fromto="0.04 0 -0.04 0.09 0 -0.24" size="0.045"/>
          <body name="LF_SHANK" pos="0.1003 0 -0.285">
            <inertial mass="0.58842" pos="0.005462 -0.0612528 -0.0806598"
              quat="0.992934 -0.115904 -0.00105487 -0.0254421" diaginertia="0.0101637 0.00923838 0.00111927"/>
            <joint name="LF_KFE" axis="1 0 0" range="-9.42478 9.42478"/>
            <geom name="LF_shank" type="capsule" fromto="0 -0.02 -0.02 0.011 -0.075 -0.26" size="0.025"/>
            <geom name="LF_foot" class="foot" pos="0.01305 -0.08795 -0.31547"/>
          </body>
        </body>
      </body>
      <body name="RF_HIP" pos="0.2999 -0.104 0" quat="0.258819 -0.965926 0 0">
        <inertial mass="2.781" pos="0.0567633 0.015294 -0.00829784" quat="0.13524 0.679072 0.127985 0.710065"
          diaginertia="0.00585928 0.0049205 0.00329064"/>
        <joint name="RF_HAA" axis="1 0 0" range="-0.49 0.72"/>
        <geom name="RF_hip" type="capsule" fromto="0 0 0 0.0599 0.0726 -0.0419" size="0.05"/>
        <body name="RF_THIGH" pos="0.0599 0.0725816 -0.041905" quat="0.183013 0.683013 0.683013 -0.183013">
          <inertial mass="3.071" pos="0.0308147 4.64995e-05 -0.245696" quat="0.992775 -0.00512735 -0.0806685 0.0886811"
            diaginertia="0.0302511 0.0298933 0.0041845"/>
          <joint name="RF_HFE" axis="-1 0 0" range="-9.42478 9.42478"/>
          <geom name="RF_thigh" type="capsule" fromto="0.04 0 -0.04 0.09 0 -0.24" size="0.045"/>
          <body name="RF_SHANK" pos="0.1003 0 -0.285">
            <inertial mass="0.58842" pos="0.005462 0.0612528 -0.0806598" quat="0.992934 0.115904 -0.00105487 0.0254421"
              diaginertia="0.0101637 0.00923838 0.00111927"/>
            <joint name="RF_KFE" axis="-1 0 0" range="-9.42478 9.42478"/>
            <geom name="RF_shank" type="capsule" fromto="0 0.02 -0.02 0.011 0.075 -0.26" size="0.025"/>
            <geom name="RF_foot" class="foot" pos="0.01305 0.08795 -0.31547"/>
          </body>
        </body>
      </body>
      <body name="LH_HIP" pos="-0.2999 0.104 0" quat="0 0 0.965926 -0.258819">
        <inertial mass="2.781" pos="0.0567633 0.015294 -0.00829784" quat="0.13524 0.679072 0.127985 0.710065"
          diaginertia="0.00585928 0.0049205 0.00329064"/>
        <joint name="LH_HAA" axis="-1 0 0" range="-0.72 0.49"/>
        <geom name="LH_hip" type="capsule" fromto="0 0 0 0.0599 0.0726 -0.0419" size="0.05"/>
        <body name="LH_THIGH" pos="0.0599 0.0725816 -0.041905" quat="0.183013 0.683013 0.683013 -0.183013">
          <inertial mass="3.071" pos="0.0308147 4.64995e-05 -0.245696" quat="0.992775 -0.00512735 -0.0806685 0.0886811"
            diaginertia="0.0302511 0.0298933 0.0041845"/>
          <joint name="LH_HFE" axis="1 0 0" range="-9.42478 9.42478"/>
          <geom name="LH_thigh" type="capsule" fromto="0.04 0 -0.04 0.09 0 -0.24" size="0.045"/>
          <body name="LH_SHANK" pos="0.1003 0 -0.285">
            <inertial mass="0.58842" pos="0.005462 0.0612528 -0.0806598" quat="0.992934 0.115904 -0.00105487 0.0254421"
              diaginertia="0.0101637 0.00923838 0.00111927"/>
            <joint name="LH_KFE" axis="1 0 0" range="-9.42478 9.42478"/>
            <geom name="LH_shank" type="capsule" fromto="0 0.02 -0.02 0.011 0.075 -0.26" size="0.025"/>
            <geom name="LH_foot" class="foot" pos="0.01305 0.08795 -0.31547"/>
          </body>
        </body>
      </body>
      <body name="RH_HIP" pos="-0.2999 -0.104 0" quat="0 0 -0.965926 -0.258819">
        <inertial mass="2.781" pos="0.0566606 -0.015294 -0.00829784" quat="-0.127978 0.709783 -0.135278 0.679359"
          diaginertia="0.00585729 0.00491868 0.00329081"/>
        <joint name="RH_HAA" axis="-1 0 0" range="-0.49 0.72"/>
        <geom name="RH_hip" type="capsule" fromto="0 0 0 0.0599 -0.0726 -0.0419" size="0.05"/>
        <body name="RH_THIGH" pos="0.0599 -0.0725816 -0.041905" quat="-0.183013 0.683013 -0.683013 -0.183013">
          <inertial mass="3.071" pos="0.0308147 4.64995e-05 -0.245696" quat="0.993166 -0.00515309 -0.0806592 0.0841972"
            diaginertia="0.03025 0.0298943 0.00418465"/>
          <joint name="RH_HFE" axis="-1 0 0" range="-9.42478 9.42478"/>
          <geom name="RH_thigh" type="capsule" fromto="0.04 0 -0.04 0.09 0 -0.24" size="0.045"/>
          <body name="RH_SHANK" pos="0.1003 0 -0.285">
            <inertial mass="0.58842" pos="0.005462 -0.0612528 -0.0806598"
              quat="0.992934 -0.115904 -0.00105487 -0.0254421" diaginertia="0.0101637 0.00923838 0.00111927"/>
            <joint name="RH_KFE" axis="-1 0 0" range="-9.42478 9.42478"/>
            <geom name="RH_shank" type="capsule" fromto="0 -0.02 -0.02 0.011 -0.075 -0.26" size="0.025"/>
            <geom name="RH_foot" class="foot" pos="0.01305 -0.08795 -0.31547"/>
          </body>
        </body>
      </body>

      <!-- Kinova Gen3 6-DoF, its base_link bolted to the top of the trunk, 0.2 m ahead of the base origin. -->
      <body name="arm_base_link" pos="0.2 0 0.105" childclass="arm">
        <inertial mass="1.697" pos="-0.000648 -0.000166 0.084487" quat="0.999294 0.00139618 -0.0118387 0.035636"
          diaginertia="0.00462407 0.00449437 0.00207755"/>
        <geom name="arm_base" type="cylinder" fromto="0 0 0 0 0 0.15" size="0.045"/>
        <body name="shoulder_link" pos="0 0 0.15643" quat="0 1 0 0">
          <inertial mass="1.377" pos="-2.3e-05 -0.010364 -0.07336" quat="0.707051 0.0451245 -0.0453543 0.704263"
            diaginertia="0.00488868 0.00457 0.00135132"/>
          <joint name="joint_1" axis="0 0 1" range="-3.14159 3.14159"/>
          <geom name="shoulder" fromto="0 0 -0.02 0 0.005 -0.128" size="0.045"/>
          <body name="bicep_link" pos="0 0.005375 -0.12838" quat="0.707107 0.707107 0 0">
            <inertial mass="1.262" pos="3.5e-05 -0.208207 -0.01889" quat="0.499531 0.50049 -0.500566 0.499411"
              diaginertia="0.0471882 0.046752 0.000849791"/>
            <joint name="joint_2" axis="0 0 1" range="-2.24 2.24"/>
            <geom name="bicep" fromto="0 -0.03 0 0 -0.41 0" size="0.04"/>
            <body name="forearm_link" pos="0 -0.41 0" quat="0 1 0 0">
              <inertial mass="0.93" pos="1.8e-05 0.076168 -0.01397" quat="0.513497 0.485985 -0.486188 0.513577"
                diaginertia="0.00848774 0.008292 0.000604256"/>
              <joint name="joint_3" axis="0 0 1" range="-2.57 2.57"/>
              <geom name="forearm" fromto="0 0.03 -0.005 0 0.208 -0.006" size="0.035"/>
              <body name="spherical_wrist_1_link" pos="0 0.20843 -0.006375" quat="0.707107 0.707107 0 0">
                <inertial mass="0.678" pos="-1e-06 0.008486 -0.062937" quat="0.704382 -0.062019 0.062019 0.704382"
                  diaginertia="0.00170753 0.001645 0.000347472"/>
                <joint name="joint_4" axis="0 0 1" range="-3.14159 3.14159"/>
                <geom name="wrist_1" fromto="0 0 -0.02 0 0 -0.106" size="0.032"/>
                <body name="spherical_wrist_2_link" pos="0 -0.00017505 -0.10593" quat="0.707107 -0.707107 0 0">
                  <inertial mass="0.678" pos="-1e-06 0.046429 -0.008704" quat="0.5446 0.451011 -0.451011 0.5446"
                    diaginertia="0.00174437 0.001685 0.000351632"/>
                  <joint name="joint_5" axis="0 0 1" range="-2.09 2.09"/>
                  <geom name="wrist_2" fromto="0 0.02 0 0 0.106 0" size="0.032"/>
                  <body name="bracelet_link" pos="0 0.10593 -0.00017505" quat="0.707107 0.707107 0 0">
                    <inertial mass="0.364" pos="-9.3e-05 0.000132 -0.022905" quat="-0.0368025 0.719402 -0.0444884 0.69219"
                      diaginertia="0.00024027 0.000222769 0.000213961"/>
                    <joint name="joint_6" axis="0 0 1" range="-3.14159 3.14159"/>
                    <geom name="bracelet" fromto="0 0 -0.01 0 0 -0.06" size="0.032"/>
                    <!-- end_effector_link of the URDF: 61.5 mm below the bracelet, rpy (pi, 0, -pi) = pi about y -->
                    <body name="gripper" pos="0 0 -0.061525" quat="0 0 1 0">
                      <inertial mass="0.5" pos="0 0 0.03" diaginertia="0.0004 0.0004 0.0003"/>
                      <geom name="palm" type="cylinder" fromto="0 0 0 0 0 0.05" size="0.042"/>
                      <site name="hand" pos="0 0 0.095" size="0.01"/>
                      <body name="finger_1" pos="0 0.032 0.05">
                        <inertial mass="0.077" pos="0 0 0.035" diaginertia="3e-5 3e-5 5e-6"/>
                        <joint name="finger_1" class="finger" axis="-1 0 0"/>
                        <geom name="finger_1" class="finger" fromto="0 0 0 0 0 0.07"/>
                      </body>
                      <body name="finger_2" pos="0.0277 -0.016 0.05" quat="0.5 0 0 -0.866025">
                        <inertial mass="0.077" pos="0 0 0.035" diaginertia="3e-5 3e-5 5e-6"/>
                        <joint name="finger_2" class="finger" axis="-1 0 0"/>
                        <geom name="finger_2" class="finger" fromto="0 0 0 0 0 0.07"/>
                      </body>
                      <body name="finger_3" pos="-0.0277 -0.016 0.05" quat="0.5 0 0 0.866025">
                        <inertial mass="0.077" pos="0 0 0.035" diaginertia="3e-5 3e-5 5e-6"/>
                        <joint name="finger_3" class="finger" axis="-1 0 0"/>
                        <geom name="finger_3" class="finger" fromto="0 0 0 0 0 0.07"/>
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
    <contact name="robot_floor_contacts" geom1="floor" subtree2="base" data="found"/>
    <contact name="LF_foot_contacts" geom1="floor" geom2="LF_foot" data="found"/>
    <contact name="RF_foot_contacts" geom1="floor" geom2="RF_foot" data="found"/>
    <contact name="LH_foot_contacts" geom1="floor" geom2="LH_foot" data="found"/>
    <contact name="RH_foot_contacts" geom1="floor" geom2="RH_foot" data="found"/>
    <framequat name="LF_foot_quat_w" objtype="geom" objname="LF_foot"/>
    <framequat name="RF_foot_quat_w" objtype="geom" objname="RF_foot"/>
    <framequat name="LH_foot_quat_w" objtype="geom" objname="LH_foot"/>
    <framequat name="RH_foot_quat_w" objtype="geom" objname="RH_foot"/>
  </sensor>
</mujoco>
