"""``throwlab view``: throw in the browser. A viser server shows the robot, the ball, the target,
the ballistic path predicted from the ball's state (in the hand, then in flight) and the result.

Aim with the sliders (θ̃, φ, r) or click the ground (φ and r so that the target lies above the
clicked point, θ̃ kept); *Throw* runs one nominal episode (no randomisation, deterministic
actions) of the same CPU simulation as training and evaluation, streamed at the chosen speed.
With a trajectory file (``throwlab replay``'s), *Throw* replays it open loop on the deploy path's
simulated robot instead; with an episode file (``throwlab eval --record-episodes``), *Replay*
shows the chosen evaluation episode's recorded motion. No display and no GPU are needed: the page
renders in the browser.
"""

from __future__ import annotations

import math
import queue
import secrets
import socket
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import torch

from throwlab import ballistics
from throwlab.view.cfg import ViewCfg
from throwlab.view.scene import MujocoScene

_TARGET_RGB = (230, 25, 25)
_PATH_RGB = (40, 110, 255)
_TRAIL_RGB = (255, 200, 20)
_MIN_PATH_SPEED_MPS = 0.5
"""The predicted path is drawn once the ball moves faster than this (a held ball drops, not flies)."""


@dataclass(frozen=True)
class ThrowResult:
    """One throw shown in the viewer."""

    target: tuple[float, float, float]
    """(θ̃, φ rad, r m)."""
    throw_error_m: float
    """E (m); NaN when the ball was not thrown."""
    stable: bool
    fell: bool
    release_speed_mps: float
    frames: int
    replay: bool
    """True for a replay (of a trajectory file or a recorded evaluation episode)."""
    failure: str = ""
    """A recorded episode's failure reason ("" when stable or not recorded)."""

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
        )


def _need_viser():
    try:
        import viser
    except ImportError:
        raise RuntimeError("throwlab view needs viser: pip install 'throwlab[view]'") from None
    return viser


def _ground_hit(origin: np.ndarray, direction: np.ndarray) -> np.ndarray | None:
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


class ThrowViewer:
    """The viewer's server, scene and controls; :meth:`throw` runs one throw, :meth:`serve` the page's."""

    def __init__(self, cfg: ViewCfg) -> None:
        viser = _need_viser()
        from throwlab.play import make_play_env
        from throwlab.policies import load_policy

        self.cfg = cfg
        self.results: list[ThrowResult] = []
        self._requests: queue.Queue[tuple[float, float, float] | None] = queue.Queue()
        self.trajectory = None
        self.episodes = None
        initial_sim = None  # the simulation whose reset state the scene shows before the first throw
        if cfg.episodes:
            from throwlab.episode_file import load_episodes
            from throwlab.robots.loader import load_model
            from throwlab.robots.specs import UNRECORDED_HOME_TARGETS, get_robot_spec
            from throwlab.sim.addresses import model_addresses

            self.episodes = load_episodes(cfg.episodes)
            self.episodes.episode(cfg.episode)  # a one-line error if it is not in the file
            # Episodes recorded before home targets were recorded were thrown with the pose's.
            spec = get_robot_spec(
                self.episodes.robot,
                self.episodes.meta.get("actuator_model"),
                self.episodes.meta.get("home_targets", UNRECORDED_HOME_TARGETS),
            )
            model = load_model(spec)
            self._addresses = model_addresses(model, spec)
            self._episode_index = cfg.episode
            self.policy = None
            self.general = True
            theta_range, phi_range, r_range = ((0.0, 1.0), (0.0, 2 * math.pi), (0.1, 50.0))
            start = self.episodes.episode(cfg.episode)["command"]
            a = self.episodes.arrays
            self._set_frame_from(a["base_pos_w"][0, cfg.episode], a["base_quat_w"][0, cfg.episode])
        elif cfg.trajectory:
            from throwlab.deploy.contract import load_contract
            from throwlab.sim2sim.mujoco_robot import MujocoRobot
            from throwlab.sim2sim.replay import Trajectory

            self.trajectory = Trajectory.load(cfg.trajectory)
            self.contract = load_contract(self.trajectory.export_dir)
            robot = MujocoRobot.from_contract(self.contract)  # the replay's robot, for its model and frame
            model = robot.sim.model
            self._set_frame(robot.sim.state)
            initial_sim = robot.sim
            self.policy = None
            theta_range, phi_range, r_range = ((0.0, 1.0), (0.0, 2 * math.pi), (0.1, 50.0))
            self.general = True
            start = self.trajectory.target
        else:
            self.policy = load_policy(cfg.policy)
            env_cfg = self.policy.env_cfg
            self.general = env_cfg.task == "general"
            r_range = tuple(self.policy.difficulty.target_r_range_m)
            theta_range = tuple(env_cfg.theta_tilde_range) if self.general else (0.0, 0.0)
            phi_range = tuple(env_cfg.phi_range_rad) if self.general else (0.0, 0.0)
            # Straight ahead (φ = 0 where the range holds it) at mid height and mid distance.
            start = (
                float(np.mean(theta_range)) if self.general else 0.0,
                float(min(max(0.0, phi_range[0]), phi_range[1])) if self.general else 0.0,
                float(np.mean(r_range)),
            )
            env = make_play_env(self.policy, seed=cfg.seed, distance_m=start[2], target=None)
            model = env.sim.model
            self._set_frame(env.sim.state)
            initial_sim = env.sim
        self.r_range_m = (float(r_range[0]), float(r_range[1]))
        self.model = model
        self._data = mujoco.MjData(model)
        # viser listens on loopback only; the guard, on the served address, checks every request's
        # Host and Origin (and a token off loopback) before forwarding it (throwlab.view.guard).
        from throwlab.view.guard import RequestGuard, is_loopback

        self.server = viser.ViserServer(host="127.0.0.1", port=0, label="throwlab", verbose=False)
        self.token = None if is_loopback(cfg.host) else secrets.token_urlsafe(16)
        try:
            self.guard = RequestGuard(cfg.host, cfg.port, self.server.get_port(), token=self.token)
        except BaseException:
            self.server.stop()
            raise
        if cfg.host in ("0.0.0.0", "::"):
            self.guard.allow_host(socket.gethostname())
        self.server.scene.set_up_direction("+z")
        # From the robot's right, looking at the middle of the first throw.
        reach = start[2]
        camera = self.server.initial_camera
        camera.look_at = (*(self._origin_xy + [reach / 2, 0.0]), 0.5)
        camera.position = (*(self._origin_xy + [reach / 2 - 1.5, -(0.8 * reach + 1.5)]), 0.3 * reach + 1.0)
        self.sim_scene = MujocoScene(self.server.scene, model)
        self._target_node = self.server.scene.add_icosphere("/target", radius=0.12, color=_TARGET_RGB)
        self._build_gui(theta_range, phi_range, start)
        self._show_target(start)
        if initial_sim is not None:  # the robot standing at its reset state, not its bodies at the origin
            initial_sim.batch.get_data(0, self._data)
            mujoco.mj_kinematics(self.model, self._data)
            self.sim_scene.update(self._data)
        if self.episodes is not None:
            self.select_episode(cfg.episode)
        self._closed = threading.Event()

    @property
    def url(self) -> str:
        host = socket.gethostname() if self.cfg.host in ("0.0.0.0", "::") else self.cfg.host
        host = f"[{host}]" if ":" in host else host
        return f"http://{host}:{self.guard.port}/" + (f"?token={self.token}" if self.token else "")

    # --- controls -----------------------------------------------------------------------------

    def _build_gui(self, theta_range, phi_range, start) -> None:
        gui = self.server.gui
        if self.episodes is not None:
            title = f"episodes of {self.episodes.meta.get('policy', '?')} ({self.episodes.meta.get('actions', '?')} actions)"
        elif self.trajectory is not None:
            title = f"replay of {Path(self.cfg.trajectory).name}"
        else:
            title = f"policy {self.cfg.policy}"
        gui.add_markdown(f"**throwlab** · {title}")
        fixed = self.trajectory is not None or self.episodes is not None
        if self.episodes is not None:
            self._order = gui.add_dropdown("episodes", ("evaluated", "worst", "unstable"), initial_value="evaluated")
            n = self.episodes.num_episodes
            self._pick = gui.add_slider(
                "episode (in that order)", min=0, max=max(n - 1, 1), step=1, initial_value=min(self.cfg.episode, n - 1)
            )
            self._order.on_update(lambda _: self._on_pick(reset=True))
            self._pick.on_update(lambda _: self._on_pick(reset=False))
        self._theta = gui.add_slider(
            "θ̃ (height / r)", min=0.0, max=1.0, step=0.01, initial_value=start[0], disabled=fixed or not self.general
        )
        self._phi = gui.add_slider(
            "φ (deg)", min=0.0, max=359.0, step=1.0, initial_value=math.degrees(start[1]) % 360,
            disabled=fixed or not self.general,
        )  # fmt: skip
        lo, hi = self.r_range_m
        self._r = gui.add_slider(
            "r (m)", min=lo, max=max(hi, lo + 0.01), step=0.05, initial_value=start[2], disabled=fixed or lo == hi
        )
        self._ranges = (theta_range, phi_range)
        self._speed = gui.add_slider("speed (× real time)", min=0.05, max=10.0, step=0.05, initial_value=self.cfg.speed)
        self._button = gui.add_button("Replay" if fixed else "Throw")
        if self.episodes is not None:
            self._episode_info = gui.add_markdown("")
        self._result = gui.add_markdown("Aim with the sliders or click the ground, then throw.")
        if not fixed:
            for slider in (self._theta, self._phi, self._r):
                slider.on_update(lambda _: self._show_target(self._slider_target()))
        self._button.on_click(lambda _: self._requests.put(self._slider_target()))
        if not fixed and self.general:
            self.server.scene.on_click()(self._on_scene_click)

    # --- recorded episodes ---------------------------------------------------------------------

    def select_episode(self, index: int) -> dict:
        """Show episode ``index`` of the episode file (its target, its first frame, its record)."""
        assert self.episodes is not None
        info = self.episodes.episode(index)
        self._episode_index = index
        a = self.episodes.arrays
        self._set_frame_from(a["base_pos_w"][0, index], a["base_quat_w"][0, index])
        theta, phi, r = info["command"]
        self._theta.value, self._phi.value = round(theta, 2), round(math.degrees(phi)) % 360
        self._r.value = min(max(round(r, 2), self._r.min), self._r.max)
        self._target_node.position = info["target_pos_w"]
        for name in ("/predicted", "/trail"):
            self.server.scene.remove_by_name(name)
        self._pose_recorded(index, 0)
        self.sim_scene.update(self._data)
        e = info["throw_error_m"]
        outcome = "not thrown" if math.isnan(e) else f"E {e:.3f} m"
        balance = "stable" if info["stable"] else f"not stable: {info['failure'].replace('_', ' ')}"
        self._episode_info.content = (
            f"episode **{index}** of {self.episodes.num_episodes}: {outcome}, {balance}, {info['frames']} frames"
        )
        return info

    def _on_pick(self, *, reset: bool) -> None:
        order = self.episodes.order(str(self._order.value))
        if not order:
            self._episode_info.content = f"no {self._order.value} episodes in this file"
            return
        if reset:
            self._pick.value = 0
        self.select_episode(order[min(int(self._pick.value), len(order) - 1)])

    def _pose_recorded(self, index: int, frame: int) -> None:
        """Write episode ``index``'s recorded frame into the viewer's MjData and run kinematics."""
        a, adr, q = self.episodes.arrays, self._addresses, self._data.qpos
        q[0:3], q[3:7] = a["base_pos_w"][frame, index], a["base_quat_w"][frame, index]
        q[adr.qpos_adr] = a["joint_pos"][frame, index]
        for follower, leader in adr.coupled:
            q[follower] = q[leader]
        q[adr.ball_qpos : adr.ball_qpos + 3] = a["ball_pos_w"][frame, index]
        q[adr.ball_qpos + 3 : adr.ball_qpos + 7] = (1.0, 0.0, 0.0, 0.0)
        mujoco.mj_kinematics(self.model, self._data)

    def _replay_episode(self) -> ThrowResult:
        assert self.episodes is not None
        index = self._episode_index
        info = self.select_episode(index)
        a = self.episodes.arrays
        trail, t0 = [], time.perf_counter()
        for frame in range(info["frames"]):
            self._pose_recorded(index, frame)
            released = bool(a["released"][frame, index])
            if released:
                trail.append(a["ball_pos_w"][frame, index].astype(np.float64))
            self._draw_scene(released, trail)
            self._pace(t0, self.episodes.control_dt_s)
            t0 = time.perf_counter()
        return ThrowResult(
            target=info["command"],
            throw_error_m=info["throw_error_m"],
            stable=info["stable"],
            fell=info["fell"],
            release_speed_mps=info["release_speed_mps"],
            frames=info["frames"],
            replay=True,
            failure=info["failure"],
        )

    def _slider_target(self) -> tuple[float, float, float]:
        if self.episodes is not None:
            return self.episodes.episode(self._episode_index)["command"]
        if self.trajectory is not None:
            return tuple(self.trajectory.target)  # type: ignore[return-value]
        # Within the policy's trained ranges (a distance policy's are (0, 0)).
        (t_lo, t_hi), (p_lo, p_hi) = self._ranges
        theta = min(max(float(self._theta.value), t_lo), t_hi)
        phi = min(max(math.radians(float(self._phi.value)), p_lo), p_hi)
        return (theta, phi, float(self._r.value))

    def _on_scene_click(self, event) -> None:
        hit = _ground_hit(np.asarray(event.ray_origin, dtype=np.float64), np.asarray(event.ray_direction))
        if hit is None:
            return
        phi, r = aim_at_ground_point(hit, self._origin_xy, self._yaw_rad, float(self._theta.value), self.r_range_m)
        self._phi.value = round(math.degrees(phi)) % 360
        self._r.value = round(r / 0.05) * 0.05

    def _set_frame(self, sim_state) -> None:
        """The throw's command frame, from the base at the reset (as the env and MujocoRobot fix it)."""
        self._set_frame_from(sim_state.base_pos_w[0], sim_state.base_quat_w[0])

    def _set_frame_from(self, base_pos_w, base_quat_w) -> None:
        from throwlab.targets import heading_rad

        self._base_pos_w = torch.as_tensor(np.asarray(base_pos_w, dtype=np.float64)).reshape(1, 3).clone()
        self._base_quat_w = torch.as_tensor(np.asarray(base_quat_w, dtype=np.float64)).reshape(1, 4).clone()
        self._origin_xy = self._base_pos_w[0, :2].numpy()
        self._yaw_rad = float(heading_rad(self._base_quat_w)[0])

    def _show_target(self, target) -> None:
        from throwlab.targets import target_position_w

        command = torch.tensor([target], dtype=torch.float64)
        pos = target_position_w(self._base_pos_w, self._base_quat_w, command)[0]
        self._target_node.position = tuple(float(v) for v in pos)

    # --- drawing ------------------------------------------------------------------------------

    def _draw(self, sim, released: bool, trail: list[np.ndarray], drag_per_m: float) -> None:
        sim.batch.get_data(0, self._data)
        mujoco.mj_kinematics(self.model, self._data)
        ball = (sim.state.ball_pos_w[0].double(), sim.state.ball_lin_vel_w[0].double(), drag_per_m)
        self._draw_scene(released, trail, ball)

    def _draw_scene(self, released: bool, trail: list[np.ndarray], ball=None) -> None:
        """The robot as ``self._data`` poses it, the trail, and (``ball`` = (position, velocity,
        drag), before the release) the path predicted from the ball's state."""
        scene = self.server.scene
        with self.server.atomic():
            self.sim_scene.update(self._data)
            if ball is not None and not released and float(torch.linalg.vector_norm(ball[1])) > _MIN_PATH_SPEED_MPS:
                path = ballistics.trajectory(ball[0], ball[1], drag=ball[2], dt=0.02).numpy()
                if len(path) > 1:
                    segments = np.stack([path[:-1], path[1:]], axis=1).astype(np.float32)
                    scene.add_line_segments("/predicted", segments, _PATH_RGB, thickness=0.02)
            if len(trail) > 1:
                pts = np.asarray(trail, dtype=np.float32)
                scene.add_line_segments("/trail", np.stack([pts[:-1], pts[1:]], axis=1), _TRAIL_RGB, thickness=0.03)

    def _pace(self, t0: float, dt_s: float) -> None:
        speed = max(float(self._speed.value), 0.05)
        time.sleep(max(0.0, dt_s / speed - (time.perf_counter() - t0)))

    # --- throwing -----------------------------------------------------------------------------

    def throw(self, target: tuple[float, float, float] | None = None) -> ThrowResult:
        """Run one throw at ``target`` (θ̃, φ rad, r m; default the sliders'), streaming it to the page."""
        target = tuple(float(v) for v in (target or self._slider_target()))
        self._button.disabled = True
        self._result.content = "throwing…"
        for name in ("/predicted", "/trail"):
            self.server.scene.remove_by_name(name)
        try:
            if self.episodes is not None:
                result = self._replay_episode()
            elif self.trajectory is not None:
                result = self._replay()
            else:
                result = self._throw_policy(target)
        finally:
            self._button.disabled = False
        self.results.append(result)
        self._result.content = result.markdown()
        return result

    def _throw_policy(self, target: tuple[float, float, float]) -> ThrowResult:
        from throwlab.play import EpisodeRun, make_play_env

        assert self.policy is not None
        if self.general:
            env = make_play_env(self.policy, seed=self.cfg.seed, distance_m=None, target=target)
        else:
            env = make_play_env(self.policy, seed=self.cfg.seed, distance_m=target[2], target=None)
        self._set_frame(env.sim.state)
        self._show_target(target)
        drag = float(self.policy.env_cfg.drag_per_m)
        episode, trail, frames = EpisodeRun(env, self.policy), [], 0
        t0 = time.perf_counter()
        for _ in episode:
            released = bool(env.state.released[0])
            if released:
                trail.append(env.sim.state.ball_pos_w[0].numpy().copy())
            self._draw(env.sim, released, trail, drag)
            frames += 1
            self._pace(t0, env.control_dt_s)
            t0 = time.perf_counter()
        o = episode.outcome
        return ThrowResult(
            target=target,
            throw_error_m=o["throw_error_m"],
            stable=o["stable"],
            fell=o["fell"],
            release_speed_mps=o["release_speed_mps"],
            frames=frames,
            replay=False,
        )

    def _replay(self) -> ThrowResult:
        from throwlab.sim2sim.replay import ReplayRun

        assert self.trajectory is not None
        run = ReplayRun(self.trajectory, self.contract)
        robot = run.robot
        self._set_frame(robot.sim.state)
        self._show_target(self.trajectory.target)
        trail, frames = [], 0
        t0 = time.perf_counter()
        for _ in run:
            if robot.released:
                trail.append(robot.ball_pos_w)
            self._draw(robot.sim, robot.released, trail, 0.0)
            frames += 1
            self._pace(t0, self.contract.control_dt_s)
            t0 = time.perf_counter()
        res = run.result()
        return ThrowResult(
            target=tuple(self.trajectory.target),  # type: ignore[arg-type]
            throw_error_m=res.throw_error_m,
            stable=not robot.fallen(),
            fell=robot.fallen(),
            release_speed_mps=robot.release_speed_mps,
            frames=frames,
            replay=True,
        )

    def serve(self, *, until: threading.Event | None = None) -> None:
        """Run the page's throws until ``until`` is set, :meth:`close` is called or Ctrl-C."""
        stop = until or threading.Event()
        while not (stop.is_set() or self._closed.is_set()):
            try:
                target = self._requests.get(timeout=0.1)
            except queue.Empty:
                continue
            if target is not None:
                self.throw(target)

    def close(self) -> None:
        self._closed.set()
        self._requests.put(None)
        self.guard.close()
        self.server.stop()


def serve(cfg: ViewCfg, *, log=print) -> None:
    """``throwlab view``: start the viewer and serve the page until Ctrl-C."""
    viewer = ThrowViewer(cfg)
    port = viewer.guard.port
    if viewer.token:
        log(
            f"throwlab view: serving to the network on {cfg.host}:{port} (--expose): anyone who can reach "
            "this port and has the URL below can drive the viewer; the traffic is not encrypted"
        )
        log(f"throwlab view: open {viewer.url} in a browser. Ctrl-C stops.")
    else:
        log(
            f"throwlab view: open {viewer.url} in a browser "
            f"(on a remote machine: ssh -L {port}:localhost:{port} HOST). Ctrl-C stops."
        )
    try:
        viewer.serve()
    except KeyboardInterrupt:
        pass
    finally:
        viewer.close()
