"""Evaluations over grids: throws at a grid of throwing angles (the heat maps), and the policy
under each domain-randomisation term alone (where the error comes from)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import torch

from throwlab.evaluate import EvalResult, evaluate_episodes, evaluate_policy
from throwlab.policies import Policy


def angle_grid_commands(n_phi: int, n_theta: int, throws: int, r_m: float) -> torch.Tensor:
    """(n_φ · n_θ · throws, 3) targets (θ̃, φ rad, r m) on the centres of an n_φ × n_θ grid:
    φ_i = (i + ½)·2π/n_φ, θ̃_j = (j + ½)/n_θ, each repeated ``throws`` times, all at radius r."""
    if min(n_phi, n_theta, throws) < 1 or not r_m > 0:
        raise ValueError(f"angle grid needs >= 1 bin and throw and r > 0; got {n_phi}×{n_theta}, {throws}, {r_m}")
    phi = (torch.arange(n_phi) + 0.5) * (2 * math.pi / n_phi)
    theta = (torch.arange(n_theta) + 0.5) / n_theta
    grid = torch.cartesian_prod(phi, theta).repeat_interleave(throws, dim=0)
    r = torch.full((grid.shape[0], 1), float(r_m))
    return torch.cat((grid[:, 1:2], grid[:, 0:1], r), dim=1)


def angle_heatmap(
    policy: Policy, *, r_m: float, bins: tuple[int, int] = (12, 4), throws: int = 3, seed: int = 10_000
) -> dict[str, Any]:
    """Mean E (m) per (φ, θ̃) bin of :func:`angle_grid_commands`, randomisation on, mean actions.
    A throw that never happens counts as missing by the whole distance r."""
    n_phi, n_theta = bins
    rec = evaluate_episodes(policy, commands=angle_grid_commands(n_phi, n_theta, throws, r_m), seed=seed)
    e = rec.throw_error_m.reshape(n_phi, n_theta, throws)
    e = torch.where(torch.isnan(e), torch.tensor(float(r_m)), e).mean(dim=2)
    return {
        "robot": policy.env_cfg.robot,
        "actuator_model": policy.env_cfg.resolved_actuator_model,
        "home_targets": policy.env_cfg.robot_spec.home_targets,
        "body_mode": policy.env_cfg.body_mode,
        "r_m": float(r_m),
        "bins": [n_phi, n_theta],
        "throws_per_bin": throws,
        "seed": seed,
        "mean_error_m": e.tolist(),
    }


JITTER = "release_delay_jitter_s"
"""The randomisation sweep's name for the jitter of the hand's opening delay (``ThrowTiming``'s field)."""


def randomization_sweep(
    policy: Policy,
    *,
    num_episodes: int = 300,
    seed: int = 10_000,
    target_r_range_m: tuple[float, float] | None = None,
    release_delay_s: float | None = None,
) -> list[tuple[str, EvalResult]]:
    """Where a policy's error comes from: mean-action evaluations with every randomisation term of
    the policy's config on, then each term alone (the terms the config leaves at 0 skipped), then
    none (the same target seed every time). The jitter of the hand's opening delay, drawn with the
    randomisation, is one of its terms (``release_delay_jitter_s``, from the config's timing)."""
    dr, timing = policy.env_cfg.domain_randomization, policy.env_cfg.timing
    terms = [f.name for f in dataclasses.fields(dr) if f.name != "enabled" and getattr(dr, f.name) != 0]
    terms += [JITTER] if timing.release_delay_jitter_s else []
    out = []
    for label, kept in [("all terms", terms), *((name, [name]) for name in terms), ("none", [])]:
        zeroed = {o: 0.0 for o in terms if o not in kept and o != JITTER}
        cfg = dataclasses.replace(
            policy.env_cfg,
            domain_randomization=dataclasses.replace(dr, enabled=True, **zeroed),
            timing=timing if JITTER in kept else timing.without_jitter(),
        )
        r = evaluate_policy(
            dataclasses.replace(policy, env_cfg=cfg),
            num_episodes=num_episodes,
            seed=seed,
            target_r_range_m=target_r_range_m,
            release_delay_s=release_delay_s,
        )
        out.append((label, r))
    return out
