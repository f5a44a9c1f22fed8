"""Run directories: a new or refused one, training into it, resuming it from its latest checkpoint."""

from __future__ import annotations

import dataclasses
import json
import sys
import time
from pathlib import Path
from typing import Any, TextIO

from throwlab.train.cfg import CHECKPOINT_GLOB, TrainCfg
from throwlab.train.lock import check_not_in_use
from throwlab.train.trainer import Trainer, latest_checkpoint


def prepare_run_dir(run_dir: str | Path, *, overwrite: bool = False) -> Path:
    """A directory for a new run: refused (one line) if a training is writing into it, or if it
    already holds a run, unless ``overwrite``, which deletes that run first; a later ``--resume``
    would otherwise continue the old run's checkpoints under the new config. A run that stopped
    before its first checkpoint (a failed start: nothing to resume) is cleared, not refused."""
    import shutil

    path = Path(run_dir)
    check_not_in_use(path)
    started = (path / "policy.pt").exists() or list((path / "checkpoints").glob(CHECKPOINT_GLOB))
    if not started and path.is_dir() and (path / "config.json").exists():
        shutil.rmtree(path)
    held = [name for name in ("config.json", "checkpoints", "progress.csv", "policy.pt") if (path / name).exists()]
    if held:
        if not overwrite:
            raise ValueError(
                f"{path} already holds a run ({', '.join(held)}); continue it with --resume {path}, "
                "choose another --run-dir, or pass --overwrite to delete it"
            )
        shutil.rmtree(path)
    return path


def new_run_dir(root: str | Path, preset: str) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    path = Path(root) / f"{preset}-{stamp}"
    n = 1
    while path.exists():
        n += 1
        path = Path(root) / f"{preset}-{stamp}-{n}"
    return path


def train(
    cfg: TrainCfg, run_dir: str | Path, *, out: TextIO | None = None, quiet: bool = False, on_iteration=None
) -> dict[str, Any]:
    trainer = Trainer(cfg, run_dir, out=out, quiet=quiet, on_iteration=on_iteration)
    try:
        return trainer.run()
    finally:
        trainer.close()


def _finished_metrics(run_dir: Path) -> dict[str, Any] | None:
    """The run's metrics.json if it has one that can be read (a finished or early-stopped run)."""
    try:
        data = json.loads((run_dir / "metrics.json").read_text())
    except (OSError, json.JSONDecodeError):
        return None
    return data if isinstance(data, dict) else None


def resume(run_dir: str | Path, *, max_iterations: int | None = None, out: TextIO | None = None) -> dict[str, Any]:
    """Continue the run in ``run_dir`` from its latest checkpoint (optionally to a new iteration count)."""
    run_dir = Path(run_dir)
    config = run_dir / "config.json"
    if not config.exists():
        raise FileNotFoundError(f"{run_dir} is not a throwlab run directory (no config.json)")
    try:
        cfg = TrainCfg.from_dict(json.loads(config.read_text()))
    except (json.JSONDecodeError, TypeError, KeyError) as err:
        raise ValueError(f"{config} is not a valid training config: {err}") from None
    if max_iterations is not None:
        cfg = dataclasses.replace(cfg, max_iterations=max_iterations)
    finished = _finished_metrics(run_dir) if (run_dir / "policy.pt").exists() else None
    if finished is not None and finished.get("iterations", 0) >= cfg.max_iterations:
        # Nothing left to run: the finished run (its config, metrics and policy) stays as it is.
        print(
            f"{run_dir} has finished ({finished['iterations']} iterations); nothing to resume "
            "(--max-iterations N with N larger continues it)",
            file=out or sys.stdout,
        )
        return finished
    trainer = Trainer(cfg, run_dir, out=out)
    try:
        trainer.load(latest_checkpoint(run_dir))
        print(f"resuming {run_dir} at iteration {trainer.iteration}/{cfg.max_iterations}", file=trainer.out)
        return trainer.run()
    finally:
        trainer.close()


def summary(metrics: dict[str, Any]) -> str:
    """A few lines for the end of a run."""
    lines = [
        f"done: {metrics['iterations']} iterations, {metrics['env_steps']:,} env steps, {metrics['minutes']:.1f} min"
        + (" (stopped at target)" if metrics.get("stopped_early") else ""),
        f"  last 5 iterations: mean throw error {metrics['last5_mean_throw_error_m']:.3f} m, "
        f"stable {metrics['last5_mean_stability']:.2f}; PPO update {100 * metrics['mean_ppo_share']:.0f}% of each iteration",
    ]
    first = metrics.get("first_target_met")
    if first:
        lines.append(
            f"  first at <= target error with >= 90% stable: iteration {first['iteration']}, "
            f"{first['elapsed_s'] / 60:.1f} min, {first['env_steps']:,} env steps"
        )
    return "\n".join(lines)
