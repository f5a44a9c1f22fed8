"""``throwlab bench train``: training minutes and env steps until a run first meets its bar.

The default task times the 4 m quadruped run to 0.3 m with >= 90 % stable; ``--task general`` the
robot's general full-body preset to the paper's E on its general range (:data:`GENERAL_BAR`),
evaluated on held-out targets every few iterations (evaluation time excluded), with its curve.
"""

from __future__ import annotations

import math
import time

from throwlab.options import BenchTrainOptions


def bench_train(
    *,
    preset: str = "quadruped_arm-distance-full",
    throw_error_m: float = 0.3,
    stability: float = 0.9,
    max_iterations: int | None = None,
    num_envs: int | None = None,
    seed: int = 0,
    run_dir: str | None = None,
    eval_every: int = 10,
    eval_episodes: int = 256,
    efficiency_changes: bool = True,
) -> str:
    """Training minutes and env steps until the default run first reaches ``throw_error_m`` with ``stability``.

    Every ``eval_every`` iterations the deterministic policy is evaluated on ``eval_episodes``
    held-out targets with domain randomisation on, at the curriculum's current difficulty; the
    target counts once it is met at the final difficulty (full body, 2 s stability wait).
    Evaluation time is excluded from the training minutes. Also reports the PPO update's share of
    each iteration. ``max_iterations`` None runs the preset's own schedule (the default run's 200
    iterations, whose curriculum and privileged-observation fade depend on that length).
    ``efficiency_changes`` False: the preset without its CPU departures from the paper's method
    (:func:`throwlab.presets.make_preset`; the exploration stays).
    """
    import dataclasses
    import tempfile

    from throwlab import presets
    from throwlab import train as tr

    cfg = presets.make_preset(
        preset, num_envs=num_envs, max_iterations=max_iterations, seed=seed, efficiency_changes=efficiency_changes
    )
    cfg = dataclasses.replace(
        cfg,
        stop=tr.StopCfg(throw_error_m=throw_error_m, stability=stability),
        eval_every=eval_every,
        eval_episodes=eval_episodes,
    )
    directory = run_dir or tempfile.mkdtemp(prefix="throwlab-bench-train-")
    metrics = tr.train(cfg, directory)
    first = metrics["first_target_met"]
    head = f"bench train: {preset}, {cfg.env.num_envs} envs, target error <= {throw_error_m} m with >= {stability:.0%} stable"
    if first:
        result = (
            f"  reached at iteration {first['iteration']}: {first['elapsed_s'] / 60:.2f} min, "
            f"{first['env_steps']:,} env steps (held-out error {first['throw_error_m']:.3f} m, "
            f"stable {first['stability']:.2f})"
        )
    else:
        result = (
            f"  not reached in {metrics['iterations']} iterations ({metrics['minutes']:.1f} min); last 5 iterations: "
            f"error {metrics['last5_mean_throw_error_m']:.3f} m, stable {metrics['last5_mean_stability']:.2f}"
        )
    share = f"  PPO update: {100 * metrics['mean_ppo_share']:.1f} % of each iteration (mean); run in {directory}"
    return "\n".join((head, result, share))


GENERAL_BAR = {"quadruped_arm": (0.55, 0.90), "humanoid": (0.90, 0.85)}
"""The general-task benchmark's bar per robot: mean held-out E (m, mean actions) and the stable
share with sampled actions (the paper's protocol). The paper's full-body E (quadruped 0.55 m,
humanoid 0.914 m on stable policies) with at least its stability (81.8 %, 84.2 %). E counts every
held-out target: a target not thrown at is a miss by the ball's distance from it, and at least
:data:`MIN_THROWN` of them must be thrown at (a policy that does not throw at the hard targets
does not meet it by averaging the easy ones)."""

MIN_THROWN = 0.99
"""The general-task bar's least share of held-out targets thrown at (mean actions)."""

GENERAL_ITERATIONS = 900
"""The general-task benchmark's default schedule (iterations): both robots' presets met their bar
in 2 of 2 seeds at 900 (docs/efficiency.md); the held-out E falls most over the last 100, where
the privileged observation fades to noise, so the schedule has to finish inside the budget."""


def bench_train_options(opts: BenchTrainOptions) -> str:
    """``throwlab bench train``: :func:`bench_train` or, with ``opts.task == "general"``,
    :func:`bench_train_general`, from a :class:`~throwlab.options.BenchTrainOptions`."""
    if opts.task == "general":
        from throwlab.train import load_config

        text = bench_train_general(
            opts.robot,
            config=None if opts.config is None else load_config(opts.config),
            throw_error_m=opts.throw_error_m,
            stability=opts.stability,
            max_minutes=opts.minutes,
            max_iterations=opts.max_iterations,
            num_envs=opts.num_envs,
            seed=opts.seed,
            run_dir=opts.run_dir,
            eval_every=opts.eval_every or 25,
            eval_episodes=opts.eval_episodes,
            continue_after_bar=opts.continue_after_bar,
            efficiency_changes=opts.efficiency_changes,
            threads=opts.threads,
        )
    else:
        if opts.config is not None:
            raise ValueError("--config applies to --task general (the distance benchmark runs --preset)")
        text = bench_train(
            preset=opts.preset,
            throw_error_m=0.3 if opts.throw_error_m is None else opts.throw_error_m,
            stability=0.9 if opts.stability is None else opts.stability,
            max_iterations=opts.max_iterations,
            num_envs=opts.num_envs,
            seed=0 if opts.seed is None else opts.seed,
            run_dir=opts.run_dir,
            eval_every=opts.eval_every or 10,
            eval_episodes=opts.eval_episodes,
            efficiency_changes=opts.efficiency_changes,
        )
    return text


def bench_train_general(
    robot: str = "quadruped_arm",
    *,
    throw_error_m: float | None = None,
    stability: float | None = None,
    max_minutes: float = 60.0,
    max_iterations: int | None = None,
    num_envs: int | None = None,
    seed: int | None = None,
    run_dir: str | None = None,
    eval_every: int = 25,
    eval_episodes: int = 256,
    continue_after_bar: bool = False,
    efficiency_changes: bool = True,
    threads: int = 0,
    config=None,
) -> str:
    """Training minutes and env steps until the robot's general full-body preset first meets the bar.

    Every ``eval_every`` iterations the policy is evaluated on ``eval_episodes`` held-out targets
    over the paper's general range (quadruped 3–8 m, humanoid 1–5 m) whatever the curriculum's
    current range, domain randomisation on, the privileged displacement observation replaced by
    noise as a deployed policy sees it: E with the mean actions, stability with sampled actions.
    Evaluation time is excluded from the training minutes and reported separately. The run stops
    at the bar (or, with ``continue_after_bar``, trains on) or at ``max_minutes`` of training;
    ``max_iterations`` sets the curriculum's schedule (its final 100-iteration ramp and the
    privileged observation's fade). ``threads``: physics and PPO-update threads (0: all CPUs; 1
    lets two benchmarks share a 2-core machine, each on one core). ``config``: a
    :class:`~throwlab.train.TrainCfg` of the robot's general task to benchmark instead of the preset
    (a variant; ``max_iterations``, ``seed`` and ``num_envs`` replace its own when given;
    ``efficiency_changes`` False is refused with it). ``seed`` None: 0, or the config's. Writes the curve as
    ``eval.csv`` and ``bench_curve.png`` in the run directory (bar default: :data:`GENERAL_BAR`).
    """
    import dataclasses
    import json
    import tempfile
    from pathlib import Path

    from throwlab import presets
    from throwlab import train as tr

    if robot not in GENERAL_BAR:
        raise ValueError(f"unknown robot {robot!r}; choose one of: {', '.join(GENERAL_BAR)}")
    if threads < 0:
        raise ValueError(f"threads must be >= 0 (0: all CPUs), got {threads}")
    bar_e, bar_stable = GENERAL_BAR[robot]
    bar_e = bar_e if throw_error_m is None else throw_error_m
    bar_stable = bar_stable if stability is None else stability
    preset = f"{robot}-general-full"
    if config is None:
        cfg = presets.make_preset(
            preset,
            num_envs=num_envs,
            max_iterations=GENERAL_ITERATIONS if max_iterations is None else max_iterations,
            seed=0 if seed is None else seed,
            efficiency_changes=efficiency_changes,
        )
    else:
        if config.env.robot != robot or config.env.task != "general":
            raise ValueError(
                f"the config trains {config.env.robot}'s {config.env.task} task; the benchmark needs {robot}'s general task"
            )
        if not efficiency_changes:
            raise ValueError("--no-efficiency-changes builds the preset's config; the config file already fixes it")
        cfg = presets.config_with_overrides(config, max_iterations=max_iterations, seed=seed, num_envs=num_envs)
        preset = config.preset
    cfg = dataclasses.replace(
        cfg,
        stop=tr.StopCfg(
            throw_error_m=bar_e,
            stability=bar_stable,
            require_final_difficulty=False,
            max_minutes=max_minutes,
            stop_at_target=not continue_after_bar,
            every_target=True,
            min_thrown=MIN_THROWN,
        ),
        eval_every=eval_every,
        eval_episodes=eval_episodes,
        eval_r_range_m=presets.GENERAL_RANGE_M[robot],
        eval_sampled=True,
        eval_deployed=True,
        env=dataclasses.replace(cfg.env, num_threads=threads),
        update_torch_threads=threads,
    )
    directory = Path(run_dir or tempfile.mkdtemp(prefix="throwlab-bench-general-"))
    t0 = time.perf_counter()
    metrics = tr.train(cfg, directory)
    wall_min = (time.perf_counter() - t0) / 60
    lo, hi = presets.GENERAL_RANGE_M[robot]
    first = metrics["first_target_met"]
    head = (
        f"bench train --task general: {preset}, {cfg.env.num_envs} envs, seed {cfg.env.seed}, "
        f"{'all CPU' if threads == 0 else threads} thread{'' if threads == 1 else 's'}; bar: held-out E <= {bar_e:g} m "
        f"(mean actions, every target: one not thrown a miss, >= {MIN_THROWN:.0%} thrown) with >= {bar_stable:.0%} "
        f"stable (sampled actions) on {lo:g}-{hi:g} m targets"
    )
    if first:
        result = (
            f"  reached at iteration {first['iteration'] + 1}: {first['elapsed_s'] / 60:.2f} min of training, "
            f"{first['env_steps']:,} env steps (E {first['target_error_m']:.3f} m over every target, "
            f"{100 * first['thrown_rate']:.1f} % thrown; stable {first['sampled_stability']:.2f})"
        )
    else:
        result = f"  not reached in {metrics['iterations']} iterations, {metrics['minutes']:.1f} min of training"
    from throwlab.plot import read_rows

    curve = read_rows(directory / "eval.csv")
    if curve:

        def e(row: dict[str, float]) -> str:
            v = row["target_error_m"]
            return f"{v:.3f} m ({100 * row['thrown_rate']:.1f} % thrown)" if math.isfinite(v) else "–"

        best = min(curve, key=lambda r: r["target_error_m"] if math.isfinite(r["target_error_m"]) else math.inf)
        last = curve[-1]
        result += (
            f"\n  last evaluation (iteration {int(last['iteration']) + 1}): E over every target {e(last)}, stable "
            f"{last['sampled_stability']:.2f}; best {e(best)} at iteration {int(best['iteration']) + 1}"
        )
    png = _draw_bench_curve(
        curve, directory / "bench_curve.png", bar_e, bar_stable, title=f"{preset}, seed {cfg.env.seed}"
    )
    (directory / "bench.json").write_text(
        json.dumps({"bar_throw_error_m": bar_e, "bar_stability": bar_stable, "metrics": metrics}, indent=2)
    )
    timing = (
        f"  wall {wall_min:.1f} min: training {metrics['minutes']:.1f}, evaluations and setup {wall_min - metrics['minutes']:.1f}; "
        f"PPO update {100 * metrics['mean_ppo_share']:.1f} % of each iteration"
    )
    files = f"  curve: {directory / 'eval.csv'}" + (f", {png}" if png else "")
    return "\n".join((head, result, timing, files))


def _draw_bench_curve(curve: list[dict[str, float]], path, bar_e: float, bar_stable: float, *, title: str):
    """Held-out E (over every target and over the throws, mean actions; sampled actions) and
    sampled stability against training minutes."""
    if not curve:
        return None
    from throwlab.plot import pyplot

    plt = pyplot()
    minutes = [r["elapsed_s"] / 60 for r in curve]
    fig, (ax_e, ax_s) = plt.subplots(2, 1, figsize=(6, 5), sharex=True)
    ax_e.plot(minutes, [r["target_error_m"] for r in curve], "o-", label="E over every target, mean actions")
    ax_e.plot(minutes, [r["throw_error_m"] for r in curve], ".:", label="E over the throws, mean actions")
    ax_e.plot(minutes, [r["sampled_throw_error_m"] for r in curve], "s--", label="E, sampled actions")
    ax_e.axhline(bar_e, color="k", lw=0.8, ls=":", label=f"bar {bar_e:g} m")
    ax_e.set_ylabel("held-out E (m)")
    ax_e.legend(fontsize=8)
    ax_e.set_title(title, fontsize=9)
    ax_s.plot(minutes, [100 * r["sampled_stability"] for r in curve], "o-", color="tab:green")
    ax_s.axhline(100 * bar_stable, color="k", lw=0.8, ls=":")
    ax_s.set_ylabel("stable, sampled (%)")
    ax_s.set_xlabel("training minutes (evaluations excluded)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
