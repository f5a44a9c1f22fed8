"""``throwlab`` command line: train, eval, heatmap, play, view, export, sim2sim, replay, bench, render, capacity."""

from __future__ import annotations

import os

# Headless rendering on machines without a display; must be set before mujoco is imported.
os.environ.setdefault("MUJOCO_GL", "egl")

import sys  # noqa: E402
from dataclasses import dataclass, fields  # noqa: E402
from typing import Annotated, Literal  # noqa: E402

import tyro  # noqa: E402
from tyro.conf import arg  # noqa: E402

from throwlab.cli_bench import (  # noqa: E402
    BenchDeploy,
    BenchEnv,
    BenchGpu,
    BenchInstructions,
    BenchParity,
    BenchRender,
    BenchSim,
    BenchTrain,
)
from throwlab.config_check import check_writable_dir  # noqa: E402
from throwlab.eval_files import EvalRunCfg  # noqa: E402  (light: the work's imports are lazy)
from throwlab.heatmap import HeatmapCfg  # noqa: E402  (light: the work's imports are lazy)
from throwlab.options import ActuatorOptions, RobotName, TrainOptions  # noqa: E402  (light: no torch)
from throwlab.tune import TuneCfg  # noqa: E402  (light: imports optuna lazily)
from throwlab.view import ViewCfg  # noqa: E402  (light: viser is imported when the viewer starts)


def parse_target(text: str) -> tuple[float, float, float]:
    """ "θ̃,φ,r" (commas or spaces) → a checked (θ̃, φ rad, r m)."""
    parts = text.replace(",", " ").split()
    try:
        theta, phi, r = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"target must be three numbers theta_tilde,phi_rad,r_m; got {text!r}") from None
    if not (0.0 <= theta <= 1.0) or not (r > 0) or phi != phi:
        raise ValueError(f"target needs 0 <= theta_tilde <= 1 and r > 0; got {text!r}")
    return theta, phi % (2 * 3.141592653589793), r


@dataclass(kw_only=True)
class Train(TrainOptions):
    """Train a throwing policy with rsl_rl PPO and the paper's curriculum (default: quadruped, 4 m, full body)."""

    runs_dir: str = "runs"
    """Where run directories are created."""
    run_dir: str | None = None
    """Explicit run directory (default: RUNS_DIR/PRESET-TIMESTAMP)."""
    resume: str | None = None
    """Continue the run in this directory from its latest checkpoint (as it was configured; only
    --max-iterations may change)."""
    overwrite: bool = False
    """--run-dir: delete a run already there instead of refusing."""

    def run(self) -> None:
        from throwlab import presets
        from throwlab import train as tr

        metrics = presets.launch(  # this command is its TrainOptions plus where the run goes
            self, runs_dir=self.runs_dir, run_dir=self.run_dir, resume=self.resume, overwrite=self.overwrite
        )
        print(tr.summary(metrics))


@dataclass(frozen=True, kw_only=True)
class Heatmap(HeatmapCfg):
    """Full body − arm only over throwing angles: both policies on an (φ, θ̃) grid at one radius, polar PNG + JSON."""

    def run(self) -> None:
        from throwlab.heatmap import compare_heatmaps

        print(compare_heatmaps(self))


@dataclass(kw_only=True)
class Play:
    """Write an MP4 of a policy throwing, target marked (default: the shipped 4 m quadruped policy)."""

    policy: str = "quadruped_arm-distance-4m"
    """A shipped policy name or a policy.pt path (a training run writes RUN/policy.pt)."""
    out: str = "throw.mp4"
    """Output MP4."""
    video: str | None = None
    """Same as --out."""
    seed: int = 0
    distance_m: Annotated[float | None, arg(aliases=("--distance",))] = None
    """Override the target distance (m)."""
    target: str | None = None
    """Override the target: "theta_tilde,phi_rad,r_m", e.g. 0.2,0.5,5 (θ̃ = height / r)."""
    viewer: bool = False
    """Open mujoco.viewer instead (needs a display)."""
    width: int = 640
    height: int = 480
    slow_motion: int = 1
    """Write every frame this many times: the video plays at 1/K speed (1-20), to study a release."""
    no_annotate: bool = False
    """Leave the frames bare (default: the target, the time and, from the release, E on each)."""

    def run(self) -> None:
        from pathlib import Path

        from throwlab.play import open_viewer, record_throw

        if self.viewer:
            open_viewer(self.policy, seed=self.seed, distance_m=self.distance_m)
            return
        check_writable_dir(str(Path(self.video or self.out).resolve().parent))
        out = record_throw(
            self.policy,
            self.video or self.out,
            seed=self.seed,
            distance_m=self.distance_m,
            target=parse_target(self.target) if self.target else None,
            width=self.width,
            height=self.height,
            slow_motion=self.slow_motion,
            annotate=not self.no_annotate,
        )
        err = out["throw_error_m"]
        err_s = f"{err:.3f} m" if err == err else "no throw"
        print(f"wrote {out['path']} ({out['frames']} frames): throw error {err_s}, stable {out['stable']}")


@dataclass(frozen=True, kw_only=True)
class Eval(EvalRunCfg):
    """Evaluate a policy on held-out targets: E predicted and simulated, stability, failures (JSON + Markdown)."""

    def run(self) -> None:
        from throwlab.eval_files import run_evaluation

        run_evaluation(self, log=lambda line: print(line, flush=True))


@dataclass(frozen=True, kw_only=True)
class Tune(TuneCfg):
    """Optuna TPE over the paper's curriculum/reward/observation parameters (SQLite or PostgreSQL, K workers)."""

    def cfg(self) -> TuneCfg:
        return TuneCfg(**{f.name: getattr(self, f.name) for f in fields(TuneCfg)})

    def run(self) -> None:
        from throwlab.presets import preset_names
        from throwlab.tune import tune

        if self.preset not in preset_names():
            raise ValueError(f"unknown preset {self.preset!r}; choose one of: {', '.join(preset_names())}")
        result = tune(self.cfg())
        print(
            f"study {result['study']}: {result['trials']}; best objective {result['best_value']:.3f} "
            f"(trial {result['best_trial']}); report: throwlab tune report --study {self.study}"
            + (f" --storage {self.storage}" if self.storage else f" --out-dir {self.out_dir}")
        )


@dataclass(frozen=True, kw_only=True)
class TuneReport(Tune):
    """Markdown report of a study (importances, top trial / top-10 table) and its best parameters as a preset."""

    out: str | None = None
    """Write the report here (default: OUT_DIR/STUDY-report.md); the best preset goes next to it."""
    compare_seeds: int = 0
    """Also train the defaults and the best parameters with this many fresh seeds and compare them."""

    def run(self) -> None:
        from pathlib import Path

        from throwlab.tune import compare, compare_markdown, report, study_cfg, write_best_preset

        tcfg = study_cfg(self.cfg())  # the study's own preset and budget
        text, best = report(tcfg)
        if best is not None and self.compare_seeds > 0:
            result = compare(tcfg, best, seeds=tuple(100 + k for k in range(self.compare_seeds)))
            text += "\n" + compare_markdown(result)
        out = Path(self.out or Path(self.out_dir) / f"{self.study}-report.md")
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text)
        print(text)
        print(f"wrote {out}")
        if best is not None:
            preset = write_best_preset(tcfg, best, out.with_name(f"{self.study}-best.json"))
            print(f"best parameters as a training config: throwlab train --config {preset}")


@dataclass(kw_only=True)
class Reproduce:
    """Train every configuration of the paper, evaluate, draw and write REPORT.md (resumable)."""

    scale: Literal["smoke", "cpu", "paper"] = "smoke"
    """smoke: minutes, checks the pipeline; cpu: the committed results/ (both methods, 3 seeds: tens of hours on 2 cores); paper: GPU scale."""
    out: str | None = None
    """Output directory (default: results/SCALE)."""
    status: bool = False
    """Only write OUT/STATUS.md (the finished runs and their evaluation) and print it; train nothing."""
    report_only: bool = False
    """Train nothing: evaluate the finished runs (cached) and write a partial REPORT.md and figures from them."""
    ray: str | None = None
    """Run every job as a task on this Ray cluster (auto, HOST:PORT or ray://HOST:PORT; OUT on a shared filesystem)."""
    ray_cpus: float = 1.0
    """CPUs a job holds on the cluster (with --sim warp: one GPU)."""
    sim: Literal["cpu", "warp"] = "cpu"
    """Physics of new runs: cpu (mujoco.batch) or warp (MuJoCo Warp on a GPU)."""

    def run(self) -> None:
        from throwlab.reproduce import reproduce, write_status

        out = self.out or f"results/{self.scale}"
        if self.status:
            print(write_status(self.scale, out).read_text(), end="")
            return
        if self.ray is not None:
            if self.report_only:
                raise ValueError("--report-only trains nothing: drop --ray")
            from throwlab.reproduce.cluster import reproduce_on_ray

            reproduce_on_ray(self.scale, out, self.ray, cpus_per_job=self.ray_cpus, sim=self.sim)
            return
        reproduce(self.scale, out, train=not self.report_only, sim=self.sim)


@dataclass(kw_only=True)
class Export:
    """Export a policy as ONNX + TorchScript + metadata.json (its full contract), checked against torch."""

    policy: str = "quadruped_arm-distance-4m"
    """A shipped policy name or a policy.pt path."""
    out: str = "export"
    """Output directory."""
    compensate_latency: bool = False
    """Export with the latency compensation on (the runtime extrapolates the readings by the
    robot's latencies and holds the release by its actuation latency; docs/robustness.md), for a
    policy trained without it; a policy trained with it always has it."""

    def run(self) -> None:
        from throwlab.export import export_policy
        from throwlab.policies import load_policy, with_latency_compensation

        check_writable_dir(self.out)
        policy = load_policy(self.policy)
        result = export_policy(with_latency_compensation(policy) if self.compensate_latency else policy, self.out)
        c = result.contract
        print(
            f"wrote {result.directory}/: policy.onnx, policy.jit.pt, metadata.json, reference.npz\n"
            f"  {c.robot} {c.task} {c.body_mode}: {c.observation_dim} observations -> {c.num_actions} actions at "
            f"{1 / c.control_dt_s:g} Hz{', GRU' if c.recurrent else ''}\n"
            f"  checked on {result.reference_steps} recorded observations: max |ONNX - torch| "
            f"{result.max_abs_diff_onnx:.1e}, max |TorchScript - torch| {result.max_abs_diff_torchscript:.1e}"
        )


@dataclass(frozen=True, kw_only=True)
class Sim2Sim(ActuatorOptions):
    """Run the exported ONNX policy through the deploy runtime on MujocoRobot and compare with throwlab eval."""

    policy: str = "quadruped_arm-distance-4m"
    """A shipped policy name or a policy.pt path."""
    export_dir: str | None = None
    """An existing export of that policy (default: export to a temporary directory first)."""
    episodes: int = 50
    seed: int = 10_000
    """Seed of the held-out targets (the same for both)."""
    release_delay_s: Annotated[float | None, arg(aliases=("--release-delay",))] = None
    """Both simulated hands open this long (s, whole 20 ms steps) after the release command instead
    of the policy's delay; the deploy runtime still assumes the policy's, as with a real gripper."""
    perturb: tuple[str, ...] = ()
    """Both robots depart from the model: NAME=VALUE items as ``throwlab eval --perturb`` takes them
    (latency in the runtime's loop, gains, friction, masses, sensors; docs/robustness.md)."""
    compensate_latency: bool = False
    """Both sides with the latency compensation on (docs/robustness.md), for a policy trained without it."""
    log: str | None = None
    """The deploy runtime's flight log (MCAP: every tick's reading, observation, action, targets and
    faults; docs/deploy.md); default flight.mcap in the export directory."""

    def run(self) -> None:
        from throwlab.sim2sim.throws import sim_to_sim

        if self.episodes < 1:
            raise ValueError("episodes must be >= 1")
        result = sim_to_sim(
            self.policy,
            export_dir=self.export_dir,
            num_episodes=self.episodes,
            seed=self.seed,
            actuator_model=self.actuator_model,
            allow_actuator_mismatch=self.allow_actuator_mismatch,
            release_delay_s=self.release_delay_s,
            perturb=self.perturb,
            compensate_latency=self.compensate_latency,
            log_path=self.log,
        )
        print(result.report())


@dataclass(kw_only=True)
class Replay:
    """Record a throw's joint targets in simulation and replay them open loop (or replay a recorded file)."""

    trajectory: str | None = None
    """Replay this trajectory file instead of recording a new one."""
    policy: str | None = None
    """Policy to record with (shipped name or policy.pt), exported to --export-dir if that has no
    export (default: the export's own policy, or the shipped 4 m quadruped policy to export)."""
    export_dir: str = "export"
    """The policy's export (written by `throwlab export`; created here if missing)."""
    target: tuple[float, float, float] | None = None
    """theta_tilde phi_rad r_m (default: straight ahead at the policy's final distance)."""
    out: str = "trajectory.json"
    """Where the recorded trajectory goes."""

    def run(self) -> None:
        from throwlab.sim2sim.replay import record_or_load

        print(record_or_load(self.trajectory, self.policy, self.export_dir, self.target, self.out))


@dataclass(frozen=True, kw_only=True)
class View(ViewCfg):
    """A 3-D viewer in the browser (viser): aim, throw and watch a policy, or replay a trajectory file."""

    def run(self) -> None:
        from throwlab.view.app import serve

        serve(ViewCfg(**{f.name: getattr(self, f.name) for f in fields(ViewCfg)}))


@dataclass(kw_only=True)
class Plot:
    """Learning curves of training runs side by side (held-out and training error, stability, curriculum) as PNG."""

    runs: tyro.conf.Positional[tuple[str, ...]]
    """Run directories (runs that differ only in their seed are drawn as one mean with its min-max band)."""
    out: str = "curves.png"
    """Output PNG path."""
    x: Literal["iterations", "env_steps", "minutes"] = "env_steps"
    """Horizontal axis (minutes: training time, evaluations excluded)."""
    title: str | None = None

    def run(self) -> None:
        from throwlab.plot import plot_runs

        check_writable_dir(os.path.dirname(os.path.abspath(self.out)))
        path, summary = plot_runs(list(self.runs), self.out, x=self.x, title=self.title)
        print(summary)
        print(f"wrote {path}")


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


@dataclass(kw_only=True)
class Capacity:
    """How far the robot model can throw at all: the best open-loop full-effort swing (CEM search)."""

    robot: RobotName = "quadruped_arm"
    """Robot to probe."""
    actuator_model: str | None = None
    """The robot's actuator model: paper (default) or, for quadruped_arm, gen3-rated."""
    joints: Literal["arm", "full"] = "arm"
    """arm: the throwing arm swings; full: every body and arm joint does."""
    samples: int = 256
    """Swings per CEM iteration, simulated in parallel."""
    iterations: int = 30
    """CEM iterations."""
    settle_s: float = 1.0
    """A swing counts only if the robot still stands this long (s) after it."""
    body_amplitude_rad: float = 0.5
    """full: the largest deviation (rad) of a body joint's targets from home (legs; the humanoid's other arm)."""
    seed: int = 0
    out: str | None = None
    """Also write the result as JSON to this path."""
    stance: bool = False
    """Instead: can the model stand at all, holding its home pose with no policy for 3 s, on the robot
    --perturb describes (e.g. friction_scale=0.5; docs/robustness.md)."""
    perturb: tuple[str, ...] = ()
    """The robot probed, if not the model: NAME=VALUE items as ``throwlab eval --perturb`` takes
    them (the swing probe: physics only, e.g. friction_scale=0.4 kp_scale=0.8)."""
    home_targets: Literal["pose", "standing"] | None = None
    """How the home pose is held: pose (its joint angles are the PD targets) or standing (targets
    that hold it with vertical foot forces); default: the robot's (quadruped standing, humanoid pose)."""

    def run(self) -> None:
        import json
        from pathlib import Path

        if self.stance:
            from throwlab.robustness import stance_test

            result = stance_test(
                self.robot,
                self.perturb,
                actuator_model=self.actuator_model,
                home_targets=self.home_targets,
                seed=self.seed,
            )
            print(result.report())
            return
        from throwlab.capacity import CapacityCfg, probe
        from throwlab.robustness import parse_perturbations

        perturbation = parse_perturbations(self.perturb)
        if perturbation.release_delay_s is not None:
            raise ValueError("the swing probe keeps the ball in the hand: release_delay_s changes nothing it does")

        if self.out:
            check_writable_dir(str(Path(self.out).resolve().parent))
        cfg = CapacityCfg(
            robot=self.robot,
            actuator_model=self.actuator_model,
            joints=self.joints,
            samples=self.samples,
            iterations=self.iterations,
            settle_s=self.settle_s,
            body_amplitude_rad=self.body_amplitude_rad,
            seed=self.seed,
            home_targets=self.home_targets,
            robot_variation=perturbation.variation,
        )
        result = probe(cfg, out=sys.stdout)
        print(result.summary())
        if self.out:
            path = Path(self.out)
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(result.to_dict(), indent=2) + "\n")
            print(f"wrote {path}")


# Command groups: `throwlab GROUP SUBCOMMAND` or `throwlab COMMAND`.
COMMANDS: dict[str, type | dict[str, type]] = {
    "train": Train,
    "eval": Eval,
    "play": Play,
    "heatmap": Heatmap,
    "export": Export,
    "sim2sim": Sim2Sim,
    "replay": Replay,
    "view": View,
    "reproduce": Reproduce,
    "tune": {"": Tune, "report": TuneReport},
    "bench": {
        "sim": BenchSim,
        "env": BenchEnv,
        "instructions": BenchInstructions,
        "train": BenchTrain,
        "deploy": BenchDeploy,
        "parity": BenchParity,
        "gpu": BenchGpu,
        "render": BenchRender,
    },
    "render": Render,
    "capacity": Capacity,
    "plot": Plot,
}


def _usage() -> str:
    lines = ["usage: throwlab COMMAND [options]   (throwlab COMMAND --help for options)", "", "commands:"]
    for name, entry in COMMANDS.items():
        subs = entry.items() if isinstance(entry, dict) else [(None, entry)]
        for sub, cls in subs:
            label = f"{name} {sub}".strip() if sub else name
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
    if isinstance(entry, dict) and "" in entry and (not rest or rest[0] not in entry):
        entry = entry[""]  # a command with subcommands that also runs on its own (`throwlab tune ...`)
    if isinstance(entry, dict):
        if not rest or rest[0] not in entry:
            print(f"throwlab: error: '{args[0]}' needs one of: {', '.join(entry)}\n\n{_usage()}", file=sys.stderr)
            return 2
        prog, entry, rest = f"{prog} {rest[0]}", entry[rest[0]], rest[1:]
    if entry is None:
        print(f"throwlab: error: unknown command {args[0]!r}\n\n{_usage()}", file=sys.stderr)
        return 2
    try:
        command = tyro.cli(entry, args=rest, prog=prog)
        command.run()
    except (ValueError, OSError, RuntimeError) as err:
        # One line, of a readable length, whatever the error carries.
        message = " ".join(str(err).split())
        print(f"throwlab: error: {message if len(message) <= 600 else message[:600] + '…'}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:  # training stops at an iteration boundary: Interrupted has its code
        print(f"throwlab: interrupted{f' ({err.signal_name})' if hasattr(err, 'signal_name') else ''}", file=sys.stderr)
        return getattr(err, "exit_code", 130)
    return 0


if __name__ == "__main__":
    sys.exit(main())
