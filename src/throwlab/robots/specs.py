"""Robot specifications: joint groups, home pose, PD gains and actuator models per robot.

A :class:`RobotSpec` is the single source of the numbers that the MJCF files leave out: the
loader (:mod:`throwlab.robots.loader`) adds one native MuJoCo actuator per entry of
``actuated_joints`` from these numbers and a ``home`` keyframe from ``home_joint_pos``.

Each robot has named **actuator models** (:data:`ACTUATOR_MODELS`): the PD gains and motor of
every joint, one declaration per model. ``paper`` — the default — is what the paper's Isaac Lab
setup simulated; the quadruped also has ``gen3-rated``, its arm at the real Kinova Gen3's rated
joint speeds. A spec carries the name of its model (:attr:`RobotSpec.actuator_model`), and
:func:`get_robot_spec` builds the spec of any registered (robot, model) pair. The fidelity
review of every actuator — the paper's setup, ours, the sources and where they differ — is in
``docs/actuators.md``.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import sys
from dataclasses import dataclass, field
from importlib import resources


@dataclass(frozen=True, kw_only=True)
class DCMotorParams:
    """Isaac Lab ``DCMotor`` parameters of one joint, at the joint (after the gearbox).

    ``no_load_speed_rad_s = inf`` with ``stall_torque_nm = continuous_torque_nm`` is the
    torque-limited drive of an Isaac Lab ``ImplicitActuator``: the DC motor's torque-speed lines
    τs(±1 − q̇/ω0) become ±τs, so τ = clip(τ_pd, ±τc) at every speed (no speed cap).
    """

    stall_torque_nm: float
    """Stall torque tau_s (N*m): the torque-speed line's value at zero speed."""
    continuous_torque_nm: float
    """Continuous torque limit tau_c (N*m) ("effort_limit" in Isaac Lab)."""
    no_load_speed_rad_s: float
    """No-load speed omega_0 (rad/s): the torque-speed line's zero ("velocity_limit"); ``inf``: no
    torque-speed line, the torque is clipped at ±tau_c whatever the speed."""
    source: str
    """Where the numbers come from."""

    def __post_init__(self) -> None:
        values = (self.stall_torque_nm, self.continuous_torque_nm, self.no_load_speed_rad_s)
        if not (min(values) > 0 and math.isfinite(self.stall_torque_nm) and math.isfinite(self.continuous_torque_nm)):
            raise ValueError(f"DC motor torques must be finite and > 0 and the no-load speed > 0, got {self}")
        if not self.speed_capped and self.stall_torque_nm != self.continuous_torque_nm:
            raise ValueError(
                f"a torque-limited drive (no_load_speed_rad_s=inf) needs stall = continuous torque, got {self}"
            )

    @property
    def speed_capped(self) -> bool:
        """False for a torque-limited drive (``no_load_speed_rad_s = inf``)."""
        return math.isfinite(self.no_load_speed_rad_s)


@dataclass(frozen=True, kw_only=True)
class JointDrive:
    """PD gains and motor of one actuated joint."""

    kp_nm_per_rad: float
    """Position gain (N*m/rad)."""
    kd_nms_per_rad: float
    """Velocity gain (N*m*s/rad)."""
    motor: DCMotorParams


@dataclass(frozen=True, kw_only=True)
class ActuatorModel:
    """One named way of simulating every actuated joint of a robot."""

    name: str
    """Registry name, recorded in runs, policy files and exports (e.g. ``paper``)."""
    description: str
    """What it models, in one sentence."""
    drives: dict[str, JointDrive]
    """PD gains and motor of every actuated joint."""


HOME_TARGETS = ("pose", "standing")
"""How a robot's home pose is held: ``pose`` (its joint angles as PD targets: zero torque at the
pose, so the legs' load is carried by the floor's friction) or ``standing`` (targets that hold the
pose with vertical foot forces, :func:`throwlab.robots.loader.standing_targets`)."""

UNRECORDED_HOME_TARGETS = "pose"
"""The home targets of a run, policy file or export written before they were recorded."""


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
    """The home pose (rad), for every actuated joint: the PD targets with ``home_targets="pose"``."""
    home_targets: str = "pose"
    """How the home pose is held (:data:`HOME_TARGETS`): ``pose``, its joint angles are the PD
    targets; ``standing``, the targets hold the home pose itself with every foot's force vertical
    (the loader adds τ/kp to the body joints' angles), so standing needs no friction."""
    drives: dict[str, JointDrive]
    """PD gains and DC motor of every actuated joint (those of ``actuator_model``)."""
    actuator_model: str
    """Name of the actuator model ``drives`` come from (:data:`ACTUATOR_MODELS`)."""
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
        if self.home_targets not in HOME_TARGETS:
            raise ValueError(
                f"unknown home targets {self.home_targets!r} for {self.name}; choose one of: {', '.join(HOME_TARGETS)}"
            )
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
# The paper's arm: Isaac Lab's Kinova Gen3 asset drives it with an ImplicitActuatorCfg (effort
# limits 39 / 9 N*m, the URDF's) and Isaac Lab does not apply velocity_limit to implicit actuators
# in simulation (isaaclab/actuators/actuator_pd.py; IsaacLab #1284, PRs #1873 and #2952), so the
# simulated arm was limited by its 20/1 PD gains and its torque limits alone.
_KINOVA_LARGE_PAPER = DCMotorParams(
    stall_torque_nm=39.0,
    continuous_torque_nm=39.0,
    no_load_speed_rad_s=math.inf,
    source="Isaac Lab KINOVA_GEN3 ImplicitActuatorCfg: effort 39 N*m (ros_kortex Gen3 6-DoF URDF), no speed cap",
)
_KINOVA_SMALL_PAPER = DCMotorParams(
    stall_torque_nm=9.0,
    continuous_torque_nm=9.0,
    no_load_speed_rad_s=math.inf,
    source="Isaac Lab KINOVA_GEN3 ImplicitActuatorCfg: effort 9 N*m (ros_kortex Gen3 6-DoF URDF), no speed cap",
)
# The real Gen3's rated joint speeds, 80 / 70 deg/s = 1.3963 / 1.2217 rad/s (ros2_kortex
# gen3_macro.xacro velocity limits), as the no-load speed of a DC-motor line through the URDF's
# efforts: the drive gives its full effort at rest and none at the rated speed, which it cannot
# exceed. A conservative model of a speed-limited arm (the real controller holds full torque closer
# to its limit); it caps the hand near 1.5 m/s, so not even the paper's 3 m throw is possible.
_KINOVA_LARGE_RATED = DCMotorParams(
    stall_torque_nm=39.0,
    continuous_torque_nm=39.0,
    no_load_speed_rad_s=math.radians(80.0),
    source="torque: ros_kortex Gen3 6-DoF URDF effort 39 N*m; speed: ros2_kortex gen3_macro.xacro 80 deg/s",
)
_KINOVA_SMALL_RATED = DCMotorParams(
    stall_torque_nm=9.0,
    continuous_torque_nm=9.0,
    no_load_speed_rad_s=math.radians(70.0),
    source="torque: ros_kortex Gen3 6-DoF URDF effort 9 N*m; speed: ros2_kortex gen3_macro.xacro 70 deg/s",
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


def _quadruped_drives(kinova_large: DCMotorParams, kinova_small: DCMotorParams) -> dict[str, JointDrive]:
    """PD 80/1 legs (ANYdrive DC motors), 20/1 arm (the given Kinova drives), gripper servo."""
    return {
        **{j: JointDrive(kp_nm_per_rad=80.0, kd_nms_per_rad=1.0, motor=_ANYDRIVE) for j in _QUAD_LEGS},
        **{
            j: JointDrive(kp_nm_per_rad=20.0, kd_nms_per_rad=1.0, motor=kinova_large)
            for j in ("joint_1", "joint_2", "joint_3")
        },
        **{
            j: JointDrive(kp_nm_per_rad=20.0, kd_nms_per_rad=1.0, motor=kinova_small)
            for j in ("joint_4", "joint_5", "joint_6")
        },
        "finger_1": JointDrive(kp_nm_per_rad=20.0, kd_nms_per_rad=1.0, motor=_GRIPPER_SERVO),
    }


_QUAD_MODELS = (
    ActuatorModel(
        name="paper",
        description="the paper's Isaac Lab setup: ANYdrive DC-motor legs, a torque-limited arm (39 / 9 N*m, "
        "no speed cap, Isaac Lab's implicit actuator)",
        drives=_quadruped_drives(_KINOVA_LARGE_PAPER, _KINOVA_SMALL_PAPER),
    ),
    ActuatorModel(
        name="gen3-rated",
        description="the real Kinova Gen3's rated joint speeds (1.40 / 1.22 rad/s) as DC-motor no-load speeds",
        drives=_quadruped_drives(_KINOVA_LARGE_RATED, _KINOVA_SMALL_RATED),
    ),
)

QUADRUPED_ARM = RobotSpec(
    name="quadruped_arm",
    mjcf_file="quadruped_arm.xml",
    body_joints=_QUAD_LEGS,
    arm_joints=_QUAD_ARM,
    hand_joints=("finger_1",),
    home_joint_pos=_QUAD_HOME,
    # Held with its PD targets at the pose, the soft 80 N*m/rad legs carry the trunk's weight only
    # through the floor's friction (the feet stand 0.2 m outboard of the HAA axes): the model did
    # the splits on a floor 20 % less grippy than the simulator's. A real robot's stand holds its
    # legs' load; "standing" targets do (docs/robustness.md, "Can the model stand at all?").
    home_targets="standing",
    drives=_QUAD_MODELS[0].drives,
    actuator_model=_QUAD_MODELS[0].name,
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

_HUM_MODELS = (
    ActuatorModel(
        name="paper",
        description="the paper's setup: mini-cheetah DC motors (Isaac Lab DCMotor), PD 40/1 legs and 10/1 arms",
        drives={
            **{j: JointDrive(kp_nm_per_rad=40.0, kd_nms_per_rad=1.0, motor=_CHEETAH) for j in _HUM_LEGS},
            **{
                j: JointDrive(kp_nm_per_rad=10.0, kd_nms_per_rad=1.0, motor=_CHEETAH)
                for j in _HUM_LEFT_ARM + _HUM_RIGHT_ARM
            },
            "finger_1": JointDrive(kp_nm_per_rad=10.0, kd_nms_per_rad=0.1, motor=_HAND_SERVO),
        },
    ),
)

HUMANOID = RobotSpec(
    name="humanoid",
    mjcf_file="humanoid.xml",
    # The paper's "base" is everything but the throwing arm: both legs and the left arm.
    body_joints=_HUM_LEGS + _HUM_LEFT_ARM,
    arm_joints=_HUM_RIGHT_ARM,
    hand_joints=("finger_1",),
    home_joint_pos=_HUM_HOME,
    drives=_HUM_MODELS[0].drives,
    actuator_model=_HUM_MODELS[0].name,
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
"""Every robot with its default actuator model (``paper``)."""

ACTUATOR_MODELS: dict[str, dict[str, ActuatorModel]] = {
    "quadruped_arm": {m.name: m for m in _QUAD_MODELS},
    "humanoid": {m.name: m for m in _HUM_MODELS},
}
"""Per robot, its actuator models by name; the first is the default."""

UNRECORDED_ACTUATOR_MODEL: dict[str, str | None] = {"quadruped_arm": None, "humanoid": "paper"}
"""The model of a run, policy file or export written before actuator models were recorded: the
humanoid's drives never changed (``paper``); the quadruped's arm then had 10 / 12 rad/s no-load
speeds, a throwlab choice that modelled no real or simulated arm and was retired (None)."""


def get_robot_spec(name: str, actuator_model: str | None = None, home_targets: str | None = None) -> RobotSpec:
    """The spec registered under ``name`` with the named actuator model and home targets (None:
    the robot's defaults).

    A clear one-line error for an unknown robot, a model the robot does not have, or unknown home targets.
    """
    try:
        spec = ROBOTS[name]
    except KeyError:
        raise ValueError(f"unknown robot {name!r}; choose one of: {', '.join(ROBOTS)}") from None
    model = spec.actuator_model if actuator_model is None else actuator_model
    targets = spec.home_targets if home_targets is None else home_targets
    if (model, targets) == (spec.actuator_model, spec.home_targets):
        return spec
    return _variant(name, model, targets)


@functools.cache
def _variant(name: str, actuator_model: str, home_targets: str) -> RobotSpec:
    models = ACTUATOR_MODELS[name]
    if actuator_model not in models:
        raise ValueError(f"unknown actuator model {actuator_model!r} for {name}; choose one of: {', '.join(models)}")
    model = models[actuator_model]
    return dataclasses.replace(ROBOTS[name], drives=model.drives, actuator_model=model.name, home_targets=home_targets)


def check_actuator_model(trained: str, simulated: str, *, what: str, allow_mismatch: bool = False) -> None:
    """Refuse to run something made for one actuator model on another (unless explicitly allowed).

    ``trained``: the model a policy (or env config) was made for; ``simulated``: the simulator's or
    robot's. A mismatch is a different robot, so it is never silent: a one-line error, or with
    ``allow_mismatch`` a one-line warning on stderr.
    """
    if trained == simulated:
        return
    message = (
        f"{what} was made for the actuator model {trained!r} but would run on {simulated!r}; that is a different robot"
    )
    if not allow_mismatch:
        raise ValueError(f"{message} (pass --allow-actuator-mismatch to do it anyway)")
    print(f"warning: {message}", file=sys.stderr)
