"""Statistics over a reproduction's evaluations: means and spreads over seeds, full body minus arm."""

from __future__ import annotations

import math

import numpy as np

from throwlab.reproduce.plan import ROBOTS, Scale


def mean_std(values: list[float]) -> tuple[float, float]:
    """Mean and std over seeds (ddof 1); the std is NaN with fewer than two finite values."""
    v = np.array([x for x in values if x == x], dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else math.nan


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


def full_minus_arm(scale: Scale, heat: dict[str, dict]) -> dict[str, tuple[np.ndarray, int]]:
    """Per robot: E_full − E_arm (m) per (φ, θ̃) bin, averaged over the seeds that have both heat
    maps, and how many seeds that is; robots without such a pair are left out."""
    out = {}
    for robot in ROBOTS:
        diffs = []
        for s in scale.seeds:
            f, a = heat.get(f"{robot}-general-full-s{s}"), heat.get(f"{robot}-general-arm-s{s}")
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
            parts.append(f"s{s} {'yes' if ef < ea else 'no'} ({ef:.2f} {'<' if ef < ea else '≥'} {ea:.2f})")
    return "; ".join(parts) or "–"
