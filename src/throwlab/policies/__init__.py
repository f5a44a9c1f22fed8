"""Trained policies as small files: the actor, its observation layout and the env it was trained in.

A policy file (``policy.pt``) holds the rsl_rl actor's weights (normaliser included), the rsl_rl
actor config to rebuild it, the observation layouts, the resolved env config and the final
curriculum difficulty. Shipped policies live in ``throwlab/policies/shipped/NAME/`` with a
``metrics.json`` written by :func:`throwlab.evaluate.evaluate_policy`.
"""

from __future__ import annotations

import dataclasses
import json
from importlib import resources
from pathlib import Path
from typing import Any

import torch
from tensordict import TensorDict

from throwlab.curriculum import Difficulty
from throwlab.robots.specs import check_actuator_model, get_robot_spec
from throwlab.tasks.throw import ThrowEnvCfg

FORMAT = "throwlab-policy-1"
SHIPPED = (
    "quadruped_arm-distance-4m",
    "quadruped_arm-general-3to8m",
    "quadruped_arm-general-3to8m-delay",
    "humanoid-distance-4m",
    "humanoid-general-1to5m",
    "humanoid-general-1to5m-delay",
)
DEFAULT_SHIPPED = "quadruped_arm-distance-4m"


@dataclasses.dataclass
class Policy:
    """A deterministic throwing policy: observations (TensorDict) → actions (N, num_actions)."""

    actor: torch.nn.Module
    env_cfg: ThrowEnvCfg
    difficulty: Difficulty
    """The curriculum's final knobs the policy was trained to."""
    observation_layouts: dict[str, Any]
    meta: dict[str, Any]
    actor_cfg: dict[str, Any] | None = None
    """rsl_rl's actor config (class_name, hidden dims, recurrent settings)."""
    displacement_samples: torch.Tensor | None = dataclasses.field(default=None, init=False, repr=False, compare=False)
    """Quantiles of the true displacement E (m) over the policy's own episodes under ``env_cfg``,
    which the deployed displacement observation's noise is drawn from: filled once by
    :func:`throwlab.evaluate.displacement_distribution` (a copy made by ``dataclasses.replace``,
    e.g. with another env config, starts without them)."""

    @torch.inference_mode()
    def __call__(self, obs: TensorDict) -> torch.Tensor:
        return self.actor(obs)

    @torch.inference_mode()
    def sample(self, obs: TensorDict) -> torch.Tensor:
        """Actions drawn from the policy's Gaussian (torch's global generator), as in training."""
        return self.actor(obs, stochastic_output=True)

    def reset(self, dones: torch.Tensor | None = None) -> None:
        """Clear a recurrent actor's memory where an episode ended, or all of it (None; no-op for MLPs).

        Start every rollout with ``reset()``: the memory's batch size is that of the last rollout."""
        self.actor.reset(None if dones is None else dones.bool())


def save_policy(path: str | Path, runner, env, difficulty: Difficulty, meta: dict[str, Any]) -> Path:
    """Write the runner's actor as a policy file (atomically)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    actor = runner.alg.get_policy()
    data = {
        "format": FORMAT,
        "actor_cfg": runner.cfg["actor"],
        "obs_groups": runner.cfg["obs_groups"],
        "num_actions": env.num_actions,
        "actor_state_dict": {k: v.detach().cpu().clone() for k, v in actor.state_dict().items()},
        "env_cfg": env.cfg.to_dict(),
        "difficulty": difficulty.to_dict(),
        "observation_layouts": env.observation_layouts(),
        "meta": meta,
    }
    tmp = path.with_name(path.name + ".tmp")
    torch.save(data, tmp)
    tmp.replace(path)
    return path


def on_actuator_model(policy: Policy, actuator_model: str | None, *, allow_mismatch: bool = False) -> Policy:
    """The policy set to run on ``actuator_model`` (None: its own, the policy itself).

    Another model than the one it was trained with is a different robot: refused with a one-line
    error unless ``allow_mismatch`` (then warned). The trained model stays in ``meta``.
    """
    trained = policy.env_cfg.resolved_actuator_model
    if actuator_model is None or actuator_model == trained:
        return policy
    get_robot_spec(policy.env_cfg.robot, actuator_model)  # a model the robot has
    check_actuator_model(trained, actuator_model, what="the policy", allow_mismatch=allow_mismatch)
    return dataclasses.replace(
        policy,
        env_cfg=dataclasses.replace(policy.env_cfg, actuator_model=actuator_model),
        meta={**policy.meta, "trained_actuator_model": trained},
    )


def shipped_path(name: str) -> Path:
    if name not in SHIPPED:
        raise ValueError(f"unknown shipped policy {name!r}; choose one of: {', '.join(SHIPPED)}")
    return Path(str(resources.files("throwlab.policies") / "shipped" / name / "policy.pt"))


def load_policy(name_or_path: str | Path) -> Policy:
    """A shipped policy by name, or a policy file by path."""
    path = shipped_path(str(name_or_path)) if str(name_or_path) in SHIPPED else Path(name_or_path)
    if not path.exists():
        raise FileNotFoundError(f"no policy file at {path}")
    try:
        data = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as err:  # a damaged or foreign file
        raise ValueError(f"cannot read policy file {path}: {err}") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path} is not a throwlab policy file (format {FORMAT})")
    # Evaluation, play and export run on the CPU backend whatever the policy was trained on (a
    # GPU run on MuJoCo Warp uses the same MJCF; the backends' parity is tested).
    missing = [k for k in _POLICY_KEYS if k not in data]
    if missing:
        raise ValueError(f"{path} is a damaged policy file: it lacks {', '.join(missing)}")
    env_cfg = dataclasses.replace(ThrowEnvCfg.from_dict(data["env_cfg"]), sim_backend="mujoco_cpu", sim_device=None)
    layouts = data["observation_layouts"]
    try:
        actor = build_actor(
            data["actor_cfg"], data["obs_groups"], layouts, data["num_actions"], data["actor_state_dict"]
        )
    except (KeyError, TypeError, RuntimeError, ValueError) as err:  # weights and config that do not fit
        raise ValueError(f"{path} is a damaged policy file: its actor cannot be rebuilt ({err})") from None
    try:
        difficulty = Difficulty.from_dict(data["difficulty"])
    except ValueError as err:
        raise ValueError(f"{path} is a damaged policy file: {err}") from None
    return Policy(actor, env_cfg, difficulty, layouts, data["meta"], dict(data["actor_cfg"]))


_POLICY_KEYS = (
    "actor_cfg",
    "obs_groups",
    "num_actions",
    "actor_state_dict",
    "env_cfg",
    "difficulty",
    "observation_layouts",
    "meta",
)
"""What :func:`save_policy` writes (besides ``format``)."""


def build_actor(
    actor_cfg: dict[str, Any],
    obs_groups: dict[str, list[str]],
    layouts: dict[str, Any],
    num_actions: int,
    state_dict: dict[str, torch.Tensor] | None,
) -> torch.nn.Module:
    """A fresh rsl_rl actor (eval mode) from its config and weights (None: its initial weights)."""
    from rsl_rl.utils import resolve_callable

    dummy = TensorDict(
        {group: torch.zeros(1, layout["dim"]) for group, layout in layouts.items()}, batch_size=[1], device="cpu"
    )
    cfg = dict(actor_cfg)
    cls = resolve_callable(cfg.pop("class_name"))
    actor = cls(dummy, obs_groups, "actor", num_actions, **cfg)
    if state_dict is not None:
        actor.load_state_dict(state_dict)
    actor.eval()
    return actor


def shipped_metrics(name: str) -> dict[str, Any]:
    return json.loads((shipped_path(name).parent / "metrics.json").read_text())
