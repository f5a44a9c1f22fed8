"""What a robot driver gives and takes each tick: :class:`RobotState` readings, the :class:`RobotInterface` protocol (a :class:`SteppedRobot` for a simulation) and the :class:`TickOutput` sent to it (numpy only)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np


@dataclass(frozen=True)
class RobotState:
    """One reading of the robot, in the contract's joint order."""

    joint_pos_rad: np.ndarray
    """(J,) actuated joint positions."""
    joint_vel_rad_s: np.ndarray
    """(J,) actuated joint velocities."""
    base_lin_vel_b_mps: np.ndarray
    """(3,) base linear velocity in the base (IMU) frame."""
    projected_gravity_b: np.ndarray
    """(3,) unit gravity direction in the base frame ((0, 0, −1) when level), from the IMU."""
    stamp_s: float
    """Time of the reading (s, any monotonic clock); a reading not newer than the last is stale."""
    foot_pitch_w_rad: np.ndarray | None = None
    """(F,) pitch of each foot in the world frame (rad, positive toes down), in the contract's
    ``foot_names`` order; needed only by a policy that observes ``foot_pitch_w`` (from the base
    orientation estimate and the legs' forward kinematics)."""
    ball_pos_c_m: np.ndarray | None = None
    """(3,) the held ball's position (m) in the throw's command frame: origin on the ground below
    the base when the throw started (:meth:`ThrowController.reset`), x along the base's heading
    then, z up; from the arm's forward kinematics and the base's pose estimate. Needed only by a
    policy that observes ``release_velocity_error`` (the ballistic guidance)."""
    ball_vel_c_mps: np.ndarray | None = None
    """(3,) the held ball's velocity (m/s) in the same frame (forward kinematics with the joint
    velocities, plus the base's velocity estimate); with ``ball_pos_c_m``."""
    age_s: float | None = None
    """How old the reading is (s) when ``read_state`` returns it: the sensors' and estimator's
    latency, where the driver knows it (hardware timestamps); None: unknown. The runtime holds the
    pose on a reading older than the policy was trained for (``PolicyContract.max_sensor_latency_s``)."""


@runtime_checkable
class RobotInterface(Protocol):
    """What the runtime needs from a robot: read state, write joint targets, command the release."""

    def read_state(self) -> RobotState | None:
        """The latest reading (None if there is none)."""
        ...

    def write_joint_targets(self, targets_rad: np.ndarray) -> None:
        """(J,) joint position targets for the robot's PD controllers."""
        ...

    def command_release(self) -> None:
        """Open the hand (the ball leaves it about ``release_delay_s`` later)."""
        ...

    # Optional: a robot may declare ``actuator_model: str`` (the name of the actuator model it
    # is or simulates, e.g. MujocoRobot's). :func:`run_loop` then refuses a policy trained for
    # another model before it sends a single target.


@runtime_checkable
class SteppedRobot(RobotInterface, Protocol):
    """A simulated robot: time passes only when the loop advances it."""

    def advance(self, duration_s: float) -> None: ...


@dataclass(frozen=True)
class TickOutput:
    joint_targets_rad: np.ndarray
    release: bool
    """Command the release this tick."""
    holding: bool
