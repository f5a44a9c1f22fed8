"""When a throw's flight starts and when the ball is down: the scoring events, shared by
:class:`~throwlab.tasks.throw.env.ThrowEnv` (batched) and sim-to-sim's
:class:`~throwlab.sim2sim.ThrowScorer` (one throw), so both score a throw at the same moment."""

from __future__ import annotations

import torch

from throwlab import ballistics

BALL_GROUND_TOLERANCE_M = 2e-3
"""The ball is on the ground when its centre is within this (m) of its resting height."""


def ball_on_ground(ball_pos_w_m: torch.Tensor, ball_radius_m: float) -> torch.Tensor:
    """(...,) bool: z_ball ≤ r_ball + 2 mm, for ball positions (..., 3) in the world frame (m)."""
    return ball_pos_w_m[..., 2] <= ball_radius_m + BALL_GROUND_TOLERANCE_M


def flight_started(
    ball_pos_w_m: torch.Tensor, hand_pos_w_m: torch.Tensor, on_ground: torch.Tensor, flight_start_distance_m: float
) -> torch.Tensor:
    """(...,) bool: a released ball is in flight once ‖p_ball − p_hand‖ ≥ d_start (m), or once it is
    on the ground (dropped at the feet); the throw is scored from that sample (E, Eq. 1)."""
    return (torch.linalg.vector_norm(ball_pos_w_m - hand_pos_w_m, dim=-1) >= flight_start_distance_m) | on_ground


def with_parabola_tail_m(
    error_so_far_m: torch.Tensor, last_pos_w_m: torch.Tensor, last_vel_w_m: torch.Tensor, target_w_m: torch.Tensor
) -> torch.Tensor:
    """(...,) E along the simulated flight (m) for a flight whose simulated samples stop early — at
    the episode's or throw's end with the ball still in the air, or in a last partial step the floor
    contact bends: min(E so far, closest approach of the drag-free parabola from the last airborne
    sample (p, v) to the target) (Eq. 1 on the remaining path)."""
    return torch.minimum(error_so_far_m, ballistics.min_distance(last_pos_w_m, last_vel_w_m, target_w_m))
