"""The statistics of an evaluation: each episode's outcome (:class:`EpisodeRecords`, its motion
:class:`EpisodeMotion`) and what they add up to (:class:`EvalResult`, :func:`summarize_episodes`):
E over the throws and over every target, stability, failure reasons, the miss along and across the
throw, per distance and direction bin. :mod:`throwlab.evaluate` runs the episodes."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import torch

from throwlab.deploy import SafetyCfg

_JOINT_MARGIN_RAD = SafetyCfg().joint_limit_margin_rad
"""The deploy runtime's joint-range margin, against which evaluation counts overshoots."""

FAILURE_REASONS = (
    "fell_before_release",
    "fell_after_release",
    "joint_range",
    "no_release",
    "released_not_scored",
    "time_limit",
    "diverged",
)


DISTANCE_BINS = 5
"""Equal-width target-distance bins of :attr:`EvalResult.by_distance`."""

DIRECTION_BINS = 8
"""Equal-width bins of the target's azimuth φ (45° each, from straight ahead, counter-clockwise)
of :attr:`EvalResult.by_direction`."""


def _bin_rows(rec: EpisodeRecords, index: torch.Tensor, n_bins: int) -> list[dict[str, float]]:
    """Per bin of ``index`` (N,): episodes, mean E, mean miss along and across the throw, mean
    release speed (NaN where nothing was thrown)."""
    rows = []
    for k in range(n_bins):
        sel = index == k
        miss = rec.miss_m[sel] if rec.miss_m is not None else None
        rows.append(
            {
                "episodes": int(sel.sum()),
                "mean_throw_error_m": _stats(rec.throw_error_m[sel])[0],
                "mean_miss_long_m": _stats(miss[:, 0])[0] if miss is not None else math.nan,
                "mean_miss_left_m": _stats(miss[:, 1])[0] if miss is not None else math.nan,
                "mean_release_speed_mps": _stats(rec.release_speed_mps[sel])[0],
            }
        )
    return rows


def _by_distance(rec: EpisodeRecords) -> tuple[dict[str, float], ...]:
    """Per bin of the target distance r (the last bin closed): episodes, mean E, mean miss along
    and across the throw, mean release speed."""
    lo, hi = rec.target_r_range_m
    if not hi > lo:
        return ()
    r = rec.command[:, 2].double()
    edges = torch.linspace(lo, hi, DISTANCE_BINS + 1, dtype=torch.float64)
    index = torch.clamp(torch.bucketize(r, edges, right=True) - 1, 0, DISTANCE_BINS - 1)
    rows = _bin_rows(rec, index, DISTANCE_BINS)
    return tuple({"r_low_m": float(edges[k]), "r_high_m": float(edges[k + 1]), **row} for k, row in enumerate(rows))


def _by_direction(rec: EpisodeRecords) -> tuple[dict[str, float], ...]:
    """Per 45° bin of the target's azimuth φ: episodes, mean E, mean miss along and across the
    throw (a bias that changes sign with the side is an aim the policy has not learnt), mean
    release speed. None where every target has one azimuth (the distance task)."""
    phi = torch.remainder(rec.command[:, 1].double(), 2 * math.pi)
    if not float(phi.max() - phi.min()) > 1e-6:
        return ()
    width = 2 * math.pi / DIRECTION_BINS
    index = torch.clamp((phi / width).floor().long(), 0, DIRECTION_BINS - 1)
    rows = _bin_rows(rec, index, DIRECTION_BINS)
    return tuple(
        {"phi_low_deg": math.degrees(k * width), "phi_high_deg": math.degrees((k + 1) * width), **row}
        for k, row in enumerate(rows)
    )


def _stats(values: torch.Tensor) -> tuple[float, float, float]:
    """(mean, std, median) of the finite entries; NaN where there are none (std: fewer than 2)."""
    v = values[~torch.isnan(values)].double()
    if v.numel() == 0:
        return math.nan, math.nan, math.nan
    return float(v.mean()), float(v.std()) if v.numel() > 1 else math.nan, float(v.median())


@dataclasses.dataclass(frozen=True)
class EvalResult:
    episodes: int
    throws: int
    mean_throw_error_m: float
    """E as the reward predicts it (projectile equations once the ball is 25 cm from the hand)."""
    std_throw_error_m: float
    median_throw_error_m: float
    stability_rate: float
    """Share of episodes with r_stab = 1 (thrown, waited, did not fall)."""
    fall_rate: float
    mean_release_speed_mps: float
    target_r_range_m: tuple[float, float]
    stability_wait_s: float
    domain_randomization: bool
    seed: int
    sample_actions: bool = False
    """Actions sampled from the policy's Gaussian (the paper's stability protocol) or its mean."""
    mean_simulated_error_m: float = math.nan
    """E measured along the simulated flight (closest approach of the ball's path to the target)."""
    std_simulated_error_m: float = math.nan
    median_simulated_error_m: float = math.nan
    mean_abs_predicted_minus_simulated_m: float = math.nan
    max_abs_predicted_minus_simulated_m: float = math.nan
    flights_truncated: int = 0
    """Throws whose episode ended before the ball landed (their flight completed in closed form)."""
    failures: dict[str, int] = dataclasses.field(default_factory=dict)
    """Unstable episodes by reason (:data:`FAILURE_REASONS`)."""
    accuracy: float = math.nan
    """Mean r_throw = 1 − min(E/r, 1) per episode (0 where not thrown): the curriculum's and the
    tuning objective's accuracy."""
    std_release_speed_mps: float = math.nan
    mean_miss_long_m: float = math.nan
    """Where the drag-free flight passes closest to the target, along the throw (positive: beyond
    the target; see :func:`throwlab.ballistics.miss_components`): the mean is the bias, the std the
    spread."""
    std_miss_long_m: float = math.nan
    mean_miss_left_m: float = math.nan
    """The same, across the throw (positive: to the left)."""
    std_miss_left_m: float = math.nan
    mean_release_command_s: float = math.nan
    """When the policy commanded the release (s after the episode's start; the ball leaves
    ``release_delay_s`` later): a throw's wind-up time, over the episodes that commanded one."""
    median_release_command_s: float = math.nan
    by_distance: tuple[dict[str, float], ...] = ()
    """E by target distance: the range split into :data:`DISTANCE_BINS` equal bins (none for a
    single distance), each ``{r_low_m, r_high_m, episodes, mean_throw_error_m, mean_miss_long_m,
    mean_miss_left_m, mean_release_speed_mps}`` (NaN where nothing was thrown)."""
    by_direction: tuple[dict[str, float], ...] = ()
    """E by the target's azimuth φ in :data:`DIRECTION_BINS` bins (none where every target has
    one azimuth), each ``{phi_low_deg, phi_high_deg, episodes, mean_throw_error_m,
    mean_miss_long_m, mean_miss_left_m, mean_release_speed_mps}``."""
    actuator_model: str = ""
    """The actuator model simulated (the policy's own unless overridden, see
    :func:`throwlab.policies.on_actuator_model`)."""
    home_targets: str = ""
    """How the robot held its home pose (the policy's: ``pose`` | ``standing``)."""
    release_delay_s: float = math.nan
    """The hand's opening delay (s) simulated: the ball left the hand this long after the release
    command (the policy's own unless overridden)."""
    release_delay_jitter_s: float = 0.0
    """The randomisation's offset of that delay per episode, ± whole control steps (s; the
    policy's own with randomisation on, 0 with ``release_delay_s`` given)."""
    max_joint_overshoot_rad: float = math.nan
    """The furthest (rad) any body or arm joint went beyond its range, over all episodes (MuJoCo's
    joint limits are soft; a real arm meets its end stop)."""
    thrown_rate: float = math.nan
    """Share of the targets thrown at (a throw scored)."""
    mean_target_error_m: float = math.nan
    """E over every target: a thrown target's E as predicted, a target not thrown counted as a
    miss by the ball's distance from it when its episode ended (:attr:`EpisodeRecords.unthrown_miss_m`);
    ``mean_throw_error_m`` averages the throws alone. Episodes that never ended (diverged) count in neither."""
    std_target_error_m: float = math.nan
    joint_overshoot_rate: float = math.nan
    """Share of episodes in which a body or arm joint went further beyond its range than the deploy
    runtime's margin (``SafetyCfg.joint_limit_margin_rad``): on a robot the runtime would have
    held the home pose there."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def _delay_text(self) -> str:
        if not math.isfinite(self.release_delay_s):
            return ""
        jitter = f" ± {self.release_delay_jitter_s:g}" if self.release_delay_jitter_s else ""
        return f", hand opens {self.release_delay_s:g}{jitter} s after the command"

    def _every_target_text(self) -> str:
        if self.throws == self.episodes or not math.isfinite(self.mean_target_error_m):
            return ""
        return f" (E over every target, a target not thrown a miss: {self.mean_target_error_m:.3f} m)"

    def report(self) -> str:
        return (
            f"{self.episodes} episodes (targets r in [{self.target_r_range_m[0]:g}, {self.target_r_range_m[1]:g}] m, "
            f"wait {self.stability_wait_s:g} s, DR {'on' if self.domain_randomization else 'off'}, "
            f"{'sampled' if self.sample_actions else 'mean'} actions, seed {self.seed}"
            f"{f', actuators {self.actuator_model}' if self.actuator_model else ''}"
            f"{self._delay_text()}): "
            f"throw error {self.mean_throw_error_m:.3f} ± {self.std_throw_error_m:.3f} m "
            f"(median {self.median_throw_error_m:.3f}; simulated flight {self.mean_simulated_error_m:.3f}), "
            f"stable {100 * self.stability_rate:.1f} %, fell {100 * self.fall_rate:.1f} %, {self.throws} thrown"
            f"{self._every_target_text()}, "
            f"release commanded {self.median_release_command_s:.2f} s after the start (median), "
            f"joints at most {self.max_joint_overshoot_rad:.3f} rad past their ranges "
            f"({100 * self.joint_overshoot_rate:.1f} % of episodes past the deploy runtime's "
            f"{_JOINT_MARGIN_RAD:g} rad)"
        )


@dataclasses.dataclass(frozen=True)
class EpisodeRecords:
    """Per-episode outcome of an evaluation, in env order."""

    command: torch.Tensor
    """(n, 3) (θ̃, φ rad, r m) of each episode's target."""
    throw_error_m: torch.Tensor
    """(n,) E (m) as the reward predicts it; NaN where the ball was never thrown."""
    release_speed_mps: torch.Tensor
    stable: torch.Tensor
    fell: torch.Tensor
    target_r_range_m: tuple[float, float]
    stability_wait_s: float
    simulated_error_m: torch.Tensor
    """(n,) E along the simulated flight (m); NaN where not thrown."""
    flight_truncated: torch.Tensor
    failure: list[str]
    """Per episode: "" if stable, else one of :data:`FAILURE_REASONS`."""
    miss_m: torch.Tensor | None = None
    """(n, 3) (long, left, up) (m) of the drag-free flight's closest approach to the target, from
    the ball's state when its flight began; NaN where not thrown."""
    release_command_s: torch.Tensor | None = None
    """(n,) when the release was commanded (s after the episode's start); NaN where never."""
    motion: EpisodeMotion | None = None
    """Every episode's motion, with ``record_motion``."""
    release_delay_s: float = math.nan
    """The hand's opening delay (s) the episodes ran with (the policy's own unless overridden)."""
    release_delay_jitter_s: float = 0.0
    """Its per-episode offset (± s, whole control steps) where the randomisation's jitter was on."""
    max_joint_overshoot_rad: torch.Tensor | None = None
    """(n,) the furthest (rad) a body or arm joint went beyond its range in each episode."""
    unthrown_miss_m: torch.Tensor | None = None
    """(n,) where the ball was never thrown, its distance (m) from the target when the episode
    ended (a target not thrown is a miss by that much); NaN where thrown."""


@dataclasses.dataclass(frozen=True)
class EpisodeMotion:
    """The simulated state of each episode at every control step: frame 0 after the reset, frame
    k after the k-th step; episode i has ``frames[i]`` frames (the step that ends an episode resets
    it and is not recorded). Frames past an episode's end repeat its last."""

    base_pos_w: torch.Tensor
    """(F, n, 3) base position (m, world)."""
    base_quat_w: torch.Tensor
    """(F, n, 4) base orientation (w, x, y, z)."""
    joint_pos: torch.Tensor
    """(F, n, J) actuated joint positions (rad), the robot spec's order."""
    ball_pos_w: torch.Tensor
    """(F, n, 3) ball position (m, world)."""
    released: torch.Tensor
    """(F, n) the ball has left the hand."""
    frames: torch.Tensor
    """(n,) frames of each episode."""
    target_pos_w: torch.Tensor
    """(n, 3) each episode's target (m, world)."""
    control_dt_s: float


def summarize_episodes(
    rec: EpisodeRecords,
    *,
    domain_randomization: bool,
    seed: int,
    sample_actions: bool,
    actuator_model: str,
    home_targets: str = "",
) -> EvalResult:
    """:class:`EvalResult` of one evaluation's episodes (the arguments as :func:`evaluate_episodes` ran)."""
    num_episodes = int(rec.command.shape[0])
    thrown = ~torch.isnan(rec.throw_error_m)
    mean, std, median = _stats(rec.throw_error_m)
    sim_mean, sim_std, sim_median = _stats(rec.simulated_error_m)
    diff = (rec.throw_error_m - rec.simulated_error_m).abs()[thrown]
    failures = {reason: rec.failure.count(reason) for reason in FAILURE_REASONS if reason in rec.failure}
    r_throw = torch.where(thrown, 1.0 - torch.clamp(rec.throw_error_m / rec.command[:, 2], max=1.0), 0.0)
    long, left = (_stats(rec.miss_m[:, k]) for k in (0, 1))
    release_cmd = _stats(rec.release_command_s)
    overshoot = rec.max_joint_overshoot_rad
    every_target = (
        rec.throw_error_m
        if rec.unthrown_miss_m is None
        else torch.where(thrown, rec.throw_error_m, rec.unthrown_miss_m)
    )
    target_mean, target_std, _ = _stats(every_target)
    return EvalResult(
        episodes=num_episodes,
        throws=int(thrown.sum()),
        mean_throw_error_m=mean,
        std_throw_error_m=std,
        median_throw_error_m=median,
        # Counts over episodes in float64: 190 of 200 is 0.95 exactly (a float32 mean is 0.9499999881,
        # which a "≥ 95 % stable" bar would fail).
        stability_rate=int(rec.stable.sum()) / rec.stable.numel(),
        fall_rate=int(rec.fell.sum()) / rec.fell.numel(),
        mean_release_speed_mps=_stats(rec.release_speed_mps)[0],
        target_r_range_m=rec.target_r_range_m,
        stability_wait_s=rec.stability_wait_s,
        domain_randomization=domain_randomization,
        seed=seed,
        sample_actions=sample_actions,
        mean_simulated_error_m=sim_mean,
        std_simulated_error_m=sim_std,
        median_simulated_error_m=sim_median,
        mean_abs_predicted_minus_simulated_m=float(diff.double().mean()) if diff.numel() else math.nan,
        max_abs_predicted_minus_simulated_m=float(diff.max()) if diff.numel() else math.nan,
        flights_truncated=int(rec.flight_truncated.sum()),
        failures=failures,
        accuracy=float(r_throw.double().mean()),
        std_release_speed_mps=_stats(rec.release_speed_mps)[1],
        mean_release_command_s=release_cmd[0],
        median_release_command_s=release_cmd[2],
        by_distance=_by_distance(rec),
        by_direction=_by_direction(rec),
        mean_miss_long_m=long[0],
        std_miss_long_m=long[1],
        mean_miss_left_m=left[0],
        std_miss_left_m=left[1],
        actuator_model=actuator_model,
        home_targets=home_targets,
        release_delay_s=rec.release_delay_s,
        release_delay_jitter_s=rec.release_delay_jitter_s,
        max_joint_overshoot_rad=float(overshoot.max()) if overshoot is not None else math.nan,
        thrown_rate=float(thrown.float().mean()),
        mean_target_error_m=target_mean,
        std_target_error_m=target_std,
        joint_overshoot_rate=float((overshoot > _JOINT_MARGIN_RAD).float().mean())
        if overshoot is not None
        else math.nan,
    )
