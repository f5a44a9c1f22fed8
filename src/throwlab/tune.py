"""``throwlab tune``: Optuna TPE over the paper's curriculum, reward and observation parameters.

Each trial trains a preset for a fixed budget with the trial's parameters and is scored with the
paper's objective, r_throw + min(r_stab, 0.75): mean throw reward per episode plus the share of
stable episodes clipped at 0.75, measured on held-out targets at the end. Every iteration
reports the training rollouts' value of the same objective, so a pruner (Optuna's median
pruner) can stop bad trials early. ``workers`` processes share the study's storage and ask for
trials asynchronously; a SQLite file is the embedded default, and a PostgreSQL URL
(``postgresql://user@host/db``) runs one study across machines. Every running trial records a
heartbeat in the storage; a trial whose heartbeat stopped (its worker died) is marked failed by
whichever worker next starts or asks for a trial, never a live worker's trial, so workers may join
a running study at any time. A killed study resumes where it stopped: finished trials stay, and
the study runs until it has ``trials`` finished (complete or pruned) trials. A study records its
preset and per-trial budget; a worker with others is refused.
"""

from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing as mp
import os
import socket
import statistics
import time
import warnings
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

# throwlab.train (torch, rsl_rl, mujoco) is imported inside the functions that train, so that
# importing TuneCfg (the CLI does) stays light.

OBJECTIVE_STABILITY_CLIP = 0.75

# The paper's tuned parameters (Table III) and their ranges here.
PARAMS = (
    "stability_reward_share",
    "stability_threshold",
    "accuracy_threshold",
    "gru",
    "desired_kl",
    "roll_reward_share",
    "reward_scale",
    "value_loss_coef",
    "observe_foot_pitch",
    "observe_body_roll",
    "observe_displacement",
    "observe_ball_released",
)


# Parameters added to the search space after studies existed, with the value their older trials
# trained with (the switch did not exist: off).
LATER_PARAMS = {"observe_foot_pitch": False}


def with_later_params(params: dict[str, Any]) -> dict[str, Any]:
    """``params`` completed with :data:`LATER_PARAMS` where an older trial lacks them."""
    return {**LATER_PARAMS, **params}


@dataclass(frozen=True, kw_only=True)
class TuneCfg:
    preset: str = "humanoid-general-full"
    study: str = "throwlab"
    trials: int = 20
    """Finished trials (complete or pruned) the study runs to."""
    storage: str | None = None
    """Optuna storage URL (default: sqlite:///OUT_DIR/STUDY.db)."""
    workers: int = 1
    """Processes sharing the storage (each trains one trial at a time)."""
    iterations: int = 60
    """PPO iterations per trial."""
    num_envs: int = 256
    eval_episodes: int = 128
    """Held-out episodes scoring each finished trial."""
    seed: int = 0
    out_dir: str = "tune"
    """Trial run directories and the default SQLite file."""
    tiny_network: bool = False
    """Tests only: a small network and short rollouts."""

    def __post_init__(self) -> None:
        if self.trials < 1 or self.workers < 1 or self.iterations < 1 or self.num_envs < 1 or self.eval_episodes < 1:
            raise ValueError("trials, workers, iterations, num_envs and eval_episodes must be >= 1")
        if not self.study or not all(c.isalnum() or c in "-_." for c in self.study):
            raise ValueError(f"study name {self.study!r} must be letters, digits, '-', '_' or '.' (it names a file)")

    @property
    def budget(self) -> dict[str, Any]:
        """What makes trials of one study comparable; recorded in the study, checked on joining."""
        return {
            "preset": self.preset,
            "iterations": self.iterations,
            "num_envs": self.num_envs,
            "eval_episodes": self.eval_episodes,
            "tiny_network": self.tiny_network,
        }

    @property
    def storage_url(self) -> str:
        return self.storage or f"sqlite:///{Path(self.out_dir).resolve() / (self.study + '.db')}"


def objective_value(accuracy: float, stability: float) -> float:
    """The paper's objective: r_throw + min(r_stab, 0.75) (both means over episodes, in [0, 1])."""
    return accuracy + min(stability, OBJECTIVE_STABILITY_CLIP)


def trial_cfg(params: dict[str, Any], tcfg: TuneCfg, *, seed: int):
    """The preset with a trial's parameters applied (also how the best parameters become a preset)."""
    from throwlab import presets
    from throwlab.cpus import usable_cpus
    from throwlab.tasks.throw.cfg import RewardWeights

    cfg = presets.make_preset(tcfg.preset, num_envs=tcfg.num_envs, max_iterations=tcfg.iterations, seed=seed)
    ppo = dataclasses.replace(
        cfg.ppo,
        gru=bool(params["gru"]),
        desired_kl=float(params["desired_kl"]),
        value_loss_coef=params["value_loss_coef"],
    )
    if tcfg.tiny_network:
        ppo = dataclasses.replace(ppo, hidden_dims=(32, 32), gru_hidden_dim=32, num_steps_per_env=8, num_mini_batches=2)
    scale, stab, roll = params["reward_scale"], params["stability_reward_share"], params["roll_reward_share"]
    threads = max(1, usable_cpus() // tcfg.workers)
    env = dataclasses.replace(
        cfg.env,
        num_threads=threads,
        rewards=RewardWeights(throw=scale * (1.0 - stab - roll), stability=scale * stab, roll=scale * roll),
        observe_foot_pitch=bool(with_later_params(params)["observe_foot_pitch"]),
        observe_body_roll=bool(params["observe_body_roll"]),
        observe_displacement=bool(params["observe_displacement"]),
        observe_ball_released=bool(params["observe_ball_released"]),
    )
    cur = dataclasses.replace(
        cfg.curriculum,
        stability_threshold=float(params["stability_threshold"]),
        accuracy_threshold=float(params["accuracy_threshold"]),
    )
    notes = cfg.notes + f" Tuned parameters: {json.dumps(params, sort_keys=True)}."
    return dataclasses.replace(
        cfg,
        env=env,
        ppo=ppo,
        curriculum=cur,
        notes=notes,
        save_every=max(1, tcfg.iterations),
        update_torch_threads=threads,
    )


def default_params(preset: str) -> dict[str, Any]:
    """The preset's own settings in the search space's terms (enqueued as a study's first trial)."""
    from throwlab import presets

    cfg = presets.make_preset(preset)
    w = cfg.env.resolved_rewards
    scale = w.throw + w.stability + w.roll
    return {
        "stability_reward_share": w.stability / scale,
        "stability_threshold": cfg.curriculum.stability_threshold,
        "accuracy_threshold": cfg.curriculum.accuracy_threshold,
        "gru": cfg.ppo.gru,
        "desired_kl": cfg.ppo.desired_kl,
        "roll_reward_share": w.roll / scale,
        "reward_scale": scale,
        "value_loss_coef": cfg.ppo.value_loss_coef,
        "observe_foot_pitch": cfg.env.observe_foot_pitch,
        "observe_body_roll": cfg.env.observe_body_roll,
        "observe_displacement": cfg.env.observe_displacement,
        "observe_ball_released": cfg.env.observe_ball_released,
    }


def suggest(trial) -> dict[str, Any]:
    """The search space (shares of the reward scale as in the paper: λ = scale · (1 − s − roll, s, roll))."""
    return {
        "stability_reward_share": trial.suggest_float("stability_reward_share", 0.0, 0.15),
        "stability_threshold": trial.suggest_float("stability_threshold", 0.0, 0.6),
        "accuracy_threshold": trial.suggest_float("accuracy_threshold", 0.2, 0.8),
        "gru": trial.suggest_categorical("gru", [False, True]),
        "desired_kl": trial.suggest_float("desired_kl", 0.005, 0.03, log=True),
        "roll_reward_share": trial.suggest_float("roll_reward_share", 0.0, 0.3),
        "reward_scale": trial.suggest_float("reward_scale", 0.5, 3.0),
        "value_loss_coef": trial.suggest_float("value_loss_coef", 0.5, 1.5),
        "observe_foot_pitch": trial.suggest_categorical("observe_foot_pitch", [False, True]),
        "observe_body_roll": trial.suggest_categorical("observe_body_roll", [False, True]),
        "observe_displacement": trial.suggest_categorical("observe_displacement", [False, True]),
        "observe_ball_released": trial.suggest_categorical("observe_ball_released", [False, True]),
    }


def _objective(trial, tcfg: TuneCfg) -> float:
    import optuna

    from throwlab import train as tr
    from throwlab.evaluate import evaluate_policy
    from throwlab.policies import load_policy

    # Which process on which machine ran the trial (a study's workers may be anywhere).
    trial.set_user_attr("worker", f"{socket.gethostname()}:{os.getpid()}")
    params = suggest(trial)
    cfg = trial_cfg(params, tcfg, seed=tcfg.seed + trial.number)
    run = Path(tcfg.out_dir) / tcfg.study / f"trial-{trial.number:04d}"

    def report(rec) -> bool:
        if rec.episodes == 0:
            return False
        trial.report(objective_value(rec.accuracy, rec.stability), step=rec.iteration)
        return trial.should_prune()

    with open(os.devnull, "w") as quiet:
        metrics = tr.train(cfg, run, out=quiet, on_iteration=report)
    if metrics["stopped_early"]:
        raise optuna.TrialPruned(f"pruned at iteration {metrics['iterations']}")
    result = evaluate_policy(load_policy(run / "policy.pt"), num_episodes=tcfg.eval_episodes, seed=10_000)
    trial.set_user_attr("accuracy", result.accuracy)
    trial.set_user_attr("stability", result.stability_rate)
    trial.set_user_attr("throw_error_m", result.mean_throw_error_m)
    return objective_value(result.accuracy, result.stability_rate)


HEARTBEAT_S = 10
"""Seconds between a running trial's heartbeats in the storage."""
GRACE_S = 60
"""A running trial whose last heartbeat is older than this (s) belongs to a dead worker: failed."""


def _storage(tcfg: TuneCfg):
    """The study's RDB storage with heartbeats, or a one-line error for a URL that cannot be used."""
    import optuna

    url = tcfg.storage_url
    try:
        if url.startswith("sqlite:///"):
            Path(url.removeprefix("sqlite:///")).parent.mkdir(parents=True, exist_ok=True)
        with warnings.catch_warnings():  # heartbeats are "experimental" in Optuna; we rely on them knowingly
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            return optuna.storages.RDBStorage(url, heartbeat_interval=HEARTBEAT_S, grace_period=GRACE_S)
    except Exception as err:  # SQLAlchemy, driver import and connection errors come in many types
        reason = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise ValueError(f"cannot open the tuning storage {url}: {reason}") from None


def study_cfg(tcfg: TuneCfg) -> TuneCfg:
    """``tcfg`` with the preset and budget the existing study records (for reports of a study)."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    try:
        study = optuna.load_study(study_name=tcfg.study, storage=_storage(tcfg))
    except KeyError:
        raise ValueError(f"no study {tcfg.study!r} in {tcfg.storage_url}; run `throwlab tune` first") from None
    recorded = study.user_attrs.get("budget")
    if not isinstance(recorded, dict):
        raise ValueError(
            f"study {tcfg.study!r} in {tcfg.storage_url} was not created by throwlab tune (it records no budget)"
        )
    return dataclasses.replace(tcfg, **{k: v for k, v in recorded.items() if k in tcfg.budget})


def _study(tcfg: TuneCfg, *, create: bool):
    import optuna

    sampler = optuna.samplers.TPESampler(seed=None if tcfg.workers > 1 else tcfg.seed, constant_liar=True)
    pruner = optuna.pruners.MedianPruner(n_startup_trials=3, n_warmup_steps=max(1, tcfg.iterations // 3))
    storage = _storage(tcfg)
    if create:
        study = optuna.create_study(
            study_name=tcfg.study,
            storage=storage,
            direction="maximize",
            sampler=sampler,
            pruner=pruner,
            load_if_exists=True,
        )
    else:
        try:
            study = optuna.load_study(study_name=tcfg.study, storage=storage, sampler=sampler, pruner=pruner)
        except KeyError:
            raise ValueError(f"no study {tcfg.study!r} in {tcfg.storage_url}; run `throwlab tune` first") from None
    recorded = study.user_attrs.get("budget")
    if recorded is None and (not create or study.get_trials(deepcopy=False)):
        # throwlab records its budget when it creates a study: without one, another tool made it.
        raise ValueError(
            f"study {tcfg.study!r} in {tcfg.storage_url} was not created by throwlab tune (it records no "
            "budget): name a new --study"
        )
    if recorded is None:
        study.set_user_attr("budget", tcfg.budget)
    elif recorded is not None and recorded != tcfg.budget:
        diff = ", ".join(f"{k} {recorded.get(k)!r} (not {v!r})" for k, v in tcfg.budget.items() if recorded.get(k) != v)
        raise ValueError(
            f"study {tcfg.study!r} runs with {diff}: join it with the same settings, or name a new --study"
        )
    return study


def _finished(study) -> int:
    import optuna

    return len(
        study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED))
    )


def _worker(tcfg: TuneCfg, worker: int) -> None:
    import optuna
    import torch

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    torch.set_num_threads(1)
    # K workers share the machine's cores (trial_cfg gives each cpu_count // K threads).
    study = _study(tcfg, create=False)
    stop = optuna.study.MaxTrialsCallback(
        tcfg.trials, states=(optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED)
    )
    while _finished(study) < tcfg.trials:
        study.optimize(lambda t: _objective(t, tcfg), n_trials=1, callbacks=[stop], catch=(RuntimeError, ValueError))


def _wait_for_waiting_trials_claimed(study, first_worker, timeout_s: float = 600.0) -> None:
    """Block until the study has no WAITING trial (or the first worker has exited, or a timeout)."""
    import optuna

    deadline = time.monotonic() + timeout_s
    while first_worker.is_alive() and time.monotonic() < deadline:
        if not study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.WAITING,)):
            return
        time.sleep(0.2)


def tune(tcfg: TuneCfg, *, log=print) -> dict[str, Any]:
    """Run (or continue) the study to ``tcfg.trials`` finished trials with ``tcfg.workers`` processes."""
    import optuna

    Path(tcfg.out_dir).mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = _study(tcfg, create=True)
    if not study.get_trials(deepcopy=False):
        # The first trial is the preset's own settings: the baseline the tuned ones must beat.
        study.enqueue_trial(default_params(tcfg.preset), user_attrs={"baseline": True})
    # Trials whose worker died (no heartbeat for GRACE_S) never finish: fail them. A live worker's
    # running trial keeps its heartbeat and is left alone (Optuna also does this in every ask).
    running_state = (optuna.trial.TrialState.RUNNING,)
    before = len(study.get_trials(deepcopy=False, states=running_state))
    optuna.storages.fail_stale_trials(study)
    running = len(study.get_trials(deepcopy=False, states=running_state))
    stale = before - running
    done = _finished(study)
    log(
        f"tune {tcfg.study}: {done}/{tcfg.trials} trials finished"
        + (f", {running} running in other workers" if running else "")
        + (f", {stale} trial(s) of dead workers marked failed" if stale else "")
        + f"; {tcfg.workers} worker(s), storage {tcfg.storage_url}"
    )
    if done < tcfg.trials:
        if tcfg.workers == 1:
            _worker(tcfg, 0)
        else:
            ctx = mp.get_context("spawn")
            procs = [ctx.Process(target=_worker, args=(tcfg, k)) for k in range(tcfg.workers)]
            procs[0].start()
            # Enqueued trials (the baseline) are claimed with SELECT ... FOR UPDATE, which SQLite
            # lacks: two workers starting together can both run one (optuna/optuna#4002; the
            # second then fails with "Cannot tell a COMPLETE trial"). The first worker claims
            # them before the others start.
            _wait_for_waiting_trials_claimed(study, procs[0])
            for p in procs[1:]:
                p.start()
            for p in procs:
                p.join()
            failed = [p.exitcode for p in procs if p.exitcode]
            if failed:
                raise RuntimeError(f"{len(failed)} tuning worker(s) exited with {failed}; rerun to continue the study")
    study = _study(tcfg, create=False)
    return summary(study)


def summary(study) -> dict[str, Any]:
    import optuna

    states = Counter(t.state.name for t in study.get_trials(deepcopy=False))
    complete = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))
    best = study.best_trial if complete else None
    return {
        "study": study.study_name,
        "trials": dict(states),
        "best_value": best.value if best else math.nan,
        "best_params": best.params if best else {},
        "best_trial": best.number if best else None,
    }


def report(tcfg: TuneCfg, *, top: int = 10) -> tuple[str, dict[str, Any] | None]:
    """Markdown: parameter importances and the top trial / top-``top`` mean-or-mode table (paper Table III),
    and the best parameters (None if no trial completed)."""
    import optuna

    study = _study(tcfg, create=False)
    complete = [t for t in study.get_trials(deepcopy=False) if t.state == optuna.trial.TrialState.COMPLETE]
    states = Counter(t.state.name for t in study.get_trials(deepcopy=False))
    lines = [
        f"# Tuning study `{tcfg.study}` ({tcfg.preset})",
        "",
        f"Storage `{tcfg.storage_url}`; trials: "
        + ", ".join(f"{n} {s.lower()}" for s, n in sorted(states.items()))
        + f"; budget {tcfg.iterations} iterations × {tcfg.num_envs} envs per trial, scored on "
        f"{tcfg.eval_episodes} held-out targets with r_throw + min(r_stab, 0.75).",
        "",
    ]
    if not complete:
        return "\n".join(lines + ["No trial has completed yet."]) + "\n", None
    ranked = sorted(complete, key=lambda t: t.value, reverse=True)
    best, top_trials = ranked[0], ranked[:top]
    try:
        importance = optuna.importance.get_param_importances(study) if len(complete) >= 2 else {}
    except (RuntimeError, ValueError) as err:  # too few distinct trials for the evaluator
        importance = {}
        lines += [f"(importances unavailable: {err})", ""]
    lines += [
        f"Best trial {best.number}: objective {best.value:.3f} (accuracy {best.user_attrs.get('accuracy', math.nan):.3f}, "
        f"stability {best.user_attrs.get('stability', math.nan):.3f}, mean error "
        f"{best.user_attrs.get('throw_error_m', math.nan):.3f} m).",
        "",
        f"| parameter | importance (%) | top trial | top-{len(top_trials)} mean or mode |",
        "|---|---|---|---|",
    ]
    for name in sorted(PARAMS, key=lambda n: -importance.get(n, 0.0)):
        values = [t.params[name] for t in top_trials if name in t.params]
        if not values:
            continue
        if isinstance(values[0], bool):
            agg = Counter(values).most_common(1)[0][0]
            fmt = str
        else:
            agg = statistics.fmean(values)

            def fmt(v):
                return f"{v:.3g}"

        imp = importance.get(name)
        lines.append(
            f"| {name} | {'–' if imp is None else f'{100 * imp:.2f}'} | "
            f"{fmt(best.params[name]) if name in best.params else '–'} | {fmt(agg)} |"
        )
    lines += ["", f"Importances: Optuna {optuna.__version__}'s default importance evaluator over the completed trials."]
    return "\n".join(lines) + "\n", dict(best.params)


def params_digest(params: dict[str, Any]) -> str:
    """8 hex digits identifying a parameter set (switches missing from old trials count as off)."""
    import hashlib

    return hashlib.sha256(json.dumps(with_later_params(params), sort_keys=True).encode()).hexdigest()[:8]


def compare(tcfg: TuneCfg, params: dict[str, Any], *, seeds: tuple[int, ...] = (100, 101), log=print) -> dict[str, Any]:
    """Train the preset's defaults and ``params`` at the study's budget with the same fresh seeds and
    score both on the same held-out targets: does tuning beat the defaults (mean ± std over seeds)?"""
    from throwlab import train as tr
    from throwlab.evaluate import evaluate_policy
    from throwlab.policies import load_policy

    out: dict[str, Any] = {}
    for label, p in (("default", default_params(tcfg.preset)), ("tuned", params)):
        scores = []
        for seed in seeds:
            # Keyed by the parameters: a later best trial must not reuse another's runs.
            run = Path(tcfg.out_dir) / tcfg.study / f"compare-{label}-{params_digest(p)}-s{seed}"
            if not (run / "policy.pt").exists():
                with open(os.devnull, "w") as quiet:
                    tr.train(trial_cfg(p, dataclasses.replace(tcfg, workers=1), seed=seed), run, out=quiet)
            r = evaluate_policy(load_policy(run / "policy.pt"), num_episodes=tcfg.eval_episodes, seed=10_000)
            scores.append(
                {
                    "objective": objective_value(r.accuracy, r.stability_rate),
                    "accuracy": r.accuracy,
                    "stability": r.stability_rate,
                    "throw_error_m": r.mean_throw_error_m,
                }
            )
            log(f"  {label} seed {seed}: objective {scores[-1]['objective']:.3f}")
        values = [x["objective"] for x in scores]
        out[label] = {
            "seeds": list(seeds),
            "runs": scores,
            "mean_objective": statistics.fmean(values),
            "std_objective": statistics.stdev(values) if len(values) > 1 else 0.0,
        }
    return out


def compare_markdown(result: dict[str, Any]) -> str:
    lines = [
        "## Tuned vs default (same budget, fresh seeds, same held-out targets)",
        "",
        "| parameters | objective (mean ± std) | accuracy | stability | mean error (m) |",
        "|---|---|---|---|---|",
    ]
    for label in ("default", "tuned"):
        r = result[label]
        acc = statistics.fmean(x["accuracy"] for x in r["runs"])
        stab = statistics.fmean(x["stability"] for x in r["runs"])
        err = [x["throw_error_m"] for x in r["runs"] if x["throw_error_m"] == x["throw_error_m"]]
        lines.append(
            f"| {label} | {r['mean_objective']:.3f} ± {r['std_objective']:.3f} | {acc:.3f} | {stab:.3f} | "
            + (f"{statistics.fmean(err):.3f}" if err else "–")
            + " |"
        )
    d, t = result["default"], result["tuned"]
    gap = t["mean_objective"] - d["mean_objective"]
    noise = max(d["std_objective"], t["std_objective"])
    verdict = "beats" if gap > noise else ("is worse than" if gap < -noise else "is within seed noise of")
    lines += ["", f"Tuned {verdict} the defaults: {gap:+.3f} objective (largest seed std {noise:.3f}).", ""]
    return "\n".join(lines)


def write_best_preset(
    tcfg: TuneCfg, params: dict[str, Any], path: str | Path, *, max_iterations: int | None = None
) -> Path:
    """The best parameters as a TrainCfg JSON that ``throwlab train --config`` accepts (the preset's own
    iteration count unless ``max_iterations``)."""
    from throwlab import presets

    full = dataclasses.replace(tcfg, iterations=max_iterations or presets.make_preset(tcfg.preset).max_iterations)
    cfg = trial_cfg(params, dataclasses.replace(full, num_envs=presets.CPU_NUM_ENVS, tiny_network=False), seed=0)
    cfg = dataclasses.replace(cfg, save_every=25)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(cfg.to_dict(), indent=2))
    return path
