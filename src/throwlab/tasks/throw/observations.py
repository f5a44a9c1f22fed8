"""Observation terms (paper §III-D) and the layout saved with every checkpoint and export.

Each term is a pure function of batched state. A group is an ordered list of named terms; its
:class:`ObsLayout` records every term's slice, scale and noise, so deploy code can rebuild the
vector from the same names. Observed value = scale · (term + noise).

Groups:

- ``policy`` (actor, the paper's state): base linear velocity from the IMU, the command, joint
  positions relative to home, joint velocities, the previous action, the ball-released flag and
  the displacement E the throw would score if the ball left the hand now (privileged; the
  curriculum replaces it by noise of the same distribution); switchable: the base roll and each
  foot's pitch in the world frame (off by default, as in the paper's tuned policy), and the
  ballistic guidance (beyond the paper, off by default): the release-velocity error, what the held
  ball's velocity lacks to hit the target, computable on a robot from forward kinematics and the
  base-velocity estimate.
- ``critic``: the policy terms without noise and with the true E, plus privileged terms only a
  simulator knows: base height, gravity in the base frame, base angular velocity, ball position
  relative to the hand and ball velocity, times since reset and release, and the curriculum's
  body-action scale and stability wait.
"""

from __future__ import annotations

import torch

from throwlab.ballistics import hitting_velocity, min_distance
from throwlab.obs_layout import ObsLayout, ObsTerm, build_layout
from throwlab.sim import PhysicsVariation

__all__ = ["ObsLayout", "ObsTerm", "build_layout"]  # re-exported: the layout lives in a torch-free module


def command_obs(command: torch.Tensor) -> torch.Tensor:
    """(N, 4) (θ̃, cos φ, sin φ, r in m): the command with φ on the unit circle.

    φ ∈ [0, 2π) wraps at straight ahead, where the general task's targets are densest in use; its
    cosine and sine are continuous there (the paper observes φ itself).
    """
    theta, phi, r = command.unbind(-1)
    return torch.stack((theta, torch.cos(phi), torch.sin(phi), r), dim=-1)


def joint_pos_rel(joint_pos: torch.Tensor, home_joint_pos: torch.Tensor) -> torch.Tensor:
    """(N, J) q − q_home (rad)."""
    return joint_pos - home_joint_pos


def projected_gravity_b(base_quat_w: torch.Tensor) -> torch.Tensor:
    """(N, 3) unit gravity direction in the base frame: R(q)ᵀ (0, 0, −1), quat (w, x, y, z)."""
    w, x, y, z = base_quat_w.unbind(-1)
    return torch.stack((-2.0 * (x * z - w * y), -2.0 * (y * z + w * x), -(1.0 - 2.0 * (x * x + y * y))), dim=-1)


def foot_pitch_w_rad(foot_quat_w: torch.Tensor) -> torch.Tensor:
    """(N, F) pitch (rad) of each foot in the world frame, ZYX Euler: asin(2(w y − x z)), quat (w, x, y, z).

    The angle by which the foot's x axis points below the horizontal (positive: toes down),
    whatever the foot's yaw: the paper's "global foot pitch" state (a tuned switch). For a point
    (sphere) foot it is the pitch of the lower leg the foot is fixed to.
    """
    w, x, y, z = foot_quat_w.unbind(-1)
    return torch.asin(torch.clamp(2.0 * (w * y - x * z), -1.0, 1.0))


def displacement_if_released_m(
    ball_pos_w: torch.Tensor, ball_vel_w: torch.Tensor, target_w: torch.Tensor
) -> torch.Tensor:
    """(N,) E (m) of a drag-free flight from the ball's state now (paper Eq. 1): the throw's error if
    the ball left the hand at this instant (for a held ball, its velocity is the hand's)."""
    return min_distance(ball_pos_w, ball_vel_w, target_w)


def release_velocity_error_c(
    ball_pos_w: torch.Tensor,
    ball_vel_w: torch.Tensor,
    target_w: torch.Tensor,
    command_yaw_rad: torch.Tensor,
    released: torch.Tensor,
) -> torch.Tensor:
    """(N, 3) Δv = R_z(−ψ₀) (v_hit − v_ball) (m/s) in the command frame (heading ψ₀ at the reset),
    0 once the ball has left the hand.

    v_hit is the drag-free release velocity from the ball's position that passes through the
    target, the one nearest the ball's velocity now (:func:`throwlab.ballistics.hitting_velocity`;
    for a ball at rest the minimum-speed throw). Releasing when Δv = 0 hits the target, so the
    term tells the policy which way and how much faster the hand must move, where the privileged
    E only says how far it would miss.
    """
    dv = hitting_velocity(ball_pos_w, target_w, ball_vel_w) - ball_vel_w
    c, s = torch.cos(command_yaw_rad), torch.sin(command_yaw_rad)
    dv_c = torch.stack((c * dv[:, 0] + s * dv[:, 1], -s * dv[:, 0] + c * dv[:, 1], dv[:, 2]), dim=-1)
    return torch.where(released[:, None], 0.0, dv_c)


def release_velocity_error_t(
    ball_pos_w: torch.Tensor,
    ball_vel_w: torch.Tensor,
    target_w: torch.Tensor,
    command_yaw_rad: torch.Tensor,
    phi_rad: torch.Tensor,
    released: torch.Tensor,
) -> torch.Tensor:
    """(N, 3) Δv_t = R_z(−(ψ₀ + φ)) (v_hit − v_ball) (m/s) in the throw's target frame: x along
    the commanded azimuth φ (from the heading ψ₀ at the reset), y to its left, z up; 0 once the ball
    has left the hand.

    :func:`release_velocity_error_c` turned by −φ: the same guidance, with its entries along and
    across the throw whatever its direction (a throw behind the robot needs no rotation by the
    policy to read its sideways error).
    """
    return release_velocity_error_c(ball_pos_w, ball_vel_w, target_w, command_yaw_rad + phi_rad, released)


def robot_physics(physics: PhysicsVariation) -> torch.Tensor:
    """(N, 9) the robot's physics departures from its model (privileged): (k_p − 1, k_d − 1,
    τ_c − 1, μ − 1, m − 1, Δc_x, Δc_y, Δc_z, m_ball − 1), each factor relative to the model's
    value and the base's CoM offset Δc in m; all zero on the model itself."""
    factors = (
        physics.kp_scale,
        physics.kd_scale,
        physics.torque_scale,
        physics.friction_scale,
        physics.link_mass_scale,
    )
    return torch.cat(
        (
            torch.stack(factors, dim=-1) - 1.0,
            physics.base_com_offset_m,
            physics.ball_mass_scale[:, None] - 1.0,
        ),
        dim=-1,
    ).to(torch.float32)


def blend_with_noise(value: torch.Tensor, blend: float, generator: torch.Generator) -> torch.Tensor:
    """Replace each entry, with probability ``blend``, by the entry of a random env.

    The replacement has exactly the batch's distribution of the value (the paper's "noise of equal
    distribution") but no relation to the env's own state: at ``blend`` = 1 the observation carries
    no information.
    """
    if blend <= 0.0:
        return value
    n = value.shape[0]
    pick = torch.rand(n, generator=generator) < blend
    donor = torch.randint(0, n, (n,), generator=generator)
    return torch.where(pick.view(-1, *([1] * (value.dim() - 1))), value[donor], value)


def blend_with_pool(value: torch.Tensor, blend: float, pool: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """Replace each entry, with probability ``blend``, by a random sample of ``pool`` (1-D).

    The evaluation / deployment form of :func:`blend_with_noise`: ``pool`` holds samples of the
    value's distribution recorded over whole episodes, so the noise does not depend on the other
    envs (which in an evaluation start in step and, without randomisation, are identical).
    """
    if blend <= 0.0:
        return value
    n = value.shape[0]
    pick = torch.rand(n, generator=generator) < blend
    sample = pool[torch.randint(0, pool.numel(), value.shape, generator=generator)].to(value.dtype)
    return torch.where(pick.view(-1, *([1] * (value.dim() - 1))), sample, value)
