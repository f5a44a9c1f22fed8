"""Open-loop replay: record a throw's joint-target trajectory in simulation, play it back without the policy.

The paper deployed its longest humanoid throw this way. A trajectory file (JSON) holds the
targets written every control period, the tick of the release command, the contract's timing and
joints, and what the recorded throw achieved (landing point, error). :func:`replay` plays it on
any :class:`~throwlab.deploy.runtime.RobotInterface` through :class:`TrajectoryPlayer` (the same
safety checks as the policy runtime); :func:`replay_in_sim` does so on a fresh :class:`MujocoRobot`
and reports how far the replayed landing point is from the recorded one.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from throwlab.deploy.contract import load_contract
from throwlab.deploy.runtime import TrajectoryPlayer, load_exported, run_loop
from throwlab.deploy.safety import SafetyCfg
from throwlab.sim2sim.mujoco_robot import MujocoRobot
from throwlab.sim2sim.throws import ThrowRecord, ThrowScorer, run_throw, target_world_position

TRAJECTORY_FORMAT = "throwlab-trajectory-1"


@dataclass(frozen=True)
class Trajectory:
    robot: str
    joint_names: tuple[str, ...]
    control_dt_s: float
    joint_targets_rad: np.ndarray
    """(T, J) targets per control period."""
    release_tick: int
    target: tuple[float, float, float]
    """The command (θ̃, φ rad, r m) the policy threw at."""
    recorded_landing_point_w: tuple[float, float, float] | None
    recorded_throw_error_m: float
    export_dir: str

    def __post_init__(self) -> None:
        """What a good trajectory is: the robot's own joints, a finite (T, J) target array of at
        least one period, a control period of 2-100 ms, a release tick inside it (or -1: none),
        a command with 0 <= θ̃ <= 1 and r > 0."""
        from throwlab.robots.specs import ROBOTS, get_robot_spec

        if self.robot not in ROBOTS:
            raise ValueError(f"robot {str(self.robot)[:60]!r} is not one of {', '.join(ROBOTS)}")
        if tuple(self.joint_names) != get_robot_spec(self.robot).actuated_joints:
            raise ValueError(f"joint_names are not the {self.robot}'s actuated joints in their order")
        if not (isinstance(self.control_dt_s, float) and 0.002 <= self.control_dt_s <= 0.1):
            raise ValueError(f"control_dt_s must be 0.002-0.1 s, got {self.control_dt_s!r}"[:120])
        q = self.joint_targets_rad
        if not (q.ndim == 2 and 1 <= q.shape[0] <= 1_000_000 and q.shape[1] == len(self.joint_names)):
            raise ValueError(f"joint_targets_rad must be (T, {len(self.joint_names)}) with T >= 1, got {q.shape}")
        if not np.isfinite(q).all():
            raise ValueError("joint_targets_rad must be finite")
        if not (isinstance(self.release_tick, int) and -1 <= self.release_tick < q.shape[0]):
            raise ValueError(
                f"release_tick must be a whole tick in [-1, {q.shape[0]}), got {self.release_tick!r}"[:120]
            )
        theta, phi, r = self.target
        if not (0.0 <= theta <= 1.0 and math.isfinite(phi) and 0.0 < r < 1e3):
            raise ValueError(f"target must be (0 <= theta_tilde <= 1, finite phi, 0 < r < 1000 m), got {self.target}")

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        data = {
            "format": TRAJECTORY_FORMAT,
            "robot": self.robot,
            "joint_names": list(self.joint_names),
            "control_dt_s": self.control_dt_s,
            "release_tick": self.release_tick,
            "target": list(self.target),
            "recorded_landing_point_w": None
            if self.recorded_landing_point_w is None
            else list(self.recorded_landing_point_w),
            "recorded_throw_error_m": self.recorded_throw_error_m,
            "export_dir": self.export_dir,
            "joint_targets_rad": self.joint_targets_rad.tolist(),
        }
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(data))
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        path = Path(path)
        if not path.exists():
            raise FileNotFoundError(f"no trajectory file at {path}")
        try:
            data = json.loads(path.read_text())
            if not isinstance(data, dict):
                raise ValueError("it is not a JSON object")
            if data.get("format") != TRAJECTORY_FORMAT:
                raise ValueError(f"format {str(data.get('format'))[:40]!r} is not {TRAJECTORY_FORMAT!r}")
            landing = data["recorded_landing_point_w"]
            return cls(
                robot=data["robot"],
                joint_names=tuple(data["joint_names"]),
                control_dt_s=float(data["control_dt_s"]),
                joint_targets_rad=np.asarray(data["joint_targets_rad"], dtype=np.float64),
                release_tick=_whole(data["release_tick"]),
                target=tuple(float(v) for v in data["target"]),
                recorded_landing_point_w=None if landing is None else tuple(float(v) for v in landing),
                recorded_throw_error_m=float(data["recorded_throw_error_m"]),
                export_dir=str(data["export_dir"]),
            )
        except (OSError, UnicodeDecodeError, json.JSONDecodeError, KeyError, TypeError, ValueError) as err:
            raise ValueError(f"cannot read trajectory {path}: {str(err)[:200]}") from None


def _whole(value) -> int:
    """A JSON tick: a whole number (4.7 and True are not ticks)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not float(value).is_integer():
        raise ValueError(f"release_tick must be a whole number, got {value!r}"[:80])
    return int(value)


def record_trajectory(
    export_dir: str | Path, target: tuple[float, float, float], *, seed: int = 0
) -> tuple[Trajectory, ThrowRecord]:
    """Run the exported policy once on MujocoRobot (until the ball lands) and keep its joint targets."""
    controller = load_exported(export_dir, seed=seed)
    robot = MujocoRobot.from_contract(controller.contract)
    rec = run_throw(robot, controller, target, record=True, until_landed=True)
    if rec.release_tick < 0:
        raise RuntimeError(f"the policy did not release the ball at target {target}; nothing to replay")
    landing = None if rec.landing_point_w is None else tuple(float(v) for v in rec.landing_point_w)
    traj = Trajectory(
        robot=controller.contract.robot,
        joint_names=controller.contract.joint_names,
        control_dt_s=float(controller.contract.control_dt_s),
        joint_targets_rad=rec.joint_targets_rad,
        release_tick=int(rec.release_tick),
        target=rec.target,
        recorded_landing_point_w=landing,
        recorded_throw_error_m=rec.throw_error_m,
        export_dir=str(export_dir),
    )
    return traj, rec


def replay(
    robot, trajectory: Trajectory, contract, *, safety: SafetyCfg | None = None, extra_ticks: int = 100, on_tick=None
):
    """Play ``trajectory`` open loop on ``robot`` (real time unless it is simulated); returns the player."""
    if tuple(trajectory.joint_names) != tuple(contract.joint_names):
        raise ValueError("the trajectory's joints do not match the policy contract's")
    if abs(trajectory.control_dt_s - contract.control_dt_s) > 1e-12:
        raise ValueError("the trajectory's control period does not match the contract's")
    player = TrajectoryPlayer(contract, trajectory.joint_targets_rad, trajectory.release_tick, safety=safety)
    run_loop(robot, player, ticks=len(trajectory.joint_targets_rad) + extra_ticks, on_tick=on_tick)
    return player


@dataclass(frozen=True)
class ReplayResult:
    landing_point_w: tuple[float, float, float] | None
    recorded_landing_point_w: tuple[float, float, float] | None
    landing_diff_m: float
    """Distance between the replayed and the recorded landing points."""
    distance_m: float
    """Horizontal distance of the replayed landing point from the start (below the base)."""
    throw_error_m: float
    """Replayed E (predicted at 25 cm, as training scores it) at the recorded target."""
    faults: int

    def report(self) -> str:
        if self.landing_point_w is None:
            return f"replay: the ball did not land within the replay ({self.faults} faults)"
        x, y, z = self.landing_point_w
        return (
            f"replay (open loop): landed at ({x:.3f}, {y:.3f}) m, {self.distance_m:.3f} m from the start; "
            f"{self.landing_diff_m * 100:.2f} cm from the recorded landing point; E {self.throw_error_m:.3f} m; "
            f"{self.faults} faults"
        )


class ReplayRun:
    """An open-loop replay of ``trajectory`` on a fresh :class:`MujocoRobot` from the home pose.

    Iterating plays one control tick per iteration (the recording's ticks, then its last targets
    held until the ball lands, at most 5 s more) and yields the tick; :meth:`result` scores it.
    ``robot`` is the simulation being replayed (a viewer draws it between ticks).
    """

    def __init__(self, trajectory: Trajectory, contract) -> None:
        if tuple(trajectory.joint_names) != tuple(contract.joint_names):
            raise ValueError("the trajectory's joints do not match the policy contract's")
        self.trajectory, self.contract = trajectory, contract
        self.robot = MujocoRobot.from_contract(contract)
        self.start_xy = self.robot.base_pos_w[:2].copy()
        self.target_w = target_world_position(self.robot, trajectory.target)
        self.record = ThrowRecord(target=trajectory.target, target_w=self.target_w)
        self.scorer = ThrowScorer(self.robot, self.target_w, self.record)
        self.player = TrajectoryPlayer(contract, trajectory.joint_targets_rad, trajectory.release_tick)

    def __iter__(self):
        for tick in range(len(self.trajectory.joint_targets_rad) + self.contract.steps(5.0)):
            run_loop(self.robot, self.player, ticks=1, realtime=False)
            self.scorer.update(tick)
            yield tick
            if self.scorer.landed:
                return

    def result(self) -> ReplayResult:
        landing = self.record.landing_point_w
        recorded = self.trajectory.recorded_landing_point_w
        diff = (
            float(np.linalg.norm(np.asarray(landing) - np.asarray(recorded)))
            if landing is not None and recorded is not None
            else math.nan
        )
        return ReplayResult(
            landing_point_w=None if landing is None else tuple(float(v) for v in landing),
            recorded_landing_point_w=recorded,
            landing_diff_m=diff,
            distance_m=math.nan if landing is None else float(np.linalg.norm(np.asarray(landing[:2]) - self.start_xy)),
            throw_error_m=self.record.throw_error_m,
            faults=len(self.player.faults),
        )


def replay_in_sim(trajectory: Trajectory, *, export_dir: str | Path | None = None) -> ReplayResult:
    """Replay on a fresh MujocoRobot from the home pose and measure where the ball lands."""
    run = ReplayRun(trajectory, load_contract(export_dir or trajectory.export_dir))
    for _ in run:
        pass
    return run.result()


def record_or_load(
    trajectory: str | Path | None,
    policy: str | None,
    export_dir: str | Path,
    target: tuple[float, float, float] | None,
    out: str | Path,
    *,
    log=print,
) -> str:
    """``throwlab replay``: replay the trajectory file ``trajectory``, or record one closed loop with
    the export in ``export_dir`` (exporting ``policy``, default the shipped 4 m quadruped policy, there
    first if it holds none; a ``policy`` that is not the export's is refused) at ``target``
    (θ̃, φ rad, r m; default straight ahead at the policy's final distance), save it to ``out`` and
    replay it open loop. The recording's line goes to ``log``; returns the replay's report."""
    if trajectory is not None and not str(trajectory).strip():
        raise ValueError("--trajectory needs a file path (leave it out to record a new trajectory)")
    if not str(out).strip():
        raise ValueError("--out needs a file path")
    if trajectory:
        traj = Trajectory.load(trajectory)
    else:
        from throwlab.deploy.contract import METADATA_FILE

        if not (Path(export_dir) / METADATA_FILE).exists():
            from throwlab.export import export_policy

            export_policy(policy or "quadruped_arm-distance-4m", export_dir)
        contract = load_contract(export_dir)
        if policy is not None:
            from throwlab.export import policy_fingerprint
            from throwlab.policies import load_policy

            if policy_fingerprint(load_policy(policy)) != contract.policy_sha256:
                raise ValueError(
                    f"{export_dir} holds an export of another policy (preset {contract.preset!r}), "
                    f"not {policy}; give another --export-dir or drop --policy"
                )
        target = target or (0.0, 0.0, contract.trained_difficulty.target_r_range_m[1])
        traj, rec = record_trajectory(export_dir, target)
        traj.save(out)
        land = rec.landing_point_w
        where = f"landed at ({land[0]:.3f}, {land[1]:.3f}) m" if land is not None else "did not land"
        log(
            f"recorded {len(traj.joint_targets_rad)} ticks (release command at tick {traj.release_tick}) -> "
            f"{out}: closed loop E {rec.throw_error_m:.3f} m, {where}"
        )
    return replay_in_sim(traj, export_dir=None if trajectory else export_dir).report()
