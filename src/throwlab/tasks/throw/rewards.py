"""Reward and termination terms of the throwing task: pure functions of batched state.

Paper §III-C. Every term returns an (N,) tensor; :class:`~throwlab.tasks.throw.env.ThrowEnv`
combines them as r = λ1 r_throw + λ2 r_stab + λ3 r_roll.
"""

from __future__ import annotations

import torch


def throw_reward(throw_error_m: torch.Tensor, target_r_m: torch.Tensor) -> torch.Tensor:
    """r_throw = 1 − min(E / r, 1) (paper §III-C, E from Eq. 1): 1 for a hit, 0 for E ≥ r (m, m)."""
    return 1.0 - torch.clamp(throw_error_m / target_r_m, max=1.0)


def stability_reward(episode_finished: torch.Tensor, thrown: torch.Tensor, fell: torch.Tensor) -> torch.Tensor:
    """r_stab ∈ {0, 1} (paper §III-C): 1 on the episode's last step iff the ball was thrown, the
    stability wait after release has passed, and no non-foot link touched the ground nor did the
    base height leave its range during the episode."""
    return (episode_finished & thrown & ~fell).to(torch.float32)


def base_roll_rad(base_quat_w: torch.Tensor) -> torch.Tensor:
    """Roll angle (rad) of the base, ZYX Euler: atan2(2(w x + y z), 1 − 2(x² + y²)); quat (w, x, y, z)."""
    w, x, y, z = base_quat_w.unbind(-1)
    return torch.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))


def roll_reward(roll_rad: torch.Tensor) -> torch.Tensor:
    """r_roll = (exp(1 − |roll|/0.1) − 1) / (1 + exp(−10(|roll| − 0.3))) (paper, humanoid), every step.

    Positive (≤ 0.081) while |roll| < 0.1 rad, negative beyond, tending to −1 for large roll.
    """
    a = torch.abs(roll_rad)
    return (torch.exp(1.0 - a / 0.1) - 1.0) / (1.0 + torch.exp(-10.0 * (a - 0.3)))


def base_tilt_rad(base_quat_w: torch.Tensor) -> torch.Tensor:
    """Angle (rad) between the base z axis and up: arccos(1 − 2(x² + y²)), the z component of the
    base z axis in the world; quat (w, x, y, z). The deploy runtime's tilt, from the same axis."""
    w, x, y, z = base_quat_w.unbind(-1)
    return torch.arccos(torch.clamp(1.0 - 2.0 * (x * x + y * y), -1.0, 1.0))


def fallen(
    robot_nonfoot_contact: torch.Tensor,
    base_height_m: torch.Tensor,
    height_range_m: tuple[float, float],
    base_tilt: torch.Tensor | None = None,
    max_tilt_rad: float | None = None,
) -> torch.Tensor:
    """Fall: a non-foot link touches the ground, or base height ∉ [low, high] (m), or (where
    ``max_tilt_rad`` is given) the base tilt exceeds it (rad)."""
    lo, hi = height_range_m
    out = robot_nonfoot_contact | (base_height_m < lo) | (base_height_m > hi)
    if max_tilt_rad is not None:
        if base_tilt is None:
            raise ValueError("max_tilt_rad needs base_tilt")
        out = out | (base_tilt > max_tilt_rad)
    return out
