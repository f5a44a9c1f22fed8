"""The viewer's playback: the throw on screen as frames, and the page's controls over them.

:class:`Player` owns the take on screen (:class:`~throwlab.view.take.Take`), the frame shown, the
throws kept drawn and the camera, and the controls that move them: *Play*, *Pause*, *◂ Step*,
*Step ▸*, the frame slider, the speed, *keep earlier throws* and the camera's mode. A throw being
made and a recorded one play through the same :meth:`Player.run`; the page's buttons and slider
run in viser's threads and the playback in the viewer's serve thread, so drawing holds one lock.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Iterator

import mujoco
import numpy as np
import torch

from throwlab import ballistics
from throwlab.view.take import Frame, Take, arc_camera

_PATH_RGB = (40, 110, 255)
_TRAIL_RGB = (255, 200, 20)
_PLAN_RGB = (170, 60, 220)
_KEPT_RGB = (150, 130, 70)
_RELEASE_RGB = (255, 255, 255)
_LANDING_RGB = (20, 200, 90)
_E_RGB = (255, 120, 0)
_MIN_PATH_SPEED_MPS = 0.5
"""The predicted path is drawn once the ball moves faster than this (a held ball drops, not flies)."""
CAMERAS = ("frame the throw", "follow the ball", "free")
"""The camera's modes: framing the whole arc at each throw, following the ball, or left alone."""


def _segments(points: np.ndarray) -> np.ndarray:
    pts = np.asarray(points, dtype=np.float32)
    return np.stack([pts[:-1], pts[1:]], axis=1)


class Player:
    """The take on screen and its playback controls, added to ``server``'s panel where built.

    ``scene`` draws the robot (``ghost``, when given, a take's ghost beside it); ``replay`` asks the
    serve thread to play the take again (*Play* on a finished throw); ``closed`` ends a pause.
    """

    def __init__(
        self,
        server,
        scene,
        ghost,
        ball_radius_m: float,
        *,
        speed: float,
        replay: Callable[[], None],
        closed: threading.Event,
    ) -> None:
        self.server, self.scene, self.ghost = server, scene, ghost
        self.model = scene.model
        self.ball_radius_m = float(ball_radius_m)
        self._replay, self._closed = replay, closed
        self.data = mujoco.MjData(self.model)
        self._ghost_data = mujoco.MjData(self.model)
        self.take: Take | None = None
        """The throw on screen (its frames so far while it is made)."""
        self.cursor = -1
        """The frame of :attr:`take` on screen."""
        self.kept: list[Take] = []
        """Earlier throws still drawn ("keep earlier throws")."""
        self.pace_note = ""
        """What the last playback's pace was, where it fell short of the speed asked."""
        self.busy = False
        """A throw or a playback is running (in the serve thread)."""
        self.framing: tuple[np.ndarray, np.ndarray] | None = None
        """(origin, target) of the throw the camera frames (m, world)."""
        self._paused = threading.Event()
        self._steps = 0
        self.lock = threading.RLock()
        gui = server.gui
        self.play_button = gui.add_button("Play")
        self.pause_button = gui.add_button("Pause")
        self.step_back = gui.add_button("◂ Step")
        self.step_forth = gui.add_button("Step ▸")
        self.timeline = gui.add_slider("frame", min=0, max=1, step=1, initial_value=0, disabled=True)
        self.clock = gui.add_markdown("")
        self.speed = gui.add_slider("speed (× real time)", min=0.05, max=10.0, step=0.05, initial_value=speed)
        self.pace_info = gui.add_markdown("")
        self.keep = gui.add_checkbox("keep earlier throws", initial_value=False)
        self.camera = gui.add_dropdown("camera", CAMERAS, initial_value=CAMERAS[0])
        self.play_button.on_click(lambda _: self.play_request())
        self.pause_button.on_click(lambda _: self.pause())
        self.step_back.on_click(lambda _: self.step(-1))
        self.step_forth.on_click(lambda _: self.step(+1))
        self.timeline.on_update(self._on_scrub)
        self.keep.on_update(lambda _: self._on_keep())
        self.camera.on_update(lambda _: self.frame_camera())

    # --- the page's controls ------------------------------------------------------------------

    def pause(self) -> None:
        self._paused.set()

    def play_request(self) -> None:
        """*Play*: resume a paused throw, or play the throw on screen again from the frame on
        screen (from its start if that is its last)."""
        if self.busy:
            self._paused.clear()
        elif self.take is not None and self.take.frames:
            self._paused.clear()
            self._replay()

    def step(self, direction: int) -> None:
        """*Step*: one frame back or forth; forth past the last frame of a throw being made lets
        the simulation make one more. Pauses first."""
        self._paused.set()
        with self.lock:
            if self.take is None or not self.take.frames:
                return
            k = self.cursor + direction
            if 0 <= k < len(self.take.frames):
                self.show_frame(k)
            elif direction > 0 and self.busy:
                self._steps += 1

    def _on_scrub(self, event) -> None:
        if event.client is None or self.take is None or not self.take.frames:
            return  # the playback moving the slider, not the user
        self._paused.set()
        with self.lock:
            self.show_frame(min(int(self.timeline.value), len(self.take.frames) - 1))

    def _on_keep(self) -> None:
        if not self.keep.value:
            self.kept.clear()
            self.server.scene.remove_by_name("/kept")

    # --- playing ------------------------------------------------------------------------------

    def new_take(self, take: Take, *, keep: bool) -> None:
        """Put ``take`` on screen; ``keep``: the one it replaces stays drawn if asked."""
        with self.lock:
            if keep and self.keep.value and self.take is not None and len(self.take.frames) > 1:
                self.kept.append(self.take)
                self._draw_kept()
            self.take, self.cursor = take, -1
            for name in ("/throw", "/plan_path"):
                self.server.scene.remove_by_name(name)
            self.timeline.max = max(len(take.frames) - 1, 1)
            self.timeline.value = 0
            self.timeline.disabled = False

    def _wait_if_paused(self) -> bool:
        """Block while paused (a *Step* lets one frame through); False once the viewer closes."""
        while self._paused.is_set():
            if self._closed.is_set():
                return False
            with self.lock:
                if self._steps > 0:
                    self._steps -= 1
                    return True
            time.sleep(0.02)
        return True

    def run(self, frames: Iterator[Frame] | None) -> None:
        """Show the take's frames as ``frames`` makes them (a throw being made), or, with None, the
        take's recorded frames from the one after the cursor on (from the start after the last), at
        the speed asked; note where the pace fell short of it."""
        take = self.take
        assert take is not None
        if frames is None:
            self._paused.clear()
            if self.cursor >= len(take.frames) - 1:
                self.cursor = -1
        shown, busy_s = 0, 0.0
        self.busy = True
        try:
            while self._wait_if_paused():
                t0 = time.perf_counter()
                if frames is not None:
                    item = next(frames, None)  # the simulation's step, outside the drawing lock
                    if item is None:
                        break
                with self.lock:
                    if frames is not None:
                        take.frames.append(item)
                        self.timeline.max = max(len(take.frames) - 1, 1)
                        k = len(take.frames) - 1
                    else:
                        k = self.cursor + 1
                        if k >= len(take.frames):
                            break
                    self.show_frame(k)
                shown += 1
                busy_s += time.perf_counter() - t0
                self._pace(t0, take.dt_s)
        finally:
            self.busy = False
            self._steps = 0
        speed = max(float(self.speed.value), 0.05)
        reached = shown * take.dt_s / busy_s if busy_s > 0 else math.inf
        live = "simulates live; *Play* replays the throw at the speed asked" if frames is not None else "draws"
        self.pace_note = (
            f"ran at ×{reached:.2f} of real time: ×{speed:g} asked is faster than this machine {live}"
            if shown > 5 and reached < 0.9 * speed
            else ""
        )
        self.pace_info.content = self.pace_note

    def start(self) -> None:
        """A throw starts: unpaused."""
        self._paused.clear()

    def _pace(self, t0: float, dt_s: float) -> None:
        speed = max(float(self.speed.value), 0.05)
        time.sleep(max(0.0, dt_s / speed - (time.perf_counter() - t0)))

    # --- drawing ------------------------------------------------------------------------------

    def show_frame(self, k: int) -> None:
        """Draw frame ``k`` of the take on screen: the robot, the predicted path (from the last
        frame in the hand), the trail, the markers found so far, the take's ghost beside it."""
        take = self.take
        assert take is not None and 0 <= k < len(take.frames)
        self.cursor = k
        frame = take.frames[k]
        self.data.qpos[:] = frame.qpos
        mujoco.mj_kinematics(self.model, self.data)
        with self.server.atomic():
            self.scene.update(self.data)
            self._draw_paths("/throw", take, k, _TRAIL_RGB, predicted=True)
            ghost = take.ghost
            if ghost is not None and self.ghost is not None and ghost.frames:
                g = min(k, len(ghost.frames) - 1)
                self._ghost_data.qpos[:] = ghost.frames[g].qpos
                mujoco.mj_kinematics(self.model, self._ghost_data)
                self.ghost.update(self._ghost_data)
                self._draw_paths("/plan_path", ghost, g, _PLAN_RGB, predicted=False)
            self.timeline.value = k
            self.clock.content = f"t = {frame.time_s:.2f} s · frame {k} of {len(take.frames) - 1}" + (
                " · released" if frame.released else ""
            )
            if str(self.camera.value) == "follow the ball" and np.all(np.isfinite(frame.ball_pos_w)):
                self.set_cameras(frame.ball_pos_w + np.array([-1.5, -4.0, 1.5]), frame.ball_pos_w)

    def _draw_paths(self, root: str, take: Take, k: int, rgb, *, predicted: bool) -> None:
        """Under ``root``: the ball's trail to frame k, the markers known by then and (``predicted``)
        the path predicted from the last frame the ball was in the hand."""
        scene = self.server.scene
        scene.remove_by_name(root)
        trail = take.trail_w(k)
        if len(trail) > 1:
            scene.add_line_segments(f"{root}/trail", _segments(trail), rgb, thickness=0.03)
        if predicted:
            held = [j for j in range(k + 1) if not take.frames[j].released]
            if held:
                f = take.frames[held[-1]]
                vel = torch.as_tensor(f.ball_vel_w, dtype=torch.float64)
                if bool(torch.isfinite(vel).all()) and float(torch.linalg.vector_norm(vel)) > _MIN_PATH_SPEED_MPS:
                    pos = torch.as_tensor(f.ball_pos_w, dtype=torch.float64)
                    path = ballistics.trajectory(pos, vel, drag=take.drag_per_m, dt=0.02).numpy()
                    if len(path) > 1:
                        scene.add_line_segments(f"{root}/predicted", _segments(path), _PATH_RGB, thickness=0.02)
        m = take.markers(self.ball_radius_m, upto=k)
        if m.release_w is not None:
            scene.add_icosphere(f"{root}/release", radius=0.06, color=_RELEASE_RGB, position=tuple(m.release_w))
        if m.landing_w is not None:
            scene.add_icosphere(f"{root}/landing", radius=0.09, color=_LANDING_RGB, position=tuple(m.landing_w))
        if m.closest_w is not None:
            seg = np.stack([m.closest_w, take.target_w])[None].astype(np.float32)
            scene.add_line_segments(f"{root}/e_segment", seg, _E_RGB, thickness=0.04)

    def _draw_kept(self) -> None:
        scene = self.server.scene
        scene.remove_by_name("/kept")
        for i, take in enumerate(self.kept):
            trail = take.trail_w()
            if len(trail) > 1:
                scene.add_line_segments(f"/kept/{i}/trail", _segments(trail), _KEPT_RGB, thickness=0.02)
            m = take.markers(self.ball_radius_m)
            if m.landing_w is not None:
                scene.add_icosphere(f"/kept/{i}/landing", radius=0.06, color=_KEPT_RGB, position=tuple(m.landing_w))
            scene.add_icosphere(f"/kept/{i}/target", radius=0.06, color=_KEPT_RGB, position=tuple(take.target_w))

    # --- the camera ---------------------------------------------------------------------------

    def set_cameras(self, position, look_at) -> None:
        position, look_at = tuple(float(v) for v in position), tuple(float(v) for v in look_at)
        for client in self.server.get_clients().values():
            with client.atomic():
                client.camera.position = position
                client.camera.look_at = look_at

    def frame_camera(self, origin_w: np.ndarray | None = None, target_w: np.ndarray | None = None) -> None:
        """Frame the throw from ``origin_w`` to ``target_w`` (default: the last framed): in the
        "frame the throw" mode every page's camera (and a new page's) sees the whole arc, whatever
        its azimuth."""
        if origin_w is not None and target_w is not None:
            self.framing = (np.asarray(origin_w, dtype=np.float64), np.asarray(target_w, dtype=np.float64))
        if str(self.camera.value) != "frame the throw" or self.framing is None:
            return
        position, look_at = arc_camera(*self.framing)
        initial = self.server.initial_camera
        initial.position, initial.look_at = tuple(position), tuple(look_at)
        self.set_cameras(position, look_at)
