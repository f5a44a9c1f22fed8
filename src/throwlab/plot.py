"""Learning curves of several training runs side by side (``throwlab plot``), from their CSV files.

A run directory holds ``progress.csv`` (one row per iteration: training error, stability,
curriculum) and, when it evaluated periodically (``--eval-every``, ``throwlab bench train``),
``eval.csv`` (held-out error with mean actions, stability with sampled actions). Runs whose
``config.json`` differ only in their seeds form one group, drawn as the mean over its seeds with
the min–max band; the group's label is the run directory's name without its ``-sN`` seed part.
"""

from __future__ import annotations

import csv
import functools
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

XAxis = Literal["iterations", "env_steps", "minutes"]
_X_LABEL = {
    "iterations": "iteration",
    "env_steps": "env steps (M)",
    "minutes": "training minutes (evaluations excluded)",
}


@dataclass
class RunCurves:
    """One run's CSV rows (numbers) and the identity of its configuration apart from the seed."""

    directory: Path
    progress: list[dict[str, float]]
    evals: list[dict[str, float]]
    group_key: str
    label: str


def pyplot():
    """matplotlib.pyplot on the headless Agg backend (imported only when drawing)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def read_rows(path: Path) -> list[dict[str, float]]:
    """A run's CSV (``progress.csv``, ``eval.csv``) as numbers: True/False → 1/0, text → NaN; [] if absent."""
    if not path.exists():
        return []
    out = []
    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            values = {}
            for key, text in row.items():
                if text in ("True", "False"):
                    values[key] = float(text == "True")
                else:
                    try:
                        values[key] = float(text)
                    except (TypeError, ValueError):
                        values[key] = math.nan
            out.append(values)
    return out


_MISSING = object()


def _drop_defaults(data: dict, defaults: dict) -> dict:
    """``data`` without the entries equal to ``defaults``' (nested sections compared the same way)."""
    out = {}
    for key, value in data.items():
        default = defaults.get(key, _MISSING)
        if isinstance(value, dict) and isinstance(default, dict):
            value = _drop_defaults(value, default)
            if value:
                out[key] = value
        elif value != default:
            out[key] = value
    return out


@functools.cache
def _default_config() -> dict:
    """``TrainCfg()`` as JSON data (built once per process)."""
    from throwlab.train.cfg import TrainCfg

    return json.loads(json.dumps(TrainCfg().to_dict()))


def _without_seeds(config: dict) -> dict:
    """The config without its seed and what does not change what is learnt: its notes (prose),
    its stop rule (the curves show where a run stopped) and its thread counts (how fast, not what:
    one run on one core, its second seed on both); entries at ``TrainCfg``'s defaults are dropped,
    so that a run written before a field existed groups with a later one that has the field at its
    default."""
    config = json.loads(json.dumps(config))
    for key in ("seed", "num_threads"):
        config.get("env", {}).pop(key, None)
    for key in ("seed", "notes", "stop", "rollout_torch_threads", "update_torch_threads"):
        config.pop(key, None)
    return _drop_defaults(config, _default_config())


def load_run(directory: str | Path) -> RunCurves:
    """A run directory's curves, or a one-line error if it is not a training run."""
    d = Path(directory)
    if not (d / "progress.csv").exists():
        raise ValueError(f"{d} is not a training run directory (no progress.csv)")
    try:
        config = json.loads((d / "config.json").read_text()) if (d / "config.json").exists() else {}
    except (OSError, ValueError) as err:
        raise ValueError(f"cannot read {d / 'config.json'}: {err}") from None
    progress = read_rows(d / "progress.csv")
    if not progress:
        raise ValueError(f"{d / 'progress.csv'} has no iterations yet")
    label = re.sub(r"-s\d+(?=-|$)", "", d.name)
    return RunCurves(d, progress, read_rows(d / "eval.csv"), json.dumps(_without_seeds(config), sort_keys=True), label)


def _x(row: dict[str, float], x: XAxis) -> float:
    if x == "iterations":
        return row["iteration"] + 1
    if x == "env_steps":
        return row["env_steps"] / 1e6
    return row["elapsed_s"] / 60


def _band(runs: list[list[dict[str, float]]], key: str, x: XAxis, scale: float = 1.0):
    """(x, mean, low, high) over the runs at each iteration they all reached (finite values only)."""
    by_iteration: dict[float, list[tuple[float, float]]] = {}
    for rows in runs:
        for row in rows:
            value = row.get(key, math.nan)
            if math.isfinite(value):
                by_iteration.setdefault(row["iteration"], []).append((_x(row, x), scale * value))
    xs, mean, low, high = [], [], [], []
    for iteration in sorted(by_iteration):
        points = by_iteration[iteration]
        if len(points) < len(runs):
            continue
        values = [v for _, v in points]
        xs.append(sum(p for p, _ in points) / len(points))
        mean.append(sum(values) / len(values))
        low.append(min(values))
        high.append(max(values))
    return xs, mean, low, high


def plot_runs(
    run_dirs: list[str | Path], out: str | Path, *, x: XAxis = "env_steps", title: str | None = None
) -> tuple[Path, str]:
    """Draw the runs' curves in one PNG; returns its path and a one-line-per-group text summary."""
    if not run_dirs:
        raise ValueError("give at least one run directory")
    if x not in _X_LABEL:
        raise ValueError(f"unknown x axis {x!r}; choose one of: {', '.join(_X_LABEL)}")
    runs = [load_run(d) for d in run_dirs]
    groups: dict[str, list[RunCurves]] = {}
    for run in runs:
        groups.setdefault(run.group_key, []).append(run)
    plt = pyplot()
    has_eval = any(r.evals for r in runs)
    panels = (
        [
            ("evals", "throw_error_m", 1.0, "held-out E (m), mean actions"),
            ("evals", "sampled_stability", 100.0, "held-out stable (%), sampled"),
        ]
        if has_eval
        else []
    ) + [
        ("progress", "throw_error_m", 1.0, "training E (m)"),
        ("progress", "target_r_max_m", 1.0, "curriculum: r max (m)"),
    ]
    fig, axes = plt.subplots(len(panels), 1, figsize=(7, 2.2 * len(panels)), sharex=True)
    lines = []
    for members in groups.values():
        label = members[0].label + (f" ({len(members)} seeds)" if len(members) > 1 else "")
        color = None
        for ax, (source, key, scale, _) in zip(axes, panels, strict=True):
            xs, mean, low, high = _band([getattr(m, source) for m in members], key, x, scale)
            if not xs:
                continue
            (line,) = ax.plot(xs, mean, "-", marker="o" if source == "evals" else None, ms=3, label=label, color=color)
            color = line.get_color()
            if len(members) > 1:
                ax.fill_between(xs, low, high, color=color, alpha=0.2, lw=0)
        evals = [m.evals for m in members]
        xs, mean, _, _ = _band(evals, "throw_error_m", "iterations") if has_eval else ([], [], [], [])
        if xs:
            best = min(range(len(mean)), key=lambda i: mean[i])
            lines.append(
                f"{label}: held-out E {mean[-1]:.3f} m at iteration {xs[-1]:.0f} (best {mean[best]:.3f} m at {xs[best]:.0f})"
            )
        else:
            last = members[0].progress[-1]
            lines.append(f"{label}: training E {last['throw_error_m']:.3f} m at iteration {last['iteration'] + 1:.0f}")
    for ax, (_, _, _, name) in zip(axes, panels, strict=True):
        ax.set_ylabel(name, fontsize=8)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel(_X_LABEL[x])
    if title:
        axes[0].set_title(title, fontsize=9)
    fig.tight_layout()
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path, "\n".join(lines)
