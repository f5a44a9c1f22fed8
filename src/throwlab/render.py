"""Headless pictures of the robots (MuJoCo's offscreen renderer; MUJOCO_GL=egl on servers)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from throwlab.robots.loader import load_model
from throwlab.robots.specs import get_robot_spec

# Camera framing per robot: distance (m), look-at height (m), azimuth and elevation (deg).
_VIEWS = {"quadruped_arm": (2.4, 0.45, 135.0, -15.0), "humanoid": (1.5, 0.35, 150.0, -10.0)}


def check_image_size(width: int, height: int) -> None:
    """A one-line error for an image size MuJoCo's offscreen renderer cannot make (before any work)."""
    if not (isinstance(width, int) and isinstance(height, int) and 16 <= width <= 8192 and 16 <= height <= 8192):
        raise ValueError(f"image width and height must be 16-8192 pixels, got {width} × {height}")


def render_home(robot: str, *, width: int = 640, height: int = 480) -> np.ndarray:
    """(height, width, 3) uint8 image of the robot in its home keyframe holding the ball."""
    check_image_size(width, height)
    spec = get_robot_spec(robot)
    model = load_model(spec)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    mujoco.mj_forward(model, data)
    distance, look_z, azimuth, elevation = _VIEWS.get(robot, (2.0, 0.4, 135.0, -15.0))
    camera = mujoco.MjvCamera()
    camera.lookat[:] = [data.body(spec.base_body).xpos[0], 0.0, look_z]
    camera.distance, camera.azimuth, camera.elevation = distance, azimuth, elevation
    with mujoco.Renderer(model, height, width) as renderer:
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
