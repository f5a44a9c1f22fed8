"""Reward and termination terms of the throwing task: pure functions of batched state.

Paper §III-C. The reward terms are declared once, in :data:`REWARD_TERMS` (name = the
:class:`~throwlab.tasks.throw.cfg.RewardWeights` field holding its weight λ, when it is paid, its
range, and its function of :class:`RewardInputs`); :class:`~throwlab.tasks.throw.env.ThrowEnv` pays
r = Σ λ_k r_k over the table in its order (r = λ1 r_throw + λ2 r_stab + λ3 r_roll). Adding a term
is one entry here and one weight field.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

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


def joint_overshoot_rad(joint_pos_rad: torch.Tensor, limits_rad: torch.Tensor) -> torch.Tensor:
    """(N,) how far (rad) the joint furthest outside its range is beyond it: max_j max(low_j − q_j,
    q_j − high_j, 0), for joint positions (N, J) and ranges (J, 2) as (low, high). MuJoCo's joint
    limits are soft: a fast swing carries a joint past its range; a real arm meets its end stop."""
    beyond = torch.maximum(limits_rad[:, 0] - joint_pos_rad, joint_pos_rad - limits_rad[:, 1])
    return torch.clamp(beyond.amax(dim=-1), min=0.0)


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


@dataclass(frozen=True)
class RewardInputs:
    """What the reward terms read at one control step, (N,) each; the env fills it after physics."""

    throw_error_m: torch.Tensor
    """E (m) of each env's scored throw (meaningful where ``scored_now`` or ``thrown``)."""
    target_r_m: torch.Tensor
    """The commanded distance r (m)."""
    scored_now: torch.Tensor
    """bool: the throw was scored at this step."""
    episode_finished: torch.Tensor
    """bool: the stability wait after the scored throw ended at this step."""
    thrown: torch.Tensor
    """bool: the throw has been scored in this episode."""
    fell: torch.Tensor
    """bool: the robot has fallen in this episode."""
    base_quat_w: torch.Tensor
    """(N, 4) base orientation (w, x, y, z)."""


Paid = Literal["at_score", "at_episode_end", "every_step"]


@dataclass(frozen=True)
class RewardTermSpec:
    """One reward term: the env pays λ · ``value(inputs)``, λ the ``RewardWeights`` field ``name``."""

    name: str
    """Also the weight's field in :class:`~throwlab.tasks.throw.cfg.RewardWeights`."""
    symbol: str
    paid: Paid
    """at_score: once per throw, at the step it is scored; at_episode_end: once, on the last step;
    every_step: each 50 Hz step (the env may scale it by the control period, ``roll_reward_dt_scaled``)."""
    value_range: str
    value: Callable[[RewardInputs], torch.Tensor]


def _throw_term(x: RewardInputs) -> torch.Tensor:
    return torch.where(x.scored_now, throw_reward(x.throw_error_m, x.target_r_m), 0.0)


def _stability_term(x: RewardInputs) -> torch.Tensor:
    return stability_reward(x.episode_finished, x.thrown, x.fell)


def _roll_term(x: RewardInputs) -> torch.Tensor:
    return roll_reward(base_roll_rad(x.base_quat_w)).to(torch.float32)


REWARD_TERMS: tuple[RewardTermSpec, ...] = (
    RewardTermSpec("throw", "r_throw", "at_score", "[0, 1]", _throw_term),
    RewardTermSpec("stability", "r_stab", "at_episode_end", "{0, 1}", _stability_term),
    RewardTermSpec("roll", "r_roll", "every_step", "(-1, 0.081]", _roll_term),
)
"""The task's reward, in the order the env sums it."""
