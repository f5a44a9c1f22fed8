"""``throwlab view``: throw in the browser. A viser server shows the robot, the ball, the target,
the ballistic path predicted from the ball's state (in the hand, then at the release) and the result.

Aim with the sliders (θ̃, φ, r) or click the ground (φ and r so that the target lies above the
clicked point, θ̃ kept); *Throw* runs one nominal episode (no randomisation, deterministic
actions) of the same CPU simulation as training and evaluation, streamed at the chosen speed.
With a trajectory file (``throwlab replay``'s), *Throw* replays it open loop on the deploy path's
simulated robot instead; with an episode file (``throwlab eval --record-episodes``), *Replay*
shows the chosen evaluation episode's recorded motion; with a flight log (``--log``), *Replay*
shows a logged throw beside the throw the same export makes on the nominal simulated robot.

Every throw is kept as frames (:class:`~throwlab.view.take.Take`): *Pause*, *Step* back and
forth and the timeline scrub it, *Play* plays it again at any speed; markers show the release
point, the landing point and the E segment (the path's closest approach to the target); earlier
throws can stay drawn; the camera frames the whole arc, follows the ball, or is left alone. No
display and no GPU are needed: the page renders in the browser.
"""

from __future__ import annotations

import math
import queue
import secrets
import socket
import threading
from pathlib import Path

import mujoco
import numpy as np
import torch

from throwlab.view.cfg import ViewCfg
from throwlab.view.player import Player
from throwlab.view.scene import MujocoScene
from throwlab.view.take import Frame, Take, ThrowResult, aim_at_ground_point, ground_hit, pose_qpos

_TARGET_RGB = (230, 25, 25)
_PLAN_OPACITY = 0.35
_HINTS = {
    "policy": "Aim with the sliders or click the ground, then *Throw*.",
    "trajectory": "*Throw* replays the trajectory file open loop on the simulated robot.",
    "episodes": "Pick an episode (the order, then its number), then *Replay*.",
    "log": "Pick a throw of the log, then *Replay*: the translucent robot is the plan (the nominal simulated robot).",
}


def _need_viser():
    try:
        import viser
    except ImportError:
        raise RuntimeError("throwlab view needs viser: pip install 'throwlab[view]'") from None
    return viser


class ThrowViewer:
    """The viewer's server, scene and controls; :meth:`throw` runs one throw, :meth:`serve` the page's."""

    def __init__(self, cfg: ViewCfg) -> None:
        viser = _need_viser()
        from throwlab.play import make_play_env
        from throwlab.policies import load_policy

        self.cfg = cfg
        self.results: list[ThrowResult] = []
        self._requests: queue.Queue[tuple | None] = queue.Queue()
        self.trajectory = None
        self.episodes = None
        self.flight = None
        self.policy = None
        self._closed = threading.Event()
        initial_sim = None  # the simulation whose reset state the scene shows before the first throw
        theta_range, phi_range, r_range = ((0.0, 1.0), (0.0, 2 * math.pi), (0.1, 50.0))
        self.general = True
        if cfg.episodes:
            from throwlab.episode_file import load_episodes
            from throwlab.robots.loader import load_model
            from throwlab.robots.specs import UNRECORDED_HOME_TARGETS, get_robot_spec
            from throwlab.sim.addresses import model_addresses

            self.mode = "episodes"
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
            self._ball_radius_m = float(self._addresses.ball_radius_m)
            start = self.episodes.episode(cfg.episode)["command"]
            a = self.episodes.arrays
            self._set_frame_from(a["base_pos_w"][0, cfg.episode], a["base_quat_w"][0, cfg.episode])
        elif cfg.log:
            from throwlab.view.flight import FlightLogSource

            self.mode = "log"
            self.flight = FlightLogSource(cfg.log, cfg.export)
            model = self.flight.model
            self._addresses = self.flight.addresses
            self._ball_radius_m = self.flight.scene.ball_radius_m
            self._set_frame_from(self.flight.scene.home_base_pos_w, self.flight.scene.home_base_quat_w)
            self._log_throw = 0
            start = self.flight.target(0)
        elif cfg.trajectory:
            from throwlab.deploy.contract import load_contract
            from throwlab.sim2sim.mujoco_robot import MujocoRobot
            from throwlab.sim2sim.replay import Trajectory

            self.mode = "trajectory"
            self.trajectory = Trajectory.load(cfg.trajectory)
            self.contract = load_contract(self.trajectory.export_dir)
            robot = MujocoRobot.from_contract(self.contract)  # the replay's robot, for its model and frame
            model = robot.sim.model
            self._ball_radius_m = robot.ball_radius_m
            self._set_frame(robot.sim.state)
            initial_sim = robot.sim
            start = self.trajectory.target
        else:
            self.mode = "policy"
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
            self._ball_radius_m = env.sim.ball_radius_m
            self._set_frame(env.sim.state)
            initial_sim = env.sim
        self.r_range_m = (float(r_range[0]), float(r_range[1]))
        self.model = model
        self._scratch = mujoco.MjData(model)  # frames are made in it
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
        self.sim_scene = MujocoScene(self.server.scene, model)
        self.ghost_scene = (
            MujocoScene(self.server.scene, model, root="/plan", opacity=_PLAN_OPACITY, floor=False)
            if self.flight is not None
            else None
        )
        self._target_node = self.server.scene.add_icosphere("/target", radius=0.12, color=_TARGET_RGB)
        self._build_gui(theta_range, phi_range, start)
        self._show_target(start)
        self.player.frame_camera(self._origin_w(), self._target_w())
        if initial_sim is not None:  # the robot standing at its reset state, not its bodies at the origin
            initial_sim.batch.get_data(0, self._data)
            mujoco.mj_kinematics(self.model, self._data)
            self.sim_scene.update(self._data)
        if self.episodes is not None:
            self.select_episode(cfg.episode)
        if self.flight is not None:
            self.select_log_throw(0)

    # The throw on screen and its playback (throwlab.view.player).
    take = property(lambda self: self.player.take)
    cursor = property(lambda self: self.player.cursor)
    kept = property(lambda self: self.player.kept)
    pace_note = property(lambda self: self.player.pace_note)
    _data = property(lambda self: self.player.data, doc="The MjData the scene is drawn from.")

    def pause(self) -> None:
        self.player.pause()

    def play_request(self) -> None:
        self.player.play_request()

    def step(self, direction: int) -> None:
        self.player.step(direction)

    @property
    def url(self) -> str:
        host = socket.gethostname() if self.cfg.host in ("0.0.0.0", "::") else self.cfg.host
        host = f"[{host}]" if ":" in host else host
        return f"http://{host}:{self.guard.port}/" + (f"?token={self.token}" if self.token else "")

    # --- controls -----------------------------------------------------------------------------

    def _build_gui(self, theta_range, phi_range, start) -> None:
        gui = self.server.gui
        titles = {
            "episodes": lambda: (
                f"episodes of {self.episodes.meta.get('policy', '?')} ({self.episodes.meta.get('actions', '?')} actions)"
            ),
            "trajectory": lambda: f"replay of {Path(self.cfg.trajectory).name}",
            "log": lambda: f"flight log {Path(self.cfg.log).name} ({self.flight.num_throws} throws)",
            "policy": lambda: f"policy {self.cfg.policy}",
        }
        gui.add_markdown(f"**throwlab** · {titles[self.mode]()}")
        fixed = self.mode != "policy"
        if self.episodes is not None:
            self._order = gui.add_dropdown("episodes", ("evaluated", "worst", "unstable"), initial_value="evaluated")
            n = self.episodes.num_episodes
            self._pick = gui.add_slider(
                "episode (in that order)", min=0, max=max(n - 1, 1), step=1, initial_value=min(self.cfg.episode, n - 1)
            )
            self._order.on_update(lambda _: self._on_pick(reset=True))
            self._pick.on_update(lambda _: self._on_pick(reset=False))
        if self.flight is not None:
            n = self.flight.num_throws
            self._log_pick = gui.add_slider(
                "throw of the log", min=0, max=max(n - 1, 1), step=1, initial_value=0, disabled=n == 1
            )
            self._log_pick.on_update(lambda _: self.select_log_throw(min(int(self._log_pick.value), n - 1)))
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
        self._button = gui.add_button("Throw" if self.mode in ("policy", "trajectory") else "Replay")
        if self.mode in ("episodes", "log"):
            self._episode_info = gui.add_markdown("")
        self._result = gui.add_markdown(_HINTS[self.mode])
        # Playback: every throw is kept as frames.
        self.player = Player(
            self.server,
            self.sim_scene,
            self.ghost_scene,
            self._ball_radius_m,
            speed=self.cfg.speed,
            replay=lambda: self._requests.put(("play",)),
            closed=self._closed,
        )
        if not fixed:
            for slider in (self._theta, self._phi, self._r):
                slider.on_update(lambda _: self._show_target(self._slider_target()))
        self._button.on_click(lambda _: self._requests.put(("throw", self._slider_target())))
        if not fixed and self.general:
            self.server.scene.on_click()(self._on_scene_click)

    # --- recorded episodes and flight logs ------------------------------------------------------

    def select_episode(self, index: int) -> dict:
        """Show episode ``index`` of the episode file (its target, its first frame, its record)."""
        assert self.episodes is not None
        info = self.episodes.episode(index)
        self._episode_index = index
        a = self.episodes.arrays
        self._set_frame_from(a["base_pos_w"][0, index], a["base_quat_w"][0, index])
        theta, phi, r = info["command"]
        self._set_sliders(info["command"])
        self._target_node.position = info["target_pos_w"]
        self.player.new_take(self._episode_take(index, frames=1), keep=False)
        self.player.show_frame(0)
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
        # The episode box holds an index into this order: never one past its end.
        self._pick.max = max(len(order) - 1, 1)
        if reset or int(self._pick.value) > len(order) - 1:
            self._pick.value = 0 if reset else len(order) - 1
        self.select_episode(order[min(int(self._pick.value), len(order) - 1)])

    def _episode_frame(self, index: int, frame: int) -> Frame:
        a = self.episodes.arrays
        q = pose_qpos(
            self._scratch.qpos,
            self._addresses,
            a["base_pos_w"][frame, index],
            a["base_quat_w"][frame, index],
            a["joint_pos"][frame, index],
            a["ball_pos_w"][frame, index],
        )
        return Frame(
            qpos=q.copy(),
            released=bool(a["released"][frame, index]),
            ball_pos_w=a["ball_pos_w"][frame, index].astype(np.float64),
            ball_vel_w=np.full(3, np.nan),
            time_s=frame * self.episodes.control_dt_s,
        )

    def _episode_take(self, index: int, frames: int) -> Take:
        info = self.episodes.episode(index)
        take = Take(
            target_w=np.asarray(info["target_pos_w"], dtype=np.float64),
            origin_w=self._origin_w(),
            dt_s=self.episodes.control_dt_s,
            label=f"episode {index}",
        )
        take.frames.extend(self._episode_frame(index, k) for k in range(frames))
        return take

    def select_log_throw(self, throw: int) -> None:
        """Show throw ``throw`` of the flight log at its first tick, beside its plan."""
        assert self.flight is not None
        self._log_throw = throw
        self._set_sliders(self.flight.target(throw))
        take = self.flight.logged(throw)
        take.ghost = self.flight.planned(throw)
        self._target_node.position = tuple(float(v) for v in take.target_w)
        self.player.new_take(take, keep=False)
        self.player.show_frame(0)
        self._episode_info.content = (
            f"log throw **{throw}** of {self.flight.num_throws}: {len(take.frames)} ticks logged, "
            f"the plan {len(take.ghost.frames)}"
        )

    def _log_result(self) -> ThrowResult:
        from throwlab.view.flight import joint_deviation, release_frame

        take = self.player.take
        plan = take.ghost
        logged, planned = take.markers(self._ball_radius_m), plan.markers(self._ball_radius_m)
        dev, frame, joint = joint_deviation(take, plan, self._addresses)
        names = self.flight.contract.joint_names
        detail = (
            f"closest approach logged {_m(logged.closest_distance_m)}, planned {_m(planned.closest_distance_m)}; "
            f"released at tick {release_frame(take)} (planned {release_frame(plan)}); "
            + (f"joints: largest |logged − planned| {dev:.3f} rad ({names[joint]}, tick {frame})" if frame >= 0 else "")
        )
        faults = [f for t in self.flight.log.throw_ticks(self._log_throw) for f in t.get("faults") or []]
        plural = "s" if len(faults) > 1 else ""
        first = (
            f"{len(faults)} fault{plural} logged, the first {faults[0]['kind']} at tick {faults[0]['tick']}"
            if faults
            else ""
        )
        return ThrowResult(
            target=self.flight.target(self._log_throw),
            throw_error_m=logged.closest_distance_m,
            stable=not faults,
            fell=False,
            release_speed_mps=math.nan,
            frames=len(take.frames),
            replay=True,
            failure=first,
            detail=detail,
        )

    # --- aiming -------------------------------------------------------------------------------

    def _set_sliders(self, command) -> None:
        theta, phi, r = command
        self._theta.value, self._phi.value = round(theta, 2), round(math.degrees(phi)) % 360
        self._r.value = min(max(round(r, 2), self._r.min), self._r.max)

    def _slider_target(self) -> tuple[float, float, float]:
        if self.episodes is not None:
            return self.episodes.episode(self._episode_index)["command"]
        if self.flight is not None:
            return self.flight.target(self._log_throw)
        if self.trajectory is not None:
            return tuple(self.trajectory.target)  # type: ignore[return-value]
        # Within the policy's trained ranges (a distance policy's are (0, 0)).
        (t_lo, t_hi), (p_lo, p_hi) = self._ranges
        theta = min(max(float(self._theta.value), t_lo), t_hi)
        phi = min(max(math.radians(float(self._phi.value)), p_lo), p_hi)
        return (theta, phi, float(self._r.value))

    def _on_scene_click(self, event) -> None:
        hit = ground_hit(np.asarray(event.ray_origin, dtype=np.float64), np.asarray(event.ray_direction))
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

    def _origin_w(self) -> np.ndarray:
        return np.array([*self._origin_xy, 0.0])

    def _target_w(self) -> np.ndarray:
        return np.asarray(self._target_node.position, dtype=np.float64)

    def _show_target(self, target) -> None:
        from throwlab.targets import target_position_w

        command = torch.tensor([target], dtype=torch.float64)
        pos = target_position_w(self._base_pos_w, self._base_quat_w, command)[0]
        self._target_node.position = tuple(float(v) for v in pos)

    # --- throwing -----------------------------------------------------------------------------

    def throw(self, target: tuple[float, float, float] | None = None) -> ThrowResult:
        """Run one throw at ``target`` (θ̃, φ rad, r m; default the sliders'), streaming it to the
        page (a replay mode: its file's throw); the throw stays on screen to play, step and scrub."""
        target = tuple(float(v) for v in (target or self._slider_target()))
        self._button.disabled = True
        self._result.content = "throwing…"
        self.player.start()
        try:
            if self.episodes is not None:
                info = self.episodes.episode(self._episode_index)
                self.player.new_take(self._episode_take(self._episode_index, frames=0), keep=True)
                index = self._episode_index
                self.player.run(self._episode_frame(index, k) for k in range(info["frames"]))
                result = ThrowResult(
                    target=info["command"],
                    throw_error_m=info["throw_error_m"],
                    stable=info["stable"],
                    fell=info["fell"],
                    release_speed_mps=info["release_speed_mps"],
                    frames=info["frames"],
                    replay=True,
                    failure=info["failure"],
                )
            elif self.flight is not None:
                self.player.cursor = -1
                self.player.frame_camera(self._origin_w(), self._target_w())
                self.player.run(None)
                result = self._log_result()
            elif self.trajectory is not None:
                result = self._replay()
            else:
                result = self._throw_policy(target)
        finally:
            self._button.disabled = False
        self.results.append(result)
        self._result.content = result.markdown()
        return result

    def play(self) -> None:
        """Play the throw on screen again from the frame on screen (its start after its last)."""
        if self.player.take is not None and self.player.take.frames:
            self.player.run(None)

    def _sim_frame(self, sim, released: bool, t_s: float) -> Frame:
        sim.batch.get_data(0, self._scratch)
        return Frame(
            qpos=self._scratch.qpos.copy(),
            released=released,
            ball_pos_w=sim.state.ball_pos_w[0].double().numpy().copy(),
            ball_vel_w=sim.state.ball_lin_vel_w[0].double().numpy().copy(),
            time_s=t_s,
        )

    def _throw_policy(self, target: tuple[float, float, float]) -> ThrowResult:
        from throwlab.play import EpisodeRun, make_play_env

        assert self.policy is not None
        if self.general:
            env = make_play_env(self.policy, seed=self.cfg.seed, distance_m=None, target=target)
        else:
            env = make_play_env(self.policy, seed=self.cfg.seed, distance_m=target[2], target=None)
        self._set_frame(env.sim.state)
        self._show_target(target)
        self.player.frame_camera(self._origin_w(), self._target_w())
        take = Take(
            target_w=self._target_w(),
            origin_w=self._origin_w(),
            dt_s=env.control_dt_s,
            drag_per_m=float(self.policy.env_cfg.drag_per_m),
            label=f"throw {len(self.results)}",
        )
        self.player.new_take(take, keep=True)
        episode = EpisodeRun(env, self.policy)
        self.player.run(
            self._sim_frame(env.sim, bool(env.state.released[0]), step * env.control_dt_s) for step in episode
        )
        o = episode.outcome
        return ThrowResult(
            target=target,
            throw_error_m=o["throw_error_m"],
            stable=o["stable"],
            fell=o["fell"],
            release_speed_mps=o["release_speed_mps"],
            frames=len(take.frames),
            replay=False,
        )

    def _replay(self) -> ThrowResult:
        from throwlab.sim2sim.replay import ReplayRun

        assert self.trajectory is not None
        run = ReplayRun(self.trajectory, self.contract)
        robot = run.robot
        self._set_frame(robot.sim.state)
        self._show_target(self.trajectory.target)
        self.player.frame_camera(self._origin_w(), self._target_w())
        take = Take(target_w=self._target_w(), origin_w=self._origin_w(), dt_s=self.contract.control_dt_s)
        self.player.new_take(take, keep=True)
        self.player.run(self._sim_frame(robot.sim, robot.released, (t + 1) * self.contract.control_dt_s) for t in run)
        res = run.result()
        return ThrowResult(
            target=tuple(self.trajectory.target),  # type: ignore[arg-type]
            throw_error_m=res.throw_error_m,
            stable=not robot.fallen(),
            fell=robot.fallen(),
            release_speed_mps=robot.release_speed_mps,
            frames=len(take.frames),
            replay=True,
        )

    def serve(self, *, until: threading.Event | None = None) -> None:
        """Run the page's throws and playbacks until ``until`` is set, :meth:`close` is called or Ctrl-C."""
        stop = until or threading.Event()
        while not (stop.is_set() or self._closed.is_set()):
            try:
                request = self._requests.get(timeout=0.1)
            except queue.Empty:
                continue
            if request is None:
                continue
            if request[0] == "throw":
                self.throw(request[1])
            elif request[0] == "play":
                self.play()

    def close(self) -> None:
        self._closed.set()
        self._requests.put(None)
        self.guard.close()
        self.server.stop()


def _m(value: float) -> str:
    return "unknown" if math.isnan(value) else f"{value:.3f} m"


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
