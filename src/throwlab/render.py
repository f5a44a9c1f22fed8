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


def save_png(image: np.ndarray, path: str | Path) -> Path:
    import imageio.v3 as iio

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    iio.imwrite(path, image)
    return path
