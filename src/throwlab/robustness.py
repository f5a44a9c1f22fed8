"""The robustness benchmark: a policy's held-out E and stability on robots that are not its model.

A *perturbation* fixes fields of :class:`~throwlab.tasks.throw.cfg.RobotVariationCfg` (or the
hand's opening delay) to a value or a range: ``kp_scale=0.8``, ``obs_latency_s=0:0.04``.
:data:`STANDARD_SET` is the benchmark: each perturbation alone at the points it lists (its range's
ends, and the latencies between), then every one drawn at random per episode from its range at
once (the combined draw), each beside the nominal robot on the same held-out targets.
``docs/robustness.md`` says what each one changes and what the shipped policies survive.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import torch

from throwlab.config_check import short_repr
from throwlab.evaluate import EvalResult, evaluate_policy
from throwlab.policies import Policy
from throwlab.tasks.throw.cfg import VARIATION_RANGE_FIELDS, RobotVariationCfg

RELEASE_DELAY = "release_delay_s"
"""The perturbation of the hand's opening delay (s), a whole number of control steps; not a robot
variation field (the env's ``release_delay_s``)."""


@dataclass(frozen=True)
class StandardPerturbation:
    """One entry of the benchmark: a field, the points it is tried at alone, its combined-draw range."""

    name: str
    """A :class:`RobotVariationCfg` field, or :data:`RELEASE_DELAY`."""
    points: tuple[float, ...]
    """Values tried one at a time."""
    draw_range: tuple[float, float]
    """Range of the combined random draw."""
    what: str
    """What it models, for the table."""


STANDARD_SET: tuple[StandardPerturbation, ...] = (
    StandardPerturbation("obs_latency_s", (0.005, 0.01, 0.02, 0.04), (0.0, 0.04), "sensor latency (s)"),
    StandardPerturbation("action_latency_s", (0.02, 0.04), (0.0, 0.04), "actuation latency (s)"),
    StandardPerturbation("kp_scale", (0.8, 1.2), (0.8, 1.2), "PD position gains ×"),
    StandardPerturbation("kd_scale", (0.8, 1.2), (0.8, 1.2), "PD velocity gains ×"),
    StandardPerturbation("torque_scale", (0.8, 1.2), (0.8, 1.2), "torque limits ×"),
    StandardPerturbation("friction_scale", (0.4, 1.5), (0.4, 1.5), "floor and foot friction ×"),
    StandardPerturbation("link_mass_scale", (0.9, 1.1), (0.9, 1.1), "every link's mass ×"),
    StandardPerturbation("base_com_offset_m", (0.03,), (0.0, 0.03), "base CoM offset per axis (m)"),
    StandardPerturbation("imu_tilt_rad", (0.035,), (0.0, 0.035), "IMU misalignment (rad)"),
    StandardPerturbation("encoder_offset_rad", (0.02,), (0.0, 0.02), "joint encoder offsets (rad)"),
    StandardPerturbation("ball_mass_scale", (0.7, 1.3), (0.7, 1.3), "ball mass ×"),
    StandardPerturbation("ball_radius_scale", (0.9, 1.1), (0.9, 1.1), "ball radius ×"),
    StandardPerturbation(RELEASE_DELAY, (0.08, 0.12), (0.08, 0.12), "hand's opening delay (s)"),
)

SINGLE_LIMITS = (1.5, 0.95)
"""A single perturbation is survived when E ≤ 1.5 × nominal and ≥ 95 % of throws are stable."""
COMBINED_LIMITS = (2.0, 0.95)
"""The combined draw is survived when E ≤ 2 × nominal and ≥ 95 % are stable."""

PERTURBATION_NAMES = (*VARIATION_RANGE_FIELDS, RELEASE_DELAY)


@dataclass(frozen=True)
class Perturbation:
    """What one evaluation changes: the robot's variation and, where given, the hand's delay."""

    variation: RobotVariationCfg = dataclasses.field(default_factory=RobotVariationCfg)
    release_delay_s: float | None = None
    """Exactly this opening delay (s); None: the policy's own."""
    release_delay_jitter_s: float | None = None
    """A per-episode offset (± s, whole control steps) of the policy's delay; None: the policy's own."""

    def hand_delay_s(self, release_delay_s: float | None) -> float | None:
        """The hand's opening delay (s) to run: ``release_delay_s`` (a ``--release-delay-s``) or this
        perturbation's, which may not both be given; None: the policy's own."""
        if self.release_delay_s is None:
            return release_delay_s
        if release_delay_s is not None:
            raise ValueError(f"give the hand's delay once: --release-delay-s or --perturb {RELEASE_DELAY}=…")
        return self.release_delay_s

    def eval_kwargs(self) -> dict[str, Any]:
        """The arguments of :func:`~throwlab.evaluate.evaluate_episodes` that run it."""
        return {
            "robot_variation": self.variation,
            "release_delay_s": self.release_delay_s,
            "release_delay_jitter_s": self.release_delay_jitter_s,
        }


def parse_perturbations(specs: tuple[str, ...] | list[str]) -> Perturbation:
    """``NAME=VALUE`` or ``NAME=LOW:HIGH`` items (:data:`PERTURBATION_NAMES`) as one
    :class:`Perturbation`; a one-line error for an unknown name or a bad value."""
    fields: dict[str, tuple[float, float]] = {}
    delay = None
    for spec in specs:
        name, sep, value = str(spec).partition("=")
        name = name.strip()
        if not sep or name not in PERTURBATION_NAMES:
            raise ValueError(
                f"perturbation {short_repr(str(spec))}: give NAME=VALUE or NAME=LOW:HIGH with NAME one of: "
                f"{', '.join(PERTURBATION_NAMES)}"
            )
        if name in fields or (name == RELEASE_DELAY and delay is not None):
            raise ValueError(f"perturbation {name} is given twice")
        try:
            parts = [float(x) for x in value.split(":")]
        except ValueError:
            parts = []
        if len(parts) not in (1, 2) or not all(math.isfinite(p) for p in parts):
            raise ValueError(f"perturbation {name}: {short_repr(str(value))} is not a finite number or LOW:HIGH range")
        lo, hi = parts[0], parts[-1]
        if name == RELEASE_DELAY:
            if lo != hi:
                raise ValueError(f"perturbation {RELEASE_DELAY} takes one value (s), not a range")
            delay = lo
        else:
            fields[name] = (lo, hi)
    return Perturbation(variation=RobotVariationCfg(**fields), release_delay_s=delay)


def combined_perturbation() -> Perturbation:
    """Every entry of :data:`STANDARD_SET` drawn at random per episode from its range."""
    fields = {p.name: p.draw_range for p in STANDARD_SET if p.name != RELEASE_DELAY}
    (hand,) = (p for p in STANDARD_SET if p.name == RELEASE_DELAY)
    lo, hi = hand.draw_range
    return Perturbation(variation=RobotVariationCfg(**fields), release_delay_jitter_s=(hi - lo) / 2)


@dataclass(frozen=True)
class RobustnessRow:
    label: str
    """``nominal``, ``NAME=VALUE`` or ``combined``."""
    what: str
    result: EvalResult
    error_ratio: float
    """E / E on the nominal robot (the same targets)."""
    limits: tuple[float, float] | None
    """(E ratio, stability) it must meet to be survived; None for the nominal row."""

    @property
    def survived(self) -> bool | None:
        if self.limits is None:
            return None
        ratio, stable = self.limits
        return bool(self.error_ratio <= ratio and self.result.stability_rate >= stable)

    def to_dict(self) -> dict[str, Any]:
        return {
            "label": self.label,
            "what": self.what,
            "error_ratio": self.error_ratio,
            "limits": list(self.limits) if self.limits else None,
            "survived": self.survived,
            "result": self.result.to_dict(),
        }


def robustness_benchmark(
    policy: Policy,
    *,
    num_episodes: int = 200,
    seed: int = 10_000,
    target_r_range_m: tuple[float, float] | None = None,
    log=None,
) -> list[RobustnessRow]:
    """The nominal robot, each :data:`STANDARD_SET` point alone, then the combined draw: mean-action
    evaluations on the same held-out targets, randomisation as in training."""

    def run(perturbation: Perturbation) -> EvalResult:
        return evaluate_policy(
            policy,
            num_episodes=num_episodes,
            seed=seed,
            target_r_range_m=target_r_range_m,
            **perturbation.eval_kwargs(),
        )

    cases: list[tuple[str, str, Perturbation, tuple[float, float] | None]] = [
        ("nominal", "the model itself", Perturbation(), None)
    ]
    for entry in STANDARD_SET:
        for value in entry.points:
            cases.append(
                (f"{entry.name}={value:g}", entry.what, parse_perturbations([f"{entry.name}={value!r}"]), SINGLE_LIMITS)
            )
    cases.append(("combined", "every entry drawn per episode from its range", combined_perturbation(), COMBINED_LIMITS))
    rows: list[RobustnessRow] = []
    nominal_e = math.nan
    for k, (label, what, perturbation, limits) in enumerate(cases):
        result = run(perturbation)
        if limits is None:
            nominal_e = result.mean_throw_error_m
        ratio = result.mean_throw_error_m / nominal_e if nominal_e > 0 else math.nan
        row = RobustnessRow(label=label, what=what, result=result, error_ratio=ratio, limits=limits)
        rows.append(row)
        if log is not None:
            log(
                f"[{k + 1}/{len(cases)}] {label}: {_error_text(result, ratio)}, "
                f"stable {100 * result.stability_rate:.1f} %"
            )
    return rows


def robustness_markdown(policy_name: str, rows: list[RobustnessRow], command: str) -> str:
    """The benchmark's table."""
    first = rows[0].result
    single, combined = SINGLE_LIMITS, COMBINED_LIMITS
    lines = [
        f"# Robustness of `{policy_name}`",
        "",
        f"{first.episodes} held-out targets (seed {first.seed}), r in [{first.target_r_range_m[0]:g}, "
        f"{first.target_r_range_m[1]:g}] m, mean actions, the paper's randomisation on; each row changes the "
        f"robot as named (docs/robustness.md), the same targets every row. Survived: a single perturbation "
        f"E ≤ {single[0]:g}× nominal and ≥ {100 * single[1]:g} % stable; the combined draw E ≤ {combined[0]:g}× "
        f"and ≥ {100 * combined[1]:g} %. E averages the throws; E over every target counts a target not "
        f"thrown at as a miss by the ball's distance from it. Reproduce: `{command}`",
        "",
        "| perturbation | what | E (m) | E / nominal | stable | fell | thrown | E over every target (m) | survived |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        r = row.result
        mark = "–" if row.survived is None else ("yes" if row.survived else "**no**")
        error, ratio = (
            (f"{r.mean_throw_error_m:.3f} ± {r.std_throw_error_m:.3f}", f"{row.error_ratio:.2f}")
            if r.throws
            else ("– (nothing thrown)", "–")
        )
        every = f"{r.mean_target_error_m:.3f}" if r.mean_target_error_m == r.mean_target_error_m else "–"
        lines.append(
            f"| {row.label} | {row.what} | {error} | {ratio} | {100 * r.stability_rate:.1f} % | "
            f"{100 * r.fall_rate:.1f} % | {100 * r.thrown_rate:.1f} % | {every} | {mark} |"
        )
    judged = [r for r in rows if r.survived is not None]
    lines += ["", f"Survived {sum(bool(r.survived) for r in judged)} of {len(judged)}."]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class StanceResult:
    """Whether the robot model stands at all on a perturbed robot, with no policy."""

    robot: str
    perturb: tuple[str, ...]
    home_targets: str
    duration_s: float
    start_base_height_m: float
    end_base_height_m: float
    """Mean over envs of the base height after ``duration_s`` (m)."""
    fell_share: float
    """Share of envs that met the fall test (a non-foot link on the floor, base height out of range)."""

    def report(self) -> str:
        what = " ".join(self.perturb) or "nominal"
        return (
            f"{self.robot} holding its home pose with its {self.home_targets} targets ({what}): base {self.start_base_height_m:.3f} m -> "
            f"{self.end_base_height_m:.3f} m after {self.duration_s:g} s, fell in {100 * self.fell_share:.0f} % of envs"
        )


def stance_test(
    robot: str,
    perturb: tuple[str, ...] | list[str] = (),
    *,
    actuator_model: str | None = None,
    home_targets: str | None = None,
    num_envs: int = 16,
    duration_s: float = 3.0,
    seed: int = 0,
) -> StanceResult:
    """The robot holding its home targets (zero actions, the ball kept) for ``duration_s`` on the
    robot ``perturb`` describes, the paper's randomisation off: a perturbation the model cannot
    stand under with no policy is one no policy should be expected to survive easily. ``home_targets``:
    how the pose is held (``pose`` | ``standing``; None: the robot's default)."""
    from throwlab.tasks.throw import ThrowEnv, ThrowEnvCfg
    from throwlab.tasks.throw.cfg import DomainRandomizationCfg

    perturbation = parse_perturbations(perturb)
    if not (math.isfinite(duration_s) and 0 < duration_s <= 60):
        raise ValueError(f"the stance test's duration must be in (0, 60] s, got {duration_s}")
    cfg = ThrowEnvCfg(
        robot=robot,
        actuator_model=actuator_model,
        home_targets=home_targets,
        num_envs=num_envs,
        seed=seed,
        episode_length_s=duration_s + 1.0,
        terminate_on_fall=False,
        domain_randomization=DomainRandomizationCfg(enabled=False),
        robot_variation=perturbation.variation,
    )
    env = ThrowEnv(cfg)
    hold = torch.zeros(env.num_envs, env.num_actions)
    hold[:, -1] = -1.0
    start = float(env.sim.state.base_pos_w[:, 2].mean())
    for _ in range(int(round(duration_s / env.control_dt_s))):
        env.step(hold)
    return StanceResult(
        robot=robot,
        perturb=tuple(perturb),
        home_targets=env.robot.home_targets,
        duration_s=duration_s,
        start_base_height_m=start,
        end_base_height_m=float(env.sim.state.base_pos_w[:, 2].mean()),
        fell_share=float(env.state.fell.float().mean()),
    )


def _error_text(result, ratio: float) -> str:
    """A row's E for the progress line: 'E 0.214 m (1.00× nominal)', or that nothing was thrown."""
    if not result.throws:
        return "nothing thrown"
    return f"E {result.mean_throw_error_m:.3f} m ({ratio:.2f}× nominal)"
