"""Evaluation of a policy on held-out targets: one episode per env, deterministic actions."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import torch

from throwlab.policies import Policy
from throwlab.tasks.throw import ThrowEnv, ThrowEnvCfg


@dataclasses.dataclass(frozen=True)
class EvalResult:
    episodes: int
    throws: int
    mean_throw_error_m: float
    std_throw_error_m: float
    median_throw_error_m: float
    stability_rate: float
    fall_rate: float
    mean_release_speed_mps: float
    target_r_range_m: tuple[float, float]
    stability_wait_s: float
    domain_randomization: bool
    seed: int

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def report(self) -> str:
        return (
            f"{self.episodes} episodes (targets r in [{self.target_r_range_m[0]:g}, {self.target_r_range_m[1]:g}] m, "
            f"wait {self.stability_wait_s:g} s, DR {'on' if self.domain_randomization else 'off'}, seed {self.seed}): "
            f"throw error {self.mean_throw_error_m:.3f} ± {self.std_throw_error_m:.3f} m "
            f"(median {self.median_throw_error_m:.3f}), stable {100 * self.stability_rate:.1f} %, "
            f"fell {100 * self.fall_rate:.1f} %, {self.throws} thrown"
        )


@torch.inference_mode()
def evaluate_policy(
    policy: Policy,
    *,
    num_episodes: int = 1000,
    seed: int = 10_000,
    domain_randomization: bool = True,
    target_r_range_m: tuple[float, float] | None = None,
    stability_wait_s: float | None = None,
) -> EvalResult:
    """Run ``num_episodes`` envs for one episode each on targets the training never drew (own seed).

    Difficulty is the policy's final training difficulty unless overridden; a throw that never
    happens counts as unstable and has no error. Domain randomisation as in training by default.
    """
    if num_episodes < 1:
        raise ValueError("num_episodes must be >= 1")
    base = policy.env_cfg
    cfg: ThrowEnvCfg = dataclasses.replace(
        base,
        num_envs=num_episodes,
        seed=seed,
        domain_randomization=dataclasses.replace(base.domain_randomization, enabled=domain_randomization),
    )
    env = ThrowEnv(cfg)
    knobs = dict(policy.difficulty)
    if target_r_range_m is not None:
        knobs["target_r_range_m"] = target_r_range_m
    if stability_wait_s is not None:
        knobs["stability_wait_s"] = stability_wait_s
    env.set_difficulty(**knobs)
    # Targets of the first episodes were drawn at construction, before the difficulty: redraw.
    obs = env.reset()
    n = num_episodes
    active = torch.ones(n, dtype=torch.bool)
    error = torch.full((n,), math.nan)
    speed = torch.full((n,), math.nan)
    stable = torch.zeros(n, dtype=torch.bool)
    fell = torch.zeros(n, dtype=torch.bool)
    for _ in range(env.max_episode_length + 1):
        obs, _, dones, _ = env.step(policy(obs))
        policy.reset(dones)
        out = env.last_outcomes
        first = out.ended & active
        error = torch.where(first & out.thrown, out.throw_error_m, error)
        speed = torch.where(first & out.thrown, out.release_speed_mps, speed)
        stable |= first & out.stable
        fell |= first & out.fell
        active &= ~first
        if not bool(active.any()):
            break
    thrown = ~torch.isnan(error)
    e = error[thrown].double()
    return EvalResult(
        episodes=n,
        throws=int(thrown.sum()),
        mean_throw_error_m=float(e.mean()) if e.numel() else math.nan,
        std_throw_error_m=float(e.std()) if e.numel() > 1 else math.nan,
        median_throw_error_m=float(e.median()) if e.numel() else math.nan,
        stability_rate=float(stable.float().mean()),
        fall_rate=float(fell.float().mean()),
        mean_release_speed_mps=float(speed[thrown].double().mean()) if e.numel() else math.nan,
        target_r_range_m=tuple(env.difficulty.target_r_range_m),
        stability_wait_s=env.difficulty.stability_wait_s,
        domain_randomization=domain_randomization,
        seed=seed,
    )
