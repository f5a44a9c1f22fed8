"""The browser viewer: its meshes and aiming at hand-computed points, and the real page in headless
Chromium (Debian's ``chromium`` through Playwright) throwing through its own controls.

``THROWLAB_VIEW_SCREENSHOT=docs/viewer.png pytest tests/test_view.py -k browser`` keeps the
browser test's screenshot (the README's picture of the viewer).
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import threading
from pathlib import Path

import mujoco
import numpy as np
import pytest

from throwlab.view import ViewCfg
from throwlab.view.scene import primitive_mesh

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# Chromium as root in a sandboxed container, with no GPU and no network beyond loopback.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--use-angle=swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def test_a_capsule_mesh_spans_its_radius_and_half_length_plus_radius_along_z():
    vertices, faces = primitive_mesh(mujoco.mjtGeom.mjGEOM_CAPSULE, np.array([0.05, 0.1, 0.0]))
    np.testing.assert_allclose(vertices[:, 2].min(), -0.15, atol=1e-12)
    np.testing.assert_allclose(vertices[:, 2].max(), 0.15, atol=1e-12)
    np.testing.assert_allclose(np.hypot(vertices[:, 0], vertices[:, 1]).max(), 0.05, atol=1e-12)
    assert faces.min() == 0 and faces.max() == len(vertices) - 1


def test_box_cylinder_and_ellipsoid_meshes_have_their_half_extents():
    box, _ = primitive_mesh(mujoco.mjtGeom.mjGEOM_BOX, np.array([0.1, 0.2, 0.3]))
    np.testing.assert_allclose(box.max(axis=0), [0.1, 0.2, 0.3])
    np.testing.assert_allclose(box.min(axis=0), [-0.1, -0.2, -0.3])
    cyl, faces = primitive_mesh(mujoco.mjtGeom.mjGEOM_CYLINDER, np.array([0.04, 0.07, 0.0]))
    np.testing.assert_allclose([cyl[:, 2].min(), cyl[:, 2].max()], [-0.07, 0.07])
    np.testing.assert_allclose(np.hypot(cyl[:, 0], cyl[:, 1]).max(), 0.04)
    assert faces.max() == len(cyl) - 1
    ell, _ = primitive_mesh(mujoco.mjtGeom.mjGEOM_ELLIPSOID, np.array([0.1, 0.2, 0.3]))
    np.testing.assert_allclose(np.abs(ell).max(axis=0), [0.1, 0.2, 0.3], atol=1e-3)


def test_a_geom_without_a_mesh_is_a_one_line_error():
    with pytest.raises(ValueError, match="no mesh for MuJoCo geom type mjGEOM_HFIELD"):
        primitive_mesh(mujoco.mjtGeom.mjGEOM_HFIELD, np.zeros(3))


def test_clicking_the_ground_aims_above_the_point_in_the_command_frame():
    from throwlab.view.take import aim_at_ground_point

    # Frame at (1, 0) heading +y (yaw 90°): the point (1, 2) is 2 m straight ahead, φ = 0; at
    # θ̃ = 0.6 the target above it has r = 2 / √(1 − 0.36) = 2.5 m.
    phi, r = aim_at_ground_point(np.array([1.0, 2.0]), np.array([1.0, 0.0]), math.pi / 2, 0.6, (1.0, 8.0))
    assert phi == pytest.approx(0.0, abs=1e-12) and r == pytest.approx(2.5)
    # (0, 0) lies 1 m to the left of the heading: φ = 90°; r clipped to the range's lower 3 m.
    phi, r = aim_at_ground_point(np.array([0.0, 0.0]), np.array([1.0, 0.0]), math.pi / 2, 0.0, (3.0, 8.0))
    assert phi == pytest.approx(math.pi / 2) and r == 3.0


def test_view_options_out_of_range_are_one_line_errors():
    with pytest.raises(ValueError, match="port must be 0-65535"):
        ViewCfg(port=70000)
    with pytest.raises(ValueError, match="speed must be in"):
        ViewCfg(speed=0.0)
    with pytest.raises(ValueError, match="three kinds of replay"):
        ViewCfg(episodes="x.npz", trajectory="y.json")
    with pytest.raises(ValueError, match="three kinds of replay"):
        ViewCfg(log="f.mcap", trajectory="y.json")
    with pytest.raises(ValueError, match="--export names the export of a flight log"):
        ViewCfg(export="dir")
    with pytest.raises(ValueError, match="episode must be an index"):
        ViewCfg(episode=-1)


def test_the_throw_result_reads_as_one_line_of_markdown():
    from throwlab.view.take import ThrowResult

    res = ThrowResult((0.2, math.pi / 6, 5.0), 0.1844, True, False, 7.58, 69, replay=False)
    assert res.markdown() == (
        "**Throw: E = 0.184 m**, stable, release 7.6 m/s  \ntarget θ̃ 0.20, φ 30°, r 5.00 m (69 frames)"
    )
    assert "not thrown" in ThrowResult((0, 0, 4), math.nan, False, True, math.nan, 10, replay=True).markdown()


@pytest.mark.slow
def test_before_the_first_throw_the_policys_robot_stands_at_its_reset_state():
    """Policy mode: every body is drawn at the env's reset pose before any throw (it was drawn at
    the world origin, a pile of parts, until the first throw)."""
    from throwlab.view.app import ThrowViewer

    viewer = ThrowViewer(ViewCfg(policy="humanoid-general-1to5m", port=0))
    try:
        heights = [frame.position[2] for frame in viewer.sim_scene._bodies.values()]
        base = viewer.sim_scene._bodies[1].position
    finally:
        viewer.close()
    assert base[2] == pytest.approx(viewer._base_pos_w[0, 2].item(), abs=1e-6) and base[2] > 0.2
    assert len({round(h, 3) for h in heights}) > 5  # the bodies are spread over the robot's height


def test_the_viewer_replays_a_trajectory_file_as_the_replay_command_does(tmp_path):
    from throwlab.export import export_policy
    from throwlab.sim2sim.replay import record_trajectory, replay_in_sim
    from throwlab.view.app import ThrowViewer

    export_policy("quadruped_arm-distance-4m", tmp_path / "export")
    traj, _ = record_trajectory(tmp_path / "export", (0.0, 0.0, 4.0))
    path = traj.save(tmp_path / "traj.json")
    viewer = ThrowViewer(ViewCfg(trajectory=str(path), port=0, speed=10.0))
    try:
        # Before the first throw the robot stands where the replay's robot starts (not at the origin).
        assert viewer.sim_scene._bodies[1].position[2] > 0.3
        result = viewer.throw()
    finally:
        viewer.close()
    expected = replay_in_sim(traj)
    assert result.replay and result.target == (0.0, 0.0, 4.0)
    assert result.throw_error_m == pytest.approx(expected.throw_error_m, abs=1e-9)
    assert result.frames > traj.release_tick and result.stable


@pytest.mark.slow
def test_the_viewer_replays_a_recorded_evaluation_episode_as_it_was_evaluated(tmp_path):
    from throwlab.episode_file import load_episodes
    from throwlab.eval_files import EvalRunCfg, run_evaluation
    from throwlab.view.app import ThrowViewer

    out = tmp_path / "eval"
    run_evaluation(
        EvalRunCfg(
            policy="quadruped_arm-general-3to8m", episodes=4, actions="mean", out=str(out), record_episodes=True
        ),
        log=lambda _: None,
    )
    episodes = load_episodes(out / "episodes_mean.npz")
    viewer = ThrowViewer(ViewCfg(episodes=str(out / "episodes_mean.npz"), episode=2, port=0, speed=10.0))
    try:
        hand = viewer._addresses.hand_site
        a = episodes.arrays
        # The first frame as the evaluation left it: the ball in the hand that the recorded joint
        # angles put there (a wrong joint order would move the hand away).
        np.testing.assert_allclose(viewer._data.site_xpos[hand], a["ball_pos_w"][0, 2], atol=0.02)
        # Episode mode says what to do here (it showed the policy mode's hint), and the episode box
        # holds an index into the chosen order, never one past its end.
        from throwlab.view.app import _HINTS

        assert viewer._result.content == _HINTS["episodes"]
        viewer._pick.value = 3
        viewer._order.value = "unstable"
        unstable = episodes.order("unstable")
        if unstable:
            assert viewer._pick.max == max(len(unstable) - 1, 1) and viewer._pick.value <= len(unstable) - 1
        else:
            assert viewer._episode_info.content == "no unstable episodes in this file"
        worst = episodes.order("worst")[0]
        viewer.select_episode(worst)
        result = viewer.throw()
    finally:
        viewer.close()
    info = episodes.episode(worst)
    assert result.replay and result.frames == info["frames"]
    assert result.target == pytest.approx(info["command"])
    assert result.throw_error_m == pytest.approx(info["throw_error_m"], nan_ok=True)
    last = info["frames"] - 1
    np.testing.assert_allclose(viewer._data.qpos[0:3], a["base_pos_w"][last, worst], atol=1e-6)
    ball = viewer._addresses.ball_qpos
    np.testing.assert_allclose(viewer._data.qpos[ball : ball + 3], a["ball_pos_w"][last, worst], atol=1e-6)
    metrics = json.loads((out / "metrics.json").read_text())
    assert "--record-episodes" in metrics["command"]


def test_recording_episodes_without_an_output_directory_or_viewing_a_missing_file_is_a_one_line_error(capsys):
    from throwlab.cli import main

    assert main(["eval", "--record-episodes", "--episodes", "2"]) == 2
    assert "--record-episodes writes into --out DIR" in capsys.readouterr().err
    assert main(["view", "--episodes", "missing.npz", "--port", "0"]) == 2
    assert capsys.readouterr().err.strip().startswith("throwlab: error: no episode file at missing.npz")


def test_view_without_viser_is_a_one_line_error(monkeypatch, capsys):
    import builtins

    from throwlab.cli import main

    real_import = builtins.__import__

    def no_viser(name, *args, **kwargs):
        if name == "viser" or name.startswith("viser."):
            raise ImportError(name)
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_viser)
    assert main(["view", "--port", "0"]) == 2
    assert capsys.readouterr().err.strip() == "throwlab: error: throwlab view needs viser: pip install 'throwlab[view]'"


def _colour_share(image: np.ndarray, rgb: tuple[int, int, int], tol: int = 40) -> float:
    return float((np.abs(image[..., :3].astype(int) - np.array(rgb)).max(axis=-1) <= tol).mean())


@pytest.mark.slow
def test_browser_throws_through_the_page_and_shows_the_scene_and_the_servers_result(tmp_path):
    """The real page in headless Chromium: click *Throw*, read the result the server computed,
    and check the screenshot shows the robot and the target (not a blank canvas)."""
    if CHROMIUM is None:
        pytest.skip("no chromium on this machine (Debian: apt-get install chromium); .ci/run installs it")
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is in the dev extra")
    import imageio.v3 as iio

    from throwlab.view.app import ThrowViewer

    viewer = ThrowViewer(ViewCfg(policy="quadruped_arm-general-3to8m", port=0, speed=10.0))
    stop = threading.Event()
    server = threading.Thread(target=viewer.serve, kwargs={"until": stop}, daemon=True)
    server.start()
    try:
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1100, "height": 700})
            page.goto(viewer.url)
            page.get_by_role("button", name="Throw").wait_for(timeout=60_000)
            page.wait_for_timeout(3000)
            for close in page.locator(".mantine-Notification-closeButton").all():
                close.click()  # Chromium's "software WebGL" notice covers part of the scene
            page.wait_for_timeout(1000)
            before = tmp_path / "before.png"
            page.screenshot(path=str(before))
            page.get_by_role("button", name="Throw").click(timeout=60_000)
            page.get_by_text(re.compile(r"Throw: (E = [0-9.]+ m|not thrown)")).wait_for(timeout=120_000)
            page.wait_for_timeout(1500)
            shot = tmp_path / "viewer.png"
            page.screenshot(path=str(shot))
            text = page.inner_text("body")
            # The playback controls: step back twice, then play to the end again.
            n = len(viewer.take.frames) - 1
            page.get_by_text(f"frame {n} of {n}").wait_for(timeout=30_000)
            for _ in range(2):
                page.get_by_role("button", name="◂ Step").click()
            page.get_by_text(f"frame {n - 2} of {n}").wait_for(timeout=30_000)
            stepped = viewer.cursor
            page.get_by_role("button", name="Play", exact=True).click()
            page.get_by_text(f"frame {n} of {n}").wait_for(timeout=30_000)
            result_take = viewer.take
            # The frame slider, from the keyboard: Home scrubs to the first frame.
            frame_slider = page.locator(f'[role="slider"][aria-valuemax="{n}"]')
            frame_slider.focus()
            page.keyboard.press("Home")
            page.get_by_text(f"frame 0 of {n}").wait_for(timeout=30_000)
            scrubbed = viewer.cursor
            page.get_by_role("button", name="Play", exact=True).click()
            page.get_by_text(f"frame {n} of {n}").wait_for(timeout=30_000)
            # Keep this throw drawn and throw again, slowed: pause it (the simulation waits), step
            # one frame, then play it to its end; the first throw's path stays (under /kept).
            page.get_by_text("keep earlier throws").click()
            viewer.player.speed.value = 0.25
            page.get_by_role("button", name="Throw").click()
            _wait(lambda: viewer.take is not result_take and len(viewer.take.frames) >= 3, timeout_s=60)
            page.get_by_role("button", name="Pause").click()
            page.wait_for_timeout(500)
            held = len(viewer.take.frames)
            page.wait_for_timeout(700)
            paused_frames = len(viewer.take.frames)
            page.get_by_role("button", name="Step ▸").click()
            _wait(lambda: len(viewer.take.frames) == held + 1, timeout_s=30)
            page.get_by_text(f"frame {held} of {held}").wait_for(timeout=30_000)
            viewer.player.speed.value = 4.0
            page.get_by_role("button", name="Play", exact=True).click()
            _wait(lambda: len(viewer.results) == 2, timeout_s=120)
            # The camera's menu: "free" leaves the camera where the user put it at the next throw.
            page.get_by_role("combobox", name="camera").click()
            page.get_by_role("option", name="free").click()
            _wait(lambda: viewer.player.camera.value == "free", timeout_s=30)
            browser.close()
    finally:
        stop.set()
        server.join(timeout=30)
        viewer.close()
    # The page's result is the one the server computed for the throw the click asked for.
    assert len(viewer.results) == 2  # the click, and the second throw after "keep earlier throws"
    result = viewer.results[0]
    assert result.frames > 10 and not result.replay
    shown = re.search(r"Throw: E = ([0-9.]+) m", text)
    assert shown is not None and float(shown.group(1)) == pytest.approx(result.throw_error_m, abs=5e-4)
    assert ("stable" in text) == result.stable
    # ×10 asked of a live throw is more than a CPU simulates it: the page says what it reached.
    assert re.search(r"ran at ×[0-9.]+ of real time: ×10 asked is faster than this machine simulates live", text)
    # The canvas shows the scene: the target's red, the ball's yellow-green and the arm's grey.
    image = iio.imread(shot)
    assert len(np.unique(image[..., :3].reshape(-1, 3), axis=0)) > 500
    assert _colour_share(image, (230, 25, 25)) > 1e-4
    assert _colour_share(image, (191, 191, 199), tol=25) > 1e-3

    # Before the first throw the robot stands (its bodies were once all drawn at the world origin, a
    # pile of parts): its grey spans about the height it spans after the throw.
    def grey_rows(path):
        grey = np.abs(iio.imread(path)[..., :3].astype(int) - np.array((191, 191, 199))).max(axis=-1) <= 25
        rows = np.flatnonzero(grey[:, 300:].sum(axis=1) > 2)  # right of the control panel
        return rows.max() - rows.min() if rows.size else 0

    assert grey_rows(before) > 0.6 * grey_rows(shot) > 0
    assert stepped == n - 2 and len(viewer.kept) == 1 and viewer.results[1].frames == result.frames
    assert paused_frames == held  # paused: no frame made in 0.7 s
    assert scrubbed == 0
    keep = os.environ.get("THROWLAB_VIEW_SCREENSHOT")
    if keep:
        Path(keep).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(shot, keep)


# --- a throw as frames: markers, camera, playback, flight logs ------------------------------------


def _frame(pos, released: bool, vel=(0.0, 0.0, 0.0)):
    from throwlab.view.take import Frame

    return Frame(
        qpos=np.zeros(7),
        released=released,
        ball_pos_w=np.array(pos, float),
        ball_vel_w=np.array(vel, float),
        time_s=0.0,
    )


def test_the_markers_of_a_flight_at_hand_computed_points():
    from throwlab.view.take import closest_point_on_path, flight_markers

    point, d = closest_point_on_path(np.array([[0.0, 0, 1], [2.0, 0, 1]]), np.array([1.0, 1, 1]))
    np.testing.assert_allclose(point, [1.0, 0, 1])
    assert d == pytest.approx(1.0)
    point, d = closest_point_on_path(np.array([[0.0, 0, 1], [2.0, 0, 1]]), np.array([3.0, 0, 1]))
    np.testing.assert_allclose(point, [2.0, 0, 1])
    assert d == pytest.approx(1.0)
    # In the hand at (9, 9, 9) (ignored), out at (0, 0, 1), then (1, 0, 0.5), then below its resting
    # height 0.1 at (2, 0, 0): it came down 0.8 of the way along the last chord, at (1.8, 0, 0.1).
    frames = [_frame((9, 9, 9), False), _frame((0, 0, 1), True), _frame((1, 0, 0.5), True), _frame((2, 0, 0), True)]
    frames.append(_frame((5, 0, 0.1), True))  # rolling on after the landing: not the flight
    m = flight_markers(frames, np.array([5.5, 0.0, 0.1]), ball_radius_m=0.1)
    np.testing.assert_allclose(m.release_w, [0, 0, 1])
    np.testing.assert_allclose(m.landing_w, [1.8, 0, 0.1])
    # The target lies beyond the landing (the rolling ball's 0.5 m does not count): 3.7 m from it.
    np.testing.assert_allclose(m.closest_w, [1.8, 0, 0.1], atol=1e-12)
    assert m.closest_distance_m == pytest.approx(3.7)
    unthrown = flight_markers(frames[:1], np.zeros(3), 0.1)
    assert unthrown.release_w is None and unthrown.closest_w is None and math.isnan(unthrown.closest_distance_m)


@pytest.mark.parametrize("phi_deg", [0.0, 90.0, 200.0])
def test_the_throw_camera_sees_the_robot_and_the_target_whatever_the_azimuth(phi_deg):
    """The camera was framed for φ = 0, so a throw to the side left the frame. Projected into a
    1100 × 700 page (viser's 50° vertical field of view) the robot, the target and where the ball
    comes down beyond it are in view and left of the control panel (the page's right 30 %)."""
    from throwlab.view.take import arc_camera

    fov = math.radians(50.0)
    phi = math.radians(phi_deg)
    heading = np.array([math.cos(phi), math.sin(phi), 0.0])
    origin, target = np.array([1.0, -2.0, 0.0]), np.array([1.0, -2.0, 2.0]) + 7 * heading
    position, look_at = arc_camera(origin, target, fov_rad=fov)
    forward = (look_at - position) / np.linalg.norm(look_at - position)
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    aspect, panel = 1100 / 700, 0.3
    for point in (origin, origin + [0, 0, 0.8], target, origin + 10 * heading):  # feet, top, target, landing
        rel = point - position
        depth = rel @ forward
        x, y = (rel @ right) / depth / math.tan(fov / 2), (rel @ up) / depth / math.tan(fov / 2)
        assert depth > 0 and abs(y) < 1 and -aspect < x < aspect * (1 - 2 * panel), (point, x, y)
    # From the throw's right: (target − origin) × (camera − origin) points down.
    d, c = (target - origin)[:2], (position - origin)[:2]
    assert d[0] * c[1] - d[1] * c[0] < 0


def test_a_base_orientation_from_the_imus_gravity_direction_and_a_heading():
    from throwlab.targets import heading_rad
    from throwlab.view.flight import base_quat_from_gravity

    np.testing.assert_allclose(
        base_quat_from_gravity(np.array([0.0, 0, -1]), math.pi / 2),
        [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)],
    )
    g = np.array([0.1, -0.2, -0.97])
    g /= np.linalg.norm(g)
    q = base_quat_from_gravity(g, 0.7)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, q)
    np.testing.assert_allclose(rot.reshape(3, 3).T @ [0.0, 0.0, -1.0], g, atol=1e-12)  # the body reads g
    import torch

    assert float(heading_rad(torch.tensor(q)[None])[0]) == pytest.approx(0.7, abs=0.05)  # tilt moves it a little


def _wait(condition, timeout_s=60.0):
    import time

    end = time.time() + timeout_s
    while not condition():
        assert time.time() < end, "timed out"
        time.sleep(0.02)


def test_a_throw_pauses_steps_scrubs_and_plays_again_and_earlier_throws_stay_drawn():
    """Pausing a live throw stops the simulation (a step makes one frame more); the throw's result
    is the unpaused throw's; back on its frames the robot is drawn as each frame poses it; *Play*
    plays it again from the frame on screen; a kept throw stays drawn under /kept."""
    from throwlab.view.app import ThrowViewer

    viewer = ThrowViewer(ViewCfg(policy="humanoid-general-1to5m", port=0, speed=0.5))
    stop = threading.Event()
    server = threading.Thread(target=viewer.serve, kwargs={"until": stop}, daemon=True)
    server.start()
    try:
        target = (0.3, 0.5, 3.0)
        viewer._requests.put(("throw", target))
        _wait(lambda: viewer.take is not None and len(viewer.take.frames) >= 5)
        viewer.pause()
        import time

        time.sleep(0.2)
        held = len(viewer.take.frames)
        time.sleep(0.4)
        assert len(viewer.take.frames) == held  # paused: the simulation waits
        viewer.step(+1)
        _wait(lambda: len(viewer.take.frames) == held + 1)
        viewer.step(-1)
        assert viewer.cursor == held - 1
        base = viewer.sim_scene._bodies[1].position
        np.testing.assert_allclose(base, viewer.take.frames[held - 1].qpos[0:3], atol=1e-9)
        viewer.player.speed.value = 10.0
        viewer.play_request()  # resume: the throw goes on to its end
        _wait(lambda: len(viewer.results) == 1)
        paused_take = viewer.take
        n = len(paused_take.frames)
        assert viewer.cursor == n - 1 and viewer.player.timeline.max == n - 1
        viewer.player.keep.value = True
        viewer._requests.put(("throw", target))
        _wait(lambda: len(viewer.results) == 2)
        assert viewer.kept == [paused_take]
        assert viewer.server.scene._handle_from_node_name.get("/kept/0/trail") is not None
        first, second = viewer.results
        assert first.throw_error_m == second.throw_error_m and first.frames == second.frames == n
        # Scrub to frame 3, then play to the end again.
        for _ in range(n - 4):
            viewer.step(-1)
        assert viewer.cursor == 3
        viewer.play_request()
        _wait(lambda: not viewer.player.busy and viewer.cursor == n - 1)
        assert not viewer.player.keep.value or viewer.kept
        viewer.player.keep.value = False
        assert viewer.kept == [] and viewer.server.scene._handle_from_node_name.get("/kept") is None
        # The camera: "free" leaves it at the next throw, "frame the throw" frames the new one.
        from throwlab.view.take import arc_camera

        viewer.player.camera.value = "free"
        before = tuple(viewer.server.initial_camera.position)
        side = (0.3, math.pi / 2, 3.0)
        viewer._requests.put(("throw", side))
        _wait(lambda: len(viewer.results) == 3)
        assert tuple(viewer.server.initial_camera.position) == pytest.approx(before)
        viewer.player.camera.value = "frame the throw"
        framed = arc_camera(viewer._origin_w(), viewer._target_w())[0]
        np.testing.assert_allclose(viewer.server.initial_camera.position, framed, atol=1e-6)
        assert np.linalg.norm(framed - np.asarray(before)) > 1.0  # a side throw is framed elsewhere
    finally:
        stop.set()
        server.join(timeout=30)
        viewer.close()


@pytest.mark.slow
def test_view_log_replays_a_sim_to_sim_flight_beside_the_throw_it_planned(quad_export, tmp_path, capsys):
    """``throwlab view --log``: a nominal sim-to-sim log's every tick drawn as the simulation's truth
    logged it, beside its plan (the same target through the same export on the nominal robot): the
    same throw, joint for joint; a log that faulted says where; the wrong export, a log without an
    export beside it or no file are one-line errors."""
    import dataclasses

    from throwlab.cli import main
    from throwlab.deploy.contract import load_contract
    from throwlab.deploy.flight_log import FlightRecorder, read_flight_log
    from throwlab.sim2sim.throws import sim_to_sim
    from throwlab.view.app import ThrowViewer
    from throwlab.view.flight import joint_deviation, release_frame

    out, _ = quad_export
    sim_to_sim("quadruped_arm-distance-4m", export_dir=out, num_episodes=1, seed=5, log_path=out / "nominal.mcap")
    log = read_flight_log(out / "nominal.mcap")
    viewer = ThrowViewer(ViewCfg(log=str(out / "nominal.mcap"), port=0, speed=10.0))
    try:
        take, plan = viewer.take, viewer.take.ghost
        assert len(take.frames) == len(log.ticks) and viewer.cursor == 0
        for k in (0, len(log.ticks) // 2, len(log.ticks) - 1):
            world = log.ticks[k]["world"]
            np.testing.assert_allclose(take.frames[k].qpos[0:3], world["base_pos_w_m"])
            np.testing.assert_allclose(take.frames[k].ball_pos_w, world["ball_pos_w_m"])
        assert joint_deviation(take, plan, viewer._addresses)[0] == 0.0  # the plan is the logged throw
        assert release_frame(take) == release_frame(plan) > 0
        # A robot that logs no world state: the joints as read, the base at home tilted as its IMU
        # reads gravity, the ball in the hand until the release command, then not drawn.
        from throwlab.view.flight import log_take

        blind = dataclasses.replace(log, ticks=[{**t, "world": None} for t in log.ticks])
        seen = log_take(blind, 0, viewer.flight.scene, take.target_w)
        adr = viewer._addresses
        for k in (0, 20, len(log.ticks) - 1):
            np.testing.assert_array_equal(seen.frames[k].qpos[adr.qpos_adr], log.ticks[k]["reading"]["joint_pos_rad"])
            np.testing.assert_allclose(seen.frames[k].qpos[0:3], viewer.flight.scene.home_base_pos_w)
            q = seen.frames[k].qpos[3:7]
            rot = np.zeros(9)
            mujoco.mju_quat2Mat(rot, q)
            np.testing.assert_allclose(
                rot.reshape(3, 3).T @ [0, 0, -1.0], log.ticks[k]["reading"]["projected_gravity_b"], atol=1e-9
            )
        command = [t["release"] for t in log.ticks].index(True)
        assert not seen.frames[command - 1].released and seen.frames[command].released
        assert np.isnan(seen.frames[command].ball_pos_w).all() and seen.trail_w().shape == (0, 3)
        result = viewer.throw()
    finally:
        viewer.close()
    assert result.replay and result.stable and result.frames == len(log.ticks)
    assert "planned" in result.markdown() and "largest |logged − planned| 0.000 rad" in result.detail
    assert result.throw_error_m >= take.ghost.markers(viewer._ball_radius_m).closest_distance_m - 1e-9

    # 20 ms late readings: the policy was trained for none, so the runtime holds at its first tick.
    sim_to_sim(
        "quadruped_arm-distance-4m", export_dir=out, num_episodes=1, seed=5, perturb=["obs_latency_s=0.02"],
        log_path=out / "late.mcap",
    )  # fmt: skip
    viewer = ThrowViewer(ViewCfg(log=str(out / "late.mcap"), port=0, speed=10.0))
    try:
        late = viewer.throw()
    finally:
        viewer.close()
    assert not late.stable and late.failure == "1 fault logged, the first late_state at tick 0"
    assert math.isnan(late.throw_error_m)  # never thrown

    contract = load_contract(out)
    other = dataclasses.replace(contract, onnx_sha256="0" * 64)
    with FlightRecorder(out / "other.mcap", other):
        pass
    alone = tmp_path / "alone.mcap"
    alone.write_bytes((out / "nominal.mcap").read_bytes())
    for args, message in (
        (["--log", str(out / "other.mcap")], "the flight log was flown with another policy"),
        (["--log", str(alone)], "no export beside the flight log"),
        (["--log", str(tmp_path / "missing.mcap")], "no flight log at"),
    ):
        assert main(["view", *args, "--port", "0"]) == 2
        err = capsys.readouterr().err.strip()
        assert err.startswith("throwlab: error: ") and message in err and "\n" not in err
