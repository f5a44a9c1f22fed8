"""Runs made outside the pipeline that are one of its jobs: a committed study run whose resolved
training config equals a job's, evaluated as the pipeline evaluates, gives that job its
evaluation instead of a retraining.

A study directory (``results/STUDY/RUN/``) keeps a run's ``config.json``, ``metrics.json``,
``progress.csv`` and its ``throwlab eval`` outputs (``*/metrics.json``), not its policy. A job whose
only output is its held-out evaluation can be taken from such a run when

- the run's config, read with the current code (:func:`throwlab.train.load_config`, which fills
  fields added since with their defaults), equals the job's field for field, what does not change
  what a run learns (prose, threads, the physics' device: :func:`~throwlab.reproduce.plan.learning_config`)
  aside; and
- one of its evaluations is the pipeline's protocol: mean and sampled actions, ``eval_episodes``
  targets, seed 10000, domain randomisation on, the job's target range, and a ``throwlab eval``
  command with no option that changes the robot or the throw (perturbations, another hand delay,
  a payload, another stability wait, no randomisation).

A job that also needs a heat map or a payload evaluation needs the policy, so it is trained.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from throwlab import presets
from throwlab.reproduce.plan import Scale, TrainJob, _output_paths, job_cfg, learning_config
from throwlab.train import load_config

NOT_THE_PROTOCOL = (
    "--perturb",
    "--release-delay-s",
    "--release-delay-jitter-s",
    "--no-randomization",
    "--compensate-latency",
    "--payload-kg",
    "--stability-wait-s",
    "--robustness",
    "--randomization-sweep",
    "--commands",
)
"""``throwlab eval`` options after which an evaluation is not the pipeline's."""


def _job_range(job: TrainJob) -> list[float]:
    if job.distance_m is None:
        return list(presets.GENERAL_RANGE_M[presets.get_preset(job.preset).robot])
    return [float(job.distance_m), float(job.distance_m)]


def protocol_evaluation(path: Path, job: TrainJob, scale: Scale) -> dict[str, Any] | None:
    """The ``{"mean", "sampled"}`` evaluation in the ``throwlab eval`` file at ``path`` if it is the
    pipeline's protocol for ``job`` (module docstring), else None."""
    try:
        data = json.loads(path.read_text())
        mean, sampled, command = data["mean"], data["sampled"], data["command"]
    except (OSError, json.JSONDecodeError, KeyError, TypeError):
        return None
    if not isinstance(command, str) or any(flag in command.split() for flag in NOT_THE_PROTOCOL):
        return None
    for part, sample in ((mean, False), (sampled, True)):
        if not isinstance(part, dict):
            return None
        if (
            part.get("episodes") != scale.eval_episodes
            or part.get("seed") != 10_000
            or part.get("domain_randomization") is not True
            or part.get("sample_actions") is not sample
            or [float(x) for x in part.get("target_r_range_m", [])] != _job_range(job)
        ):
            return None
    return {"mean": mean, "sampled": sampled}


def find_reusable(
    jobs: list[TrainJob], scale: Scale, roots: list[Path]
) -> dict[str, tuple[Path, Path, dict[str, Any]]]:
    """Job name -> (study run directory, evaluation file, its ``{"mean", "sampled"}``) for each of
    ``jobs`` that needs only its held-out evaluation and has a run under ``roots`` that is it
    (module docstring)."""
    wanted = {
        job.name: (job, learning_config(job_cfg(job, scale)))
        for job in jobs
        if set(_output_paths(job, scale, Path())) == {"eval"}
    }
    found: dict[str, tuple[Path, Path, dict[str, Any]]] = {}
    if not wanted:
        return found  # nothing to look for (every job evaluated): no config read
    for root in roots:
        for config in sorted(root.glob("**/config.json")):
            if any(part == "runs" for part in config.relative_to(root).parts):
                continue  # a pipeline's own runs (OUT/runs/JOB/), evaluated into its OUT/evals/
            try:
                cfg = learning_config(load_config(config))
            except ValueError:
                continue  # not a training config (or one this code cannot read): not a job
            for name, (job, job_dict) in wanted.items():
                if name in found or cfg != job_dict:
                    continue
                for evaluation in sorted(config.parent.glob("*/metrics.json")):
                    if (data := protocol_evaluation(evaluation, job, scale)) is not None:
                        found[name] = (config.parent, evaluation, data)
                        break
    return found


def reuse_study_runs(jobs: list[TrainJob], scale: Scale, out: Path, roots: list[Path], *, log=print) -> list[str]:
    """Write ``OUT/evals/JOB.json`` for each job without a current one (none, or a stale one, which
    is retired) that a study run under ``roots`` is (:func:`find_reusable`): its evaluation, the
    run's ``training`` record and ``reused_from`` (the run's directory). Returns the jobs given
    their evaluation so."""
    from throwlab.reproduce.pipeline import job_done, job_expectation, retire_stale, training_record, write_json

    evals_dir = out / "evals"
    # A job whose evaluation is stale (another robot model or budget) is missing too: its file retired first.
    missing = {job.name: job for job in jobs if not job_done(job, scale, out)}
    roots = [r for r in roots if r.is_dir()]
    reused = []
    for name, (run, _, data) in find_reusable(list(missing.values()), scale, roots).items():
        robot, budget, config = job_expectation(missing[name], scale)
        retire_stale([evals_dir / f"{name}.json"], None, robot, out, log, budget, config)
        if (training := training_record(run)) is not None:
            data["training"] = training
        data["reused_from"] = str(run)
        write_json(evals_dir / f"{name}.json", data)
        log(f"  {name}: the study run {run} is this job (same config, evaluated as here): its evaluation reused")
        reused.append(name)
    return reused
