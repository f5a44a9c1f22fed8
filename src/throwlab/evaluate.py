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


@dataclasses.dataclass(frozen=True)
class EpisodeRecords:
    """Per-episode outcome of an evaluation, in env order."""

    command: torch.Tensor
    """(n, 3) (θ̃, φ rad, r m) of each episode's target."""
    throw_error_m: torch.Tensor
    """(n,) E (m); NaN where the ball was never thrown."""
    release_speed_mps: torch.Tensor
    stable: torch.Tensor
    fell: torch.Tensor
    target_r_range_m: tuple[float, float]
    stability_wait_s: float


@torch.inference_mode()
def displacement_distribution(
    policy: Policy, *, num_envs: int = 64, seed: int = 30_000, num_samples: int = 512
) -> torch.Tensor:
    """(num_samples,) quantiles of the true displacement E (m) over the policy's own episodes.

    A rollout of ``num_envs`` envs (domain randomisation on, the policy's final difficulty) for one
    time limit, envs restarting as their episodes end, so the samples span every phase of an
    episode as the training batch (whose envs are out of step) does. Evaluation, play and export
    draw the displacement observation's noise from these samples. Cached on the policy.
    """
    cached = getattr(policy, "_displacement_samples", None)
    if cached is not None:
        return cached
    cfg = dataclasses.replace(policy.env_cfg, num_envs=num_envs, seed=seed)
    env = ThrowEnv(cfg)
    env.set_difficulty(**policy.difficulty)
    obs = env.reset()
    policy.reset()
    col = env.layouts["critic"].term("displacement_if_released").start
    values = []
    for _ in range(env.max_episode_length):
        values.append(obs["critic"][:, col].clone())
        obs, _, dones, _ = env.step(policy(obs))
        policy.reset(dones)
    samples = torch.quantile(torch.cat(values).double(), torch.linspace(0, 1, num_samples, dtype=torch.float64))
    policy._displacement_samples = samples.float()
    return policy._displacement_samples


@torch.inference_mode()
def evaluate_episodes(
    policy: Policy,
    *,
    num_episodes: int = 1000,
    seed: int = 10_000,
    domain_randomization: bool = True,
    target_r_range_m: tuple[float, float] | None = None,
    stability_wait_s: float | None = None,
) -> EpisodeRecords:
    """Run ``num_episodes`` envs for one episode each on targets the training never drew (own seed).

    Difficulty is the policy's final training difficulty unless overridden. Domain randomisation
    as in training by default.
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
    if env.difficulty.privileged_noise_blend > 0:
        env.set_displacement_pool(displacement_distribution(policy))
    # Targets of the first episodes were drawn at construction, before the difficulty: redraw.
    obs = env.reset()
    policy.reset()
    command = env.state.command.clone()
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
    return EpisodeRecords(
        command=command,
        throw_error_m=error,
        release_speed_mps=speed,
        stable=stable,
        fell=fell,
        target_r_range_m=tuple(env.difficulty.target_r_range_m),
        stability_wait_s=env.difficulty.stability_wait_s,
    )


def evaluate_policy(
    policy: Policy,
    *,
    num_episodes: int = 1000,
    seed: int = 10_000,
    domain_randomization: bool = True,
    target_r_range_m: tuple[float, float] | None = None,
    stability_wait_s: float | None = None,
) -> EvalResult:
    """Summary of :func:`evaluate_episodes`: a throw that never happens counts as unstable and has no error."""
    rec = evaluate_episodes(
        policy,
        num_episodes=num_episodes,
        seed=seed,
        domain_randomization=domain_randomization,
        target_r_range_m=target_r_range_m,
        stability_wait_s=stability_wait_s,
    )
    error, speed = rec.throw_error_m, rec.release_speed_mps
    thrown = ~torch.isnan(error)
    e = error[thrown].double()
    return EvalResult(
        episodes=num_episodes,
        throws=int(thrown.sum()),
        mean_throw_error_m=float(e.mean()) if e.numel() else math.nan,
        std_throw_error_m=float(e.std()) if e.numel() > 1 else math.nan,
        median_throw_error_m=float(e.median()) if e.numel() else math.nan,
        stability_rate=float(rec.stable.float().mean()),
        fall_rate=float(rec.fell.float().mean()),
        mean_release_speed_mps=float(speed[thrown].double().mean()) if e.numel() else math.nan,
        target_r_range_m=rec.target_r_range_m,
        stability_wait_s=rec.stability_wait_s,
        domain_randomization=domain_randomization,
        seed=seed,
    )
