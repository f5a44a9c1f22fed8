"""Evaluation of a policy on held-out targets: one episode per env.

Actions are the policy's mean by default, or sampled from its Gaussian (the paper measured
stability that way). Every throw's E is reported twice: as the reward predicts it (projectile
equations once the ball is 25 cm from the hand) and along the simulated flight (the closest
approach of the ball's path to the target until it lands).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import torch

from throwlab import ballistics
from throwlab.deploy import SafetyCfg
from throwlab.policies import Policy
from throwlab.tasks.throw import ThrowEnv, ThrowEnvCfg
from throwlab.tasks.throw.cfg import RobotVariationCfg

_JOINT_MARGIN_RAD = SafetyCfg().joint_limit_margin_rad
"""The deploy runtime's joint-range margin, against which evaluation counts overshoots."""

FAILURE_REASONS = (
    "fell_before_release",
    "fell_after_release",
    "joint_range",
    "no_release",
    "released_not_scored",
    "time_limit",
    "diverged",
)


DISTANCE_BINS = 5
"""Equal-width target-distance bins of :attr:`EvalResult.by_distance`."""

DIRECTION_BINS = 8
"""Equal-width bins of the target's azimuth φ (45° each, from straight ahead, counter-clockwise)
of :attr:`EvalResult.by_direction`."""


def _bin_rows(rec: EpisodeRecords, index: torch.Tensor, n_bins: int) -> list[dict[str, float]]:
    """Per bin of ``index`` (N,): episodes, mean E, mean miss along and across the throw, mean
    release speed (NaN where nothing was thrown)."""
    rows = []
    for k in range(n_bins):
        sel = index == k
        miss = rec.miss_m[sel] if rec.miss_m is not None else None
        rows.append(
            {
                "episodes": int(sel.sum()),
                "mean_throw_error_m": _stats(rec.throw_error_m[sel])[0],
                "mean_miss_long_m": _stats(miss[:, 0])[0] if miss is not None else math.nan,
                "mean_miss_left_m": _stats(miss[:, 1])[0] if miss is not None else math.nan,
                "mean_release_speed_mps": _stats(rec.release_speed_mps[sel])[0],
            }
        )
    return rows


def _by_distance(rec: EpisodeRecords) -> tuple[dict[str, float], ...]:
    """Per bin of the target distance r (the last bin closed): episodes, mean E, mean miss along
    and across the throw, mean release speed."""
    lo, hi = rec.target_r_range_m
    if not hi > lo:
        return ()
    r = rec.command[:, 2].double()
    edges = torch.linspace(lo, hi, DISTANCE_BINS + 1, dtype=torch.float64)
    index = torch.clamp(torch.bucketize(r, edges, right=True) - 1, 0, DISTANCE_BINS - 1)
    rows = _bin_rows(rec, index, DISTANCE_BINS)
    return tuple({"r_low_m": float(edges[k]), "r_high_m": float(edges[k + 1]), **row} for k, row in enumerate(rows))


def _by_direction(rec: EpisodeRecords) -> tuple[dict[str, float], ...]:
    """Per 45° bin of the target's azimuth φ: episodes, mean E, mean miss along and across the
    throw (a bias that changes sign with the side is an aim the policy has not learnt), mean
    release speed. None where every target has one azimuth (the distance task)."""
    phi = torch.remainder(rec.command[:, 1].double(), 2 * math.pi)
    if not float(phi.max() - phi.min()) > 1e-6:
        return ()
    width = 2 * math.pi / DIRECTION_BINS
    index = torch.clamp((phi / width).floor().long(), 0, DIRECTION_BINS - 1)
    rows = _bin_rows(rec, index, DIRECTION_BINS)
    return tuple(
        {"phi_low_deg": math.degrees(k * width), "phi_high_deg": math.degrees((k + 1) * width), **row}
        for k, row in enumerate(rows)
    )


def _stats(values: torch.Tensor) -> tuple[float, float, float]:
    """(mean, std, median) of the finite entries; NaN where there are none (std: fewer than 2)."""
    v = values[~torch.isnan(values)].double()
    if v.numel() == 0:
        return math.nan, math.nan, math.nan
    return float(v.mean()), float(v.std()) if v.numel() > 1 else math.nan, float(v.median())


@dataclasses.dataclass(frozen=True)
class EvalResult:
    episodes: int
    throws: int
    mean_throw_error_m: float
    """E as the reward predicts it (projectile equations once the ball is 25 cm from the hand)."""
    std_throw_error_m: float
    median_throw_error_m: float
    stability_rate: float
    """Share of episodes with r_stab = 1 (thrown, waited, did not fall)."""
    fall_rate: float
    mean_release_speed_mps: float
    target_r_range_m: tuple[float, float]
    stability_wait_s: float
    domain_randomization: bool
    seed: int
    sample_actions: bool = False
    """Actions sampled from the policy's Gaussian (the paper's stability protocol) or its mean."""
    mean_simulated_error_m: float = math.nan
    """E measured along the simulated flight (closest approach of the ball's path to the target)."""
    std_simulated_error_m: float = math.nan
    median_simulated_error_m: float = math.nan
    mean_abs_predicted_minus_simulated_m: float = math.nan
    max_abs_predicted_minus_simulated_m: float = math.nan
    flights_truncated: int = 0
    """Throws whose episode ended before the ball landed (their flight completed in closed form)."""
    failures: dict[str, int] = dataclasses.field(default_factory=dict)
    """Unstable episodes by reason (:data:`FAILURE_REASONS`)."""
    accuracy: float = math.nan
    """Mean r_throw = 1 − min(E/r, 1) per episode (0 where not thrown): the curriculum's and the
    tuning objective's accuracy."""
    std_release_speed_mps: float = math.nan
    mean_miss_long_m: float = math.nan
    """Where the drag-free flight passes closest to the target, along the throw (positive: beyond
    the target; see :func:`throwlab.ballistics.miss_components`): the mean is the bias, the std the
    spread."""
    std_miss_long_m: float = math.nan
    mean_miss_left_m: float = math.nan
    """The same, across the throw (positive: to the left)."""
    std_miss_left_m: float = math.nan
    mean_release_command_s: float = math.nan
    """When the policy commanded the release (s after the episode's start; the ball leaves
    ``release_delay_s`` later): a throw's wind-up time, over the episodes that commanded one."""
    median_release_command_s: float = math.nan
    by_distance: tuple[dict[str, float], ...] = ()
    """E by target distance: the range split into :data:`DISTANCE_BINS` equal bins (none for a
    single distance), each ``{r_low_m, r_high_m, episodes, mean_throw_error_m, mean_miss_long_m,
    mean_miss_left_m, mean_release_speed_mps}`` (NaN where nothing was thrown)."""
    by_direction: tuple[dict[str, float], ...] = ()
    """E by the target's azimuth φ in :data:`DIRECTION_BINS` bins (none where every target has
    one azimuth), each ``{phi_low_deg, phi_high_deg, episodes, mean_throw_error_m,
    mean_miss_long_m, mean_miss_left_m, mean_release_speed_mps}``."""
    actuator_model: str = ""
    """The actuator model simulated (the policy's own unless overridden, see
    :func:`throwlab.policies.on_actuator_model`)."""
    home_targets: str = ""
    """How the robot held its home pose (the policy's: ``pose`` | ``standing``)."""
    release_delay_s: float = math.nan
    """The hand's opening delay (s) simulated: the ball left the hand this long after the release
    command (the policy's own unless overridden)."""
    release_delay_jitter_s: float = 0.0
    """The randomisation's offset of that delay per episode, ± whole control steps (s; the
    policy's own with randomisation on, 0 with ``release_delay_s`` given)."""
    max_joint_overshoot_rad: float = math.nan
    """The furthest (rad) any body or arm joint went beyond its range, over all episodes (MuJoCo's
    joint limits are soft; a real arm meets its end stop)."""
    thrown_rate: float = math.nan
    """Share of the targets thrown at (a throw scored)."""
    mean_target_error_m: float = math.nan
    """E over every target: a thrown target's E as predicted, a target not thrown counted as a
    miss by the ball's distance from it when its episode ended (:attr:`EpisodeRecords.unthrown_miss_m`);
    ``mean_throw_error_m`` averages the throws alone. Episodes that never ended (diverged) count in neither."""
    std_target_error_m: float = math.nan
    joint_overshoot_rate: float = math.nan
    """Share of episodes in which a body or arm joint went further beyond its range than the deploy
    runtime's margin (``SafetyCfg.joint_limit_margin_rad``): on a robot the runtime would have
    held the home pose there."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def _delay_text(self) -> str:
        if not math.isfinite(self.release_delay_s):
            return ""
        jitter = f" ± {self.release_delay_jitter_s:g}" if self.release_delay_jitter_s else ""
        return f", hand opens {self.release_delay_s:g}{jitter} s after the command"

    def _every_target_text(self) -> str:
        if self.throws == self.episodes or not math.isfinite(self.mean_target_error_m):
            return ""
        return f" (E over every target, a target not thrown a miss: {self.mean_target_error_m:.3f} m)"

    def report(self) -> str:
        return (
            f"{self.episodes} episodes (targets r in [{self.target_r_range_m[0]:g}, {self.target_r_range_m[1]:g}] m, "
            f"wait {self.stability_wait_s:g} s, DR {'on' if self.domain_randomization else 'off'}, "
            f"{'sampled' if self.sample_actions else 'mean'} actions, seed {self.seed}"
            f"{f', actuators {self.actuator_model}' if self.actuator_model else ''}"
            f"{self._delay_text()}): "
            f"throw error {self.mean_throw_error_m:.3f} ± {self.std_throw_error_m:.3f} m "
            f"(median {self.median_throw_error_m:.3f}; simulated flight {self.mean_simulated_error_m:.3f}), "
            f"stable {100 * self.stability_rate:.1f} %, fell {100 * self.fall_rate:.1f} %, {self.throws} thrown"
            f"{self._every_target_text()}, "
            f"release commanded {self.median_release_command_s:.2f} s after the start (median), "
            f"joints at most {self.max_joint_overshoot_rad:.3f} rad past their ranges "
            f"({100 * self.joint_overshoot_rate:.1f} % of episodes past the deploy runtime's "
            f"{_JOINT_MARGIN_RAD:g} rad)"
        )


@dataclasses.dataclass(frozen=True)
class EpisodeRecords:
    """Per-episode outcome of an evaluation, in env order."""

    command: torch.Tensor
    """(n, 3) (θ̃, φ rad, r m) of each episode's target."""
    throw_error_m: torch.Tensor
    """(n,) E (m) as the reward predicts it; NaN where the ball was never thrown."""
    release_speed_mps: torch.Tensor
    stable: torch.Tensor
    fell: torch.Tensor
    target_r_range_m: tuple[float, float]
    stability_wait_s: float
    simulated_error_m: torch.Tensor
    """(n,) E along the simulated flight (m); NaN where not thrown."""
    flight_truncated: torch.Tensor
    failure: list[str]
    """Per episode: "" if stable, else one of :data:`FAILURE_REASONS`."""
    miss_m: torch.Tensor | None = None
    """(n, 3) (long, left, up) (m) of the drag-free flight's closest approach to the target, from
    the ball's state when its flight began; NaN where not thrown."""
    release_command_s: torch.Tensor | None = None
    """(n,) when the release was commanded (s after the episode's start); NaN where never."""
    motion: EpisodeMotion | None = None
    """Every episode's motion, with ``record_motion``."""
    release_delay_s: float = math.nan
    """The hand's opening delay (s) the episodes ran with (the policy's own unless overridden)."""
    release_delay_jitter_s: float = 0.0
    """Its per-episode offset (± s, whole control steps) where the randomisation's jitter was on."""
    max_joint_overshoot_rad: torch.Tensor | None = None
    """(n,) the furthest (rad) a body or arm joint went beyond its range in each episode."""
    unthrown_miss_m: torch.Tensor | None = None
    """(n,) where the ball was never thrown, its distance (m) from the target when the episode
    ended (a target not thrown is a miss by that much); NaN where thrown."""


@dataclasses.dataclass(frozen=True)
class EpisodeMotion:
    """The simulated state of each episode at every control step: frame 0 after the reset, frame
    k after the k-th step; episode i has ``frames[i]`` frames (the step that ends an episode resets
    it and is not recorded). Frames past an episode's end repeat its last."""

    base_pos_w: torch.Tensor
    """(F, n, 3) base position (m, world)."""
    base_quat_w: torch.Tensor
    """(F, n, 4) base orientation (w, x, y, z)."""
    joint_pos: torch.Tensor
    """(F, n, J) actuated joint positions (rad), the robot spec's order."""
    ball_pos_w: torch.Tensor
    """(F, n, 3) ball position (m, world)."""
    released: torch.Tensor
    """(F, n) the ball has left the hand."""
    frames: torch.Tensor
    """(n,) frames of each episode."""
    target_pos_w: torch.Tensor
    """(n, 3) each episode's target (m, world)."""
    control_dt_s: float


@torch.inference_mode()
def displacement_distribution(
    policy: Policy, *, num_envs: int = 64, seed: int = 30_000, num_samples: int = 512
) -> torch.Tensor:
    """(num_samples,) quantiles of the true displacement E (m) over the policy's own episodes.

    A rollout of ``num_envs`` envs (domain randomisation on, the policy's final difficulty) for one
    time limit, envs restarting as their episodes end, so the samples span every phase of an
    episode as the training batch (whose envs are out of step) does. Evaluation, play and export
    draw the displacement observation's noise from these samples. Kept in ``policy.displacement_samples``.
    """
    if policy.displacement_samples is not None:
        return policy.displacement_samples
    cfg = dataclasses.replace(policy.env_cfg, num_envs=num_envs, seed=seed)
    env = ThrowEnv(cfg)
    env.set_difficulty(policy.difficulty)
    obs = env.reset()
    policy.reset()
    col = env.layouts["critic"].term("displacement_if_released").start
    values = []
    for _ in range(env.max_episode_length):
        values.append(obs["critic"][:, col].clone())
        obs, _, dones, _ = env.step(policy(obs))
        policy.reset(dones)
    samples = torch.quantile(torch.cat(values).double(), torch.linspace(0, 1, num_samples, dtype=torch.float64))
    policy.displacement_samples = samples.float()
    return policy.displacement_samples


@torch.inference_mode()
def evaluate_episodes(
    policy: Policy,
    *,
    num_episodes: int = 1000,
    seed: int = 10_000,
    domain_randomization: bool = True,
    target_r_range_m: tuple[float, float] | None = None,
    stability_wait_s: float | None = None,
    sample_actions: bool = False,
    commands: torch.Tensor | None = None,
    payload_kg: float = 0.0,
    record_motion: bool = False,
    release_delay_s: float | None = None,
    robot_variation: RobotVariationCfg | None = None,
    release_delay_jitter_s: float | None = None,
) -> EpisodeRecords:
    """Run ``num_episodes`` envs for one episode each on targets the training never drew (own seed).

    Difficulty is the policy's final training difficulty unless overridden. Domain randomisation
    as in training by default. ``sample_actions`` draws actions from the policy's Gaussian with a
    generator seeded from ``seed`` (torch's global generator is restored afterwards).
    ``commands`` (num_episodes, 3) fixes every episode's target (θ̃, φ rad, r m) instead of drawing
    it; ``payload_kg`` adds a mass to the base (the humanoid's torso). ``record_motion`` keeps
    every episode's motion (:class:`EpisodeMotion`, ~100 bytes per episode and step) for replays.
    ``release_delay_s`` runs the hand with exactly this opening delay (a whole number of control
    steps; the randomisation's jitter of it off) instead of the policy's: how much the policy
    relies on its gripper's timing. ``robot_variation`` runs the episodes on a robot that departs
    from the model (:mod:`throwlab.robustness`); None: the model itself, whatever the policy was
    trained on. ``release_delay_jitter_s`` replaces the randomisation's jitter of the hand's delay.
    """
    if commands is not None:
        num_episodes = int(commands.shape[0])
    if num_episodes < 1:
        raise ValueError("num_episodes must be >= 1")
    base = policy.env_cfg
    dr = dataclasses.replace(base.domain_randomization, enabled=domain_randomization)
    if release_delay_jitter_s is not None:
        dr = dataclasses.replace(dr, release_delay_jitter_s=release_delay_jitter_s)
    if release_delay_s is not None:
        dr = dataclasses.replace(dr, release_delay_jitter_s=0.0)
    cfg: ThrowEnvCfg = dataclasses.replace(
        base,
        num_envs=num_episodes,
        seed=seed,
        domain_randomization=dr,
        release_delay_s=base.release_delay_s if release_delay_s is None else release_delay_s,
        robot_variation=robot_variation or RobotVariationCfg(),
    )
    env = ThrowEnv(cfg)
    knobs = policy.difficulty
    if target_r_range_m is not None:
        knobs = dataclasses.replace(knobs, target_r_range_m=tuple(target_r_range_m))
    if stability_wait_s is not None:
        knobs = dataclasses.replace(knobs, stability_wait_s=stability_wait_s)
    env.set_difficulty(knobs)
    if env.difficulty.privileged_noise_blend > 0:
        env.set_displacement_pool(displacement_distribution(policy))
    if payload_kg:
        env.add_payload(payload_kg)
    # Targets of the first episodes were drawn at construction, before the difficulty: redraw.
    obs = env.reset()
    if commands is not None:
        obs = env.set_commands(commands)
    policy.reset()
    command = env.state.command.clone()
    n = num_episodes
    active = torch.ones(n, dtype=torch.bool)
    error = torch.full((n,), math.nan)
    simulated = torch.full((n,), math.nan)
    speed = torch.full((n,), math.nan)
    stable = torch.zeros(n, dtype=torch.bool)
    fell = torch.zeros(n, dtype=torch.bool)
    truncated = torch.zeros(n, dtype=torch.bool)
    # Index into FAILURE_REASONS per episode; -1: stable (or not ended yet).
    reason = torch.full((n,), -1, dtype=torch.long)
    miss = torch.full((n, 3), math.nan)
    flight_seen = torch.zeros(n, dtype=torch.bool)
    release_cmd_s = torch.full((n,), math.nan)
    overshoot = torch.zeros(n)
    unthrown = torch.full((n,), math.nan)
    recorder = _MotionRecorder(env) if record_motion else None
    rng_state = torch.get_rng_state()
    if sample_actions:
        torch.manual_seed(seed)
    try:
        for _ in range(env.max_episode_length + 1):
            obs, _, dones, extras = env.step(policy.sample(obs) if sample_actions else policy(obs))
            policy.reset(dones)
            out = extras["outcomes"]
            # The release command is recorded before the env resets an ended episode's state
            # (the command precedes the episode's end by at least the release delay).
            commanded = active & torch.isnan(release_cmd_s) & (env.state.release_cmd_step >= 0)
            release_cmd_s = torch.where(
                commanded, env.state.release_cmd_step.to(release_cmd_s.dtype) * env.control_dt_s, release_cmd_s
            )
            first = out.ended & active
            thrown = first & out.thrown
            error = torch.where(thrown, out.throw_error_m, error)
            simulated = torch.where(thrown, out.simulated_error_m, simulated)
            speed = torch.where(thrown, out.release_speed_mps, speed)
            truncated |= thrown & out.flight_truncated
            stable |= first & out.stable
            fell |= first & out.fell
            overshoot = torch.where(first, out.max_joint_overshoot_rad, overshoot)
            unthrown = torch.where(first & ~out.thrown, out.ball_to_target_m, unthrown)
            reason = torch.where(first & ~out.stable, _failure_reason(out, env.cfg.max_joint_overshoot_rad), reason)
            # The step the flight begins (25 cm from the hand) the env's flight tracker holds the
            # ball's state there: the state the reward's projectile prediction starts from.
            began = env.state.in_flight & ~flight_seen & active
            if bool(began.any()):
                st = env.state
                start_pos, start_vel = st.flight_last_pos_w[began], st.flight_last_vel_w[began]
                target = st.target_pos_w[began]
                offset = ballistics.closest_offset(start_pos, start_vel, target)
                miss[began] = ballistics.miss_components(offset, start_pos, target).to(miss.dtype)
                flight_seen |= began
            active &= ~first
            if recorder is not None:
                recorder.add(active)
            if not bool(active.any()):
                break
    finally:
        torch.set_rng_state(rng_state)
    reason = torch.where(active, FAILURE_REASONS.index("diverged"), reason)
    failure = ["" if k < 0 else FAILURE_REASONS[k] for k in reason.tolist()]
    return EpisodeRecords(
        command=command,
        throw_error_m=error,
        release_speed_mps=speed,
        stable=stable,
        fell=fell,
        target_r_range_m=tuple(env.difficulty.target_r_range_m),
        stability_wait_s=env.difficulty.stability_wait_s,
        simulated_error_m=simulated,
        flight_truncated=truncated,
        failure=failure,
        miss_m=torch.where(torch.isnan(error)[:, None], math.nan, miss),
        release_command_s=release_cmd_s,
        motion=recorder.motion() if recorder is not None else None,
        release_delay_s=cfg.release_delay_s,
        release_delay_jitter_s=env.release_delay_jitter_steps * env.control_dt_s,
        max_joint_overshoot_rad=overshoot,
        unthrown_miss_m=unthrown,
    )


class _MotionRecorder:
    """Collects :class:`EpisodeMotion` frames: the first at construction (after the reset), then
    one per step for the episodes still running (ended ones keep their last frame)."""

    def __init__(self, env: ThrowEnv) -> None:
        self.env = env
        self.target_pos_w = env.state.target_pos_w.clone()
        self.frames = torch.ones(env.num_envs, dtype=torch.long)
        self.rows: list[tuple[torch.Tensor, ...]] = [self._snapshot()]

    def _snapshot(self) -> tuple[torch.Tensor, ...]:
        s = self.env.sim.state
        return (
            s.base_pos_w.float().clone(),
            s.base_quat_w.float().clone(),
            s.joint_pos.float().clone(),
            s.ball_pos_w.float().clone(),
            self.env.state.released.clone(),
        )

    def add(self, running: torch.Tensor) -> None:
        frame = self._snapshot()
        last = self.rows[-1]
        self.rows.append(
            tuple(torch.where(_expand(running, new), new, old) for new, old in zip(frame, last, strict=True))
        )
        self.frames += running.long()

    def motion(self) -> EpisodeMotion:
        base_pos, base_quat, joints, ball, released = (torch.stack(c) for c in zip(*self.rows, strict=True))
        used = int(self.frames.max())
        return EpisodeMotion(
            base_pos_w=base_pos[:used],
            base_quat_w=base_quat[:used],
            joint_pos=joints[:used],
            ball_pos_w=ball[:used],
            released=released[:used],
            frames=self.frames.clone(),
            target_pos_w=self.target_pos_w.float(),
            control_dt_s=float(self.env.control_dt_s),
        )


def _expand(mask: torch.Tensor, like: torch.Tensor) -> torch.Tensor:
    return mask.reshape(mask.shape + (1,) * (like.dim() - 1))


def _failure_reason(out, max_joint_overshoot_rad: float | None) -> torch.Tensor:
    """(N,) index into :data:`FAILURE_REASONS` of why each episode would not earn r_stab, in order:
    a body or arm joint past its range by more than the env's ``max_joint_overshoot_rad`` (which
    the env counts as a fall; None: no such limit), fell after / before the release, never
    commanded it, released but not scored, time limit."""
    code = {name: torch.tensor(FAILURE_REASONS.index(name)) for name in FAILURE_REASONS}
    not_fell = torch.where(
        ~out.release_commanded,
        code["no_release"],
        torch.where(~out.thrown, code["released_not_scored"], code["time_limit"]),
    )
    fell = torch.where(out.released, code["fell_after_release"], code["fell_before_release"])
    if max_joint_overshoot_rad is not None:
        fell = torch.where(out.max_joint_overshoot_rad > max_joint_overshoot_rad, code["joint_range"], fell)
    return torch.where(out.fell, fell, not_fell)


def evaluate_policy(
    policy: Policy,
    *,
    num_episodes: int = 1000,
    seed: int = 10_000,
    domain_randomization: bool = True,
    target_r_range_m: tuple[float, float] | None = None,
    stability_wait_s: float | None = None,
    sample_actions: bool = False,
    commands: torch.Tensor | None = None,
    payload_kg: float = 0.0,
    release_delay_s: float | None = None,
    robot_variation: RobotVariationCfg | None = None,
    release_delay_jitter_s: float | None = None,
) -> EvalResult:
    """Summary of :func:`evaluate_episodes`: a throw that never happens counts as unstable and has no error."""
    rec = evaluate_episodes(
        policy,
        num_episodes=num_episodes,
        seed=seed,
        domain_randomization=domain_randomization,
        target_r_range_m=target_r_range_m,
        stability_wait_s=stability_wait_s,
        sample_actions=sample_actions,
        commands=commands,
        payload_kg=payload_kg,
        release_delay_s=release_delay_s,
        robot_variation=robot_variation,
        release_delay_jitter_s=release_delay_jitter_s,
    )
    return summarize_episodes(
        rec,
        domain_randomization=domain_randomization,
        seed=seed,
        sample_actions=sample_actions,
        actuator_model=policy.env_cfg.resolved_actuator_model,
        home_targets=policy.env_cfg.robot_spec.home_targets,
    )


def summarize_episodes(
    rec: EpisodeRecords,
    *,
    domain_randomization: bool,
    seed: int,
    sample_actions: bool,
    actuator_model: str,
    home_targets: str = "",
) -> EvalResult:
    """:class:`EvalResult` of one evaluation's episodes (the arguments as :func:`evaluate_episodes` ran)."""
    num_episodes = int(rec.command.shape[0])
    thrown = ~torch.isnan(rec.throw_error_m)
    mean, std, median = _stats(rec.throw_error_m)
    sim_mean, sim_std, sim_median = _stats(rec.simulated_error_m)
    diff = (rec.throw_error_m - rec.simulated_error_m).abs()[thrown]
    failures = {reason: rec.failure.count(reason) for reason in FAILURE_REASONS if reason in rec.failure}
    r_throw = torch.where(thrown, 1.0 - torch.clamp(rec.throw_error_m / rec.command[:, 2], max=1.0), 0.0)
    long, left = (_stats(rec.miss_m[:, k]) for k in (0, 1))
    release_cmd = _stats(rec.release_command_s)
    overshoot = rec.max_joint_overshoot_rad
    every_target = (
        rec.throw_error_m
        if rec.unthrown_miss_m is None
        else torch.where(thrown, rec.throw_error_m, rec.unthrown_miss_m)
    )
    target_mean, target_std, _ = _stats(every_target)
    return EvalResult(
        episodes=num_episodes,
        throws=int(thrown.sum()),
        mean_throw_error_m=mean,
        std_throw_error_m=std,
        median_throw_error_m=median,
        stability_rate=float(rec.stable.float().mean()),
        fall_rate=float(rec.fell.float().mean()),
        mean_release_speed_mps=_stats(rec.release_speed_mps)[0],
        target_r_range_m=rec.target_r_range_m,
        stability_wait_s=rec.stability_wait_s,
        domain_randomization=domain_randomization,
        seed=seed,
        sample_actions=sample_actions,
        mean_simulated_error_m=sim_mean,
        std_simulated_error_m=sim_std,
        median_simulated_error_m=sim_median,
        mean_abs_predicted_minus_simulated_m=float(diff.double().mean()) if diff.numel() else math.nan,
        max_abs_predicted_minus_simulated_m=float(diff.max()) if diff.numel() else math.nan,
        flights_truncated=int(rec.flight_truncated.sum()),
        failures=failures,
        accuracy=float(r_throw.double().mean()),
        std_release_speed_mps=_stats(rec.release_speed_mps)[1],
        mean_release_command_s=release_cmd[0],
        median_release_command_s=release_cmd[2],
        by_distance=_by_distance(rec),
        by_direction=_by_direction(rec),
        mean_miss_long_m=long[0],
        std_miss_long_m=long[1],
        mean_miss_left_m=left[0],
        std_miss_left_m=left[1],
        actuator_model=actuator_model,
        home_targets=home_targets,
        release_delay_s=rec.release_delay_s,
        release_delay_jitter_s=rec.release_delay_jitter_s,
        max_joint_overshoot_rad=float(overshoot.max()) if overshoot is not None else math.nan,
        thrown_rate=float(thrown.float().mean()),
        mean_target_error_m=target_mean,
        std_target_error_m=target_std,
        joint_overshoot_rate=float((overshoot > _JOINT_MARGIN_RAD).float().mean())
        if overshoot is not None
        else math.nan,
    )
