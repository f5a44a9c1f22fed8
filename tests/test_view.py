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
    from throwlab.view.app import aim_at_ground_point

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
    with pytest.raises(ValueError, match="two kinds of replay"):
        ViewCfg(episodes="x.npz", trajectory="y.json")
    with pytest.raises(ValueError, match="episode must be an index"):
        ViewCfg(episode=-1)


def test_the_throw_result_reads_as_one_line_of_markdown():
    from throwlab.view.app import ThrowResult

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

    viewer = ThrowViewer(ViewCfg(policy="quadruped_arm-general-3to8m", port=0, speed=4.0))
    stop = threading.Event()
    server = threading.Thread(target=viewer.serve, kwargs={"until": stop}, daemon=True)
    server.start()
    try:
        with sync_api.sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1100, "height": 700})
            page.goto(viewer.url)
            page.get_by_role("button", name="Throw").click(timeout=60_000)
            page.get_by_text(re.compile(r"Throw: (E = [0-9.]+ m|not thrown)")).wait_for(timeout=120_000)
            for close in page.locator(".mantine-Notification-closeButton").all():
                close.click()  # Chromium's "software WebGL" notice covers part of the scene
            page.wait_for_timeout(1500)
            shot = tmp_path / "viewer.png"
            page.screenshot(path=str(shot))
            text = page.inner_text("body")
            browser.close()
    finally:
        stop.set()
        server.join(timeout=30)
        viewer.close()
    # The page's result is the one the server computed for the throw the click asked for.
    assert len(viewer.results) == 1
    result = viewer.results[0]
    assert result.frames > 10 and not result.replay
    shown = re.search(r"Throw: E = ([0-9.]+) m", text)
    assert shown is not None and float(shown.group(1)) == pytest.approx(result.throw_error_m, abs=5e-4)
    assert ("stable" in text) == result.stable
    # The canvas shows the scene: the target's red, the ball's yellow-green and the arm's grey.
    image = iio.imread(shot)
    assert len(np.unique(image[..., :3].reshape(-1, 3), axis=0)) > 500
    assert _colour_share(image, (230, 25, 25)) > 1e-4
    assert _colour_share(image, (191, 191, 199), tol=25) > 1e-3
    keep = os.environ.get("THROWLAB_VIEW_SCREENSHOT")
    if keep:
        Path(keep).parent.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(shot, keep)
