"""Physics backends behind the :class:`~throwlab.sim.protocol.Simulator` protocol."""

from __future__ import annotations

from typing import Literal

from throwlab.robots.specs import RobotSpec
from throwlab.sim.protocol import SimState, Simulator

Backend = Literal["mujoco_cpu"]
BACKENDS: tuple[str, ...] = ("mujoco_cpu",)


def make_simulator(backend: str, robot: RobotSpec | str, num_envs: int, *, num_threads: int = 0) -> Simulator:
    """Build a backend by name; the engine is imported only here, so task code stays engine-free."""
    if backend == "mujoco_cpu":
        from throwlab.sim.mujoco_cpu import MujocoBatchSim

        return MujocoBatchSim(robot, num_envs, num_threads=num_threads)
    raise ValueError(f"unknown simulator backend {backend!r}; choose one of: {', '.join(BACKENDS)}")


__all__ = ["BACKENDS", "Backend", "SimState", "Simulator", "make_simulator"]
