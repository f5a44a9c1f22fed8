"""A 50 Hz runtime for an exported throwing policy over a small robot interface (numpy + onnxruntime).

One control tick (:meth:`ThrowController.tick`):

1. Check the robot state: missing or not newer than the last one (stale) for more than
   ``SafetyCfg.max_stale_ticks`` ticks, non-finite values, implausible ones (joint or base speeds,
   a jump of the stamp beyond ``SafetyCfg``'s limits), base tilt beyond the limit or a joint
   beyond its range → **hold**: home-pose targets from then on, the fault reported; the policy is
   not run again until :meth:`ThrowController.reset`. A stale tick within the tolerance repeats
   the last targets.
2. Observation from the contract's terms (IMU velocity, command, joints, previous action,
   released flag, a sample of the displacement's distribution; base roll, feet pitch and the
   ballistic guidance for policies that observe them); a reading the policy needs but the state
   lacks, or a non-finite observation → hold.
3. Policy (ONNX Runtime); an exception or a non-finite action → hold.
4. Actions zeroed ``zero_actions_after_s`` after the ball left the hand; the release command
   the first tick the last action exceeds the threshold, from ``min_release_time_s`` after the
   throw's start (the ball counts as released
   ``release_delay_s`` later); joint targets = home + scale · action, fingers open once the
   release is commanded, clipped to the joint ranges (clips are counted).

:func:`run_loop` drives a controller and a :class:`RobotInterface` at the contract's rate,
in real time (sleeping to the next period; jitter measured) or, for a :class:`SteppedRobot`
such as :class:`throwlab.sim2sim.mujoco_robot.MujocoRobot`, by advancing its simulation one
period per tick; in real time a tick that starts more than ``SafetyCfg.max_late_periods``
periods after the previous one (a slow driver) holds too. Nothing that a robot or the policy
raises leaves the loop. The contract is validated when it is loaded
(:class:`throwlab.deploy.contract.PolicyContract`: every number finite and in range, the ONNX
graph's sizes the contract's), so a hold always writes finite targets inside the joint limits.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import math
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from throwlab import guidance, throw_protocol
from throwlab.deploy.contract import PolicyContract, load_contract
from throwlab.deploy.readings import OBSERVATION_BUILDERS, TERM_READINGS, command_obs
from throwlab.deploy.robot import RobotInterface, RobotState, SteppedRobot, TickOutput
from throwlab.deploy.safety import Fault, SafetyCfg, SafetyMonitor
from throwlab.latency import extrapolated, release_hold_steps
from throwlab.obs_terms import ACTION_HISTORY_STEPS, EXTRAPOLATED_TERMS, JOINT_HISTORY_STEPS
from throwlab.robots.specs import check_actuator_model

log = logging.getLogger(__name__)


class OnnxPolicy:
    """The exported network on ONNX Runtime (CPU): observation (D,) → action (A,), recurrent state kept."""

    def __init__(self, onnx_path: str | Path, contract: PolicyContract, *, threads: int = 1) -> None:
        import onnxruntime as ort

        options = ort.SessionOptions()
        options.intra_op_num_threads = threads
        options.inter_op_num_threads = 1
        # The bytes checked are the bytes loaded: no other file runs under this contract.
        try:
            model = Path(onnx_path).read_bytes()
        except OSError as err:
            raise ValueError(f"cannot read ONNX policy {onnx_path}: {err}") from None
        if hashlib.sha256(model).hexdigest() != contract.onnx_sha256:
            raise ValueError(
                f"{onnx_path} is not the ONNX file its metadata describes (its SHA-256 differs from "
                "onnx_sha256): export the policy again"
            )
        try:
            self.session = ort.InferenceSession(model, options, providers=["CPUExecutionProvider"])
        except Exception as err:  # onnxruntime raises its own types for damaged files
            raise ValueError(f"cannot load ONNX policy {onnx_path}: {err}") from None
        inputs = [i.name for i in self.session.get_inputs()]
        if inputs != list(contract.onnx_inputs):
            raise ValueError(f"{onnx_path}: inputs {inputs} do not match the metadata's {list(contract.onnx_inputs)}")
        self.obs_dim, self.num_actions = contract.observation_dim, contract.num_actions
        # The graph's own shapes must be the contract's: an ONNX file of another robot or task has
        # the same input names but other sizes (its last dimension; a symbolic one is not checked).
        for what, arg, size in (
            ("input obs", self.session.get_inputs()[0], self.obs_dim),
            ("output actions", self.session.get_outputs()[0], self.num_actions),
        ):
            last = arg.shape[-1] if arg.shape else None
            if isinstance(last, int) and last != size:
                raise ValueError(
                    f"{onnx_path}: its {what} has size {last}, the metadata's policy {size}: "
                    "the ONNX file belongs to another policy"
                )
        self.recurrent = contract.recurrent
        self.reset()

    def reset(self) -> None:
        if self.recurrent:
            self.h = np.zeros((self.recurrent["num_layers"], 1, self.recurrent["hidden_size"]), dtype=np.float32)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        feed = {"obs": np.asarray(obs, dtype=np.float32).reshape(1, self.obs_dim)}
        if self.recurrent:
            feed["h_in"] = self.h
            action, h = self.session.run(["actions", "h_out"], feed)
            self.h = h
        else:
            (action,) = self.session.run(["actions"], feed)
        return action.reshape(self.num_actions)


def _duration_s(value: object, name: str, kind: str) -> float:
    """``value`` as a finite duration >= 0 (s), or a one-line error naming ``name`` (a bool is not one)."""
    try:
        seconds = math.nan if isinstance(value, bool) else float(value)
    except (TypeError, ValueError):
        seconds = math.nan
    if not (math.isfinite(seconds) and seconds >= 0):
        raise ValueError(f"{name} must be a finite {kind} >= 0 s, got {value!r}"[:200])
    return seconds


def check_release_delay(contract: PolicyContract, release_delay_s: float | None) -> float:
    """The gripper's opening delay (s) to run ``contract``'s policy with, or a one-line error."""
    if release_delay_s is None:
        return contract.timing.release_delay_s
    delay = _duration_s(release_delay_s, "release_delay_s", "delay")
    throw_protocol.whole_steps(delay, contract.control_dt_s, "release_delay_s")
    lo, hi = contract.release_delay_range_s
    if contract.observes_release_delay and not lo - 1e-9 <= delay <= hi + 1e-9:
        raise ValueError(
            f"this policy was trained for opening delays of {lo:g}-{hi:g} s and observes its gripper's; "
            f"{delay:g} s lies outside them"
        )
    return delay


def check_latency(contract: PolicyContract, what: str, latency_s: float | None) -> float:
    """A robot's measured latency (s) ``what`` (``sensor`` or ``actuation``) to tell ``contract``'s
    policy (None: 0), or a one-line error: finite, >= 0 and, for a policy that observes its
    latencies, within the longest it was trained for."""
    if latency_s is None:
        return 0.0
    value = _duration_s(latency_s, f"{what}_latency_s", "latency")
    longest = contract.max_sensor_latency_s if what == "sensor" else contract.max_actuation_latency_s
    if contract.observes_latency and value > longest + 1e-9:
        raise ValueError(
            f"this policy was trained for {what} latencies of 0-{longest:g} s and observes its robot's; "
            f"{value:g} s lies outside them"
        )
    return value


class ThrowController:
    """Observation building, policy, action mapping and safety for one throw at a time."""

    def __init__(
        self,
        contract: PolicyContract,
        policy,
        *,
        safety: SafetyCfg | None = None,
        seed: int = 0,
        release_delay_s: float | None = None,
        sensor_latency_s: float | None = None,
        actuation_latency_s: float | None = None,
    ) -> None:
        """``release_delay_s``: the robot's gripper opening time (s) from the release command to the
        ball leaving the hand, measured on the robot; default the contract's (the policy's training
        delay). The runtime counts the ball as released that long after the command, and a policy
        that observes ``release_delay`` is told it: such a policy takes any delay in the range it was
        trained over (:attr:`PolicyContract.release_delay_range_s`), others any delay (they throw
        for the contract's).

        ``sensor_latency_s``, ``actuation_latency_s``: the robot's latencies (s, default 0), measured
        on it: from a measurement to the reading the controller gets, and from a command to the
        drives. A policy that observes ``latency`` is told them (the sensor latency as each
        reading's ``age_s`` where the driver reports it) and takes any up to the longest it was
        trained for (:attr:`PolicyContract.max_sensor_latency_s`, ``max_actuation_latency_s``)."""
        self.contract = c = contract
        self.release_delay_s = check_release_delay(c, release_delay_s)
        self.sensor_latency_s = check_latency(c, "sensor", sensor_latency_s)
        self.actuation_latency_s = check_latency(c, "actuation", actuation_latency_s)
        self.period_s = c.control_dt_s
        self.policy = policy
        self.monitor = SafetyMonitor(c, safety)
        self.rng = np.random.default_rng(seed)
        names = list(c.joint_names)
        self.home = self.monitor.home
        self.limits = self.monitor.limits
        self.action_ids = np.array([names.index(j) for j in c.action_joints], dtype=np.int64)
        self.action_scale = np.asarray(c.action_scale_rad, dtype=np.float64)
        self.hand_ids = np.array([names.index(j) for j in c.hand_joints], dtype=np.int64)
        self.hand_open = np.asarray(c.hand_open_pos_rad, dtype=np.float64)
        timing = c.timing
        self.delay_ticks = throw_protocol.whole_steps(self.release_delay_s, c.control_dt_s, "release_delay_s")
        self.min_release_ticks = timing.min_release_steps
        self.zero_ticks = timing.zero_actions_after_steps
        self.samples = np.asarray(c.displacement_samples_m, dtype=np.float32)
        self.terms = [(t.name, slice(t.start, t.stop), t.scale) for t in c.observation_terms]
        self.extrapolated_cols = np.array(
            [k for t in c.observation_terms if t.name in EXTRAPOLATED_TERMS for k in range(t.start, t.stop)],
            dtype=np.int64,
        )
        """The observation's columns the latency compensation extrapolates."""
        cols = {t.name: slice(t.start, t.stop) for t in c.observation_terms}
        self.joint_history_cols = (
            (cols["joint_pos_rel"], cols["joint_vel"], cols["joint_history"]) if "joint_history" in cols else None
        )
        """(joint_pos_rel, joint_vel, joint_history) columns where the policy observes its joint history."""
        self.release_hold_ticks = (
            int(release_hold_steps(self.actuation_latency_s, c.control_dt_s)) if c.compensates_latency else 0
        )
        """Ticks the ball's leaving waits beyond the gripper's delay (latency compensation,
        :func:`throwlab.latency.release_hold_steps`), else 0."""
        self.readings = [r for t in c.observation_terms for r in TERM_READINGS.get(t.name, ())]
        self.clipped_ticks = 0
        self.reset((0.0, 0.0, 1.0))

    @property
    def faults(self) -> list[Fault]:
        return self.monitor.faults

    @property
    def holding(self) -> bool:
        return self.monitor.holding

    # --- episode ----------------------------------------------------------------------------

    def reset(self, target: tuple[float, float, float]) -> None:
        """Start a throw at the command (θ̃, φ rad, r m), relative to the robot's current pose."""
        theta, phi, r = (float(v) for v in target)
        if not (0.0 <= theta <= 1.0) or not (r > 0 and math.isfinite(r)) or not math.isfinite(phi):
            raise ValueError(f"target must have 0 <= theta_tilde <= 1, finite phi and r > 0; got {target}")
        self.command = command_obs(theta, phi, r)
        self.phi_rad = phi
        self.target_c = guidance.target_point_c(theta, phi, r)
        self.tick_count = 0
        self.prev_action = np.zeros(self.contract.num_actions, dtype=np.float64)
        self.action_history = np.zeros(ACTION_HISTORY_STEPS * self.contract.num_actions, dtype=np.float64)
        """The actions before ``prev_action``, newest first (the ``action_history`` term)."""
        self.joint_history: np.ndarray | None = None
        """The ``joint_pos_rel`` and ``joint_vel`` entries of the observations of the previous
        ticks, as observed, newest first (the ``joint_history`` term); None before the first."""
        self.release_cmd_tick = -1
        self.release_tick = -1
        self.monitor.reset()
        self.last_targets = self.home.copy()
        self.last_obs: np.ndarray | None = None
        """The observation the policy was given at the last tick (None where it held before one)."""
        self.last_action: np.ndarray | None = None
        """The action the policy returned at the last tick, before any zeroing (None where it held before)."""
        self.prev_reading: tuple[np.ndarray, float] | None = None
        """(measured columns before extrapolation, stamp) of the last observation (compensation)."""
        self.release_sent = False
        """The release command has gone to the robot (``TickOutput.release``)."""
        if hasattr(self.policy, "reset"):
            self.policy.reset()

    @property
    def released(self) -> bool:
        return self.release_tick >= 0

    # --- one tick ---------------------------------------------------------------------------

    def hold(self, kind: str, message: str) -> TickOutput:
        self.last_targets = self.home.copy()
        return self.monitor.hold(self.tick_count, kind, message)

    def observation(self, state: RobotState) -> np.ndarray:
        """The policy's observation vector from a reading (contract term order and scales)."""
        obs = np.empty(self.contract.observation_dim, dtype=np.float32)
        for name, cols, scale in self.terms:
            obs[cols] = scale * np.asarray(OBSERVATION_BUILDERS[name](self, state), dtype=np.float64)
        if self.contract.compensates_latency:
            self._compensate(obs, state)
        if self.joint_history_cols is not None:
            self._observe_joint_history(obs)
        return obs

    def _observe_joint_history(self, obs: np.ndarray) -> None:
        """The ``joint_history`` term, in place, as the env's: the joint entries observed at the
        previous ticks, this observation's repeated at a throw's first tick (a robot that stood
        still); then this observation's entries become the newest."""
        pos, vel, cols = self.joint_history_cols
        now = np.concatenate((obs[pos], obs[vel]))
        if self.joint_history is None:
            self.joint_history = np.tile(now, JOINT_HISTORY_STEPS)
        obs[cols] = self.joint_history
        self.joint_history = np.concatenate((now, self.joint_history[: -len(now)]))

    def reading_age_s(self, state: RobotState) -> float:
        """How old ``state`` is (s): its own ``age_s`` where the driver reports it, else the sensor
        latency the controller was given."""
        return self.sensor_latency_s if state.age_s is None else float(state.age_s)

    def _compensate(self, obs: np.ndarray, state: RobotState) -> None:
        """Latency compensation, in place, as the env's: x̂ = x + (a / Δ)(x − x₋) on the extrapolated
        columns, x₋ the previous observation's reading, Δ the time between their stamps (at least
        half a control period, so that a driver's stamps close together cannot blow the readings
        up), a this reading's age plus the actuation latency (x itself where there is no earlier
        reading)."""
        m = self.extrapolated_cols
        x = obs[m].copy()
        stamp_s = float(state.stamp_s)
        if self.prev_reading is not None and stamp_s > self.prev_reading[1]:
            prev, prev_stamp_s = self.prev_reading
            lead = (self.reading_age_s(state) + self.actuation_latency_s) / max(
                stamp_s - prev_stamp_s, 0.5 * self.period_s
            )
            obs[m] = extrapolated(x, prev, np.float32(lead))
        self.prev_reading = (x, stamp_s)

    def joint_targets(self, action: np.ndarray) -> tuple[np.ndarray, bool]:
        """(J,) targets (rad) from a (zeroed) action and whether any was clipped."""
        offsets = action[:-1] * self.action_scale
        targets = throw_protocol.joint_targets(
            self.home, self.action_ids, offsets, self.hand_ids, self.hand_open, self.release_cmd_tick >= 0, self.limits
        )
        return targets, bool((targets[self.action_ids] != self.home[self.action_ids] + offsets).any())

    def tick(self, state: RobotState | None) -> TickOutput:
        """One control period (see the module docstring); never raises."""
        try:
            return self._tick(state)
        except Exception as err:  # anything unforeseen (a malformed reading, a bug): hold, do not crash
            return self.hold("runtime_error", f"{type(err).__name__}: {err}")
        finally:
            self.tick_count += 1

    def _tick(self, state: RobotState | None) -> TickOutput:
        self.last_obs = self.last_action = None  # this tick's, where it gets that far
        screened = self.monitor.screen(self.tick_count, state, self.last_targets)
        if screened is not None:
            if screened.holding:
                self.last_targets = self.home.copy()
            return screened
        for reading in self.readings:
            problem = reading.check(state, self.contract, self.released)
            if problem:
                return self.hold("missing_reading", problem)
        obs = self.observation(state)
        self.last_obs = obs
        if not np.isfinite(obs).all():
            return self.hold("nan_observation", "non-finite observation")
        try:
            action = np.asarray(self.policy(obs), dtype=np.float64).reshape(self.contract.num_actions)
        except Exception as err:  # the network or its runtime failed; the loop goes on holding
            return self.hold("policy_error", f"{type(err).__name__}: {err}")
        if not np.isfinite(action).all():
            return self.hold("nan_action", "non-finite action")
        self.last_action = action

        k = self.tick_count
        if throw_protocol.actions_zeroed(np.bool_(self.released), k, self.release_tick, self.zero_ticks):
            action = np.zeros_like(action)
        release = bool(
            throw_protocol.release_commanded(
                action[-1], self.contract.timing.release_threshold, self.release_cmd_tick, k, self.min_release_ticks
            )
        )
        if release:
            self.release_cmd_tick = k
        # The gripper's command: at the policy's release, or held by the latency compensation (sent
        # at the first tick that runs once the hold is over).
        send_release = (
            self.release_cmd_tick >= 0
            and not self.release_sent
            and k >= self.release_cmd_tick + self.release_hold_ticks
        )
        self.release_sent |= send_release
        wait = self.delay_ticks + self.release_hold_ticks
        if throw_protocol.ball_leaves(self.release_cmd_tick, np.bool_(self.released), k, wait):
            self.release_tick = k
        self.action_history = np.concatenate((self.prev_action, self.action_history[: -len(action)]))
        self.prev_action = action
        targets, clipped = self.joint_targets(action)
        self.clipped_ticks += int(clipped)
        self.last_targets = targets
        return TickOutput(targets.copy(), send_release, False)


class TrajectoryPlayer:
    """Open-loop replay of recorded joint targets (and the release tick), with the same safety checks."""

    def __init__(
        self,
        contract: PolicyContract,
        joint_targets_rad: np.ndarray,
        release_tick: int,
        *,
        safety: SafetyCfg | None = None,
    ) -> None:
        self.contract = contract
        self.period_s = contract.control_dt_s
        self.monitor = SafetyMonitor(contract, safety)
        targets = np.asarray(joint_targets_rad, dtype=np.float64)
        if targets.ndim != 2 or targets.shape[1] != len(contract.joint_names) or not np.isfinite(targets).all():
            raise ValueError(f"joint targets must be finite (T, {len(contract.joint_names)}), got {targets.shape}")
        limits = self.monitor.limits
        self.targets = np.clip(targets, limits[:, 0], limits[:, 1])
        self.release_tick = int(release_tick)
        self.tick_count = 0
        self.last_targets = self.monitor.home.copy()

    @property
    def faults(self) -> list[Fault]:
        return self.monitor.faults

    def hold(self, kind: str, message: str) -> TickOutput:
        self.last_targets = self.monitor.home.copy()
        return self.monitor.hold(self.tick_count, kind, message)

    def tick(self, state: RobotState | None) -> TickOutput:
        """One period of the recording; never raises (anything unforeseen holds the pose)."""
        try:
            return self._tick(state)
        except Exception as err:  # a malformed reading, a bug: hold, do not crash
            return self.hold("runtime_error", f"{type(err).__name__}: {err}")
        finally:
            self.tick_count += 1

    def _tick(self, state: RobotState | None) -> TickOutput:
        k = self.tick_count
        screened = self.monitor.screen(k, state, self.last_targets)
        if screened is not None:
            return screened
        # After the recording ends, hold its last targets.
        self.last_targets = self.targets[min(k, len(self.targets) - 1)].copy()
        return TickOutput(self.last_targets.copy(), k == self.release_tick, False)


@dataclass
class LoopStats:
    ticks: int = 0
    periods_s: list[float] = field(default_factory=list)
    """Measured tick-to-tick periods (real-time loops)."""
    compute_s: list[float] = field(default_factory=list)
    """Time from reading the state to writing the targets, per tick."""
    io_errors: int = 0

    def jitter_ms(self, period_s: float) -> dict[str, float]:
        """Median and p99 of |period − nominal| (ms); empty when not real time."""
        if not self.periods_s:
            return {}
        dev = np.abs(np.asarray(self.periods_s) - period_s) * 1e3
        return {"median": float(np.median(dev)), "p99": float(np.percentile(dev, 99)), "max": float(dev.max())}


def run_loop(
    robot: RobotInterface,
    controller: ThrowController | TrajectoryPlayer,
    *,
    ticks: int,
    realtime: bool | None = None,
    on_tick=None,
    allow_actuator_mismatch: bool = False,
    recorder=None,
) -> LoopStats:
    """Run ``ticks`` control periods. ``realtime`` None: real time unless the robot is a SteppedRobot.

    ``on_tick(tick, output)`` is called after each tick's targets are written (e.g. to record).
    ``recorder`` (a :class:`throwlab.deploy.flight_log.FlightRecorder`) logs every tick: its
    reading, observation, action, targets, faults and compute time, stamped with the robot's clock
    where it has one (``time_s``, a simulation's) and the wall clock otherwise.
    A robot that declares an ``actuator_model`` other than the contract's is refused (ValueError,
    before any target is written) unless ``allow_actuator_mismatch``.
    """
    declared = getattr(robot, "actuator_model", None)
    if isinstance(declared, str):
        check_actuator_model(
            controller.contract.actuator_model, declared, what="the policy", allow_mismatch=allow_actuator_mismatch
        )
    period = controller.period_s
    stepped = isinstance(robot, SteppedRobot)
    realtime = (not stepped) if realtime is None else realtime
    stats = LoopStats()
    next_deadline = time.perf_counter()
    last_start = None
    try:
        for _ in range(ticks):
            start = time.perf_counter()
            if realtime and last_start is not None:
                stats.periods_s.append(start - last_start)
                late = start - last_start
                if late > controller.monitor.safety.max_late_periods * period:
                    controller.hold(
                        "overrun",
                        f"tick started {1e3 * late:.0f} ms after the previous one ({1e3 * period:.0f} ms period)",
                    )
            last_start = start
            try:
                state = robot.read_state()
            except Exception as err:  # a driver error reads as a missing state
                log.warning("throwlab deploy: read_state raised %s: %s", type(err).__name__, err)
                stats.io_errors += 1
                state = None
            world = _world_state(robot) if recorder is not None else None
            out = controller.tick(state)
            try:
                robot.write_joint_targets(out.joint_targets_rad)
                if out.release:
                    robot.command_release()
            except Exception as err:
                stats.io_errors += 1
                controller.hold("write_error", f"{type(err).__name__}: {err}")
            stats.compute_s.append(time.perf_counter() - start)
            if recorder is not None:
                clock = getattr(robot, "time_s", None) if stepped else None
                now_s = float(clock) if isinstance(clock, int | float) else time.time()
                recorder.record(
                    controller.tick_count - 1, now_s, state, controller, out, stats.compute_s[-1], world=world
                )
            if on_tick is not None:
                on_tick(controller.tick_count - 1, out)
            stats.ticks += 1
            if stepped:
                robot.advance(period)
            if realtime:
                next_deadline += period
                delay = next_deadline - time.perf_counter()
                if delay > 0:
                    time.sleep(delay)
                else:
                    next_deadline = time.perf_counter()
    except BaseException as err:
        # Leaving the loop early (on_tick raised, Ctrl-C, a stepped robot's advance failed): the
        # robot is left holding the home pose, never the last policy target.
        kind = "interrupted" if isinstance(err, KeyboardInterrupt) else "runtime_error"
        out = controller.hold(kind, f"the loop stopped: {type(err).__name__}: {err}"[:300])
        with contextlib.suppress(Exception):
            robot.write_joint_targets(out.joint_targets_rad)
        raise
    return stats


def _world_state(robot) -> dict | None:
    """The robot's ``world_state()`` for the flight log where it offers one (a simulator's truth, a
    motion-capture system's); None where it does not or it fails (the log is not the control path)."""
    world_state = getattr(robot, "world_state", None)
    if world_state is None:
        return None
    try:
        return world_state()
    except Exception as err:
        log.warning("throwlab deploy: world_state raised %s: %s", type(err).__name__, err)
        return None


def load_exported(
    directory: str | Path,
    *,
    safety: SafetyCfg | None = None,
    seed: int = 0,
    release_delay_s: float | None = None,
    sensor_latency_s: float | None = None,
    actuation_latency_s: float | None = None,
) -> ThrowController:
    """A controller for an export directory (``throwlab export``): metadata + ONNX policy;
    ``release_delay_s``, ``sensor_latency_s``, ``actuation_latency_s``: the robot's gripper opening
    time and latencies (see :class:`ThrowController`)."""
    contract = load_contract(directory)
    onnx_path = Path(directory) / contract.onnx_file
    if not onnx_path.exists():
        raise FileNotFoundError(f"no {contract.onnx_file} in {directory}")
    return ThrowController(
        contract,
        OnnxPolicy(onnx_path, contract),
        safety=safety,
        seed=seed,
        release_delay_s=release_delay_s,
        sensor_latency_s=sensor_latency_s,
        actuation_latency_s=actuation_latency_s,
    )
