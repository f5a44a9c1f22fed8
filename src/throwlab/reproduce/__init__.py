"""``throwlab reproduce``: train every configuration of the paper, evaluate, draw, write ``REPORT.md``.

Every configuration is trained with two methods (:data:`~throwlab.reproduce.plan.METHODS`): the
paper's (its Tables II–III) and throwlab's (the presets), at the same budget and seeds.

A run is a list of jobs, each with its own directory under ``OUT/runs/`` (training) or file under
``OUT/evals/`` (evaluation). A job whose result exists is skipped and a training job with
checkpoints resumes from its latest one, so a killed reproduction continues where it stopped.
Figures go to ``OUT/figures/``, the report to ``OUT/REPORT.md`` with the command that made it.

Every result records the robot's actuator model (:data:`throwlab.robots.specs.ACTUATOR_MODELS`).
An evaluation, heat map, capacity probe or run made with another model than the pipeline's (for
the quadruped: any made before models were recorded, with its retired 10 / 12 rad/s arm) is stale:
it is moved to ``OUT/evals/stale/`` or ``OUT/runs/stale/`` and made again.

Scales: ``smoke`` (a few minutes; used by a test; its numbers mean nothing), ``cpu`` (what this
project runs on a 2-core machine and commits under ``results/``; 3 seeds), ``paper`` (the paper's
4096 envs, 1500 iterations and 5 seeds, for a GPU machine).

The package: :mod:`~throwlab.reproduce.plan` (scales, jobs, the paper's numbers),
:mod:`~throwlab.reproduce.pipeline` (train, evaluate, cache, status),
:mod:`~throwlab.reproduce.cluster` (the same jobs as tasks on a Ray cluster, ``--ray``),
:mod:`~throwlab.reproduce.stats`, :mod:`~throwlab.reproduce.figures` and
:mod:`~throwlab.reproduce.report` (``REPORT.md``'s text).
"""

from throwlab.reproduce.pipeline import reproduce, status_markdown, write_status
from throwlab.reproduce.plan import HEATMAP_R_M, SCALES, Scale, TrainJob, job_cfg, recorded_actuator_model, train_jobs
from throwlab.reproduce.stats import full_minus_arm, full_wins_share

__all__ = [
    "HEATMAP_R_M",
    "SCALES",
    "Scale",
    "TrainJob",
    "full_minus_arm",
    "full_wins_share",
    "job_cfg",
    "recorded_actuator_model",
    "reproduce",
    "status_markdown",
    "train_jobs",
    "write_status",
]
