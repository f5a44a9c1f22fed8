"""The robot's departures from its model, drawn per env: :class:`RobotVariationCfg` made concrete.

The physics part (gains, torque limits, friction, masses, CoM, ball) becomes a
:class:`~throwlab.sim.PhysicsVariation` that the simulator writes into its model; the latencies
become whole physics steps; the sensor errors (IMU tilt, encoder offsets) are applied by the env to
the policy's readings. Every draw comes from the variation's own generator, so the targets and the
paper's randomisation are the same with and without a variation.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import torch

from throwlab.sim import PhysicsVariation
from throwlab.tasks.throw.cfg import RobotVariationCfg

VARIATION_SEED_OFFSET = 0x5EED_0F_40B07
"""The variation's generator is seeded with the env's seed plus this (its own stream)."""


@dataclass(frozen=True)
class EnvVariation:
    """One draw of :class:`RobotVariationCfg` for N envs."""

    physics: PhysicsVariation
    obs_latency_steps: torch.Tensor
    """(N,) long: sensor latency in physics steps."""
    action_latency_steps: torch.Tensor
    """(N,) long: actuation latency in physics steps."""
    imu_rotation: torch.Tensor | None
    """(N, 3, 3) rotation from the base frame to the misaligned IMU's (None: aligned)."""
    imu_roll_error_rad: torch.Tensor | None
    """(N,) the roll the misaligned IMU adds to the base's (None: aligned)."""
    encoder_offset_rad: torch.Tensor | None
    """(N, J) offset of each joint encoder's reading (rad; None: none)."""


def _uniform(n: int, lo_hi: tuple[float, float], g: torch.Generator, *shape: int) -> torch.Tensor:
    lo, hi = (float(x) for x in lo_hi)
    return lo + (hi - lo) * torch.rand((n, *shape), generator=g, dtype=torch.float64)


def _signs(n: int, g: torch.Generator, *shape: int) -> torch.Tensor:
    return torch.where(torch.rand((n, *shape), generator=g) < 0.5, -1.0, 1.0).to(torch.float64)


def longest_latency_s(latency_range_s: tuple[float, float], physics_dt_s: float) -> float:
    """The longest latency (s) a range draws: its high end in whole physics steps, rounded as
    the draws are."""
    return float(torch.round(torch.tensor(float(latency_range_s[1]) / physics_dt_s))) * physics_dt_s


def axis_angle_matrix(axis: torch.Tensor, angle_rad: torch.Tensor) -> torch.Tensor:
    """(N, 3, 3) rotations by ``angle_rad`` (N,) about unit ``axis`` (N, 3) (Rodrigues:
    R = I + sin α K + (1 − cos α) K², K the cross-product matrix of the axis)."""
    x, y, z = axis.unbind(-1)
    zero = torch.zeros_like(x)
    k = torch.stack((zero, -z, y, z, zero, -x, -y, x, zero), dim=-1).reshape(-1, 3, 3)
    s, c = torch.sin(angle_rad)[:, None, None], torch.cos(angle_rad)[:, None, None]
    eye = torch.eye(3, dtype=axis.dtype).expand_as(k)
    return eye + s * k + (1 - c) * (k @ k)


def draw(
    cfg: RobotVariationCfg, num_envs: int, num_joints: int, physics_dt_s: float, seed: int, spread: float = 1.0
) -> EnvVariation:
    """One draw per env of every field of ``cfg`` (the fields in declaration order, so that a
    field's draw does not depend on the others' values).

    ``spread`` ∈ [0, 1] moves every env's robot along the line from its model to its draw:
    value = nominal + spread · (drawn − nominal) for each field (a latency then rounded to whole
    physics steps; the IMU turned about the same axis by spread × its tilt). The draws themselves
    do not depend on it, so spread 0 is the model, 1 the full draw, and each env keeps its
    direction in between (a range curriculum, :attr:`throwlab.train.TrainCfg.variation_ramp_iterations`).
    """
    if not (math.isfinite(spread) and 0.0 <= spread <= 1.0):
        raise ValueError(f"the variation's spread must be in [0, 1], got {spread}")
    g = torch.Generator().manual_seed(seed + VARIATION_SEED_OFFSET)
    n = num_envs

    def factor(lo_hi: tuple[float, float]) -> torch.Tensor:
        drawn = _uniform(n, lo_hi, g)
        return drawn if spread == 1.0 else 1.0 + spread * (drawn - 1.0)

    def steps(lo_hi: tuple[float, float]) -> torch.Tensor:
        return torch.round(spread * _uniform(n, lo_hi, g) / physics_dt_s).to(torch.long)

    obs_latency = steps(cfg.obs_latency_s)
    action_latency = steps(cfg.action_latency_s)
    physics = PhysicsVariation(
        kp_scale=factor(cfg.kp_scale),
        kd_scale=factor(cfg.kd_scale),
        torque_scale=factor(cfg.torque_scale),
        friction_scale=factor(cfg.friction_scale),
        link_mass_scale=factor(cfg.link_mass_scale),
        base_com_offset_m=spread * _uniform(n, cfg.base_com_offset_m, g, 3) * _signs(n, g, 3),
        ball_mass_scale=factor(cfg.ball_mass_scale),
        ball_radius_scale=factor(cfg.ball_radius_scale),
    )
    tilt = spread * _uniform(n, cfg.imu_tilt_rad, g)
    heading = 2 * math.pi * torch.rand(n, generator=g, dtype=torch.float64)
    axis = torch.stack((torch.cos(heading), torch.sin(heading), torch.zeros_like(heading)), dim=-1)
    encoder = spread * _uniform(n, cfg.encoder_offset_rad, g, num_joints) * _signs(n, g, num_joints)
    tilted = cfg.imu_tilt_rad != (0.0, 0.0)
    if cfg.nominal_share > 0:
        # Drawn last, so that every range's draws are the same with and without it.
        model = torch.rand(n, generator=g) < cfg.nominal_share
        nominal = PhysicsVariation.nominal(n)
        physics = PhysicsVariation(
            **{
                f.name: torch.where(
                    model.reshape(-1, *[1] * (getattr(physics, f.name).dim() - 1)),
                    getattr(nominal, f.name),
                    getattr(physics, f.name),
                )
                for f in dataclasses.fields(PhysicsVariation)
            }
        )
        obs_latency, action_latency = obs_latency.masked_fill(model, 0), action_latency.masked_fill(model, 0)
        tilt, encoder = tilt.masked_fill(model, 0.0), encoder.masked_fill(model[:, None], 0.0)
    return EnvVariation(
        physics=physics,
        obs_latency_steps=obs_latency,
        action_latency_steps=action_latency,
        imu_rotation=axis_angle_matrix(axis, -tilt) if tilted else None,
        imu_roll_error_rad=tilt * axis[:, 0] if tilted else None,
        encoder_offset_rad=encoder if cfg.encoder_offset_rad != (0.0, 0.0) else None,
    )


def physics_is_nominal(cfg: RobotVariationCfg) -> bool:
    """No field of ``cfg`` that the simulator's model holds departs from the model."""
    nominal = RobotVariationCfg()
    return all(getattr(cfg, f) == getattr(nominal, f) for f in PHYSICS_CFG_FIELDS)


PHYSICS_CFG_FIELDS = tuple(f.name for f in dataclasses.fields(PhysicsVariation))
"""The :class:`RobotVariationCfg` fields the simulator writes (those of :class:`PhysicsVariation`)."""
