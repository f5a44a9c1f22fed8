"""Throwing targets: the paper's spherical commands (θ̃, φ, r) and their Cartesian points.

θ̃ = cos(polar angle from +z) ∈ [0, 1]: 0 puts the target on the ground plane, 1 straight up.
φ ∈ [0, 2π) is the azimuth from +x (the robot's forward direction at reset) towards +y. r > 0
is the distance (m) from the origin, which lies on the ground below the base at reset.
"""

from __future__ import annotations

import math

import torch


def spherical_to_cartesian(theta_tilde: torch.Tensor, phi: torch.Tensor, r: torch.Tensor) -> torch.Tensor:
    """(N, 3) target point: r (√(1−θ̃²) cos φ, √(1−θ̃²) sin φ, θ̃)."""
    horizontal = r * torch.sqrt(torch.clamp(1.0 - theta_tilde**2, min=0.0))
    return torch.stack((horizontal * torch.cos(phi), horizontal * torch.sin(phi), r * theta_tilde), dim=-1)


def cartesian_to_spherical(point: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Inverse of :func:`spherical_to_cartesian`: (θ̃ = z/r, φ = atan2(y, x) mod 2π, r = ‖p‖).

    The origin maps to (0, 0, 0).
    """
    r = torch.linalg.vector_norm(point, dim=-1)
    theta_tilde = torch.where(r > 0, point[..., 2] / torch.clamp(r, min=torch.finfo(point.dtype).tiny), 0.0)
    phi = torch.remainder(torch.atan2(point[..., 1], point[..., 0]), 2 * math.pi)
    return theta_tilde, phi, r


def heading_rad(base_quat_w: torch.Tensor) -> torch.Tensor:
    """(N,) yaw ψ (rad) of quaternions (w, x, y, z), ZYX Euler: atan2(2(w z + x y), 1 − 2(y² + z²))."""
    w, x, y, z = base_quat_w.unbind(-1)
    return torch.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def target_position_w(base_pos_w: torch.Tensor, base_quat_w: torch.Tensor, command: torch.Tensor) -> torch.Tensor:
    """(N, 3) world position of commands (N, 3) (θ̃, φ, r) given at a reset.

    The command's frame: origin on the ground below the base, x along the base's heading (yaw of
    ``base_quat_w``, (w, x, y, z)), z up; the target's height is r θ̃ above the ground.
    """
    yaw = heading_rad(base_quat_w)
    local = spherical_to_cartesian(*command.unbind(-1))
    c, s = torch.cos(yaw), torch.sin(yaw)
    return torch.stack(
        (
            base_pos_w[:, 0] + c * local[:, 0] - s * local[:, 1],
            base_pos_w[:, 1] + s * local[:, 0] + c * local[:, 1],
            local[:, 2],
        ),
        dim=-1,
    )


def _check_range(name: str, lo: float, hi: float, lo_bound: float, hi_bound: float) -> None:
    if not (lo_bound <= lo <= hi <= hi_bound):
        raise ValueError(f"{name} range must satisfy {lo_bound} <= low <= high <= {hi_bound}, got ({lo}, {hi})")


def _uniform(n: int, lo: float, hi: float, generator: torch.Generator | None, dtype: torch.dtype) -> torch.Tensor:
    return lo + (hi - lo) * torch.rand(n, generator=generator, dtype=dtype)


def sample_distance_targets(
    n: int,
    r_range_m: tuple[float, float],
    *,
    generator: torch.Generator | None = None,
    dtype: torch.dtype = torch.float32,
) -> torch.Tensor:
    """(n, 3) commands (θ̃, φ, r) of the distance task: θ̃ = φ = 0, r ~ U(r_range)."""
    _check_range("r", *r_range_m, 1e-9, math.inf)
    r = _uniform(n, *r_range_m, generator, dtype)
    zeros = torch.zeros(n, dtype=dtype)
    return torch.stack((zeros, zeros, r), dim=1)


def sample_general_targets(
    n: int,
    r_range_m: tuple[float, float],
    *,
    theta_tilde_range: tuple[float, float] = (0.0, 1.0),
    phi_range_rad: tuple[float, float] = (0.0, 2 * math.pi),
    generator: torch.Generator | None = None,
    dtype: torch.dtype = torch.float32,
) -> torch.Tensor:
    """(n, 3) commands (θ̃, φ, r) of the general task, each uniform in its range."""
    _check_range("r", *r_range_m, 1e-9, math.inf)
    _check_range("theta_tilde", *theta_tilde_range, 0.0, 1.0)
    _check_range("phi", *phi_range_rad, 0.0, 2 * math.pi)
    theta = _uniform(n, *theta_tilde_range, generator, dtype)
    phi = _uniform(n, *phi_range_rad, generator, dtype)
    r = _uniform(n, *r_range_m, generator, dtype)
    return torch.stack((theta, phi, r), dim=1)
