"""A flight log (:mod:`throwlab.deploy.flight_log`) as viewer takes, beside the throw it planned.

Each throw of the log becomes a :class:`~throwlab.view.take.Take`, one frame per tick: where the
tick recorded a world state (a simulator's truth, a motion-capture system's), the robot and the
ball as it was; otherwise the joints as the tick read them, the base's roll and pitch from the IMU's
gravity direction at its home position and heading, and the ball in the hand until the release
(after it, unknown). The *planned* throw is the same target run by the same export through the
deploy runtime on the nominal simulated robot (:class:`~throwlab.sim2sim.mujoco_robot.MujocoRobot`),
recorded by the same recorder and read back by the same code, with the logged throw's own random
draws (the controller's generator state at its start): what the simulator expected of the throw
the robot made. A nominal sim-to-sim log and its plan are the same throw, joint for joint.
"""

from __future__ import annotations

import json
import math
import tempfile
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from throwlab.deploy.flight_log import FlightLog, read_flight_log
from throwlab.view.take import Frame, Take, pose_qpos

_NAN3 = np.full(3, np.nan)


def base_quat_from_gravity(projected_gravity_b: np.ndarray, yaw_rad: float) -> np.ndarray:
    """(4,) w, x, y, z: a base orientation whose body-frame gravity direction is
    ``projected_gravity_b`` and whose heading is ``yaw_rad``.

    Roll and pitch: the shortest rotation q_t taking g_b to −ẑ (axis g_b × −ẑ, angle acos(g_b·−ẑ));
    then the heading q_z(ψ): q = q_z(ψ) ⊗ q_t. An IMU gives no heading; the throw's start gives it.
    """
    g = np.asarray(projected_gravity_b, dtype=np.float64)
    g = g / max(float(np.linalg.norm(g)), 1e-12)
    down = np.array([0.0, 0.0, -1.0])
    axis = np.cross(g, down)
    s, c = float(np.linalg.norm(axis)), float(np.dot(g, down))
    if s < 1e-12:
        tilt = np.array([1.0, 0.0, 0.0, 0.0]) if c > 0 else np.array([0.0, 1.0, 0.0, 0.0])
    else:
        angle = math.atan2(s, c)
        tilt = np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis / s])
    heading = np.array([math.cos(yaw_rad / 2), 0.0, 0.0, math.sin(yaw_rad / 2)])
    quat = np.zeros(4)
    mujoco.mju_mulQuat(quat, heading, tilt)
    return quat


@dataclass
class LogScene:
    """What a log's frames are drawn with: the export's model, its addresses and the home frame."""

    model: mujoco.MjModel
    addresses: object
    ball_radius_m: float
    home_base_pos_w: np.ndarray
    home_base_quat_w: np.ndarray
    home_yaw_rad: float
    dt_s: float


def _qpos(scene: LogScene, data: mujoco.MjData, base_pos, base_quat, joints, ball_pos) -> np.ndarray:
    """The frame's qpos (:func:`~throwlab.view.take.pose_qpos`), the ball in the hand where the
    joints put it when ``ball_pos`` is None."""
    q = data.qpos
    q[:] = scene.addresses.home_qpos
    if ball_pos is None:
        pose_qpos(q, scene.addresses, base_pos, base_quat, joints, np.zeros(3))
        mujoco.mj_kinematics(scene.model, data)
        ball_pos = data.site_xpos[scene.addresses.hand_site].copy()
    return pose_qpos(q, scene.addresses, base_pos, base_quat, joints, ball_pos).copy()


def _array(values, size: int) -> np.ndarray | None:
    if values is None:
        return None
    out = np.array([np.nan if v is None else v for v in values], dtype=np.float64)
    return out if out.size == size and np.all(np.isfinite(out)) else None


def log_take(log: FlightLog, throw: int, scene: LogScene, target_w: np.ndarray, *, label: str = "") -> Take:
    """Throw ``throw`` of ``log`` as frames (see the module docstring for what each frame shows)."""
    ticks = log.throw_ticks(throw)
    data = mujoco.MjData(scene.model)
    njoints = len(scene.addresses.qpos_adr)
    origin = np.array([scene.home_base_pos_w[0], scene.home_base_pos_w[1], 0.0])
    take = Take(target_w=np.asarray(target_w, dtype=np.float64), origin_w=origin, dt_s=scene.dt_s, label=label)
    joints = scene.addresses.home_qpos[scene.addresses.qpos_adr].copy()
    quat = scene.home_base_quat_w.copy()
    released = False
    for k, tick in enumerate(ticks):
        world = tick.get("world") or {}
        reading = tick.get("reading") or {}
        w_joints = _array(world.get("joint_pos_rad"), njoints)
        w_base, w_quat = _array(world.get("base_pos_w_m"), 3), _array(world.get("base_quat_w"), 4)
        w_ball, w_vel = _array(world.get("ball_pos_w_m"), 3), _array(world.get("ball_vel_w_mps"), 3)
        if world:
            released = bool(world.get("released", False))
        elif tick.get("release"):
            released = True  # without a world state: from the command on (the hand's delay unknown)
        read_joints = _array(reading.get("joint_pos_rad"), njoints)
        joints = w_joints if w_joints is not None else (read_joints if read_joints is not None else joints)
        gravity = _array(reading.get("projected_gravity_b"), 3)
        if w_quat is not None:
            quat = w_quat
        elif gravity is not None:
            quat = base_quat_from_gravity(gravity, scene.home_yaw_rad)
        base = w_base if w_base is not None else scene.home_base_pos_w
        qpos = _qpos(scene, data, base, quat, joints, w_ball)
        if w_ball is None and released:
            ball_pos = _NAN3  # out of the hand and not observed: not drawn
            qpos[scene.addresses.ball_qpos + 2] = -10.0
        else:
            ball_pos = qpos[scene.addresses.ball_qpos : scene.addresses.ball_qpos + 3].copy()
        take.frames.append(
            Frame(
                qpos=qpos,
                released=released,
                ball_pos_w=ball_pos,
                ball_vel_w=w_vel if w_vel is not None else _NAN3,
                time_s=k * scene.dt_s,
            )
        )
    return take


def joint_deviation(logged: Take, planned: Take, addresses) -> tuple[float, int, int]:
    """The largest |logged − planned| joint angle over the frames both have: (rad, frame, joint index)."""
    n = min(len(logged.frames), len(planned.frames))
    if n == 0:
        return math.nan, -1, -1
    adr = addresses.qpos_adr
    a = np.stack([f.qpos[adr] for f in logged.frames[:n]])
    b = np.stack([f.qpos[adr] for f in planned.frames[:n]])
    diff = np.abs(a - b)
    frame, joint = np.unravel_index(int(np.argmax(diff)), diff.shape)
    return float(diff[frame, joint]), int(frame), int(joint)


def release_frame(take: Take) -> int:
    """The first frame with the ball out of the hand (-1: none)."""
    return next((k for k, f in enumerate(take.frames) if f.released), -1)


class FlightLogSource:
    """A flight log and the export it was flown with: each throw's take and its planned take."""

    def __init__(self, log_path: str | Path, export_dir: str | Path | None = None) -> None:
        from throwlab.deploy.contract import load_contract
        from throwlab.sim.addresses import model_addresses
        from throwlab.sim2sim.mujoco_robot import MujocoRobot
        from throwlab.targets import heading_rad

        self.log_path = Path(log_path)
        if not self.log_path.is_file():
            raise ValueError(f"no flight log at {self.log_path}")
        self.log = read_flight_log(self.log_path)
        export = Path(export_dir) if export_dir is not None else self.log_path.parent
        if not (export / "metadata.json").is_file():
            raise ValueError(
                f"no export beside the flight log ({export}/metadata.json): pass --export DIR, the "
                "directory the log's policy was exported to (throwlab export)"
            )
        self.export_dir = export
        self.contract = load_contract(export)
        logged_digest = self.log.metadata.get("onnx_sha256")
        if logged_digest != self.contract.onnx_sha256:
            raise ValueError(
                f"the flight log was flown with another policy (ONNX {str(logged_digest)[:12]}…) than "
                f"the export in {export} ({self.contract.onnx_sha256[:12]}…): pass --export with the log's"
            )
        if not self.log.throws:
            raise ValueError(f"the flight log {self.log_path} holds no throw")
        robot = MujocoRobot.from_contract(self.contract)
        self.model = robot.sim.model
        self.addresses = model_addresses(self.model, robot.spec)
        base_quat = robot.base_quat_w
        import torch

        self.scene = LogScene(
            model=self.model,
            addresses=self.addresses,
            ball_radius_m=robot.ball_radius_m,
            home_base_pos_w=robot.base_pos_w,
            home_base_quat_w=base_quat,
            home_yaw_rad=float(heading_rad(torch.from_numpy(base_quat)[None])[0]),
            dt_s=self.contract.control_dt_s,
        )
        self._robot = robot
        self._plans: dict[int, Take] = {}

    @property
    def num_throws(self) -> int:
        return len(self.log.throws)

    def target(self, throw: int) -> tuple[float, float, float]:
        return tuple(float(v) for v in self.log.throws[throw]["target"])  # type: ignore[return-value]

    def target_w(self, throw: int) -> np.ndarray:
        from throwlab.sim2sim.throws import target_world_position

        self._robot.reset()
        return target_world_position(self._robot, self.target(throw))

    def logged(self, throw: int) -> Take:
        return log_take(self.log, throw, self.scene, self.target_w(throw), label=f"log throw {throw}")

    def planned(self, throw: int) -> Take:
        """The same target through the same export on the nominal simulated robot (cached)."""
        if throw not in self._plans:
            from throwlab.deploy.flight_log import FlightRecorder
            from throwlab.deploy.runtime import load_exported
            from throwlab.sim2sim.throws import run_throw

            controller = load_exported(self.export_dir)
            rng_state = self.log.throws[throw].get("rng_state")
            if rng_state:  # the logged throw's own draws of what the policy observes but a robot cannot measure
                controller.rng.bit_generator.state = json.loads(rng_state)
            with tempfile.TemporaryDirectory(prefix="throwlab-plan-") as tmp:
                path = Path(tmp) / "plan.mcap"
                with FlightRecorder(path, self.contract) as recorder:
                    run_throw(self._robot, controller, self.target(throw), until_landed=True, recorder=recorder)
                plan = read_flight_log(path)
            self._plans[throw] = log_take(plan, 0, self.scene, self.target_w(throw), label=f"plan of throw {throw}")
        return self._plans[throw]
