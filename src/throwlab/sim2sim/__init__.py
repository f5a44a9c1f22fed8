"""Sim-to-sim: the deploy runtime (:mod:`throwlab.deploy`) driving a simulated robot.

:class:`MujocoRobot` is a :class:`~throwlab.deploy.runtime.RobotInterface` over one plain MuJoCo
simulation with training's models; :func:`run_throw` runs one throw of an exported policy on it
and scores it like training (:class:`ThrowScorer`); :func:`sim_to_sim` compares an export with
``throwlab eval`` on the same targets; :mod:`~throwlab.sim2sim.replay` records and replays
open-loop joint-target trajectories. Unlike :mod:`throwlab.deploy`, this package needs torch and
MuJoCo: it is the bench the runtime is tested on, not what runs on a robot.
"""

from throwlab.sim2sim.mujoco_robot import MujocoRobot
from throwlab.sim2sim.replay import Trajectory, record_trajectory, replay_in_sim
from throwlab.sim2sim.throws import (
    SimToSimResult,
    ThrowRecord,
    ThrowScorer,
    run_throw,
    sim_to_sim,
    target_world_position,
)

__all__ = [
    "MujocoRobot",
    "SimToSimResult",
    "ThrowRecord",
    "ThrowScorer",
    "Trajectory",
    "record_trajectory",
    "replay_in_sim",
    "run_throw",
    "sim_to_sim",
    "target_world_position",
]
