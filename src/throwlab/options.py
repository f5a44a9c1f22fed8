"""The options a user picks when starting a training run (``throwlab train``'s and ``throwlab bench
train``'s flags).

Light on purpose (no torch, no MuJoCo): the CLI builds its ``train`` and ``bench train`` commands
from :class:`TrainOptions` and :class:`BenchTrainOptions` before anything heavy is imported;
:func:`throwlab.presets.resolve_train_cfg` turns the first into a :class:`~throwlab.train.TrainCfg`,
:func:`throwlab.bench_train.bench_train_options` runs the second.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal

from tyro.conf import arg

RobotName = Literal["quadruped_arm", "humanoid"]
"""The registered robots, as a type the CLI parses."""


@dataclass(kw_only=True)
class TrainOptions:
    """What a user chooses when starting a run: a preset (or a config file) and overrides of it."""

    preset: str = "quadruped_arm-distance-full"
    """ROBOT-TASK-MODE: quadruped_arm|humanoid - distance|general - full|arm."""
    distance_m: Annotated[float | None, arg(aliases=("--distance",))] = None
    """Distance task: the (maximum) target distance in m (default 4)."""
    num_envs: int | None = None
    """Parallel envs (default 512 on the CPU; 4096 with --paper; with --config, the config's own)."""
    max_iterations: int | None = None
    """PPO iterations (default 200, the quadruped's throws of 20 m or more 500; 1500 with --paper)."""
    seed: int | None = None
    """Seed of the env, the networks and the targets (default 0; with --config, the config's own)."""
    paper: bool = False
    """The paper's GPU-scale settings (4096 envs, 1500 iterations) instead of the CPU preset."""
    gru: bool = False
    """GRU actor and critic instead of MLPs."""
    quick: bool = False
    """A short run that still visibly learns (the README's main job): 60 iterations, ~2 min on 2 cores."""
    stop_at_error_m: Annotated[float | None, arg(aliases=("--stop-at-error",))] = None
    """Stop once the mean throw error <= this (m) with >= 90 % stable episodes at final difficulty."""
    eval_every: int = 0
    """Evaluate the deterministic policy on 256 held-out targets every N iterations (0: never)."""
    config: str | None = None
    """A full training config (JSON, e.g. from `throwlab tune report` or a run's config.json) instead of --preset."""
    sim: Literal["cpu", "warp"] | None = None
    """Physics backend: cpu (mujoco.batch, the default) or warp (MuJoCo Warp, `pip install 'throwlab[gpu]'`)."""
    device: str | None = None
    """Simulation and training device: cpu, cuda or cuda:K (default: cpu for --sim cpu, cuda for --sim warp)."""
    actuator_model: str | None = None
    """The robot's actuator model: paper (default: the paper's Isaac Lab setup) or, for quadruped_arm,
    gen3-rated (the real Kinova Gen3's rated joint speeds). Recorded in the run and its policy."""
    release_delay_jitter_s: Annotated[float | None, arg(aliases=("--release-delay-jitter",))] = None
    """Train for a gripper whose opening time is not exact: the hand opens the policy's delay (0.1 s)
    ± up to this (s, whole 20 ms steps) after the command, drawn per episode (default: off; with
    --config, the config's own). docs/evaluation.md, "The hand's opening time"."""
    observe_release_delay: bool = False
    """The policy observes its episode's opening delay: with --release-delay-jitter-s, a policy for any
    gripper in that range, told its own at deployment (with --config: on, or the config's own)."""
    max_joint_overshoot_rad: Annotated[float | None, arg(aliases=("--max-joint-overshoot",))] = None
    """Count a body or arm joint swung this far (rad) beyond its range as a fall, as the deploy runtime
    holds the home pose past 0.1 rad (default: off; with --config, the config's own). MuJoCo's limits
    are soft; a real arm meets its end stop. docs/environment.md."""
    robust: bool = False
    """Train for a robot that is not the model: latency, gains, torque limits, friction, masses, CoM,
    IMU, encoders and ball drawn per env over the robustness benchmark's ranges (a quarter of the
    envs kept at the model), the policy told its robot's sensor and actuation latency, as the
    runtime tells it a real robot's, and the actions it sent that are still in flight, its readings
    extrapolated over the latencies (latency compensation; docs/robustness.md; default: off; with
    --config, the config's own)."""
    observe_joint_history: bool = False
    """The policy also observes the joint positions and velocities it observed at its 3 previous
    control steps: how its joints answered its targets, what tells softer drives or heavier links
    from the model's (the shipped humanoid-general-1to5m-robust; docs/robustness.md; with --config:
    on, or the config's own)."""
    teacher: bool = False
    """With --robust: the policy also observes its robot's physics as drawn (gain, torque-limit,
    friction and mass factors, the base's CoM offset), which only a simulator knows: a teacher that
    measures what knowing the robot is worth; it cannot be exported (docs/robustness.md)."""
    init_policy: str | None = None
    """Fine-tune this policy (a shipped name or a policy.pt path) instead of training from scratch:
    its actor starts the run (terms it does not observe, such as --robust's latency, start at zero
    weight), the curriculum held at its end (docs/training.md, "Fine-tuning")."""
    distill_from: str | None = None
    """Distil this teacher (a policy.pt trained with --teacher) into a student that observes what a
    robot gives it, with rsl_rl's Distillation instead of PPO: the student trains on the teacher's
    own env without the privileged term, starts from the teacher's weights, and ships like any
    policy (docs/robustness.md, "Distilling a teacher"). --num-envs, --seed, --max-iterations,
    --eval-every and --config (for its schedule) apply; the options that change the env do not."""
    critic_warmup_iterations: Annotated[int, arg(aliases=("--critic-warmup",))] = 50
    """--init-policy: iterations that train the fresh critic alone before the actor moves."""
    variation_ramp_iterations: Annotated[int, arg(aliases=("--variation-ramp",))] = 0
    """With --robust: every env's robot starts at the model and reaches its full draw linearly over this
    many iterations (after --critic-warmup-iterations), a curriculum over the perturbations' ranges (0: the full
    draw from the start; docs/robustness.md)."""
    efficiency_changes: bool = True
    """CPU presets: the general task's ballistic guidance and no privileged observation, the humanoid's
    stability weight 0.5, the quadruped's γ 0.998 and 0.3 s before a release (both tasks; its distance
    task observes the guidance too) (docs/efficiency.md); --no-efficiency-changes trains the paper's
    observations, rewards and discount."""


@dataclass(kw_only=True)
class BenchTrainOptions:
    """``throwlab bench train``: a run timed until it first meets its bar."""

    task: Literal["distance", "general"] = "distance"
    """distance: PRESET (default the 4 m quadruped run); general: ROBOT's general full-body preset,
    held-out E on the paper's range (quadruped 3–8 m, humanoid 1–5 m), stability with sampled actions."""
    robot: RobotName = "quadruped_arm"
    """--task general: the robot."""
    preset: str = "quadruped_arm-distance-full"
    """--task distance: the preset."""
    throw_error_m: Annotated[float | None, arg(aliases=("--throw-error",))] = None
    """Target mean throw error (m) (default: 0.3; general: quadruped 0.55, humanoid 0.90)."""
    stability: float | None = None
    """Target share of stable episodes (default: 0.9; general, sampled actions: quadruped 0.90, humanoid 0.85)."""
    max_iterations: int | None = None
    """Iterations of the run (default: the preset's, 200; general: 900); not reached by then is reported as such."""
    minutes: float = 60.0
    """--task general: the training budget (min, evaluations excluded)."""
    continue_after_bar: bool = False
    """--task general: record when the bar is first met and train on to the budget (a finished policy)."""
    threads: int = 0
    """--task general: physics and PPO-update threads (0: all CPUs; 1: two benchmarks share 2 cores)."""
    config: str | None = None
    """--task general: a training config (JSON, e.g. a run's config.json) of ROBOT's general task to
    benchmark instead of its preset (its seed, envs and schedule; --max-iterations, --seed and
    --num-envs may change)."""
    efficiency_changes: bool = True
    """The preset's CPU departures from the paper's method (as `throwlab train`'s); --no-efficiency-changes
    benchmarks the paper's observations, rewards and discount (docs/efficiency.md)."""
    eval_every: int | None = None
    """Evaluate every N iterations (default: 10; general: 25)."""
    eval_episodes: int = 256
    """Held-out targets per evaluation (fewer: a noisier bar, sooner)."""
    num_envs: int | None = None
    """Parallel envs (default: the preset's, 512; with --config, the config's own)."""
    seed: int | None = None
    """Seed of the run (default 0; with --config, the config's own)."""
    run_dir: str | None = None
    """Keep the run here (default: a temporary directory)."""


@dataclass(frozen=True, kw_only=True)
class ActuatorOptions:
    """Options of the commands that can run a policy on another actuator model than its own."""

    actuator_model: str | None = None
    """Simulate another actuator model than the policy was trained with (e.g. gen3-rated); refused
    unless --allow-actuator-mismatch (default: the policy's own)."""
    allow_actuator_mismatch: bool = False
    """Run a policy on another actuator model than it was trained with (a different robot)."""
