"""All per-env memory of the throwing task in one explicit object, and what the env reports of it.

:class:`ThrowState`: :class:`ThrowEnv` updates it in one place per step; reward, termination and
observation functions read it and never keep state of their own. Step counters count 50 Hz
control steps since the env's last reset. :class:`EpisodeOutcomes` (each step's ended episodes,
``extras["outcomes"]``) and :class:`EpisodeStats` (sums since the last ``pop_stats``) are read
out of it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import torch

from throwlab.obs_terms import ACTION_HISTORY_STEPS, JOINT_HISTORY_STEPS


@dataclass(kw_only=True)
class ThrowState:
    """(N, ...) tensors, one row per env."""

    command: torch.Tensor
    """(N, 3) target command (θ̃, φ, r): θ̃ = cos(polar), φ azimuth (rad), r distance (m)."""
    command_obs: torch.Tensor
    """(N, 4) the command as observed, (θ̃, cos φ, sin φ, r); fixed for the episode."""
    target_pos_w: torch.Tensor
    """(N, 3) target point A (m), world frame (the start frame shifted to the base's start position)."""
    command_yaw_rad: torch.Tensor
    """(N,) heading ψ₀ (rad) of the base at the reset: the command frame's x axis, in the world."""
    step: torch.Tensor
    """(N,) long: control steps since reset (rsl_rl's ``episode_length_buf``)."""
    cut_at_step: torch.Tensor
    """(N,) long: the step at which this episode times out early (0: none, the episode length
    applies; :meth:`ThrowEnv.stagger_episodes`)."""
    action: torch.Tensor
    """(N, num_actions) the policy's last action, as received (unclipped)."""
    action_history: torch.Tensor
    """(N, ACTION_HISTORY_STEPS · num_actions) the actions before it, newest first (kept only
    where the env observes them; zero otherwise)."""
    joint_history: torch.Tensor
    """(N, JOINT_HISTORY_STEPS · 2 · num_joints) the ``joint_pos_rel`` and ``joint_vel`` entries
    of the policy's observations at its previous control steps, as observed, newest first (kept
    only where the env observes them; zero otherwise)."""
    release_cmd_step: torch.Tensor
    """(N,) long: step at which the release was commanded, −1 before."""
    released: torch.Tensor
    """(N,) bool: the ball has left the hand."""
    release_step: torch.Tensor
    """(N,) long: step at which the ball left the hand, −1 before."""
    release_delay_steps: torch.Tensor
    """(N,) long: control steps from the release command to the ball leaving the hand, this
    episode's (``release_delay_s``, offset by the randomisation's ``release_delay_jitter_s``)."""
    release_speed_mps: torch.Tensor
    """(N,) ball speed (m/s) when it left the hand."""
    in_flight: torch.Tensor
    """(N,) bool: the ball has been at least ``flight_start_distance_m`` from the hand."""
    throw_scored: torch.Tensor
    """(N,) bool: r_throw has been paid (once per episode)."""
    throw_error_m: torch.Tensor
    """(N,) E (m) of the scored throw; running minimum along the flight in ``simulated`` mode."""
    flight_error_m: torch.Tensor
    """(N,) closest approach (m) of the simulated ball path to the target so far (both modes)."""
    flight_landed: torch.Tensor
    """(N,) bool: the simulated flight has reached the ground."""
    flight_last_pos_w: torch.Tensor
    """(N, 3) ball position (m) at the previous step of the simulated flight."""
    flight_last_vel_w: torch.Tensor
    """(N, 3) ball velocity (m/s) at the previous step of the simulated flight."""
    fell: torch.Tensor
    """(N,) bool: a non-foot link touched the ground or the base height left range this episode
    (or, where the config sets their limits, the base tilted or a joint went past its range)."""
    max_joint_overshoot_rad: torch.Tensor
    """(N,) the furthest (rad) any body or arm joint has been beyond its range this episode (0 within)."""

    @classmethod
    def zeros(cls, num_envs: int, num_actions: int, num_joints: int, device: torch.device) -> ThrowState:
        def f(*shape: int) -> torch.Tensor:
            return torch.zeros(num_envs, *shape, device=device)

        def i() -> torch.Tensor:
            return torch.zeros(num_envs, dtype=torch.long, device=device)

        def b() -> torch.Tensor:
            return torch.zeros(num_envs, dtype=torch.bool, device=device)

        return cls(
            command=f(3),
            command_obs=f(4),
            target_pos_w=f(3),
            command_yaw_rad=f(),
            step=i(),
            cut_at_step=i(),
            action=f(num_actions),
            action_history=f(ACTION_HISTORY_STEPS * num_actions),
            joint_history=f(JOINT_HISTORY_STEPS * 2 * num_joints),
            release_cmd_step=i() - 1,
            released=b(),
            release_step=i() - 1,
            release_delay_steps=i(),
            release_speed_mps=f(),
            in_flight=b(),
            throw_scored=b(),
            throw_error_m=f(),
            flight_error_m=f(),
            flight_landed=b(),
            flight_last_pos_w=f(3),
            flight_last_vel_w=f(3),
            fell=b(),
            max_joint_overshoot_rad=f(),
        )

    def clear(self, env_ids: torch.Tensor) -> None:
        """Start new episodes in ``env_ids``: every field back to its initial value (commands too)."""
        for f in fields(self):
            # index_fill_: the same values as ``value[env_ids] = …`` in fewer dispatches
            getattr(self, f.name).index_fill_(0, env_ids, -1 if f.name in ("release_cmd_step", "release_step") else 0)


@dataclass(frozen=True)
class EpisodeOutcomes:
    """Per-env outcome of the episodes that ended in the last step (read before the reset)."""

    ended: torch.Tensor
    """(N,) bool: the env's episode ended in the last step (divergences excluded)."""
    thrown: torch.Tensor
    """(N,) bool: its throw was scored."""
    throw_error_m: torch.Tensor
    """(N,) E (m) of its throw (meaningless where not thrown)."""
    release_speed_mps: torch.Tensor
    stable: torch.Tensor
    """(N,) bool: r_stab = 1."""
    fell: torch.Tensor
    target_r_m: torch.Tensor
    simulated_error_m: torch.Tensor
    """(N,) closest approach (m) of the simulated ball path to the target (where thrown); a flight
    the episode's end cut short is completed by the drag-free parabola from its last sample."""
    flight_truncated: torch.Tensor
    """(N,) bool: the episode ended before the ball reached the ground."""
    release_commanded: torch.Tensor
    released: torch.Tensor
    timed_out: torch.Tensor
    max_joint_overshoot_rad: torch.Tensor
    """(N,) the furthest (rad) a body or arm joint went beyond its range during the episode."""
    ball_to_target_m: torch.Tensor
    """(N,) the ball's distance (m) from the target when the episode ended: what a target that was
    not thrown at is missed by (the ball in the hand, or wherever it fell)."""


@dataclass
class EpisodeStats:
    """Sums since the last :meth:`ThrowEnv.pop_stats` (what a curriculum decides on)."""

    episodes: int = 0
    """Episodes that ended (diverged ones excluded)."""
    throws: int = 0
    """Throws scored."""
    throw_reward_sum: float = 0.0
    """Σ r_throw over ended episodes (0 for an episode without a throw)."""
    throw_error_sum_m: float = 0.0
    """Σ E over scored throws (m)."""
    stable: int = 0
    """Ended episodes with r_stab = 1."""
    falls: int = 0
    timeouts: int = 0
    divergences: int = 0

    @property
    def accuracy(self) -> float:
        """Mean r_throw per ended episode, in [0, 1]."""
        return self.throw_reward_sum / self.episodes if self.episodes else 0.0

    @property
    def stability(self) -> float:
        """Share of ended episodes with r_stab = 1."""
        return self.stable / self.episodes if self.episodes else 0.0

    @property
    def mean_throw_error_m(self) -> float:
        return self.throw_error_sum_m / self.throws if self.throws else math.nan
