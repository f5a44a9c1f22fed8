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
    "humanoid-general-1to5m-robust",
    "quadruped_arm-distance-4m-gen3",
    "quadruped_arm-general-1to5m-gen3",
    "quadruped_arm-general-3to8m-robust",
    "humanoid-distance-4m-robust",
    "quadruped_arm-distance-4m-robust",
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


def runner_actor_cfg(runner) -> tuple[dict[str, Any], dict[str, list[str]]]:
    """(the actor's rsl_rl config, its observation groups as a policy file names them) of an rsl_rl
    runner: PPO's actor, or a distillation's student (a policy file calls it the actor)."""
    if "student" in runner.cfg:
        return runner.cfg["student"], {"actor": list(runner.cfg["obs_groups"]["student"])}
    return runner.cfg["actor"], runner.cfg["obs_groups"]


def save_policy(path: str | Path, runner, env, difficulty: Difficulty, meta: dict[str, Any]) -> Path:
    """Write the runner's actor (a distillation's student) as a policy file (atomically)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    actor = runner.alg.get_policy()
    actor_cfg, obs_groups = runner_actor_cfg(runner)
    data = {
        "format": FORMAT,
        "actor_cfg": actor_cfg,
        "obs_groups": obs_groups,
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


def with_latency_compensation(policy: Policy) -> Policy:
    """The policy run with the latency compensation on (``ThrowEnvCfg.compensate_latency``): its
    readings extrapolated to when its actions reach the drives and its release held by the
    actuation latency. For a policy trained without it (one trained with it is returned as it is);
    ``meta`` records that it was switched on afterwards."""
    if policy.env_cfg.compensate_latency:
        return policy
    return dataclasses.replace(
        policy,
        env_cfg=dataclasses.replace(policy.env_cfg, compensate_latency=True),
        meta={**policy.meta, "latency_compensation_added": True},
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
    data = safe_torch_load(path, "policy file")
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise ValueError(f"{path} is not a throwlab policy file (format {FORMAT})")
    # Evaluation, play and export run on the CPU backend whatever the policy was trained on (a
    # GPU run on MuJoCo Warp uses the same MJCF; the backends' parity is tested).
    missing = [k for k in _POLICY_KEYS if k not in data]
    if missing:
        raise ValueError(f"{path} is a damaged policy file: it lacks {', '.join(missing)}")
    problem = _policy_data_problem(data)
    if problem:
        raise ValueError(f"{path} is a damaged policy file: {problem}")
    try:
        env_cfg = ThrowEnvCfg.from_dict(data["env_cfg"])
    except (KeyError, TypeError, ValueError, AttributeError) as err:
        raise ValueError(f"{path} is a damaged policy file: its env config: {str(err)[:200]}") from None
    env_cfg = dataclasses.replace(env_cfg, sim_backend="mujoco_cpu", sim_device=None)
    layouts = data["observation_layouts"]
    try:
        actor = build_actor(
            data["actor_cfg"], data["obs_groups"], layouts, data["num_actions"], data["actor_state_dict"]
        )
    except (KeyError, TypeError, RuntimeError, ValueError, AttributeError) as err:  # weights and config that do not fit
        raise ValueError(f"{path} is a damaged policy file: its actor cannot be rebuilt ({str(err)[:200]})") from None
    try:
        difficulty = Difficulty.from_dict(data["difficulty"])
    except (ValueError, TypeError, KeyError) as err:
        raise ValueError(f"{path} is a damaged policy file: its difficulty: {str(err)[:200]}") from None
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


def _policy_data_problem(data: dict[str, Any]) -> str | None:
    """What is wrong with a policy file's contents (None: its parts have the shapes
    :func:`save_policy` writes): mappings where it writes mappings, a small positive action count,
    tensors for weights, each observation layout a group of contiguous named terms."""
    from throwlab.obs_layout import ObsLayout

    for key in ("actor_cfg", "obs_groups", "actor_state_dict", "env_cfg", "difficulty", "observation_layouts", "meta"):
        if not isinstance(data[key], dict):
            return f"its {key} is not a mapping"
    n = data["num_actions"]
    if not (isinstance(n, int) and not isinstance(n, bool) and 1 <= n <= 1024):
        return f"num_actions must be a count in [1, 1024], got {str(n)[:40]!r}"
    if not all(isinstance(k, str) and isinstance(v, torch.Tensor) for k, v in data["actor_state_dict"].items()):
        return "its actor_state_dict holds something other than named tensors"
    layouts = data["observation_layouts"]
    for group, layout in layouts.items():
        try:
            parsed = ObsLayout.from_dict(layout)
            stops = [t.start for t in parsed.terms[1:]] == [t.stop for t in parsed.terms[:-1]]
            ok = parsed.terms and parsed.terms[0].start == 0 and stops and layout["dim"] == parsed.dim
        except (KeyError, TypeError, AttributeError, ValueError):
            ok = False
        if not ok or not 1 <= parsed.dim <= 100_000:
            return f"its observation layout {str(group)[:40]!r} is not a list of contiguous terms of its dim"
    for role, groups in data["obs_groups"].items():
        if not (isinstance(groups, list) and groups and all(isinstance(g, str) and g in layouts for g in groups)):
            return f"its obs_groups[{str(role)[:40]!r}] must list observation groups the file has"
    if "actor" not in data["obs_groups"]:
        return "its obs_groups lack the actor's"
    return None


def safe_torch_load(path: str | Path, what: str) -> Any:
    """A file written by ``torch.save`` (a policy or checkpoint), read with torch's safe loader
    (``weights_only=True``): tensors and plain data only, so that a file that would run code when
    unpickled is refused before anything in it runs. A one-line error for a damaged or foreign file."""
    import pickle

    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except pickle.UnpicklingError as err:
        if "Weights only load failed" not in str(err):  # not a pickle at all
            raise ValueError(f"cannot read {what} {path}: {str(err)[:200]}") from None
        if "Unsupported operand" in str(err):  # bytes that are no pickle torch.save writes
            raise ValueError(
                f"cannot read {what} {path}: it is not a file torch.save wrote, or a damaged one"
            ) from None
        # torch's message names the refused object on the line that says "GLOBAL".
        named = [line.strip() for line in str(err).splitlines() if "GLOBAL" in line]
        raise ValueError(
            f"refused {what} {path}: it holds objects other than tensors and plain data, which could run "
            f"code when loaded; nothing in it was run" + (f" ({named[0][:160]})" if named else "")
        ) from None
    except Exception as err:  # a damaged or foreign file (torch raises many kinds)
        raise ValueError(f"cannot read {what} {path}: {str(err)[:200]}") from None


ACTOR_CLASSES = ("MLPModel", "RNNModel")
"""The rsl_rl network classes a policy file may name (a fixed registry, never an import path)."""
DISTRIBUTIONS = ("GaussianDistribution",)
"""The rsl_rl action distributions a policy file may name."""
_ACTOR_OPTIONS: dict[str, tuple[type, ...]] = {
    "hidden_dims": (list, tuple),
    "activation": (str,),
    "obs_normalization": (bool,),
    "distribution_cfg": (dict,),
    "rnn_type": (str,),
    "rnn_hidden_dim": (int,),
    "rnn_num_layers": (int,),
}


def checked_actor_cfg(actor_cfg: Any) -> tuple[type, dict[str, Any]]:
    """(rsl_rl class, its keyword arguments) for a policy file's actor config, checked against what
    throwlab writes: a class and distribution from :data:`ACTOR_CLASSES` and :data:`DISTRIBUTIONS`,
    known options of the right types; a ValueError naming what is wrong otherwise."""
    from rsl_rl import models

    if not isinstance(actor_cfg, dict):
        raise ValueError(f"actor_cfg must be a mapping, got {type(actor_cfg).__name__}")
    cfg = dict(actor_cfg)
    name = cfg.pop("class_name", None)
    if name not in ACTOR_CLASSES:
        raise ValueError(f"actor class {str(name)[:60]!r} is not one of {', '.join(ACTOR_CLASSES)}")
    for key, value in cfg.items():
        if key not in _ACTOR_OPTIONS:
            raise ValueError(f"unknown actor option {str(key)[:60]!r}")
        if not isinstance(value, _ACTOR_OPTIONS[key]) or (isinstance(value, bool) and bool not in _ACTOR_OPTIONS[key]):
            raise ValueError(f"actor option {key} has the wrong type ({type(value).__name__})")
    dims = cfg.get("hidden_dims", [])
    if not all(isinstance(d, int) and not isinstance(d, bool) and 1 <= d <= 65536 for d in dims) or len(dims) > 16:
        raise ValueError("actor option hidden_dims must be at most 16 sizes in [1, 65536]")
    dist = cfg.get("distribution_cfg")
    if dist is not None:
        if dist.get("class_name") not in DISTRIBUTIONS:
            raise ValueError(
                f"action distribution {str(dist.get('class_name'))[:60]!r} is not one of {', '.join(DISTRIBUTIONS)}"
            )
        if set(dist) - {"class_name", "init_std", "std_type"}:
            raise ValueError(
                f"unknown action distribution options: {', '.join(sorted(map(str, set(dist) - {'class_name', 'init_std', 'std_type'})))[:120]}"
            )
    return getattr(models, name), cfg


def build_actor(
    actor_cfg: dict[str, Any],
    obs_groups: dict[str, list[str]],
    layouts: dict[str, Any],
    num_actions: int,
    state_dict: dict[str, torch.Tensor] | None,
) -> torch.nn.Module:
    """A fresh rsl_rl actor (eval mode) from its config and weights (None: its initial weights)."""
    dummy = TensorDict(
        {group: torch.zeros(1, layout["dim"]) for group, layout in layouts.items()}, batch_size=[1], device="cpu"
    )
    cls, cfg = checked_actor_cfg(actor_cfg)
    actor = cls(dummy, obs_groups, "actor", num_actions, **cfg)
    if state_dict is not None:
        actor.load_state_dict(state_dict)
    actor.eval()
    return actor


def transfer_actor(source: Policy, actor: torch.nn.Module, env, *, drop: tuple[str, ...] = ()) -> None:
    """Start ``actor`` (a fresh rsl_rl MLP actor of ``env``'s policy group) from ``source``'s weights,
    in place: each observation term ``source`` observes is matched by name, a term it lacks gets
    zero weights (the actor computes what ``source`` computes) and its normaliser the statistics of
    ``env``'s current observations; the action distribution's std is kept; a policy made for other
    home targets is re-zeroed to ``env``'s (:func:`_rehome`). A one-line error for a
    policy of another robot, action set, network shape, or one that observes a term ``env`` lacks
    but those in ``drop`` (a distillation's student drops the teacher's privileged terms: their
    weights go, which is the source with those inputs at its normaliser's means)."""
    cfg = source.env_cfg
    if cfg.robot != env.cfg.robot or cfg.body_mode != env.cfg.body_mode:
        raise ValueError(
            f"cannot fine-tune a {cfg.robot} ({cfg.body_mode} body) policy as a {env.cfg.robot} "
            f"({env.cfg.body_mode} body) one"
        )
    target = actor.state_dict()
    weights = dict(source.actor.state_dict())
    if set(weights) != set(target):
        raise ValueError(
            "the policy's network is not this run's (another class or recurrent settings): fine-tune needs the same"
        )
    for key, value in weights.items():
        if key != "mlp.0.weight" and not key.startswith("obs_normalizer.") and value.shape != target[key].shape:
            raise ValueError(
                f"the policy's network is not this run's ({key} {tuple(value.shape)} vs {tuple(target[key].shape)})"
            )
    old_layout = source.observation_layouts["policy"]
    old_terms = {t["name"]: t for t in old_layout["terms"]}
    new_layout = env.layouts["policy"]
    lacking = sorted(set(old_terms) - {t.name for t in new_layout.terms} - set(drop))
    if lacking:
        raise ValueError(f"the policy observes {', '.join(lacking)}, which this run does not: fine-tune needs them")
    obs = env.get_observations()["policy"].to(torch.float32)
    w_old, w_new = weights["mlp.0.weight"], torch.zeros_like(target["mlp.0.weight"])
    norm = {k: target[f"obs_normalizer.{k}"].clone() for k in ("_mean", "_var", "_std")}
    for t in new_layout.terms:
        new = slice(t.start, t.stop)
        if t.name in old_terms:
            o = old_terms[t.name]
            if o["stop"] - o["start"] != t.stop - t.start:
                raise ValueError(
                    f"the policy's term {t.name} has {o['stop'] - o['start']} entries, this run's {t.stop - t.start}"
                )
            old = slice(o["start"], o["stop"])
            w_new[:, new] = w_old[:, old]
            for k in norm:
                norm[k][:, new] = weights[f"obs_normalizer.{k}"][:, old]
        else:
            norm["_mean"][:, new] = obs[:, new].mean(0)
            norm["_var"][:, new] = obs[:, new].var(0, unbiased=False)
            norm["_std"][:, new] = norm["_var"][:, new].sqrt()
    weights["mlp.0.weight"] = w_new
    _rehome(weights, norm, new_layout, source, env)
    weights.update({f"obs_normalizer.{k}": v for k, v in norm.items()})
    actor.load_state_dict(weights)


def _rehome(weights: dict, norm: dict, layout, source: Policy, env) -> None:
    """A policy made for other home targets (``pose`` vs ``standing``) starts commanding the same
    absolute joint targets and reading the same normalised inputs, in place: with d = h_env − h_policy
    (rad) per joint, the zero action moves by d, so each action column's output bias moves by
    −d / s (s its scale in rad) and the action terms' normaliser means likewise; ``joint_pos_rel`` = q − h
    moves by −d, its normaliser mean likewise."""
    from throwlab.robots.loader import load_model

    old_home = torch.as_tensor(load_model(source.env_cfg.robot_spec).key("home").ctrl, dtype=torch.float64)
    d = env.home_joint_pos.to(torch.float64) - old_home
    if not bool(d.abs().gt(0).any()):
        return
    scale = env.action_scales_rad()
    shift = torch.zeros(env.num_actions, dtype=torch.float64)
    # A column of scale 0 (a body the curriculum has not yet given actions) cannot move its target.
    shift[:-1] = torch.where(scale > 0, d[env.action_joint_ids] / scale.clamp(min=1e-12), 0.0)
    out_bias = [k for k in weights if k.startswith("mlp.") and k.endswith(".bias")][-1]
    weights[out_bias] = weights[out_bias] - shift.to(weights[out_bias].dtype)
    # joint_history holds (joint_pos_rel, joint_vel) as observed, so its positions move by −d too.
    pos_scale = layout.term("joint_pos_rel").scale
    by_term = {
        "joint_pos_rel": -d,
        "prev_action": -shift,
        "action_history": -shift,
        "joint_history": torch.cat((-d * pos_scale, torch.zeros_like(d))),
    }
    for t in layout.terms:
        if t.name in by_term:
            delta = by_term[t.name].repeat((t.stop - t.start) // len(by_term[t.name])) * t.scale
            norm["_mean"][:, t.start : t.stop] += delta.to(norm["_mean"].dtype)


def shipped_metrics(name: str) -> dict[str, Any]:
    return json.loads((shipped_path(name).parent / "metrics.json").read_text())


def promised_r_range_m(name_or_path: str | Path) -> tuple[float, float] | None:
    """The target distance range (m) a shipped policy's name promises (``…-3to8m``: 3–8 m), as its
    shipped evaluation ran; None for a policy file (its final training range is its own)."""
    if str(name_or_path) not in SHIPPED:
        return None
    lo, hi = shipped_metrics(str(name_or_path))["eval"]["target_r_range_m"]
    return float(lo), float(hi)
