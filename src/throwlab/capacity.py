"""How far can this robot model throw at all? An open-loop full-effort swing, searched with CEM.

A trained policy's reach is bounded by two things: what PPO learnt in its budget, and what the
robot model (joint ranges, DC-motor torque-speed lines, inertias) can physically do. This module
measures the second, independently of any policy, so a short throw can be blamed on the right one.

The swing: from the rest pose (home, settled) the probed joints are driven to a wind-up pose and held there for
``windup_s``; then each probed joint's target jumps to its swing pose after its own delay (0 to
``max_delay_s``), and the swing runs for ``swing_s``. Every other joint holds home, the ball stays
in the hand (the hold constraint is never released). At every control step, while the robot has
not fallen (the env's fall test: no floor contact other than a foot, the base within the
robot's height range — from the wind-up on), the ball's state gives the distance a drag-free
release there would reach on the ground (:func:`throwlab.ballistics.landing_distance`, from the
ground point below the base at the start, where the task's targets are measured from). The score
of a swing is its best such distance, or 0 if the robot falls before ``settle_s`` after the swing
(a dive is no throw); the cross-entropy method searches the 3 numbers per joint
(wind-up, swing, delay; each scaled to [0, 1]).

What it finds is a **lower bound** on the model's reach: a better swing may exist (and a policy
may move its base while throwing), but this one was executed in the simulator the policies train
in, with the same actuator model.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any, Literal, TextIO

import torch

from throwlab import ballistics
from throwlab.robots.specs import RobotSpec, get_robot_spec
from throwlab.sim import make_simulator
from throwlab.tasks.throw.cfg import RobotVariationCfg
from throwlab.tasks.throw.rewards import fallen
from throwlab.tasks.throw.variation import PHYSICS_CFG_FIELDS, draw, physics_is_nominal

CONTROL_DECIMATION = 4
"""Physics steps per control step of the swing (the task's 50 Hz control at 200 Hz physics)."""


@dataclass(frozen=True, kw_only=True)
class CapacityCfg:
    robot: str = "quadruped_arm"
    """Registered robot name."""
    actuator_model: str | None = None
    """The robot's actuator model (None: its default, ``paper``)."""
    joints: Literal["arm", "full"] = "arm"
    """``arm``: the throwing arm's joints swing; ``full``: every body and arm joint does (the hand
    joints always hold)."""
    samples: int = 256
    """Swings per CEM iteration (simulated in parallel)."""
    iterations: int = 30
    """CEM iterations."""
    elite_fraction: float = 0.125
    """Share of the best swings the next sampling distribution is fitted to."""
    body_amplitude_rad: float = 0.5
    """``full``: the largest deviation (rad) of a body (leg) joint's targets from home. The legs'
    ranges are far wider than any motion that keeps the robot on its feet (ANYmal's knees turn
    ±3π), so the search over them is kept to home ± this."""
    init_std: float = 0.1
    """Initial sampling std of the parameters (scaled to [0, 1], mean 0.5 = standing at home)."""
    min_std: float = 0.02
    """Floor on the sampling std (of parameters scaled to [0, 1]), so the search keeps exploring."""
    windup_s: float = 0.6
    """Time (s) the wind-up pose is held before the swing."""
    swing_s: float = 0.8
    """Duration (s) of the swing that is scored."""
    max_delay_s: float = 0.25
    """Largest per-joint delay (s) before a joint's target jumps to its swing pose."""
    settle_s: float = 1.0
    """Time (s) after the swing, holding the swing pose, that the robot must stay on its feet for the
    swing to count: a throw that ends in a fall (a dive) is not a throw the task would accept."""
    seed: int = 0
    """Seed of the CEM sampler."""
    home_targets: str | None = None
    """How the home pose is held (``pose`` | ``standing``; None: the robot's default)."""
    robot_variation: RobotVariationCfg = field(default_factory=RobotVariationCfg)
    """The robot probed, if not the model: its physics (gains, torque limits, friction, masses, CoM,
    ball) drawn per swing from these ranges, as the env draws them (``throwlab capacity --perturb``).
    Latencies and sensor errors do not apply: the swing is open loop and senses nothing."""

    def __post_init__(self) -> None:
        # A one-line error naming the robots, models or home targets.
        get_robot_spec(self.robot, self.actuator_model, self.home_targets)
        nominal = RobotVariationCfg()
        sensing = [
            f.name
            for f in dataclasses.fields(RobotVariationCfg)
            if f.name not in PHYSICS_CFG_FIELDS and getattr(self.robot_variation, f.name) != getattr(nominal, f.name)
        ]
        if sensing:
            raise ValueError(
                f"the swing probe is open loop: {', '.join(sensing)} change(s) nothing it does; perturb the physics "
                f"only ({', '.join(PHYSICS_CFG_FIELDS)})"
            )
        if self.joints not in ("arm", "full"):
            raise ValueError(f"joints must be 'arm' or 'full', got {self.joints!r}")
        if self.samples < 8 or self.iterations < 1:
            raise ValueError(f"need samples >= 8 and iterations >= 1, got {self.samples} and {self.iterations}")
        if self.body_amplitude_rad < 0:
            raise ValueError(f"body_amplitude_rad must be >= 0, got {self.body_amplitude_rad}")
        if not 0.0 < self.min_std <= self.init_std:
            raise ValueError(f"need 0 < min_std <= init_std, got {self.min_std} and {self.init_std}")
        if not 0.0 < self.elite_fraction <= 0.5:
            raise ValueError(f"elite_fraction must be in (0, 0.5], got {self.elite_fraction}")
        if min(self.windup_s, self.swing_s) <= 0 or min(self.max_delay_s, self.settle_s) < 0:
            raise ValueError("windup_s and swing_s must be > 0, max_delay_s and settle_s >= 0")


@dataclass
class CapacityResult:
    robot: str
    joints: str
    best_distance_m: float
    """The farthest ground distance a release during the best swing would reach (m)."""
    speed_at_best_mps: float
    """The ball's speed at that instant (m/s)."""
    max_speed_mps: float
    """The fastest the ball moved in the hand in any swing, robot upright (m/s)."""
    best_per_iteration_m: list[float]
    samples: int
    iterations: int
    minutes: float
    actuator_model: str = ""
    """The actuator model probed."""
    home_targets: str = ""
    """How the probed robot held its home pose (``pose`` | ``standing``)."""
    best_swing: dict[str, list[Any]] = field(default_factory=dict)
    """The best swing: wind-up and swing targets (rad) and delays (s) per probed joint."""
    config: dict[str, Any] = field(default_factory=dict)
    """The :class:`CapacityCfg` it was found with."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def _perturbed(self) -> str:
        """``, friction_scale 0.4`` for each physics field the probed robot departs in, or nothing."""
        variation = self.config.get("robot_variation", {})
        changed = [
            f"{name} {':'.join(f'{float(x):g}' for x in dict.fromkeys(variation[name]))}"
            for name in PHYSICS_CFG_FIELDS
            if name in variation and tuple(variation[name]) != tuple(getattr(RobotVariationCfg(), name))
        ]
        return "".join(f", {c}" for c in changed)

    def summary(self) -> str:
        return (
            f"{self.robot} ({self.joints} joints, {self.actuator_model} actuators{self._perturbed()}): an open-loop "
            "full-effort swing reaches "
            f"{self.best_distance_m:.2f} m on the ground (ball at {self.speed_at_best_mps:.2f} m/s; fastest "
            f"{self.max_speed_mps:.2f} m/s) — {self.samples} × {self.iterations} CEM swings, {self.minutes:.1f} min"
        )


def probed_joints(spec: RobotSpec, joints: str) -> list[int]:
    """Actuator indices the swing drives: the throwing arm, or every body and arm joint."""
    names = spec.throwing_arm_joints if joints == "arm" else spec.body_joints + spec.arm_joints
    return [spec.actuated_joints.index(j) for j in names]


class _Swinger:
    """Simulates a batch of parameterised swings and scores them."""

    def __init__(self, cfg: CapacityCfg, spec: RobotSpec | None = None):
        self.cfg = cfg
        self.spec = spec or get_robot_spec(cfg.robot, cfg.actuator_model, cfg.home_targets)
        self.idx = probed_joints(self.spec, cfg.joints)
        self.sim = make_simulator("mujoco_cpu", self.spec, cfg.samples)
        if not physics_is_nominal(cfg.robot_variation):
            drawn = draw(cfg.robot_variation, cfg.samples, self.sim.num_actuators, self.sim.physics_dt_s, cfg.seed)
            self.sim.set_physics(torch.arange(cfg.samples), drawn.physics)
        limits = self.sim.joint_pos_limits[self.idx].to(torch.float64)
        self.lo, self.hi = limits[:, 0], limits[:, 1]
        self.home = self.sim.home_joint_pos.to(torch.float64)  # the PD targets that hold the robot up
        body = torch.tensor([self.spec.actuated_joints[j] in self.spec.body_joints for j in self.idx])
        self.amplitude = torch.where(body, torch.tensor(cfg.body_amplitude_rad, dtype=torch.float64), self.hi - self.lo)
        self.control_dt_s = self.sim.physics_dt_s * CONTROL_DECIMATION

    def decode(self, p: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(n, 3k) parameters in [0, 1] → wind-up (rad), swing (rad), delay (s), each (n, k).

        A pose parameter 0.5 is the home pose; 0 and 1 are home ∓ the joint's amplitude (an arm
        joint's whole range, a body joint's ``body_amplitude_rad``), clipped to the joint's limits,
        so the search starts from standing still (mean 0.5).
        """
        k = len(self.idx)
        home = self.home[self.idx]

        def pose(x: torch.Tensor) -> torch.Tensor:
            return torch.minimum(torch.maximum(home + (2.0 * x - 1.0) * self.amplitude, self.lo), self.hi)

        return pose(p[:, :k]), pose(p[:, k : 2 * k]), self.cfg.max_delay_s * p[:, 2 * k :]

    def score(self, p: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """(best ground distance (m), best ball speed (m/s)) of each swing, robot upright, ball held."""
        n = p.shape[0]
        windup, swing, delay = self.decode(p)
        sim = self.sim
        sim.reset(torch.arange(n))
        origin_xy = sim.state.base_pos_w[:, :2].to(torch.float64).clone()
        targets = self.home.repeat(n, 1)
        targets[:, self.idx] = windup
        sim.set_joint_targets(targets)
        upright = torch.ones(n, dtype=torch.bool)

        def standing(diverged: torch.Tensor) -> torch.Tensor:
            # The env's fall test: no non-foot link on the floor and the base within the robot's
            # height range (a robot the swing has thrown off the floor is not standing).
            s = sim.state
            return ~fallen(s.nonfoot_contact, s.base_pos_w[:, 2], self.spec.base_height_range_m) & ~diverged

        for _ in range(round(self.cfg.windup_s / self.control_dt_s)):
            upright &= standing(sim.step(CONTROL_DECIMATION))
        best_m = torch.zeros(n, dtype=torch.float64)
        best_speed = torch.zeros(n, dtype=torch.float64)
        for step in range(round(self.cfg.swing_s / self.control_dt_s)):
            targets[:, self.idx] = torch.where(step * self.control_dt_s >= delay, swing, windup)
            sim.set_joint_targets(targets)
            diverged = sim.step(CONTROL_DECIMATION)
            s = sim.state
            upright &= standing(diverged) & (s.ball_held > 0.5)
            pos, vel = s.ball_pos_w.to(torch.float64), s.ball_lin_vel_w.to(torch.float64)
            dist = torch.nan_to_num(ballistics.landing_distance(pos, vel, origin_xy), nan=0.0)
            speed = torch.nan_to_num(vel.norm(dim=-1), nan=0.0)
            best_m = torch.where(upright, torch.maximum(best_m, dist), best_m)
            best_speed = torch.where(upright, torch.maximum(best_speed, speed), best_speed)
        for _ in range(round(self.cfg.settle_s / self.control_dt_s)):
            upright &= standing(sim.step(CONTROL_DECIMATION))
        return torch.where(upright, best_m, 0.0), torch.where(upright, best_speed, 0.0)


def probe(cfg: CapacityCfg, *, spec: RobotSpec | None = None, out: TextIO | None = None) -> CapacityResult:
    """Search the farthest open-loop swing with CEM; ``spec`` overrides the registered robot
    (e.g. a variant with other motors); ``out`` gets one progress line per iteration."""
    t0 = time.perf_counter()
    swinger = _Swinger(cfg, spec)
    dim = 3 * len(swinger.idx)
    gen = torch.Generator().manual_seed(cfg.seed)
    mean = torch.full((dim,), 0.5, dtype=torch.float64)
    std = torch.full((dim,), cfg.init_std, dtype=torch.float64)
    n_elite = max(2, math.ceil(cfg.elite_fraction * cfg.samples))
    best = (-1.0, 0.0, None)  # (distance, speed, parameters)
    max_speed = 0.0
    history: list[float] = []
    for it in range(cfg.iterations):
        p = (mean + std * torch.randn(cfg.samples, dim, generator=gen, dtype=torch.float64)).clamp(0.0, 1.0)
        if best[2] is not None:
            p[0] = best[2]  # the best swing so far is kept in the population (elitism)
        dist, speed = swinger.score(p)
        elite = dist.argsort(descending=True)[:n_elite]
        mean = p[elite].mean(dim=0)
        std = p[elite].std(dim=0).clamp(min=cfg.min_std)
        i = int(elite[0])
        if float(dist[i]) > best[0]:
            best = (float(dist[i]), float(speed[i]), p[i].clone())
        max_speed = max(max_speed, float(speed.max()))
        history.append(best[0])
        if out is not None:
            print(
                f"capacity {cfg.robot} ({cfg.joints}) it {it + 1:3d}/{cfg.iterations} | best {best[0]:6.2f} m "
                f"(ball {best[1]:5.2f} m/s) | elite mean {float(dist[elite].mean()):6.2f} m | "
                f"{time.perf_counter() - t0:5.0f} s",
                file=out,
                flush=True,
            )
    windup, swing, delay = swinger.decode(best[2].unsqueeze(0))
    names = [swinger.spec.actuated_joints[j] for j in swinger.idx]
    return CapacityResult(
        robot=cfg.robot,
        joints=cfg.joints,
        best_distance_m=best[0],
        speed_at_best_mps=best[1],
        max_speed_mps=max_speed,
        best_per_iteration_m=history,
        samples=cfg.samples,
        iterations=cfg.iterations,
        minutes=(time.perf_counter() - t0) / 60,
        actuator_model=swinger.spec.actuator_model,
        home_targets=swinger.spec.home_targets,
        best_swing={
            "joints": names,
            "windup_rad": windup[0].tolist(),
            "swing_rad": swing[0].tolist(),
            "delay_s": delay[0].tolist(),
        },
        config=dataclasses.asdict(cfg),
    )
