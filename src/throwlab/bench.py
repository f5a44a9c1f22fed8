"""Benchmarks. Each prints figures measured in one run and their ratios; nothing is asserted."""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace

import mujoco
import mujoco.batch
import numpy as np
import torch

from throwlab.robots.loader import load_model
from throwlab.sim.mujoco_cpu import DERIVED_FIELDS, STEP_STAGE, MujocoBatchSim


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
    robot: str, num_envs: int, *, num_threads: int = 0, decimation: int = 4, rounds: int = 41, calls_per_round: int = 20
) -> SimBenchResult:
    """Physics steps/s of raw ``mujoco.batch`` and of :class:`MujocoBatchSim` on the same model.

    Both run the same compiled model (native DC motors included) on the same number of threads
    from the home keyframe with targets at home; the two are timed in alternating rounds so that
    machine noise hits both alike; the rates are each side's best round, the ratio the median of
    the per-round ratios, with their range (one noisy round moves it little).
    """
    sim = MujocoBatchSim(robot, num_envs, num_threads=num_threads)
    model = load_model(robot)
    raw = mujoco.batch.Batch(model, num_envs, nthread=sim.batch.nthread)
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
    raw_current_env_steps_per_s: float
    """Raw ``mujoco.batch`` asked for what the env's simulator asks of MuJoCo: the same stages at
    the new state (sensors current) and the same derived fields copied out. Best round."""
    paired_current: PairedRatio
    """The env against that raw side."""
    task_ms: dict[str, float] = field(default_factory=dict)
    """Mean ms per env step of each part of the task's own work (:data:`TASK_PARTS`), and
    ``other`` (the rest of ``ThrowEnv.step`` outside physics), over the timed rounds."""
    preset: str | None = None
    """The preset whose env was timed; None: the robot's default env config."""

    @property
    def ratio(self) -> float:
        return self.paired.median

    def report(self) -> str:
        parts = ", ".join(f"{name} {ms:.2f}" for name, ms in self.task_ms.items())
        return (
            f"robot={self.robot}{f' preset={self.preset}' if self.preset else ''} envs={self.num_envs} "
            f"threads={self.num_threads} decimation={self.decimation} "
            f"torch_threads={self.torch_threads} (random actions, no policy)\n"
            f"  raw mujoco.batch      {self.raw_env_steps_per_s:12,.0f} env steps/s "
            f"({self.raw_env_steps_per_s * self.decimation:,.0f} physics steps/s; best round)\n"
            f"  ThrowEnv.step         {self.env_steps_per_s:12,.0f} env steps/s "
            f"(best round; actions, release, scoring, rewards, resets, observations)\n"
            f"  ratio env/raw         {self.paired}\n"
            f"  raw, sensors current  {self.raw_current_env_steps_per_s:12,.0f} env steps/s "
            f"(best round; the stages and derived fields the env's simulator asks of MuJoCo)\n"
            f"  ratio env/that        {self.paired_current}\n"
            f"  physics share of env  {self.physics_share:12.3f}   "
            f"({self.episodes} episodes ended, {self.divergences} divergences)\n"
            f"  task ms per step      {parts}"
        )


TASK_PARTS = {
    "resets": "_reset_envs",
    "sim.reset": "sim.reset",
    "observations": "_compute_observations",
    "scoring": "_score_throws",
    "logging": "_log",
    "targets": "_joint_targets",
    "reward": "_reward",
}
"""The parts of ``ThrowEnv.step``'s own work that ``bench env`` times: a name, and the env's method
(``sim.reset``, the simulator's, is a part of ``resets``)."""


def bench_env(
    robot: str,
    num_envs: int,
    *,
    num_threads: int = 0,
    rounds: int = 41,
    steps_per_round: int = 20,
    action_std: float = 0.5,
    seed: int = 0,
    torch_threads: int = 1,
    preset: str | None = None,
) -> EnvBenchResult:
    """Env steps/s of :class:`ThrowEnv` under random actions vs raw ``mujoco.batch`` stepping.

    The env is ``robot``'s default :class:`ThrowEnvCfg`, or with ``preset`` that preset's env as its
    training starts (its task, observations and randomisation; ``num_envs`` envs).

    Each round steps the env ``steps_per_round`` times, recording the physics state (controls and
    solver warm start included) its simulator steps from each time; then raw ``mujoco.batch``
    (non-persistent, the same model, per-env masses and threads) steps from exactly those states
    at the same decimation. Both sides therefore run the same physics — the same contacts, falls
    and resets — and the ratio is the cost of everything the task and the simulator layer add
    around it. (Raw stepping left to run on its own drifts into other states than the env's, whose
    resets keep its robots standing: its cost then differs for reasons that are not overhead.)
    A second raw side, timed in the same rounds, also computes what the simulator asks of MuJoCo
    besides stepping (:data:`~throwlab.sim.mujoco_cpu.STEP_STAGE` at the new state, the
    :data:`~throwlab.sim.mujoco_cpu.DERIVED_FIELDS` copied out): the env against it is the cost of
    throwlab's own code alone.
    The rates are each side's best round, the ratio the median of the per-round ratios with their
    range. Actions ~ N(0, action_std²), PPO's initial exploration noise.

    ``torch_threads`` is torch's intra-op thread count while the env steps (restored after): the
    env's tensors are small, and with more than one thread torch's OpenMP workers spin on the
    cores the physics threads need, so the default is 1.
    """
    previous_threads = torch.get_num_threads()
    torch.set_num_threads(torch_threads)
    try:
        return _bench_env(robot, num_envs, num_threads, rounds, steps_per_round, action_std, seed, preset)
    finally:
        torch.set_num_threads(previous_threads)


def _bench_env(
    robot: str,
    num_envs: int,
    num_threads: int,
    rounds: int,
    steps_per_round: int,
    action_std: float,
    seed: int,
    preset: str | None,
) -> EnvBenchResult:
    from throwlab.tasks.throw import ThrowEnv, ThrowEnvCfg

    if preset is None:
        cfg = ThrowEnvCfg(robot=robot, num_envs=num_envs, num_threads=num_threads, seed=seed)
    else:
        from throwlab.presets import make_preset

        cfg = replace(make_preset(preset, num_envs=num_envs).env, num_threads=num_threads, seed=seed)
        if cfg.robot != robot:
            raise ValueError(f"preset {preset} is the {cfg.robot}'s, not the {robot}'s")
    env = ThrowEnv(cfg)
    raw = replay_batch(env.sim.batch, num_threads)
    raw_current = replay_batch(env.sim.batch, num_threads, current_sensors=True)
    generator = torch.Generator().manual_seed(seed)
    actions = [action_std * torch.randn(num_envs, env.num_actions, generator=generator) for _ in range(steps_per_round)]

    # The env's round records the physics state (controls and warm start included) its simulator
    # steps from at each control step; the raw round then steps raw mujoco.batch from exactly those
    # states, so both sides run the same physics (the same contacts, falls and resets) and the
    # ratio is the cost of everything else. Recording is excluded from the env's time.
    states = np.empty((steps_per_round, num_envs, raw.nstate))
    call = [0]
    physics_s, record_s = [0.0], [0.0]
    sim_step = env.sim.step

    def recorded_sim_step(decimation: int) -> torch.Tensor:
        t = time.perf_counter()
        np.copyto(states[call[0] % steps_per_round], env.sim.batch.state)
        call[0] += 1
        t1 = time.perf_counter()
        out = sim_step(decimation)
        physics_s[0] += time.perf_counter() - t1
        record_s[0] += t1 - t
        return out

    env.sim.step = recorded_sim_step  # type: ignore[method-assign]
    part_s = dict.fromkeys(TASK_PARTS, 0.0)

    def timed(name: str, method):
        def call(*args, **kwargs):
            t = time.perf_counter()
            try:
                return method(*args, **kwargs)
            finally:
                part_s[name] += time.perf_counter() - t

        return call

    for name, attr in TASK_PARTS.items():
        owner, attr = (env.sim, attr[4:]) if attr.startswith("sim.") else (env, attr)
        setattr(owner, attr, timed(name, getattr(owner, attr)))

    def run_env() -> tuple[float, float]:
        physics_s[0] = record_s[0] = 0.0
        call[0] = 0
        t0 = time.perf_counter()
        for a in actions:
            env.step(a)
        if call[0] != steps_per_round:
            raise RuntimeError(f"ThrowEnv.step stepped its simulator {call[0]} times in {steps_per_round} steps")
        return time.perf_counter() - t0 - record_s[0], physics_s[0]

    def run_raw(batch: mujoco.batch.Batch, stage: int = mujoco.mjtStage.mjSTAGE_NONE) -> float:
        elapsed = 0.0
        for state in states:
            batch.state[:] = state
            t0 = time.perf_counter()
            batch.step(nstep=env.decimation, stage=stage)
            elapsed += time.perf_counter() - t0
        return elapsed

    run_env(), run_raw(raw), run_raw(raw_current, STEP_STAGE)  # warm up
    env.pop_stats()
    part_s.update(dict.fromkeys(part_s, 0.0))
    raw_s, raw_current_s, env_s, shares, task_s = [], [], [], [], 0.0
    for _ in range(rounds):
        elapsed, physics = run_env()
        env_s.append(elapsed)
        shares.append(physics / elapsed)
        task_s += elapsed - physics
        raw_s.append(run_raw(raw))
        raw_current_s.append(run_raw(raw_current, STEP_STAGE))
    stats = env.pop_stats()
    steps = num_envs * steps_per_round
    per_step_ms = 1e3 / (rounds * steps_per_round)
    task_ms = {name: t * per_step_ms for name, t in part_s.items()}
    top_level = sum(t for name, t in task_ms.items() if name != "sim.reset")
    task_ms["other"] = task_s * per_step_ms - top_level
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
        steps / min(raw_current_s),
        PairedRatio.of(raw_current_s, env_s),
        task_ms,
        preset,
    )


def replay_batch(batch: mujoco.batch.Batch, num_threads: int, *, current_sensors: bool = False) -> mujoco.batch.Batch:
    """A raw (non-persistent) ``mujoco.batch.Batch`` of ``batch``'s model, simulations and per-env
    masses, to step from ``batch``'s recorded states (``raw.state[:] = recorded``).

    ``current_sensors``: with the derived fields the simulator reads bound, so that a call stepped
    with ``stage=STEP_STAGE`` copies them out at the new state, as the simulator's does."""
    raw = mujoco.batch.Batch(batch.model, batch.nsim, nthread=num_threads)
    if current_sensors:
        for name in DERIVED_FIELDS:
            raw.bind(name)
    masses = batch.expanded("body_mass")
    if masses is not None:
        raw.expand("body_mass")[:] = masses
        raw.set_const()
    return raw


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


@dataclass(frozen=True)
class ParityResult:
    robot: str
    device: str
    num_worlds: int
    physics_steps: int
    noslip: bool
    share_within_1e3: float
    """Share of worlds whose qpos agrees with C MuJoCo's within 1e-3 (rad or m) at the end."""
    median_max_err: float
    max_err: float

    def report(self) -> str:
        return (
            f"parity {self.robot}: C MuJoCo vs MuJoCo Warp ({'CPU' if self.device == 'cpu' else self.device} device), "
            f"{self.num_worlds} worlds, "
            f"{self.physics_steps} physics steps, no-slip {'on' if self.noslip else 'off'}\n"
            f"  qpos within 1e-3: {self.share_within_1e3:.1%} of worlds; max |dqpos| per world: "
            f"median {self.median_max_err:.1e}, max {self.max_err:.1e}"
        )


def bench_parity(
    robot: str,
    num_worlds: int = 64,
    *,
    control_steps: int = 50,
    noslip: bool = True,
    seed: int = 0,
    device: str = "cpu",
) -> ParityResult:
    """C MuJoCo vs MuJoCo Warp (on Warp's ``device``, default its CPU) on a throwlab model, same states and actions.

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
    with wp.ScopedDevice(device):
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
    return ParityResult(
        robot,
        device,
        num_worlds,
        4 * control_steps,
        noslip,
        float(np.mean(err < 1e-3)),
        float(np.median(err)),
        float(err.max()),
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
