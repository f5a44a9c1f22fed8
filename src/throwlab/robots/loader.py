"""Build a simulation-ready MjModel from a robot's MJCF and its :class:`RobotSpec`.

The loader adds, from the spec:

* one native MuJoCo actuator per actuated joint, from the spec's actuator model. A DC motor
  (finite no-load speed) is a ``dcmotor``: with ``input="pos"``, controller gains (kp, kd) in
  torque space, nominal (V, tau_s, omega_0), Vmax = V and saturation tau_c, MuJoCo's DC motor
  delivers ``clip(clip(kp (q* - q) - kd qdot, tau_s(-1 - qdot/omega_0), tau_s(1 - qdot/omega_0)),
  -tau_c, tau_c)``, which equals Isaac Lab's ``DCMotor`` at every (q, qdot). A torque-limited drive
  (no speed cap, Isaac Lab's implicit actuator) is a position servo ``kp (q* - q) - kd qdot`` with
  force range ±tau_c. :func:`throwlab.sim.actuators.dc_motor_torque` is the reference of both; the
  tests compare. Either is evaluated inside every physics step, at the physics rate.
* a ``home`` keyframe: the home pose, the base lifted so the feet touch the floor, then settled
  for ``settle_s`` seconds under PD at zero action, so that a reset starts at rest rather than
  dropping onto the floor. The ball is placed at the hand site and its hold constraint is on. Its
  ``ctrl`` are the home targets (the spec's ``home_targets``): the pose's joint angles, or
  :func:`standing_targets`, which hold the pose itself with vertical foot forces.

It checks every name the spec uses against the compiled model.
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from throwlab.robots.specs import ACTUATOR_MODELS, ROBOTS, RobotSpec, get_robot_spec

# Any positive terminal voltage gives the same torque-speed line; only K = V/omega_0 and
# R = K V / tau_s enter, and the controller's Vmax clamp is set to the same V.
_NOMINAL_VOLTAGE = 48.0
# dcmotor input signature "pos" (mjtDCMotorInput bit for the position setpoint).
_DCMOTOR_INPUT_POS = 1


def _add_actuators(spec: mujoco.MjSpec, robot: RobotSpec) -> None:
    for joint in robot.actuated_joints:
        drive = robot.drives[joint]
        motor = drive.motor
        act = spec.add_actuator()
        act.name = joint
        act.target = joint
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        if not motor.speed_capped:
            act.set_to_position(kp=drive.kp_nm_per_rad, kv=drive.kd_nms_per_rad)
            act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
            act.forcerange = [-motor.continuous_torque_nm, motor.continuous_torque_nm]
            continue
        act.set_to_dcmotor(
            motorconst=[0.0, 0.0],
            resistance=0.0,
            nominal=[_NOMINAL_VOLTAGE, motor.stall_torque_nm, motor.no_load_speed_rad_s],
            saturation=[motor.continuous_torque_nm, 0.0, 0.0],
            controller=[drive.kp_nm_per_rad, 0.0, drive.kd_nms_per_rad, 0.0, 0.0, _NOMINAL_VOLTAGE],
            ctrlspec=_DCMOTOR_INPUT_POS,
        )


def check_names(model: mujoco.MjModel, robot: RobotSpec) -> None:
    """Raise a clear error if a name in the spec is missing from the model."""
    wanted = [
        (mujoco.mjtObj.mjOBJ_BODY, [robot.base_body, robot.hand_body, robot.ball_body]),
        (mujoco.mjtObj.mjOBJ_SITE, [robot.hand_site, robot.imu_site]),
        (mujoco.mjtObj.mjOBJ_GEOM, [*robot.foot_geoms, robot.floor_geom]),
        (mujoco.mjtObj.mjOBJ_JOINT, [*robot.actuated_joints, robot.ball_joint]),
        (mujoco.mjtObj.mjOBJ_EQUALITY, [robot.ball_hold]),
        (
            mujoco.mjtObj.mjOBJ_SENSOR,
            [f"{g}_{kind}" for kind in ("contacts", "quat_w") for g in robot.foot_geoms],
        ),
    ]
    for obj, names in wanted:
        for name in names:
            if mujoco.mj_name2id(model, obj, name) < 0:
                kind = mujoco.mju_type2Str(obj)
                raise ValueError(f"{robot.name}: {kind} {name!r} named in the RobotSpec is not in {robot.mjcf_file}")


def coupled_joint_qpos(model: mujoco.MjModel) -> list[tuple[int, int]]:
    """(follower, leader) qpos addresses of joints tied by a joint equality (the coupled fingers).

    At rest the equality (polycoef 0 1) makes the follower equal to its leader.
    """
    return [
        (int(model.jnt_qposadr[model.eq_obj1id[e]]), int(model.jnt_qposadr[model.eq_obj2id[e]]))
        for e in range(model.neq)
        if model.eq_type[e] == mujoco.mjtEq.mjEQ_JOINT
    ]


def _joint_qpos_addr(model: mujoco.MjModel, name: str) -> int:
    return int(model.jnt_qposadr[model.joint(name).id])


def _place_ball(model: mujoco.MjModel, data: mujoco.MjData, robot: RobotSpec) -> None:
    """Put the ball at the hand site, at rest, oriented like the hand (its spin is free)."""
    mujoco.mj_kinematics(model, data)
    adr = _joint_qpos_addr(model, robot.ball_joint)
    data.qpos[adr : adr + 3] = data.site(robot.hand_site).xpos
    hand_quat = np.empty(4)
    mujoco.mju_mat2Quat(hand_quat, data.body(robot.hand_body).xmat)
    data.qpos[adr + 3 : adr + 7] = hand_quat
    vadr = int(model.jnt_dofadr[model.joint(robot.ball_joint).id])
    data.qvel[vadr : vadr + 6] = 0.0


def _home_state(model: mujoco.MjModel, robot: RobotSpec, settle_s: float, targets: np.ndarray) -> np.ndarray:
    """The home pose settled on the floor for ``settle_s`` under PD to ``targets`` (nu,), facing +x at the origin."""
    data = mujoco.MjData(model)
    mujoco.mj_resetData(model, data)
    root = _joint_qpos_addr(model, "root")
    data.qpos[root : root + 7] = [0, 0, 1.0, 1, 0, 0, 0]
    for joint, value in robot.home_joint_pos.items():
        data.qpos[_joint_qpos_addr(model, joint)] = value
    for follower, leader in coupled_joint_qpos(model):
        data.qpos[follower] = data.qpos[leader]
    mujoco.mj_kinematics(model, data)
    # Lift the base so that the lowest point of the feet is at z = 0.
    lowest = min(_geom_bottom_z(model, data, model.geom(g).id) for g in robot.foot_geoms)
    data.qpos[root + 2] -= lowest
    _place_ball(model, data, robot)
    data.ctrl[:] = targets
    data.eq_active[model.equality(robot.ball_hold).id] = 1
    for _ in range(int(round(settle_s / model.opt.timestep))):
        mujoco.mj_step(model, data)
    data.qvel[:] = 0.0
    # Start every episode with the base above the origin, facing +x (targets are in this frame).
    data.qpos[root : root + 2] = 0.0
    yaw = 2.0 * np.arctan2(data.qpos[root + 6], data.qpos[root + 3])
    unyaw = np.array([np.cos(-yaw / 2), 0.0, 0.0, np.sin(-yaw / 2)])
    quat = np.empty(4)
    mujoco.mju_mulQuat(quat, unyaw, data.qpos[root + 3 : root + 7])
    data.qpos[root + 3 : root + 7] = quat
    _place_ball(model, data, robot)
    return data.qpos.copy()


def _geom_bottom_z(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> float:
    """Lowest world z of a sphere or box geom."""
    size = model.geom_size[geom]
    if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_SPHERE:
        return float(data.geom_xpos[geom][2] - size[0])
    if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_BOX:
        rot = data.geom_xmat[geom].reshape(3, 3)
        return float(data.geom_xpos[geom][2] - np.abs(rot[2]) @ size)
    raise ValueError(f"foot geom {model.geom(geom).name!r} must be a sphere or a box")


def standing_targets(model: mujoco.MjModel, robot: RobotSpec, qpos: np.ndarray) -> np.ndarray:
    """PD targets (nu,) that hold the robot at rest at ``qpos`` with every foot's force vertical.

    At rest the joint torques balance gravity: τ = g(q) − Σ_f J_fᵀ (0, 0, F_f), with F_f ≥ 0 the
    vertical force at foot f's lowest point and J_f that point's Jacobian. The floating base's six
    rows carry no torque, which fixes the F_f (least squares, exact for three or more point feet
    not on a line). A PD drive holds τ at zero speed with the target q* = q + τ / kp: so the body
    joints' targets are q + τ / kp, and the arm and hand keep their pose's (they carry no
    foot force). No tangential foot force is then needed to stand, on any floor. Point (sphere)
    feet only: a flat foot's moment leaves the forces undetermined.
    """
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    data.eq_active[model.equality(robot.ball_hold).id] = 1
    mujoco.mj_forward(model, data)
    bias = data.qfrc_bias.copy()  # gravity (qvel = 0)
    jacobians = []
    for name in robot.foot_geoms:
        geom = model.geom(name).id
        if model.geom_type[geom] != mujoco.mjtGeom.mjGEOM_SPHERE:
            raise ValueError(f"{robot.name}: standing home targets need point (sphere) feet; {name!r} is not one")
        point = data.geom_xpos[geom] - [0.0, 0.0, model.geom_size[geom][0]]
        jac = np.zeros((3, model.nv))
        mujoco.mj_jac(model, data, jac, None, point, model.geom_bodyid[geom])
        jacobians.append(jac[2])
    base = slice(0, 6)  # the free joint's dofs come first
    a = np.stack([jac[base] for jac in jacobians], axis=1)
    forces, *_ = np.linalg.lstsq(a, bias[base], rcond=None)
    if np.abs(a @ forces - bias[base]).max() > 1e-6 * np.abs(bias[base]).max() or (forces <= 0).any():
        raise ValueError(f"{robot.name}: no vertical foot forces hold the home pose (feet {forces.round(1)} N)")
    tau = bias - sum(f * jac for f, jac in zip(forces, jacobians, strict=True))
    targets = np.array([robot.home_joint_pos[j] for j in robot.actuated_joints])
    for i, joint in enumerate(robot.body_joints):
        q = qpos[_joint_qpos_addr(model, joint)]
        targets[i] = q + tau[model.jnt_dofadr[model.joint(joint).id]] / robot.drives[joint].kp_nm_per_rad
    return targets


def _build_xml(robot: RobotSpec, settle_s: float) -> str:
    spec = mujoco.MjSpec.from_file(robot.mjcf_path)
    _add_actuators(spec, robot)
    model = spec.compile()
    check_names(model, robot)
    targets = np.array([robot.home_joint_pos[j] for j in robot.actuated_joints])
    if robot.home_targets == "standing":
        targets = standing_targets(model, robot, _home_state(model, robot, 0.0, targets))
    qpos = _home_state(model, robot, settle_s, targets)
    key = spec.add_key()
    key.name = "home"
    key.qpos = qpos
    key.ctrl = targets
    return spec.to_xml()


@functools.lru_cache(maxsize=8)
def _registered_xml(robot_name: str, actuator_model: str, home_targets: str, settle_s: float) -> str:
    return _build_xml(get_robot_spec(robot_name, actuator_model, home_targets), settle_s)


def _is_registered(robot: RobotSpec) -> bool:
    if robot.name not in ROBOTS or robot.actuator_model not in ACTUATOR_MODELS[robot.name]:
        return False
    return robot == get_robot_spec(robot.name, robot.actuator_model, robot.home_targets)


def load_model(robot: RobotSpec | str, *, settle_s: float = 5.0) -> mujoco.MjModel:
    """Compile the robot's MJCF with its actuators and ``home`` keyframe (ball hold active).

    Registered specs (any registered actuator model) are compiled (and settled) once per process;
    a modified spec, e.g. from ``dataclasses.replace``, is compiled afresh.
    """
    robot = get_robot_spec(robot) if isinstance(robot, str) else robot
    if _is_registered(robot):
        xml = _registered_xml(robot.name, robot.actuator_model, robot.home_targets, float(settle_s))
    else:
        xml = _build_xml(robot, float(settle_s))
    model = mujoco.MjModel.from_xml_string(xml)  # names were checked by _build_xml
    # The hold is active in the model defaults and in the keyframe: the ball starts in the hand.
    model.eq_active0[model.equality(robot.ball_hold).id] = 1
    return model


def joint_ranges(robot: RobotSpec | str) -> dict[str, tuple[float, float]]:
    """Joint range (rad) of every actuated joint, read from the MJCF (where the ranges live)."""
    model = load_model(robot)
    spec = get_robot_spec(robot) if isinstance(robot, str) else robot
    return {j: (float(model.joint(j).range[0]), float(model.joint(j).range[1])) for j in spec.actuated_joints}
