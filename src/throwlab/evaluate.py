"""Evaluation of a policy on held-out targets: one episode per env.

Actions are the policy's mean by default, or sampled from its Gaussian (the paper measured
stability that way). Every throw's E is reported twice: as the reward predicts it (projectile
equations once the ball is 25 cm from the hand) and along the simulated flight (the closest
approach of the ball's path to the target until it lands).
"""

from __future__ import annotations

import dataclasses
import math

import torch

from throwlab import ballistics

# The statistics, re-exported: callers take the records and results from here with the runs.
from throwlab.evaluate_stats import (  # noqa: F401
    _JOINT_MARGIN_RAD,
    FAILURE_REASONS,
    EpisodeMotion,
    EpisodeRecords,
    EvalResult,
    summarize_episodes,
)
from throwlab.policies import Policy
from throwlab.tasks.throw import ThrowEnv, ThrowEnvCfg
from throwlab.tasks.throw.cfg import RobotVariationCfg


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
    timing = base.timing
    if release_delay_jitter_s is not None:
        timing = dataclasses.replace(timing, release_delay_jitter_s=release_delay_jitter_s)
    if release_delay_s is not None:
        timing = dataclasses.replace(timing, release_delay_s=release_delay_s, release_delay_jitter_s=0.0)
    cfg: ThrowEnvCfg = dataclasses.replace(
        base,
        num_envs=num_episodes,
        seed=seed,
        domain_randomization=dataclasses.replace(base.domain_randomization, enabled=domain_randomization),
        timing=timing,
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
        release_delay_s=env.timing.release_delay_s,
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
