"""DC motor: hand-computed points of Isaac Lab's model, and MuJoCo's native actuator against it."""

import mujoco
import numpy as np
import pytest
import torch

from throwlab.robots.loader import load_model
from throwlab.robots.specs import get_robot_spec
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


@pytest.mark.parametrize("name", ["quadruped_arm", "humanoid"])
def test_native_mujoco_dcmotor_equals_isaac_lab_model(name):
    spec = get_robot_spec(name)
    model = load_model(spec)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    for _ in range(200):
        mujoco.mj_resetDataKeyframe(model, data, 0)
        for a, joint in enumerate(spec.actuated_joints):
            j = model.joint(joint)
            data.qpos[j.qposadr[0]] = rng.uniform(*j.range)
            data.qvel[j.dofadr[0]] = rng.uniform(-1.5, 1.5) * spec.drives[joint].motor.no_load_speed_rad_s * 2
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
            # Equal to round-off on the legs (1e-14); within 2e-6 relative on some arm joints (see NOTES).
            assert data.actuator_force[a] == pytest.approx(float(expected[0]), rel=1e-5, abs=1e-6)
