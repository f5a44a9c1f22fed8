"""A run's per-iteration and evaluation records, their CSV files, and the progress line's numbers."""

from __future__ import annotations

import csv
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path


def fmt_time(seconds: float) -> str:
    seconds = max(0, int(seconds))
    return f"{seconds // 60}:{seconds % 60:02d}"


@dataclass
class IterationRecord:
    iteration: int
    elapsed_s: float
    env_steps: int
    steps_per_s: float
    ppo_share: float
    throw_error_m: float
    accuracy: float
    stability: float
    episodes: int
    falls: int
    divergences: int
    target_r_max_m: float
    body_action_scale: float
    stability_wait_s: float
    privileged_noise_blend: float


@dataclass
class EvalRecord:
    iteration: int
    elapsed_s: float
    env_steps: int
    throw_error_m: float
    throw_error_std_m: float
    stability: float
    final_difficulty: bool
    sampled_throw_error_m: float = math.nan
    """With ``TrainCfg.eval_sampled``: E (m) with actions sampled from the policy's Gaussian."""
    sampled_stability: float = math.nan
    """With ``TrainCfg.eval_sampled``: the stable share with sampled actions."""
    target_error_m: float = math.nan
    """E (m) over every held-out target, a target not thrown a miss by the ball's distance from it."""
    thrown_rate: float = math.nan
    """The share of held-out targets thrown at."""


def eval_error_text(result, *, std: bool = True) -> str:
    """The held-out E of an :class:`~throwlab.evaluate.EvalResult` for the progress line; "no throw
    scored" when no episode's throw was scored (early in a run whose releases wait, E is undefined),
    and the number of scored throws when only some episodes had one."""
    if result.throws == 0:
        return "no throw scored"
    text = f"err {result.mean_throw_error_m:.3f}" + (f" ± {result.std_throw_error_m:.3f}" if std else "") + " m"
    return text if result.throws == result.episodes else f"{text} over {result.throws} throws"


def iteration_line(
    rec: IterationRecord, done: int, total: int, eta: float, variation_spread: float | None = None
) -> str:
    """The progress line of one finished iteration. Accuracy and stability are shares of the
    episodes that ended in it, the error the mean over its scored throws: where none ended (a
    fine-tune's envs, reset together, end their episodes in the same iterations) or none was
    scored, the line says "—", not 0 or nan."""
    err = f"{rec.throw_error_m:5.2f} m" if math.isfinite(rec.throw_error_m) else "  —   "
    acc, stable = (f"{rec.accuracy:.2f}", f"{rec.stability:.2f}") if rec.episodes else ("  — ", "  — ")
    line = (
        f"it {done:4d}/{total} | {rec.steps_per_s:6,.0f} steps/s | err {err} | acc {acc} | "
        f"stable {stable} | r≤{rec.target_r_max_m:.1f} m body {rec.body_action_scale:.2f} "
        f"wait {rec.stability_wait_s:.2f} s | ppo {100 * rec.ppo_share:3.0f}% | "
        f"{fmt_time(rec.elapsed_s)} elapsed, ETA {fmt_time(eta)}"
    )
    if variation_spread is not None:
        line += f" | robot spread {variation_spread:.2f}"
    return line


def eta_s(elapsed_this_process_s: float, iterations_this_process: int, iterations_left: int) -> float:
    """Seconds left: t_left = (t_process / n_process) · n_left.

    Only this process's time and iterations count: after ``--resume`` the run's total elapsed time
    includes the iterations done before (and any pause), which must not be divided by the
    iterations done since. 0 before the first iteration.
    """
    if iterations_this_process <= 0:
        return 0.0
    return elapsed_this_process_s / iterations_this_process * max(0, iterations_left)


class RecordFiles:
    """Appends records to their CSV files (``progress.csv``, ``eval.csv``), one row per record.

    A file's columns are read once, when its first row is appended: a run resumed from a file
    written before a column was added keeps that file's columns (the new field left out).
    """

    def __init__(self) -> None:
        self._columns: dict[Path, list[str]] = {}

    def append(self, rec, path: Path) -> None:
        row = dataclasses.asdict(rec)
        names = self._columns.get(path)
        new = names is None and not path.exists()
        if names is None:
            if new:
                names = list(row)
            else:
                with open(path, newline="") as f:
                    names = next(csv.reader(f), list(row))
            self._columns[path] = names
        with open(path, "a", newline="") as f:
            w = csv.DictWriter(f, fieldnames=names, extrasaction="ignore")
            if new:
                w.writeheader()
            w.writerow(row)

    def forget(self) -> None:
        """Read the files' columns again (after a file was truncated or replaced)."""
        self._columns.clear()


def read_records(path: Path, kind: type) -> list:
    """The rows of a CSV written by :class:`RecordFiles` as ``kind`` records ([] if none)."""
    if not path.exists():
        return []
    types = {f.name: f.type for f in dataclasses.fields(kind)}
    convert = {"int": int, "float": float, "bool": lambda v: v == "True"}
    with open(path, newline="") as f:
        return [
            kind(**{k: convert[str(types[k])](v) for k, v in row.items() if k in types}) for row in csv.DictReader(f)
        ]


def truncate_csv(path: Path, next_iteration: int) -> None:
    """Keep the rows of ``path`` (a progress or eval CSV) for iterations before ``next_iteration``."""
    if not path.exists():
        return
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return
    col = rows[0].index("iteration") if "iteration" in rows[0] else 0
    kept = [rows[0]] + [r for r in rows[1:] if r and int(r[col]) < next_iteration]
    if len(kept) == len(rows):
        return
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as f:
        csv.writer(f).writerows(kept)
    tmp.replace(path)
