"""``throwlab reproduce``: train every configuration of the paper, evaluate, draw, write ``REPORT.md``.

A run is a list of jobs, each with its own directory under ``OUT/runs/`` (training) or file under
``OUT/evals/`` (evaluation). A job whose result exists is skipped and a training job with
checkpoints resumes from its latest one, so a killed reproduction continues where it stopped.
Figures go to ``OUT/figures/``, the report to ``OUT/REPORT.md`` with the command that made it.

Every result records the robot's actuator model (:data:`throwlab.robots.specs.ACTUATOR_MODELS`).
An evaluation, heat map, capacity probe or run made with another model than the pipeline's (for
the quadruped: any made before models were recorded, with its retired 10 / 12 rad/s arm) is stale:
it is moved to ``OUT/evals/stale/`` or ``OUT/runs/stale/`` and made again.

Scales: ``smoke`` (a few minutes; used by a test; its numbers mean nothing), ``cpu`` (what this
project runs on a 2-core machine and commits under ``results/``), ``paper`` (the paper's 4096 envs,
1500 iterations and 5 seeds, for a GPU machine).
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from throwlab import presets
from throwlab import train as tr
from throwlab.robots.specs import UNRECORDED_ACTUATOR_MODEL, get_robot_spec

ROBOTS = ("quadruped_arm", "humanoid")
MODES = ("full", "arm")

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
    paper: bool = False
    tiny_network: bool = False
    """Smoke only: a small network and short rollouts so the whole pipeline runs in minutes."""
    capacity_samples: int = 256
    capacity_iterations: int = 30
    """CEM budget of the throwing-capacity probe (:mod:`throwlab.capacity`), per robot and joint set."""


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
    ),
    "cpu": Scale(
        name="cpu",
        iterations=None,
        num_envs=None,
        seeds=(0, 1),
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


def train_jobs(scale: Scale) -> list[TrainJob]:
    """Every training run of the pipeline, in the order they run.

    Ordered so that a partly finished reproduction already fills whole tables: each robot's
    shortest distance and the general policies (general table, stability table, heat maps,
    payload) first, with every seed; then, one seed at a time, the ablations and the longer
    distances of the sweep, so that every cell has a first seed before any has its second. A
    finished run is found by its name, so the order can change without losing runs.
    """

    def distance_jobs(robot: str, d: float, seeds: tuple[int, ...]) -> list[TrainJob]:
        return [
            TrainJob(f"{robot}-distance{d:g}-{mode}-s{seed}", f"{robot}-distance-{mode}", d, seed)
            for mode in MODES
            for seed in seeds
        ]

    jobs = []
    for robot in ROBOTS:
        jobs += distance_jobs(robot, scale.distances_m[robot][0], scale.seeds)
        for mode in MODES:
            for seed in scale.seeds:
                jobs.append(TrainJob(f"{robot}-general-{mode}-s{seed}", f"{robot}-general-{mode}", None, seed))
    for seed in scale.seeds:
        # Ablations on the general humanoid policy, as the paper's (its default is the general run above).
        for variant in ("simulated_flight", "no_stability_reward"):
            jobs.append(
                TrainJob(f"humanoid-general-full-{variant}-s{seed}", "humanoid-general-full", None, seed, variant)
            )
        for robot in ROBOTS:
            for d in scale.distances_m[robot][1:]:
                jobs += distance_jobs(robot, d, (seed,))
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


def job_cfg(job: TrainJob, scale: Scale) -> tr.TrainCfg:
    cfg = presets.make_preset(
        job.preset,
        distance_m=job.distance_m,
        paper=scale.paper,
        num_envs=scale.num_envs,
        max_iterations=scale.iterations,
        seed=job.seed,
        # The reproduction keeps the paper's method for every run: its PPO exploration (std 0.5,
        # KL 0.01) and its observations and rewards (no ballistic guidance, docs/efficiency.md).
        cpu_exploration=False,
        efficiency_changes=False,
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
    return dataclasses.replace(cfg, env=env)


def _run_training(job: TrainJob, scale: Scale, runs_dir: Path, log) -> Path:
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
            metrics = tr.train(job_cfg(job, scale), run, out=progress)
    log(f"  {tr.summary(metrics).splitlines()[0]}")
    return run


def _cached(path: Path, compute, *args, **kwargs) -> dict[str, Any]:
    """``compute(*args, **kwargs)``, stored as JSON at ``path`` (atomically) or read back from it."""
    if path.exists():
        return json.loads(path.read_text())
    data = compute(*args, **kwargs)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=1))
    tmp.replace(path)
    return data


def _eval_job(run: Path, scale: Scale, *, r_range=None, payload_kg: float = 0.0) -> dict[str, Any]:
    from throwlab.evaluate import evaluate_policy
    from throwlab.policies import load_policy

    policy = load_policy(run / "policy.pt")
    out = {}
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


def _heatmap_job(run: Path, robot: str, scale: Scale) -> dict[str, Any]:
    from throwlab.evaluate import angle_heatmap
    from throwlab.policies import load_policy

    return angle_heatmap(
        load_policy(run / "policy.pt"), r_m=HEATMAP_R_M[robot], bins=scale.heatmap_bins, throws=scale.heatmap_throws
    )


def _capacity_job(robot: str, joints: str, scale: Scale) -> dict[str, Any]:
    from throwlab.capacity import CapacityCfg, probe

    cfg = CapacityCfg(robot=robot, joints=joints, samples=scale.capacity_samples, iterations=scale.capacity_iterations)
    return probe(cfg).to_dict()


def recorded_actuator_model(data: dict[str, Any], robot: str) -> str | None:
    """The actuator model an evaluation, heat map or capacity file (or a run's ``config.json``) was
    made with; a file from before models were recorded has the robot's unrecorded model (None for
    the quadruped's retired arm)."""
    for part in (data, data.get("mean"), data.get("env")):
        if isinstance(part, dict) and part.get("actuator_model"):
            return str(part["actuator_model"])
    return UNRECORDED_ACTUATOR_MODEL[robot]


def _is_stale(path: Path, robot: str, model: str) -> bool:
    """``path`` exists but was made with another actuator model than ``model`` (unreadable: not stale,
    the reader reports it)."""
    if not path.exists():
        return False
    try:
        return recorded_actuator_model(json.loads(path.read_text()), robot) != model
    except (OSError, json.JSONDecodeError, AttributeError):
        return False


def _retire_stale(paths: list[Path], run: Path | None, robot: str, out: Path, log) -> None:
    """Move outputs (and the run) made with another actuator model than the robot's default to
    ``OUT/evals/stale/`` and ``OUT/runs/stale/``, so the pipeline makes them again."""
    model = get_robot_spec(robot).actuator_model
    moves = [(p, out / "evals" / "stale" / p.name) for p in paths if _is_stale(p, robot, model)]
    if run is not None and _is_stale(run / "config.json", robot, model):
        moves.append((run, out / "runs" / "stale" / run.name))
    for src, dest in moves:
        dest.parent.mkdir(parents=True, exist_ok=True)
        if dest.exists():
            dest = dest.with_name(f"{dest.stem}-{int(time.time())}{dest.suffix}")
        src.replace(dest)
        log(f"  {src} was made with another actuator model than {model!r}: moved to {dest}")


def _mean_std(values: list[float]) -> tuple[float, float]:
    """Mean and std over seeds (ddof 1); the std is NaN with fewer than two finite values."""
    v = np.array([x for x in values if x == x], dtype=float)
    if v.size == 0:
        return math.nan, math.nan
    return float(v.mean()), float(v.std(ddof=1)) if v.size > 1 else math.nan


def _fmt(mean: float, std: float, digits: int = 3, unit: str = "") -> str:
    """``mean ± std`` (``–`` without a value; ``mean (1 seed)`` without a spread)."""
    if mean != mean:
        return "–"
    if std != std:
        return f"{mean:.{digits}f}{unit} (1 seed)"
    return f"{mean:.{digits}f} ± {std:.{digits}f}{unit}"


def _finished(run: Path) -> bool:
    return (run / "policy.pt").exists() and (run / "metrics.json").exists()


def _available(run: Path, cached: Path) -> bool:
    """An evaluation can be read (``cached``) or made (the run finished); a clone of ``results/``
    has the evaluations but not the (uncommitted) runs."""
    return cached.exists() or _finished(run)


def reproduce(scale_name: str, out_dir: str | Path, *, log=print, train: bool = True) -> Path:
    """Run (or continue) the whole pipeline at ``scale_name``; returns the report's path.

    ``train=False`` trains nothing: the runs that have finished are evaluated (or their cached
    evaluations read, which is all a clone of ``results/`` has) and a partial ``REPORT.md`` is
    written from them, saying which are missing.
    """
    if scale_name not in SCALES:
        raise ValueError(f"unknown scale {scale_name!r}; choose one of: {', '.join(SCALES)}")
    scale = SCALES[scale_name]
    out = Path(out_dir)
    runs_dir, evals_dir, fig_dir = out / "runs", out / "evals", out / "figures"
    for d in (runs_dir, evals_dir, fig_dir):
        d.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    jobs = train_jobs(scale)
    if train:
        log(f"reproduce --scale {scale.name}: {len(jobs)} training runs -> {out}")
    else:
        log(f"reproduce --scale {scale.name} --report-only: report from the finished runs in {runs_dir}")
    evals: dict[str, dict] = {}
    heat: dict[str, dict] = {}
    payload: dict[str, dict] = {}
    for i, job in enumerate(jobs, 1):
        paths = _output_paths(job, scale, evals_dir)
        robot = presets.get_preset(job.preset).robot
        model = get_robot_spec(robot).actuator_model
        if train:
            _retire_stale(list(paths.values()), runs_dir / job.name, robot, out, log)
        elif any(_is_stale(p, robot, model) for p in [*paths.values(), runs_dir / job.name / "config.json"]):
            continue  # made with another actuator model: missing from this report
        if train and not all(p.exists() for p in paths.values()):
            log(f"[{i}/{len(jobs)}] {job.name} ({(time.perf_counter() - t0) / 60:.1f} min so far)")
            run = _run_training(job, scale, runs_dir, log)
        elif _available(runs_dir / job.name, paths["eval"]):
            if train:
                log(f"[{i}/{len(jobs)}] {job.name}: its evaluations are in {evals_dir}, not retrained")
            run = runs_dir / job.name
        else:
            continue
        r_range = presets.GENERAL_RANGE_M[robot] if job.distance_m is None else None
        evals[job.name] = _cached(paths["eval"], _eval_job, run, scale, r_range=r_range)
        # Right after the run, so that OUT/evals/ holds everything its policy gives when a session stops.
        if "heatmap" in paths and _available(run, paths["heatmap"]):
            heat[job.name] = _cached(paths["heatmap"], _heatmap_job, run, robot, scale)
        if "payload" in paths and _available(run, paths["payload"]):
            payload[job.name] = _cached(paths["payload"], _eval_job, run, scale, payload_kg=PAYLOAD_KG)
        if train:
            write_status(scale_name, out)
    capacity = {}
    for robot in ROBOTS:
        for joints in CAPACITY_JOINTS:
            path = evals_dir / f"capacity-{robot}-{joints}.json"
            _retire_stale([path], None, robot, out, log)
            if not path.exists():
                log(f"  probing the throwing capacity of {robot} ({joints} joints; no policy involved)")
            capacity[(robot, joints)] = _cached(path, _capacity_job, robot, joints, scale)
    figures = _draw(scale, evals, heat, fig_dir)
    missing = [job.name for job in jobs if job.name not in evals]
    report = _report(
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
        robot = presets.get_preset(job.preset).robot
        if not path.exists() or _is_stale(path, robot, get_robot_spec(robot).actuator_model):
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


# --- tables and figures -----------------------------------------------------------------------


def _seed_values(evals, prefix: str, scale: Scale, key: str, mode: str = "mean") -> list[float]:
    return [evals[f"{prefix}-s{s}"][mode][key] for s in scale.seeds if f"{prefix}-s{s}" in evals]


def _stable_error(evals, prefix, scale) -> list[float]:
    """Per seed: the mean error if the policy is stable (≥ 90 % with sampled actions), else NaN."""
    out = []
    for s in scale.seeds:
        e = evals.get(f"{prefix}-s{s}")
        if e is not None:
            out.append(e["mean"]["mean_throw_error_m"] if e["sampled"]["stability_rate"] >= 0.9 else math.nan)
    return out


def _pyplot():
    """matplotlib.pyplot on the headless Agg backend (imported only when drawing)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _draw(scale: Scale, evals, heat, fig_dir: Path) -> dict[str, str]:
    plt = _pyplot()

    figures = {}
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for ax, robot in zip(axes, ROBOTS, strict=True):
        ds = scale.distances_m[robot]
        drawn = False
        for mode, style, label in (("full", "o-", "full body"), ("arm", "s--", "arm only")):
            stats = [
                _mean_std(_seed_values(evals, f"{robot}-distance{d:g}-{mode}", scale, "mean_throw_error_m")) for d in ds
            ]
            drawn |= any(m == m for m, _ in stats)
            ax.errorbar(
                ds,
                [m for m, _ in stats],
                yerr=[s if s == s else 0.0 for _, s in stats],
                fmt=style,
                capsize=3,
                label=label,
            )
        if not drawn:
            ax.text(0.5, 0.5, "no finished runs yet", transform=ax.transAxes, ha="center", va="center")
            ax.set_xlim(0, max(ds) * 1.05)
            ax.set_ylim(0, 1)
        ax.set_title(robot)
        ax.set_xlabel("target distance (m)")
        ax.set_ylabel("throw error E (m)")
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(f"Distance task: throw error vs distance (mean ± std over {len(scale.seeds)} seeds)")
    fig.tight_layout()
    path = fig_dir / "distance_error.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    figures["distance_error"] = path.name

    for robot, (diff, _) in full_minus_arm(scale, heat).items():
        path = fig_dir / f"polar_diff_{robot}.png"
        draw_polar_diff(diff, f"{robot}, r = {HEATMAP_R_M[robot]:g} m", path)
        figures[f"polar_{robot}"] = path.name
    return figures


def draw_polar_diff(diff_m: np.ndarray, title: str, path: Path) -> Path:
    """Polar heat map of E_full − E_arm (m) over (φ, θ̃) bins (n_φ, n_θ): angle φ, radius the
    polar angle from +z in degrees (θ = arccos θ̃); blue where the full body is more accurate."""
    plt = _pyplot()

    diff_m = np.asarray(diff_m, dtype=float)
    n_phi, n_theta = diff_m.shape
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="polar")
    phi_edges = np.linspace(0, 2 * np.pi, n_phi + 1)
    theta_edges = np.degrees(np.arccos(np.linspace(0, 1, n_theta + 1)))[::-1]  # polar angle from +z
    lim = max(float(np.abs(diff_m).max()), 1e-6)
    mesh = ax.pcolormesh(phi_edges, theta_edges, diff_m[:, ::-1].T, cmap="RdBu_r", vmin=-lim, vmax=lim)
    fig.colorbar(mesh, ax=ax, label="E full − E arm (m)")
    ax.set_title(
        f"{title} (radius: polar angle, deg)\nfull body better at {100 * full_wins_share(diff_m):.0f} % of angles",
        fontsize=10,
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def full_minus_arm(scale: Scale, heat: dict[str, dict]) -> dict[str, tuple[np.ndarray, int]]:
    """Per robot: E_full − E_arm (m) per (φ, θ̃) bin, averaged over the seeds that have both heat
    maps, and how many seeds that is; robots without such a pair are left out."""
    out = {}
    for robot in ROBOTS:
        diffs = []
        for s in scale.seeds:
            f, a = heat.get(f"{robot}-general-full-s{s}"), heat.get(f"{robot}-general-arm-s{s}")
            if f and a:
                diffs.append(np.array(f["mean_error_m"]) - np.array(a["mean_error_m"]))
        if diffs:
            out[robot] = (np.mean(diffs, axis=0), len(diffs))
    return out


def full_wins_share(diff_m: np.ndarray) -> float:
    """Share of the bins where the full body is more accurate: mean(E_full − E_arm < 0)."""
    return float((np.asarray(diff_m) < 0).mean())


def _full_beats_arm(evals, full: str, arm: str, scale: Scale) -> str:
    """Per seed with both policies: "s0 yes (0.21 < 0.25)" where the full body's E is lower."""
    parts = []
    for s in scale.seeds:
        f, a = evals.get(f"{full}-s{s}"), evals.get(f"{arm}-s{s}")
        if f and a:
            ef, ea = f["mean"]["mean_throw_error_m"], a["mean"]["mean_throw_error_m"]
            parts.append(f"s{s} {'yes' if ef < ea else 'no'} ({ef:.2f} {'<' if ef < ea else '≥'} {ea:.2f})")
    return "; ".join(parts) or "–"


def _report(
    scale: Scale, evals, heat, payload, capacity, figures, out: Path, *, minutes: float, missing: list[str] = ()
) -> str:
    seeds = len(scale.seeds)
    command = f"throwlab reproduce --scale {scale.name} --out {out}"
    lines = [f"# throwlab reproduction of Munn et al. — scale `{scale.name}`", ""]
    if missing:
        total = len(missing) + len(evals)
        lines += [
            f"**Partial report: {len(evals)} of {total} training runs have finished.** A cell marked – (or a "
            "mean without a ± over seeds) waits for its runs; figures show the finished ones. Not finished yet: "
            + ", ".join(f"`{name}`" for name in missing)
            + f". `{command}` continues the pipeline (finished runs are reused) and rewrites this report "
            f"when every run is done; `{command} --report-only` redraws it from the finished runs.",
            "",
        ]
    lines += [
        f"Made by `{command}{' --report-only' if missing else ''}` ({minutes:.1f} min for this invocation; "
        f"jobs already done were reused). Seeds {list(scale.seeds)}; every evaluation {scale.eval_episodes} "
        "held-out targets (seed 10000), domain randomisation on; E with the policy's mean actions, stability "
        "with sampled actions (the paper's protocol). Actuator models: "
        + ", ".join(f"{robot} `{get_robot_spec(robot).actuator_model}`" for robot in ROBOTS)
        + " (the paper's simulated drives; see `docs/actuators.md`).",
        "",
    ]
    if scale.name == "smoke":
        lines += ["**Smoke scale: 2 iterations per run — these numbers only show the pipeline works.**", ""]
    lines += ["## Distance task", "", f"![distance error](figures/{figures['distance_error']})", ""]
    lines += [
        "Release speed: the ball's speed when the gripper lets go (mean over throws and seeds); a drag-free "
        "throw released at ground level needs at least √(g·r) to reach r (≈ 5.4 m/s at 3 m, 11.7 m/s at 14 m, "
        "18.5 m/s at 35 m), a little less from the hand's height.",
        "",
        '"Full < arm, per seed": in each seed, whether the full-body policy is more accurate than the arm-only '
        "policy of the same seed (the paper's claim), with both errors.",
        "",
        "| robot | distance (m) | E full (m) | E arm (m) | full < arm, per seed | release speed full / arm (m/s) "
        "| stable full (ours) | stable full (paper) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for robot in ROBOTS:
        for d in scale.distances_m[robot]:
            full, arm = f"{robot}-distance{d:g}-full", f"{robot}-distance{d:g}-arm"
            ef = _mean_std(_seed_values(evals, full, scale, "mean_throw_error_m"))
            ea = _mean_std(_seed_values(evals, arm, scale, "mean_throw_error_m"))
            vf = _mean_std(_seed_values(evals, full, scale, "mean_release_speed_mps"))[0]
            va = _mean_std(_seed_values(evals, arm, scale, "mean_release_speed_mps"))[0]
            st = _mean_std([100 * v for v in _seed_values(evals, full, scale, "stability_rate", "sampled")])
            paper = PAPER_STABILITY_PCT.get((robot, d))
            speeds = " / ".join("–" if v != v else f"{v:.1f}" for v in (vf, va))
            lines.append(
                f"| {robot} | {d:g} | {_fmt(*ef)} | {_fmt(*ea)} | {_full_beats_arm(evals, full, arm, scale)} | "
                f"{speeds} | {_fmt(*st, digits=1, unit=' %')} | "
                + (f"{paper[0]} ± {paper[1]} %" if paper else "–")
                + " |"
            )
    lines += ["", "## General task", ""]
    lines += [
        '"E stable policies": the mean over the seeds whose policy is stable (≥ 90 % with sampled actions); '
        'the paper\'s "(Stable)" rows. General targets: quadruped 3–8 m, humanoid 1–5 m.',
        "",
    ]
    lines += [
        "| robot | body | E all throws (m) | E stable policies (m) | stable (ours) | paper E (m) | paper stable |",
        "|---|---|---|---|---|---|---|",
    ]
    for robot in ROBOTS:
        for mode in MODES:
            prefix = f"{robot}-general-{mode}"
            e_all = _mean_std(_seed_values(evals, prefix, scale, "mean_throw_error_m"))
            e_st = _mean_std(_stable_error(evals, prefix, scale))
            st = _mean_std([100 * v for v in _seed_values(evals, prefix, scale, "stability_rate", "sampled")])
            paper = [f"{k[2]}: {v[0]} ± {v[1]}" for k, v in PAPER_GENERAL_ERROR_M.items() if k[:2] == (robot, mode)]
            ps = PAPER_STABILITY_PCT[(robot, "general")] if mode == "full" else None
            lines.append(
                f"| {robot} | {mode} | {_fmt(*e_all)} | {_fmt(*e_st)} | {_fmt(*st, digits=1, unit=' %')} | "
                f"{'; '.join(paper) or 'na'} | " + (f"{ps[0]} ± {ps[1]} %" if ps else "–") + " |"
            )
    lines += ["", "## Full body − arm only over throwing angles (general policies)", ""]
    for robot in ROBOTS:
        key = f"polar_{robot}"
        if key in figures:
            lines.append(f"![{robot}](figures/{figures[key]})")
    lines.append("")
    n_phi, n_theta = scale.heatmap_bins
    for robot, (diff, pairs) in full_minus_arm(scale, heat).items():
        lines.append(
            f"- {robot}, r = {HEATMAP_R_M[robot]:g} m: the full body is more accurate at "
            f"**{100 * full_wins_share(diff):.0f} %** of the {n_phi} × {n_theta} (φ, θ̃) bins "
            f"({scale.heatmap_throws} throws per bin, mean over {pairs} full/arm seed pair(s)); "
            f"mean E_full − E_arm {float(diff.mean()):+.3f} m."
        )
    lines.append(f"- The paper: full body more accurate at > {100 * PAPER_FULL_WINS_SHARE:.0f} % of angles.")
    lines += ["", "## Ablations (general humanoid, full body)", ""]
    lines += [
        "| variant | E (m) | stable | ours: E / stability improvement of the default | paper: accuracy / stability improvement of the default |",
        "|---|---|---|---|---|",
    ]
    e_def = _mean_std(_seed_values(evals, "humanoid-general-full", scale, "mean_throw_error_m"))[0]
    s_def = _mean_std(
        [100 * v for v in _seed_values(evals, "humanoid-general-full", scale, "stability_rate", "sampled")]
    )[0]
    for variant, label, paper_key in (
        ("", "default (projectile prediction, sparse stability reward)", None),
        ("-simulated_flight", "reward after the simulated flight", "projectile_prediction"),
        ("-no_stability_reward", "no stability reward", "sparse_stability_reward"),
    ):
        prefix = f"humanoid-general-full{variant}"
        e = _mean_std(_seed_values(evals, prefix, scale, "mean_throw_error_m"))
        st = _mean_std([100 * v for v in _seed_values(evals, prefix, scale, "stability_rate", "sampled")])
        p = PAPER_ABLATION_PCT.get(paper_key) if paper_key else None
        ours = "–"
        if paper_key and e[0] == e[0] and e_def == e_def and e[0] > 0:
            ours = f"{100 * (e[0] - e_def) / e[0]:+.1f} % / {s_def - st[0]:+.1f} pp"
        lines.append(
            f"| {label} | {_fmt(*e)} | {_fmt(*st, digits=1, unit=' %')} | {ours} | "
            + (f"+{p[0]} % / {p[1]:+} %" if p else "–")
            + " |"
        )
    lines += [
        "",
        f"## Payload: humanoid distance {scale.distances_m['humanoid'][0]:g} m, full body, +{PAYLOAD_KG} kg on the torso",
        "",
    ]
    lines += ["| | E (m) | stable |", "|---|---|---|"]
    d0 = scale.distances_m["humanoid"][0]
    base = f"humanoid-distance{d0:g}-full"
    e0 = _mean_std(_seed_values(evals, base, scale, "mean_throw_error_m"))
    s0 = _mean_std([100 * v for v in _seed_values(evals, base, scale, "stability_rate", "sampled")])
    pe = _mean_std(
        [payload[f"{base}-s{s}"]["mean"]["mean_throw_error_m"] for s in scale.seeds if f"{base}-s{s}" in payload]
    )
    ps = _mean_std(
        [100 * payload[f"{base}-s{s}"]["sampled"]["stability_rate"] for s in scale.seeds if f"{base}-s{s}" in payload]
    )
    lines.append(f"| no payload | {_fmt(*e0)} | {_fmt(*s0, digits=1, unit=' %')} |")
    lines.append(f"| +{PAYLOAD_KG} kg | {_fmt(*pe)} | {_fmt(*ps, digits=1, unit=' %')} |")
    dr_mass = job_cfg(TrainJob(base, "humanoid-distance-full", d0, 0), scale).env.domain_randomization.base_mass_kg
    lines += [
        "",
        "The paper tested the payload on the real humanoid only, without numbers: with it the robot "
        '"remained stable and achieved comparable accuracy" (at 4 m without payload: 0.80 m average error over '
        "5 trials, 0.06 m best, all stable). Here the same policies are evaluated in simulation with the payload "
        f"added to the torso's mass (training randomised it by ±{dr_mass:g} kg only).",
    ]
    lines += ["", f"({seeds} seed(s) per cell; ± is the std over seeds.)", ""]
    lines += _differences(scale, capacity)
    lines += _against_stale(evals, capacity, out)
    return "\n".join(lines) + "\n"


def _against_stale(evals, capacity, out: Path) -> list[str]:
    """The report's last section: each result against the one it replaced (``OUT/evals/stale/``,
    made with another actuator model), for the runs and probes that have been made again."""
    stale_dir = out / "evals" / "stale"
    rows = []
    for path in sorted(stale_dir.glob("*.json")) if stale_dir.is_dir() else []:
        name = path.stem
        try:
            old = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            continue
        kind, _, rest = (
            name.partition("-") if name.startswith(("capacity-", "heatmap-", "payload-")) else ("", "", name)
        )
        robot = rest.split("-")[0]
        if robot not in ROBOTS or kind in ("heatmap", "payload"):
            continue  # heat maps and payload evaluations are compared in their own sections
        was = recorded_actuator_model(old, robot) or "retired (10 / 12 rad/s arm)"
        if name in evals and "mean" in old:
            new, old = evals[name]["mean"], old["mean"]
            rows.append(
                f"| {name} | {was} | {old['mean_throw_error_m']:.3f} → **{new['mean_throw_error_m']:.3f}** m | "
                f"{old['mean_release_speed_mps']:.1f} → {new['mean_release_speed_mps']:.1f} m/s |"
            )
        elif name.startswith("capacity-"):
            joints = name.rsplit("-", 1)[1]
            new = capacity.get((robot, joints))
            if new and "best_distance_m" in old:
                rows.append(
                    f"| {name} (probe reach) | {was} | {old['best_distance_m']:.1f} → **{new['best_distance_m']:.1f}** m | "
                    f"{old['speed_at_best_mps']:.1f} → {new['speed_at_best_mps']:.1f} m/s |"
                )
    if not rows:
        return []
    return [
        "## Against the results these replace",
        "",
        "Each result made again with the current actuator models, against the one it replaced (kept in "
        "`evals/stale/`): held-out E with mean actions (capacity probes: their reach), and the release speed.",
        "",
        "| run | replaced model | E (m) | release speed |",
        "|---|---|---|---|",
        *rows,
        "",
    ]


def _capacity_line(scale: Scale, capacity: dict[tuple[str, str], dict[str, Any]]) -> str:
    """The report's bullet on what the robot models can reach at all (the CEM swing probe)."""
    parts, beyond, within = [], [], []

    def still_improving(result: dict[str, Any]) -> str:
        history = result["best_per_iteration_m"]
        gain = history[-1] - history[max(0, len(history) - 6)]
        return ", still improving at the last iteration" if history[-1] > 0 and gain > 0.01 * history[-1] else ""

    for robot in ROBOTS:
        arm, full = capacity[(robot, "arm")], capacity[(robot, "full")]
        parts.append(
            f"{robot} {arm['best_distance_m']:.1f} m with the arm alone (ball {arm['speed_at_best_mps']:.1f} m/s"
            f"{still_improving(arm)}), {full['best_distance_m']:.1f} m swinging every joint (ball "
            f"{full['speed_at_best_mps']:.1f} m/s{still_improving(full)})"
        )
        reach = max(arm["best_distance_m"], full["best_distance_m"])
        far = [f"{d:g}" for d in scale.distances_m[robot] if d > reach]
        near = [f"{d:g}" for d in scale.distances_m[robot] if d <= reach]
        if far:
            beyond.append(f"{robot} {', '.join(far)} m")
        if near:
            within.append(f"{robot} {', '.join(near)} m")
    probe = capacity[(ROBOTS[0], "full")]["config"]
    budget = f"{probe['samples']} × {probe['iterations']}"
    text = (
        "- **What the robot models can reach at all.** Without any policy: the farthest ground distance a "
        "drag-free release would reach during an open-loop full-effort swing (wind-up, then each joint's target "
        f"jumps after its own delay; body joints within ±{probe['body_amplitude_rad']:g} rad of home; the robot "
        f"must still stand {probe['settle_s']:g} s after the swing), searched by CEM ({budget} swings, "
        "`throwlab capacity --robot R --joints arm|full`): " + "; ".join(parts) + ". This is a lower bound on "
        "what each model can do (a better swing may exist), measured with the training's simulator and actuators."
    )
    if within:
        text += (
            " Targets the probe did reach: " + "; ".join(within) + ". There the model can throw that far (its "
            "whole body at least; an open-loop swing, no feedback), so a large error at those distances is the "
            "training's."
        )
    if beyond:
        text += (
            " The probe found no swing reaching " + "; ".join(beyond) + ": these targets may be beyond our models "
            "altogether (a 35 m throw needs ≥ √(g·35 m) ≈ 18.5 m/s at release, a 16 m throw ≥ 12.5 m/s), so part "
            "of the error there may be the model's, not the training's."
        )
    return text


def _differences(scale: Scale, capacity: dict[tuple[str, str], dict[str, Any]]) -> list[str]:
    """The report's closing section: how this scale's setup differs from the paper's, in numbers."""
    ours = job_cfg(TrainJob("x", "quadruped_arm-distance-full", 3.0, 0), scale)
    paper = presets.make_preset("quadruped_arm-distance-full", distance_m=3.0, paper=True, cpu_exploration=False)

    def samples(cfg: tr.TrainCfg) -> int:
        return cfg.max_iterations * cfg.env.num_envs * cfg.ppo.num_steps_per_env

    ratio = samples(paper) / samples(ours)
    lines = [
        "## Where and why these numbers differ from the paper's",
        "",
        f"- **Training budget.** Each run here: {ours.max_iterations} PPO iterations × {ours.env.num_envs} envs × "
        f"{ours.ppo.num_steps_per_env} steps = {samples(ours) / 1e6:.2f} M env steps; the paper's: "
        f"{paper.max_iterations} × {paper.env.num_envs} × {paper.ppo.num_steps_per_env} = "
        f"{samples(paper) / 1e6:.0f} M, {ratio:.0f}× more; {ours.ppo.num_learning_epochs} learning epochs per "
        f"iteration (the paper's {paper.ppo.num_learning_epochs}); {len(SCALES['paper'].seeds)} seeds in the "
        f"paper, {len(scale.seeds)} here. The adaptive curriculum ramps every unfinished run to its final difficulty over the "
        "last 100 iterations, so a run that had too few iterations to learn a long throw ends at the target "
        "distance (or the widest range) with the error of a throw it never mastered.",
        "- **Robots.** The quadruped is ANYmal C (MuJoCo Menagerie) with the Kinova Gen3 6-DoF arm's public "
        "kinematics, inertias and efforts and a modelled three-finger gripper; the humanoid is a documented "
        'plausible model of the unpublished 12-DoF "Chuck" (see `src/throwlab/robots/`). Neither is the paper\'s '
        "exact robot, so release speeds and reachable distances differ. Their actuators follow the paper's "
        "simulated ones (the quadruped's arm torque-limited at 39 / 9 N·m with no speed cap, as Isaac Lab's "
        "implicit actuator; DC motors elsewhere); where they differ is in `docs/actuators.md`.",
        _capacity_line(scale, capacity),
        "- **Simulator.** MuJoCo (CPU, `mujoco.batch`) instead of Isaac Lab / PhysX; the contact and gripper "
        "release models differ.",
        "- **Seeds.** ± is the std over seeds as in the paper, but over fewer seeds it is a rough estimate.",
        "",
    ]
    return lines
