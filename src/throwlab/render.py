"""Headless pictures of the robots (MuJoCo's offscreen renderer; MUJOCO_GL=egl on servers)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from throwlab.robots.loader import load_model
from throwlab.robots.specs import get_robot_spec

# Camera framing per robot: distance (m), look-at height (m), azimuth and elevation (deg).
_VIEWS = {"quadruped_arm": (2.4, 0.45, 135.0, -15.0), "humanoid": (1.5, 0.35, 150.0, -10.0)}


SHADOW_MAP_PX = 1024
"""The shadow map's side (pixels) of every offscreen picture. MuJoCo's default, a 4096² depth map
per light, costs a frame rendered in software (Mesa's llvmpipe, on a machine without a GPU) about a
quarter to a third of its time; at 1024² a 640 × 480 picture differs from the default's by under
0.03 of 255 per channel on average (``throwlab bench render`` measures both)."""


def offscreen_renderer(model: mujoco.MjModel, height: int, width: int) -> mujoco.Renderer:
    """MuJoCo's offscreen renderer of ``model`` with its shadow map at most :data:`SHADOW_MAP_PX`
    (a visual setting of the model, read when the renderer is made; the physics is unchanged)."""
    model.vis.quality.shadowsize = min(int(model.vis.quality.shadowsize), SHADOW_MAP_PX)
    return mujoco.Renderer(model, height, width)


def check_image_size(width: int, height: int) -> None:
    """A one-line error for an image size MuJoCo's offscreen renderer cannot make (before any work)."""
    if not (isinstance(width, int) and isinstance(height, int) and 16 <= width <= 8192 and 16 <= height <= 8192):
        raise ValueError(f"image width and height must be 16-8192 pixels, got {width} × {height}")


def _home_scene(robot: str) -> tuple[mujoco.MjModel, mujoco.MjData, mujoco.MjvCamera]:
    """A fresh model of the robot, its state in the home keyframe holding the ball, and the camera
    that frames it (:data:`_VIEWS`)."""
    spec = get_robot_spec(robot)
    model = load_model(spec)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    distance, look_z, azimuth, elevation = _VIEWS.get(robot, (2.0, 0.4, 135.0, -15.0))
    camera = mujoco.MjvCamera()
    camera.lookat[:] = [data.body(spec.base_body).xpos[0], 0.0, look_z]
    camera.distance, camera.azimuth, camera.elevation = distance, azimuth, elevation
    return model, data, camera


def render_home(robot: str, *, width: int = 640, height: int = 480) -> np.ndarray:
    """(height, width, 3) uint8 image of the robot in its home keyframe holding the ball."""
    check_image_size(width, height)
    model, data, camera = _home_scene(robot)
    with offscreen_renderer(model, height, width) as renderer:
        renderer.update_scene(data, camera)
        return renderer.render()


def throw_camera(base_pos_w: np.ndarray, target_pos_w: np.ndarray) -> mujoco.MjvCamera:
    """A camera that frames a throw: looking at the midpoint of the base and the target, far enough
    back for both (at least 3 m), from the side and a little above."""
    base, target = np.asarray(base_pos_w, dtype=np.float64), np.asarray(target_pos_w, dtype=np.float64)
    span = float(np.linalg.norm(target[:2] - base[:2]))
    camera = mujoco.MjvCamera()
    camera.lookat[:] = [(base[0] + target[0]) / 2, (base[1] + target[1]) / 2, 0.5]
    camera.distance = max(3.0, 1.3 * span + 1.5)
    camera.azimuth, camera.elevation = 120.0, -15.0
    return camera


def add_sphere(scene: mujoco.MjvScene, pos: np.ndarray, radius: float, rgba: np.ndarray) -> None:
    """Draw a marker sphere (m, world) into a scene already updated (none once the scene is full)."""
    if scene.ngeom >= scene.maxgeom:
        return
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(
        geom,
        mujoco.mjtGeom.mjGEOM_SPHERE,
        np.array([radius, 0, 0]),
        np.asarray(pos, np.float64),
        np.eye(3).ravel(),
        rgba,
    )
    scene.ngeom += 1


TARGET_RGBA = np.array([0.9, 0.1, 0.1, 0.9], dtype=np.float32)
"""The target marker's colour."""


def save_png(image: np.ndarray, path: str | Path) -> Path:
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, image)
    return path


def bench_render(robot: str = "quadruped_arm", *, frames: int = 20, width: int = 640, height: int = 480) -> str:
    """``throwlab bench render``: ms per offscreen frame of ``throwlab render``'s picture (the robot
    at home) with the model's own shadow map (MuJoCo's default, 4096²) and through
    :func:`offscreen_renderer`, the two renderers alternating frame by frame in one run (median and
    spread), and how much the pictures differ."""
    import time

    check_image_size(width, height)
    if frames < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    model, data, camera = _home_scene(robot)
    capped_model, capped_data, _ = _home_scene(robot)
    default_px = int(model.vis.quality.shadowsize)
    renderers = [mujoco.Renderer(model, height, width), offscreen_renderer(capped_model, height, width)]
    datas = [data, capped_data]
    times: list[list[float]] = [[], []]
    images = []
    try:
        for k in range(frames + 1):  # the first frame of each warms its context up, untimed
            for i, (renderer, data) in enumerate(zip(renderers, datas, strict=True)):
                start = time.perf_counter()
                renderer.update_scene(data, camera)
                image = renderer.render()
                if k:
                    times[i].append(time.perf_counter() - start)
                elif i == len(images):
                    images.append(image.astype(np.float64))
    finally:
        for renderer in renderers:
            renderer.close()
    (d_med, d_lo, d_hi), (c_med, c_lo, c_hi) = (np.percentile(np.array(t) * 1e3, [50, 10, 90]) for t in times)
    diff = float(np.abs(images[0] - images[1]).mean())
    return "\n".join(
        [
            f"bench render: {robot} at home, {width} × {height}, {frames} frames each, alternating",
            f"  shadow map {default_px}² (MuJoCo's default): {d_med:.1f} ms/frame (p10–p90 {d_lo:.1f}–{d_hi:.1f})",
            f"  shadow map {SHADOW_MAP_PX}² (throwlab's):       {c_med:.1f} ms/frame (p10–p90 {c_lo:.1f}–{c_hi:.1f})",
            f"  speed-up {d_med / c_med:.2f} ×; the pictures differ by {diff:.3f} of 255 per channel on average",
        ]
    )
