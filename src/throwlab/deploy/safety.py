"""The runtime's safety: its limits (:class:`SafetyCfg`), the checks on every reading and the latched hold of the home pose (:class:`SafetyMonitor`), the faults it records (numpy only)."""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np

from throwlab.deploy.contract import PolicyContract
from throwlab.deploy.robot import RobotState, TickOutput

log = logging.getLogger(__name__)


FAULT_KINDS = (
    "stale_state",
    "nan_state",
    "joint_limit",
    "tilt",
    "nan_observation",
    "missing_reading",
    "policy_error",
    "nan_action",
    "write_error",
    "runtime_error",
    "implausible_state",
    "overrun",
    "late_state",
    "interrupted",
)


@dataclass(frozen=True, kw_only=True)
class SafetyCfg:
    max_stale_ticks: int = 2
    """Ticks in a row without a fresh reading that are tolerated (the last targets are repeated);
    one more holds the pose."""
    max_tilt_rad: float = 1.0
    """Base tilt (angle between the base z axis and up) beyond which the pose is held."""
    joint_limit_margin_rad: float = 0.1
    """A measured body or arm joint this far beyond its range holds the pose (targets are always clipped)."""
    hand_joint_limit_margin_rad: float = 0.2
    """The same for the hand's joints, which the release drives onto their lower limit: in MuJoCo the
    open finger passes it by up to 0.087 rad (100 evaluation episodes of the shipped general
    quadruped policy) and 0.101 rad (its sim-to-sim run), where the body's and arm's joints stay
    within 0.065 rad (docs/deploy-measurements.md)."""
    max_joint_vel_rad_s: float = 100.0
    """A joint velocity reading faster than this (rad/s) is implausible (the shipped policies' fastest
    joint reaches 31.5 rad/s, the general quadruped policy's wrist): a sensor fault, the pose is held."""
    max_base_lin_vel_mps: float = 10.0
    """A base velocity reading faster than this (m/s) is implausible for a robot throwing in place."""
    max_stamp_jump_s: float = 1.0
    """A reading stamped this much later than the previous one (s) is implausible mid-throw."""
    latency_tolerance_s: float = 0.005
    """A reading whose ``age_s`` exceeds the contract's ``max_sensor_latency_s`` by more than this (s)
    is older than the policy was trained for: the pose is held (one 5 ms physics step of slack)."""
    max_late_periods: float = 3.0
    """Real-time loops: a tick that starts more than this many control periods after the previous
    one is an overrun (the "50 Hz" loop is not keeping its rate): the pose is held."""

    def __post_init__(self) -> None:
        for name, (low, high, strict) in SAFETY_BOUNDS.items():
            value = getattr(self, name)
            ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
            if name == "max_stale_ticks":
                ok = ok and float(value).is_integer()
            if not (ok and (value > low if strict else value >= low) and value <= high):
                raise ValueError(
                    f"SafetyCfg {name} must be a finite number in {'(' if strict else '['}{low:g}, {high:g}], got {value!r}"[
                        :200
                    ]
                )


SAFETY_BOUNDS: dict[str, tuple[float, float, bool]] = {
    "max_stale_ticks": (0, 50, False),
    "max_tilt_rad": (0.0, math.pi, True),
    "joint_limit_margin_rad": (0.0, 1.0, False),
    "hand_joint_limit_margin_rad": (0.0, 1.0, False),
    "max_joint_vel_rad_s": (0.0, 1000.0, True),
    "max_base_lin_vel_mps": (0.0, 100.0, True),
    "max_stamp_jump_s": (0.0, 10.0, True),
    "latency_tolerance_s": (0.0, 1.0, False),
    "max_late_periods": (1.0, 100.0, False),
}
"""Each :class:`SafetyCfg` limit's (low, high, low excluded): a NaN, an infinity or a value past
these would switch its check off (a margin of 1e30 rad never trips)."""


@dataclass(frozen=True)
class Fault:
    tick: int
    kind: str
    """One of :data:`FAULT_KINDS`."""
    message: str


def tilt_rad(projected_gravity_b: np.ndarray) -> float:
    """Angle between the base z axis and up: arccos(−g_b,z) for the unit gravity direction g_b."""
    g = np.asarray(projected_gravity_b, dtype=np.float64)
    norm = float(np.linalg.norm(g))
    if not norm > 0:
        return math.pi
    return float(np.arccos(np.clip(-g[2] / norm, -1.0, 1.0)))


class SafetyMonitor:
    """Stale-state, NaN, joint-limit and tilt checks, and the latched hold (home pose)."""

    def __init__(self, contract: PolicyContract, safety: SafetyCfg | None = None) -> None:
        self.safety = safety or SafetyCfg()
        self.joint_names = contract.joint_names
        self.home = np.asarray(contract.home_joint_pos_rad, dtype=np.float64)
        self.limits = np.asarray(contract.joint_pos_limits_rad, dtype=np.float64)
        hand = np.array([j in contract.hand_joints for j in contract.joint_names], dtype=bool)
        self.limit_margin_rad = np.where(
            hand, self.safety.hand_joint_limit_margin_rad, self.safety.joint_limit_margin_rad
        )
        self.max_age_s = contract.max_sensor_latency_s + self.safety.latency_tolerance_s
        """The oldest reading the policy was trained for, with the tolerance (s)."""
        self.faults: list[Fault] = []
        self.reset()

    def reset(self) -> None:
        self.holding = False
        self.last_stamp = -math.inf
        self.stale_ticks = 0

    def hold(self, tick: int, kind: str, message: str) -> TickOutput:
        """Latch the hold (first time: record and log the fault); the home-pose output."""
        if not self.holding:
            self.faults.append(Fault(tick, kind, message))
            log.warning("throwlab deploy: %s at tick %d: %s; holding the home pose", kind, tick, message)
        self.holding = True
        return TickOutput(self.home.copy(), False, True)

    def problem(self, state: RobotState) -> tuple[str, str] | None:
        """What is wrong with a reading, if anything: (fault kind, message)."""
        q, qd = np.asarray(state.joint_pos_rad, np.float64), np.asarray(state.joint_vel_rad_s, np.float64)
        v, g = np.asarray(state.base_lin_vel_b_mps, np.float64), np.asarray(state.projected_gravity_b, np.float64)
        n = len(self.home)
        if q.shape != (n,) or qd.shape != (n,) or v.shape != (3,) or g.shape != (3,):
            return (
                "nan_state",
                f"state shapes {q.shape}, {qd.shape}, {v.shape}, {g.shape}; expected ({n},), ({n},), (3,), (3,)",
            )
        if not (np.isfinite(q).all() and np.isfinite(qd).all() and np.isfinite(v).all() and np.isfinite(g).all()):
            return "nan_state", "non-finite joint or IMU reading"
        fastest = int(np.argmax(np.abs(qd)))
        if abs(qd[fastest]) > self.safety.max_joint_vel_rad_s:
            return (
                "implausible_state",
                f"{self.joint_names[fastest]} velocity {qd[fastest]:.3g} rad/s beyond "
                f"{self.safety.max_joint_vel_rad_s:g} rad/s",
            )
        if float(np.linalg.norm(v)) > self.safety.max_base_lin_vel_mps:
            return (
                "implausible_state",
                f"base speed {np.linalg.norm(v):.3g} m/s beyond {self.safety.max_base_lin_vel_mps:g} m/s",
            )
        margin = self.limit_margin_rad
        beyond = (q < self.limits[:, 0] - margin) | (q > self.limits[:, 1] + margin)
        if beyond.any():
            j = int(np.flatnonzero(beyond)[0])
            low, high = self.limits[j]
            return "joint_limit", f"{self.joint_names[j]} at {q[j]:.3f} rad, range [{low:.3f}, {high:.3f}] rad"
        tilt = tilt_rad(g)
        if tilt > self.safety.max_tilt_rad:
            return "tilt", f"base tilt {tilt:.2f} rad > {self.safety.max_tilt_rad:.2f} rad"
        return None

    def screen(self, tick: int, state: RobotState | None, last_targets: np.ndarray) -> TickOutput | None:
        """None if the reading is fresh and sound; otherwise the output to send instead."""
        if self.holding:
            return TickOutput(self.home.copy(), False, True)
        if state is None or not float(state.stamp_s) > self.last_stamp:
            self.stale_ticks += 1
            if self.stale_ticks > self.safety.max_stale_ticks:
                return self.hold(tick, "stale_state", f"no fresh state for {self.stale_ticks} control periods")
            return TickOutput(last_targets.copy(), False, False)
        stamp = float(state.stamp_s)
        jump = stamp - self.last_stamp
        self.stale_ticks = 0
        self.last_stamp = stamp
        if not math.isfinite(stamp) or (math.isfinite(jump) and jump > self.safety.max_stamp_jump_s):
            return self.hold(tick, "implausible_state", f"reading stamped {jump:.3g} s after the previous one")
        age = state.age_s
        if age is not None and not (math.isfinite(float(age)) and float(age) >= 0):
            return self.hold(tick, "implausible_state", f"reading age {age!r} s is not a finite time >= 0")
        if age is not None and float(age) > self.max_age_s:
            return self.hold(
                tick,
                "late_state",
                f"reading {float(age) * 1e3:.3g} ms old; the policy was trained for at most "
                f"{self.max_age_s * 1e3:.3g} ms (contract max_sensor_latency_s and SafetyCfg.latency_tolerance_s)",
            )
        problem = self.problem(state)
        return self.hold(tick, *problem) if problem else None
