"""Isaac Lab's ``DCMotor`` actuator model as a pure batched function (the reference model).

The simulators do not call this per step: the loader builds native MuJoCo ``dcmotor`` actuators
that compute the same torque inside every physics step (``tests/test_actuators.py`` checks the
two agree). This function is the model's definition, used by tests, by the deploy runtime to
predict torques, and by any backend without a native DC motor.
"""

from __future__ import annotations

import torch


def corner_velocity(
    stall_torque_nm: torch.Tensor, continuous_torque_nm: torch.Tensor, no_load_speed_rad_s: torch.Tensor
) -> torch.Tensor:
    """q̇_corner = ω0 (1 + τc/τs) (rad/s): where the torque-speed line reaches -τc (or +τc below zero)."""
    return no_load_speed_rad_s * (1.0 + continuous_torque_nm / stall_torque_nm)


def dc_motor_torque(
    joint_pos: torch.Tensor,
    joint_vel: torch.Tensor,
    target_pos: torch.Tensor,
    *,
    kp: torch.Tensor | float,
    kd: torch.Tensor | float,
    stall_torque_nm: torch.Tensor | float,
    continuous_torque_nm: torch.Tensor | float,
    no_load_speed_rad_s: torch.Tensor | float,
) -> torch.Tensor:
    """Applied joint torque (N*m) of a PD-controlled DC motor, Isaac Lab ``DCMotor``.

    τ_pd = kp (q* − q) − kd q̇;  q̇c = clip(q̇, ±ω0(1 + τc/τs));
    τ = clip(τ_pd, max(τs(−1 − q̇c/ω0), −τc), min(τs(1 − q̇c/ω0), τc)).
    """
    as_t = lambda x: torch.as_tensor(x, dtype=joint_pos.dtype, device=joint_pos.device)  # noqa: E731
    kp, kd = as_t(kp), as_t(kd)
    tau_s, tau_c, w0 = as_t(stall_torque_nm), as_t(continuous_torque_nm), as_t(no_load_speed_rad_s)
    tau_pd = kp * (target_pos - joint_pos) - kd * joint_vel
    v_lim = corner_velocity(tau_s, tau_c, w0)
    vel = torch.maximum(torch.minimum(joint_vel, v_lim), -v_lim)
    upper = torch.minimum(tau_s * (1.0 - vel / w0), tau_c)
    lower = torch.maximum(tau_s * (-1.0 - vel / w0), -tau_c)
    return torch.maximum(torch.minimum(tau_pd, upper), lower)
