"""What the deploy runtime observes: the optional readings each observation term needs and how each
term a policy may observe is built from the controller's own state and one reading (the value
before the contract's scale; :class:`throwlab.deploy.runtime.ThrowController` applies it)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from throwlab import guidance
from throwlab.deploy.contract import PolicyContract
from throwlab.deploy.robot import RobotState
from throwlab.obs_terms import GUIDANCE_TERMS

if TYPE_CHECKING:
    from throwlab.deploy.runtime import ThrowController


@dataclass(frozen=True)
class TermReading:
    """An optional :class:`RobotState` field an observation term is built from."""

    term: str
    """The observation term (:data:`~throwlab.deploy.contract.KNOWN_TERMS`)."""
    field: str
    """The :class:`RobotState` attribute."""
    what: str
    """What the field must hold, for the one-line error."""
    size: Callable[[PolicyContract], int]
    """Its length for a contract."""
    until_release: bool = False
    """Needed only while the ball is held (the term is 0 once it has left the hand)."""

    def check(self, state: RobotState, contract: PolicyContract, released: bool) -> str:
        """'' if the reading has the field in the right shape, else why the pose is held."""
        if self.until_release and released:
            return ""
        value, shape = getattr(state, self.field), (self.size(contract),)
        if value is not None and np.shape(value) == shape:
            return ""
        got = None if value is None else np.shape(value)
        return f"the policy observes {self.term}: RobotState.{self.field} must be {self.what} {shape}; got {got}"


# The optional readings each observation term needs, one declaration per term (the required
# fields, joint state and IMU, are the SafetyMonitor's). A reading without one holds the pose.
TERM_READINGS: dict[str, tuple[TermReading, ...]] = {
    term: tuple(
        TermReading(term, name, f"the held ball's {what} in the throw's command frame", lambda c: 3, True)
        for name, what in (("ball_pos_c_m", "position (m)"), ("ball_vel_c_mps", "velocity (m/s)"))
    )
    for term in GUIDANCE_TERMS
} | {
    "foot_pitch_w": (
        TermReading(
            "foot_pitch_w",
            "foot_pitch_w_rad",
            "the pitch (rad) of each foot in foot_names order",
            lambda c: len(c.foot_names),
        ),
    ),
}


def _roll_from_gravity_rad(g_b: np.ndarray) -> float:
    """Roll from the IMU's gravity direction: atan2(−g_y, −g_z), the ZYX roll of the base."""
    return math.atan2(-float(g_b[1]), -float(g_b[2]))


# How the runtime builds each term a policy may observe (throwlab.obs_terms.DEPLOYABLE_TERMS),
# from the controller's own state and one reading; the value before the contract's scale.
OBSERVATION_BUILDERS: dict[str, Callable[[ThrowController, RobotState], object]] = {
    "base_lin_vel_b": lambda c, s: s.base_lin_vel_b_mps,
    "command": lambda c, s: c.command,
    "joint_pos_rel": lambda c, s: np.asarray(s.joint_pos_rad) - c.home,
    "joint_vel": lambda c, s: s.joint_vel_rad_s,
    "prev_action": lambda c, s: c.prev_action,
    "ball_released": lambda c, s: (1.0 if c.released else 0.0,),
    # The privileged E is not measurable: a draw from the policy's recorded distribution of E.
    "displacement_if_released": lambda c, s: (c.samples[c.rng.integers(len(c.samples))],),
    "base_roll": lambda c, s: (_roll_from_gravity_rad(s.projected_gravity_b),),
    "foot_pitch_w": lambda c, s: s.foot_pitch_w_rad,
    "release_velocity_error": lambda c, s: (
        np.zeros(3) if c.released else guidance.release_velocity_error(s.ball_pos_c_m, s.ball_vel_c_mps, c.target_c)
    ),
    "release_velocity_error_t": lambda c, s: (
        np.zeros(3)
        if c.released
        else guidance.to_target_frame(
            guidance.release_velocity_error(s.ball_pos_c_m, s.ball_vel_c_mps, c.target_c), c.phi_rad
        )
    ),
    # The gripper's opening delay the controller was given (measured on the robot).
    "release_delay": lambda c, s: (c.release_delay_s,),
    # The robot's latencies: the reading's own age where the driver reports it, else the sensor
    # latency the controller was given; the actuation latency it was given (both measured).
    "latency": lambda c, s: (c.reading_age_s(s), c.actuation_latency_s),
    # The actions it sent before the last, newest first (its own memory).
    "action_history": lambda c, s: c.action_history,
    # The joint entries it observed at its previous ticks, newest first (its own memory; at a
    # throw's first tick the current ones, written by ThrowController._observe_joint_history).
    "joint_history": lambda c, s: c.joint_history if c.joint_history is not None else 0.0,
}


def command_obs(theta_tilde: float, phi_rad: float, r_m: float) -> np.ndarray:
    """(θ̃, cos φ, sin φ, r): the command as the policy observes it (see ThrowEnv's observations)."""
    return np.array([theta_tilde, math.cos(phi_rad), math.sin(phi_rad), r_m])
