"""What the reproduction runs: its scales, its jobs and their configs and output paths, and the paper's numbers it is compared with."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from throwlab import presets
from throwlab import train as tr
from throwlab.robots.specs import UNRECORDED_ACTUATOR_MODEL, UNRECORDED_HOME_TARGETS

ROBOTS = ("quadruped_arm", "humanoid")
MODES = ("full", "arm")
METHODS = ("throwlab", "paper")
"""The reproduction's two methods, in the order their jobs run. ``paper``: every value of the
paper's Tables II–III (its PPO exploration, std 0.5 and desired KL 0.02, its observations and
rewards: :func:`throwlab.presets.make_preset` with ``cpu_exploration`` and ``efficiency_changes``
off). ``throwlab``: the current presets as ``throwlab train --preset`` builds them."""

# The paper's numbers (Munn et al., Tables "Error for General Policies", "Stability", ablation).
PAPER_GENERAL_ERROR_M = {
    ("humanoid", "arm", "stable"): (1.361, 0.342),
    ("humanoid", "full", "stable"): (0.914, 0.143),
    ("quadruped_arm", "arm", "all"): (0.740, 0.014),
    ("quadruped_arm", "full", "all"): (0.550, 0.013),
    ("quadruped_arm", "full", "stable"): (1.092, 0.066),
}
PAPER_STABILITY_PCT = {
    ("humanoid", "general"): (84.2, 5.89),
    ("quadruped_arm", "general"): (81.8, 3.4),
    ("humanoid", 4.0): (98.1, 1.7),
    ("humanoid", 8.0): (29.0, 38.1),
    ("humanoid", 12.0): (48.3, 48.0),
    ("humanoid", 16.0): (79.1, 18.9),
    ("quadruped_arm", 3.0): (91.1, 1.7),
    ("quadruped_arm", 14.0): (88.6, 4.7),
    ("quadruped_arm", 25.0): (66.1, 1.5),
    ("quadruped_arm", 35.0): (10.0, 11.7),
}
PAPER_ABLATION_PCT = {"projectile_prediction": (55.2, 84.2), "sparse_stability_reward": (1.0, -3.7)}
PAPER_FULL_WINS_SHARE = 0.99
HEATMAP_R_M = {"humanoid": 5.0, "quadruped_arm": 8.0}
HEADLINE_TARGETS = (
    {"robot": "quadruped_arm", "what": "distance35", "bar": 1.0},
    {"robot": "quadruped_arm", "what": "distance25", "bar": 0.8},
    {"robot": "quadruped_arm", "what": "general", "bar": 0.30, "stable": 0.99},
    {"robot": "humanoid", "what": "general", "bar": 0.20, "stable": 0.99},
    {"robot": "quadruped_arm", "what": "full_wins_share", "bar": 0.90},
    {"robot": "humanoid", "what": "full_wins_share", "bar": 0.90},
)
"""What the report's headline holds throwlab's method to (means over seeds): E (m) of the full-body
policy of a distance or the general task and its stability (sampled actions), or the share of
heat-map bins where the full body is more accurate than the arm."""
CAPACITY_JOINTS = ("arm", "full")
PAYLOAD_KG = 1.25


@dataclass(frozen=True, kw_only=True)
class Scale:
    name: str
    iterations: int | None
    """PPO iterations per run (None: the preset's)."""
    num_envs: int | None
    seeds: tuple[int, ...]
    distances_m: dict[str, tuple[float, ...]]
    eval_episodes: int
    heatmap_bins: tuple[int, int]
    """(φ bins, θ̃ bins) of the polar heat map."""
    heatmap_throws: int
    methods: tuple[str, ...] = METHODS
    paper: bool = False
    tiny_network: bool = False
    """Smoke only: a small network and short rollouts so the whole pipeline runs in minutes."""
    capacity_samples: int = 256
    capacity_iterations: int = 30
    """CEM budget of the throwing-capacity probe (:mod:`throwlab.capacity`), per robot and joint set."""
    displacement_rollout_envs: int = 64
    """Envs of the rollout a policy's evaluations draw the privileged displacement observation's
    noise from (:func:`throwlab.evaluate.displacement_distribution`; 64 as in ``throwlab eval``)."""


SCALES = {
    "smoke": Scale(
        name="smoke",
        iterations=2,
        num_envs=16,
        seeds=(0,),
        distances_m={"quadruped_arm": (3.0,), "humanoid": (4.0,)},
        eval_episodes=8,
        heatmap_bins=(4, 2),
        heatmap_throws=1,
        tiny_network=True,
        capacity_samples=8,
        capacity_iterations=1,
        displacement_rollout_envs=8,
    ),
    "cpu": Scale(
        name="cpu",
        iterations=None,
        num_envs=None,
        seeds=(0, 1, 2),
        distances_m={
            "quadruped_arm": presets.PAPER_DISTANCES_M["quadruped_arm"],
            "humanoid": presets.PAPER_DISTANCES_M["humanoid"],
        },
        eval_episodes=500,
        heatmap_bins=(12, 4),
        heatmap_throws=3,
    ),
    "paper": Scale(
        name="paper",
        iterations=None,
        num_envs=None,
        seeds=(0, 1, 2, 3, 4),
        distances_m={
            "quadruped_arm": presets.PAPER_DISTANCES_M["quadruped_arm"],
            "humanoid": presets.PAPER_DISTANCES_M["humanoid"],
        },
        eval_episodes=1000,
        heatmap_bins=(24, 8),
        heatmap_throws=3,
        paper=True,
    ),
}


@dataclass(frozen=True)
class TrainJob:
    name: str
    preset: str
    distance_m: float | None
    seed: int
    variant: str = "default"
    """``default``, ``simulated_flight`` (reward after the real flight) or ``dense_stability`` /
    ``no_stability_reward`` (ablations)."""
    method: str = "paper"
    """One of :data:`METHODS`."""


def method_prefix(method: str) -> str:
    """What a job's name starts with for ``method``: nothing for the paper's (the pipeline's names
    from before it had two methods, so results made then are reused), ``throwlab-`` for throwlab's."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose one of: {', '.join(METHODS)}")
    return "" if method == "paper" else f"{method}-"


def train_jobs(scale: Scale) -> list[TrainJob]:
    """Every training run of the pipeline, in the order they run.

    Method by method (:data:`METHODS`: throwlab's first, so its tables fill first), ordered so
    that a partly finished reproduction already fills whole tables: each robot's shortest distance
    and the general policies (general table, stability table, heat maps, payload) first, with every
    seed; then, one seed at a time, the ablations and the longer distances of the sweep, so that
    every cell has a first seed before any has its second. A finished run is found by its name, so
    the order can change without losing runs.
    """

    def distance_jobs(method: str, robot: str, d: float, seeds: tuple[int, ...]) -> list[TrainJob]:
        pre = method_prefix(method)
        return [
            TrainJob(f"{pre}{robot}-distance{d:g}-{mode}-s{seed}", f"{robot}-distance-{mode}", d, seed, method=method)
            for mode in MODES
            for seed in seeds
        ]

    jobs = []
    for method in scale.methods:
        pre = method_prefix(method)
        for robot in ROBOTS:
            jobs += distance_jobs(method, robot, scale.distances_m[robot][0], scale.seeds)
            for mode in MODES:
                for seed in scale.seeds:
                    name = f"{pre}{robot}-general-{mode}-s{seed}"
                    jobs.append(TrainJob(name, f"{robot}-general-{mode}", None, seed, method=method))
        for seed in scale.seeds:
            # Ablations on the general humanoid policy, as the paper's (its default is the general run above).
            for variant in ("simulated_flight", "no_stability_reward"):
                name = f"{pre}humanoid-general-full-{variant}-s{seed}"
                jobs.append(TrainJob(name, "humanoid-general-full", None, seed, variant, method))
            for robot in ROBOTS:
                for d in scale.distances_m[robot][1:]:
                    jobs += distance_jobs(method, robot, d, (seed,))
    return jobs


def _has_heatmap(job: TrainJob) -> bool:
    """A general policy (not an ablation) gets the polar heat map."""
    return job.distance_m is None and job.variant == "default"


def _has_payload(job: TrainJob, scale: Scale) -> bool:
    """The humanoid's shortest full-body distance gets the payload evaluation."""
    return job.preset == "humanoid-distance-full" and job.distance_m == scale.distances_m["humanoid"][0]


def _output_paths(job: TrainJob, scale: Scale, evals_dir: Path) -> dict[str, Path]:
    """The evaluation files the pipeline makes from ``job``'s policy, by kind: its held-out
    evaluation (``"eval"``) and, where it has them, its heat map (``"heatmap"``) and payload
    evaluation (``"payload"``). When all exist the run itself is not needed (a clone of
    ``results/`` has no runs)."""
    paths = {"eval": evals_dir / f"{job.name}.json"}
    if _has_heatmap(job):
        paths["heatmap"] = evals_dir / f"heatmap-{job.name}.json"
    if _has_payload(job, scale):
        paths["payload"] = evals_dir / f"payload-{job.name}.json"
    return paths


def job_cfg(job: TrainJob, scale: Scale, *, sim: str = "cpu") -> tr.TrainCfg:
    """The training config of ``job`` at ``scale``; ``sim`` (cpu or warp) its physics backend."""
    if sim not in presets.SIM_BACKENDS:
        raise ValueError(f"unknown sim {sim!r}; choose one of: {', '.join(presets.SIM_BACKENDS)}")
    method_prefix(job.method)  # a one-line error for an unknown method
    paper_method = job.method == "paper"
    if scale.paper and not paper_method:
        # The paper's budget (4096 envs, its iterations) with throwlab's presets; ``paper=True``
        # would also restore the paper's method.
        envs, iterations = scale.num_envs or presets.PAPER_NUM_ENVS, scale.iterations or presets.PAPER_ITERATIONS
    else:
        envs, iterations = scale.num_envs, scale.iterations
    cfg = presets.make_preset(
        job.preset,
        distance_m=job.distance_m,
        paper=scale.paper and paper_method,
        num_envs=envs,
        max_iterations=iterations,
        seed=job.seed,
        # The paper's method: its PPO exploration (std 0.5, its Table III's KL 0.02) and its
        # observations and rewards (no ballistic guidance, docs/efficiency.md); throwlab's: the presets.
        cpu_exploration=not paper_method,
        efficiency_changes=not paper_method,
    )
    if scale.tiny_network:
        cfg = dataclasses.replace(
            cfg, ppo=dataclasses.replace(cfg.ppo, hidden_dims=(32, 32), num_steps_per_env=8, num_mini_batches=2)
        )
    env = cfg.env
    if job.variant == "simulated_flight":
        env = dataclasses.replace(env, throw_eval="simulated")
    elif job.variant == "no_stability_reward":
        w = env.resolved_rewards
        env = dataclasses.replace(env, rewards=dataclasses.replace(w, stability=0.0))
    return dataclasses.replace(cfg, env=dataclasses.replace(env, sim_backend=presets.SIM_BACKENDS[sim]))


def _recorded(data: dict[str, Any], key: str) -> str | None:
    """``key`` as an evaluation, heat map or capacity file (or a run's ``config.json``) records it:
    at its top level, in its ``mean`` evaluation or in its ``env`` config; None where it is not."""
    for part in (data, data.get("mean"), data.get("env")):
        if isinstance(part, dict) and part.get(key):
            return str(part[key])
    return None


def recorded_home_targets(data: dict[str, Any]) -> str:
    """The home targets a file was made with; a file from before they were recorded was made with ``pose``."""
    return _recorded(data, "home_targets") or UNRECORDED_HOME_TARGETS


def recorded_actuator_model(data: dict[str, Any], robot: str) -> str | None:
    """The actuator model a file was made with; a file from before models were recorded has the
    robot's unrecorded model (None for the quadruped's retired arm)."""
    return _recorded(data, "actuator_model") or UNRECORDED_ACTUATOR_MODEL[robot]


RETIRED_BECAUSE = "retired_because"
"""The key under which a retired result (``OUT/evals/stale/``) records why it was replaced (the report's last section)."""

EXECUTION_ONLY_KEYS = ("notes", "save_every", "rollout_torch_threads", "update_torch_threads")
"""A training config's keys that do not change what a run learns: prose, checkpoint cadence, threads."""
EXECUTION_ONLY_ENV_KEYS = ("num_threads", "sim_backend", "sim_device")
"""... and its env's: threads, and where the physics runs (a job may train on ``--sim warp``)."""


def learning_config(cfg: tr.TrainCfg) -> dict[str, Any]:
    """``cfg`` as a dict without what does not change what a run learns (:data:`EXECUTION_ONLY_KEYS`,
    :data:`EXECUTION_ONLY_ENV_KEYS`): two runs are the same job exactly when these are equal."""
    data = {key: value for key, value in cfg.to_dict().items() if key not in EXECUTION_ONLY_KEYS}
    data["env"] = {key: value for key, value in data["env"].items() if key not in EXECUTION_ONLY_ENV_KEYS}
    return data


def recorded_learning_config(data: dict[str, Any]) -> dict[str, Any] | None:
    """The :func:`learning_config` a file records, read with the current code (fields added since
    take their defaults): a run's ``config.json`` is one, an evaluation keeps its run's in its
    ``training`` record. None where none is recorded or it no longer reads as a config."""
    recorded = data if "ppo" in data and "env" in data else (data.get("training") or {}).get("config")
    if not isinstance(recorded, dict):
        return None
    try:
        return learning_config(tr.TrainCfg.from_dict(recorded))
    except (ValueError, TypeError, KeyError, AttributeError):
        return None
