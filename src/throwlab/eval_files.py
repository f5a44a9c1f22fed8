"""``throwlab eval``'s work: one policy's held-out evaluations and the files they go to.

:class:`EvalRunCfg` is light (the CLI inherits it); :func:`run_evaluation` imports the simulator
when it runs. Each written file records the command that reproduces it.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Literal

from tyro.conf import arg

from throwlab.config_check import check_writable_dir
from throwlab.options import ActuatorOptions


@dataclass(frozen=True, kw_only=True)
class EvalRunCfg(ActuatorOptions):
    """Evaluate a policy on held-out targets: E predicted and simulated, stability, failures (JSON + Markdown)."""

    policy: str = "quadruped_arm-distance-4m"
    """A shipped policy name or a policy.pt path."""
    episodes: int = 1000
    seed: int = 10_000
    """Seed of the held-out targets (training runs use 0.. by default)."""
    no_randomization: bool = False
    """Evaluate the nominal system (domain randomisation off)."""
    actions: Literal["mean", "sampled", "both"] = "both"
    """The policy's mean actions, actions sampled from its Gaussian (the paper's stability protocol), or both."""
    r_range_m: Annotated[tuple[float, float] | None, arg(aliases=("--r-range",))] = None
    """Target distance range (m), e.g. 3 8 (default: a shipped policy's the range its name promises,
    ``…-3to8m`` 3–8 m; a policy file's its final training range)."""
    out: str | None = None
    """Write metrics.json and summary.md into this directory."""
    record_episodes: bool = False
    """With --out: also write every episode's motion as episodes_MODE.npz (about 100 bytes per
    episode and control step), to replay in ``throwlab view --episodes``."""
    release_delay_s: Annotated[float | None, arg(aliases=("--release-delay",))] = None
    """Run the hand with exactly this opening delay (s, a whole number of 20 ms control steps; no
    jitter) instead of the policy's own (0.1 s): how much the policy relies on its gripper's timing."""
    randomization_sweep: bool = False
    """Instead: where the error comes from — mean-action evaluations with all randomisation terms,
    each term alone and none (a Markdown table; randomization_sweep.md with --out)."""
    perturb: tuple[str, ...] = ()
    """Run on a robot that is not the model: NAME=VALUE or NAME=LOW:HIGH items, e.g.
    ``--perturb obs_latency_s=0.02 kp_scale=0.8`` (names: docs/robustness.md)."""
    robustness: bool = False
    """Instead: the robustness benchmark — mean-action evaluations on the nominal robot, under each
    perturbation of the standard set alone and under all of them drawn at once (a Markdown table
    and JSON; robustness.md and robustness.json with --out). Use --episodes 200 for the documented
    figures."""
    compensate_latency: bool = False
    """Evaluate with the latency compensation on (extrapolated readings, the release held by the
    actuation latency; docs/robustness.md), for a policy trained without it; a policy trained with
    it always has it."""

    def command(self) -> str:
        """The ``throwlab eval`` command line that reproduces this evaluation."""
        parts = [f"throwlab eval --policy {self.policy} --episodes {self.episodes} --seed {self.seed}"]
        parts += [f"--release-delay-s {self.release_delay_s:g}"] if self.release_delay_s is not None else []
        parts += ["--perturb " + " ".join(self.perturb)] if self.perturb else []
        parts += ["--compensate-latency"] if self.compensate_latency else []
        if self.robustness:
            parts += [f"--r-range-m {self.r_range_m[0]:g} {self.r_range_m[1]:g}"] if self.r_range_m else []
            parts += (
                [f"--actuator-model {self.actuator_model} --allow-actuator-mismatch"] if self.actuator_model else []
            )
            return " ".join([*parts, "--robustness"])
        if self.randomization_sweep:
            parts += [f"--r-range-m {self.r_range_m[0]:g} {self.r_range_m[1]:g}"] if self.r_range_m else []
            return " ".join([*parts, "--randomization-sweep"])
        parts += ["--no-randomization"] if self.no_randomization else []
        parts += [f"--actions {self.actions}"]
        parts += ["--record-episodes"] if self.record_episodes else []
        parts += [f"--r-range-m {self.r_range_m[0]:g} {self.r_range_m[1]:g}"] if self.r_range_m else []
        if self.actuator_model:
            parts += [f"--actuator-model {self.actuator_model} --allow-actuator-mismatch"]
        return " ".join(parts)


def run_evaluation(cfg: EvalRunCfg, *, log: Callable[[str], None] = print) -> None:
    """Evaluate ``cfg.policy`` (or sweep its randomisation terms), printing each result through
    ``log``; with ``cfg.out``, write ``metrics.json`` and ``summary.md`` (or
    ``randomization_sweep.md``) there. Bad options and an unwritable ``out`` fail before the work."""
    if cfg.episodes < 1:
        raise ValueError("episodes must be >= 1")
    if cfg.randomization_sweep and cfg.no_randomization:
        raise ValueError("--randomization-sweep switches the terms itself; drop --no-randomization")
    if cfg.record_episodes and (cfg.randomization_sweep or cfg.robustness or not cfg.out):
        raise ValueError("--record-episodes writes into --out DIR (and not with --randomization-sweep or --robustness)")
    if cfg.robustness and (
        cfg.randomization_sweep or cfg.perturb or cfg.release_delay_s is not None or cfg.no_randomization
    ):
        raise ValueError(
            "--robustness runs its own perturbations; drop --randomization-sweep, --perturb, --release-delay-s and --no-randomization"
        )
    if cfg.randomization_sweep and cfg.perturb:
        raise ValueError("--randomization-sweep runs on the nominal robot; drop --perturb")
    from throwlab.robustness import parse_perturbations

    perturbation = parse_perturbations(cfg.perturb)
    release_delay = perturbation.hand_delay_s(cfg.release_delay_s)
    if cfg.out:
        check_writable_dir(cfg.out)
    from throwlab import evaluate, evaluate_grids, evaluate_markdown
    from throwlab.policies import load_policy, on_actuator_model, promised_r_range_m, with_latency_compensation

    promised = promised_r_range_m(cfg.policy) if cfg.r_range_m is None else None
    if promised is not None:
        cfg = dataclasses.replace(cfg, r_range_m=promised)
        log(
            f"targets r in [{promised[0]:g}, {promised[1]:g}] m, the range {cfg.policy} is shipped for (--r-range-m to change)"
        )

    policy = on_actuator_model(load_policy(cfg.policy), cfg.actuator_model, allow_mismatch=cfg.allow_actuator_mismatch)
    if cfg.compensate_latency:
        policy = with_latency_compensation(policy)
    out = Path(cfg.out) if cfg.out else None
    if cfg.robustness:
        from throwlab.robustness import robustness_benchmark, robustness_markdown

        rows = robustness_benchmark(
            policy, num_episodes=cfg.episodes, seed=cfg.seed, target_r_range_m=cfg.r_range_m, log=log
        )
        text = robustness_markdown(cfg.policy, rows, cfg.command())
        log(text.rstrip("\n"))
        if out:
            out.mkdir(parents=True, exist_ok=True)
            doc = {"policy": cfg.policy, "command": cfg.command(), "rows": [r.to_dict() for r in rows]}
            (out / "robustness.json").write_text(json.dumps(doc, indent=2))
            (out / "robustness.md").write_text(text)
            log(f"wrote {out / 'robustness.json'} and {out / 'robustness.md'}")
        return
    if cfg.randomization_sweep:
        rows = []
        for label, result in evaluate_grids.randomization_sweep(
            policy,
            num_episodes=cfg.episodes,
            seed=cfg.seed,
            target_r_range_m=cfg.r_range_m,
            release_delay_s=cfg.release_delay_s,
        ):
            log(f"{label}: {result.report()}")
            rows.append((label, result))
        text = evaluate_markdown.sweep_markdown(cfg.policy, rows, cfg.command())
        log(text.rstrip("\n"))
        if out:
            out.mkdir(parents=True, exist_ok=True)
            (out / "randomization_sweep.md").write_text(text)
            log(f"wrote {out / 'randomization_sweep.md'}")
        return
    modes = ["mean", "sampled"] if cfg.actions == "both" else [cfg.actions]
    command = cfg.command()
    results = {}
    for mode in modes:
        rec = evaluate.evaluate_episodes(
            policy,
            num_episodes=cfg.episodes,
            seed=cfg.seed,
            domain_randomization=not cfg.no_randomization,
            target_r_range_m=cfg.r_range_m,
            sample_actions=mode == "sampled",
            record_motion=cfg.record_episodes,
            release_delay_s=release_delay,
            robot_variation=perturbation.variation,
        )
        results[mode] = evaluate.summarize_episodes(
            rec,
            domain_randomization=not cfg.no_randomization,
            seed=cfg.seed,
            sample_actions=mode == "sampled",
            actuator_model=policy.env_cfg.resolved_actuator_model,
            home_targets=policy.env_cfg.robot_spec.home_targets,
        )
        if cfg.record_episodes and out:
            from throwlab.episode_file import from_records

            meta = {
                "policy": cfg.policy,
                "robot": policy.env_cfg.robot,
                "actuator_model": policy.env_cfg.resolved_actuator_model,
                "home_targets": policy.env_cfg.robot_spec.home_targets,
                "actions": mode,
                "command": command,
            }
            path = from_records(rec, meta).save(out / f"episodes_{mode}.npz")
            log(f"wrote {path} (replay: throwlab view --episodes {path})")
    for result in results.values():
        log(result.report())
    if out:
        metrics = {
            "policy": cfg.policy,
            "command": command,
            "perturb": list(cfg.perturb),
            **{m: r.to_dict() for m, r in results.items()},
        }
        out.mkdir(parents=True, exist_ok=True)
        (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
        (out / "summary.md").write_text(evaluate_markdown.summary_markdown(cfg.policy, results, command))
        log(f"wrote {out / 'metrics.json'} and {out / 'summary.md'}")
