"""``MujocoRobot``: the :class:`~throwlab.deploy.runtime.RobotInterface` over one plain MuJoCo simulation.

The same MJCF, DC motors and ball hold as training (a one-env :class:`throwlab.sim.Simulator`),
seen only through the robot interface, so an exported policy runs sim-to-sim exactly as it
would on hardware. The hand is modelled like training's: after :meth:`command_release` the
ball leaves the hand ``release_delay_s`` later (the opening time of a real gripper). Beyond the
interface it exposes the ball and base for scoring (:mod:`throwlab.sim2sim.throws`).

A ``variation`` (:class:`~throwlab.tasks.throw.cfg.RobotVariationCfg`, drawn once: one robot) makes
it a robot that is not the model, in the loop the runtime sees: its gains, friction and masses in the
physics; its readings late by the sensor latency (each stamped with the time it was measured, so the
runtime's staleness check sees their age), tilted by the IMU's misalignment and offset by the
encoders'; its targets reaching the drives after the actuation latency.
"""

from __future__ import annotations

import dataclasses
from collections import deque

import numpy as np
import torch

from throwlab.deploy.robot import RobotState
from throwlab.robots.specs import check_actuator_model, get_robot_spec
from throwlab.sim import make_simulator
from throwlab.targets import heading_rad
from throwlab.tasks.throw import variation as robot_variation
from throwlab.tasks.throw.cfg import RobotVariationCfg
from throwlab.tasks.throw.observations import foot_pitch_w_rad, projected_gravity_b
from throwlab.tasks.throw.rewards import fallen
from throwlab.throw_protocol import ThrowTiming


class MujocoRobot:
    """A simulated robot the runtime drives one control period at a time (a SteppedRobot)."""

    def __init__(
        self,
        robot: str,
        *,
        actuator_model: str | None = None,
        home_targets: str | None = None,
        release_delay_s: float = ThrowTiming.release_delay_s,
        backend: str = "mujoco_cpu",
        variation: RobotVariationCfg | None = None,
        seed: int = 0,
    ) -> None:
        self.spec = get_robot_spec(robot, actuator_model, home_targets)
        self.actuator_model = self.spec.actuator_model
        """The actuator model simulated (run_loop refuses a policy trained for another)."""
        self.sim = make_simulator(backend, self.spec, 1, num_threads=1)
        self.release_delay_s = float(release_delay_s)
        self.physics_dt_s = self.sim.physics_dt_s
        self.joint_names = self.spec.actuated_joints
        self.ball_radius_m = self.sim.ball_radius_m
        self.diverged = False
        self.variation = variation or RobotVariationCfg()
        """How this robot departs from the model (drawn once with ``seed``)."""
        self._drawn = robot_variation.draw(self.variation, 1, len(self.joint_names), self.physics_dt_s, seed)
        if not robot_variation.physics_is_nominal(self.variation):
            self.sim.set_physics(torch.tensor([0]), self._drawn.physics)
        self._obs_delay_steps = int(self._drawn.obs_latency_steps[0])
        self._action_delay_steps = int(self._drawn.action_latency_steps[0])
        self.reset()

    @property
    def actuation_latency_s(self) -> float:
        """The time (s) from a joint target to the drives (this robot's draw; 0 for the model)."""
        return self._action_delay_steps * self.physics_dt_s

    @classmethod
    def from_contract(
        cls,
        contract,
        *,
        actuator_model: str | None = None,
        allow_actuator_mismatch: bool = False,
        release_delay_s: float | None = None,
        variation: RobotVariationCfg | None = None,
        seed: int = 0,
    ) -> MujocoRobot:
        """The contract's robot with its actuator model, or ``actuator_model`` (a mismatch needs the
        flag); its hand opens the contract's delay after the command, or ``release_delay_s`` (a
        gripper slower or faster than the policy assumes); ``variation``: a robot that is not the
        model (drawn with ``seed``)."""
        simulated = actuator_model or contract.actuator_model
        check_actuator_model(
            contract.actuator_model, simulated, what="the exported policy", allow_mismatch=allow_actuator_mismatch
        )
        delay = contract.timing.release_delay_s if release_delay_s is None else release_delay_s
        if not delay >= 0:
            raise ValueError(f"the hand's release delay must be >= 0 s, got {delay}")
        robot = cls(
            contract.robot,
            actuator_model=simulated,
            home_targets=contract.home_targets,
            release_delay_s=delay,
            variation=variation,
            seed=seed,
        )
        if tuple(robot.joint_names) != tuple(contract.joint_names):
            raise ValueError("the policy's joint order does not match this robot's")
        return robot

    def reset(self, joint_pos_offset_rad: np.ndarray | None = None) -> None:
        """Home pose (settled), ball in hand; optional (J,) joint offsets (domain randomisation)."""
        offset = None if joint_pos_offset_rad is None else torch.as_tensor(joint_pos_offset_rad).reshape(1, -1)
        self.sim.reset(torch.tensor([0]), joint_pos_offset=offset)
        s = self.sim.state
        # The throw's command frame, fixed here (a throw starts at a reset): origin on the ground
        # below the base, x along its heading.
        self._frame_origin_w = np.array([float(s.base_pos_w[0, 0]), float(s.base_pos_w[0, 1]), 0.0])
        self._frame_yaw_rad = float(heading_rad(s.base_quat_w[:1])[0])
        self._release_at_s: float | None = None
        self.released = False
        self.release_speed_mps = float("nan")
        self.diverged = False
        # The robot stood at this state before the throw: the readings of the last latency's physics
        # steps are all of it, each stamped when it was taken (as the env's history starts).
        now, dt = self._measure(), self.sim.physics_dt_s
        self._readings: deque[RobotState] = deque(
            (dataclasses.replace(now, stamp_s=now.stamp_s - k * dt) for k in range(self._obs_delay_steps, -1, -1)),
            maxlen=self._obs_delay_steps + 1,
        )
        """The readings after each of the last physics steps, oldest first (the sensor latency)."""
        self._pending: deque[tuple[int, np.ndarray]] = deque()
        """Joint targets on their way to the drives: (physics step they arrive at, targets)."""
        self._physics_steps = 0

    # --- RobotInterface ---------------------------------------------------------------------

    def read_state(self) -> RobotState:
        """The latest reading the sensors have delivered: the state the sensor latency ago, with its
        age (this simulated robot knows it, as hardware timestamps do)."""
        reading = self._readings[0]
        return dataclasses.replace(reading, age_s=max(0.0, self.time_s - reading.stamp_s))

    def _measure(self) -> RobotState:
        """What the sensors read now: the true state, the IMU's tilt and the encoders' offsets applied."""
        s, v = self.sim.state, self._drawn
        joint_pos = s.joint_pos[0].numpy().copy()
        lin_vel = s.base_lin_vel_b[0].numpy().copy()
        gravity = projected_gravity_b(s.base_quat_w[:1])[0].numpy()
        if v.imu_rotation is not None:
            rot = v.imu_rotation[0].numpy()
            lin_vel, gravity = rot @ lin_vel, rot @ gravity
        if v.encoder_offset_rad is not None:
            joint_pos = joint_pos + v.encoder_offset_rad[0].numpy()
        return RobotState(
            joint_pos_rad=joint_pos,
            joint_vel_rad_s=s.joint_vel[0].numpy().copy(),
            base_lin_vel_b_mps=lin_vel,
            projected_gravity_b=gravity,
            stamp_s=float(s.time_s[0]),
            foot_pitch_w_rad=foot_pitch_w_rad(s.foot_quat_w[:1])[0].numpy(),
            ball_pos_c_m=self._to_command_frame(self.ball_pos_w - self._frame_origin_w),
            ball_vel_c_mps=self._to_command_frame(self.ball_vel_w),
        )

    def _to_command_frame(self, vec_w: np.ndarray) -> np.ndarray:
        """(3,) a world-frame vector rotated by −ψ₀ about z (the throw's command frame)."""
        c, s = np.cos(self._frame_yaw_rad), np.sin(self._frame_yaw_rad)
        return np.array([c * vec_w[0] + s * vec_w[1], -s * vec_w[0] + c * vec_w[1], vec_w[2]])

    def write_joint_targets(self, targets_rad: np.ndarray) -> None:
        targets = np.asarray(targets_rad, dtype=np.float64).reshape(1, -1).copy()
        if self._action_delay_steps:
            self._pending.append((self._physics_steps + self._action_delay_steps, targets))
        else:
            self.sim.set_joint_targets(torch.from_numpy(targets))

    def command_release(self) -> None:
        if self._release_at_s is None:
            self._release_at_s = self.time_s + self.release_delay_s

    def advance(self, duration_s: float) -> None:
        """Simulate ``duration_s`` (a whole number of physics steps); the ball leaves when due."""
        n = round(duration_s / self.physics_dt_s)
        if n < 1 or abs(n * self.physics_dt_s - duration_s) > 1e-9:
            raise ValueError(f"advance({duration_s}) must be a whole number of {self.physics_dt_s} s physics steps")
        if self._release_at_s is not None and not self.released and self.time_s >= self._release_at_s - 1e-9:
            self.sim.release_ball(torch.tensor([0]))
            self.released = True
            self.release_speed_mps = float(torch.linalg.vector_norm(self.sim.state.ball_lin_vel_w[0]))
        if not (self._obs_delay_steps or self._action_delay_steps):
            self.diverged = bool(self.sim.step(n)[0]) or self.diverged
            self._readings.append(self._measure())
            return
        for _ in range(n):
            while self._pending and self._pending[0][0] <= self._physics_steps:
                self.sim.set_joint_targets(torch.from_numpy(self._pending.popleft()[1]))
            self.diverged = bool(self.sim.step(1)[0]) or self.diverged
            self._physics_steps += 1
            self._readings.append(self._measure())

    # --- ground truth for scoring -----------------------------------------------------------

    @property
    def time_s(self) -> float:
        return float(self.sim.state.time_s[0])

    @property
    def ball_pos_w(self) -> np.ndarray:
        return self.sim.state.ball_pos_w[0].numpy().copy()

    @property
    def ball_vel_w(self) -> np.ndarray:
        return self.sim.state.ball_lin_vel_w[0].numpy().copy()

    @property
    def hand_pos_w(self) -> np.ndarray:
        return self.sim.state.hand_pos_w[0].numpy().copy()

    @property
    def base_pos_w(self) -> np.ndarray:
        return self.sim.state.base_pos_w[0].numpy().copy()

    @property
    def base_quat_w(self) -> np.ndarray:
        return self.sim.state.base_quat_w[0].numpy().copy()

    def world_state(self) -> dict:
        """The simulation's truth now, for the flight log (:mod:`throwlab.deploy.flight_log`): the
        base's position (m) and orientation (w, x, y, z), the joints' true positions (rad, no
        encoder offset), the ball's position (m) and velocity (m/s), all in the world frame, and
        whether the ball has left the hand."""
        s = self.sim.state
        return {
            "base_pos_w_m": self.base_pos_w,
            "base_quat_w": self.base_quat_w,
            "joint_pos_rad": s.joint_pos[0].numpy().copy(),
            "ball_pos_w_m": self.ball_pos_w,
            "ball_vel_w_mps": self.ball_vel_w,
            "released": self.released,
        }

    def fallen(self, height_range_m: tuple[float, float] | None = None) -> bool:
        """A non-foot geom on the floor, or the base height out of range (training's definition)."""
        s = self.sim.state
        return bool(fallen(s.nonfoot_contact, s.base_pos_w[:, 2], height_range_m or self.spec.base_height_range_m)[0])
