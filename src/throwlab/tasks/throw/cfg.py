"""Typed configuration of the throwing task. Every number carries its unit; bad values fail here.

Variants are built with :func:`dataclasses.replace` (or the presets of ``throwlab.train``), never
by mutating a shared instance. The config is what a run writes to disk: ``to_dict`` /
``from_dict`` round-trip it through JSON.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Literal

from throwlab.config_check import check_r_range, check_unit_interval, check_wait, coerce_fields, name_list, section
from throwlab.robots.specs import ROBOTS, UNRECORDED_ACTUATOR_MODEL, UNRECORDED_HOME_TARGETS, RobotSpec, get_robot_spec
from throwlab.sim import BACKENDS
from throwlab.throw_protocol import ThrowTiming, timing_as_one_record

Task = Literal["distance", "general"]
BodyMode = Literal["full", "arm"]
ThrowEval = Literal["predicted", "simulated"]


MAX_NUM_ENVS = 1 << 20
"""The most envs one ThrowEnv simulates (about a million: more than a GPU's memory holds)."""
MAX_DURATION_S = 60.0
"""The longest of the env's durations (s): an episode is seconds long, a hand's delay a fraction of one."""


@dataclass(frozen=True, kw_only=True)
class RewardWeights:
    """r = λ1 r_throw + λ2 r_stab + λ3 r_roll (paper §III-C); one field per term of
    :data:`~throwlab.tasks.throw.rewards.REWARD_TERMS`, named as the term."""

    throw: float
    """λ1: weight of the once-per-throw r_throw ∈ [0, 1]."""
    stability: float
    """λ2: weight of the sparse r_stab ∈ {0, 1} on the episode's last step."""
    roll: float
    """λ3: weight of r_roll, paid every 50 Hz step."""

    def __post_init__(self) -> None:
        for name in (f.name for f in dataclasses.fields(self)):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"reward weight {name} must be finite and >= 0, got {value}")


def default_reward_weights(robot: str) -> RewardWeights:
    """The paper's weights: quadruped λ = (1, 0.1, 0); humanoid from its top tuning trial.

    The humanoid's tuned parameters are shares of a scaled total (stability 2 %, roll 17 %,
    reward scale 2.54, paper Table III), so λ = 2.54 · (1 − 0.02 − 0.17, 0.02, 0.17).
    """
    if robot == "humanoid":
        scale, stab, roll = 2.54, 0.02, 0.17
        return RewardWeights(throw=scale * (1 - stab - roll), stability=scale * stab, roll=scale * roll)
    return RewardWeights(throw=1.0, stability=0.1, roll=0.0)


@dataclass(frozen=True, kw_only=True)
class DomainRandomizationCfg:
    """The paper's Table II. Uniform ranges are ± half-widths around zero (or the nominal)."""

    enabled: bool = True
    """Off for evaluation of the nominal system (every entry below is then ignored)."""
    throwing_arm_init_rad: float = 0.3
    """Initial offset of each throwing-arm joint from its rest position, U(±·) (rad)."""
    other_joint_init_rad: float = 0.025
    """Initial offset of every other actuated joint, U(±·) (rad)."""
    base_lin_vel_noise_mps: float = 0.05
    """Observation noise on the IMU's base linear velocity, U(±·) (m/s)."""
    joint_pos_noise_rad: float = 0.01
    """Observation noise on joint positions, U(±·) (rad)."""
    joint_vel_noise_rad_s: float = 0.05
    """Observation noise on joint velocities, U(±·) (rad/s)."""
    base_mass_kg: float = 0.5
    """Base mass offset per env, drawn once when the env is built, U(±·) (kg)."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name != "enabled" and not (math.isfinite(value) and value >= 0):
                raise ValueError(f"domain randomisation {f.name} must be finite and >= 0, got {value}")


Range = tuple[float, float]


@dataclass(frozen=True, kw_only=True)
class RobotVariationCfg:
    """How the simulated robot differs from its model: each field a range (low, high) drawn
    uniformly once per env when the env is built (as Isaac Lab's and legged_gym's start-up events
    do, so that the batch spans it); (v, v) is the fixed value v. The defaults are the model itself.

    Training draws them to make a policy robust (randomisation, beyond the paper's Table II);
    ``throwlab eval --perturb`` fixes one to measure a policy's robustness (``docs/robustness.md``).
    Unlike :class:`DomainRandomizationCfg` they stay on with ``enabled=False``: they are the robot.
    Magnitudes (the latencies, the CoM offset, the IMU tilt, the encoder offsets) are drawn with a
    random sign or direction.
    """

    obs_latency_s: Range = (0.0, 0.0)
    """Sensor latency (s): the policy observes its measured terms (IMU, joint encoders and what is
    computed from them; not the command, its own previous action or the release flags) as they
    were this long ago. Rounded to the physics step (5 ms)."""
    action_latency_s: Range = (0.0, 0.0)
    """Actuation latency (s): each joint target reaches the drives this long after the policy sent it
    (the release command is not delayed: the hand's opening delay models the gripper end to end).
    Rounded to the physics step (5 ms)."""
    kp_scale: Range = (1.0, 1.0)
    """Factor on every drive's position gain kp."""
    kd_scale: Range = (1.0, 1.0)
    """Factor on every drive's velocity gain kd."""
    torque_scale: Range = (1.0, 1.0)
    """Factor on every drive's torque limit τc (a DC motor's torque-speed line unchanged)."""
    friction_scale: Range = (1.0, 1.0)
    """Factor on the sliding friction of the floor and the robot's geoms."""
    link_mass_scale: Range = (1.0, 1.0)
    """Factor on every robot body's mass and inertia (the base's mass randomisation adds to it)."""
    base_com_offset_m: Range = (0.0, 0.0)
    """Offset (m) of the base's centre of mass along each of its axes, a random sign per axis."""
    imu_tilt_rad: Range = (0.0, 0.0)
    """Misalignment (rad) of the IMU: its readings (base velocity, roll) rotated by this angle about a
    horizontal axis of random direction."""
    encoder_offset_rad: Range = (0.0, 0.0)
    """Offset (rad) of each joint encoder's reading, a random sign per joint."""
    ball_mass_scale: Range = (1.0, 1.0)
    """Factor on the ball's mass."""
    ball_radius_scale: Range = (1.0, 1.0)
    """Factor on the ball's radius."""
    nominal_share: float = 0.0
    """Share in [0, 1) of the envs whose robot is the model itself, every field at its nominal
    value (drawn per env after the ranges, so the other envs' draws stay as they are): a
    training batch that keeps the model, and the robots close to it, in view."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.nominal_share) and 0.0 <= self.nominal_share < 1.0):
            raise ValueError(f"robot variation nominal_share must be in [0, 1), got {self.nominal_share}")
        for name in VARIATION_RANGE_FIELDS:
            lo, hi = (float(x) for x in getattr(self, name))
            nonneg = name.endswith(("_s", "_m", "_rad"))
            if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi and (lo >= 0 if nonneg else lo > 0)):
                need = ">= 0" if nonneg else "> 0"
                raise ValueError(
                    f"robot variation {name} must be a finite range (low, high) with {need} <= low <= high, "
                    f"got {getattr(self, name)}"
                )
        for name in ("obs_latency_s", "action_latency_s"):
            if getattr(self, name)[1] > 0.2:
                raise ValueError(f"robot variation {name} must be at most 0.2 s, got {getattr(self, name)}")
        for name in (
            "kp_scale",
            "kd_scale",
            "torque_scale",
            "friction_scale",
            "link_mass_scale",
            "ball_mass_scale",
            "ball_radius_scale",
        ):
            if getattr(self, name)[1] > 10:
                raise ValueError(f"robot variation {name} must be at most 10, got {getattr(self, name)}")
        for name, limit in (("base_com_offset_m", 0.2), ("imu_tilt_rad", 0.5), ("encoder_offset_rad", 0.5)):
            if getattr(self, name)[1] > limit:
                raise ValueError(f"robot variation {name} must be at most {limit:g}, got {getattr(self, name)}")

    @property
    def is_nominal(self) -> bool:
        """Every range at the model's own value (whatever the nominal share: every env is the model)."""
        nominal = RobotVariationCfg()
        return all(getattr(self, name) == getattr(nominal, name) for name in VARIATION_RANGE_FIELDS)


VARIATION_RANGE_FIELDS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(RobotVariationCfg) if f.name != "nominal_share"
)
"""The :class:`RobotVariationCfg` fields that are ranges (what a perturbation fixes), all but the nominal share."""


@dataclass(frozen=True, kw_only=True)
class ThrowEnvCfg:
    """Configuration of :class:`throwlab.tasks.throw.ThrowEnv`."""

    robot: str = "quadruped_arm"
    """Robot (``quadruped_arm`` | ``humanoid``)."""
    actuator_model: str | None = None
    """The robot's actuator model (:data:`throwlab.robots.specs.ACTUATOR_MODELS`: ``paper``, or the
    quadruped's ``gen3-rated``); None: the robot's default, ``paper``. Recorded resolved."""
    home_targets: str | None = None
    """How the home pose is held (:data:`throwlab.robots.specs.HOME_TARGETS`): ``pose`` (its joint
    angles are the PD targets) or ``standing`` (targets that hold it with vertical foot forces); the
    zero action and the deploy runtime's hold are these targets. None: the robot's default (the
    quadruped's ``standing``, the humanoid's ``pose``). Recorded resolved; files that predate it read ``pose``."""
    task: Task = "distance"
    """``distance``: targets on the ground straight ahead (θ̃ = φ = 0); ``general``: anywhere in the
    hemisphere, θ̃ ∈ ``theta_tilde_range``, φ ∈ ``phi_range_rad``."""
    body_mode: BodyMode = "full"
    """``full``: the policy drives body and arm; ``arm``: only the throwing arm (body joints hold home)."""
    num_envs: int = 512
    """Parallel simulations."""
    seed: int = 0
    """Seeds the env's one random generator (targets, randomisation, noise)."""
    num_threads: int = 0
    """Physics worker threads (0: all CPUs)."""
    sim_backend: str = "mujoco_cpu"
    """Physics backend (:data:`throwlab.sim.BACKENDS`): ``mujoco_cpu`` or ``mujoco_warp`` (GPU)."""
    sim_device: str | None = None
    """Device of the simulation and of the env's tensors (None: the backend's default, ``cpu``
    for mujoco_cpu, ``cuda`` for mujoco_warp)."""

    target_r_range_m: tuple[float, float] = (4.0, 4.0)
    """Initial range (m) of the target distance r, sampled uniformly; the curriculum moves it."""
    theta_tilde_range: tuple[float, float] = (0.0, 1.0)
    """General task: range of θ̃ = cos(polar angle); 0 is the ground plane, 1 straight up."""
    phi_range_rad: tuple[float, float] = (0.0, 2 * math.pi)
    """General task: range of the azimuth φ (rad), 0 straight ahead, towards +y (left)."""

    timing: ThrowTiming = field(default_factory=ThrowTiming)
    """The throw's timing (:class:`throwlab.throw_protocol.ThrowTiming`): the control period, the
    release threshold, the hand's opening delay and its jitter (drawn with the domain randomisation
    only), the minimum release time, when actions are zeroed. The deploy contract carries the same
    record."""
    episode_length_s: float = 5.0
    """Time limit (s). An episode ends earlier once the throw is scored and the stability wait has
    passed, or when the robot falls."""
    action_scale_arm_rad: float = 0.5
    """Joint-target offset (rad) from home per unit of an arm action."""
    action_scale_body_rad: float = 0.25
    """Joint-target offset (rad) from home per unit of a body action (before the body-action scale)."""
    flight_start_distance_m: float = 0.25
    """The flight (and the throw's score) starts once the ball is this far (m) from the hand."""
    throw_eval: ThrowEval = "predicted"
    """``predicted``: E from projectile equations as soon as the flight starts (the paper's method);
    ``simulated``: E measured along the simulated flight until the ball reaches the ground."""
    drag_per_m: float = 0.0
    """Newtonian drag k (1/m) of the predicted flight, acceleration −k|v|v (0: no drag). The
    privileged observation always uses the drag-free closed form (integration every step is slow)."""
    drag_dt_s: float = 0.02
    """RK4 step (s) of the drag model."""

    rewards: RewardWeights | None = None
    """Reward weights; None: the robot's paper defaults (:func:`default_reward_weights`)."""
    roll_reward_every_step: bool = True
    """Pay r_roll every step (the paper's humanoid); its weight decides whether it matters."""
    roll_reward_dt_scaled: bool = True
    """Pay λ3 · r_roll · dt per step (Isaac Lab's reward manager scales every term by the step dt),
    so the per-step term is a rate per second while the once-paid r_throw and r_stab are paid in
    full. Unscaled, 250 steps of r_roll (≤ 0.081 each) outweigh the one throw and a policy can
    earn more by standing than by throwing."""
    terminate_on_fall: bool = True
    """End the episode when a non-foot link touches the ground or the base height leaves range."""
    base_height_range_m: tuple[float, float] | None = None
    """Base heights (m) counted as standing; None: the robot's spec."""
    max_base_tilt_rad: float | None = None
    """Also a fall: the base tilting beyond this angle (rad) between its z axis and up, the limit
    beyond which the deploy runtime holds the home pose (``SafetyCfg.max_tilt_rad``); None: the
    paper's fall test (contact and height only)."""
    max_joint_overshoot_rad: float | None = None
    """Also a fall: a body or arm joint beyond its range by more than this (rad), the margin beyond
    which the deploy runtime holds the home pose (``SafetyCfg.joint_limit_margin_rad``, 0.1 rad).
    MuJoCo's limits are soft, so a fast swing carries a joint past its range where a real arm meets
    its end stop. The hand's joints, which the release drives onto their limit, are not checked.
    None: off (the paper)."""

    observe_ball_released: bool = True
    """Policy observes the ball-released flag (paper: on; a tuned switch)."""
    observe_displacement: bool = True
    """Policy observes the privileged displacement E if released now (paper: on, faded to noise)."""
    observe_body_roll: bool = False
    """Policy observes the base roll angle (rad) (paper: off; a tuned switch)."""
    observe_foot_pitch: bool = False
    """Policy observes each foot's pitch in the world frame (rad), RobotSpec.foot_geoms order
    (paper: "global foot pitch", off; a tuned switch)."""

    observe_release_guidance: bool = False
    """Policy observes the ballistic guidance Δv (m/s), the release-velocity error of the held ball
    in the command frame (beyond the paper: :func:`~throwlab.tasks.throw.observations.release_velocity_error_c`)."""
    observe_release_guidance_target_frame: bool = False
    """Policy observes the same Δv (m/s) in the throw's target frame: along the target's azimuth,
    to its left, up (:func:`~throwlab.tasks.throw.observations.release_velocity_error_t`), so its
    second entry is the sideways miss whatever the direction of the throw."""
    observe_release_delay: bool = False
    """Policy observes the hand's opening delay (s) of the episode: ``release_delay_s`` plus the
    randomisation's jitter of it (beyond the paper). A gripper's delay is measured once on the real
    robot, so a policy trained over a range of delays can be told its gripper's and throw for it;
    docs/evaluation.md, "The hand's opening time"."""
    observe_latency: bool = False
    """Policy observes its robot's latencies (s): the sensor latency (the age of the readings it is
    given) and the actuation latency (command to drives), each its env's draw of
    ``robot_variation`` in whole physics steps (beyond the paper). Both are measured once on a real
    robot (the runtime reads the first from each reading's age), so a policy trained over a range
    of latencies throws for the one it is told instead of for their average; docs/robustness.md."""
    observe_action_history: bool = False
    """Policy observes the actions it sent 2 to 4 control steps ago
    (:data:`~throwlab.obs_terms.ACTION_HISTORY_STEPS`, newest first, zero at an episode's start;
    beyond the paper). Under a latency the readings are old and the actions sent since have not
    yet shown in them: with ``prev_action`` these are the rest of what a delayed robot's state is
    made of. The controller's own, so the deploy runtime keeps them as the env does."""
    observe_joint_history: bool = False
    """Policy observes the joint positions and velocities it observed at its 3 previous control
    steps (:data:`~throwlab.obs_terms.JOINT_HISTORY_STEPS`, newest first, as observed; beyond the
    paper). With the action history, how the joints answered the targets it sent: a robot whose
    drives are softer or links heavier than the model's answers later, so a policy trained over
    their range can tell which robot it is on instead of throwing for their average. The
    controller's own memory, so the deploy runtime keeps it as the env does."""
    compensate_latency: bool = False
    """Latency compensation (beyond the paper): the policy is given its readings (the IMU, the
    joints and what is computed from them: :data:`~throwlab.obs_terms.EXTRAPOLATED_TERMS`)
    extrapolated to when its action will reach the drives, x̂ = x + (a / Δ)(x − x₋), where x₋ is
    the previous control step's reading, Δ the time between the two (a control period) and a the
    reading's age plus the actuation latency; and the ball's leaving is held ⌈actuation latency /
    control period⌉ control steps beyond the hand's delay, in step with an arm whose targets
    arrive that late. Each env's own latencies (``robot_variation``'s draw); the deploy runtime
    does the same with its robot's (the readings' ``age_s`` and stamps, the actuation latency it is
    given). On an exact robot it changes nothing; docs/robustness.md."""
    observe_robot_physics: bool = False
    """Policy (and critic) observe the robot's physics departures from its model as drawn by
    ``robot_variation``: the gain, torque-limit, friction, link-mass and ball-mass factors − 1 and
    the base's CoM offset (m). Privileged, only a simulator knows them: a policy trained with it is
    a teacher, a measure of what knowing the robot is worth, and cannot be exported
    (docs/robustness.md)."""

    body_action_scale: float = 1.0
    """Initial factor in [0, 1] on body actions (the quadruped curriculum ramps it 0 → 1); arm-only
    mode has no body actions, so it is ignored there."""
    stability_wait_s: float = 0.0
    """Initial time (s) the robot must stay up after release for r_stab (curriculum: 0 → 2 s)."""
    privileged_noise_blend: float = 0.0
    """Initial share in [0, 1] of envs whose displacement observation is replaced by noise."""
    domain_randomization: DomainRandomizationCfg = field(default_factory=DomainRandomizationCfg)
    """The paper's Table II."""
    robot_variation: RobotVariationCfg = field(default_factory=RobotVariationCfg)
    """How the simulated robot differs from its model (latency, gains, friction, masses, sensors);
    the model itself by default."""

    @property
    def control_dt_s(self) -> float:
        """The control period (s), ``timing.control_dt_s``."""
        return self.timing.control_dt_s

    @property
    def run_timing(self) -> ThrowTiming:
        """The timing an env of this config runs (and an export's contract records): ``timing``, its
        opening delay's jitter only where the domain randomisation is on."""
        return self.timing if self.domain_randomization.enabled else self.timing.without_jitter()

    def __post_init__(self) -> None:
        if self.robot not in ROBOTS:
            raise ValueError(f"unknown robot {self.robot!r}; choose one of: {', '.join(ROBOTS)}")
        # A one-line error for a model the robot lacks or home targets its feet cannot have.
        get_robot_spec(self.robot, self.actuator_model, self.home_targets)
        if self.task not in ("distance", "general"):
            raise ValueError(f"unknown task {self.task!r}; choose 'distance' or 'general'")
        if self.body_mode not in ("full", "arm"):
            raise ValueError(f"unknown body_mode {self.body_mode!r}; choose 'full' or 'arm'")
        if self.throw_eval not in ("predicted", "simulated"):
            raise ValueError(f"unknown throw_eval {self.throw_eval!r}; choose 'predicted' or 'simulated'")
        if self.sim_backend not in BACKENDS:
            raise ValueError(f"unknown sim_backend {self.sim_backend!r}; choose one of: {', '.join(BACKENDS)}")
        if not 1 <= self.num_envs <= MAX_NUM_ENVS:
            raise ValueError(f"num_envs must be 1-{MAX_NUM_ENVS:,}, got {self.num_envs:,}")
        check_r_range(self.target_r_range_m)
        lo, hi = self.theta_tilde_range
        if not (0.0 <= lo <= hi <= 1.0):
            raise ValueError(f"theta_tilde_range must lie in [0, 1] with low <= high, got {self.theta_tilde_range}")
        lo, hi = self.phi_range_rad
        if not (0.0 <= lo <= hi <= 2 * math.pi + 1e-9):
            raise ValueError(f"phi_range_rad must lie in [0, 2π] with low <= high, got {self.phi_range_rad}")
        if not isinstance(self.timing, ThrowTiming):
            raise ValueError(f"timing must be a ThrowTiming, got {type(self.timing).__name__}")
        positive = ("episode_length_s", "action_scale_arm_rad", "action_scale_body_rad", "drag_dt_s")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("flight_start_distance_m", "drag_per_m"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if not self.episode_length_s <= MAX_DURATION_S:
            raise ValueError(f"episode_length_s must be at most {MAX_DURATION_S:g} s, got {self.episode_length_s:g}")
        check_unit_interval("body_action_scale", self.body_action_scale)
        check_unit_interval("privileged_noise_blend", self.privileged_noise_blend)
        check_wait(self.stability_wait_s)
        if self.max_base_tilt_rad is not None and not (0 < self.max_base_tilt_rad <= math.pi):
            raise ValueError(f"max_base_tilt_rad must be in (0, pi] rad or None, got {self.max_base_tilt_rad}")
        if self.max_joint_overshoot_rad is not None and not (0 <= self.max_joint_overshoot_rad < math.inf):
            raise ValueError(
                f"max_joint_overshoot_rad must be a finite angle >= 0 rad or None, got {self.max_joint_overshoot_rad}"
            )
        if self.base_height_range_m is not None and not (
            0 <= self.base_height_range_m[0] < self.base_height_range_m[1]
        ):
            raise ValueError(
                f"base_height_range_m must be (low, high) with 0 <= low < high, got {self.base_height_range_m}"
            )

    @property
    def resolved_rewards(self) -> RewardWeights:
        return self.rewards if self.rewards is not None else default_reward_weights(self.robot)

    @property
    def resolved_actuator_model(self) -> str:
        return self.robot_spec.actuator_model

    @property
    def robot_spec(self) -> RobotSpec:
        """The robot this config simulates: its actuator model and home targets resolved."""
        return get_robot_spec(self.robot, self.actuator_model, self.home_targets)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict with the defaults that depend on the robot filled in."""
        spec = self.robot_spec
        resolved = dataclasses.replace(
            self, rewards=self.resolved_rewards, actuator_model=spec.actuator_model, home_targets=spec.home_targets
        )
        return dataclasses.asdict(resolved)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ThrowEnvCfg:
        """Inverse of :meth:`to_dict`; unknown keys are an error (a typo must not pass silently)."""
        if not isinstance(data, dict):
            raise ValueError(f"an env config must be a JSON object, got {type(data).__name__}")
        data = _timing_as_one_record(dict(data))
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known, key=str)
        if unknown:
            raise ValueError(f"unknown ThrowEnvCfg keys: {name_list(unknown)}")
        if "actuator_model" not in data:
            data["actuator_model"] = unrecorded_actuator_model(str(data.get("robot", "quadruped_arm")))
        data.setdefault("home_targets", UNRECORDED_HOME_TARGETS)
        data = coerce_fields(cls, data, "env.")
        data["timing"] = ThrowTiming.from_dict(data.get("timing", {}), "env.timing")
        for key, sub in (
            ("rewards", RewardWeights),
            ("domain_randomization", DomainRandomizationCfg),
            ("robot_variation", RobotVariationCfg),
        ):
            if data.get(key) is not None:
                part = section(data, key, "env.")
                unknown = sorted(set(part) - {f.name for f in dataclasses.fields(sub)}, key=str)
                if unknown:
                    raise ValueError(f"unknown env.{key} keys: {name_list(unknown)}")
                data[key] = sub(**coerce_fields(sub, part, f"env.{key}."))
        return cls(**data)


def _timing_as_one_record(data: dict[str, Any]) -> dict[str, Any]:
    """An env config's dict with the throw's timing in ``timing``
    (:func:`throwlab.throw_protocol.timing_as_one_record`): a file written before it was one record
    has its fields flat, the opening delay's jitter in ``domain_randomization``."""
    dr = data.get("domain_randomization")
    if isinstance(dr, dict) and "release_delay_jitter_s" in dr:
        dr = dict(dr)
        data = {**data, "release_delay_jitter_s": dr.pop("release_delay_jitter_s"), "domain_randomization": dr}
    return timing_as_one_record(data, "env config", "env.timing")


def unrecorded_actuator_model(robot: str) -> str:
    """The actuator model of a file written before models were recorded, or a one-line error."""
    get_robot_spec(robot)
    model = UNRECORDED_ACTUATOR_MODEL[robot]
    if model is None:
        raise ValueError(
            f"this {robot} file (run config, policy or export) predates recorded actuator models: it was trained with throwlab's "
            "retired 10 / 12 rad/s Kinova arm, which no simulator here runs any more; retrain it "
            "(the default arm is now 'paper', the paper's torque-limited arm); a config written by hand: give its env "
            'section an "actuator_model" ("paper")'
        )
    return model
