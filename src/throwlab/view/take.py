"""A throw as the viewer keeps it: its frames, the markers of its flight, a camera framing it, the
result it shows, and the aim a click on the ground gives.

Every mode of ``throwlab view`` (a live policy throw, a trajectory replay, a recorded evaluation
episode, a flight log) yields the same :class:`Frame` per control step into a :class:`Take`, so
playing, pausing, stepping and scrubbing a throw are one thing whatever made it. Plain numpy: no
viser, no torch, no simulation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class Frame:
    """One control step of a throw, as drawn."""

    qpos: np.ndarray
    """The viewer model's MuJoCo ``qpos`` (base, joints, ball) at this step."""
    released: bool
    """The ball has left the hand."""
    ball_pos_w: np.ndarray
    """(3,) the ball's centre (m, world); NaN where it is not known (a flight log without a world state)."""
    ball_vel_w: np.ndarray
    """(3,) its velocity (m/s, world), for the path predicted before the release; NaN where not known."""
    time_s: float
    """Since the throw's start (s)."""


def pose_qpos(qpos: np.ndarray, addresses, base_pos_w, base_quat_w, joint_pos_rad, ball_pos_w) -> np.ndarray:
    """Write a robot state into ``qpos`` (a model's, in place; returned): the base's position and
    orientation (w, x, y, z), the actuated joints (the coupled fingers following their leaders) and
    the ball at ``ball_pos_w``, unrotated. ``addresses``: the model's
    :class:`~throwlab.sim.addresses.ModelAddresses`."""
    adr = addresses
    qpos[0:3], qpos[3:7] = base_pos_w, base_quat_w
    qpos[adr.qpos_adr] = joint_pos_rad
    for follower, leader in adr.coupled:
        qpos[follower] = qpos[leader]
    qpos[adr.ball_qpos : adr.ball_qpos + 3] = ball_pos_w
    qpos[adr.ball_qpos + 3 : adr.ball_qpos + 7] = (1.0, 0.0, 0.0, 0.0)
    return qpos


@dataclass(frozen=True)
class Markers:
    """Where a throw's flight is worth looking: each None where the throw has no such point."""

    release_w: np.ndarray | None
    """The ball's centre at the first step it was out of the hand."""
    landing_w: np.ndarray | None
    """Where the ball's centre came down to its resting height (on the chord between the last
    airborne step and the first on the ground)."""
    closest_w: np.ndarray | None
    """The point of the ball's path (steps joined by straight chords) nearest the target: the E
    segment runs from it to the target."""
    closest_distance_m: float
    """Its distance from the target (m); NaN without a flight."""


def closest_point_on_path(points_w: np.ndarray, target_w: np.ndarray) -> tuple[np.ndarray, float]:
    """The point of the polyline ``points_w`` (K, 3) nearest ``target_w`` (3,), and its distance (m).

    Each chord p_k → p_{k+1} is searched at s = clip((t − p_k)·d / |d|², 0, 1), d = p_{k+1} − p_k
    (training scores the simulated flight on the same chords). One point: that point.
    """
    p = np.asarray(points_w, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(target_w, dtype=np.float64).reshape(3)
    if len(p) == 0:
        raise ValueError("a path needs at least one point")
    if len(p) == 1:
        return p[0].copy(), float(np.linalg.norm(p[0] - t))
    a, d = p[:-1], p[1:] - p[:-1]
    length2 = np.einsum("ij,ij->i", d, d)
    s = np.clip(np.einsum("ij,ij->i", t - a, d) / np.maximum(length2, 1e-18), 0.0, 1.0)
    nearest = a + s[:, None] * d
    dist = np.linalg.norm(nearest - t, axis=1)
    k = int(np.argmin(dist))
    return nearest[k], float(dist[k])


def flight_markers(frames: list[Frame], target_w: np.ndarray, ball_radius_m: float) -> Markers:
    """The release point, the landing point and the closest approach of a throw's frames.

    The flight is the released frames up to the first whose ball is at its resting height
    (``ball_radius_m`` above the floor, 1 mm allowed); frames with an unknown ball are left out.
    """
    flight = [f.ball_pos_w for f in frames if f.released and np.all(np.isfinite(f.ball_pos_w))]
    if not flight:
        return Markers(None, None, None, math.nan)
    path = [flight[0]]
    landing = None
    for pos in flight[1:]:
        if pos[2] <= ball_radius_m + 1e-3:
            last = path[-1]
            drop = last[2] - pos[2]
            share = float(np.clip((last[2] - ball_radius_m) / drop, 0.0, 1.0)) if drop > 1e-12 else 1.0
            landing = last + share * (pos - last)
            path.append(landing)
            break
        path.append(pos)
    closest, distance = closest_point_on_path(np.asarray(path), target_w)
    return Markers(np.asarray(flight[0], dtype=np.float64), landing, closest, distance)


@dataclass
class Take:
    """One throw's frames (appended as they are made) and what it was thrown at."""

    target_w: np.ndarray
    """(3,) the target (m, world)."""
    origin_w: np.ndarray
    """(3,) the command frame's origin (m, world: on the floor below the base at the start)."""
    dt_s: float
    """The time between frames (the control period, s)."""
    drag_per_m: float = 0.0
    """The ball's drag for the predicted path (1/m)."""
    frames: list[Frame] = field(default_factory=list)
    label: str = ""
    """What made it ("throw 3", "episode 12", "log throw 0")."""
    ghost: Take | None = None
    """A throw drawn beside it frame by frame (a flight log's plan)."""

    def trail_w(self, upto: int | None = None) -> np.ndarray:
        """(K, 3) the known ball positions of the released frames up to frame ``upto`` (inclusive)."""
        frames = self.frames if upto is None else self.frames[: upto + 1]
        pts = [f.ball_pos_w for f in frames if f.released and np.all(np.isfinite(f.ball_pos_w))]
        return np.asarray(pts, dtype=np.float64).reshape(-1, 3)

    def markers(self, ball_radius_m: float, upto: int | None = None) -> Markers:
        frames = self.frames if upto is None else self.frames[: upto + 1]
        return flight_markers(frames, self.target_w, ball_radius_m)


def arc_camera(
    origin_w: np.ndarray, target_w: np.ndarray, *, fov_rad: float = math.radians(50.0), panel_share: float = 0.25
) -> tuple[np.ndarray, np.ndarray]:
    """(position, look_at) of a camera that sees the robot and the target in one frame, from the
    robot's right of the throw's direction whatever its azimuth.

    The arc is taken as reaching on half as far again beyond the target horizontally (a ball that
    passes the target comes down beyond it), at half its height: t' = o + 1.5 (t − o) in x, y, z_t / 2.
    The camera looks at the midpoint m of o and t', from the horizontal normal n to the throw
    (d rotated −90° about z), raised by a third of the distance: position = m + D·(n + 0.35 ẑ)/|…|
    with D the distance at which a sphere of radius R = |d|/2 + 1 m about m fits ``fov_rad``
    (D = R / sin(fov/2)). Both then pan right by ``panel_share`` of the half-width seen at m
    (D·tan(fov/2)), so that the arc sits left of the page's control panel.
    """
    o, t = np.asarray(origin_w, dtype=np.float64), np.asarray(target_w, dtype=np.float64)
    t = np.array([o[0] + 1.5 * (t[0] - o[0]), o[1] + 1.5 * (t[1] - o[1]), 0.5 * t[2]])
    mid = 0.5 * (o + t)
    mid[2] = max(0.5 * (o[2] + t[2]), 0.5)
    d = (t - o)[:2]
    length = float(np.linalg.norm(d))
    heading = d / length if length > 1e-9 else np.array([1.0, 0.0])
    normal = np.array([heading[1], -heading[0], 0.0])
    view = normal + np.array([0.0, 0.0, 0.35])
    view /= np.linalg.norm(view)
    radius = 0.5 * float(np.linalg.norm(t - o)) + 1.0
    distance = radius / math.sin(fov_rad / 2)
    right = np.array([heading[0], heading[1], 0.0])  # the camera looks along −view: its right is the throw's way
    pan = panel_share * distance * math.tan(fov_rad / 2) * right
    return mid + distance * view + pan, mid + pan


@dataclass(frozen=True)
class ThrowResult:
    """One throw shown in the viewer."""

    target: tuple[float, float, float]
    """(θ̃, φ rad, r m)."""
    throw_error_m: float
    """E (m); NaN when the ball was not thrown (a flight log: the logged path's closest approach)."""
    stable: bool
    fell: bool
    release_speed_mps: float
    frames: int
    replay: bool
    """True for a replay (of a trajectory file, a recorded evaluation episode or a flight log)."""
    failure: str = ""
    """A recorded episode's failure reason ("" when stable or not recorded)."""
    detail: str = ""
    """A further line (a flight log's comparison with its plan)."""

    def markdown(self) -> str:
        theta, phi, r = self.target
        what = "Replay" if self.replay else "Throw"
        err = "not thrown" if math.isnan(self.throw_error_m) else f"E = {self.throw_error_m:.3f} m"
        balance = "fell" if self.fell else ("stable" if self.stable else "not stable")
        speed = "" if math.isnan(self.release_speed_mps) else f", release {self.release_speed_mps:.1f} m/s"
        why = f" ({self.failure.replace('_', ' ')})" if self.failure else ""
        return (
            f"**{what}: {err}**, {balance}{why}{speed}  \n"
            f"target θ̃ {theta:.2f}, φ {math.degrees(phi):.0f}°, r {r:.2f} m ({self.frames} frames)"
            + (f"  \n{self.detail}" if self.detail else "")
        )


def ground_hit(origin: np.ndarray, direction: np.ndarray) -> np.ndarray | None:
    """(x, y) where the ray meets the ground plane z = 0 in front of its origin, or None."""
    if direction[2] >= -1e-9:
        return None
    t = -origin[2] / direction[2]
    return (origin + t * direction)[:2] if t > 0 else None


def aim_at_ground_point(
    point_xy: np.ndarray, origin_xy: np.ndarray, yaw_rad: float, theta_tilde: float, r_range_m: tuple[float, float]
) -> tuple[float, float]:
    """(φ rad, r m) of the target above ``point_xy`` at elevation ``theta_tilde``, for a command frame
    at ``origin_xy`` with heading ``yaw_rad``; r clipped to ``r_range_m``.

    The horizontal distance d of the point gives r = d / √(1 − θ̃²) (the target's horizontal
    distance is r √(1 − θ̃²)); φ is the point's azimuth from the heading, in [0, 2π).
    """
    dx, dy = (np.asarray(point_xy, dtype=np.float64) - np.asarray(origin_xy, dtype=np.float64)).tolist()
    phi = (math.atan2(dy, dx) - yaw_rad) % (2 * math.pi)
    horizontal = math.hypot(dx, dy)
    r = horizontal / math.sqrt(max(1.0 - theta_tilde**2, 1e-6))
    return phi, float(min(max(r, r_range_m[0]), r_range_m[1]))
