"""The paper's adaptive curriculum (§III-F) as a pure update rule over a small, logged state.

Every iteration the trainer measures accuracy (mean r_throw per ended episode) and stability
(share of ended episodes with r_stab = 1) and calls :func:`update`. When both reach their
thresholds the curriculum *advances* one step:

- ``general`` (both robots): the sampled distance range widens linearly from ``start_range_m``
  ([1, 3] m) to ``final_range_m`` ([1, max]) in 1 % steps of the level.
- ``quadruped_distance``: the target stays at the maximum; the body-action scale rises by 2 %
  (full-body mode) and the stability wait by 0.02 s (to 2 s).
- ``humanoid_distance``: the target distance rises from ``start_range_m`` (4 m) to the maximum
  in 1 % steps of the range.

If a knob has not reached its final value, it is ramped there linearly over the last
``final_ramp_iterations`` (100) iterations. Independently of progress, the privileged
displacement observation is faded to noise over ``privileged_fade_iterations`` (100).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any, Literal

from throwlab.config_check import check_r_range, check_unit_interval, check_wait

CurriculumKind = Literal["general", "quadruped_distance", "humanoid_distance", "none"]


@dataclass(frozen=True, kw_only=True)
class Difficulty:
    """The knobs the curriculum turns between iterations, in one type: what ``ThrowEnv`` runs at
    (:meth:`~throwlab.tasks.throw.ThrowEnv.set_difficulty`), what :func:`difficulty` returns, what
    a policy file records it was trained to and an export's contract carries (as :meth:`to_dict`)."""

    target_r_range_m: tuple[float, float]
    """Range (m) new targets' distance is sampled from."""
    body_action_scale: float
    """Factor in [0, 1] on body actions (0 in arm-only mode)."""
    stability_wait_s: float
    """Time (s) after release the robot must stay up for r_stab, in [0, 2]."""
    privileged_noise_blend: float
    """Share in [0, 1] of envs whose displacement observation is replaced by noise."""

    def __post_init__(self) -> None:
        lo, hi = self.target_r_range_m
        object.__setattr__(self, "target_r_range_m", (float(lo), float(hi)))
        for name in ("body_action_scale", "stability_wait_s", "privileged_noise_blend"):
            object.__setattr__(self, name, float(getattr(self, name)))
        check_r_range(self.target_r_range_m)
        check_unit_interval("body_action_scale", self.body_action_scale)
        check_wait(self.stability_wait_s)
        check_unit_interval("privileged_noise_blend", self.privileged_noise_blend)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready (policy files, checkpoints, exports): the range as a list."""
        return {
            "target_r_range_m": list(self.target_r_range_m),
            "body_action_scale": self.body_action_scale,
            "stability_wait_s": self.stability_wait_s,
            "privileged_noise_blend": self.privileged_noise_blend,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Difficulty:
        """From :meth:`to_dict`'s form, or a one-line error naming what is missing or wrong."""
        names = [f.name for f in dataclasses.fields(cls)]
        if not isinstance(data, dict) or sorted(data) != sorted(names):
            got = sorted(data) if isinstance(data, dict) else type(data).__name__
            raise ValueError(f"a difficulty needs exactly {', '.join(names)}; got {got}")
        try:
            return cls(**{n: tuple(data[n]) if n == "target_r_range_m" else data[n] for n in names})
        except (TypeError, ValueError) as err:
            raise ValueError(f"invalid difficulty {data}: {err}") from None


@dataclass(frozen=True, kw_only=True)
class CurriculumCfg:
    kind: CurriculumKind = "quadruped_distance"
    """Which of the paper's schedules (``none``: the env's initial difficulty throughout)."""
    accuracy_threshold: float = 0.51
    """Advance only if mean r_throw per episode ≥ this (paper's top tuning trial: 0.51)."""
    stability_threshold: float = 0.22
    """... and the share of stable episodes ≥ this (top trial: 0.22)."""
    start_range_m: tuple[float, float] = (1.0, 3.0)
    """Target-distance range (m) at level 0 (general [1, 3]; humanoid distance [4, 4])."""
    final_range_m: tuple[float, float] = (1.0, 8.0)
    """Target-distance range (m) at level 1."""
    level_step: float = 0.01
    """Level gained per advance (1 % of the distance range)."""
    body_scale_step: float = 0.02
    """quadruped_distance, full body: body-action scale gained per advance."""
    wait_step_s: float = 0.02
    """quadruped_distance: stability wait gained per advance (s)."""
    final_wait_s: float = 2.0
    """quadruped_distance: final stability wait (s)."""
    fixed_wait_s: float = 1.0
    """Stability wait (s) of the other schedules, constant."""
    ramp_body_scale: bool = True
    """quadruped_distance: ramp the body-action scale (False in arm-only mode: it stays 0)."""
    final_ramp_iterations: int = 100
    """Knobs short of their final value are ramped there over this many final iterations."""
    privileged_fade_start_iteration: int = 0
    """Iteration at which the privileged displacement observation starts fading to noise."""
    privileged_fade_iterations: int = 100
    """Iterations over which it fades (blend 0 → 1)."""

    def __post_init__(self) -> None:
        if self.kind not in ("general", "quadruped_distance", "humanoid_distance", "none"):
            raise ValueError(f"unknown curriculum kind {self.kind!r}")
        for name in ("accuracy_threshold", "stability_threshold"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must lie in [0, 1], got {getattr(self, name)}")
        for rng in (self.start_range_m, self.final_range_m):
            if not 0.0 < rng[0] <= rng[1]:
                raise ValueError(f"curriculum ranges must satisfy 0 < low <= high (m), got {rng}")
        for name in ("level_step", "body_scale_step", "wait_step_s"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must lie in (0, 1], got {getattr(self, name)}")
        if not 0.0 <= self.final_wait_s <= 2.0 or not 0.0 <= self.fixed_wait_s <= 2.0:
            raise ValueError("stability waits must lie in [0, 2] s")
        if self.final_ramp_iterations < 0 or self.privileged_fade_iterations < 0:
            raise ValueError("iteration counts must be >= 0")


@dataclass(frozen=True, kw_only=True)
class CurriculumState:
    """Where the curriculum stands; logged every iteration and saved in checkpoints."""

    level: float = 0.0
    """Distance progress in [0, 1] (general / humanoid_distance)."""
    body_action_scale: float = 0.0
    """quadruped_distance full body: body-action scale in [0, 1] (1 for the other schedules)."""
    stability_wait_s: float = 0.0
    """Current stability wait (s)."""
    privileged_noise_blend: float = 0.0
    """Current blend of the privileged observation towards noise."""
    advances: int = 0
    """Iterations at which both thresholds were met."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> CurriculumState:
        return cls(**data)


def initial_state(cfg: CurriculumCfg) -> CurriculumState:
    if cfg.kind == "quadruped_distance":
        return CurriculumState(body_action_scale=0.0, stability_wait_s=0.0)
    if cfg.kind == "none":
        return CurriculumState(level=1.0, body_action_scale=1.0, stability_wait_s=cfg.fixed_wait_s)
    return CurriculumState(body_action_scale=1.0, stability_wait_s=cfg.fixed_wait_s)


def final_state(cfg: CurriculumCfg) -> CurriculumState:
    """Where the curriculum ends: the full distance range and body actions, the final stability
    wait, the privileged observation fully faded (where a fine-tuned run starts and stays)."""
    if cfg.kind == "quadruped_distance":
        return CurriculumState(
            level=1.0, body_action_scale=1.0, stability_wait_s=cfg.final_wait_s, privileged_noise_blend=1.0
        )
    return dataclasses.replace(initial_state(cfg), level=1.0, privileged_noise_blend=1.0)


def _step_up(value: float, step: float, final: float) -> float:
    # Rounded to the step grid so that 50 advances of 0.02 land exactly on 1.0.
    return min(final, round((value + step) / step) * step)


def update(
    state: CurriculumState,
    cfg: CurriculumCfg,
    *,
    accuracy: float,
    stability: float,
    iteration: int,
    max_iterations: int,
) -> CurriculumState:
    """The state for the next iteration, after measuring ``accuracy`` and ``stability`` at ``iteration``
    (0-based) of a run of ``max_iterations``."""
    if cfg.kind == "none":
        return state
    fade = cfg.privileged_fade_iterations
    done = iteration + 1 - cfg.privileged_fade_start_iteration
    blend = 1.0 if fade == 0 else min(1.0, max(0.0, done / fade))
    level, body, wait, advances = state.level, state.body_action_scale, state.stability_wait_s, state.advances
    met = math.isfinite(accuracy) and accuracy >= cfg.accuracy_threshold and stability >= cfg.stability_threshold
    if met:
        advances += 1
        if cfg.kind == "quadruped_distance":
            if cfg.ramp_body_scale:
                body = _step_up(body, cfg.body_scale_step, 1.0)
            wait = _step_up(wait, cfg.wait_step_s, cfg.final_wait_s)
        else:
            level = _step_up(level, cfg.level_step, 1.0)
    # Final ramp: over the last R iterations every knob moves linearly to its final value.
    remaining = max_iterations - (iteration + 1)
    if cfg.final_ramp_iterations > 0 and remaining < cfg.final_ramp_iterations:
        share = 1.0 / (remaining + 1)  # this iteration's share of what is left

        def ramp(x: float, final: float) -> float:
            return max(x, x + (final - x) * share)

        if cfg.kind == "quadruped_distance":
            body = ramp(body, 1.0) if cfg.ramp_body_scale else body
            wait = ramp(wait, cfg.final_wait_s)
        else:
            level = ramp(level, 1.0)
    return CurriculumState(
        level=level, body_action_scale=body, stability_wait_s=wait, privileged_noise_blend=blend, advances=advances
    )


def target_range_m(state: CurriculumState, cfg: CurriculumCfg) -> tuple[float, float]:
    """The sampled distance range (m) at this state."""
    if cfg.kind == "quadruped_distance":
        return (cfg.final_range_m[1], cfg.final_range_m[1])
    lo = cfg.start_range_m[0] + state.level * (cfg.final_range_m[0] - cfg.start_range_m[0])
    hi = cfg.start_range_m[1] + state.level * (cfg.final_range_m[1] - cfg.start_range_m[1])
    return (lo, max(lo, hi))


def difficulty(state: CurriculumState, cfg: CurriculumCfg, *, full_body: bool) -> Difficulty:
    """The env's difficulty at ``state`` (for :meth:`throwlab.tasks.throw.ThrowEnv.set_difficulty`)."""
    return Difficulty(
        target_r_range_m=target_range_m(state, cfg),
        body_action_scale=state.body_action_scale if full_body else 0.0,
        stability_wait_s=min(2.0, state.stability_wait_s),
        privileged_noise_blend=state.privileged_noise_blend,
    )
