"""Ship a trained run's policy with the package: ``python -m throwlab.ship RUN_DIR NAME``.

Copies ``RUN_DIR/policy.pt`` to ``throwlab/policies/shipped/NAME/`` and writes ``metrics.json``
next to it: the evaluation on held-out targets (1000 episodes, seed 10000, domain
randomisation on, as in training) and the run's own training metrics.
``python -m throwlab.ship --reevaluate NAME`` measures a shipped policy again in place.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

from throwlab.evaluate import evaluate_policy
from throwlab.policies import SHIPPED, load_policy, shipped_path
from throwlab.presets import GENERAL_RANGE_M


def _evaluate(
    policy_path: Path, name: str, episodes: int, seed: int, r_range: tuple[float, float] | None = None
) -> tuple[dict, str]:
    policy = load_policy(policy_path)
    # General-task policies are evaluated on the paper's range (quadruped 3–8 m, humanoid 1–5 m),
    # though training widened the sampled range to [1, max]; ``r_range`` for one made for another.
    if r_range is None and policy.env_cfg.task == "general":
        r_range = GENERAL_RANGE_M[policy.env_cfg.robot]
    result = evaluate_policy(
        policy, num_episodes=episodes, seed=seed, domain_randomization=True, target_r_range_m=r_range
    )
    command = f"throwlab eval --policy {name} --episodes {episodes} --seed {seed}" + (
        f" --r-range-m {r_range[0]:g} {r_range[1]:g}" if r_range else ""
    )
    print(f"{name}: {result.report()}")
    return result.to_dict(), command


def ship(
    run_dir: str | Path,
    name: str,
    *,
    episodes: int = 1000,
    seed: int = 10_000,
    r_range: tuple[float, float] | None = None,
) -> dict:
    run_dir = Path(run_dir)
    source = run_dir / "policy.pt"
    if not source.exists():
        raise FileNotFoundError(f"{source} does not exist; train first (throwlab train)")
    dest = shipped_path(name)
    dest.parent.mkdir(parents=True, exist_ok=True)
    evaluation, command = _evaluate(source, name, episodes, seed, r_range)
    shutil.copyfile(source, dest)
    metrics = {
        "name": name,
        "eval": evaluation,
        "eval_command": command,
        "train": json.loads((run_dir / "metrics.json").read_text()),
        "train_config": json.loads((run_dir / "config.json").read_text()),
    }
    (dest.parent / "metrics.json").write_text(json.dumps(metrics, indent=2))
    return metrics


def reevaluate(name: str, *, episodes: int = 1000, seed: int = 10_000) -> dict:
    """Measure a shipped policy again (after a change to evaluation) and rewrite its ``eval`` entry."""
    path = shipped_path(name)
    metrics = json.loads((path.parent / "metrics.json").read_text())
    r_range = (
        tuple(metrics["eval"]["target_r_range_m"]) if metrics["train_config"]["env"]["task"] == "general" else None
    )
    metrics["eval"], metrics["eval_command"] = _evaluate(path, name, episodes, seed, r_range)
    (path.parent / "metrics.json").write_text(json.dumps(metrics, indent=2))
    return metrics


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("run_dir", nargs="?", help="training run to ship (omit with --reevaluate)")
    parser.add_argument("name", choices=SHIPPED)
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--reevaluate", action="store_true", help="re-measure the shipped policy NAME in place")
    parser.add_argument(
        "--r-range-m",
        "--r-range",
        nargs=2,
        type=float,
        metavar=("LO", "HI"),
        help="general task: targets' range (default: the paper's)",
    )
    args = parser.parse_args(argv)
    try:
        if args.reevaluate:
            reevaluate(args.name, episodes=args.episodes)
        elif args.run_dir is None:
            raise ValueError("give RUN_DIR NAME, or --reevaluate NAME")
        else:
            ship(
                args.run_dir,
                args.name,
                episodes=args.episodes,
                r_range=tuple(args.r_range_m) if args.r_range_m else None,
            )
    except (FileNotFoundError, ValueError) as err:
        print(f"ship: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
