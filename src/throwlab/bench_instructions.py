"""``throwlab bench instructions``: the env's cost against raw ``mujoco.batch`` counted in CPU
instructions (Valgrind's callgrind), the time-free figure beside ``bench env``'s timed one.

Three sides run the same physics, each in its own process under callgrind:

- ``env``: :class:`~throwlab.tasks.throw.ThrowEnv` under random actions (N(0, 0.5²), as ``bench
  env``), recording the physics state its simulator steps from at each control step;
- ``raw``: raw (non-persistent) ``mujoco.batch`` stepping from exactly those states at the env's
  decimation (:func:`throwlab.bench.replay_batch`);
- ``raw_current``: the same, also computing the velocity stage at the new state and copying out the
  derived fields the simulator reads (``bench env``'s second raw side).

Each side runs twice, ``warmup + short`` and ``warmup + short + steps`` control steps after the same
start (imports, the model, the env's first steps); the difference of the two runs' instruction
totals, over ``steps``, is one control step's instructions with everything before it cancelled.
Instruction counts do not depend on what else the machine runs, so this figure can be taken on a
busy machine where a timed one cannot; it does not see what costs time without instructions
(cache misses, one core left idle while the other runs the task's serial work), which is why it
sits beside the timed benchmark rather than replacing it.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

SIDES = ("env", "raw", "raw_current")
"""The counted sides (module docstring)."""

WARMUP_STEPS = 3
"""Env control steps every run takes before the counted ones (the first steps' one-time work)."""

_OBJECT_GROUPS = (
    ("MuJoCo", ("libmujoco",)),
    ("MuJoCo's Python bindings", ("/mujoco/_",)),
    ("C library (memset, memcpy, math)", ("libc.so", "libm.so")),
    ("torch", ("libtorch", "libc10")),
    ("numpy", ("numpy",)),
    ("Python interpreter", ("libpython", "/bin/python")),
)
"""How the env's instructions are grouped by the shared object they run in (the first group one
of whose strings is in the object's path)."""


@dataclass(frozen=True)
class InstructionBenchResult:
    robot: str
    num_envs: int
    steps: int
    """Counted control steps (the difference of each side's two runs)."""
    per_step: dict[str, float]
    """Instructions per control step (all envs) of each side of :data:`SIDES`."""
    env_by_group: dict[str, float]
    """The env's instructions per control step by shared object (:data:`_OBJECT_GROUPS`, the rest
    ``other``)."""
    minutes: float

    @property
    def ratio(self) -> float:
        """raw / env: the env's rate against raw stepping's, were time proportional to instructions."""
        return self.per_step["raw"] / self.per_step["env"]

    @property
    def ratio_current(self) -> float:
        """raw_current / env: the same against the raw side that computes current sensors."""
        return self.per_step["raw_current"] / self.per_step["env"]

    def report(self) -> str:
        n = self.num_envs
        lines = [
            f"bench instructions: {self.robot}, {n} envs, {self.steps} counted control steps "
            f"(callgrind; {self.minutes:.1f} min)",
            f"  ThrowEnv.step         {self.per_step['env'] / 1e6:10.1f} M instructions per step "
            f"({self.per_step['env'] / n / 1e3:.0f} k per env step)",
            f"  raw mujoco.batch      {self.per_step['raw'] / 1e6:10.1f} M",
            f"  raw, sensors current  {self.per_step['raw_current'] / 1e6:10.1f} M "
            "(non-persistent: the velocity stage is recomputed, where the env's persistent data reuses it)",
            f"  ratio raw/env         {self.ratio:10.3f}   (instructions: the env's rate against raw stepping's)",
            f"  ratio raw_current/env {self.ratio_current:10.3f}",
            "  the env's instructions by where they run:",
        ]
        total = sum(self.env_by_group.values())
        for group, count in sorted(self.env_by_group.items(), key=lambda kv: -kv[1]):
            lines.append(f"    {group:34s} {count / 1e6:8.2f} M  {count / total:6.1%}")
        return "\n".join(lines)


def callgrind_totals(path: Path) -> tuple[int, Counter[str]]:
    """A callgrind output file's total instructions and its self instructions per shared object.

    The format (Valgrind manual, "Callgrind Format Specification"): ``ob=`` names the object of the
    cost lines that follow (``ob=(id) name`` the first time, ``ob=(id)`` after; ``cob=`` defines ids
    too), a cost line is ``position cost``, and the cost line after a ``calls=`` line is the call's
    inclusive cost, not self cost. ``summary:`` or ``totals:`` gives the total."""
    names: dict[str, str] = {}
    by_object: Counter[str] = Counter()
    total = None
    current = None
    after_call = False
    for line in path.read_text(errors="replace").splitlines():
        if line.startswith(("ob=", "cob=")):
            key, _, rest = line.partition("=")
            m = re.fullmatch(r"\((\d+)\)(?: (.*))?", rest.strip())
            ident = m.group(1) if m else rest.strip()
            if m and m.group(2):
                names[ident] = m.group(2)
            elif not m:
                names[ident] = ident
            if key == "ob":
                current = ident
        elif line.startswith("calls="):
            after_call = True
        elif line.startswith(("summary:", "totals:")):
            total = int(line.split()[1])
        elif line[:1].isdigit() or line[:1] in "+-*":
            fields = line.split()
            if after_call:
                after_call = False
            elif len(fields) >= 2 and current is not None:
                by_object[current] += int(fields[1])
    if total is None:
        raise ValueError(f"{path}: not a callgrind output file (no summary or totals line)")
    return total, Counter({names.get(k, k): v for k, v in by_object.items()})


def object_group(name: str) -> str:
    """The group (:data:`_OBJECT_GROUPS`) of a shared object's path, or ``other``."""
    for group, needles in _OBJECT_GROUPS:
        if any(needle in name for needle in needles):
            return group
    return "other"


def bench_instructions(
    robot: str = "quadruped_arm",
    num_envs: int = 1024,
    *,
    steps: int = 8,
    short: int = 1,
    seed: int = 0,
    valgrind: str = "valgrind",
    keep_dir: Path | None = None,
    log: Callable[[str], None] = print,
) -> InstructionBenchResult:
    """Count one control step's instructions on each side of :data:`SIDES` (module docstring).

    ``keep_dir``: keep the six callgrind profiles there (``SIDE-STEPS.callgrind``, for
    ``callgrind_annotate``) instead of in a temporary directory."""
    if num_envs < 1 or steps < 1 or short < 0:
        raise ValueError("num-envs and steps must be >= 1, short >= 0")
    exe = shutil.which(valgrind)
    if exe is None:
        raise ValueError(f"{valgrind!r} not found: install Valgrind (apt-get install valgrind) to count instructions")
    start = time.perf_counter()
    counts: dict[tuple[str, int], tuple[int, Counter[str]]] = {}
    if keep_dir is not None:
        keep_dir.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix="throwlab-callgrind-") as tmp:
        profiles = Path(tmp) if keep_dir is None else keep_dir
        states = Path(tmp) / "states.npy"
        for side in SIDES:  # env first: it records the states the raw sides replay
            for n in (short + steps, short):
                out = profiles / f"{side}-{n}.callgrind"
                log(f"  {side}: {WARMUP_STEPS} + {n} control steps under callgrind ...")
                command = [exe, "--tool=callgrind", f"--callgrind-out-file={out}", sys.executable, "-m", __name__]
                command += [side, robot, str(num_envs), str(n), str(short + steps), str(seed), str(states)]
                env = dict(os.environ, OMP_NUM_THREADS="1")
                done = subprocess.run(command, capture_output=True, text=True, env=env, check=False)
                if done.returncode != 0:
                    tail = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
                    raise RuntimeError(f"callgrind run {side} ({n} steps) failed: {tail}")
                counts[(side, n)] = callgrind_totals(out)
    per_step = {side: (counts[(side, short + steps)][0] - counts[(side, short)][0]) / steps for side in SIDES}
    long_objects, short_objects = counts[("env", short + steps)][1], counts[("env", short)][1]
    by_group: Counter[str] = Counter()
    for name in set(long_objects) | set(short_objects):
        by_group[object_group(name)] += (long_objects[name] - short_objects[name]) / steps
    return InstructionBenchResult(robot, num_envs, steps, per_step, dict(by_group), (time.perf_counter() - start) / 60)


def run_side(side: str, robot: str, num_envs: int, steps: int, record_steps: int, seed: int, states_path: Path) -> None:
    """One counted process: ``WARMUP_STEPS`` env steps, then ``steps`` control steps of ``side``.
    The env side records the states its simulator steps from (``record_steps`` of them, once its
    run is that long); the raw sides step from the first ``steps`` recorded ones. Every side
    builds the env and takes its warm-up steps, so that the two runs of a side differ only in the
    counted steps."""
    import numpy as np
    import torch

    from throwlab.bench import replay_batch
    from throwlab.sim.mujoco_cpu import STEP_STAGE
    from throwlab.tasks.throw import ThrowEnv, ThrowEnvCfg

    torch.set_num_threads(1)
    env = ThrowEnv(ThrowEnvCfg(robot=robot, num_envs=num_envs, num_threads=1, seed=seed))
    generator = torch.Generator().manual_seed(seed)
    actions = [
        0.5 * torch.randn(num_envs, env.num_actions, generator=generator) for _ in range(WARMUP_STEPS + record_steps)
    ]
    for a in actions[:WARMUP_STEPS]:
        env.step(a)
    if side == "env":
        recorded = np.empty((record_steps, num_envs, env.sim.batch.nstate))
        calls = [0]
        sim_step = env.sim.step

        def recording_step(decimation: int):
            np.copyto(recorded[calls[0]], env.sim.batch.state)
            calls[0] += 1
            return sim_step(decimation)

        env.sim.step = recording_step  # type: ignore[method-assign]
        for a in actions[WARMUP_STEPS : WARMUP_STEPS + steps]:
            env.step(a)
        if steps == record_steps:
            np.save(states_path, recorded)
        return
    raw = replay_batch(env.sim.batch, 1, current_sensors=side == "raw_current")
    stage = STEP_STAGE if side == "raw_current" else 0
    if steps:
        for state in np.load(states_path)[:steps]:
            raw.state[:] = state
            raw.step(nstep=env.decimation, stage=stage)


if __name__ == "__main__":
    side, robot, num_envs, steps, record_steps, seed, states_path = sys.argv[1:8]
    if side not in SIDES:
        raise SystemExit(f"unknown side {side!r}: one of {', '.join(SIDES)}")
    run_side(side, robot, int(num_envs), int(steps), int(record_steps), int(seed), Path(states_path))
