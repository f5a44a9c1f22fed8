"""``throwlab bench``'s commands: each parses its options and calls one benchmark of
:mod:`throwlab.bench`, :mod:`throwlab.bench_train`, :mod:`throwlab.bench_gpu` or
:mod:`throwlab.bench_instructions` (imported lazily)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from throwlab.bench_gpu import GpuBenchCfg  # light: the work's imports are lazy
from throwlab.options import BenchTrainOptions, RobotName  # light: no torch


@dataclass(kw_only=True)
class BenchSim:
    """Physics steps/s of raw mujoco.batch vs the throwlab simulator layer, measured in one run."""

    robot: RobotName = "quadruped_arm"
    """Robot to simulate."""
    num_envs: int = 1024
    """Number of parallel simulations."""
    num_threads: int = 0
    """Worker threads (0: all CPUs)."""
    decimation: int = 4
    """Physics steps per call (4 x 5 ms = one 50 Hz control step)."""
    rounds: int = 41
    """Paired timing rounds: the rates are each side's best, the ratio the median of the per-round
    ratios with their range (on a shared 2-core machine two 41-round runs agreed within 0.5 % one
    night and 4 % another time, 11-round runs within 3-4 %: docs/benchmarks.md)."""

    def run(self) -> None:
        from throwlab.bench import bench_sim

        if self.num_envs < 1 or self.decimation < 1 or self.rounds < 1:
            raise ValueError("num-envs, decimation and rounds must be >= 1")
        print(
            bench_sim(
                self.robot, self.num_envs, num_threads=self.num_threads, decimation=self.decimation, rounds=self.rounds
            ).report()
        )


@dataclass(kw_only=True)
class BenchEnv:
    """Env steps/s of ThrowEnv under random actions vs raw mujoco.batch stepping, measured in one run."""

    robot: RobotName | None = None
    """Robot to simulate (default: the preset's, or quadruped_arm)."""
    preset: str | None = None
    """Time this preset's env as its training starts (its task, observations and randomisation);
    default: the robot's default env config."""
    num_envs: int = 1024
    """Number of parallel envs."""
    num_threads: int = 0
    """Worker threads (0: all CPUs)."""
    rounds: int = 41
    """Paired timing rounds: the rates are each side's best, the ratio the median of the per-round
    ratios with their range (on a shared 2-core machine two 41-round runs agreed within 0.5 % one
    night and 4 % another time, 11-round runs within 3-4 %: docs/benchmarks.md)."""
    steps_per_round: int = 20
    """50 Hz env steps per round."""
    torch_threads: int = 1
    """torch intra-op threads while the env steps (1: torch's OpenMP workers leave the cores to physics)."""
    sim: Literal["cpu", "warp"] = "cpu"
    """cpu: ThrowEnv vs raw mujoco.batch; warp: ThrowEnv on MuJoCo Warp vs its physics alone (`pip install 'throwlab[gpu]'`)."""
    device: str | None = None
    """--sim warp only: cuda (the default), cuda:K, or cpu (Warp's CPU device: slow, for checks)."""
    sizes: tuple[int, ...] = ()
    """--sim warp only: several env counts in one run (e.g. --sizes 4096 16384); default --num-envs."""

    def run(self) -> None:
        from throwlab.bench import bench_env

        if self.num_envs < 1 or self.rounds < 1 or self.steps_per_round < 1 or self.torch_threads < 1:
            raise ValueError("num-envs, rounds, steps-per-round and torch-threads must be >= 1")
        if self.preset is not None and self.sim == "warp":
            raise ValueError("--preset applies to the CPU benchmark (--sim cpu)")
        from throwlab.presets import get_preset

        robot = self.robot or (get_preset(self.preset).robot if self.preset else "quadruped_arm")
        if self.sim == "warp":
            from throwlab.bench import bench_env_warp

            for n in self.sizes or (self.num_envs,):
                if n < 1:
                    raise ValueError("env counts must be >= 1")
                result = bench_env_warp(
                    robot,
                    n,
                    device=self.device or "cuda",
                    rounds=self.rounds,
                    steps_per_round=self.steps_per_round,
                )
                print(result.report(), flush=True)
            return
        if self.sizes or self.device is not None:
            raise ValueError("--sizes and --device apply to --sim warp (the CPU benchmark runs --num-envs on the CPU)")
        result = bench_env(
            robot,
            self.num_envs,
            num_threads=self.num_threads,
            rounds=self.rounds,
            steps_per_round=self.steps_per_round,
            torch_threads=self.torch_threads,
            preset=self.preset,
        )
        print(result.report())


@dataclass(kw_only=True)
class BenchInstructions:
    """ThrowEnv.step vs raw mujoco.batch counted in CPU instructions (Valgrind's callgrind): the
    time-free figure beside bench env's, valid on a busy machine. Six counted runs: ~25 min at 1024 envs."""

    robot: RobotName = "quadruped_arm"
    """Robot to simulate (its default env config)."""
    num_envs: int = 1024
    """Number of parallel envs."""
    steps: int = 8
    """Counted control steps: each side runs twice, the difference of the two counts over these steps."""
    valgrind: str = "valgrind"
    """The Valgrind executable."""
    keep: str | None = None
    """Keep the six callgrind profiles in this directory (for callgrind_annotate)."""

    def run(self) -> None:
        from pathlib import Path

        from throwlab.bench_instructions import bench_instructions
        from throwlab.config_check import check_writable_dir

        keep = None if self.keep is None else Path(self.keep)
        if keep is not None:
            check_writable_dir(keep)
        result = bench_instructions(
            self.robot,
            self.num_envs,
            steps=self.steps,
            valgrind=self.valgrind,
            keep_dir=keep,
            log=lambda s: print(s, flush=True),
        )
        print(result.report())


@dataclass(kw_only=True)
class BenchParity:
    """C MuJoCo vs MuJoCo Warp (Warp's CPU device) on a throwlab model: qpos agreement after 200 steps."""

    robot: RobotName = "quadruped_arm"
    worlds: int = 64
    """Worlds (each compared with its own C MuJoCo simulation)."""
    noslip: bool = True
    """Keep MuJoCo's no-slip solver (the models' 2 iterations); --no-noslip turns it off in both."""

    def run(self) -> None:
        from throwlab.bench import bench_parity

        if self.worlds < 1:
            raise ValueError("--worlds must be >= 1")
        print(bench_parity(self.robot, self.worlds, noslip=self.noslip).report())


@dataclass(frozen=True, kw_only=True)
class BenchGpu(GpuBenchCfg):
    """The GPU check: ThrowEnv steps/s on MuJoCo Warp vs its physics, C MuJoCo vs Warp parity, a short --paper training."""

    def run(self) -> None:
        from throwlab.bench_gpu import bench_gpu

        bench_gpu(self, log=lambda line: print(line, flush=True))


@dataclass(kw_only=True)
class BenchTrain(BenchTrainOptions):
    """Minutes and env steps until a run first meets its bar: the default 4 m run 0.3 m with >= 90 %
    stable, or (--task general) the robot's general preset the paper's E on its general range."""

    def run(self) -> None:
        from throwlab.bench_train import bench_train_options

        print(bench_train_options(self))


@dataclass(kw_only=True)
class BenchRender:
    """Offscreen frames (play's videos, render's pictures): MuJoCo's default shadow map vs throwlab's, in one run."""

    robot: RobotName = "quadruped_arm"
    frames: int = 20
    """Timed frames of each renderer."""
    width: int = 640
    height: int = 480

    def run(self) -> None:
        from throwlab.render import bench_render

        print(bench_render(self.robot, frames=self.frames, width=self.width, height=self.height))


@dataclass(kw_only=True)
class BenchDeploy:
    """ONNX inference time per step (median, p99) and the 50 Hz runtime loop's jitter, measured in one run."""

    policy: str = "quadruped_arm-distance-4m"
    export_dir: str | None = None
    """An existing export (default: export the policy to a temporary directory)."""
    calls: int = 2000
    """Timed inference calls."""
    seconds: float = 5.0
    """Real-time loop duration."""

    def run(self) -> None:
        from throwlab.bench import bench_deploy

        if self.calls < 1 or not self.seconds > 0:
            raise ValueError("calls must be >= 1 and seconds > 0")
        print(
            bench_deploy(self.policy, export_dir=self.export_dir, inference_calls=self.calls, loop_seconds=self.seconds)
        )
