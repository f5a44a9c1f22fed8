"""CPU backend: N MuJoCo simulations on C threads through ``mujoco.batch.Batch``.

The actuator model (Isaac Lab's DC motor with PD, see :mod:`throwlab.sim.actuators`) is the
native MuJoCo ``dcmotor`` actuator the loader adds, so ``step(decimation)`` is one call into C
that runs ``decimation`` physics steps for every env with the motor model evaluated at each;
Python only writes targets before and reads state after. State tensors are zero-copy views of
the batch's float64 arrays.
"""

from __future__ import annotations

import dataclasses
import logging
import warnings

import mujoco
import mujoco.batch
import numpy as np
import torch

from throwlab.cpus import usable_cpus
from throwlab.robots.loader import load_model
from throwlab.robots.specs import RobotSpec, get_robot_spec
from throwlab.sim.addresses import model_addresses
from throwlab.sim.protocol import PhysicsVariation, SimState

log = logging.getLogger(__name__)

# MuJoCo warnings that mean the simulation blew up (mj_step resets such a simulation itself).
_DIVERGENCE_WARNINGS = np.array(
    [
        int(mujoco.mjtWarning.mjWARN_BADQPOS),
        int(mujoco.mjtWarning.mjWARN_BADQVEL),
        int(mujoco.mjtWarning.mjWARN_BADQACC),
    ]
)


DERIVED_FIELDS = ("sensordata", "site_xpos", "xquat")
"""The derived MjData fields the simulator reads (bound, so every call copies them out)."""
PHYSICS_FIELDS = tuple(f.name for f in dataclasses.fields(PhysicsVariation))
"""The fields of a :class:`PhysicsVariation`, each written by :meth:`MujocoBatchSim.set_physics`."""
STEP_STAGE = mujoco.mjtStage.mjSTAGE_VEL
"""The stages each step computes at the new state, so that positions, velocities and sensors
describe the state after the step (MuJoCo's own describe the state before its last substep)."""


def _tensor(array: np.ndarray) -> torch.Tensor:
    """Zero-copy tensor over a batch array (outputs are read-only arrays; so are their tensors)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="The given NumPy array is not writable")
        return torch.from_numpy(array)


def _ids(env_ids: torch.Tensor | np.ndarray) -> np.ndarray:
    ids = np.asarray(env_ids.cpu() if isinstance(env_ids, torch.Tensor) else env_ids)
    if ids.dtype == bool:
        ids = np.flatnonzero(ids)
    return np.unique(ids).astype(np.int32)


class MujocoBatchSim:
    """:class:`~throwlab.sim.protocol.Simulator` on ``mujoco.batch.Batch`` (CPU)."""

    def __init__(
        self,
        robot: RobotSpec | str,
        num_envs: int,
        *,
        num_threads: int = 0,
        device: str | torch.device = "cpu",
    ) -> None:
        self.robot = get_robot_spec(robot) if isinstance(robot, str) else robot
        if num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {num_envs}")
        self.device = torch.device(device)
        if self.device.type != "cpu":
            raise ValueError(f"the mujoco CPU backend runs on device 'cpu', not {self.device}")
        self.model = load_model(self.robot)
        m = self.model
        self.num_envs = num_envs
        self.num_actuators = m.nu
        self.physics_dt_s = float(m.opt.timestep)
        # persistent: one MjData per env, so that the VEL stage computed after each step (which
        # makes sensors current at the new state) is reused by the next step. Measured, that saves
        # about what the per-env MjData's memory traffic costs (docs/benchmarks.md).
        threads = num_threads if num_threads > 0 else usable_cpus()
        self.batch = mujoco.batch.Batch(m, num_envs, nthread=threads, persistent=True)
        b = self.batch

        self._qpos = b.bind("qpos")
        self._qvel = b.bind("qvel")
        self._ctrl = b.bind("ctrl")
        self._eq_active = b.bind("eq_active")
        self._time = b.bind("time")
        # Derived fields must be bound before the first call to be filled by it.
        derived = {name: b.bind(name) for name in DERIVED_FIELDS}
        self._sensordata, self._site_xpos, self._xquat = derived["sensordata"], derived["site_xpos"], derived["xquat"]
        self._mass = b.expand("body_mass")
        self._varied: dict[str, np.ndarray] = {}
        """Per-env model fields that :meth:`set_physics` writes, expanded on its first call."""

        self._adr = model_addresses(m, self.robot)
        self.nominal_base_mass_kg, self.ball_radius_m = self._adr.nominal_base_mass_kg, self._adr.ball_radius_m

        self._warnings = b.warning
        self._warning_count = self._divergence_warnings()
        self.divergences_total = 0

        # The home keyframe's state row (mjSTATE_INTEGRATION), which a reset writes: what
        # mj_resetDataKeyframe leaves in the state, for the cost of a copy, where the batch's reset
        # call re-initialises each env's persistent MjData (docs/benchmarks.md).
        b.reset([0], keyframe=0, stage=mujoco.mjtStage.mjSTAGE_NONE)
        self._home_state_row = b.state[0].copy()
        b.reset(keyframe=0)
        self._state = self._make_state()

    # --- views ------------------------------------------------------------------------------

    def _sensor(self, name: str) -> np.ndarray:
        s = self.model.sensor(name)
        adr, dim = int(s.adr[0]), int(s.dim[0])
        return self._sensordata[:, adr : adr + dim]

    def _joint_view(self, array: np.ndarray, adr: np.ndarray) -> torch.Tensor:
        if np.all(np.diff(adr) == 1):
            return _tensor(array[:, adr[0] : adr[-1] + 1])
        raise ValueError(f"{self.robot.name}: actuated joints and foot sensors must be contiguous in the model")

    def _foot_quat_view(self) -> torch.Tensor:
        """(N, num_feet, 4) view of the feet's framequat sensors (declared one after another)."""
        adr = np.array([self.model.sensor(f"{g}_quat_w").adr[0] for g in self.robot.foot_geoms])
        if not np.all(np.diff(adr) == 4):
            raise ValueError(f"{self.robot.name}: the feet's <foot>_quat_w sensors must be declared one after another")
        flat = self._sensordata[:, adr[0] : adr[0] + 4 * adr.size]
        return _tensor(flat).view(self.num_envs, adr.size, 4)

    def _make_state(self) -> SimState:
        qpos, qvel = _tensor(self._qpos), _tensor(self._qvel)
        b, d = self._adr.ball_qpos, self._adr.ball_dof
        # One "found" sensor per foot, declared one after another in the MJCF.
        feet_adr = np.array([self.model.sensor(f"{g}_contacts").adr[0] for g in self.robot.foot_geoms])
        return SimState(
            base_pos_w=qpos[:, 0:3],
            base_quat_w=qpos[:, 3:7],
            base_lin_vel_w=qvel[:, 0:3],
            base_ang_vel_b=qvel[:, 3:6],
            base_lin_vel_b=_tensor(self._sensor("base_lin_vel_b")),
            joint_pos=self._joint_view(self._qpos, self._adr.qpos_adr),
            joint_vel=self._joint_view(self._qvel, self._adr.dof_adr),
            hand_pos_w=_tensor(self._sensor("hand_pos_w")),
            hand_quat_w=_tensor(self._sensor("hand_quat_w")),
            hand_lin_vel_w=_tensor(self._sensor("hand_lin_vel_w")),
            ball_pos_w=qpos[:, b : b + 3],
            ball_lin_vel_w=qvel[:, d : d + 3],
            ball_held=_tensor(self._eq_active[:, self._adr.hold]),
            robot_floor_contacts=_tensor(self._sensor("robot_floor_contacts")[:, 0]),
            foot_floor_contacts=self._joint_view(self._sensordata, feet_adr),
            foot_quat_w=self._foot_quat_view(),
            time_s=_tensor(self._time),
        )

    @property
    def state(self) -> SimState:
        return self._state

    @property
    def home_joint_pos(self) -> torch.Tensor:
        return torch.as_tensor(self._adr.home_ctrl)

    @property
    def rest_joint_pos(self) -> torch.Tensor:
        """(num_actuators,) joint positions of the settled home keyframe (rad): home under gravity."""
        return torch.as_tensor(self._adr.home_qpos[self._adr.qpos_adr])

    @property
    def joint_pos_limits(self) -> torch.Tensor:
        return torch.as_tensor(self._adr.limits)

    # --- commands ---------------------------------------------------------------------------

    def set_joint_targets(self, targets: torch.Tensor) -> None:
        if targets.shape != (self.num_envs, self.num_actuators):
            raise ValueError(f"targets must be ({self.num_envs}, {self.num_actuators}), got {tuple(targets.shape)}")
        self._ctrl[:] = targets.detach().cpu().numpy()

    def release_ball(self, env_ids: torch.Tensor) -> None:
        ids = _ids(env_ids)
        self._eq_active[ids, self._adr.hold] = 0.0

    def set_base_mass(self, env_ids: torch.Tensor, mass_kg: torch.Tensor) -> None:
        ids = _ids(env_ids)
        mass = np.asarray(mass_kg.detach().cpu(), dtype=np.float64).reshape(-1)
        if mass.shape != ids.shape or not np.all(mass > 0):
            raise ValueError("set_base_mass needs one positive mass per env id")
        self._mass[ids, self._adr.base_body] = mass
        # Subtree masses and the other constants that follow from body_mass.
        self.batch.set_const(ids)

    def _field(self, name: str) -> np.ndarray:
        if name not in self._varied:
            self._varied[name] = self.batch.expand(name)
        return self._varied[name]

    def set_physics(self, env_ids: torch.Tensor, variation: PhysicsVariation) -> None:
        ids = _ids(env_ids)
        m, adr = self.model, self._adr
        v = {f: np.asarray(getattr(variation, f).detach().cpu(), dtype=np.float64) for f in PHYSICS_FIELDS}
        if any(a.shape[0] != ids.size or not np.isfinite(a).all() for a in v.values()):
            raise ValueError("set_physics needs one finite value of every field per env id")
        if any((v[f] <= 0).any() for f in PHYSICS_FIELDS if f != "base_com_offset_m"):
            raise ValueError("set_physics: every scale must be > 0")
        col = lambda a: a[:, None]  # noqa: E731
        # Gains: a DC motor's controller holds kp, kd in gainprm[4], [6]; a position servo has
        # kp in gainprm[0] and −kp, −kd in biasprm[1], [2].
        gain, bias = self._field("actuator_gainprm"), self._field("actuator_biasprm")
        dc, servo = adr.dcmotor_actuators, adr.servo_actuators
        gain[np.ix_(ids, dc, [4])] = (m.actuator_gainprm[dc, 4] * col(v["kp_scale"]))[..., None]
        gain[np.ix_(ids, dc, [6])] = (m.actuator_gainprm[dc, 6] * col(v["kd_scale"]))[..., None]
        gain[np.ix_(ids, servo, [0])] = (m.actuator_gainprm[servo, 0] * col(v["kp_scale"]))[..., None]
        bias[np.ix_(ids, servo, [1])] = (m.actuator_biasprm[servo, 1] * col(v["kp_scale"]))[..., None]
        bias[np.ix_(ids, servo, [2])] = (m.actuator_biasprm[servo, 2] * col(v["kd_scale"]))[..., None]
        self._field("actuator_forcerange")[ids] = m.actuator_forcerange[None] * v["torque_scale"][:, None, None]
        friction = self._field("geom_friction")
        friction[np.ix_(ids, adr.contact_geoms, [0])] = (
            m.geom_friction[adr.contact_geoms, 0] * col(v["friction_scale"])
        )[..., None]
        robot = adr.robot_bodies
        mass, inertia = self._mass, self._field("body_inertia")
        mass[np.ix_(ids, robot)] = m.body_mass[robot] * col(v["link_mass_scale"])
        inertia[np.ix_(ids, robot)] = m.body_inertia[robot] * v["link_mass_scale"][:, None, None]
        ipos = self._field("body_ipos")
        ipos[ids, adr.base_body] = m.body_ipos[adr.base_body] + v["base_com_offset_m"]
        ball, ball_geom = adr.ball_body, adr.ball_geom
        radius = v["ball_radius_scale"]
        mass[ids, ball] = m.body_mass[ball] * v["ball_mass_scale"]
        inertia[ids, ball] = m.body_inertia[ball] * col(v["ball_mass_scale"] * radius**2)
        size, rbound = self._field("geom_size"), self._field("geom_rbound")
        size[ids, ball_geom, 0] = m.geom_size[ball_geom, 0] * radius
        rbound[ids, ball_geom] = m.geom_rbound[ball_geom] * radius
        # Subtree masses, the mass matrix at the reference pose and the other derived constants.
        self.batch.set_const(ids)

    def reset(
        self,
        env_ids: torch.Tensor,
        joint_pos_offset: torch.Tensor | None = None,
        base_lin_vel_w: torch.Tensor | None = None,
    ) -> None:
        ids = _ids(env_ids)
        if ids.size == 0:
            return
        b = self.batch
        # As b.reset(ids, keyframe=0, stage=NONE): the keyframe's state, and the warning counters
        # cleared (as mj_resetData does) with the divergence check's last count, so that it sees
        # the next warning, even in the next step.
        b.state[ids] = self._home_state_row
        self._warnings[ids] = 0
        self._warning_count[ids] = 0
        if joint_pos_offset is not None:
            offset = np.asarray(joint_pos_offset.detach().cpu(), dtype=np.float64)
            q = self._adr.home_qpos[self._adr.qpos_adr] + offset
            self._qpos[np.ix_(ids, self._adr.qpos_adr)] = np.clip(q, self._adr.limits[:, 0], self._adr.limits[:, 1])
            for follower, leader in self._adr.coupled:
                self._qpos[ids, follower] = self._qpos[ids, leader]
        if base_lin_vel_w is not None:
            self._qvel[ids, 0:3] = np.asarray(base_lin_vel_w.detach().cpu(), dtype=np.float64)
        self._eq_active[ids, self._adr.hold] = 1.0
        self._ctrl[ids] = self._adr.home_ctrl
        # The ball goes where the (perturbed) hand now is: kinematics first, then the ball.
        b.forward(ids, stage=mujoco.mjtStage.mjSTAGE_POS)
        self._qpos[ids, self._adr.ball_qpos : self._adr.ball_qpos + 3] = self._site_xpos[ids, self._adr.hand_site]
        self._qpos[ids, self._adr.ball_qpos + 3 : self._adr.ball_qpos + 7] = self._xquat[ids, self._adr.hand_body]
        self._qvel[ids, self._adr.ball_dof : self._adr.ball_dof + 6] = 0.0
        b.forward(ids, stage=STEP_STAGE)

    # --- stepping ---------------------------------------------------------------------------

    def _divergence_warnings(self) -> np.ndarray:
        return self._warnings[:, _DIVERGENCE_WARNINGS, 1].sum(axis=1)

    def step(self, decimation: int) -> torch.Tensor:
        if decimation < 1:
            raise ValueError(f"decimation must be >= 1, got {decimation}")
        failed = np.zeros(self.num_envs, dtype=bool)
        try:
            self.batch.step(nstep=decimation, stage=STEP_STAGE)
        except mujoco.batch.SimulationError as err:
            failed[err.ids] = True
            log.warning("MuJoCo raised in %d envs: %s", len(err.ids), err)
        count = self._divergence_warnings()
        diverged = failed | (count > self._warning_count) | ~np.isfinite(self._qpos).all(axis=1)
        self._warning_count = count
        n = int(diverged.sum())
        if n:
            self.divergences_total += n
            log.warning("%d envs diverged in this step (%d in all); reset them", n, self.divergences_total)
        return torch.from_numpy(diverged)
