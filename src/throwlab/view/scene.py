"""A MuJoCo model as viser scene nodes: one frame per body, one triangle mesh per geom.

Every geom of the robots is a primitive (box, sphere, capsule, cylinder, ellipsoid; the floor is
a plane), meshed here in its own frame (MuJoCo's: a capsule's or cylinder's axis along z, ``size``
its radius and half-length) and attached to its body's frame at the geom's fixed pose. A frame
of the simulation then moves only the bodies (:meth:`MujocoScene.update`): ~20–30 poses per
frame, sent in one message batch.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

_SEGMENTS = 20
"""Points around a circle of a round mesh."""
_RINGS = 10
"""Latitude rings per hemisphere of a sphere or capsule."""


def _lat_long(radius: np.ndarray, half_length_m: float) -> tuple[np.ndarray, np.ndarray]:
    """A closed latitude-longitude surface: a sphere of semi-axes ``radius`` (3,) whose upper
    hemisphere is shifted by +``half_length_m`` along z and lower by −``half_length_m`` (a capsule)."""
    lat = np.concatenate([np.linspace(0.0, math.pi / 2, _RINGS + 1), np.linspace(math.pi / 2, math.pi, _RINGS + 1)])
    shift = np.where(np.arange(lat.size) <= _RINGS, half_length_m, -half_length_m)
    lon = np.linspace(0.0, 2 * math.pi, _SEGMENTS, endpoint=False)
    sin_lat, cos_lat = np.sin(lat)[:, None], np.cos(lat)[:, None]
    x = radius[0] * sin_lat * np.cos(lon)[None]
    y = radius[1] * sin_lat * np.sin(lon)[None]
    z = np.broadcast_to(radius[2] * cos_lat + shift[:, None], x.shape)
    vertices = np.stack([x, y, z], axis=-1).reshape(-1, 3)
    faces = []
    for i in range(lat.size - 1):
        for j in range(_SEGMENTS):
            a, b = i * _SEGMENTS + j, i * _SEGMENTS + (j + 1) % _SEGMENTS
            c, d = a + _SEGMENTS, b + _SEGMENTS
            faces += [(a, c, b), (b, c, d)]
    return vertices, np.asarray(faces, dtype=np.int32)


def _cylinder(radius_m: float, half_length_m: float) -> tuple[np.ndarray, np.ndarray]:
    lon = np.linspace(0.0, 2 * math.pi, _SEGMENTS, endpoint=False)
    ring = np.stack([radius_m * np.cos(lon), radius_m * np.sin(lon)], axis=-1)
    top = np.column_stack([ring, np.full(_SEGMENTS, half_length_m)])
    bottom = np.column_stack([ring, np.full(_SEGMENTS, -half_length_m)])
    centres = np.array([[0.0, 0.0, half_length_m], [0.0, 0.0, -half_length_m]])
    vertices = np.concatenate([top, bottom, centres])
    t, b = 2 * _SEGMENTS, 2 * _SEGMENTS + 1
    faces = []
    for j in range(_SEGMENTS):
        k = (j + 1) % _SEGMENTS
        faces += [
            (j, j + _SEGMENTS, k),
            (k, j + _SEGMENTS, k + _SEGMENTS),
            (t, j, k),
            (b, k + _SEGMENTS, j + _SEGMENTS),
        ]
    return vertices, np.asarray(faces, dtype=np.int32)


def _box(half_extents_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=np.float64)
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1)]
    faces += [(2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    return corners * half_extents_m, np.asarray(faces, dtype=np.int32)


def primitive_mesh(geom_type: int, size: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) vertices (m, the geom's frame) and (F, 3) triangles of a MuJoCo primitive of ``size``.

    Sphere: radius size[0]; capsule and cylinder: radius size[0], half-length size[1] along z;
    ellipsoid: semi-axes size; box: half-extents size.
    """
    size = np.asarray(size, dtype=np.float64)
    t = mujoco.mjtGeom
    if geom_type == t.mjGEOM_SPHERE:
        return _lat_long(np.full(3, size[0]), 0.0)
    if geom_type == t.mjGEOM_CAPSULE:
        return _lat_long(np.full(3, size[0]), float(size[1]))
    if geom_type == t.mjGEOM_ELLIPSOID:
        return _lat_long(size[:3], 0.0)
    if geom_type == t.mjGEOM_CYLINDER:
        return _cylinder(float(size[0]), float(size[1]))
    if geom_type == t.mjGEOM_BOX:
        return _box(size[:3])
    raise ValueError(f"no mesh for MuJoCo geom type {mujoco.mjtGeom(geom_type).name}")


def _rgb(model: mujoco.MjModel, geom: int) -> tuple[int, int, int]:
    rgba = model.mat_rgba[model.geom_matid[geom]] if model.geom_matid[geom] >= 0 else model.geom_rgba[geom]
    return tuple(int(round(255 * float(c))) for c in rgba[:3])  # type: ignore[return-value]


class MujocoScene:
    """The bodies and geoms of ``model`` under ``root`` in a viser scene; planes become a grid."""

    def __init__(
        self, scene, model: mujoco.MjModel, *, root: str = "/sim", opacity: float | None = None, floor: bool = True
    ) -> None:
        """``opacity``: every mesh's (None: opaque; a translucent second robot beside the first);
        ``floor``: draw the model's planes as a grid."""
        self.model = model
        self._bodies = {}
        for body in range(1, model.nbody):
            self._bodies[body] = scene.add_frame(f"{root}/body{body}", show_axes=False)
        for geom in range(model.ngeom):
            if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_PLANE:
                if floor:
                    scene.add_grid(f"{root}/floor", width=40.0, height=40.0, cell_size=1.0, section_size=5.0)
                continue
            if model.geom_rgba[geom][3] == 0:
                continue
            body = int(model.geom_bodyid[geom])
            vertices, faces = primitive_mesh(int(model.geom_type[geom]), model.geom_size[geom])
            parent = f"{root}/body{body}" if body else root
            scene.add_mesh_simple(
                f"{parent}/geom{geom}",
                vertices.astype(np.float32),
                faces,
                color=_rgb(model, geom),
                position=tuple(model.geom_pos[geom]),
                wxyz=tuple(model.geom_quat[geom]),
                side="double",
                opacity=opacity,
            )

    def update(self, data: mujoco.MjData) -> None:
        """Move every body to its pose in ``data`` (``xpos``/``xquat``, i.e. after mj_kinematics)."""
        for body, frame in self._bodies.items():
            frame.position = data.xpos[body].copy()
            frame.wxyz = data.xquat[body].copy()
