"""The reproduction's pipeline: train, evaluate (cached, stale results retired), draw, write the report; its status."""

from __future__ import annotations

import csv
import functools
import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from throwlab import presets
from throwlab import train as tr
from throwlab.reproduce.figures import draw_figures
from throwlab.reproduce.plan import (
    CAPACITY_JOINTS,
    HEATMAP_R_M,
    PAYLOAD_KG,
    RETIRED_BECAUSE,
    ROBOTS,
    SCALES,
    Scale,
    TrainJob,
    _output_paths,
    job_cfg,
    learning_config,
    recorded_actuator_model,
    recorded_home_targets,
    recorded_learning_config,
    train_jobs,
)
from throwlab.reproduce.report import report_markdown
from throwlab.robots.specs import get_robot_spec


def _run_training(job: TrainJob, scale: Scale, runs_dir: Path, log, *, sim: str = "cpu") -> Path:
    run = runs_dir / job.name
    if (run / "policy.pt").exists() and (run / "metrics.json").exists():
        return run
    run.mkdir(parents=True, exist_ok=True)
    # Per-iteration progress goes to the run's train.log; the terminal gets one line per job.
    with open(run / "train.log", "a") as progress:
        if list((run / "checkpoints").glob(tr.CHECKPOINT_GLOB)):
            log(f"  resuming {job.name} (progress: {run / 'train.log'})")
            metrics = tr.resume(run, out=progress)
        else:
            log(f"  training {job.name} (progress: {run / 'train.log'})")
            metrics = tr.train(job_cfg(job, scale, sim=sim), run, out=progress)
    log(f"  {tr.summary(metrics).splitlines()[0]}")
    return run


def _cached(path: Path, compute, *args, **kwargs) -> dict[str, Any]:
    """``compute(*args, **kwargs)``, stored as JSON at ``path`` (atomically) or read back from it."""
    if path.exists():
        return json.loads(path.read_text())
    data = compute(*args, **kwargs)
    write_json(path, data)
    return data


def write_json(path: Path, data: dict[str, Any]) -> None:
    """``data`` as JSON at ``path``, written atomically (a stopped pipeline leaves no half file)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(path)


CURVE_POINTS = 50
"""Iterations of a run's learning curve kept in its evaluation file (evenly spaced, the last included)."""


def _finite_or_none(text: str) -> float | None:
    value = float(text)
    return value if math.isfinite(value) else None


def training_record(run: Path) -> dict[str, Any] | None:
    """What training ``run`` cost and how it learnt, from its ``metrics.json`` and ``progress.csv``:
    ``{"iterations", "env_steps", "minutes", "curve", "config"}``, the minutes its training took (summed over
    its invocations if it was resumed, the evaluations during training excluded), the curve
    :data:`CURVE_POINTS` iterations of ``env_steps``, ``throw_error_m`` and ``stability`` as the
    run logged them (at the curriculum's difficulty of the time), and the run's ``config.json`` (what
    tells a later pipeline whether the job's presets have changed since). None without ``metrics.json``."""
    try:
        metrics = json.loads((run / "metrics.json").read_text())
        record: dict[str, Any] = {key: metrics[key] for key in ("iterations", "env_steps", "minutes")}
    except (OSError, json.JSONDecodeError, KeyError, TypeError):
        return None
    try:
        record["config"] = json.loads((run / "config.json").read_text())
    except (OSError, json.JSONDecodeError):
        pass  # the cost without the config
    try:
        with open(run / "progress.csv", newline="") as f:
            rows = list(csv.DictReader(f))
        keep = sorted({round(i * (len(rows) - 1) / (CURVE_POINTS - 1)) for i in range(CURVE_POINTS)}) if rows else []
        record["curve"] = {
            key: [_finite_or_none(rows[i][key]) for i in keep] for key in ("env_steps", "throw_error_m", "stability")
        }
    except (OSError, KeyError, ValueError):
        pass  # the cost without the curve
    return record


def _eval_job(
    policy_of: Callable[[], Any], scale: Scale, *, r_range=None, payload_kg: float = 0.0, run: Path | None = None
) -> dict[str, Any]:
    from throwlab.evaluate import evaluate_policy

    policy = policy_of()
    out: dict[str, Any] = {}
    if run is not None and (training := training_record(run)) is not None:
        out["training"] = training
    for mode in ("mean", "sampled"):
        r = evaluate_policy(
            policy,
            num_episodes=scale.eval_episodes,
            seed=10_000,
            target_r_range_m=r_range,
            sample_actions=mode == "sampled",
            payload_kg=payload_kg,
        )
        out[mode] = r.to_dict()
    return out


def _heatmap_job(policy_of: Callable[[], Any], robot: str, scale: Scale) -> dict[str, Any]:
    from throwlab.evaluate_grids import angle_heatmap

    return angle_heatmap(policy_of(), r_m=HEATMAP_R_M[robot], bins=scale.heatmap_bins, throws=scale.heatmap_throws)


def _capacity_job(robot: str, joints: str, scale: Scale) -> dict[str, Any]:
    from throwlab.capacity import CapacityCfg, probe

    cfg = CapacityCfg(robot=robot, joints=joints, samples=scale.capacity_samples, iterations=scale.capacity_iterations)
    return probe(cfg).to_dict()


def _stale_reason(
    path: Path, robot: str, iterations: int | None = None, config: dict[str, Any] | None = None
) -> str | None:
    """Why ``path`` (an evaluation file or a run's ``config.json``) is not the job's, or None: made
    with another robot model than the robot's default (another actuator model or other home
    targets); given the job's budget ``iterations``, trained for another number of PPO iterations
    (an evaluation's ``training`` record, a run's ``max_iterations``); given the job's
    :func:`~throwlab.reproduce.plan.learning_config` ``config``, trained with another one (the
    presets changed since). A file that records no budget or config is taken as the job's.
    Missing or unreadable: None (the reader reports it)."""
    if not path.exists():
        return None
    spec = get_robot_spec(robot)
    try:
        data = json.loads(path.read_text())
        model = (recorded_actuator_model(data, robot), recorded_home_targets(data))
        trained = data.get("max_iterations", (data.get("training") or {}).get("iterations"))
    except (OSError, json.JSONDecodeError, AttributeError):
        return None
    if model != (spec.actuator_model, spec.home_targets):
        return (
            f"was made with another robot model than actuators {spec.actuator_model!r}, "
            f"home targets {spec.home_targets!r}"
        )
    if iterations is not None and isinstance(trained, int) and trained != iterations:
        return f"was trained {trained} iterations, the job's budget is {iterations}"
    if config is not None and (recorded := recorded_learning_config(data)) is not None and recorded != config:
        changed = sorted(key for key in config if recorded.get(key) != config.get(key))
        return f"was trained with another config than the job's (differs in {', '.join(changed)})"
    return None


def _is_stale(path: Path, robot: str, iterations: int | None = None, config: dict[str, Any] | None = None) -> bool:
    return _stale_reason(path, robot, iterations, config) is not None


def retire_stale(
    paths: list[Path],
    run: Path | None,
    robot: str,
    out: Path,
    log,
    iterations: int | None = None,
    config: dict[str, Any] | None = None,
) -> None:
    """Move outputs (and the run) that are not the job's (:func:`_stale_reason`) to
    ``OUT/evals/stale/`` and ``OUT/runs/stale/``, so the pipeline makes them again. The outputs
    come from one policy, so one stale output retires them all, and a stale run its outputs too."""
    run_reason = _stale_reason(run / "config.json", robot, iterations, config) if run is not None else None
    reason = run_reason or next(
        (r for p in paths if (r := _stale_reason(p, robot, iterations, config)) is not None), None
    )
    if reason is None:
        return
    moves = [(p, out / "evals" / "stale" / p.name) for p in paths]
    if run_reason is not None:
        moves.append((run, out / "runs" / "stale" / run.name))
    for src, dest in moves:
        if not src.exists():
            continue
        dest.parent.mkdir(parents=True, exist_ok=True)
        if dest.exists():
            dest = dest.with_name(f"{dest.stem}-{int(time.time())}{dest.suffix}")
        src.replace(dest)
        if dest.suffix == ".json":
            record_retirement(dest, reason)
        log(f"  {src} {reason}: moved to {dest}")


def record_retirement(path: Path, reason: str) -> None:
    """Write ``reason`` into the retired result at ``path`` (under :data:`RETIRED_BECAUSE`); a file
    that does not read as a JSON object is left as it is."""
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError):
        return
    if isinstance(data, dict):
        write_json(path, data | {RETIRED_BECAUSE: reason})


def _finished(run: Path) -> bool:
    return (run / "policy.pt").exists() and (run / "metrics.json").exists()


def _available(run: Path, cached: Path) -> bool:
    """An evaluation can be read (``cached``) or made (the run finished); a clone of ``results/``
    has the evaluations but not the (uncommitted) runs."""
    return cached.exists() or _finished(run)


def _dirs(out: Path) -> tuple[Path, Path, Path]:
    runs_dir, evals_dir, fig_dir = out / "runs", out / "evals", out / "figures"
    for d in (runs_dir, evals_dir, fig_dir):
        d.mkdir(parents=True, exist_ok=True)
    return runs_dir, evals_dir, fig_dir


def _scale(scale_name: str) -> Scale:
    if scale_name not in SCALES:
        raise ValueError(f"unknown scale {scale_name!r}; choose one of: {', '.join(SCALES)}")
    return SCALES[scale_name]


def job_expectation(job: TrainJob, scale: Scale) -> tuple[str, int, dict[str, Any]]:
    """What ``job``'s results must have been made with (:func:`_stale_reason`'s arguments): its
    robot, its budget of PPO iterations and its :func:`~throwlab.reproduce.plan.learning_config`."""
    cfg = job_cfg(job, scale)
    return presets.get_preset(job.preset).robot, cfg.max_iterations, learning_config(cfg)


def job_done(job: TrainJob, scale: Scale, out: Path) -> bool:
    """Every evaluation file of ``job`` exists and none is stale (the pipeline neither trains nor
    evaluates it again)."""
    expected = job_expectation(job, scale)
    return all(p.exists() and not _is_stale(p, *expected) for p in _output_paths(job, scale, out / "evals").values())


def run_job(
    job: TrainJob, scale: Scale, out: Path, *, log=print, train: bool = True, label: str = "", sim: str = "cpu"
) -> dict[str, dict] | None:
    """One (configuration, seed) job: train it (or resume it from its last checkpoint) unless its
    evaluations exist, then evaluate it, each result cached in ``OUT/evals/`` right away. Returns
    ``{"eval": …, "heatmap": …, "payload": …}`` (the ones the job has), or None when it is not part
    of this report (not finished with ``train=False``, or made with another actuator model)."""
    runs_dir, evals_dir, _ = _dirs(out)
    paths = _output_paths(job, scale, evals_dir)
    robot, budget, config = job_expectation(job, scale)
    if train:
        retire_stale(list(paths.values()), runs_dir / job.name, robot, out, log, budget, config)
    elif any(_is_stale(p, robot, budget, config) for p in [*paths.values(), runs_dir / job.name / "config.json"]):
        return None  # made with another robot model, budget or config: missing from this report
    if train and not all(p.exists() for p in paths.values()):
        log(f"{label}{job.name}")
        run = _run_training(job, scale, runs_dir, log, sim=sim)
    elif _available(runs_dir / job.name, paths["eval"]):
        if train:
            log(f"{label}{job.name}: its evaluations are in {evals_dir}, not retrained")
        run = runs_dir / job.name
    else:
        return None
    r_range = presets.GENERAL_RANGE_M[robot] if job.distance_m is None else None

    # The run's policy, read at most once: its evaluations (held-out, heat map, payload) share it,
    # and with it the displacement samples an evaluation draws the privileged observation's noise
    # from (a rollout of the scale's displacement_rollout_envs, computed once per policy object).
    @functools.cache
    def policy_of():
        from throwlab.evaluate import displacement_distribution
        from throwlab.policies import load_policy

        policy = load_policy(run / "policy.pt")
        if policy.difficulty.privileged_noise_blend > 0:
            displacement_distribution(policy, num_envs=scale.displacement_rollout_envs)
        return policy

    results = {"eval": _cached(paths["eval"], _eval_job, policy_of, scale, r_range=r_range, run=run)}
    # Right after the run, so that OUT/evals/ holds everything its policy gives when a session stops.
    if "heatmap" in paths and _available(run, paths["heatmap"]):
        results["heatmap"] = _cached(paths["heatmap"], _heatmap_job, policy_of, robot, scale)
    if "payload" in paths and _available(run, paths["payload"]):
        results["payload"] = _cached(paths["payload"], _eval_job, policy_of, scale, payload_kg=PAYLOAD_KG)
    return results


def run_capacity(robot: str, joints: str, scale: Scale, out: Path, *, log=print) -> dict[str, Any]:
    """The throwing-capacity probe of ``robot`` with ``joints`` (cached in ``OUT/evals/``)."""
    path = out / "evals" / f"capacity-{robot}-{joints}.json"
    retire_stale([path], None, robot, out, log)
    if not path.exists():
        log(f"  probing the throwing capacity of {robot} ({joints} joints; no policy involved)")
    return _cached(path, _capacity_job, robot, joints, scale)


STUDY_ROOTS = (Path("results"),)
"""Where the pipeline looks for study runs that are its jobs (:mod:`throwlab.reproduce.reuse`):
the project's ``results/``, relative to where it runs."""


def reproduce(
    scale_name: str,
    out_dir: str | Path,
    *,
    log=print,
    train: bool = True,
    sim: str = "cpu",
    study_roots: tuple[Path, ...] = STUDY_ROOTS,
) -> Path:
    """Run (or continue) the whole pipeline at ``scale_name``; returns the report's path.

    ``train=False`` trains nothing: the runs that have finished are evaluated (or their cached
    evaluations read, which is all a clone of ``results/`` has) and a partial ``REPORT.md`` is
    written from them, saying which are missing. ``sim``: the physics of new runs (cpu or warp).
    A job that a committed study run under ``study_roots`` already is gets that run's evaluation
    (:func:`throwlab.reproduce.reuse.reuse_study_runs`) and is not trained.
    """
    from throwlab.reproduce.reuse import reuse_study_runs

    scale = _scale(scale_name)
    out = Path(out_dir)
    _, _, fig_dir = _dirs(out)
    runs_dir = out / "runs"
    t0 = time.perf_counter()
    jobs = train_jobs(scale)
    reuse_study_runs(jobs, scale, out, list(study_roots), log=log)
    if train:
        log(f"reproduce --scale {scale.name}: {len(jobs)} training runs -> {out}")
    else:
        log(f"reproduce --scale {scale.name} --report-only: report from the finished runs in {runs_dir}")
    evals: dict[str, dict] = {}
    heat: dict[str, dict] = {}
    payload: dict[str, dict] = {}
    for i, job in enumerate(jobs, 1):
        label = f"[{i}/{len(jobs)}] "
        if train and not job_done(job, scale, out):
            label += f"({(time.perf_counter() - t0) / 60:.1f} min so far) "
        results = run_job(job, scale, out, log=log, train=train, label=label, sim=sim)
        if results is None:
            continue
        evals[job.name] = results["eval"]
        if "heatmap" in results:
            heat[job.name] = results["heatmap"]
        if "payload" in results:
            payload[job.name] = results["payload"]
        if train:
            write_status(scale_name, out)
    capacity = {
        (robot, joints): run_capacity(robot, joints, scale, out, log=log)
        for robot in ROBOTS
        for joints in CAPACITY_JOINTS
    }
    figures = draw_figures(scale, evals, heat, fig_dir)
    missing = [job.name for job in jobs if job.name not in evals]
    report = report_markdown(
        scale, evals, heat, payload, capacity, figures, out, minutes=(time.perf_counter() - t0) / 60, missing=missing
    )
    path = out / "REPORT.md"
    path.write_text(report)
    log(f"wrote {path}" + (f" (partial: {len(missing)} of {len(jobs)} runs not finished)" if missing else ""))
    return path


def status_markdown(scale_name: str, out_dir: str | Path) -> str:
    """Markdown: which training runs of the pipeline have finished and their held-out evaluation
    (read from ``OUT/evals/``), for a pipeline that has not completed yet."""
    scale = SCALES[scale_name]
    out = Path(out_dir)
    jobs = train_jobs(scale)
    rows = []
    for job in jobs:
        path = out / "evals" / f"{job.name}.json"
        if not path.exists() or _is_stale(path, *job_expectation(job, scale)):
            continue
        try:
            e = json.loads(path.read_text())
            mean, sampled = e["mean"], e["sampled"]
            rows.append(
                f"| {job.name} | {mean['mean_throw_error_m']:.3f} ± {mean['std_throw_error_m']:.3f} m | "
                f"{100 * mean['stability_rate']:.1f} % | {100 * sampled['stability_rate']:.1f} % |"
            )
        except (json.JSONDecodeError, KeyError, TypeError):
            rows.append(f"| {job.name} | (unreadable evaluation file {path.name}) | | |")
    done = len(rows)
    lines = [
        f"# `throwlab reproduce --scale {scale.name}` — {done} of {len(jobs)} training runs finished",
        "",
        f"Held-out evaluation of each finished run ({scale.eval_episodes} targets, domain randomisation on),"
        " deterministic (mean) actions and, for stability, also sampled actions, as the paper measured it."
        " Written by the pipeline after every finished run (and by `throwlab reproduce --status`).",
        "",
        "| run | error, mean actions (mean ± std) | stable, mean actions | stable, sampled actions |",
        "|---|---|---|---|",
        *rows,
        "",
        f"Continue with the same command (`throwlab reproduce --scale {scale.name}`): finished runs and"
        " evaluations are reused and an interrupted run resumes from its last checkpoint. `REPORT.md`"
        " and `figures/` are written when every run has finished; before that,"
        f" `throwlab reproduce --scale {scale.name} --report-only` writes them from the finished runs.",
    ]
    return "\n".join(lines) + "\n"


def write_status(scale_name: str, out_dir: str | Path) -> Path:
    path = Path(out_dir) / "STATUS.md"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(status_markdown(scale_name, out_dir))
    return path
