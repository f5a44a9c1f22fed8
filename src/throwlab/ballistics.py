"""Ball flight and the paper's throwing error E, batched, on torch tensors (no simulator).

E (paper Eq. 1) is the minimum distance between the ball and the target A over the flight, from
the ball's state now until it reaches the ground plane z = 0. Without drag the flight is a
parabola and E is exact: ``‖p(t) − A‖²`` is a quartic in t whose minimum on [0, t_ground] lies at
an end point or at a real root of its derivative, a cubic solved in closed form. With Newtonian
quadratic drag (acceleration ``g − k |v| v``, k in 1/m) the flight is integrated with RK4 and the
minimum is taken over the chords between steps (chord error ≈ |a| dt²/8, 30 µm at dt = 5 ms).

All computation runs in float64 and the result is cast back to the input dtype and device. The
closed form runs in numpy on the host (its few dozen operations on small arrays cost half of
torch's per-operation dispatch there); the drag integration in torch.
"""

from __future__ import annotations

import math

import numpy as np
import torch

GRAVITY_M_S2 = 9.81


def _as64(*xs: torch.Tensor) -> list[torch.Tensor]:
    return [torch.as_tensor(x).to(torch.float64) for x in xs]


@np.errstate(all="ignore")
def _ground_time_np(pos_z: np.ndarray, vel_z: np.ndarray, g: float) -> np.ndarray:
    disc = vel_z**2 + 2.0 * g * np.maximum(pos_z, 0.0)
    t = (vel_z + np.sqrt(disc)) / g
    return np.where(pos_z > 0, np.maximum(t, 0.0), 0.0)


def ground_time(pos_z: torch.Tensor, vel_z: torch.Tensor, g: float) -> torch.Tensor:
    """Time (s) until z = pos_z + vel_z t − g t²/2 reaches 0; 0 for a ball on or below the ground."""
    z, vz = (torch.as_tensor(x) for x in (pos_z, vel_z))
    return torch.from_numpy(_ground_time_np(z.detach().cpu().numpy(), vz.detach().cpu().numpy(), g)).to(z.device)


def landing_distance(
    pos: torch.Tensor, vel: torch.Tensor, origin_xy: torch.Tensor, *, g: float = GRAVITY_M_S2
) -> torch.Tensor:
    """(...) horizontal distance (m) from ``origin_xy`` to where a drag-free ball lands on z = 0.

    Landing point p_xy + v_xy t_g with t_g = (v_z + √(v_z² + 2 g p_z)) / g; the distance is
    ‖p_xy + v_xy t_g − origin_xy‖ — the r of a ground target (θ̃ = 0) the throw would reach.
    """
    p, v, o = _as64(pos, vel, origin_xy)
    t = ground_time(p[..., 2], v[..., 2], g)
    land = p[..., :2] + v[..., :2] * t.unsqueeze(-1)
    return (land - o).norm(dim=-1).to(torch.as_tensor(pos).dtype)


_TWO_THIRDS_PI_K = 2.0 * math.pi * np.arange(3) / 3.0


@np.errstate(all="ignore")  # like torch: NaN and ±inf propagate silently
def _cubic_real_roots(a2: np.ndarray, a1: np.ndarray, a0: np.ndarray) -> np.ndarray:
    """(N, 3) real roots of t³ + a2 t² + a1 t + a0 (a repeated root where fewer are real)."""
    shift = a2 / 3.0
    p = a1 - a2 * shift
    q = 2.0 * shift**3 - shift * a1 + a0
    half_q = q / 2.0
    disc = half_q**2 + (p / 3.0) ** 3
    # One real root (disc >= 0): Cardano.
    sq = np.sqrt(np.maximum(disc, 0.0))
    one = np.cbrt(-half_q + sq) + np.cbrt(-half_q - sq)
    # Three real roots (disc < 0, so p < 0): trigonometric form.
    m = 2.0 * np.sqrt(np.maximum(-p / 3.0, 0.0))
    safe_p = np.where(p < 0, p, -1.0)
    theta = np.arccos(np.clip(3.0 * q / (2.0 * safe_p) * np.sqrt(-3.0 / safe_p), -1.0, 1.0)) / 3.0
    three = m[:, None] * np.cos(theta[:, None] - _TWO_THIRDS_PI_K)
    roots = np.where((disc < 0)[:, None], three, one[:, None]) - shift[:, None]
    # A Newton step polishes roots that cancellation left a little off (a second changes E by
    # < 1e-9 m on random throws).
    f = ((roots + a2[:, None]) * roots + a1[:, None]) * roots + a0[:, None]
    df = (3.0 * roots + 2.0 * a2[:, None]) * roots + a1[:, None]
    return roots - np.where(np.abs(df) > 1e-12, f / df, 0.0)


@np.errstate(all="ignore")
def _closest_offset_np(pos: np.ndarray, vel: np.ndarray, target: np.ndarray, g: float) -> np.ndarray:
    """(N, 3) p(t*) − target at the drag-free flight's closest approach t* ∈ [0, t_ground], float64.

    In numpy on the host: its ~50 operations on (N,) arrays are dispatch-bound at the env's batch
    sizes, where numpy dispatches an operation in about half torch's time (docs/benchmarks.md).
    """
    delta = pos - target
    t_end = _ground_time_np(pos[:, 2], vel[:, 2], g)
    # With a = (0, 0, −g): d/dt ‖Δ + v t + a t²/2‖² / 2 = (g²/2) t³ − (3/2) g v_z t² + (v·v − g Δ_z) t + Δ·v
    c3 = 0.5 * g * g
    a2 = (-1.5 * g / c3) * vel[:, 2]
    a1 = (np.einsum("ij,ij->i", vel, vel) - g * delta[:, 2]) / c3
    a0 = np.einsum("ij,ij->i", delta, vel) / c3
    roots = _cubic_real_roots(a2, a1, a0)
    t = np.empty((pos.shape[0], 5))
    t[:, 0] = 0.0
    t[:, 1] = t_end
    t[:, 2:] = np.minimum(np.maximum(np.where(np.isfinite(roots), roots, 0.0), 0.0), t_end[:, None])
    dx, dy, dz = delta[:, 0:1], delta[:, 1:2], delta[:, 2:3]
    vx, vy, vz = vel[:, 0:1], vel[:, 1:2], vel[:, 2:3]
    ox, oy, oz = dx + vx * t, dy + vy * t, dz + (vz - 0.5 * g * t) * t  # (N, candidates) each
    best = np.take_along_axis(t, (ox * ox + oy * oy + oz * oz).argmin(axis=1)[:, None], axis=1)
    return np.concatenate((dx + vx * best, dy + vy * best, dz + (vz - 0.5 * g * best) * best), axis=1)


def _closest_offset_no_drag(pos: torch.Tensor, vel: torch.Tensor, target: torch.Tensor, g: float) -> torch.Tensor:
    """(N, 3) float64 :func:`_closest_offset_np` of (N, 3) float64 tensors, on their device."""
    arrays = [x.detach().cpu().numpy() for x in (pos, vel, target)]
    return torch.from_numpy(_closest_offset_np(*arrays, g)).to(pos.device)


def _min_distance_no_drag(pos: torch.Tensor, vel: torch.Tensor, target: torch.Tensor, g: float) -> torch.Tensor:
    return torch.linalg.vector_norm(_closest_offset_no_drag(pos, vel, target, g), dim=1)


def _drag_accel(vel: torch.Tensor, drag: float, g: float) -> torch.Tensor:
    acc = -drag * torch.linalg.vector_norm(vel, dim=1, keepdim=True) * vel
    acc[:, 2] -= g
    return acc


def _rk4(pos: torch.Tensor, vel: torch.Tensor, drag: float, g: float, dt: float) -> tuple[torch.Tensor, torch.Tensor]:
    k1v, k1p = _drag_accel(vel, drag, g), vel
    k2v, k2p = _drag_accel(vel + 0.5 * dt * k1v, drag, g), vel + 0.5 * dt * k1v
    k3v, k3p = _drag_accel(vel + 0.5 * dt * k2v, drag, g), vel + 0.5 * dt * k2v
    k4v, k4p = _drag_accel(vel + dt * k3v, drag, g), vel + dt * k3v
    new_vel = vel + dt / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
    new_pos = pos + dt / 6.0 * (k1p + 2 * k2p + 2 * k3p + k4p)
    return new_pos, new_vel


def segment_distance(a: torch.Tensor, b: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Distance from target to the segment a→b, per row."""
    ab = b - a
    denom = (ab * ab).sum(1)
    s = torch.where(denom > 0, ((target - a) * ab).sum(1) / torch.where(denom > 0, denom, torch.ones_like(denom)), 0.0)
    closest = a + s.clamp(0.0, 1.0)[:, None] * ab
    return torch.linalg.vector_norm(closest - target, dim=1)


def _drag_flight(pos: torch.Tensor, vel: torch.Tensor, drag: float, g: float, dt: float, max_time_s: float):
    """Yield (start, end, flying) chords of the RK4 flight, one per step, until every ball lands.

    The step that crosses z = 0 is cut where its chord does (linear); a ball that has landed
    stays at its landing point with ``flying`` False.
    """
    p, v = pos.clone(), vel.clone()
    flying = p[:, 2] > 0
    for _ in range(int(math.ceil(max_time_s / dt))):
        if not bool(flying.any()):
            return
        p_new, v_new = _rk4(p, v, drag, g, dt)
        crossed = flying & (p_new[:, 2] <= 0)
        frac = torch.where(crossed, p[:, 2] / torch.clamp(p[:, 2] - p_new[:, 2], min=1e-12), torch.ones_like(p[:, 2]))
        end = torch.where(flying[:, None], p + frac.clamp(0.0, 1.0)[:, None] * (p_new - p), p)
        yield p, end, flying
        p = end
        v = torch.where(flying[:, None], v_new, v)
        flying = flying & ~crossed


def _min_distance_drag(
    pos: torch.Tensor, vel: torch.Tensor, target: torch.Tensor, drag: float, g: float, dt: float, max_time_s: float
) -> torch.Tensor:
    best = torch.linalg.vector_norm(pos - target, dim=1)
    for start, end, flying in _drag_flight(pos, vel, drag, g, dt, max_time_s):
        best = torch.where(flying, torch.minimum(best, segment_distance(start, end, target)), best)
    return best


def _prepare(
    pos: torch.Tensor, vel: torch.Tensor, g: float, drag: float
) -> tuple[torch.Tensor, torch.Tensor, tuple[int, ...], torch.dtype]:
    """Flattened float64 (pos, vel), the batch shape, and the dtype to return; checks arguments."""
    out_dtype = pos.dtype if torch.is_floating_point(torch.as_tensor(pos)) else torch.float32
    pos, vel = _as64(pos, vel)
    if pos.shape[-1] != 3 or vel.shape != pos.shape:
        raise ValueError(f"pos and vel must both be (..., 3), got {tuple(pos.shape)} and {tuple(vel.shape)}")
    if not g > 0:
        raise ValueError(f"g must be positive, got {g}")
    if not drag >= 0:
        raise ValueError(f"drag must be >= 0, got {drag}")
    batch = pos.shape[:-1]
    return pos.reshape(-1, 3), vel.reshape(-1, 3), batch, out_dtype


def min_distance(
    pos: torch.Tensor,
    vel: torch.Tensor,
    target: torch.Tensor,
    *,
    drag: float = 0.0,
    g: float = GRAVITY_M_S2,
    dt: float = 0.005,
    max_time_s: float = 30.0,
) -> torch.Tensor:
    """E (m): min over the flight from (pos, vel) until z = 0 of ‖p(t) − target‖ (paper Eq. 1).

    ``pos``, ``vel``, ``target`` are (..., 3) in one frame with z up and the ground at z = 0;
    the result has shape (...). ``drag`` is the Newtonian coefficient k (1/m) of the acceleration
    −k|v|v; 0 gives the exact drag-free answer. A ball on or below the ground gives its current
    distance. ``dt`` and ``max_time_s`` only matter with drag.
    """
    pos64, vel64, batch, out_dtype = _prepare(pos, vel, g, drag)
    (target64,) = _as64(target)
    target64 = torch.broadcast_to(target64, (*batch, 3)).reshape(-1, 3)
    if drag == 0.0:
        e = _min_distance_no_drag(pos64, vel64, target64, g)
    else:
        e = _min_distance_drag(pos64, vel64, target64, drag, g, dt, max_time_s)
    return e.reshape(batch).to(out_dtype)


def closest_offset(
    pos: torch.Tensor, vel: torch.Tensor, target: torch.Tensor, *, g: float = GRAVITY_M_S2
) -> torch.Tensor:
    """(..., 3) ``p(t*) − target`` (m): where the drag-free flight from (pos, vel) passes closest to
    the target, relative to it; its norm is :func:`min_distance` without drag (E)."""
    pos64, vel64, batch, out_dtype = _prepare(pos, vel, g, 0.0)
    (target64,) = _as64(target)
    target64 = torch.broadcast_to(target64, (*batch, 3)).reshape(-1, 3)
    return _closest_offset_no_drag(pos64, vel64, target64, g).reshape(*batch, 3).to(out_dtype)


def miss_components(offset: torch.Tensor, pos: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(..., 3) (long, left, up) (m) of a miss ``offset`` (from :func:`closest_offset`) in the throw's
    frame: ``long`` along the horizontal direction from the release point ``pos`` to the target
    (positive: beyond it), ``left`` perpendicular to it (positive: to the left, z up), ``up`` vertical."""
    d = (target - pos)[..., :2]
    u = d / torch.linalg.vector_norm(d, dim=-1, keepdim=True).clamp(min=1e-9)
    long = (offset[..., :2] * u).sum(-1)
    left = u[..., 0] * offset[..., 1] - u[..., 1] * offset[..., 0]
    return torch.stack((long, left, offset[..., 2]), dim=-1)


def trajectory(
    pos: torch.Tensor,
    vel: torch.Tensor,
    *,
    drag: float = 0.0,
    g: float = GRAVITY_M_S2,
    dt: float = 0.01,
    max_time_s: float = 30.0,
) -> torch.Tensor:
    """(..., T, 3) ball positions every ``dt`` seconds from now until it lands (z clipped at 0).

    T is the longest flight's sample count (+1 for the landing point); a shorter flight repeats
    its landing point. Drag-free flights are sampled from the exact parabola.
    """
    pos64, vel64, batch, out_dtype = _prepare(pos, vel, g, drag)
    if drag == 0.0:
        t_end = ground_time(pos64[:, 2], vel64[:, 2], g)
        n = int(math.ceil(min(float(t_end.max()) if t_end.numel() else 0.0, max_time_s) / dt)) + 1
        t = torch.minimum(torch.arange(n, dtype=torch.float64)[None] * dt, t_end[:, None]).unsqueeze(-1)
        acc = torch.tensor([0.0, 0.0, -g], dtype=torch.float64)
        points = pos64[:, None] + vel64[:, None] * t + 0.5 * acc * t**2
    else:
        ends = [end for _, end, _ in _drag_flight(pos64, vel64, drag, g, dt, max_time_s)]
        points = torch.stack([pos64, *ends], dim=1)
    points[..., 2] = points[..., 2].clamp(min=0.0)
    return points.reshape(*batch, points.shape[1], 3).to(out_dtype)


def hitting_velocity(
    pos: torch.Tensor, target: torch.Tensor, near_vel: torch.Tensor, *, g: float = GRAVITY_M_S2
) -> torch.Tensor:
    """(..., 3) the drag-free release velocity (m/s) from ``pos`` through ``target`` nearest
    ``near_vel``: :func:`throwlab.guidance.hitting_velocity` (numpy, shared with the torch-free
    deploy runtime) on torch tensors, returned in ``pos``'s dtype and device."""
    from throwlab import guidance

    p = torch.as_tensor(pos)
    arrays = [torch.as_tensor(x).detach().to("cpu", torch.float64).numpy() for x in (pos, target, near_vel)]
    v = guidance.hitting_velocity(*arrays, g=g)
    return torch.from_numpy(v).to(p.device, p.dtype)
