"""Actuator models: hand-computed points of Isaac Lab's DC motor and torque-limited (implicit)
drive, per actuator model of each robot, and MuJoCo's native actuators against the reference."""

import mujoco
import numpy as np
import pytest
import torch

from throwlab.robots.loader import load_model
from throwlab.robots.specs import ACTUATOR_MODELS, get_robot_spec
from throwlab.sim.actuators import corner_velocity, dc_motor_torque

# ANYdrive numbers: tau_s = 120, tau_c = 80, omega_0 = 7.5; kp = 80, kd = 1.
P = dict(kp=80.0, kd=1.0, stall_torque_nm=120.0, continuous_torque_nm=80.0, no_load_speed_rad_s=7.5)


def torque(q, qd, target):
    t = lambda x: torch.tensor([x], dtype=torch.float64)  # noqa: E731
    return float(dc_motor_torque(t(q), t(qd), t(target), **P)[0])


def test_zero_torque_at_no_load_speed():
    # PD wants +80 N*m, but at qdot = omega_0 the upper line tau_s (1 - 7.5/7.5) is 0.
    assert torque(0.0, 7.5, 1.0 + 7.5 / 80.0) == pytest.approx(0.0, abs=1e-12)


def test_corner_velocity():
    # omega_0 (1 + tau_c / tau_s) = 7.5 * (1 + 80/120) = 12.5 rad/s
    assert float(corner_velocity(torch.tensor(120.0), torch.tensor(80.0), torch.tensor(7.5))) == pytest.approx(12.5)
    # Beyond the corner the motor can only brake at the continuous limit: -80 whatever PD asks.
    assert torque(0.0, 12.5, 10.0) == pytest.approx(-80.0)
    assert torque(0.0, 20.0, 10.0) == pytest.approx(-80.0)
    assert torque(0.0, -20.0, -10.0) == pytest.approx(80.0)


def test_saturation_and_linear_region():
    # Standing still, a huge PD demand saturates at tau_c = 80 (not tau_s = 120).
    assert torque(0.0, 0.0, 5.0) == pytest.approx(80.0)
    assert torque(0.0, 0.0, -5.0) == pytest.approx(-80.0)
    # At qdot = 3 the upper line is 120 (1 - 3/7.5) = 72 < 80.
    assert torque(0.0, 3.0, 5.0) == pytest.approx(72.0)
    # Small errors are plain PD: 80 * 0.1 - 1 * 0.5 = 7.5.
    assert torque(0.0, 0.5, 0.1) == pytest.approx(7.5)


MODELS = [(robot, model) for robot, models in ACTUATOR_MODELS.items() for model in models]


@pytest.mark.parametrize(("name", "actuator_model"), MODELS)
def test_native_mujoco_actuators_equal_the_reference_model(name, actuator_model):
    spec = get_robot_spec(name, actuator_model)
    model = load_model(spec)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for _ in range(200):
        mujoco.mj_resetDataKeyframe(model, data, 0)
        for a, joint in enumerate(spec.actuated_joints):
            j = model.joint(joint)
            data.qpos[j.qposadr[0]] = rng.uniform(*j.range)
            w0 = spec.drives[joint].motor.no_load_speed_rad_s
            data.qvel[j.dofadr[0]] = rng.uniform(-1.5, 1.5) * (w0 * 2 if np.isfinite(w0) else 40.0)
            data.ctrl[a] = rng.uniform(*j.range)
        mujoco.mj_forward(model, data)
        for a, joint in enumerate(spec.actuated_joints):
            j = model.joint(joint)
            d, m = spec.drives[joint], spec.drives[joint].motor
            expected = dc_motor_torque(
                torch.tensor([data.qpos[j.qposadr[0]]], dtype=torch.float64),
                torch.tensor([data.qvel[j.dofadr[0]]], dtype=torch.float64),
                torch.tensor([data.ctrl[a]], dtype=torch.float64),
                kp=d.kp_nm_per_rad,
                kd=d.kd_nms_per_rad,
                stall_torque_nm=m.stall_torque_nm,
                continuous_torque_nm=m.continuous_torque_nm,
                no_load_speed_rad_s=m.no_load_speed_rad_s,
            )
            # Equal to round-off on the legs (1e-14). The loader's MJCF round trip writes 6 significant
            # digits, so motor constants like 48 / 1.3963 rad/s carry ~1e-6 relative error, which the
            # line τs (1 − q̇/ω0) amplifies near ω0: within 1e-4 N*m on gen3-rated's arm.
            assert data.actuator_force[a] == pytest.approx(float(expected[0]), rel=1e-5, abs=1e-4)


def native_torque(name: str, actuator_model: str, joint: str, q: float, qd: float, target: float) -> float:
    """The simulator's applied torque (N*m) on one joint at (q, q̇, target)."""
    spec = get_robot_spec(name, actuator_model)
    model = load_model(spec)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, 0)
    j = model.joint(joint)
    data.qpos[j.qposadr[0]] = q
    data.qvel[j.dofadr[0]] = qd
    data.ctrl[spec.actuated_joints.index(joint)] = target
    mujoco.mj_forward(model, data)
    return float(data.actuator_force[spec.actuated_joints.index(joint)])


def close(expected: float):
    """To 1e-4 N*m: the MJCF round trip keeps 6 significant digits of the motor constants (above)."""
    return pytest.approx(expected, abs=1e-4)


def test_paper_arm_is_torque_limited_without_a_speed_cap():
    # joint_2 (large, 39 N*m), PD 20/1. At q = 0, q̇ = 20 rad/s, target 3: τ_pd = 60 − 20 = 40 → 39,
    # the effort limit, although 20 rad/s is far beyond any DC motor line of the old 10 rad/s arm.
    assert native_torque("quadruped_arm", "paper", "joint_2", 0.0, 20.0, 3.0) == close(39.0)
    # Inside the limits it is plain PD: 20 (0.5 − 0.1) − 1 · 2 = 6.
    assert native_torque("quadruped_arm", "paper", "joint_2", 0.1, 2.0, 0.5) == close(6.0)
    # joint_5 (small, 9 N*m): τ_pd = 20 (−1 − 0) − (−30) = 10 → 9, and −20 · 1 − 30 = −50 → −9.
    assert native_torque("quadruped_arm", "paper", "joint_5", 0.0, -30.0, -1.0) == close(9.0)
    assert native_torque("quadruped_arm", "paper", "joint_5", 0.0, 30.0, -1.0) == close(-9.0)


def test_gen3_rated_arm_stops_at_its_rated_speed():
    w0 = np.radians(80.0)  # 1.3963 rad/s, the large joints' rated speed
    # q̇ = 1 rad/s, target 3: τ_pd = 60 − 1 = 59, capped by the line 39 (1 − 1/1.3963) = 11.069.
    assert native_torque("quadruped_arm", "gen3-rated", "joint_2", 0.0, 1.0, 3.0) == close(39.0 * (1 - 1.0 / w0))
    # Beyond the rated speed (q̇ = 2 < corner 2.79 rad/s) the motor can only brake: 39 (1 − 2/1.3963) = −16.86.
    assert native_torque("quadruped_arm", "gen3-rated", "joint_2", 0.0, 2.0, 3.0) == close(39.0 * (1 - 2.0 / w0))
    # The small joints' rated 70 deg/s: at q̇ = 1.2 rad/s, 9 (1 − 1.2/1.2217) = 0.16 N*m left.
    expected = 9.0 * (1 - 1.2 / np.radians(70.0))
    assert native_torque("quadruped_arm", "gen3-rated", "joint_5", 0.0, 1.2, 1.0) == close(expected)


def test_legs_and_humanoid_are_the_same_dc_motors_in_every_model():
    # ANYdrive at q̇ = 3: line 120 (1 − 3/7.5) = 72 < τc 80, in both quadruped models.
    for model in ACTUATOR_MODELS["quadruped_arm"]:
        assert native_torque("quadruped_arm", model, "LF_KFE", -0.8, 3.0, 1.0) == close(72.0)
    # Mini-cheetah knee (17 N*m, 40 rad/s), PD 40/1: at q̇ = 20, τ_pd = 40 (2.6 − 1.8) − 20 = 12 is
    # capped by the line 17 (1 − 20/40) = 8.5.
    assert native_torque("humanoid", "paper", "left_knee", 1.8, 20.0, 2.6) == close(8.5)


def test_unknown_actuator_model_is_a_one_line_error():
    with pytest.raises(ValueError, match="unknown actuator model 'gen3-rated' for humanoid; choose one of: paper"):
        get_robot_spec("humanoid", "gen3-rated")
    with pytest.raises(ValueError, match="choose one of: paper, gen3-rated"):
        get_robot_spec("quadruped_arm", "fast")


def test_torque_limited_reference_is_a_plain_clip():
    t = lambda x: torch.tensor([x], dtype=torch.float64)  # noqa: E731
    inf = float("inf")
    kw = dict(kp=20.0, kd=1.0, stall_torque_nm=39.0, continuous_torque_nm=39.0, no_load_speed_rad_s=inf)
    assert float(dc_motor_torque(t(0.0), t(50.0), t(5.0), **kw)[0]) == pytest.approx(39.0)
    assert float(dc_motor_torque(t(0.0), t(50.0), t(0.0), **kw)[0]) == pytest.approx(-39.0)
    assert float(dc_motor_torque(t(0.0), t(1.0), t(0.5), **kw)[0]) == pytest.approx(9.0)
