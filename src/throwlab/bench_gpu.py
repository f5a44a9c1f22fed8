"""``throwlab bench gpu``: the GPU check, one command (``pip install -e ".[gpu]"`` first).

Three measurements on one device, in one run, then one summary table (and JSON):

1. ``ThrowEnv`` steps/s on MuJoCo Warp at each size (default 4096 and 16384 envs) against the
   same batch's physics alone (:func:`throwlab.bench.bench_env_warp`);
2. parity of C MuJoCo and MuJoCo Warp on the device: the same states and actions, qpos after 200
   physics steps (:func:`throwlab.bench.bench_parity`);
3. a short ``--sim warp --paper`` training run (the paper's 4096 envs; a few iterations), its
   steps/s and PPO share.

Sized to finish in a few minutes on one GPU; on Warp's CPU device (``--device cpu``) at tiny sizes
it checks the pipeline (the test does that).
"""

from __future__ import annotations

import dataclasses
import json
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal


@dataclass(frozen=True, kw_only=True)
class GpuBenchCfg:
    """The GPU check: ThrowEnv steps/s on MuJoCo Warp vs its physics, C MuJoCo vs Warp parity, a short --paper training."""

    device: str = "cuda"
    """cuda, cuda:K, or cpu (Warp's CPU device: slow, for checking the command)."""
    robot: Literal["quadruped_arm", "humanoid"] = "quadruped_arm"
    sizes: tuple[int, ...] = (4096, 16384)
    """Env counts of the steps/s measurement."""
    rounds: int = 3
    """Alternating rounds of the steps/s measurement (each side's best kept)."""
    steps_per_round: int = 20
    parity_worlds: int = 64
    parity_control_steps: int = 50
    """Control steps of the parity rollout (4 physics steps each)."""
    train_envs: int | None = None
    """Envs of the training run (default: the paper's 4096)."""
    train_iterations: int = 5
    out: str | None = None
    """Also write the result as JSON here (e.g. results/gpu/h100.json)."""


def bench_gpu(cfg: GpuBenchCfg, *, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run the three measurements on ``cfg.device``; log each as it finishes and the summary table;
    with ``cfg.out``, write the result (JSON)."""
    device, robot, out = cfg.device, cfg.robot, cfg.out
    counts = (cfg.rounds, cfg.steps_per_round, cfg.parity_worlds, cfg.parity_control_steps, cfg.train_iterations)
    if not cfg.sizes or min(cfg.sizes) < 1 or min(counts) < 1:
        raise ValueError("bench gpu needs sizes, rounds, steps, worlds and iterations >= 1")
    if out is not None:
        from throwlab.config_check import check_writable_dir

        check_writable_dir(Path(out).resolve().parent)
    try:
        import mujoco_warp  # noqa: F401
        import warp  # noqa: F401
    except ImportError:
        raise ValueError('bench gpu needs MuJoCo Warp: pip install -e ".[gpu]"') from None
    from throwlab import presets
    from throwlab import train as tr
    from throwlab.bench import bench_env_warp, bench_parity

    t_start = time.perf_counter()
    result: dict[str, Any] = {"device": device, "robot": robot, "env": [], "parity": None, "train": None}
    for n in cfg.sizes:
        r = bench_env_warp(robot, n, device=device, rounds=cfg.rounds, steps_per_round=cfg.steps_per_round)
        log(r.report())
        result["env"].append(dataclasses.asdict(r))
    parity = bench_parity(robot, cfg.parity_worlds, control_steps=cfg.parity_control_steps, device=device)
    log(parity.report())
    result["parity"] = dataclasses.asdict(parity)

    run_cfg = presets.make_preset(
        f"{robot}-distance-full", paper=True, num_envs=cfg.train_envs, max_iterations=cfg.train_iterations
    )
    run_cfg = dataclasses.replace(
        run_cfg,
        env=dataclasses.replace(run_cfg.env, sim_backend="mujoco_warp", sim_device=device),
        save_every=cfg.train_iterations,
    )
    with tempfile.TemporaryDirectory(prefix="throwlab-bench-gpu-") as run_dir:
        metrics = tr.train(run_cfg, run_dir)
    final = metrics["final"]
    result["train"] = {
        "preset": run_cfg.preset,
        "num_envs": run_cfg.env.num_envs,
        "iterations": metrics["iterations"],
        "env_steps": metrics["env_steps"],
        "minutes": metrics["minutes"],
        "steps_per_s": final["steps_per_s"],
        "ppo_share": metrics["mean_ppo_share"],
        "divergences": final["divergences"],
    }
    result["wall_s"] = time.perf_counter() - t_start
    log(summary_table(result))
    if out is not None:
        Path(out).parent.mkdir(parents=True, exist_ok=True)
        Path(out).write_text(json.dumps(result, indent=2) + "\n")
        log(f"wrote {out}")
    return result


def summary_table(result: dict[str, Any]) -> str:
    """The run's figures as one Markdown table."""
    rows = [f"bench gpu on {result['device']} ({result['robot']}), {result.get('wall_s', 0.0) / 60:.1f} min", ""]
    rows += ["| measurement | value |", "|---|---|"]
    for r in result["env"]:
        physics_env = r["physics_steps_per_s"] / r["decimation"]
        rows.append(
            f"| ThrowEnv, {r['num_envs']} envs | {r['env_steps_per_s']:,.0f} env steps/s "
            f"(physics alone {physics_env:,.0f}; ratio {r['env_steps_per_s'] / physics_env:.3f}) |"
        )
    p = result["parity"]
    rows.append(
        f"| parity C MuJoCo vs Warp, {p['num_worlds']} worlds × {p['physics_steps']} steps | "
        f"{p['share_within_1e3']:.1%} within 1e-3 (median max \\|Δqpos\\| {p['median_max_err']:.1e}) |"
    )
    t = result["train"]
    rows.append(
        f"| train {t['preset']} --paper, {t['num_envs']} envs × {t['iterations']} iterations | "
        f"{t['steps_per_s']:,.0f} steps/s, PPO {100 * t['ppo_share']:.0f} % of each iteration, "
        f"{t['minutes']:.2f} min, {t['divergences']} divergences |"
    )
    return "\n".join(rows)
