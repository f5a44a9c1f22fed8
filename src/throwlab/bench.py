"""Benchmarks. Each prints figures measured in one run and their ratios; nothing is asserted."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import mujoco
import mujoco.batch
import numpy as np
import torch

from throwlab.robots.loader import load_model
from throwlab.sim.mujoco_cpu import MujocoBatchSim


@dataclass(frozen=True)
class PairedRatio:
    """Speed ratio of two sides timed in alternating rounds: the median of the per-round ratios
    (each round's pair shares the machine's state of the moment) and their range."""

    median: float
    low: float
    high: float
    rounds: int

    @classmethod
    def of(cls, reference_s: list[float], measured_s: list[float]) -> PairedRatio:
        """Ratios reference time / measured time per round: > 1 means the measured side is faster."""
        ratios = np.asarray(reference_s) / np.asarray(measured_s)
        return cls(float(np.median(ratios)), float(ratios.min()), float(ratios.max()), len(ratios))

    def __str__(self) -> str:
        return f"{self.median:.3f} (median of {self.rounds} paired rounds; range {self.low:.3f}–{self.high:.3f})"


@dataclass(frozen=True)
class SimBenchResult:
    robot: str
    num_envs: int
    num_threads: int
    decimation: int
    raw_steps_per_s: float
    """Best round."""
    layer_steps_per_s: float
    """Best round."""
    paired: PairedRatio

    @property
    def ratio(self) -> float:
        return self.paired.median

    def report(self) -> str:
        return (
            f"robot={self.robot} envs={self.num_envs} threads={self.num_threads} decimation={self.decimation}\n"
            f"  raw mujoco.batch      {self.raw_steps_per_s:12,.0f} physics steps/s (best round)\n"
            f"  throwlab simulator    {self.layer_steps_per_s:12,.0f} physics steps/s (best round; "
            f"DC motors, targets, state views, divergence checks)\n"
            f"  ratio simulator/raw   {self.paired}"
        )


def bench_sim(
    robot: str, num_envs: int, *, num_threads: int = 0, decimation: int = 4, rounds: int = 11, calls_per_round: int = 20
) -> SimBenchResult:
    """Physics steps/s of raw ``mujoco.batch`` and of :class:`MujocoBatchSim` on the same model.

    Both run the same compiled model (native DC motors included) on the same number of threads
    from the home keyframe with targets at home; the two are timed in alternating rounds so that
    machine noise hits both alike; the rates are each side's best round, the ratio the median of
    the per-round ratios, with their range (one noisy round moves it little).
    """
    sim = MujocoBatchSim(robot, num_envs, num_threads=num_threads)
    model = load_model(robot)
    raw = mujoco.batch.Batch(model, num_envs, nthread=num_threads)
    raw.reset(keyframe=0)
    raw_ctrl = raw.bind("ctrl")
    # The same targets for both: home plus a fixed small perturbation, so both move alike.
    generator = torch.Generator().manual_seed(0)
    noise = 0.05 * torch.randn(num_envs, sim.num_actuators, generator=generator, dtype=torch.float64)
    targets = sim.home_joint_pos.expand(num_envs, -1) + noise
    targets_np = targets.numpy()

    def run_raw() -> float:
        t0 = time.perf_counter()
        for _ in range(calls_per_round):
            raw_ctrl[:] = targets_np
            raw.step(nstep=decimation)
        return time.perf_counter() - t0

    def run_layer() -> float:
        t0 = time.perf_counter()
        for _ in range(calls_per_round):
            sim.set_joint_targets(targets)
            sim.step(decimation)
        return time.perf_counter() - t0

    run_raw(), run_layer()  # warm up: thread pools, caches
    raw_s, layer_s = [], []
    for _ in range(rounds):
        raw_s.append(run_raw())
        layer_s.append(run_layer())
    steps = num_envs * decimation * calls_per_round
    return SimBenchResult(
        robot,
        num_envs,
        sim.batch.nthread,
        decimation,
        steps / min(raw_s),
        steps / min(layer_s),
        PairedRatio.of(raw_s, layer_s),
    )


@dataclass(frozen=True)
class EnvBenchResult:
    robot: str
    num_envs: int
    num_threads: int
    decimation: int
    raw_env_steps_per_s: float
    env_steps_per_s: float
    physics_share: float
    episodes: int
    divergences: int
    torch_threads: int
    paired: PairedRatio

    @property
    def ratio(self) -> float:
        return self.paired.median

    def report(self) -> str:
        return (
            f"robot={self.robot} envs={self.num_envs} threads={self.num_threads} decimation={self.decimation} "
            f"torch_threads={self.torch_threads} (random actions, no policy)\n"
            f"  raw mujoco.batch      {self.raw_env_steps_per_s:12,.0f} env steps/s "
            f"({self.raw_env_steps_per_s * self.decimation:,.0f} physics steps/s; best round)\n"
            f"  ThrowEnv.step         {self.env_steps_per_s:12,.0f} env steps/s "
            f"(best round; actions, release, scoring, rewards, resets, observations)\n"
            f"  ratio env/raw         {self.paired}\n"
            f"  physics share of env  {self.physics_share:12.3f}   "
            f"({self.episodes} episodes ended, {self.divergences} divergences)"
        )


def bench_env(
    robot: str,
    num_envs: int,
    *,
    num_threads: int = 0,
    rounds: int = 11,
    steps_per_round: int = 20,
    action_std: float = 0.5,
    seed: int = 0,
    torch_threads: int = 1,
) -> EnvBenchResult:
    """Env steps/s of :class:`ThrowEnv` under random actions vs raw ``mujoco.batch`` stepping.

    The raw side runs the same compiled model at the same decimation with the same joint targets
    the env would send for the same random actions (home + scaled action), without resets, so
    the ratio is the cost of everything the task adds around physics. Rounds alternate; the rates
    are each side's best round, the ratio the median of the per-round ratios with their range. Actions ~ N(0, action_std²), PPO's initial exploration noise.

    ``torch_threads`` is torch's intra-op thread count while the env steps (restored after): the
    env's tensors are small, and with more than one thread torch's OpenMP workers spin on the
    cores the physics threads need (measured: ratio 0.89–0.91 with 2, ~0.915 with 1).
    """
    previous_threads = torch.get_num_threads()
    torch.set_num_threads(torch_threads)
    try:
        return _bench_env(robot, num_envs, num_threads, rounds, steps_per_round, action_std, seed)
    finally:
        torch.set_num_threads(previous_threads)


def _bench_env(
    robot: str, num_envs: int, num_threads: int, rounds: int, steps_per_round: int, action_std: float, seed: int
) -> EnvBenchResult:
    from throwlab.tasks.throw import ThrowEnv, ThrowEnvCfg

    env = ThrowEnv(ThrowEnvCfg(robot=robot, num_envs=num_envs, num_threads=num_threads, seed=seed))
    model = load_model(robot)
    raw = mujoco.batch.Batch(model, num_envs, nthread=num_threads)
    raw.reset(keyframe=0)
    raw_ctrl = raw.bind("ctrl")
    generator = torch.Generator().manual_seed(seed)
    actions = [action_std * torch.randn(num_envs, env.num_actions, generator=generator) for _ in range(steps_per_round)]
    release_off = torch.zeros(num_envs, dtype=torch.bool)
    raw_targets = [env._joint_targets(a, release_off).numpy() for a in actions]

    physics_s = [0.0]
    sim_step = env.sim.step

    def timed_sim_step(decimation: int) -> torch.Tensor:
        t = time.perf_counter()
        out = sim_step(decimation)
        physics_s[0] += time.perf_counter() - t
        return out

    env.sim.step = timed_sim_step  # type: ignore[method-assign]

    def run_raw() -> float:
        t0 = time.perf_counter()
        for targets in raw_targets:
            raw_ctrl[:] = targets
            raw.step(nstep=env.decimation)
        return time.perf_counter() - t0

    def run_env() -> tuple[float, float]:
        physics_s[0] = 0.0
        t0 = time.perf_counter()
        for a in actions:
            env.step(a)
        return time.perf_counter() - t0, physics_s[0]

    run_raw(), run_env()  # warm up
    env.pop_stats()
    raw_s, env_s, shares = [], [], []
    for _ in range(rounds):
        raw_s.append(run_raw())
        elapsed, physics = run_env()
        env_s.append(elapsed)
        shares.append(physics / elapsed)
    stats = env.pop_stats()
    steps = num_envs * steps_per_round
    return EnvBenchResult(
        robot,
        num_envs,
        raw.nthread,
        env.decimation,
        steps / min(raw_s),
        steps / min(env_s),
        float(np.median(shares)),
        stats.episodes,
        env.divergences_total,
        torch.get_num_threads(),
        PairedRatio.of(raw_s, env_s),
    )


@dataclass(frozen=True)
class WarpEnvBenchResult:
    robot: str
    device: str
    num_envs: int
    physics_steps_per_s: float
    """MujocoWarpSim alone: physics steps (all worlds) per second."""
    env_steps_per_s: float
    """ThrowEnv on MujocoWarpSim under random actions: 50 Hz env steps (all envs) per second."""
    decimation: int
    episodes: int

    def report(self) -> str:
        physics_env_equivalent = self.physics_steps_per_s / self.decimation
        return (
            f"robot={self.robot} sim=mujoco_warp device={self.device} envs={self.num_envs} decimation={self.decimation}\n"
            f"  MujocoWarpSim alone   {self.physics_steps_per_s:12,.0f} physics steps/s "
            f"(= {physics_env_equivalent:,.0f} env steps/s of physics)\n"
            f"  ThrowEnv              {self.env_steps_per_s:12,.0f} env steps/s ({self.episodes} episodes ended)\n"
            f"  ratio env/physics     {self.env_steps_per_s / physics_env_equivalent:12.3f}"
        )


def bench_parity(
    robot: str, num_worlds: int = 64, *, control_steps: int = 50, noslip: bool = True, seed: int = 0
) -> str:
    """C MuJoCo vs MuJoCo Warp (on Warp's CPU device) on a throwlab model, same states and actions.

    Engine against engine (``mujoco.MjData`` per world vs one ``mujoco_warp`` batch, nothing of
    throwlab's in between; ``tests/test_warp.py`` checks the backends themselves): from the home
    keyframe, home + N(0, 0.05²) rad joint targets for every world and control step, 4 physics
    steps each. Reports the share of worlds whose qpos agrees within 1e-3 and the median and max
    of each world's max |Δqpos|. ``noslip=False`` turns MuJoCo's no-slip solver off in both (the
    models use 2 iterations).
    """
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING
    import mujoco_warp as mjw

    model = load_model(robot)
    if not noslip:
        model.opt.noslip_iterations = 0
    rng = np.random.default_rng(seed)
    home = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, home, 0)
    mujoco.mj_forward(model, home)
    targets = (home.ctrl[None, None] + 0.05 * rng.standard_normal((control_steps, num_worlds, model.nu))).astype(
        np.float32
    )
    with wp.ScopedDevice("cpu"):
        wm = mjw.put_model(model)
        wm.opt.warn_overflow = 0
        wd = mjw.put_data(model, home, nworld=num_worlds)
        ctrl = wp.to_torch(wd.ctrl)
        for k in range(control_steps):
            ctrl.copy_(torch.from_numpy(targets[k]))
            for _ in range(4):
                mjw.step(wm, wd)
        q_warp = wd.qpos.numpy()
    err = np.empty(num_worlds)
    for i in range(num_worlds):
        d = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, d, 0)
        for k in range(control_steps):
            d.ctrl[:] = targets[k, i]
            for _ in range(4):
                mujoco.mj_step(model, d)
        err[i] = np.abs(d.qpos - q_warp[i]).max()
    return (
        f"parity {robot}: C MuJoCo vs MuJoCo Warp (CPU device), {num_worlds} worlds, {4 * control_steps} physics "
        f"steps, no-slip {'on' if noslip else 'off'}\n"
        f"  qpos within 1e-3: {np.mean(err < 1e-3):.1%} of worlds; max |dqpos| per world: "
        f"median {np.median(err):.1e}, max {err.max():.1e}"
    )


def bench_env_warp(
    robot: str, num_envs: int, *, device: str = "cuda", rounds: int = 3, steps_per_round: int = 20, seed: int = 0
) -> WarpEnvBenchResult:
    """Env steps/s of :class:`ThrowEnv` on the MuJoCo Warp backend, and of its physics alone.

    Same protocol as :func:`bench_env` (random actions N(0, 0.5²), alternating rounds, best of
    each kept); the first call records the CUDA graph and is excluded as warm-up.
    """
    from throwlab.tasks.throw import ThrowEnv, ThrowEnvCfg

    env = ThrowEnv(ThrowEnvCfg(robot=robot, num_envs=num_envs, seed=seed, sim_backend="mujoco_warp", sim_device=device))
    generator = torch.Generator().manual_seed(seed)
    actions = [
        (0.5 * torch.randn(num_envs, env.num_actions, generator=generator)).to(env.device)
        for _ in range(steps_per_round)
    ]
    targets = env.sim.home_joint_pos.to(env.device).expand(num_envs, -1).float()

    def run_physics() -> float:
        t0 = time.perf_counter()
        for _ in range(steps_per_round):
            env.sim.set_joint_targets(targets)
            env.sim.step(env.decimation)
        return time.perf_counter() - t0

    def run_env() -> float:
        t0 = time.perf_counter()
        for a in actions:
            env.step(a)
        return time.perf_counter() - t0

    run_physics(), run_env()  # warm up (kernels, CUDA graph)
    env.pop_stats()
    physics_best, env_best = np.inf, np.inf
    for _ in range(rounds):
        physics_best = min(physics_best, run_physics())
        env_best = min(env_best, run_env())
    steps = num_envs * steps_per_round
    return WarpEnvBenchResult(
        robot,
        str(env.device),
        num_envs,
        steps * env.decimation / physics_best,
        steps / env_best,
        env.decimation,
        env.pop_stats().episodes,
    )


def bench_train(
    *,
    preset: str = "quadruped_arm-distance-full",
    throw_error_m: float = 0.3,
    stability: float = 0.9,
    max_iterations: int | None = None,
    num_envs: int | None = None,
    seed: int = 0,
    run_dir: str | None = None,
    eval_every: int = 10,
    eval_episodes: int = 256,
) -> str:
    """Training minutes and env steps until the default run first reaches ``throw_error_m`` with ``stability``.

    Every ``eval_every`` iterations the deterministic policy is evaluated on ``eval_episodes``
    held-out targets with domain randomisation on, at the curriculum's current difficulty; the
    target counts once it is met at the final difficulty (full body, 2 s stability wait).
    Evaluation time is excluded from the training minutes. Also reports the PPO update's share of
    each iteration. ``max_iterations`` None runs the preset's own schedule (the default run's 200
    iterations, whose curriculum and privileged-observation fade depend on that length).
    """
    import dataclasses
    import tempfile

    from throwlab import presets
    from throwlab import train as tr

    cfg = presets.make_preset(preset, num_envs=num_envs, max_iterations=max_iterations, seed=seed)
    cfg = dataclasses.replace(
        cfg,
        stop=tr.StopCfg(throw_error_m=throw_error_m, stability=stability),
        eval_every=eval_every,
        eval_episodes=eval_episodes,
    )
    directory = run_dir or tempfile.mkdtemp(prefix="throwlab-bench-train-")
    metrics = tr.train(cfg, directory)
    first = metrics["first_target_met"]
    head = f"bench train: {preset}, {cfg.env.num_envs} envs, target error <= {throw_error_m} m with >= {stability:.0%} stable"
    if first:
        result = (
            f"  reached at iteration {first['iteration']}: {first['elapsed_s'] / 60:.2f} min, "
            f"{first['env_steps']:,} env steps (held-out error {first['throw_error_m']:.3f} m, "
            f"stable {first['stability']:.2f})"
        )
    else:
        result = (
            f"  not reached in {metrics['iterations']} iterations ({metrics['minutes']:.1f} min); last 5 iterations: "
            f"error {metrics['last5_mean_throw_error_m']:.3f} m, stable {metrics['last5_mean_stability']:.2f}"
        )
    share = f"  PPO update: {100 * metrics['mean_ppo_share']:.1f} % of each iteration (mean); run in {directory}"
    return "\n".join((head, result, share))


GENERAL_BAR = {"quadruped_arm": (0.55, 0.90), "humanoid": (0.90, 0.85)}
"""The general-task benchmark's bar per robot: mean held-out E (m, mean actions) and the stable
share with sampled actions (the paper's protocol). The paper's full-body E (quadruped 0.55 m,
humanoid 0.914 m on stable policies) with at least its stability (81.8 %, 84.2 %)."""


def bench_train_general(
    robot: str = "quadruped_arm",
    *,
    throw_error_m: float | None = None,
    stability: float | None = None,
    max_minutes: float = 60.0,
    max_iterations: int | None = None,
    num_envs: int | None = None,
    seed: int = 0,
    run_dir: str | None = None,
    eval_every: int = 25,
    eval_episodes: int = 256,
    continue_after_bar: bool = False,
    efficiency_changes: bool = True,
    threads: int = 0,
    config=None,
) -> str:
    """Training minutes and env steps until the robot's general full-body preset first meets the bar.

    Every ``eval_every`` iterations the policy is evaluated on ``eval_episodes`` held-out targets
    over the paper's general range (quadruped 3–8 m, humanoid 1–5 m) whatever the curriculum's
    current range, domain randomisation on, the privileged displacement observation replaced by
    noise as a deployed policy sees it: E with the mean actions, stability with sampled actions.
    Evaluation time is excluded from the training minutes and reported separately. The run stops
    at the bar (or, with ``continue_after_bar``, trains on) or at ``max_minutes`` of training;
    ``max_iterations`` sets the curriculum's schedule (its final 100-iteration ramp and the
    privileged observation's fade). ``threads``: physics and PPO-update threads (0: all CPUs; 1
    lets two benchmarks share a 2-core machine, each on one core). ``config``: a
    :class:`~throwlab.train.TrainCfg` of the robot's general task to benchmark instead of the preset
    (a variant; ``max_iterations`` None keeps its own). Writes the curve as
    ``eval.csv`` and ``bench_curve.png`` in the run directory (bar default: :data:`GENERAL_BAR`).
    """
    import dataclasses
    import json
    import tempfile
    from pathlib import Path

    from throwlab import presets
    from throwlab import train as tr

    if robot not in GENERAL_BAR:
        raise ValueError(f"unknown robot {robot!r}; choose one of: {', '.join(GENERAL_BAR)}")
    if threads < 0:
        raise ValueError(f"threads must be >= 0 (0: all CPUs), got {threads}")
    bar_e, bar_stable = GENERAL_BAR[robot]
    bar_e = bar_e if throw_error_m is None else throw_error_m
    bar_stable = bar_stable if stability is None else stability
    preset = f"{robot}-general-full"
    if config is None:
        cfg = presets.make_preset(
            preset,
            num_envs=num_envs,
            max_iterations=1500 if max_iterations is None else max_iterations,
            seed=seed,
            efficiency_changes=efficiency_changes,
        )
    else:
        if config.env.robot != robot or config.env.task != "general":
            raise ValueError(
                f"the config trains {config.env.robot}'s {config.env.task} task; the benchmark needs {robot}'s general task"
            )
        cfg = config if max_iterations is None else dataclasses.replace(config, max_iterations=max_iterations)
        preset = config.preset
    cfg = dataclasses.replace(
        cfg,
        stop=tr.StopCfg(
            throw_error_m=bar_e,
            stability=bar_stable,
            require_final_difficulty=False,
            max_minutes=max_minutes,
            stop_at_target=not continue_after_bar,
        ),
        eval_every=eval_every,
        eval_episodes=eval_episodes,
        eval_r_range_m=presets.GENERAL_RANGE_M[robot],
        eval_sampled=True,
        eval_deployed=True,
        env=dataclasses.replace(cfg.env, num_threads=threads),
        update_torch_threads=threads,
    )
    directory = Path(run_dir or tempfile.mkdtemp(prefix="throwlab-bench-general-"))
    t0 = time.perf_counter()
    metrics = tr.train(cfg, directory)
    wall_min = (time.perf_counter() - t0) / 60
    lo, hi = presets.GENERAL_RANGE_M[robot]
    first = metrics["first_target_met"]
    head = (
        f"bench train --task general: {preset}, {cfg.env.num_envs} envs, seed {seed}, "
        f"{'all CPU' if threads == 0 else threads} thread{'' if threads == 1 else 's'}; bar: held-out E <= {bar_e:g} m "
        f"(mean actions) with >= {bar_stable:.0%} stable (sampled actions) on {lo:g}-{hi:g} m targets"
    )
    if first:
        result = (
            f"  reached at iteration {first['iteration'] + 1}: {first['elapsed_s'] / 60:.2f} min of training, "
            f"{first['env_steps']:,} env steps (E {first['throw_error_m']:.3f} m, stable {first['sampled_stability']:.2f})"
        )
    else:
        result = f"  not reached in {metrics['iterations']} iterations, {metrics['minutes']:.1f} min of training"
    from throwlab.plot import read_rows

    curve = read_rows(directory / "eval.csv")
    if curve:

        def e(row: dict[str, float]) -> str:
            return f"{row['throw_error_m']:.3f} m" if math.isfinite(row["throw_error_m"]) else "– (no throws)"

        best = min(curve, key=lambda r: r["throw_error_m"] if math.isfinite(r["throw_error_m"]) else math.inf)
        last = curve[-1]
        result += (
            f"\n  last evaluation (iteration {int(last['iteration']) + 1}): E {e(last)}, stable "
            f"{last['sampled_stability']:.2f}; best E {e(best)} at iteration {int(best['iteration']) + 1}"
        )
    png = _draw_bench_curve(curve, directory / "bench_curve.png", bar_e, bar_stable, title=f"{preset}, seed {seed}")
    (directory / "bench.json").write_text(
        json.dumps({"bar_throw_error_m": bar_e, "bar_stability": bar_stable, "metrics": metrics}, indent=2)
    )
    timing = (
        f"  wall {wall_min:.1f} min: training {metrics['minutes']:.1f}, evaluations and setup {wall_min - metrics['minutes']:.1f}; "
        f"PPO update {100 * metrics['mean_ppo_share']:.1f} % of each iteration"
    )
    files = f"  curve: {directory / 'eval.csv'}" + (f", {png}" if png else "")
    return "\n".join((head, result, timing, files))


def _draw_bench_curve(curve: list[dict[str, float]], path, bar_e: float, bar_stable: float, *, title: str):
    """Held-out E (mean and sampled actions) and sampled stability against training minutes."""
    if not curve:
        return None
    from throwlab.plot import pyplot

    plt = pyplot()
    minutes = [r["elapsed_s"] / 60 for r in curve]
    fig, (ax_e, ax_s) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    ax_e.plot(minutes, [r["throw_error_m"] for r in curve], "o-", label="E, mean actions")
    ax_e.plot(minutes, [r["sampled_throw_error_m"] for r in curve], "s--", label="E, sampled actions")
    ax_e.axhline(bar_e, color="k", lw=0.8, ls=":", label=f"bar {bar_e:g} m")
    ax_e.set_ylabel("held-out E (m)")
    ax_e.legend(fontsize=8)
    ax_e.set_title(title, fontsize=9)
    ax_s.plot(minutes, [100 * r["sampled_stability"] for r in curve], "o-", color="tab:green")
    ax_s.axhline(100 * bar_stable, color="k", lw=0.8, ls=":")
    ax_s.set_ylabel("stable, sampled (%)")
    ax_s.set_xlabel("training minutes (evaluations excluded)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


class _RecordedRobot:
    """A RobotInterface that returns recorded readings in turn (fresh stamps) and discards targets."""

    def __init__(self, states: list) -> None:
        self.states, self.i = states, 0

    def read_state(self):
        import dataclasses as dc

        state = self.states[self.i % len(self.states)]
        self.i += 1
        return dc.replace(state, stamp_s=time.perf_counter())

    def write_joint_targets(self, targets_rad: np.ndarray) -> None:
        pass

    def command_release(self) -> None:
        pass


def bench_deploy(
    policy: str = "quadruped_arm-distance-4m",
    *,
    export_dir: str | None = None,
    inference_calls: int = 2000,
    loop_seconds: float = 5.0,
) -> str:
    """ONNX Runtime inference time per step (median, p99) and the real-time 50 Hz loop's jitter.

    The loop runs :func:`throwlab.deploy.runtime.run_loop` in real time for ``loop_seconds`` on
    readings recorded from a sim-to-sim throw (so observation building, the policy, the action
    map and the safety checks all run as on a robot; the robot I/O itself is free).
    """
    import tempfile

    from throwlab.deploy.runtime import load_exported, run_loop
    from throwlab.export import export_policy
    from throwlab.sim2sim.mujoco_robot import MujocoRobot
    from throwlab.sim2sim.throws import run_throw

    directory = export_dir or tempfile.mkdtemp(prefix="throwlab-export-")
    if export_dir is None:
        export_policy(policy, directory)
    controller = load_exported(directory)
    robot = MujocoRobot.from_contract(controller.contract)
    states = []
    orig_read = robot.read_state

    def recording_read():
        s = orig_read()
        states.append(s)
        return s

    robot.read_state = recording_read  # type: ignore[method-assign]
    target = (0.0, 0.0, controller.contract.trained_difficulty.target_r_range_m[1])
    run_throw(robot, controller, target)
    controller.reset(target)
    observations = [controller.observation(s) for s in states]

    onnx = controller.policy
    for obs in observations[:50]:
        onnx(obs)
    times = np.empty(inference_calls)
    for i in range(inference_calls):
        obs = observations[i % len(observations)]
        t0 = time.perf_counter()
        onnx(obs)
        times[i] = time.perf_counter() - t0
    ticks = int(round(loop_seconds / controller.contract.control_dt_s))
    controller.reset(target)
    stats = run_loop(_RecordedRobot(states), controller, ticks=ticks, realtime=True)
    jitter = stats.jitter_ms(controller.contract.control_dt_s)
    compute = np.asarray(stats.compute_s) * 1e3
    us = times * 1e6
    return "\n".join(
        (
            f"bench deploy: {policy} ({controller.contract.observation_dim} obs -> {controller.contract.num_actions} actions), "
            f"ONNX Runtime CPU, 1 thread",
            f"  inference per step: median {np.median(us):.1f} us, p99 {np.percentile(us, 99):.1f} us "
            f"({inference_calls} calls)",
            f"  full tick (state checks + observation + policy + action map): median {np.median(compute):.3f} ms, "
            f"p99 {np.percentile(compute, 99):.3f} ms",
            f"  50 Hz loop, {ticks} ticks in real time: period jitter median {jitter['median']:.3f} ms, "
            f"p99 {jitter['p99']:.3f} ms, max {jitter['max']:.3f} ms; {len(controller.faults)} faults",
        )
    )
