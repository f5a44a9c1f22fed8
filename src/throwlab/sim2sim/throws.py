"""Sim-to-sim throws: an exported policy through the deploy runtime on :class:`MujocoRobot`, scored like training.

:func:`run_throw` runs one throw with :func:`throwlab.deploy.runtime.run_loop` and measures, from the
simulation's ground truth, what training measures (E predicted once the ball is 25 cm from the
hand, stability over the wait after release, falls) plus the simulated flight: the closest
approach of the simulated ball path to the target and where it lands. :func:`sim_to_sim` runs
``throwlab eval``'s targets (nominal system) through both paths and compares them.
"""

from __future__ import annotations

import math
import tempfile
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from throwlab import ballistics
from throwlab.deploy.contract import load_contract
from throwlab.deploy.flight_log import FlightRecorder
from throwlab.deploy.robot import TickOutput
from throwlab.deploy.runtime import ThrowController, check_release_delay, load_exported, run_loop
from throwlab.deploy.safety import Fault, SafetyCfg, tilt_rad
from throwlab.sim2sim.mujoco_robot import MujocoRobot
from throwlab.targets import target_position_w
from throwlab.tasks.throw.cfg import ThrowEnvCfg
from throwlab.tasks.throw.scoring import ball_on_ground, flight_started, with_parabola_tail_m


@dataclass
class ThrowRecord:
    """One throw through the deploy runtime, measured in simulation."""

    target: tuple[float, float, float]
    target_w: np.ndarray
    thrown: bool = False
    throw_error_m: float = math.nan
    """E predicted once the ball is 25 cm from the hand (training's score)."""
    simulated_error_m: float = math.nan
    """Closest approach of the simulated ball path to the target, until it lands; a flight the
    throw's end cut short goes on as the drag-free parabola from its last sample (as in training)."""
    flight_truncated: bool = False
    """The throw ended (wait passed, a fall) with the ball still in the air."""
    landing_point_w: np.ndarray | None = None
    release_speed_mps: float = math.nan
    stable: bool = False
    fell: bool = False
    max_tilt_rad: float = 0.0
    ticks: int = 0
    faults: list[Fault] = field(default_factory=list)
    joint_targets_rad: np.ndarray | None = None
    """(T, J) targets written each tick (for open-loop replay)."""
    release_tick: int = -1
    """Tick whose targets went out with the release command (-1: none)."""


class ThrowScorer:
    """Follows one throw's ball after each control period and fills its :class:`ThrowRecord`:
    training's scoring events (:mod:`throwlab.tasks.throw.scoring`) and E (Eq. 1) on the
    simulation's ground truth, then the simulated flight until the ball is down."""

    def __init__(
        self,
        robot: MujocoRobot,
        target_w: np.ndarray,
        rec: ThrowRecord,
        *,
        scoring: ThrowEnvCfg | None = None,
    ) -> None:
        """``scoring``: the policy's training config, whose flight start (``flight_start_distance_m``)
        and drag (``drag_per_m``, ``drag_dt_s``) the predicted E uses as the env's does (None: the
        defaults, a drag-free flight from 25 cm)."""
        self.robot, self.target_w, self.rec = robot, target_w, rec
        cfg = ThrowEnvCfg if scoring is None else scoring
        self.flight_start_distance_m = cfg.flight_start_distance_m
        self.drag_per_m, self.drag_dt_s = cfg.drag_per_m, cfg.drag_dt_s
        self.in_flight = False
        self.landed = False
        self.last_pos: np.ndarray | None = None
        self.last_vel: np.ndarray | None = None
        self.score_tick = -1

    def update(self, tick: int) -> None:
        robot, rec = self.robot, self.rec
        if not robot.released or self.landed:
            return
        if math.isnan(rec.release_speed_mps):
            rec.release_speed_mps = robot.release_speed_mps
        pos, vel = robot.ball_pos_w, robot.ball_vel_w
        pos_t = torch.from_numpy(pos)
        down = ball_on_ground(pos_t, robot.ball_radius_m)
        on_ground = bool(down)
        t = torch.from_numpy(self.target_w)
        if not self.in_flight:
            hand = torch.from_numpy(robot.hand_pos_w)
            if bool(flight_started(pos_t, hand, down, self.flight_start_distance_m)):
                self.in_flight, self.score_tick = True, tick
                rec.thrown = True
                rec.throw_error_m = float(
                    ballistics.min_distance(pos_t, torch.from_numpy(vel), t, drag=self.drag_per_m, dt=self.drag_dt_s)
                )
                rec.simulated_error_m = float(np.linalg.norm(pos - self.target_w))
        else:
            chord = ballistics.segment_distance(torch.from_numpy(self.last_pos)[None], pos_t[None], t[None])
            rec.simulated_error_m = min(rec.simulated_error_m, float(chord[0]))
        if self.in_flight and on_ground:
            self.landed = True
            rec.landing_point_w = self._landing_point(pos)
        self.last_pos, self.last_vel = pos, vel

    def finish(self) -> None:
        """End of the throw: a flight still in the air goes on as the drag-free parabola from its
        last sample (the env's rule for flights its episode end cuts short)."""
        if not self.in_flight or self.landed or self.last_pos is None or self.last_vel is None:
            return
        self.rec.simulated_error_m = float(
            with_parabola_tail_m(
                torch.tensor(self.rec.simulated_error_m, dtype=torch.float64),
                torch.from_numpy(self.last_pos),
                torch.from_numpy(self.last_vel),
                torch.from_numpy(self.target_w),
            )
        )
        self.rec.flight_truncated = True

    def _landing_point(self, pos: np.ndarray) -> np.ndarray:
        """Where the ball centre crossed its resting height, on the chord from the last airborne sample."""
        z0 = self.robot.ball_radius_m
        if self.last_pos is None or self.last_pos[2] <= pos[2]:
            return pos.copy()
        a = (self.last_pos[2] - z0) / (self.last_pos[2] - pos[2])
        return self.last_pos + float(np.clip(a, 0.0, 1.0)) * (pos - self.last_pos)


def target_world_position(robot: MujocoRobot, target: tuple[float, float, float]) -> np.ndarray:
    """(3,) world position of a command given at the robot's current pose (as a training reset does)."""
    return (
        target_position_w(
            torch.from_numpy(robot.base_pos_w)[None].float(),
            torch.from_numpy(robot.base_quat_w)[None].float(),
            torch.tensor([target], dtype=torch.float32),
        )[0]
        .double()
        .numpy()
    )


def run_throw(
    robot: MujocoRobot,
    controller: ThrowController,
    target: tuple[float, float, float],
    *,
    stability_wait_s: float | None = None,
    episode_length_s: float = 5.0,
    joint_pos_offset_rad: np.ndarray | None = None,
    record: bool = False,
    until_landed: bool = False,
    allow_actuator_mismatch: bool = False,
    recorder=None,
    scoring: ThrowEnvCfg | None = None,
) -> ThrowRecord:
    """One throw from the home pose at ``target`` (θ̃, φ rad, r m); ``recorder`` (a
    :class:`throwlab.deploy.flight_log.FlightRecorder`) logs the throw and its every tick;
    ``scoring``: the policy's training config, scored as the env scores it (:class:`ThrowScorer`).

    Ends like a training episode (stability wait after the score passed, a fall, the time limit);
    ``until_landed`` keeps going after the wait until the ball lands (for landing points).
    """
    contract = controller.contract
    wait_s = contract.trained_difficulty.stability_wait_s if stability_wait_s is None else stability_wait_s
    robot.reset(joint_pos_offset_rad)
    controller.reset(target)
    earlier_faults = len(controller.faults)  # the controller keeps every throw's
    if recorder is not None:
        recorder.start_throw(controller, target, robot.time_s)
    target_w = target_world_position(robot, target)
    rec = ThrowRecord(target=tuple(float(v) for v in target), target_w=target_w)
    scorer = ThrowScorer(robot, target_w, rec, scoring=scoring)
    wait_ticks = contract.steps(wait_s)
    max_ticks = contract.steps(episode_length_s)
    targets: list[np.ndarray] = []
    state = {"done": False}

    def on_tick(tick: int, out: TickOutput) -> None:
        if record:
            targets.append(out.joint_targets_rad)
            if out.release:
                rec.release_tick = tick

    for tick in range(max_ticks):
        run_loop(
            robot,
            controller,
            ticks=1,
            realtime=False,
            on_tick=on_tick,
            allow_actuator_mismatch=allow_actuator_mismatch,
            recorder=recorder,
        )
        rec.ticks = tick + 1
        scorer.update(tick)
        rec.max_tilt_rad = max(rec.max_tilt_rad, tilt_rad(robot.read_state().projected_gravity_b))
        if robot.fallen(contract.base_height_range_m) or robot.diverged:
            rec.fell = True
            break
        finished = scorer.in_flight and _waited(controller, wait_ticks)
        if finished and not state["done"]:
            state["done"] = True
            rec.stable = True
            if not until_landed or scorer.landed:
                break
        if state["done"] and scorer.landed:
            break
    scorer.finish()
    rec.faults = list(controller.faults[earlier_faults:])
    if record:
        rec.joint_targets_rad = np.stack(targets) if targets else np.zeros((0, len(contract.joint_names)))
    return rec


def _waited(controller: ThrowController, wait_ticks: int) -> bool:
    """Training's finish: the throw is scored and ``wait_ticks`` control steps passed since release."""
    return controller.released and controller.tick_count - controller.release_tick >= wait_ticks


@dataclass(frozen=True)
class SimToSimResult:
    episodes: int
    eval_mean_error_m: float
    deploy_mean_error_m: float
    eval_stability: float
    deploy_stability: float
    median_abs_diff_m: float
    """Median over episodes of |E_deploy − E_eval|."""
    eval_mean_simulated_error_m: float
    deploy_mean_simulated_error_m: float
    max_tilt_rad: float
    system: str = "nominal system"
    """The robot both sides ran on: the nominal system or the perturbation's items."""
    fault_kinds: dict[str, int] = field(default_factory=dict)
    """Faults by kind: throws in which the runtime held the pose (one fault latches the hold until
    the next throw)."""
    log_path: str = ""
    """The runtime's flight log (MCAP, :mod:`throwlab.deploy.flight_log`): every throw's every tick."""

    @property
    def faults(self) -> int:
        return sum(self.fault_kinds.values())

    def report(self) -> str:
        gap = self.deploy_mean_error_m - self.eval_mean_error_m
        kinds = ", ".join(f"{kind} {n}" for kind, n in sorted(self.fault_kinds.items()))
        if not math.isfinite(self.deploy_mean_error_m):
            return (
                f"sim-to-sim on {self.episodes} targets ({self.system}): throwlab eval {self.eval_mean_error_m:.3f} m "
                f"({100 * self.eval_stability:.1f} % stable); the ONNX runtime on MujocoRobot threw no ball: "
                f"{self.faults} faults ({kinds or 'none'}; the pose held from then on)"
                + (f"; flight log {self.log_path}" if self.log_path else "")
            )
        return (
            f"sim-to-sim on {self.episodes} targets ({self.system}): throwlab eval {self.eval_mean_error_m:.3f} m, "
            f"ONNX runtime on MujocoRobot {self.deploy_mean_error_m:.3f} m (gap {gap:+.3f} m, "
            f"{100 * gap / self.eval_mean_error_m:+.1f} %; per-target median |Δ| {self.median_abs_diff_m:.3f} m); "
            f"stable {100 * self.eval_stability:.1f} % vs {100 * self.deploy_stability:.1f} %; E along the simulated "
            f"flight {self.eval_mean_simulated_error_m:.3f} m vs {self.deploy_mean_simulated_error_m:.3f} m; max tilt {self.max_tilt_rad:.2f} rad; {self.faults} faults"
            + (f" ({kinds}; the pose held from then on)" if kinds else "")
            + (f"; flight log {self.log_path}" if self.log_path else "")
        )


def sim_to_sim(
    policy_name_or_path: str,
    *,
    export_dir: str | Path | None = None,
    num_episodes: int = 50,
    seed: int = 10_000,
    safety: SafetyCfg | None = None,
    actuator_model: str | None = None,
    allow_actuator_mismatch: bool = False,
    release_delay_s: float | None = None,
    perturb: tuple[str, ...] | list[str] = (),
    compensate_latency: bool = False,
    log_path: str | Path | None = None,
) -> SimToSimResult:
    """``throwlab eval`` (domain randomisation off) vs the exported policy on MujocoRobot, same targets.

    Both run on the policy's actuator model, or on ``actuator_model`` (a mismatch needs the flag).
    ``release_delay_s``: both hands open this long after the command instead of the contract's
    delay (a whole number of control steps). A policy that observes its gripper's delay is told it
    on both sides (a gripper measured on the robot); for any other the runtime still assumes the
    contract's, as it would with a real gripper of another timing. ``perturb``: both robots depart
    from the model as :func:`throwlab.robustness.parse_perturbations` reads the items (latency in
    the runtime's loop, gains, friction, masses, sensors); one draw for the simulated robot.
    ``compensate_latency``: both sides with the latency compensation on, for a policy trained
    without it (:func:`throwlab.policies.with_latency_compensation`). The runtime's every tick is
    logged to ``log_path`` (default ``flight.mcap`` in the export directory; :mod:`throwlab.deploy.flight_log`).
    """
    from throwlab.robustness import parse_perturbations

    perturbation = parse_perturbations(perturb)
    release_delay_s = perturbation.hand_delay_s(release_delay_s)
    from throwlab.evaluate import evaluate_episodes
    from throwlab.export import export_policy, policy_fingerprint
    from throwlab.policies import load_policy, on_actuator_model, with_latency_compensation

    policy = load_policy(policy_name_or_path)
    if compensate_latency:
        policy = with_latency_compensation(policy)
    if export_dir is None:
        export_dir = Path(tempfile.mkdtemp(prefix="throwlab-export-"))
        export_policy(policy, export_dir)
    contract = load_contract(export_dir)
    if contract.compensates_latency != policy.env_cfg.compensate_latency:
        raise ValueError(
            f"{export_dir} holds an export {'with' if contract.compensates_latency else 'without'} the latency "
            "compensation and this evaluation runs the other way: export it again, or pass --compensate-latency as "
            "the export did"
        )
    if contract.policy_sha256 != policy_fingerprint(policy):
        raise ValueError(
            f"{export_dir} holds an export of another policy (preset {contract.preset!r}); export this one"
        )
    runtime_delay_s = check_release_delay(contract, release_delay_s) if contract.observes_release_delay else None
    robot = MujocoRobot.from_contract(
        contract,
        actuator_model=actuator_model,
        allow_actuator_mismatch=allow_actuator_mismatch,
        release_delay_s=release_delay_s,
        variation=perturbation.variation,
        seed=seed,
    )
    simulated = on_actuator_model(policy, actuator_model, allow_mismatch=allow_actuator_mismatch)
    rec = evaluate_episodes(
        simulated,
        num_episodes=num_episodes,
        seed=seed,
        domain_randomization=False,
        release_delay_s=release_delay_s,
        robot_variation=perturbation.variation,
    )
    controller = load_exported(
        export_dir,
        safety=safety,
        seed=seed,
        release_delay_s=runtime_delay_s,
        actuation_latency_s=robot.actuation_latency_s
        if contract.observes_latency or contract.compensates_latency
        else None,
    )
    log_path = Path(export_dir) / "flight.mcap" if log_path is None else Path(log_path)
    with FlightRecorder(log_path, contract) as recorder:
        throws = [
            run_throw(
                robot,
                controller,
                tuple(float(v) for v in cmd),
                stability_wait_s=rec.stability_wait_s,
                allow_actuator_mismatch=allow_actuator_mismatch,
                recorder=recorder,
                scoring=policy.env_cfg,
            )
            for cmd in rec.command
        ]
    deploy_e = np.array([t.throw_error_m for t in throws])
    eval_e = rec.throw_error_m.double().numpy()
    both = ~np.isnan(deploy_e) & ~np.isnan(eval_e)
    return SimToSimResult(
        episodes=num_episodes,
        eval_mean_error_m=float(np.nanmean(eval_e)),
        deploy_mean_error_m=_nanmean(deploy_e),
        eval_stability=float(rec.stable.float().mean()),
        deploy_stability=float(np.mean([t.stable for t in throws])),
        median_abs_diff_m=float(np.median(np.abs(deploy_e[both] - eval_e[both]))) if both.any() else math.nan,
        eval_mean_simulated_error_m=float(np.nanmean(rec.simulated_error_m.double().numpy())),
        deploy_mean_simulated_error_m=_nanmean(np.array([t.simulated_error_m for t in throws])),
        max_tilt_rad=float(max(t.max_tilt_rad for t in throws)),
        system="perturbed: " + " ".join(perturb) if perturb else "nominal system",
        fault_kinds=dict(Counter(f.kind for t in throws for f in t.faults)),
        log_path=str(log_path),
    )


def _nanmean(values: np.ndarray) -> float:
    """The mean of the finite entries; NaN (without NumPy's warning) where there are none."""
    finite = values[~np.isnan(values)]
    return float(finite.mean()) if finite.size else math.nan
