"""``throwlab`` command line: ``throwlab bench sim|env`` and ``throwlab render``."""

from __future__ import annotations

import os

# Headless rendering on machines without a display; must be set before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

import sys  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from typing import Literal  # noqa: E402

import tyro  # noqa: E402

RobotName = Literal["quadruped_arm", "humanoid"]


@dataclass(kw_only=True)
class BenchSim:
    """Physics steps/s of raw mujoco.batch vs the throwlab simulator layer, measured in one run."""

    robot: RobotName = "quadruped_arm"
    """Robot to simulate."""
    num_envs: int = 1024
    """Number of parallel simulations."""
    num_threads: int = 0
    """Worker threads (0: all CPUs)."""
    decimation: int = 4
    """Physics steps per call (4 x 5 ms = one 50 Hz control step)."""
    rounds: int = 5
    """Alternating timing rounds; the best of each side is kept."""

    def run(self) -> None:
        from throwlab.bench import bench_sim

        if self.num_envs < 1 or self.decimation < 1 or self.rounds < 1:
            raise ValueError("num-envs, decimation and rounds must be >= 1")
        print(
            bench_sim(
                self.robot, self.num_envs, num_threads=self.num_threads, decimation=self.decimation, rounds=self.rounds
            ).report()
        )


@dataclass(kw_only=True)
class BenchEnv:
    """Env steps/s of ThrowEnv under random actions vs raw mujoco.batch stepping, measured in one run."""

    robot: RobotName = "quadruped_arm"
    """Robot to simulate."""
    num_envs: int = 1024
    """Number of parallel envs."""
    num_threads: int = 0
    """Worker threads (0: all CPUs)."""
    rounds: int = 5
    """Alternating timing rounds; the best of each side is kept."""
    steps_per_round: int = 20
    """50 Hz env steps per round."""
    torch_threads: int = 1
    """torch intra-op threads while the env steps (1: torch's OpenMP workers leave the cores to physics)."""

    def run(self) -> None:
        from throwlab.bench import bench_env

        if self.num_envs < 1 or self.rounds < 1 or self.steps_per_round < 1 or self.torch_threads < 1:
            raise ValueError("num-envs, rounds, steps-per-round and torch-threads must be >= 1")
        result = bench_env(
            self.robot,
            self.num_envs,
            num_threads=self.num_threads,
            rounds=self.rounds,
            steps_per_round=self.steps_per_round,
            torch_threads=self.torch_threads,
        )
        print(result.report())


@dataclass(kw_only=True)
class Render:
    """Render a robot in its home pose holding the ball to a PNG (headless)."""

    robot: RobotName = "quadruped_arm"
    """Robot to render."""
    out: str = "robot.png"
    """Output PNG path."""
    width: int = 640
    height: int = 480

    def run(self) -> None:
        from throwlab.render import render_home, save_png

        path = save_png(render_home(self.robot, width=self.width, height=self.height), self.out)
        print(f"wrote {path}")


# Command groups: `throwlab GROUP SUBCOMMAND` or `throwlab COMMAND`.
COMMANDS: dict[str, type | dict[str, type]] = {
    "bench": {"sim": BenchSim, "env": BenchEnv},
    "render": Render,
}


def _usage() -> str:
    lines = ["usage: throwlab COMMAND [options]   (throwlab COMMAND --help for options)", "", "commands:"]
    for name, entry in COMMANDS.items():
        subs = entry.items() if isinstance(entry, dict) else [(None, entry)]
        for sub, cls in subs:
            label = f"{name} {sub}" if sub else name
            lines.append(f"  {label:<14} {(cls.__doc__ or '').strip().splitlines()[0]}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if not args or args[0] in ("-h", "--help"):
        print(_usage())
        return 0 if args else 2
    entry = COMMANDS.get(args[0])
    prog = f"throwlab {args[0]}"
    rest = args[1:]
    if isinstance(entry, dict):
        if not rest or rest[0] not in entry:
            print(f"throwlab: error: '{args[0]}' needs one of: {', '.join(entry)}\n\n{_usage()}", file=sys.stderr)
            return 2
        prog, entry, rest = f"{prog} {rest[0]}", entry[rest[0]], rest[1:]
    if entry is None:
        print(f"throwlab: error: unknown command {args[0]!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    command = tyro.cli(entry, args=rest, prog=prog)
    try:
        command.run()
    except (ValueError, FileNotFoundError, RuntimeError) as err:
        print(f"throwlab: error: {err}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
