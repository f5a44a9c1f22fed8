"""A training run's typed config (PPO, stop rule, schedule; JSON round trip) and loading it from a file."""

from __future__ import annotations

import copy
import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from throwlab import curriculum as cur
from throwlab.config_check import check_r_range, coerce_fields, name_list, section
from throwlab.tasks.throw import ThrowEnvCfg

CHECKPOINT_GLOB = "model_*.pt"


@dataclass(frozen=True, kw_only=True)
class PPOCfg:
    """rsl_rl PPO settings; the defaults are the paper's (§III-E) where it gives them."""

    hidden_dims: tuple[int, ...] = (256, 128, 64)
    """Actor and critic MLP hidden layers (paper: [256, 128, 64])."""
    activation: str = "elu"
    gru: bool = False
    """Recurrent (GRU) actor and critic instead of MLPs (paper: optional, off in the final setup)."""
    gru_hidden_dim: int = 256
    init_noise_std: float = 0.5
    """Initial action noise std (paper: 0.5)."""
    final_noise_std: float | None = None
    """If set, the learned action std is capped by a line from ``init_noise_std`` (first iteration)
    to this value (last iteration), applied at every iteration boundary (None: the paper's free std;
    with entropy 0 it stays near its initial value)."""
    clip_param: float = 0.15
    num_steps_per_env: int = 26
    """Rollout length per env and iteration (paper: 26)."""
    entropy_coef: float = 0.0
    gamma: float = 0.99
    lam: float = 0.93
    """GAE λ (paper: 0.93)."""
    num_mini_batches: int = 6
    num_learning_epochs: int = 5
    """rsl_rl's default (the paper keeps legged_gym's 5)."""
    learning_rate: float = 1e-3
    schedule: str = "adaptive"
    desired_kl: float = 0.01
    value_loss_coef: float = 1.0
    max_grad_norm: float = 1.0
    obs_normalization: bool = True
    """rsl_rl's empirical observation normaliser (saved with the model)."""

    def __post_init__(self) -> None:
        if not self.init_noise_std > 0 or (self.final_noise_std is not None and not self.final_noise_std > 0):
            raise ValueError("init_noise_std and final_noise_std must be > 0")
        if not self.hidden_dims or any(int(d) < 1 for d in self.hidden_dims):
            raise ValueError(f"hidden_dims must be one or more layer widths >= 1, got {list(self.hidden_dims)}")
        if self.gru_hidden_dim < 1:
            raise ValueError(f"gru_hidden_dim must be >= 1, got {self.gru_hidden_dim}")
        if not 0.0 < self.gamma <= 1.0:
            raise ValueError(f"gamma (the discount) must be in (0, 1], got {self.gamma}")
        if not 0.0 <= self.lam <= 1.0:
            raise ValueError(f"lam (GAE λ) must be in [0, 1], got {self.lam}")
        for name in ("clip_param", "learning_rate", "max_grad_norm"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)}")
        for name in ("entropy_coef", "value_loss_coef"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"{name} must be >= 0, got {getattr(self, name)}")
        if self.num_steps_per_env < 1 or self.num_learning_epochs < 1 or self.num_mini_batches < 1:
            raise ValueError("num_steps_per_env, num_learning_epochs and num_mini_batches must be >= 1")
        if self.schedule not in ("adaptive", "fixed"):
            raise ValueError(
                f"schedule must be 'adaptive' or 'fixed' (rsl_rl's learning-rate schedules), got {self.schedule!r}"
            )
        if self.schedule == "adaptive" and not self.desired_kl > 0:
            raise ValueError(f"desired_kl must be > 0 with the adaptive schedule, got {self.desired_kl}")

    def to_rsl_rl(self, *, save_interval: int) -> dict[str, Any]:
        """The train config dict of rsl_rl 5.x."""
        model: dict[str, Any] = {
            "class_name": "RNNModel" if self.gru else "MLPModel",
            "hidden_dims": list(self.hidden_dims),
            "activation": self.activation,
            "obs_normalization": self.obs_normalization,
        }
        if self.gru:
            model.update({"rnn_type": "gru", "rnn_hidden_dim": self.gru_hidden_dim, "rnn_num_layers": 1})
        actor = dict(model, distribution_cfg={"class_name": "GaussianDistribution", "init_std": self.init_noise_std})
        return {
            "num_steps_per_env": self.num_steps_per_env,
            "save_interval": save_interval,
            "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
            "algorithm": {
                "class_name": "PPO",
                "num_learning_epochs": self.num_learning_epochs,
                "num_mini_batches": self.num_mini_batches,
                "learning_rate": self.learning_rate,
                "schedule": self.schedule,
                "gamma": self.gamma,
                "lam": self.lam,
                "entropy_coef": self.entropy_coef,
                "desired_kl": self.desired_kl,
                "max_grad_norm": self.max_grad_norm,
                "value_loss_coef": self.value_loss_coef,
                "use_clipped_value_loss": True,
                "clip_param": self.clip_param,
                "optimizer": "adamw",
            },
            "actor": actor,
            "critic": model,
        }


@dataclass(frozen=True, kw_only=True)
class DistillCfg:
    """rsl_rl ``Distillation`` settings (``TrainCfg.distill_from``): the student's actions drive the
    rollout (DAgger: sampled from its Gaussian, the teacher's std), the teacher labels each state
    with its mean action, and the student's mean regresses onto the labels."""

    num_learning_epochs: int = 5
    """Passes over each rollout."""
    gradient_length: int | None = None
    """Rollout steps (each every env's) whose summed losses make one gradient step; it must divide
    ``num_learning_epochs`` × the rollout length. None: half the rollout where its length is even
    (26 steps: 13, two gradient steps a pass), else the whole rollout."""
    learning_rate: float = 5e-4
    """Adam's learning rate (rsl_rl's default 1e-3 halved: the student starts at the teacher's weights)."""
    max_grad_norm: float = 1.0
    loss_type: str = "mse"
    """mse or huber (rsl_rl's two)."""

    def __post_init__(self) -> None:
        if self.num_learning_epochs < 1 or (self.gradient_length is not None and self.gradient_length < 1):
            raise ValueError("distill.num_learning_epochs and distill.gradient_length must be >= 1")
        for name in ("learning_rate", "max_grad_norm"):
            if not getattr(self, name) > 0:
                raise ValueError(f"distill.{name} must be > 0, got {getattr(self, name)}")
        if self.loss_type not in ("mse", "huber"):
            raise ValueError(f"distill.loss_type must be 'mse' or 'huber' (rsl_rl's), got {self.loss_type!r}")

    def resolved_gradient_length(self, rollout_steps: int) -> int:
        """:attr:`gradient_length` for a rollout of ``rollout_steps`` steps."""
        if self.gradient_length is not None:
            return self.gradient_length
        return rollout_steps // 2 if rollout_steps % 2 == 0 else rollout_steps

    def to_rsl_rl(self, ppo: PPOCfg, *, student: dict[str, Any], teacher: dict[str, Any], save_interval: int) -> dict:
        """The train config dict of rsl_rl 5.x's ``DistillationRunner``: the student observes the
        ``policy`` group, the teacher the ``teacher`` group (the policy group and its privileged terms)."""
        return {
            "num_steps_per_env": ppo.num_steps_per_env,
            "save_interval": save_interval,
            "obs_groups": {"student": ["policy"], "teacher": ["teacher"]},
            "algorithm": {
                "class_name": "Distillation",
                "num_learning_epochs": self.num_learning_epochs,
                "gradient_length": self.resolved_gradient_length(ppo.num_steps_per_env),
                "learning_rate": self.learning_rate,
                "max_grad_norm": self.max_grad_norm,
                "loss_type": self.loss_type,
                "optimizer": "adam",
            },
            "student": student,
            "teacher": teacher,
        }


@dataclass(frozen=True, kw_only=True)
class StopCfg:
    """Optional early stop when the run first meets a target (used by ``throwlab bench train``)."""

    throw_error_m: float | None = None
    """Stop once the iteration's mean throw error ≤ this (m) ..."""
    stability: float = 0.9
    """... with at least this share of stable episodes ..."""
    require_final_difficulty: bool = True
    """... and the curriculum at its final difficulty (full body, final wait, full distance range)."""
    stop_at_target: bool = True
    """Stop there (False: record the first iteration that met it, ``first_target_met``, and train on
    to the budget, e.g. to ship the finished policy of a benchmark run)."""
    every_target: bool = False
    """The target counts every held-out target (``throwlab bench train``): its E is the evaluation's
    E over every target (a target not thrown a miss by the ball's distance from it,
    :attr:`~throwlab.evaluate.EvalResult.mean_target_error_m`) and at least ``min_thrown`` of the
    targets must be thrown at (held-out evaluations only: needs ``eval_every``); False: E over the
    throws that happened."""
    min_thrown: float = 0.99
    """With ``every_target``: the least share of held-out targets thrown at."""
    max_minutes: float | None = None
    """Stop once the run's training time (evaluations excluded) reaches this many minutes (a
    wall-clock budget, e.g. ``throwlab bench train --task general``), whether or not the target was met."""

    def __post_init__(self) -> None:
        if self.max_minutes is not None and not self.max_minutes > 0:
            raise ValueError(f"max_minutes must be > 0, got {self.max_minutes}")
        if not 0.0 <= self.min_thrown <= 1.0:
            raise ValueError(f"min_thrown must be in [0, 1], got {self.min_thrown}")


@dataclass(frozen=True, kw_only=True)
class TrainCfg:
    """One training run: env, PPO, curriculum and the loop around them."""

    preset: str = "quadruped_arm-distance-full"
    env: ThrowEnvCfg = field(default_factory=ThrowEnvCfg)
    ppo: PPOCfg = field(default_factory=PPOCfg)
    curriculum: cur.CurriculumCfg = field(default_factory=cur.CurriculumCfg)
    max_iterations: int = 200
    """PPO iterations."""
    save_every: int = 25
    """Checkpoint period (iterations); the last iteration is always saved."""
    rollout_torch_threads: int = 1
    """torch intra-op threads while the env steps (small tensors: 1 leaves the cores to physics)."""
    update_torch_threads: int = 0
    """torch intra-op threads during the PPO update (0: all CPUs)."""
    stop: StopCfg = field(default_factory=StopCfg)
    eval_every: int = 0
    """Evaluate the deterministic policy on held-out targets every this many iterations (0: never);
    the evaluation's wall time is excluded from the run's training time."""
    eval_episodes: int = 256
    """Episodes (held-out targets, domain randomisation on) per evaluation."""
    eval_seed: int = 20_000
    """Seed of the evaluation targets (training uses the env seed)."""
    eval_r_range_m: tuple[float, float] | None = None
    """Target distance range (m) of the periodic evaluation (None: the curriculum's current range;
    the general benchmark fixes the paper's, e.g. 3–8 m for the quadruped)."""
    eval_sampled: bool = False
    """Also evaluate with actions sampled from the policy's Gaussian, and judge the stop target's
    stability by them (the paper's protocol for stability)."""
    eval_deployed: bool = False
    """Evaluate with the privileged displacement observation replaced by noise in every env, as a
    deployed policy sees it, even while the training's fade is still in progress."""
    init_policy: str | None = None
    """Fine-tune: start the actor from this policy (a shipped name or a ``policy.pt`` path) instead
    of random weights, its observation terms matched by name (terms it lacks start with zero
    weights), and hold the curriculum at its end (the policy was trained through it). The critic
    starts afresh. None: train from scratch."""
    critic_warmup_iterations: int = 0
    """With ``init_policy``: the first N iterations train the critic alone (the actor frozen), so that
    the fine-tune's first actor updates follow a value function of the policy, not a random one.
    With the adaptive schedule, the first actor update starts at its lowest learning rate (1e-5)
    and the schedule raises it as the KL allows (a trained actor's first update at 1e-3 overshoots)."""
    distill_from: str | None = None
    """Distil: train a student (this run's policy, observing what a robot can give it) to act as this
    teacher does (a ``policy.pt`` trained with ``env.observe_robot_physics``), with rsl_rl's
    ``Distillation`` instead of PPO. The student observes the teacher's terms but the privileged ones,
    starts from the teacher's weights (the privileged inputs held at their normaliser's means), and
    the curriculum is held at its end. None: PPO."""
    distill: DistillCfg = field(default_factory=DistillCfg)
    """With ``distill_from``: the distillation's settings."""
    variation_ramp_iterations: int = 0
    """A range curriculum for the robot variation (``env.robot_variation``, e.g. ``--robust``): every
    env's robot starts at its model and moves linearly to its full draw over this many iterations
    after the critic warm-up (spread = (iteration − warm-up) / N, clipped to [0, 1]; each env keeps
    its own direction). A fine-tune then starts where its policy is accurate and meets the far
    robots gradually. 0: the full draw from the first iteration."""
    notes: str = ""
    """Where this preset departs from the paper, and why."""

    def __post_init__(self) -> None:
        if self.max_iterations < 1:
            raise ValueError(f"max_iterations must be >= 1, got {self.max_iterations}")
        if self.save_every < 1:
            raise ValueError(f"save_every must be >= 1, got {self.save_every}")
        if self.rollout_torch_threads < 1 or self.update_torch_threads < 0:
            raise ValueError("rollout_torch_threads must be >= 1 and update_torch_threads >= 0")
        if self.critic_warmup_iterations < 0 or (self.critic_warmup_iterations and not self.init_policy):
            raise ValueError("critic_warmup_iterations must be >= 0, and > 0 only with init_policy (a fine-tune)")
        if self.distill_from is not None:
            if self.init_policy:
                raise ValueError("distill_from starts the student from its teacher: drop init_policy")
            if self.env.observe_robot_physics:
                raise ValueError(
                    "a student (distill_from) observes what a robot gives it: env.observe_robot_physics must be off"
                )
            steps = self.distill.num_learning_epochs * self.ppo.num_steps_per_env
            length = self.distill.resolved_gradient_length(self.ppo.num_steps_per_env)
            if steps % length:
                raise ValueError(
                    f"distill.gradient_length ({length}) must divide distill.num_learning_epochs "
                    f"x ppo.num_steps_per_env ({steps})"
                )
        if self.variation_ramp_iterations < 0:
            raise ValueError(f"variation_ramp_iterations must be >= 0, got {self.variation_ramp_iterations}")
        if self.variation_ramp_iterations and self.env.robot_variation.is_nominal:
            raise ValueError("variation_ramp_iterations ramps a robot variation: use it with one (e.g. --robust)")
        if self.env.observe_robot_physics and self.env.robot_variation.is_nominal:
            raise ValueError(
                "a teacher (observe_robot_physics) observes a robot variation: train it with one (--robust)"
            )
        if self.eval_every < 0 or self.eval_episodes < 1:
            raise ValueError("eval_every must be >= 0 and eval_episodes >= 1")
        if self.stop.every_target and not self.eval_every:
            raise ValueError("stop.every_target counts held-out targets: it needs eval_every > 0")
        if self.eval_r_range_m is not None:
            check_r_range(self.eval_r_range_m)

    @property
    def continues_policy(self) -> bool:
        """The run starts from a trained policy (a fine-tune or a distillation): its curriculum is held at its end."""
        return bool(self.init_policy or self.distill_from)

    def to_dict(self) -> dict[str, Any]:
        data = dataclasses.asdict(self)
        data["env"] = self.env.to_dict()
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainCfg:
        if not isinstance(data, dict):
            raise ValueError(f"a training config must be a JSON object, got {type(data).__name__}")
        data = copy.deepcopy(data)
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known, key=str)
        if unknown:
            raise ValueError(f"unknown TrainCfg keys: {name_list(unknown)}")
        data = coerce_fields(cls, data)
        data["env"] = ThrowEnvCfg.from_dict(section(data, "env", ""))
        for key, sub in (
            ("ppo", PPOCfg),
            ("curriculum", cur.CurriculumCfg),
            ("stop", StopCfg),
            ("distill", DistillCfg),
        ):
            part = section(data, key, "")
            unknown = sorted(set(part) - {f.name for f in dataclasses.fields(sub)}, key=str)
            if unknown:
                raise ValueError(f"unknown {key} keys: {name_list(unknown)}")
            data[key] = sub(**coerce_fields(sub, part, f"{key}."))
        return cls(**data)


def load_config(path: str | Path) -> TrainCfg:
    """A training config from a JSON file (a run's ``config.json``, ``throwlab tune report``'s), or a
    one-line error."""
    if not Path(path).is_file():
        raise ValueError(f"no training config file at {path}")
    try:
        return TrainCfg.from_dict(json.loads(Path(path).read_text()))
    except (json.JSONDecodeError, TypeError, KeyError, AttributeError) as err:
        raise ValueError(f"{path} is not a valid training config: {err}") from None


def distributed_rank_cfg(cfg: TrainCfg, environ) -> tuple[TrainCfg, int, int]:
    """(this process's config, global rank, world size) under ``torchrun`` (WORLD_SIZE > 1).

    rsl_rl's distributed mode (unmodified) reads the same variables, averages gradients over the
    processes with NCCL and requires each to run on ``cuda:LOCAL_RANK``: so each process
    simulates its own ``num_envs`` worlds on MuJoCo Warp on its GPU, with its own env seed
    (seed + rank) so the processes see different targets. The curriculum follows each process's
    own statistics. Without torchrun: the config unchanged, rank 0 of 1.
    """
    world = int(environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return cfg, 0, 1
    rank, local = int(environ.get("RANK", "0")), int(environ.get("LOCAL_RANK", "0"))
    if cfg.env.sim_backend != "mujoco_warp":
        raise ValueError(
            "multi-GPU training (torchrun, WORLD_SIZE > 1) needs the GPU backend: add --sim warp "
            "(rsl_rl's distributed mode runs on CUDA with NCCL)"
        )
    env = dataclasses.replace(cfg.env, sim_device=f"cuda:{local}", seed=cfg.env.seed + rank)
    return dataclasses.replace(cfg, env=env), rank, world
