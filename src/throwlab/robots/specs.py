"""Robot specifications: joint groups, home pose, PD gains and DC-motor parameters per robot.

A :class:`RobotSpec` is the single source of the numbers that the MJCF files leave out: the
loader (:mod:`throwlab.robots.loader`) adds one native MuJoCo ``dcmotor`` actuator per entry of
``actuated_joints`` from these numbers and a ``home`` keyframe from ``home_joint_pos``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from importlib import resources


@dataclass(frozen=True, kw_only=True)
class DCMotorParams:
    """Isaac Lab ``DCMotor`` parameters of one joint, at the joint (after the gearbox)."""

    stall_torque_nm: float
    """Stall torque tau_s (N*m): the torque-speed line's value at zero speed."""
    continuous_torque_nm: float
    """Continuous torque limit tau_c (N*m) ("effort_limit" in Isaac Lab)."""
    no_load_speed_rad_s: float
    """No-load speed omega_0 (rad/s): the torque-speed line's zero ("velocity_limit")."""
    source: str
    """Where the numbers come from."""

    def __post_init__(self) -> None:
        if min(self.stall_torque_nm, self.continuous_torque_nm, self.no_load_speed_rad_s) <= 0:
            raise ValueError(f"DC motor parameters must be positive, got {self}")


@dataclass(frozen=True, kw_only=True)
class JointDrive:
    """PD gains and motor of one actuated joint."""

    kp_nm_per_rad: float
    """Position gain (N*m/rad)."""
    kd_nms_per_rad: float
    """Velocity gain (N*m*s/rad)."""
    motor: DCMotorParams


@dataclass(frozen=True, kw_only=True)
class RobotSpec:
    """Everything task code needs to know about one robot besides its MJCF."""

    name: str
    """Registry name (``quadruped_arm`` | ``humanoid``)."""
    mjcf_file: str
    """MJCF file name inside ``throwlab/robots/assets``."""
    body_joints: tuple[str, ...]
    """Actuated joints of the body (legs, and the humanoid's non-throwing arm), in action order."""
    arm_joints: tuple[str, ...]
    """Actuated joints of the throwing arm, in action order."""
    hand_joints: tuple[str, ...]
    """Actuated joints of the throwing hand, in action order."""
    home_joint_pos: dict[str, float]
    """PD targets of the home pose (rad), for every actuated joint."""
    drives: dict[str, JointDrive]
    """PD gains and DC motor of every actuated joint."""
    base_body: str
    """The floating base body (the IMU is on it)."""
    hand_site: str
    """Site at the centre of the held ball; the ball's flight starts 25 cm from it."""
    hand_body: str
    """Body whose site holds the ball until release."""
    foot_geoms: tuple[str, ...]
    """Geoms allowed to touch the ground."""
    throwing_arm_joints: tuple[str, ...]
    """Joints whose initial position is randomised by +-0.3 rad (the paper's "right arm")."""
    base_height_range_m: tuple[float, float]
    """Base heights (m) outside which the robot counts as fallen."""
    ball_body: str = "ball"
    ball_joint: str = "ball"
    ball_hold: str = "ball_hold"
    """Equality (a connect between hand site and ball centre) that holds the ball until release."""
    floor_geom: str = "floor"
    imu_site: str = "imu"
    notes: str = field(default="", compare=False)
    """Why the numbers are what they are."""

    def __post_init__(self) -> None:
        joints = self.actuated_joints
        if len(set(joints)) != len(joints):
            raise ValueError(f"{self.name}: an actuated joint is listed twice")
        missing = set(joints) ^ set(self.home_joint_pos)
        if missing:
            raise ValueError(f"{self.name}: home_joint_pos does not match the actuated joints: {missing}")
        missing = set(joints) ^ set(self.drives)
        if missing:
            raise ValueError(f"{self.name}: drives do not match the actuated joints: {missing}")
        if not set(self.throwing_arm_joints) <= set(joints):
            raise ValueError(f"{self.name}: throwing_arm_joints must be actuated joints")

    @property
    def actuated_joints(self) -> tuple[str, ...]:
        """All actuated joints in action order: body, then arm, then hand."""
        return self.body_joints + self.arm_joints + self.hand_joints

    @property
    def num_actuators(self) -> int:
        return len(self.actuated_joints)

    @property
    def mjcf_path(self) -> str:
        return str(resources.files("throwlab.robots") / "assets" / self.mjcf_file)


# --- quadruped_arm -----------------------------------------------------------------------------

_ANYDRIVE = DCMotorParams(
    stall_torque_nm=120.0,
    continuous_torque_nm=80.0,
    no_load_speed_rad_s=7.5,
    source="Isaac Lab ANYDRIVE_3_SIMPLE_ACTUATOR_CFG (DCMotorCfg for ANYmal C/D legs)",
)
# Kinova Gen3 efforts are the URDF's (39 N*m large, 9 N*m small joints). Its rated joint speeds
# (1.40 / 1.22 rad/s) cap the hand near 1.5 m/s, less than the ~5.5 m/s the paper's shortest
# (3 m) throw needs, let alone its 35 m throws; the paper's simulated arm was therefore far
# faster than the real one. We take 10 / 12 rad/s no-load speeds, documented as our choice.
_KINOVA_LARGE = DCMotorParams(
    stall_torque_nm=39.0,
    continuous_torque_nm=39.0,
    no_load_speed_rad_s=10.0,
    source="torque: ros_kortex Gen3 6-DoF URDF effort 39 N*m; speed: throwlab choice (see specs.py)",
)
_KINOVA_SMALL = DCMotorParams(
    stall_torque_nm=9.0,
    continuous_torque_nm=9.0,
    no_load_speed_rad_s=12.0,
    source="torque: ros_kortex Gen3 6-DoF URDF effort 9 N*m; speed: throwlab choice (see specs.py)",
)
_GRIPPER_SERVO = DCMotorParams(
    stall_torque_nm=4.1,
    continuous_torque_nm=4.1,
    no_load_speed_rad_s=4.8,
    source="Dynamixel XM430-W350 datasheet (4.1 N*m stall, 46 rpm no-load at 12 V), a stand-in servo",
)

_QUAD_LEGS = tuple(f"{leg}_{j}" for leg in ("LF", "RF", "LH", "RH") for j in ("HAA", "HFE", "KFE"))
_QUAD_ARM = tuple(f"joint_{i}" for i in range(1, 7))

_QUAD_HOME = {
    # Isaac Lab ANYMAL_C_CFG init_state: HAA 0, front HFE 0.4 / KFE -0.8, hind HFE -0.4 / KFE 0.8.
    **{f"{leg}_HAA": 0.0 for leg in ("LF", "RF", "LH", "RH")},
    "LF_HFE": 0.4,
    "RF_HFE": 0.4,
    "LH_HFE": -0.4,
    "RH_HFE": -0.4,
    "LF_KFE": -0.8,
    "RF_KFE": -0.8,
    "LH_KFE": 0.8,
    "RH_KFE": 0.8,
    # A folded, retract-like arm pose (elbow folded back over the shoulder, hand ahead of the
    # mount) so that gravity loads on the soft 20/1 PD-held arm stay under 6 N*m.
    "joint_1": 0.0,
    "joint_2": math.radians(-10.0),
    "joint_3": math.radians(-145.0),  # the URDF limit is -2.57 rad (-147 deg)
    "joint_4": 0.0,
    "joint_5": math.radians(-20.0),
    "joint_6": math.radians(90.0),
    "finger_1": 0.6,  # closed around the ball
}

QUADRUPED_ARM = RobotSpec(
    name="quadruped_arm",
    mjcf_file="quadruped_arm.xml",
    body_joints=_QUAD_LEGS,
    arm_joints=_QUAD_ARM,
    hand_joints=("finger_1",),
    home_joint_pos=_QUAD_HOME,
    drives={
        **{j: JointDrive(kp_nm_per_rad=80.0, kd_nms_per_rad=1.0, motor=_ANYDRIVE) for j in _QUAD_LEGS},
        **{
            j: JointDrive(kp_nm_per_rad=20.0, kd_nms_per_rad=1.0, motor=_KINOVA_LARGE)
            for j in ("joint_1", "joint_2", "joint_3")
        },
        **{
            j: JointDrive(kp_nm_per_rad=20.0, kd_nms_per_rad=1.0, motor=_KINOVA_SMALL)
            for j in ("joint_4", "joint_5", "joint_6")
        },
        "finger_1": JointDrive(kp_nm_per_rad=20.0, kd_nms_per_rad=1.0, motor=_GRIPPER_SERVO),
    },
    base_body="base",
    hand_site="hand",
    hand_body="gripper",
    foot_geoms=("LF_foot", "RF_foot", "LH_foot", "RH_foot"),
    throwing_arm_joints=_QUAD_ARM,
    # The trunk rests at 0.50 m; below 0.25 m it is on its belly.
    base_height_range_m=(0.25, 1.0),
    notes="ANYmal C (mujoco_menagerie) + Kinova Gen3 6-DoF (ros_kortex) + KG-3-like gripper; PD 80/1 "
    "legs and 20/1 arm as in the paper.",
)


# --- humanoid ----------------------------------------------------------------------------------

# MIT mini-cheetah actuator (Katz, Di Carlo, Kim, ICRA 2019): 6:1 planetary, 17 N*m peak output
# torque, 40 rad/s no-load output speed at 24 V. The 17 N*m peak is both the stall line's value
# and the torque limit (its current limit), as the paper quotes ~17 N*m.
_CHEETAH = DCMotorParams(
    stall_torque_nm=17.0,
    continuous_torque_nm=17.0,
    no_load_speed_rad_s=40.0,
    source="MIT mini-cheetah actuator, Katz et al. 2019: 17 N*m peak, 40 rad/s no-load (6:1)",
)
_HAND_SERVO = DCMotorParams(
    stall_torque_nm=1.5,
    continuous_torque_nm=1.5,
    no_load_speed_rad_s=6.0,
    source="a hobby-class hand servo (1.5 N*m, 6 rad/s): throwlab choice for Chuck's FinRay hand",
)

_HUM_LEGS = tuple(f"{s}_{j}" for s in ("left", "right") for j in ("hip_pitch", "knee", "ankle_pitch"))
_HUM_LEFT_ARM = ("left_shoulder_pitch", "left_shoulder_roll", "left_elbow")
_HUM_RIGHT_ARM = ("right_shoulder_pitch", "right_shoulder_roll", "right_elbow")

# Crouched home, knees bent to 1.8 rad (103 deg): with thigh and shank of equal length, knee 1.8
# and ankle -0.9 put the hip above the ankle with the feet flat. Under the soft 40/1 PD the knee
# sags by ~0.25 rad and tips the torso back by as much, so the hip target is flexed 0.25 rad more
# (-1.15 instead of -0.9): the settled torso is upright to within ~0.04 rad (see the stand test).
_HUM_HOME = {
    "left_hip_pitch": -1.15,
    "left_knee": 1.8,
    "left_ankle_pitch": -0.9,
    "right_hip_pitch": -1.15,
    "right_knee": 1.8,
    "right_ankle_pitch": -0.9,
    "left_shoulder_pitch": 0.0,
    "left_shoulder_roll": 0.1,
    "left_elbow": -0.2,
    "right_shoulder_pitch": 0.0,
    "right_shoulder_roll": -0.1,
    "right_elbow": -0.2,
    "finger_1": 0.5,  # closed around the ball
}

HUMANOID = RobotSpec(
    name="humanoid",
    mjcf_file="humanoid.xml",
    # The paper's "base" is everything but the throwing arm: both legs and the left arm.
    body_joints=_HUM_LEGS + _HUM_LEFT_ARM,
    arm_joints=_HUM_RIGHT_ARM,
    hand_joints=("finger_1",),
    home_joint_pos=_HUM_HOME,
    drives={
        **{j: JointDrive(kp_nm_per_rad=40.0, kd_nms_per_rad=1.0, motor=_CHEETAH) for j in _HUM_LEGS},
        **{
            j: JointDrive(kp_nm_per_rad=10.0, kd_nms_per_rad=1.0, motor=_CHEETAH)
            for j in _HUM_LEFT_ARM + _HUM_RIGHT_ARM
        },
        "finger_1": JointDrive(kp_nm_per_rad=10.0, kd_nms_per_rad=0.1, motor=_HAND_SERVO),
    },
    base_body="torso",
    hand_site="hand",
    hand_body="right_hand",
    foot_geoms=("left_foot", "right_foot"),
    throwing_arm_joints=_HUM_RIGHT_ARM,
    # The torso origin rests at 0.29 m in the crouch (knees fully bent), 0.66 m with straight legs;
    # below 0.20 m the torso is toppling (a fallen torso lies at ~0.1 m).
    base_height_range_m=(0.20, 1.0),
    notes='"Chuck"-like 12-DoF humanoid, every number documented in humanoid.xml; PD 40/1 legs and '
    "10/1 arms as in the paper.",
)

ROBOTS: dict[str, RobotSpec] = {spec.name: spec for spec in (QUADRUPED_ARM, HUMANOID)}


def get_robot_spec(name: str) -> RobotSpec:
    """The spec registered under ``name``; a clear error for an unknown robot."""
    try:
        return ROBOTS[name]
    except KeyError:
        raise ValueError(f"unknown robot {name!r}; choose one of: {', '.join(ROBOTS)}") from None
