"""The narrow interface between task code and a physics engine.

Task code (``throwlab.tasks``) talks only to a :class:`Simulator`; it never imports ``mujoco``.
A backend owns N independent copies of one robot with a ball and exposes their state as torch
tensors. The CPU backend is :class:`throwlab.sim.mujoco_cpu.MujocoBatchSim`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import torch

from throwlab.robots.specs import RobotSpec


@dataclass(frozen=True)
class SimState:
    """Live views of the simulations' state, updated in place by every ``step`` and ``reset``.

    All tensors have a leading env dimension N. World frame ``_w``: z up, origin on the floor
    below the base's start position; body frame ``_b``: the base's frame. Tensors that are views
    of the engine's memory (zero-copy) must be treated as read-only.
    """

    base_pos_w: torch.Tensor
    """(N, 3) base position (m)."""
    base_quat_w: torch.Tensor
    """(N, 4) base orientation, quaternion (w, x, y, z)."""
    base_lin_vel_w: torch.Tensor
    """(N, 3) base linear velocity (m/s), world frame."""
    base_ang_vel_b: torch.Tensor
    """(N, 3) base angular velocity (rad/s), base frame."""
    base_lin_vel_b: torch.Tensor
    """(N, 3) base linear velocity (m/s) in the base frame, as the IMU's velocimeter reads it."""
    joint_pos: torch.Tensor
    """(N, num_actuators) actuated joint positions (rad), in RobotSpec.actuated_joints order."""
    joint_vel: torch.Tensor
    """(N, num_actuators) actuated joint velocities (rad/s)."""
    hand_pos_w: torch.Tensor
    """(N, 3) hand site position (m)."""
    hand_quat_w: torch.Tensor
    """(N, 4) hand site orientation (w, x, y, z)."""
    hand_lin_vel_w: torch.Tensor
    """(N, 3) hand site linear velocity (m/s)."""
    ball_pos_w: torch.Tensor
    """(N, 3) ball centre position (m)."""
    ball_lin_vel_w: torch.Tensor
    """(N, 3) ball linear velocity (m/s)."""
    ball_held: torch.Tensor
    """(N,) float, 1 while the ball is held at the hand (point constraint active)."""
    robot_floor_contacts: torch.Tensor
    """(N,) number of contacts between the floor and any robot geom."""
    foot_floor_contacts: torch.Tensor
    """(N, num_feet) number of contacts between the floor and each foot geom."""
    foot_quat_w: torch.Tensor
    """(N, num_feet, 4) orientation (w, x, y, z) of each foot geom, RobotSpec.foot_geoms order."""
    time_s: torch.Tensor
    """(N,) simulated time since the env's last reset (s)."""

    @property
    def nonfoot_contact(self) -> torch.Tensor:
        """(N,) bool: some robot geom other than a foot touches the floor."""
        return (self.robot_floor_contacts - self.foot_floor_contacts.sum(dim=1)) > 0.5


@dataclass(frozen=True)
class PhysicsVariation:
    """Per-env departures of the simulated robot from its model (n envs), each relative to the
    model's own value, so that writing one never compounds an earlier one. Each field says which
    MuJoCo model field it changes (``docs/robustness.md``).
    """

    kp_scale: torch.Tensor
    """(n,) factor on every drive's position gain kp (N·m/rad): ``actuator_gainprm`` (and the
    servo's ``biasprm``)."""
    kd_scale: torch.Tensor
    """(n,) factor on every drive's velocity gain kd (N·m·s/rad)."""
    torque_scale: torch.Tensor
    """(n,) factor on every drive's torque limit τc (N·m): ``actuator_forcerange``. A DC motor's
    torque-speed line (stall torque, no-load speed) is left as it is."""
    friction_scale: torch.Tensor
    """(n,) factor on the sliding friction of the floor and of every robot geom (``geom_friction``;
    MuJoCo takes a contact's friction as the larger of its two geoms', so every contact's scales)."""
    link_mass_scale: torch.Tensor
    """(n,) factor on the mass and rotational inertia of every robot body (``body_mass``,
    ``body_inertia``): the same density everywhere, a heavier build."""
    base_com_offset_m: torch.Tensor
    """(n, 3) offset (m) of the base's centre of mass in its frame (``body_ipos``)."""
    ball_mass_scale: torch.Tensor
    """(n,) factor on the ball's mass and inertia."""
    ball_radius_scale: torch.Tensor
    """(n,) factor on the ball's radius (its collision sphere; its inertia follows r²)."""

    @classmethod
    def nominal(cls, n: int) -> PhysicsVariation:
        ones = torch.ones(n, dtype=torch.float64)
        return cls(
            kp_scale=ones,
            kd_scale=ones,
            torque_scale=ones,
            friction_scale=ones,
            link_mass_scale=ones,
            base_com_offset_m=torch.zeros(n, 3, dtype=torch.float64),
            ball_mass_scale=ones,
            ball_radius_scale=ones,
        )


@runtime_checkable
class Simulator(Protocol):
    """N simulations of one robot and ball, stepped together."""

    robot: RobotSpec
    num_envs: int
    num_actuators: int
    physics_dt_s: float
    device: torch.device
    ball_radius_m: float

    @property
    def state(self) -> SimState:
        """Live state views (see :class:`SimState`)."""
        ...

    @property
    def home_joint_pos(self) -> torch.Tensor:
        """(num_actuators,) home joint targets (rad)."""
        ...

    @property
    def rest_joint_pos(self) -> torch.Tensor:
        """(num_actuators,) joint positions (rad) a reset starts from: home, settled under gravity."""
        ...

    @property
    def joint_pos_limits(self) -> torch.Tensor:
        """(num_actuators, 2) lower and upper joint limits (rad)."""
        ...

    def reset(
        self,
        env_ids: torch.Tensor,
        joint_pos_offset: torch.Tensor | None = None,
        base_lin_vel_w: torch.Tensor | None = None,
    ) -> None:
        """Reset envs to the home keyframe, ball in hand and targets at home.

        ``joint_pos_offset`` (n, num_actuators) is added to ``rest_joint_pos`` (clipped to
        the joint limits); ``base_lin_vel_w`` (n, 3) sets the initial base velocity.
        """
        ...

    def set_joint_targets(self, targets: torch.Tensor) -> None:
        """Absolute joint-position targets (N, num_actuators), in rad, held until the next call."""
        ...

    def release_ball(self, env_ids: torch.Tensor) -> None:
        """Release the hold constraint: from the next physics step the ball flies free."""
        ...

    def set_base_mass(self, env_ids: torch.Tensor, mass_kg: torch.Tensor) -> None:
        """Per-env base body mass (n,), for domain randomisation."""
        ...

    @property
    def nominal_base_mass_kg(self) -> float: ...

    def set_physics(self, env_ids: torch.Tensor, variation: PhysicsVariation) -> None:
        """Give the envs ``env_ids`` (n,) the model ``variation`` describes (relative to the model
        as loaded; the base mass that :meth:`set_base_mass` sets afterwards overrides its scale)."""
        ...

    def step(self, decimation: int) -> torch.Tensor:
        """Advance every env by ``decimation`` physics steps, the actuator model applied at each.

        Returns (N,) bool: envs whose simulation diverged (NaN/Inf or a MuJoCo instability
        warning) during this call. Their state is not meaningful; reset them.
        """
        ...
