"""Statistics over a reproduction's evaluations: means and spreads over seeds, full body minus arm."""

from __future__ import annotations

import math

import numpy as np

from throwlab.reproduce.plan import ROBOTS, Scale, method_prefix

T_975 = (12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228)
"""Student's t 0.975 quantile for 1–10 degrees of freedom (any t table); beyond, the normal's 1.96
stands in (within 7 % of t from 11 degrees of freedom on)."""


def mean_std(values: list[float]) -> tuple[float, float]:
    """Mean and std over seeds (ddof 1); the std is NaN with fewer than two finite values."""
    v = np.array([x for x in values if x == x], dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else math.nan


def interval95(values: list[float], bounds: tuple[float, float] = (-math.inf, math.inf)) -> tuple[float, float]:
    """The 95 % confidence interval of the mean over seeds, mean ± t₀.₉₇₅(n − 1) · std / √n, cut to
    ``bounds`` (what the quantity can be: an error ≥ 0, a share within 0–100 %); NaN, NaN with
    fewer than two finite values."""
    v = [x for x in values if x == x]
    mean, std = mean_std(v)
    if len(v) < 2:
        return math.nan, math.nan
    half = (T_975[len(v) - 2] if len(v) - 1 <= len(T_975) else 1.96) * std / math.sqrt(len(v))
    return max(bounds[0], mean - half), min(bounds[1], mean + half)


ERROR_BOUNDS = (0.0, math.inf)
PERCENT_BOUNDS = (0.0, 100.0)


def fmt_seeds(values: list[float], digits: int = 3, unit: str = "", bounds: tuple[float, float] = ERROR_BOUNDS) -> str:
    """``mean ± std [lo, hi]`` over seeds with the 95 % interval of the mean within ``bounds``
    (``–`` without a value, ``mean (1 seed)`` with one)."""
    mean, std = mean_std(values)
    text = fmt(mean, std, digits, unit)
    lo, hi = interval95(values, bounds)
    return text if lo != lo else f"{text} [{lo:.{digits}f}, {hi:.{digits}f}]"


def fmt(mean: float, std: float, digits: int = 3, unit: str = "") -> str:
    """``mean ± std`` (``–`` without a value; ``mean (1 seed)`` without a spread)."""
    if mean != mean:
        return "–"
    if std != std:
        return f"{mean:.{digits}f}{unit} (1 seed)"
    return f"{mean:.{digits}f} ± {std:.{digits}f}{unit}"


def seed_values(evals, prefix: str, scale: Scale, key: str, mode: str = "mean") -> list[float]:
    return [evals[f"{prefix}-s{s}"][mode][key] for s in scale.seeds if f"{prefix}-s{s}" in evals]


def stable_error(evals, prefix, scale) -> list[float]:
    """Per seed: the mean error if the policy is stable (≥ 90 % with sampled actions), else NaN."""
    out = []
    for s in scale.seeds:
        e = evals.get(f"{prefix}-s{s}")
        if e is not None:
            out.append(e["mean"]["mean_throw_error_m"] if e["sampled"]["stability_rate"] >= 0.9 else math.nan)
    return out


def full_minus_arm(scale: Scale, heat: dict[str, dict], method: str = "paper") -> dict[str, tuple[np.ndarray, int]]:
    """Per robot: E_full − E_arm (m) per (φ, θ̃) bin of ``method``'s general policies, averaged over
    the seeds that have both heat maps, and how many seeds that is; robots without such a pair are left out."""
    out = {}
    pre = method_prefix(method)
    for robot in ROBOTS:
        diffs = []
        for s in scale.seeds:
            f, a = heat.get(f"{pre}{robot}-general-full-s{s}"), heat.get(f"{pre}{robot}-general-arm-s{s}")
            if f and a:
                diffs.append(np.array(f["mean_error_m"]) - np.array(a["mean_error_m"]))
        if diffs:
            out[robot] = (np.mean(diffs, axis=0), len(diffs))
    return out


def full_wins_share(diff_m: np.ndarray) -> float:
    """Share of the bins where the full body is more accurate: mean(E_full − E_arm < 0)."""
    return float((np.asarray(diff_m) < 0).mean())


def full_beats_arm(evals, full: str, arm: str, scale: Scale) -> str:
    """Per seed with both policies: "s0 yes (0.21 < 0.25)" where the full body's E is lower."""
    parts = []
    for s in scale.seeds:
        f, a = evals.get(f"{full}-s{s}"), evals.get(f"{arm}-s{s}")
        if f and a:
            ef, ea = f["mean"]["mean_throw_error_m"], a["mean"]["mean_throw_error_m"]
            if ef != ef or ea != ea:
                parts.append(f"s{s} – (a policy that never threw)")
                continue
            parts.append(f"s{s} {'yes' if ef < ea else 'no'} ({ef:.2f} {'<' if ef < ea else '≥'} {ea:.2f})")
    return "; ".join(parts) or "–"


def training_minutes(evals, prefix: str, scale: Scale) -> list[float]:
    """Per seed whose evaluation records it: the run's training time (min)."""
    out = []
    for s in scale.seeds:
        training = evals.get(f"{prefix}-s{s}", {}).get("training")
        if isinstance(training, dict) and isinstance(training.get("minutes"), (int, float)):
            out.append(float(training["minutes"]))
    return out
