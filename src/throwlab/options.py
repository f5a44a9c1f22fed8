"""The options a user picks when starting a training run (``throwlab train``'s flags).

Light on purpose (no torch, no MuJoCo): the CLI builds its ``train`` command from
:class:`TrainOptions` before anything heavy is imported; :func:`throwlab.presets.resolve_train_cfg`
turns them into a :class:`~throwlab.train.TrainCfg`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal


@dataclass(kw_only=True)
class TrainOptions:
    """What a user chooses when starting a run: a preset (or a config file) and overrides of it."""

    preset: str = "quadruped_arm-distance-full"
    """ROBOT-TASK-MODE: quadruped_arm|humanoid - distance|general - full|arm."""
    distance: float | None = None
    """Distance task: the (maximum) target distance in m (default 4)."""
    num_envs: int | None = None
    """Parallel envs (default 512 on the CPU; 4096 with --paper)."""
    max_iterations: int | None = None
    """PPO iterations (default 200; 1500 with --paper)."""
    seed: int = 0
    paper: bool = False
    """The paper's GPU-scale settings (4096 envs, 1500 iterations) instead of the CPU preset."""
    gru: bool = False
    """GRU actor and critic instead of MLPs."""
    quick: bool = False
    """A short run that still visibly learns (the README's main job): 60 iterations, ~2 min on 2 cores."""
    stop_at_error: float | None = None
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
    efficiency_changes: bool = True
    """General presets on the CPU: the ballistic guidance observation and, for the humanoid, a stability
    weight of 0.5 (docs/efficiency.md); --no-efficiency-changes trains the paper's observations and rewards."""
