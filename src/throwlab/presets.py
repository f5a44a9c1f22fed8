"""Training presets: the paper's experiments as :class:`~throwlab.train.TrainCfg` values, and the
options every entry point (``throwlab train``, ``bench``, ``reproduce``, ``tune``) resolves to a config
with :func:`resolve_train_cfg`; :func:`launch` starts or resumes a run from them.

A preset is ``robot-task-mode`` (:data:`PRESETS`); :func:`make_preset` builds its CPU-scale config
(or, with ``paper=True``, the paper's GPU-scale one). Every departure of the CPU presets from the
paper is a named constant here, with the measurement that justified it.
"""

from __future__ import annotations

import dataclasses
import sys
from dataclasses import dataclass
from typing import Literal, TextIO

from throwlab import curriculum as cur
from throwlab import train as tr
from throwlab.options import TrainOptions
from throwlab.tasks.throw import ThrowEnvCfg
from throwlab.tasks.throw.cfg import RobotVariationCfg, default_reward_weights
from throwlab.train import PPOCfg, TrainCfg, load_config

PAPER_DISTANCES_M = {"humanoid": (4.0, 8.0, 12.0, 16.0), "quadruped_arm": (3.0, 14.0, 25.0, 35.0)}
GENERAL_RANGE_M = {"humanoid": (1.0, 5.0), "quadruped_arm": (3.0, 8.0)}
SIM_BACKENDS = {"cpu": "mujoco_cpu", "warp": "mujoco_warp"}
"""``--sim`` names of the physics backends (``ThrowEnvCfg.sim_backend``)."""
CPU_NUM_ENVS = 512
CPU_LEARNING_EPOCHS = 3
PAPER_NUM_ENVS = 4096
PAPER_ITERATIONS = 1500
"""PPO iterations of a run at the paper's scale (its 160 M env steps over 4096 envs × 26 steps)."""
CPU_ITERATIONS = 200
"""PPO iterations of a CPU preset's run (512 envs: 1/60 of the paper's env steps), but for ..."""
CPU_LONG_THROW_M = 20.0
CPU_LONG_THROW_ITERATIONS = 500
"""... the quadruped's distance task at :data:`CPU_LONG_THROW_M` or more, which trains this many: in
200 iterations its 25 and 35 m throws missed by 3.4–12 m, in 500 by 0.73 and 0.93 m
(results/studies/distance-windup). The experiment's budget, whatever the method, so that the
paper's and throwlab's are compared at the same one (``throwlab reproduce``)."""
# The paper's PPO values that are not rsl_rl's defaults (its Table III, the top tuning trial and the
# mean of the top 10 alike): the paper's method (``efficiency_changes=False`` or ``paper=True``) uses
# them; the CPU presets keep rsl_rl's where they do not set their own (desired KL 0.01, value loss 1).
PAPER_TABLE_III_PPO = {"desired_kl": 0.02, "value_loss_coef": 0.98}


@dataclass(frozen=True)
class Preset:
    """One of the paper's experiments: a robot, a task and the joints that throw."""

    robot: Literal["quadruped_arm", "humanoid"]
    task: Literal["distance", "general"]
    mode: Literal["full", "arm"]
    """full: the whole body throws; arm: only the arm (the legs hold their home pose)."""

    @property
    def name(self) -> str:
        return f"{self.robot}-{self.task}-{self.mode}"


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset(robot, task, mode)  # type: ignore[arg-type]
        for robot in ("quadruped_arm", "humanoid")
        for task in ("distance", "general")
        for mode in ("full", "arm")
    )
}
"""Every preset by name (``robot-task-mode``)."""


def preset_names() -> list[str]:
    return list(PRESETS)


def get_preset(name: str) -> Preset:
    """The preset called ``name``, or a one-line error listing them."""
    try:
        return PRESETS[name]
    except KeyError:
        raise ValueError(f"unknown preset {name!r}; choose one of: {', '.join(PRESETS)}") from None


# Where the CPU presets depart from the paper, one constant each; why, and what each measured, is
# in docs/training.md ("The CPU presets go beyond the paper") and the studies it links.

# The CPU quadruped distance presets' exploration (make_preset's ``cpu_exploration``): 512 envs
# learn the 4 m throw too slowly with the paper's std 0.5 and KL 0.01 (docs/training-measurements.md).
CPU_QUADRUPED_DISTANCE_PPO = {"init_noise_std": 0.8, "final_noise_std": 0.25, "desired_kl": 0.02}
# Every CPU preset observes the ballistic guidance (the release velocity the held ball lacks to hit
# the target): fewer env steps for the general task, the long throws learnt at all (docs/efficiency.md).
CPU_OBSERVE_RELEASE_GUIDANCE = True
# The CPU general presets do not observe the privileged displacement E (nothing to unlearn in a
# final fade; the bar met earlier, two seeds each: docs/efficiency.md); the distance presets keep it.
CPU_GENERAL_OBSERVE_DISPLACEMENT = False
# The humanoid's CPU presets weigh stability 0.5, not 0.05: its balance collapsed as accuracy rose
# (results/studies/humanoid-general-600).
CPU_HUMANOID_STABILITY_WEIGHT = 0.5
# The wind-up changes (every CPU preset): γ = 0.998, not 0.99 (the paper's taxes every step of the
# wind-up and taught a release at the first step) ...
CPU_WINDUP_GAMMA = 0.998
# ... and release commands ignored for the first 0.3 s, in the deploy contract too (docs/efficiency.md).
CPU_WINDUP_MIN_RELEASE_TIME_S = 0.3
# The humanoid's distance presets cap the action std down to 0.25 over the run: the mean action
# otherwise threw faster than the sampled ones it trained with (results/studies/humanoid-distance-windup).
CPU_HUMANOID_DISTANCE_PPO = {"final_noise_std": 0.25}
# The humanoid's general presets sample the whole distance range from the first iteration (the paper
# widens [1, 3] m to it as the policy succeeds, which held this robot at 3 m for its first 150
# iterations) and take the paper's desired KL 0.02 (its Table III) instead of rsl_rl's 0.01: the bar
# at iteration 175 in 2 of 2 seeds against 325 (results/studies/efficiency, "The humanoid's range
# and step size").
CPU_GENERAL_WHOLE_RANGE_ROBOTS = ("humanoid",)
CPU_HUMANOID_GENERAL_PPO = {"desired_kl": 0.02}

# --robust keeps a quarter of the envs at the model, observes the actions still in flight and
# compensates the latencies: the three together kept the most nominal accuracy over the full ranges
# (results/studies/robustness/humanoid-general-ramp-factors/, docs/robustness.md).
ROBUST_NOMINAL_SHARE = 0.25


def robust_variation() -> RobotVariationCfg:
    """``--robust``: the robot drawn per env over the robustness benchmark's combined ranges
    (:func:`throwlab.robustness.combined_perturbation`), so that what the benchmark measures is
    what training spans, with :data:`ROBUST_NOMINAL_SHARE` of the envs at the model."""
    from throwlab.robustness import combined_perturbation

    return dataclasses.replace(combined_perturbation().variation, nominal_share=ROBUST_NOMINAL_SHARE)


def default_iterations(robot: str, task: str, distance_m: float | None, paper: bool = False) -> int:
    """The PPO iterations a run of ``robot``'s ``task`` (to ``distance_m``, default 4 m) trains by
    default: :data:`PAPER_ITERATIONS` at the paper's scale; on the CPU :data:`CPU_ITERATIONS`, or
    :data:`CPU_LONG_THROW_ITERATIONS` for the quadruped's throws of :data:`CPU_LONG_THROW_M` or more."""
    if paper:
        return PAPER_ITERATIONS
    long_throw = robot == "quadruped_arm" and task == "distance" and (distance_m or 4.0) >= CPU_LONG_THROW_M
    return CPU_LONG_THROW_ITERATIONS if long_throw else CPU_ITERATIONS


def make_preset(
    name: str = "quadruped_arm-distance-full",
    *,
    distance_m: float | None = None,
    paper: bool = False,
    num_envs: int | None = None,
    max_iterations: int | None = None,
    seed: int = 0,
    cpu_exploration: bool = True,
    efficiency_changes: bool = True,
    actuator_model: str | None = None,
) -> TrainCfg:
    """The paper's experiment ``robot-task-mode``; ``distance_m`` is the distance task's (maximum)
    target (default 4 m). ``paper=True`` restores the paper's 4096 envs (a GPU-scale setting).

    ``cpu_exploration`` (CPU quadruped distance presets only): :data:`CPU_QUADRUPED_DISTANCE_PPO`
    instead of the paper's action std 0.5 and desired KL 0.01 (see there). ``efficiency_changes``
    (CPU presets, not ``paper``): :data:`CPU_OBSERVE_RELEASE_GUIDANCE`; for the general task
    :data:`CPU_GENERAL_OBSERVE_DISPLACEMENT` and the quadruped's :data:`CPU_QUADRUPED_DISTANCE_PPO`;
    the humanoid's :data:`CPU_HUMANOID_STABILITY_WEIGHT`, and for its distance task
    :data:`CPU_HUMANOID_DISTANCE_PPO`, for its general task :data:`CPU_GENERAL_WHOLE_RANGE_ROBOTS` and
    :data:`CPU_HUMANOID_GENERAL_PPO`; the wind-up changes :data:`CPU_WINDUP_GAMMA` and
    :data:`CPU_WINDUP_MIN_RELEASE_TIME_S`. ``actuator_model``: the robot's (None: its default, ``paper``)."""
    preset = get_preset(name)
    robot, task, mode = preset.robot, preset.task, preset.mode
    # An explicit 0 is an error (ThrowEnvCfg, TrainCfg), never a silent default.
    envs = num_envs if num_envs is not None else (PAPER_NUM_ENVS if paper else CPU_NUM_ENVS)
    epochs = 5 if paper else CPU_LEARNING_EPOCHS
    notes = (
        f"{envs} envs (the paper: 4096 on a GPU; 512 keep a 2-core CPU iteration at a few seconds) and "
        f"{epochs} learning epochs (rsl_rl's and legged_gym's 5 put the PPO update at 39 % of a CPU "
        "iteration; 3 at ~28 %); `--paper` restores 4096 envs and 5 epochs. PPO update with all CPU "
        "threads, env stepping with one."
    )
    cpu = efficiency_changes and not paper
    general_cpu = cpu and task == "general"
    if task == "distance":
        r_max = 4.0 if distance_m is None else float(distance_m)
        if robot == "quadruped_arm":
            cc = cur.CurriculumCfg(
                kind="quadruped_distance", final_range_m=(r_max, r_max), ramp_body_scale=(mode == "full")
            )
        else:
            start = min(4.0, r_max)
            cc = cur.CurriculumCfg(kind="humanoid_distance", start_range_m=(start, start), final_range_m=(r_max, r_max))
        env_range = cur.target_range_m(cur.initial_state(cc), cc)
    else:
        if distance_m is not None:
            raise ValueError("distance_m applies to the distance task only")
        lo, hi = GENERAL_RANGE_M[robot]
        # The paper widens the sampled range from [1, 3] m to [1, max]; evaluation uses [lo, hi].
        whole_range = general_cpu and robot in CPU_GENERAL_WHOLE_RANGE_ROBOTS
        start = (1.0, hi) if whole_range else (1.0, 3.0)
        cc = cur.CurriculumCfg(kind="general", start_range_m=start, final_range_m=(1.0, hi))
        env_range = start
        if whole_range:
            notes += (
                f" The whole range [1, {hi:g}] m sampled from the first iteration (the paper widens [1, 3] m to it)."
            )
    state = cur.initial_state(cc)
    env = ThrowEnvCfg(
        robot=robot,
        actuator_model=actuator_model,
        task=task,  # type: ignore[arg-type]
        body_mode=mode,  # type: ignore[arg-type]
        num_envs=envs,
        seed=seed,
        target_r_range_m=env_range,
        body_action_scale=state.body_action_scale if mode == "full" else 0.0,
        stability_wait_s=state.stability_wait_s,
    )
    if general_cpu:
        env = dataclasses.replace(env, observe_displacement=CPU_GENERAL_OBSERVE_DISPLACEMENT)
        notes += (
            " No privileged displacement observation (the guidance replaces it): nothing to unlearn in a final fade."
        )
    if cpu and robot == "humanoid":
        weights = dataclasses.replace(env.resolved_rewards, stability=CPU_HUMANOID_STABILITY_WEIGHT)
        env = dataclasses.replace(env, rewards=weights)
        notes += (
            f" Stability weight {CPU_HUMANOID_STABILITY_WEIGHT:g} instead of the paper's "
            f"{default_reward_weights(robot).stability:.3f}: its balance collapsed as accuracy rose."
        )
    iterations = max_iterations if max_iterations is not None else default_iterations(robot, task, distance_m, paper)
    ppo = PPOCfg(num_learning_epochs=epochs, **({} if cpu else PAPER_TABLE_III_PPO))
    if not cpu:
        notes += " Desired KL 0.02 and value-loss coefficient 0.98: the paper's Table III."
    if not paper and robot == "quadruped_arm" and ((cpu_exploration and task == "distance") or general_cpu):
        ppo = dataclasses.replace(ppo, **CPU_QUADRUPED_DISTANCE_PPO)
        notes += (
            " Exploration for 512 envs: initial action std 0.8, capped linearly down to 0.25 over the run, "
            "and desired KL 0.02 (the paper's tuned value, its Table III) instead of std 0.5 and KL 0.01 "
            "(measured on the default run: held-out 0.26 m at final difficulty at iteration 139, vs not "
            "reached in 200 iterations); `--paper` restores the paper's."
        )
    if general_cpu and robot == "humanoid":
        ppo = dataclasses.replace(ppo, **CPU_HUMANOID_GENERAL_PPO)
        notes += (
            f" Desired KL {CPU_HUMANOID_GENERAL_PPO['desired_kl']:g} (the paper's Table III) instead of rsl_rl's 0.01: "
            "larger steps, the bar in about half the iterations."
        )
    if cpu and robot == "humanoid" and task == "distance":
        ppo = dataclasses.replace(ppo, **CPU_HUMANOID_DISTANCE_PPO)
        notes += (
            f" Action std capped linearly from 0.5 down to {CPU_HUMANOID_DISTANCE_PPO['final_noise_std']:g} over "
            "the run: the mean action then throws as the sampled ones it learned from."
        )
    if cpu:
        ppo = dataclasses.replace(ppo, gamma=CPU_WINDUP_GAMMA)
        env = dataclasses.replace(
            env,
            timing=dataclasses.replace(env.timing, min_release_time_s=CPU_WINDUP_MIN_RELEASE_TIME_S),
            observe_release_guidance=CPU_OBSERVE_RELEASE_GUIDANCE,
        )
        notes += (
            " Ballistic guidance observed (the release velocity the held ball lacks to hit the target, "
            "docs/efficiency.md): the general task learns in fewer env steps, the long throws learn at all."
        )
        notes += (
            f" Discount γ = {CPU_WINDUP_GAMMA:g} instead of 0.99: the paper's taxes every step "
            "of a throw's wind-up and taught a release at the first step. Release commands ignored for the "
            f"first {CPU_WINDUP_MIN_RELEASE_TIME_S:g} s (also in the export): a throw winds up."
        )
    # The privileged displacement observation fades to noise over the final 100 iterations, so
    # the policy learns with it and ends without it (the paper fades it over 100 iterations and
    # does not say when; fading from the start left our 200-iteration runs without it for half
    # the run and stalled their accuracy at ~0.4 m).
    cc = dataclasses.replace(cc, privileged_fade_start_iteration=_final_fade_start(iterations, cc))
    return TrainCfg(preset=name, env=env, ppo=ppo, curriculum=cc, max_iterations=iterations, notes=notes)


def quick(cfg: TrainCfg, *, max_iterations: int | None = None) -> TrainCfg:
    """A short variant of a preset that still visibly learns: 60 iterations of the same schedule (the
    final 100-iteration ramp then spans the whole run; the privileged observation is not faded)."""
    return dataclasses.replace(cfg, max_iterations=60 if max_iterations is None else max_iterations, save_every=20)


def config_with_overrides(
    cfg: TrainCfg, *, max_iterations: int | None = None, seed: int | None = None, num_envs: int | None = None
) -> TrainCfg:
    """``cfg`` with those of ``max_iterations``, ``seed`` (the env's, which also seeds the networks)
    and ``num_envs`` that are given (None: its own). A privileged fade that the presets' rule placed
    over the run's final iterations moves with a new ``max_iterations`` (as the curriculum's final
    ramp does); one placed otherwise stays where the config puts it."""
    env = cfg.env
    if seed is not None:
        env = dataclasses.replace(env, seed=seed)
    if num_envs is not None:
        env = dataclasses.replace(env, num_envs=num_envs)
    cfg = dataclasses.replace(cfg, env=env)
    if max_iterations is None:
        return cfg
    cc = cfg.curriculum
    if cc.privileged_fade_start_iteration == _final_fade_start(cfg.max_iterations, cc):
        cc = dataclasses.replace(cc, privileged_fade_start_iteration=_final_fade_start(max_iterations, cc))
    return dataclasses.replace(cfg, max_iterations=max_iterations, curriculum=cc)


def _final_fade_start(iterations: int, cc: cur.CurriculumCfg) -> int:
    """The iteration the privileged fade starts at to end with a run of ``iterations``."""
    return max(0, iterations - cc.privileged_fade_iterations)


def resolve_train_cfg(opts: TrainOptions) -> TrainCfg:
    """The training config ``opts`` asks for: its ``config`` file or its preset, with every
    override applied. A config file already fixes what the preset options build (``distance``,
    ``paper``, ``efficiency_changes``: refused with it); ``max_iterations``, ``seed`` and
    ``num_envs``, when given, replace its own."""
    replace = dataclasses.replace
    if opts.distill_from is not None:
        return _distillation_cfg(opts)
    if opts.config is not None:
        defaults = TrainOptions()
        preset_only = [
            f"--{name.replace('_', '-')}" if name != "efficiency_changes" else "--no-efficiency-changes"
            for name in ("distance_m", "paper", "efficiency_changes")
            if getattr(opts, name) != getattr(defaults, name)
        ]
        if preset_only:
            raise ValueError(
                f"{', '.join(preset_only)} build a preset's config; --config {opts.config} already fixes "
                "what they set: drop them"
            )
        cfg = config_with_overrides(
            load_config(opts.config), max_iterations=opts.max_iterations, seed=opts.seed, num_envs=opts.num_envs
        )
    else:
        cfg = make_preset(
            opts.preset,
            distance_m=opts.distance_m,
            paper=opts.paper,
            num_envs=opts.num_envs,
            max_iterations=opts.max_iterations,
            seed=0 if opts.seed is None else opts.seed,
            efficiency_changes=opts.efficiency_changes,
        )
    if opts.gru:
        cfg = replace(cfg, ppo=replace(cfg.ppo, gru=True))
    if opts.quick:
        cfg = quick(cfg, max_iterations=opts.max_iterations)
    if opts.eval_every:
        cfg = replace(cfg, eval_every=opts.eval_every)
    if opts.stop_at_error_m is not None:
        cfg = replace(cfg, stop=replace(cfg.stop, throw_error_m=opts.stop_at_error_m))
    if opts.actuator_model is not None:
        cfg = replace(cfg, env=replace(cfg.env, actuator_model=opts.actuator_model))
    if opts.release_delay_jitter_s is not None:
        timing = replace(cfg.env.timing, release_delay_jitter_s=opts.release_delay_jitter_s)
        cfg = replace(cfg, env=replace(cfg.env, timing=timing))
    if opts.observe_release_delay:
        cfg = replace(cfg, env=replace(cfg.env, observe_release_delay=True))
    if opts.max_joint_overshoot_rad is not None:
        cfg = replace(cfg, env=replace(cfg.env, max_joint_overshoot_rad=opts.max_joint_overshoot_rad))
    if opts.robust:
        robust = {"observe_latency": True, "observe_action_history": True, "compensate_latency": True}
        cfg = replace(cfg, env=replace(cfg.env, robot_variation=robust_variation(), **robust))
    if opts.observe_joint_history:
        cfg = replace(cfg, env=replace(cfg.env, observe_joint_history=True))
    if opts.teacher:
        cfg = replace(cfg, env=replace(cfg.env, observe_robot_physics=True))
    if opts.init_policy is not None:
        cfg = replace(cfg, init_policy=opts.init_policy, critic_warmup_iterations=opts.critic_warmup_iterations)
    if opts.variation_ramp_iterations:
        cfg = replace(cfg, variation_ramp_iterations=opts.variation_ramp_iterations)
    if opts.sim is not None or opts.device is not None:
        backend = cfg.env.sim_backend if opts.sim is None else SIM_BACKENDS[opts.sim]
        cfg = replace(cfg, env=replace(cfg.env, sim_backend=backend, sim_device=opts.device))
    return cfg


DISTILL_OPTIONS = (
    "distill_from",
    "num_envs",
    "max_iterations",
    "seed",
    "eval_every",
    "stop_at_error_m",
    "config",
    "sim",
    "device",
    "critic_warmup_iterations",  # no critic: ignored
)
"""The ``throwlab train`` options a distillation takes; the others change the env or the network,
which are the teacher's."""


def _distillation_cfg(opts: TrainOptions) -> TrainCfg:
    """``--distill-from TEACHER``: a student of the teacher's env without its privileged terms (the
    teacher's robot, observations, randomisation and robot variation), with the teacher's preset's
    schedule (or ``--config``'s), ``--num-envs`` and ``--seed`` replacing the teacher's."""
    from throwlab.policies import load_policy

    defaults = TrainOptions()
    changed = [
        f"--{f.name.replace('_', '-')}" if f.name != "efficiency_changes" else "--no-efficiency-changes"
        for f in dataclasses.fields(TrainOptions)
        if f.name not in DISTILL_OPTIONS and getattr(opts, f.name) != getattr(defaults, f.name)
    ]
    if changed:
        raise ValueError(
            f"--distill-from trains the student on its teacher's env and network: drop {', '.join(changed)}"
        )
    teacher = load_policy(opts.distill_from)
    if opts.config is not None:
        cfg = config_with_overrides(load_config(opts.config), max_iterations=opts.max_iterations)
    else:
        preset = teacher.meta.get("preset")
        if not isinstance(preset, str):
            raise ValueError(f"{opts.distill_from} names no preset: give the schedule with --config")
        cfg = make_preset(preset, max_iterations=opts.max_iterations)
    seed = cfg.env.seed if opts.seed is None else opts.seed
    num_envs = teacher.env_cfg.num_envs if opts.num_envs is None else opts.num_envs
    env = dataclasses.replace(teacher.env_cfg, observe_robot_physics=False, seed=seed, num_envs=num_envs)
    if opts.sim is not None or opts.device is not None:
        backend = env.sim_backend if opts.sim is None else SIM_BACKENDS[opts.sim]
        env = dataclasses.replace(env, sim_backend=backend, sim_device=opts.device)
    cfg = dataclasses.replace(
        cfg,
        env=env,
        init_policy=None,
        critic_warmup_iterations=0,
        distill_from=str(opts.distill_from),
        variation_ramp_iterations=0,
        notes=f"{cfg.notes} Distilled from {opts.distill_from} (its env without the privileged terms).".strip(),
    )
    if opts.eval_every:
        cfg = dataclasses.replace(cfg, eval_every=opts.eval_every)
    if opts.stop_at_error_m is not None:
        cfg = dataclasses.replace(cfg, stop=dataclasses.replace(cfg.stop, throw_error_m=opts.stop_at_error_m))
    return cfg


def launch(
    opts: TrainOptions,
    *,
    runs_dir: str = "runs",
    run_dir: str | None = None,
    resume: str | None = None,
    overwrite: bool = False,
    out: TextIO | None = None,
) -> dict:
    """``throwlab train``: a new run of ``opts`` in ``run_dir`` (or a fresh ``RUNS_DIR/PRESET-TIMESTAMP``),
    or ``resume`` of an existing run as it was configured (only ``max_iterations`` may change; any
    other option set is refused). Returns the run's metrics."""
    out = out or sys.stdout
    if resume is not None and (run_dir is not None or overwrite):
        raise ValueError(
            f"--resume continues {resume} in place: drop {'--run-dir' if run_dir is not None else '--overwrite'}"
        )
    if resume is not None:
        ignored = [
            f"--{f.name.replace('_', '-')}"
            for f in dataclasses.fields(TrainOptions)
            if f.name != "max_iterations" and getattr(opts, f.name) != getattr(TrainOptions(), f.name)
        ]
        if ignored:
            raise ValueError(
                f"--resume continues {resume} as it was configured: drop {', '.join(ignored)} "
                "(only --max-iterations may change), or start a new run"
            )
        return tr.resume(resume, max_iterations=opts.max_iterations, out=out)
    cfg = resolve_train_cfg(opts)
    directory = tr.prepare_run_dir(run_dir, overwrite=overwrite) if run_dir else tr.new_run_dir(runs_dir, cfg.preset)
    what = f"distilling {cfg.distill_from} into a student of" if cfg.distill_from else "training"
    print(
        f"{what} {cfg.preset} ({cfg.env.resolved_actuator_model} actuators): {cfg.env.num_envs} envs, "
        f"{cfg.max_iterations} iterations -> {directory}",
        file=out,
    )
    return tr.train(cfg, directory, out=out)
