"""Training: rsl_rl's ``OnPolicyRunner`` (unmodified) on :class:`ThrowEnv`, with the paper's curriculum.

The runner owns PPO, its TensorBoard logging and the rollout loop. throwlab adds, at each
iteration boundary (seen by a thin ``VecEnv`` wrapper after every ``num_steps_per_env`` steps):
the curriculum update from the iteration's episode statistics, a one-line progress report,
atomic checkpoints that also hold the curriculum and random-generator states, a per-iteration
CSV, and the torch thread count of each phase (one thread while the env steps, all while PPO
updates; see ``throwlab bench env``). rsl_rl's own per-iteration console report goes to
``rsl_rl.log`` in the run directory.

A distillation (``TrainCfg.distill_from``) runs rsl_rl's ``DistillationRunner`` (unmodified) in the
same loop: a student regressed onto a teacher's actions on the states it reaches itself.

The package: :mod:`~throwlab.train.cfg` (the typed config), :mod:`~throwlab.train.trainer` (the
iteration loop around rsl_rl's runner), :mod:`~throwlab.train.distill` (a distillation's teacher)
and :mod:`~throwlab.train.run` (run directories, train, resume).
"""

from throwlab.train.cfg import (
    CHECKPOINT_GLOB,
    DistillCfg,
    PPOCfg,
    StopCfg,
    TrainCfg,
    distributed_rank_cfg,
    load_config,
)
from throwlab.train.records import EvalRecord, IterationRecord, eta_s
from throwlab.train.run import new_run_dir, prepare_run_dir, resume, summary, train
from throwlab.train.trainer import (
    FINE_TUNE_START_LEARNING_RATE,
    Interrupted,
    StopTraining,
    Trainer,
    latest_checkpoint,
)

__all__ = [
    "CHECKPOINT_GLOB",
    "DistillCfg",
    "FINE_TUNE_START_LEARNING_RATE",
    "EvalRecord",
    "Interrupted",
    "IterationRecord",
    "PPOCfg",
    "StopCfg",
    "StopTraining",
    "TrainCfg",
    "Trainer",
    "distributed_rank_cfg",
    "eta_s",
    "latest_checkpoint",
    "load_config",
    "new_run_dir",
    "prepare_run_dir",
    "resume",
    "summary",
    "train",
]
