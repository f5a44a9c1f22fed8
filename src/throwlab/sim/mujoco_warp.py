"""The GPU backend: N worlds of one robot on MuJoCo Warp (``mujoco-warp``), behind the Simulator protocol.

Same MJCF and compiled model as :mod:`throwlab.sim.mujoco_cpu` (``load_model``: DC motors, home
keyframe, ball hold); every :class:`~throwlab.sim.protocol.SimState` tensor is a zero-copy torch
view (``wp.to_torch``) of the Warp arrays, on the Warp device (``cuda:K`` or ``cpu``). Warp
computes in float32, so the state tensors are float32 (the CPU backend's are float64).

Stepping mirrors ``mujoco.batch`` with ``persistent=True`` and ``stage=VEL`` exactly: each
physics step is ``step2`` (actuation, acceleration, constraint solve, integration) from the
position/velocity stage computed after the previous step, then ``step1`` (kinematics,
collision, constraint rows, position and velocity sensors) at the new state. Sensors are
therefore current after :meth:`MujocoWarpSim.step`, and a change of the ball hold takes effect
one physics step later, as on the CPU backend. On CUDA, the ``decimation`` physics steps of one
control step are captured once into a CUDA graph and replayed.

Domain randomisation of the base mass uses per-world model fields (``put_model(batch_sizes=)``)
and ``set_const``. Divergence (non-finite or > 1e10 state, MuJoCo's own ``BADQACC`` bound) is
reported per world; the env resets those worlds.

Install with ``pip install "throwlab[gpu]"``. Warp's CPU device runs the same kernels (used by
the parity tests) but slowly — a few thousand steps/s: the CPU backend is the CPU default.
"""

from __future__ import annotations

import contextlib
import logging

import mujoco
import numpy as np
import torch

from throwlab.robots.loader import load_model
from throwlab.robots.specs import RobotSpec, get_robot_spec
from throwlab.sim.addresses import model_addresses
from throwlab.sim.protocol import SimState

try:
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING  # no banner or per-kernel compile lines (set before Warp initialises)
    import mujoco_warp as mjw
except ImportError as err:  # pragma: no cover - exercised only without the extra
    raise ImportError(
        f"the MuJoCo Warp backend needs the optional GPU extra: pip install 'throwlab[gpu]' ({err})"
    ) from None

log = logging.getLogger(__name__)

# |qpos|, |qvel| or |qacc| beyond this counts as divergence (mjMAXVAL, MuJoCo's BADQACC bound).
_MAX_VALUE = 1e10
# Model fields made per-world so that set_const can give each world its own base mass.
_PER_WORLD_FIELDS = ("body_mass", "body_subtreemass", "body_invweight0", "dof_invweight0", "actuator_acc0")


def warp_device(device: str | torch.device) -> tuple[torch.device, str]:
    """(torch device, Warp device name) for ``cpu``, ``cuda`` or ``cuda:K``."""
    dev = torch.device(device)
    if dev.type == "cpu":
        return dev, "cpu"
    if dev.type == "cuda":
        if not wp.is_cuda_available():
            raise ValueError(f"device {device!r}: Warp finds no CUDA device on this machine (use device 'cpu')")
        index = dev.index if dev.index is not None else 0
        return torch.device("cuda", index), f"cuda:{index}"
    raise ValueError(f"the MuJoCo Warp backend runs on 'cpu' or 'cuda[:K]', not {device!r}")


class MujocoWarpSim:
    """N independent simulations of one robot and its ball on MuJoCo Warp."""

    def __init__(
        self,
        robot: RobotSpec | str,
        num_envs: int,
        *,
        device: str | torch.device = "cuda",
        nconmax: int = 48,
        njmax: int | None = None,
        cuda_graph: bool = True,
    ) -> None:
        self.robot = get_robot_spec(robot) if isinstance(robot, str) else robot
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.device, self._wp_device = warp_device(device)
        self.model = m = load_model(self.robot)
        self.num_envs = num_envs
        self.num_actuators = m.nu
        self.physics_dt_s = float(m.opt.timestep)
        wp.init()

        # Host-side addresses, as in the CPU backend.
        self._adr = model_addresses(m, self.robot)
        self.nominal_base_mass_kg, self.ball_radius_m = self._adr.nominal_base_mass_kg, self._adr.ball_radius_m
        for name, adr in (("actuated joints", self._adr.qpos_adr), ("actuated joint dofs", self._adr.dof_adr)):
            if not np.all(np.diff(adr) == 1):
                raise ValueError(f"{self.robot.name}: {name} must be contiguous in the model")

        home = mujoco.MjData(m)
        mujoco.mj_resetDataKeyframe(m, home, 0)
        mujoco.mj_forward(m, home)
        with wp.ScopedDevice(self._wp_device):
            self.wp_model = mjw.put_model(m, batch_sizes={f: num_envs for f in _PER_WORLD_FIELDS})
            self.wp_data = mjw.put_data(m, home, nworld=num_envs, nconmax=nconmax, njmax=njmax)
        # Warp's line search stops at the model's ls_iterations (8) as C MuJoCo's does, but prints a
        # line from the kernel each time; contact and constraint overflows still print.
        self.wp_model.opt.warn_overflow &= ~int(mjw.OverflowType.LS_ITERATIONS)
        d = self.wp_data
        self._qpos = wp.to_torch(d.qpos)
        self._qvel = wp.to_torch(d.qvel)
        self._qacc = wp.to_torch(d.qacc)
        self._ctrl = wp.to_torch(d.ctrl)
        self._eq_active = wp.to_torch(d.eq_active)
        self._time = wp.to_torch(d.time)
        self._sensordata = wp.to_torch(d.sensordata)
        self._site_xpos = wp.to_torch(d.site_xpos)
        self._xquat = wp.to_torch(d.xquat)
        self._mass = wp.to_torch(self.wp_model.body_mass)
        self._reset_keys = torch.full((num_envs,), -1, dtype=torch.int32, device=self.device)
        self._reset_keys_wp = wp.from_torch(self._reset_keys)
        self._use_graph = cuda_graph and self.device.type == "cuda"
        self._graphs: dict[int, object] = {}
        self.divergences_total = 0
        self._home_ctrl_t = torch.as_tensor(self._adr.home_ctrl, dtype=self._ctrl.dtype, device=self.device)
        self._qpos_home_t = torch.as_tensor(
            self._adr.home_qpos[self._adr.qpos_adr], dtype=self._qpos.dtype, device=self.device
        )
        self._limits_t = torch.as_tensor(self._adr.limits, dtype=self._qpos.dtype, device=self.device)
        self._state = self._make_state()
        if self._use_graph:
            # Warm-up: compile every kernel of a physics step (a graph capture cannot); the
            # reset below restores the home state.
            with self._warp_scope():
                self._physics_steps(1)
        self.reset(torch.arange(num_envs))

    # --- views ------------------------------------------------------------------------------

    def _sensor(self, name: str) -> torch.Tensor:
        s = self.model.sensor(name)
        adr, dim = int(s.adr[0]), int(s.dim[0])
        return self._sensordata[:, adr : adr + dim]

    def _contiguous_sensors(self, names: list[str], dim: int) -> torch.Tensor:
        adr = np.array([self.model.sensor(n).adr[0] for n in names])
        if not np.all(np.diff(adr) == dim):
            raise ValueError(f"{self.robot.name}: sensors {names} must be declared one after another")
        return self._sensordata[:, adr[0] : adr[0] + dim * adr.size]

    def _make_state(self) -> SimState:
        qpos, qvel = self._qpos, self._qvel
        q0, q1 = int(self._adr.qpos_adr[0]), int(self._adr.qpos_adr[-1]) + 1
        v0, v1 = int(self._adr.dof_adr[0]), int(self._adr.dof_adr[-1]) + 1
        b, d = self._adr.ball_qpos, self._adr.ball_dof
        feet = list(self.robot.foot_geoms)
        return SimState(
            base_pos_w=qpos[:, 0:3],
            base_quat_w=qpos[:, 3:7],
            base_lin_vel_w=qvel[:, 0:3],
            base_ang_vel_b=qvel[:, 3:6],
            base_lin_vel_b=self._sensor("base_lin_vel_b"),
            joint_pos=qpos[:, q0:q1],
            joint_vel=qvel[:, v0:v1],
            hand_pos_w=self._sensor("hand_pos_w"),
            hand_quat_w=self._sensor("hand_quat_w"),
            hand_lin_vel_w=self._sensor("hand_lin_vel_w"),
            ball_pos_w=qpos[:, b : b + 3],
            ball_lin_vel_w=qvel[:, d : d + 3],
            ball_held=self._eq_active[:, self._adr.hold],
            robot_floor_contacts=self._sensor("robot_floor_contacts")[:, 0],
            foot_floor_contacts=self._contiguous_sensors([f"{g}_contacts" for g in feet], 1),
            foot_quat_w=self._contiguous_sensors([f"{g}_quat_w" for g in feet], 4).view(self.num_envs, len(feet), 4),
            time_s=self._time,
        )

    @property
    def state(self) -> SimState:
        return self._state

    # Float64 on the sim's device, like every tensor the env derives from them.
    @property
    def home_joint_pos(self) -> torch.Tensor:
        return torch.as_tensor(self._adr.home_ctrl, device=self.device)

    @property
    def rest_joint_pos(self) -> torch.Tensor:
        return torch.as_tensor(self._adr.home_qpos[self._adr.qpos_adr], device=self.device)

    @property
    def joint_pos_limits(self) -> torch.Tensor:
        return torch.as_tensor(self._adr.limits, device=self.device)

    # --- commands ---------------------------------------------------------------------------

    def _ids(self, env_ids: torch.Tensor | np.ndarray) -> torch.Tensor:
        ids = torch.as_tensor(env_ids, dtype=torch.long).reshape(-1).to(self.device)
        if ids.numel() and (int(ids.min()) < 0 or int(ids.max()) >= self.num_envs):
            raise IndexError(f"env ids must be in [0, {self.num_envs})")
        return ids

    def set_joint_targets(self, targets: torch.Tensor) -> None:
        if targets.shape != (self.num_envs, self.num_actuators):
            raise ValueError(f"targets must be ({self.num_envs}, {self.num_actuators}), got {tuple(targets.shape)}")
        self._ctrl.copy_(targets.detach())

    def release_ball(self, env_ids: torch.Tensor) -> None:
        self._eq_active[self._ids(env_ids), self._adr.hold] = False

    def set_base_mass(self, env_ids: torch.Tensor, mass_kg: torch.Tensor) -> None:
        ids = self._ids(env_ids)
        mass = torch.as_tensor(mass_kg, dtype=self._mass.dtype).reshape(-1).to(self.device)
        if mass.shape != ids.shape or not bool((mass > 0).all()):
            raise ValueError("set_base_mass needs one positive mass per env id")
        self._mass[ids, self._adr.base_body] = mass
        with self._warp_scope():
            mjw.set_const(self.wp_model, self.wp_data)
        self._position_velocity_stage()

    def set_physics(self, env_ids: torch.Tensor, variation) -> None:
        """Per-env model variations are written by the CPU backend only (``mujoco_cpu``)."""
        raise ValueError(
            "robot variations (gains, friction, masses: --perturb, robot_variation) run on the mujoco_cpu backend only"
        )

    def reset(
        self,
        env_ids: torch.Tensor,
        joint_pos_offset: torch.Tensor | None = None,
        base_lin_vel_w: torch.Tensor | None = None,
    ) -> None:
        ids = self._ids(env_ids)
        if ids.numel() == 0:
            return
        m, d = self.wp_model, self.wp_data
        self._reset_keys.fill_(-1)
        self._reset_keys[ids] = 0
        with self._warp_scope():
            mjw.reset_data_keyframe(m, d, self._reset_keys_wp)
        q0, q1 = int(self._adr.qpos_adr[0]), int(self._adr.qpos_adr[-1]) + 1
        if joint_pos_offset is not None:
            offset = torch.as_tensor(joint_pos_offset, dtype=self._qpos.dtype).to(self.device)
            q = torch.clamp(self._qpos_home_t + offset, self._limits_t[:, 0], self._limits_t[:, 1])
            self._qpos[ids, q0:q1] = q
            for follower, leader in self._adr.coupled:
                self._qpos[ids, follower] = self._qpos[ids, leader]
        if base_lin_vel_w is not None:
            self._qvel[ids, 0:3] = torch.as_tensor(base_lin_vel_w, dtype=self._qvel.dtype).to(self.device)
        self._eq_active[ids, self._adr.hold] = True
        self._ctrl[ids] = self._home_ctrl_t
        # The ball goes where the (perturbed) hand now is: kinematics first, then the ball.
        with self._warp_scope():
            mjw.kinematics(m, d)
        b, v = self._adr.ball_qpos, self._adr.ball_dof
        self._qpos[ids, b : b + 3] = self._site_xpos[ids, self._adr.hand_site]
        self._qpos[ids, b + 3 : b + 7] = self._xquat[ids, self._adr.hand_body]
        self._qvel[ids, v : v + 6] = 0.0
        self._position_velocity_stage()

    # --- stepping ---------------------------------------------------------------------------

    def _position_velocity_stage(self) -> None:
        """Kinematics, collision, constraints and position/velocity sensors at the current state."""
        with self._warp_scope():
            mjw.step1(self.wp_model, self.wp_data)

    @contextlib.contextmanager
    def _warp_scope(self):
        """Warp work on this device, ordered after torch's pending work on the same memory.

        Warp launches on its own stream: on CUDA, torch's stream is synchronised first and Warp's
        device after (:meth:`step` is one control step, so two syncs per step cost little).
        """
        if self.device.type == "cuda":
            torch.cuda.current_stream(self.device).synchronize()
        with wp.ScopedDevice(self._wp_device):
            yield
        if self.device.type == "cuda":
            wp.synchronize_device(self._wp_device)

    def _physics_steps(self, n: int) -> None:
        for _ in range(n):
            mjw.step2(self.wp_model, self.wp_data)
            mjw.step1(self.wp_model, self.wp_data)

    def step(self, decimation: int) -> torch.Tensor:
        if decimation < 1:
            raise ValueError(f"decimation must be >= 1, got {decimation}")
        with self._warp_scope():
            if self._use_graph:
                # Recorded once per decimation (every kernel was compiled by the warm-up step in
                # __init__: capture records launches, it does not run them), then replayed.
                graph = self._graphs.get(decimation)
                if graph is None:
                    with wp.ScopedCapture() as capture:
                        self._physics_steps(decimation)
                    graph = self._graphs[decimation] = capture.graph
                wp.capture_launch(graph)
            else:
                self._physics_steps(decimation)
        bad = ~(
            torch.isfinite(self._qpos).all(dim=1)
            & torch.isfinite(self._qvel).all(dim=1)
            & torch.isfinite(self._qacc).all(dim=1)
        )
        bad |= (self._qvel.abs() > _MAX_VALUE).any(dim=1) | (self._qacc.abs() > _MAX_VALUE).any(dim=1)
        n = int(bad.sum())
        if n:
            self.divergences_total += n
            log.warning("%d envs diverged in this step (%d in all); reset them", n, self.divergences_total)
        return bad
