"""Ballistic release guidance (beyond the paper), in numpy: shared by the env and the torch-free runtime.

The guidance observation tells a throwing policy what the held ball's velocity lacks to hit the
target from where the ball is now. It needs only what a robot can compute: the ball's position
and velocity in the hand (forward kinematics of the arm, and the base's pose and velocity from
its state estimate) and the commanded target, all in the throw's command frame (origin on the
ground below the base at the throw's start, x along the base's heading then, z up).
"""

from __future__ import annotations

import functools
import math

import numpy as np

GRAVITY_M_S2 = 9.81
FLIGHT_TIME_RANGE_S = (0.05, 4.0)
"""Flight times (s) searched for the hitting velocity: 5 cm at 1 m/s to a 4 s lob (a 19.6 m rise)."""


@functools.lru_cache(maxsize=8)
def _flight_times(lo_s: float, hi_s: float, grid: int) -> np.ndarray:
    """(grid,) log-spaced flight times (s) from ``lo_s`` to ``hi_s``, made once (read-only)."""
    ts = np.logspace(math.log10(lo_s), math.log10(hi_s), grid)
    ts.flags.writeable = False
    return ts


def hitting_velocity(
    pos: np.ndarray,
    target: np.ndarray,
    near_vel: np.ndarray,
    *,
    g: float = GRAVITY_M_S2,
    flight_time_range_s: tuple[float, float] = FLIGHT_TIME_RANGE_S,
    grid: int = 48,
) -> np.ndarray:
    """(..., 3) the drag-free release velocity (m/s) from ``pos`` that passes through ``target``,
    the one nearest ``near_vel`` (all (..., 3) in m and m/s, one frame, z up).

    The velocities that reach d = target − pos after a flight time t form the family
    v(t) = d / t + (0, 0, g t / 2). The nearest to u = ``near_vel`` minimises ‖v(t) − u‖², whose
    stationary points are the roots of the quartic (g²/4) t⁴ − (g u_z / 2) t³ + (u·d) t − ‖d‖² = 0.
    It is found on a log-spaced grid of ``grid`` flight times in ``flight_time_range_s`` and refined
    by Newton steps on that quartic, kept between the grid's neighbouring points. On the grid,
    ‖v(t) − u‖² less its terms constant in t, ‖d‖²/t² + (g²/4) t² − 2 (u·d)/t − g u_z t, is
    compared: (N, grid) operations instead of (N, grid, 3). For u = 0 it is the minimum-speed
    throw: t = √(2‖d‖ / g) and ‖v‖² = g (‖d‖ + d_z).
    """
    p, a, u = np.broadcast_arrays(*(np.asarray(x, dtype=np.float64) for x in (pos, target, near_vel)))
    batch = p.shape[:-1]
    d, u = (a - p).reshape(-1, 3), u.reshape(-1, 3)
    lift = np.array([0.0, 0.0, 0.5 * g])
    ts = _flight_times(*flight_time_range_s, grid)
    dd, ud, uz = (d * d).sum(-1), (u * d).sum(-1), u[:, 2]
    inv_t = 1.0 / ts
    cost = (dd[:, None] * inv_t - 2.0 * ud[:, None]) * inv_t - g * uz[:, None] * ts + (0.25 * g * g) * ts * ts
    best = np.argmin(cost, axis=1)
    t_lo, t_hi, t = ts[np.maximum(best - 1, 0)], ts[np.minimum(best + 1, grid - 1)], ts[best]
    for _ in range(6):
        q = 0.25 * g * g * t**4 - 0.5 * g * uz * t**3 + ud * t - dd
        dq = g * g * t**3 - 1.5 * g * uz * t**2 + ud
        safe = np.abs(dq) > 1e-12
        t = np.clip(t - np.where(safe, q / np.where(safe, dq, 1.0), 0.0), t_lo, t_hi)
    v = d / t[:, None] + lift * t[:, None]
    return v.reshape(*batch, 3)


def target_point_c(theta_tilde: float, phi_rad: float, r_m: float) -> np.ndarray:
    """(3,) the command's target point (m) in its frame: r (√(1−θ̃²) cos φ, √(1−θ̃²) sin φ, θ̃)
    (:func:`throwlab.targets.spherical_to_cartesian` for one command)."""
    horizontal = r_m * math.sqrt(max(0.0, 1.0 - theta_tilde * theta_tilde))
    return np.array([horizontal * math.cos(phi_rad), horizontal * math.sin(phi_rad), r_m * theta_tilde])


def release_velocity_error(ball_pos: np.ndarray, ball_vel: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(..., 3) Δv = v_hit − v_ball (m/s): what the held ball's velocity lacks to hit ``target``
    from where it is (v_hit: :func:`hitting_velocity` nearest the ball's velocity); one frame."""
    return hitting_velocity(ball_pos, target, ball_vel) - np.asarray(ball_vel, dtype=np.float64)


def to_target_frame(v_c: np.ndarray, phi_rad: float) -> np.ndarray:
    """(..., 3) a command-frame vector in the throw's target frame, R_z(−φ) v: x along the
    command's azimuth φ, y to its left, z up."""
    v = np.asarray(v_c, dtype=np.float64)
    c, s = math.cos(phi_rad), math.sin(phi_rad)
    return np.stack((c * v[..., 0] + s * v[..., 1], -s * v[..., 0] + c * v[..., 1], v[..., 2]), axis=-1)
