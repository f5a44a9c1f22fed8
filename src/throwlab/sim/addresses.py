"""Where a robot's pieces live in its compiled MuJoCo model: shared by both physics backends."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from throwlab.robots.loader import coupled_joint_qpos
from throwlab.robots.specs import RobotSpec


@dataclass(frozen=True)
class ModelAddresses:
    qpos_adr: np.ndarray
    """(J,) qpos address of each actuated joint, RobotSpec.actuated_joints order."""
    dof_adr: np.ndarray
    """(J,) qvel address of each actuated joint."""
    limits: np.ndarray
    """(J, 2) joint ranges (rad)."""
    coupled: list[tuple[int, int]]
    """(follower, leader) qpos addresses of joints tied by a joint equality (the fingers)."""
    hold: int
    """Equality id of the ball hold."""
    hand_site: int
    hand_body: int
    base_body: int
    ball_qpos: int
    ball_dof: int
    home_qpos: np.ndarray
    """Keyframe ``home`` qpos (settled under gravity)."""
    home_ctrl: np.ndarray
    """Keyframe ``home`` ctrl: the home joint targets (rad)."""
    nominal_base_mass_kg: float
    ball_radius_m: float
    ball_body: int
    ball_geom: int
    robot_bodies: np.ndarray
    """Ids of the robot's bodies (every body but the world and the ball)."""
    contact_geoms: np.ndarray
    """Ids of the floor and every robot geom (every geom but the ball's)."""
    dcmotor_actuators: np.ndarray
    """Actuator ids of the DC motors (gains in ``gainprm``)."""
    servo_actuators: np.ndarray
    """Actuator ids of the torque-limited position servos (gains in ``gainprm``, ``biasprm``)."""


def model_addresses(m: mujoco.MjModel, robot: RobotSpec) -> ModelAddresses:
    """The addresses, checking what the backends rely on (actuator order, root joint, the ball)."""
    joints = robot.actuated_joints
    for a, j in enumerate(joints):
        if m.actuator(a).trnid[0] != m.joint(j).id:
            raise ValueError(f"actuator {a} does not drive joint {j}: actuator order must match the spec")
    root = m.joint("root").id
    if m.jnt_type[root] != mujoco.mjtJoint.mjJNT_FREE or m.jnt_qposadr[root] != 0:
        raise ValueError("the robot's root joint must be the model's first (free) joint")
    ball_geoms = np.flatnonzero(m.geom_bodyid == m.body(robot.ball_body).id)
    if ball_geoms.size != 1 or m.geom_type[ball_geoms[0]] != mujoco.mjtGeom.mjGEOM_SPHERE:
        raise ValueError(f"{robot.name}: the ball body must have exactly one sphere geom")
    ball_joint = m.joint(robot.ball_joint).id
    base_body = m.body(robot.base_body).id
    ball_body = m.body(robot.ball_body).id
    if m.body_parentid[ball_body] != 0 or np.any(m.body_parentid[1:] == ball_body):
        raise ValueError(f"{robot.name}: the ball must be a free body of the world with no children")
    gain = m.actuator_gaintype
    dcmotor = np.flatnonzero(gain == mujoco.mjtGain.mjGAIN_DCMOTOR)
    servo = np.flatnonzero(
        (gain == mujoco.mjtGain.mjGAIN_FIXED) & (m.actuator_biastype == mujoco.mjtBias.mjBIAS_AFFINE)
    )
    if dcmotor.size + servo.size != m.nu:
        raise ValueError(f"{robot.name}: every actuator must be a dcmotor or a position servo")
    return ModelAddresses(
        qpos_adr=np.array([m.jnt_qposadr[m.joint(j).id] for j in joints]),
        dof_adr=np.array([m.jnt_dofadr[m.joint(j).id] for j in joints]),
        limits=np.array([m.jnt_range[m.joint(j).id] for j in joints]),
        coupled=coupled_joint_qpos(m),
        hold=m.equality(robot.ball_hold).id,
        hand_site=m.site(robot.hand_site).id,
        hand_body=m.body(robot.hand_body).id,
        base_body=base_body,
        ball_qpos=int(m.jnt_qposadr[ball_joint]),
        ball_dof=int(m.jnt_dofadr[ball_joint]),
        home_qpos=m.key("home").qpos.copy(),
        home_ctrl=m.key("home").ctrl.copy(),
        nominal_base_mass_kg=float(m.body_mass[base_body]),
        ball_radius_m=float(m.geom_size[ball_geoms[0], 0]),
        ball_body=ball_body,
        ball_geom=int(ball_geoms[0]),
        robot_bodies=np.array([b for b in range(1, m.nbody) if b != ball_body]),
        contact_geoms=np.array([g for g in range(m.ngeom) if g != ball_geoms[0]]),
        dcmotor_actuators=dcmotor,
        servo_actuators=servo,
    )
