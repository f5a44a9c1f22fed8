"""Physics backends behind the :class:`~throwlab.sim.protocol.Simulator` protocol."""

from __future__ import annotations

from typing import Literal

from throwlab.robots.specs import RobotSpec
from throwlab.sim.protocol import PhysicsVariation, SimState, Simulator

Backend = Literal["mujoco_cpu", "mujoco_warp"]
BACKENDS: tuple[str, ...] = ("mujoco_cpu", "mujoco_warp")
DEFAULT_DEVICE = {"mujoco_cpu": "cpu", "mujoco_warp": "cuda"}


def make_simulator(
    backend: str, robot: RobotSpec | str, num_envs: int, *, num_threads: int = 0, device: str | None = None
) -> Simulator:
    """Build a backend by name; the engine is imported only here, so task code stays engine-free.

    ``mujoco_cpu``: ``mujoco.batch`` on ``num_threads`` C threads (device ``cpu``).
    ``mujoco_warp``: MuJoCo Warp on ``device`` (default ``cuda``; ``cpu`` runs Warp's CPU device,
    slowly, for parity checks); needs ``pip install 'throwlab[gpu]'``.
    """
    if backend not in BACKENDS:
        raise ValueError(f"unknown simulator backend {backend!r}; choose one of: {', '.join(BACKENDS)}")
    device = device or DEFAULT_DEVICE[backend]
    if backend == "mujoco_cpu":
        if device != "cpu":
            raise ValueError(f"the mujoco_cpu backend runs on device 'cpu', not {device!r} (GPU: mujoco_warp)")
        from throwlab.sim.mujoco_cpu import MujocoBatchSim

        return MujocoBatchSim(robot, num_envs, num_threads=num_threads)
    from throwlab.sim.mujoco_warp import MujocoWarpSim

    return MujocoWarpSim(robot, num_envs, device=device)


__all__ = ["BACKENDS", "DEFAULT_DEVICE", "Backend", "PhysicsVariation", "SimState", "Simulator", "make_simulator"]
