"""``ThrowEnv``: the paper's throwing task (§III) as a batched rsl_rl ``VecEnv``.

One 50 Hz step:

1. Actions: relative joint targets around home, ``a · scale`` (body columns also times the
   curriculum's body-action scale), clipped to the joint ranges; the last action is the release,
   commanded when it exceeds 1 (from ``min_release_time_s`` after the start, default at once).
   250 ms after the ball left the hand every action is zeroed, so the targets return to home. The
   hand's fingers open when the release is commanded.
2. The ball leaves the hand exactly ``release_delay_s`` (100 ms) after the command, offset per
   episode by whole control steps when the randomisation is on and ``release_delay_jitter_s`` is set: the
   hold constraint is switched off before the physics steps of the control step that begins then.
3. Physics: ``decimation`` steps with the DC motors in the loop (the simulator).
4. Throw score: once the ball is 25 cm from the hand (or reaches the ground first), E is
   predicted with :func:`throwlab.ballistics.min_distance` and r_throw = 1 − min(E/r, 1) is paid
   once. In ``simulated`` mode the ball's simulated positions are followed instead (the minimum
   over the chords between control steps, whose sag is g·dt²/8 = 0.5 mm) until it touches the
   ground; the final partial step, where the floor contact would bend the path, is the free
   parabola from the last airborne sample.
5. Falls (a non-foot link on the ground, base height out of range; where configured, a base tilt
   or a body or arm joint beyond its range past the deploy runtime's limits) terminate. The
   furthest any body or arm joint went beyond its range is recorded either way. An episode whose
   throw is scored and whose stability wait after release has passed ends with r_stab = 1 unless
   it fell; the time limit is reported in ``extras["time_outs"]``.
6. Envs that finished, fell, timed out or whose simulation diverged are reset; observations are
   those after the reset.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import torch
from rsl_rl.env import VecEnv
from tensordict import TensorDict

from throwlab import throw_protocol
from throwlab.curriculum import Difficulty
from throwlab.latency import release_hold_steps
from throwlab.obs_terms import (
    PRIVILEGED_TERMS,
    SWITCHES,
    TERMS,
    critic_terms,
    policy_terms,
    term_sizes,
)
from throwlab.robots.specs import check_actuator_model
from throwlab.sim import Simulator, make_simulator
from throwlab.targets import heading_rad, sample_distance_targets, sample_general_targets, target_position_w
from throwlab.tasks.throw import observations, randomization, variation
from throwlab.tasks.throw.cfg import ThrowEnvCfg
from throwlab.tasks.throw.outcomes import ThrowScoring
from throwlab.tasks.throw.rewards import (
    REWARD_TERMS,
    RewardInputs,
    base_roll_rad,
    base_tilt_rad,
    fallen,
    joint_overshoot_rad,
    stability_reward,
)
from throwlab.tasks.throw.sensing import RobotSignals, column_scales, scaled
from throwlab.tasks.throw.state import EpisodeStats, ThrowState


def _columns(ids: torch.Tensor) -> slice | torch.Tensor:
    """Column selector for ``ids``: a slice where they are consecutive (a view, where indexing
    with a tensor copies; both robots' joint groups are), the ids otherwise."""
    if ids.numel() > 0 and bool((ids.diff() == 1).all()):
        return slice(int(ids[0]), int(ids[-1]) + 1)
    return ids


class ThrowEnv(RobotSignals, ThrowScoring, VecEnv):
    """N throwing episodes of one robot, stepped together at 50 Hz (see the module docstring)."""

    def __init__(self, cfg: ThrowEnvCfg, sim: Simulator | None = None) -> None:
        self.cfg = cfg
        self.robot = cfg.robot_spec
        self.sim = (
            sim
            if sim is not None
            else make_simulator(
                cfg.sim_backend, self.robot, cfg.num_envs, num_threads=cfg.num_threads, device=cfg.sim_device
            )
        )
        if self.sim.num_envs != cfg.num_envs or self.sim.robot.name != cfg.robot:
            raise ValueError("the simulator's robot and number of envs must match the config")
        check_actuator_model(cfg.resolved_actuator_model, self.sim.robot.actuator_model, what="the env")
        self.num_envs = cfg.num_envs
        self.device = self.sim.device
        self.generator = torch.Generator(device="cpu").manual_seed(cfg.seed)

        # Timing, all in whole control steps.
        self.control_dt_s = cfg.control_dt_s
        decimation = cfg.control_dt_s / self.sim.physics_dt_s
        if abs(decimation - round(decimation)) > 1e-6:
            raise ValueError(
                f"control_dt_s ({cfg.control_dt_s} s) must be a multiple of the physics step ({self.sim.physics_dt_s} s)"
            )
        self.decimation = int(round(decimation))
        dr = cfg.domain_randomization
        self.max_episode_length = throw_protocol.steps_at_or_after(cfg.episode_length_s, cfg.control_dt_s)
        self.timing = timing = cfg.run_timing
        """The timing this env runs (its jitter only with the randomisation on): what an export records."""
        self.release_delay_steps = timing.release_delay_steps
        self.release_delay_jitter_steps = timing.release_delay_jitter_steps
        self.min_release_steps = timing.min_release_steps
        self.zero_actions_after_steps = timing.zero_actions_after_steps

        # Action map: one column per driven joint (body joints first in full mode), then release.
        spec = self.robot
        joints = list(spec.actuated_joints)
        driven = (spec.body_joints if cfg.body_mode == "full" else ()) + spec.arm_joints
        self.action_joint_names = driven
        self.action_joint_ids = torch.tensor([joints.index(j) for j in driven], dtype=torch.long)
        self.is_body_action = torch.tensor([j in spec.body_joints for j in driven])
        self.action_scale_rad = torch.where(self.is_body_action, cfg.action_scale_body_rad, cfg.action_scale_arm_rad)
        self.action_scale_rad = self.action_scale_rad.to(torch.float64)
        self.hand_joint_ids = torch.tensor([joints.index(j) for j in spec.hand_joints], dtype=torch.long)
        self.num_actions = len(driven) + 1
        self.home_joint_pos = self.sim.home_joint_pos.to(torch.float64)
        self.joint_limits = self.sim.joint_pos_limits.to(torch.float64)
        # The joints whose range overshoot is measured: every actuated joint but the hand's.
        self.limited_joint_ids = torch.tensor([k for k, j in enumerate(joints) if j not in spec.hand_joints])
        self.limited_joint_limits = self.joint_limits[self.limited_joint_ids]
        self._driven_cols, self._hand_cols, self._limited_cols = (
            _columns(ids) for ids in (self.action_joint_ids, self.hand_joint_ids, self.limited_joint_ids)
        )
        # Open hand: the fingers' lower limit.
        self.hand_open_pos = self.joint_limits[self.hand_joint_ids, 0]
        self.throwing_arm_mask = torch.tensor([j in spec.throwing_arm_joints for j in joints])
        self.height_range_m = cfg.base_height_range_m or spec.base_height_range_m
        self.weights = cfg.resolved_rewards
        # λ per step of each reward term; every-step terms (the roll) only where the config pays
        # them, times the control period where it scales them.
        step_scale = (cfg.control_dt_s if cfg.roll_reward_dt_scaled else 1.0) if cfg.roll_reward_every_step else 0.0
        self.reward_step_weights: dict[str, float] = {
            t.name: getattr(self.weights, t.name) * (step_scale if t.paid == "every_step" else 1.0)
            for t in REWARD_TERMS
        }

        self.difficulty = Difficulty(
            target_r_range_m=tuple(cfg.target_r_range_m),
            body_action_scale=cfg.body_action_scale if cfg.body_mode == "full" else 0.0,
            stability_wait_s=cfg.stability_wait_s,
            privileged_noise_blend=cfg.privileged_noise_blend,
        )
        self.stats = EpisodeStats()
        self.report_final_observations = False
        """Also return, in steps where episodes end, ``extras["final_observations"]``: every env's
        observations before the ended ones are reset (what Gymnasium calls the final observation;
        off in training: it costs one more observation pass)."""
        self.divergences_total = 0
        num_joints = len(joints)
        self.state = ThrowState.zeros(self.num_envs, self.num_actions, num_joints, self.device)
        self._episode_reward_sums = torch.zeros(self.num_envs, len(REWARD_TERMS), device=self.device)
        """(N, K) each reward term's λ_k r_k summed over the running episode (logging only)."""
        # Both groups' layouts from the term table (throwlab.obs_terms): sizes from this robot,
        # the policy group's noise from the randomisation config.
        sizes = term_sizes(joints=num_joints, actions=self.num_actions, feet=len(spec.foot_geoms))
        switches = {flag: getattr(cfg, flag) for flag in SWITCHES}

        def rows(terms, noisy: bool) -> list[tuple[str, int, float, float, str]]:
            def noise(t) -> float:
                return getattr(dr, t.noise_field) if noisy and dr.enabled and t.noise_field else 0.0

            return [(t.name, sizes.get(t.dim, t.dim), t.scale, noise(t), t.unit) for t in terms]

        policy_spec = rows(policy_terms(switches), noisy=True)
        critic_spec = rows(critic_terms(switches), noisy=False)
        self.layouts = {
            "policy": observations.build_layout("policy", policy_spec),
            "critic": observations.build_layout("critic", critic_spec),
        }
        pol = self.layouts["policy"]
        self._critic_scale = column_scales(self.layouts["critic"].terms)
        """Each critic column's layout scale (the policy group's are its first): every term is
        observed as its value × its scale, as the deploy runtime builds it; None where all are 1."""
        # Observation noise: (column slice, half-width · scale) per noisy term, one draw per step.
        self._noise_terms = [(slice(t.start, t.stop), t.noise * t.scale) for t in pol.terms if t.noise > 0]
        self._noise_rng = randomization.NoiseSource(self.generator, self.device)
        self._displacement_column = pol.term("displacement_if_released").start if cfg.observe_displacement else None
        self._joint_history_cols = (
            tuple(slice(t.start, t.stop) for t in map(pol.term, ("joint_pos_rel", "joint_vel", "joint_history")))
            if cfg.observe_joint_history
            else None
        )
        """(joint_pos_rel, joint_vel, joint_history) policy columns where the joint history is observed
        (the critic's first columns are the policy's)."""
        self.displacement_pool: torch.Tensor | None = None
        critic = self.layouts["critic"]
        if [t.name for t in critic.terms[: len(pol.terms)]] != [t.name for t in pol.terms]:
            raise AssertionError("the critic group must start with the policy group's terms")
        # The robot's departures from its model (none by default), drawn once per env from their
        # own generator, so that every other draw is the same with and without them.
        self._num_joints = num_joints
        self.variation = variation.draw(cfg.robot_variation, self.num_envs, num_joints, self.sim.physics_dt_s, cfg.seed)
        self.variation_spread = 1.0
        """Where each env's robot lies between its model (0) and its draw (1): :meth:`set_variation_spread`."""
        self._base_mass_offset_kg = torch.zeros(self.num_envs, dtype=torch.float64)
        """(N,) the base mass randomisation's draw (kg), on top of the base's (varied) mass."""
        if dr.enabled and dr.base_mass_kg > 0:
            # Drawn once per env, as legged_gym and Isaac Lab's startup events do: the batch then
            # spans the distribution, and resets stay cheap (a mass change needs set_const).
            self._base_mass_offset_kg = randomization.base_masses(self.num_envs, 0.0, dr.base_mass_kg, self.generator)
        self._setup_latency(pol)  # sized for the full draw, whatever the spread later is
        self._apply_variation()
        self._reset_envs(torch.arange(self.num_envs))
        self._obs = self._compute_observations()

    def set_variation_spread(self, spread: float) -> None:
        """Put every env's robot ``spread`` ∈ [0, 1] of the way from its model to its draw
        (:func:`throwlab.tasks.throw.variation.draw`): 0 is the model, 1 the full draw of
        ``cfg.robot_variation``. Physics, latencies and sensor errors change at once, mid-episode (a
        step of a slowly growing spread is a small disturbance); the base keeps its randomised mass."""
        if spread == self.variation_spread:
            return
        self.variation = variation.draw(
            self.cfg.robot_variation,
            self.num_envs,
            self._num_joints,
            self.sim.physics_dt_s,
            self.cfg.seed,
            spread=spread,
        )
        self.variation_spread = float(spread)
        self._apply_variation()

    def _apply_variation(self) -> None:
        """Write ``self.variation`` into the simulator (physics, the base's mass) and the latency observation."""
        all_envs = torch.arange(self.num_envs)
        nominal_base_mass_kg = torch.full((self.num_envs,), self.sim.nominal_base_mass_kg, dtype=torch.float64)
        if not variation.physics_is_nominal(self.cfg.robot_variation):
            self.sim.set_physics(all_envs, self.variation.physics)
            nominal_base_mass_kg = nominal_base_mass_kg * self.variation.physics.link_mass_scale
        self.base_mass_kg = nominal_base_mass_kg + self._base_mass_offset_kg
        if bool((self._base_mass_offset_kg != 0).any()):
            self.sim.set_base_mass(all_envs, self.base_mass_kg)
        self._latency_s = (
            torch.stack((self.variation.obs_latency_steps, self.variation.action_latency_steps), dim=1)
            * self.sim.physics_dt_s
        ).to(self.device, torch.float32)
        """(N, 2) each env's sensor and actuation latency (s), as the ``latency`` term observes them."""
        self._robot_physics = observations.robot_physics(self.variation.physics).to(self.device)
        """(N, 9) each env's physics departures from its model, as the ``robot_physics`` term observes them."""
        v, d = self.variation, self.decimation
        compensate = self.cfg.compensate_latency
        lead = (v.obs_latency_steps + v.action_latency_steps).to(self.device, torch.float32)
        self._lead = lead / d if compensate else torch.zeros(self.num_envs, device=self.device)
        """(N,) a / Δ of the latency compensation: how far ahead each env's readings are extrapolated,
        in control periods (its sensor plus actuation latency); zero without compensation."""
        actuation_latency_s = v.action_latency_steps.to(torch.float64) * self.sim.physics_dt_s
        self._release_hold_steps = (
            release_hold_steps(actuation_latency_s, self.control_dt_s).to(self.device, torch.long)
            if compensate
            else torch.zeros(self.num_envs, dtype=torch.long, device=self.device)
        )
        """(N,) control steps the ball's leaving is held beyond the hand's delay
        (:func:`throwlab.latency.release_hold_steps` with compensation, else 0)."""

    # --- rsl_rl VecEnv ----------------------------------------------------------------------

    @property
    def episode_length_buf(self) -> torch.Tensor:
        return self.state.step

    @episode_length_buf.setter
    def episode_length_buf(self, value: torch.Tensor) -> None:
        # rsl_rl may randomise episode lengths at the start of training.
        self.state.step[:] = value.to(self.state.step)

    def get_observations(self) -> TensorDict:
        return self._obs

    @torch.inference_mode()
    def step(self, actions: torch.Tensor) -> tuple[TensorDict, torch.Tensor, torch.Tensor, dict]:
        """One 50 Hz step of every env (see the module docstring).

        Runs in ``torch.inference_mode`` (as rsl_rl's rollout does): the returned tensors are
        inference tensors, to be copied, not modified in place, outside that mode.
        """
        if actions.shape != (self.num_envs, self.num_actions):
            raise ValueError(f"actions must be ({self.num_envs}, {self.num_actions}), got {tuple(actions.shape)}")
        action = actions.detach().to(self.device, torch.float32)
        if not bool(torch.isfinite(action).all()):
            raise ValueError("the policy produced non-finite actions (NaN/Inf); the policy or its inputs are broken")
        st, sim = self.state, self.sim
        if self.cfg.compensate_latency:
            self._prev_reading = self._last_reading
        if self.cfg.observe_joint_history:
            st.joint_history[:] = torch.cat(
                (self._last_joints, st.joint_history[:, : -self._last_joints.shape[1]]), dim=1
            )

        # 1. Actions, zeroed 250 ms after the ball left the hand; the release command.
        zeroed = throw_protocol.actions_zeroed(st.released, st.step, st.release_step, self.zero_actions_after_steps)
        action = torch.where(zeroed[:, None], 0.0, action)
        if self.cfg.observe_action_history:
            st.action_history[:] = torch.cat((st.action, st.action_history[:, : -self.num_actions]), dim=1)
        st.action[:] = action
        commanded = throw_protocol.release_commanded(
            action[:, -1], self.timing.release_threshold, st.release_cmd_step, st.step, self.min_release_steps
        )
        st.release_cmd_step[:] = torch.where(commanded, st.step, st.release_cmd_step)

        # 2. The ball leaves the hand this episode's opening delay after the command (with latency
        # compensation, held until the arm's targets of the command's step have reached the drives).
        wait = st.release_delay_steps + self._release_hold_steps
        due = throw_protocol.ball_leaves(st.release_cmd_step, st.released, st.step, wait)
        if bool(due.any()):
            sim.release_ball(due.nonzero().squeeze(1))
            st.released |= due
            st.release_step[:] = torch.where(due, st.step, st.release_step)
            speed = torch.linalg.vector_norm(sim.state.ball_lin_vel_w, dim=1).to(torch.float32)
            st.release_speed_mps[:] = torch.where(due, speed, st.release_speed_mps)

        # 3. Joint targets and physics.
        targets = self._joint_targets(action, st.release_cmd_step >= 0)
        if self._latency:
            diverged = self._step_with_latency(targets).to(self.device)
        else:
            sim.set_joint_targets(targets)
            diverged = sim.step(self.decimation).to(self.device)
        st.step += 1

        # 4.-5. Throw score, falls, stability, reward.
        scored_now = self._score_throws() & ~diverged
        s = sim.state
        tilt = base_tilt_rad(s.base_quat_w) if self.cfg.max_base_tilt_rad is not None else None
        st.fell |= fallen(s.nonfoot_contact, s.base_pos_w[:, 2], self.height_range_m, tilt, self.cfg.max_base_tilt_rad)
        q = s.joint_pos[:, self._limited_cols]
        overshoot = joint_overshoot_rad(q, self.limited_joint_limits).to(torch.float32)
        st.max_joint_overshoot_rad[:] = torch.maximum(st.max_joint_overshoot_rad, overshoot)
        if self.cfg.max_joint_overshoot_rad is not None:
            st.fell |= overshoot > self.cfg.max_joint_overshoot_rad
        wait_steps = throw_protocol.steps_at_or_after(self.difficulty.stability_wait_s, self.control_dt_s)
        finished = st.throw_scored & (st.step - st.release_step >= wait_steps)
        terminated = finished | (st.fell & self.cfg.terminate_on_fall)
        cut = (st.cut_at_step > 0) & (st.step >= st.cut_at_step)
        timeout = ((st.step >= self.max_episode_length) | cut) & ~terminated
        reward = self._reward(
            RewardInputs(
                throw_error_m=st.throw_error_m,
                target_r_m=st.command[:, 2],
                scored_now=scored_now,
                episode_finished=finished,
                thrown=st.throw_scored,
                fell=st.fell,
                base_quat_w=s.base_quat_w,
            )
        )
        reward = torch.where(diverged, 0.0, reward)
        dones = terminated | timeout | diverged
        stable = stability_reward(finished, st.throw_scored, st.fell)

        log, outcomes = self._log(dones, diverged, timeout, stable, scored_now)
        extras = {"time_outs": timeout | diverged, "log": log, "outcomes": outcomes}

        # 6. Reset and observe.
        if bool(dones.any()):
            if self.report_final_observations:
                extras["final_observations"] = self._compute_observations()
            self._reset_envs(dones.nonzero().squeeze(1))
        self._obs = self._compute_observations()
        return self._obs, reward, dones.to(torch.long), extras

    def stagger_episodes(self, generator: torch.Generator) -> None:
        """Cut every env's current episode short: it times out at a step drawn uniformly from 1 to
        the episode length (later episodes run their full length), so that envs that started
        together end apart. rsl_rl's ``init_at_random_ep_len`` does this by moving the episode's
        clock, which here the policy observes and the throw's timing counts; this keeps the clock.

        For a run that starts at its final difficulty (a resume, a fine-tune, a distillation):
        where every env releases at the same step (a distance task, the release pinned at the
        minimum release time, no jitter in the hand's delay) every episode lasts the same number of
        steps, so envs reset together stay together, and each rollout then sees one phase of the
        throw in every env (a 35 m run resumed so went from 10 to 30 m off)."""
        n = self.num_envs
        cut = torch.randint(1, self.max_episode_length + 1, (n,), generator=generator)
        self.state.cut_at_step[:] = cut.to(self.state.cut_at_step)

    # --- curriculum interface ----------------------------------------------------------------

    def set_difficulty(self, difficulty: Difficulty | None = None, **changes: Any) -> None:
        """Set the curriculum's knobs: a whole :class:`~throwlab.curriculum.Difficulty`, and/or
        changes of single fields (``privileged_noise_blend=1.0``); validated by ``Difficulty``.
        They apply from the next reset (targets) or the next step."""
        try:
            d = dataclasses.replace(difficulty or self.difficulty, **changes)
        except TypeError as err:  # an unknown field
            raise ValueError(f"set_difficulty: {err}") from None
        if self.cfg.body_mode == "arm" and d.body_action_scale != 0:
            raise ValueError("arm-only mode has no body actions; body_action_scale stays 0")
        self.difficulty = d

    @torch.inference_mode()
    def reset(self, env_ids: torch.Tensor | None = None) -> TensorDict:
        """Start new episodes (all envs by default) at the current difficulty; returns the observations.

        Use after :meth:`set_difficulty` when the change must apply to episodes already running
        (targets are otherwise drawn at each env's next reset).
        """
        ids = torch.arange(self.num_envs) if env_ids is None else env_ids
        self._reset_envs(ids)
        self._obs = self._compute_observations()
        return self._obs

    def set_commands(self, command: torch.Tensor) -> TensorDict:
        """Give every env's current episode this target (N, 3) (θ̃, φ rad, r m); right after a reset.

        For evaluations on chosen targets (sweeps, heat maps). The target's world position follows
        from each env's base pose now, as at a reset; returns the new observations.
        """
        command = torch.as_tensor(command, dtype=torch.float32).reshape(self.num_envs, 3)
        theta, phi, r = command.unbind(-1)
        if not bool(((theta >= 0) & (theta <= 1) & (r > 0) & torch.isfinite(phi)).all()):
            raise ValueError("commands need 0 <= theta_tilde <= 1, finite phi and r > 0")
        if bool((self.state.step != 0).any()):
            raise ValueError("set_commands applies at the start of episodes (call reset() first)")
        st, s = self.state, self.sim.state
        st.command[:] = command
        st.command_obs[:] = observations.command_obs(command)
        st.target_pos_w[:] = target_position_w(s.base_pos_w.to(torch.float32), s.base_quat_w.to(torch.float32), command)
        st.command_yaw_rad[:] = heading_rad(s.base_quat_w.to(torch.float32))
        self._fresh[:] = True  # what the sensors read depends on the target (the displacement E)
        self._obs = self._compute_observations()
        return self._obs

    def add_payload(self, mass_kg: float) -> None:
        """Add a payload (kg) to every env's base body (the humanoid's torso), on top of its drawn mass."""
        if not (math.isfinite(mass_kg) and mass_kg >= 0):
            raise ValueError(f"payload must be a finite mass >= 0 kg, got {mass_kg}")
        self.sim.set_base_mass(torch.arange(self.num_envs), self.base_mass_kg + mass_kg)

    def set_displacement_pool(self, samples_m: torch.Tensor | None) -> None:
        """Draw the displacement observation's noise from these samples (1-D, m) instead of other envs.

        Training leaves it unset (the batch's envs are out of step, so other envs' values follow the
        value's distribution over an episode); evaluation and deployment set the policy's recorded
        distribution, because their envs start together.
        """
        if samples_m is None:
            self.displacement_pool = None
            return
        pool = torch.as_tensor(samples_m, dtype=torch.float32).reshape(-1)
        if pool.numel() == 0 or not bool(torch.isfinite(pool).all()):
            raise ValueError("the displacement pool must be a non-empty set of finite samples")
        self.displacement_pool = pool

    def rng_state(self) -> tuple:
        """(generator state, observation-noise state), for checkpoints."""
        return self.generator.get_state(), self._noise_rng.get_state()

    def set_rng_state(self, state: tuple) -> None:
        generator_state, noise_state = state
        self.generator.set_state(generator_state)
        self._noise_rng.set_state(noise_state)

    def pop_stats(self) -> EpisodeStats:
        """Episode statistics since the last call, and start new sums."""
        stats, self.stats = self.stats, EpisodeStats()
        return stats

    def privileged_observations(self) -> torch.Tensor:
        """(N, P) float32: the privileged terms (:data:`~throwlab.obs_terms.PRIVILEGED_TERMS`, in the
        table's order) × their scale, as a teacher (``observe_robot_physics``) observes them after its
        policy group's other terms; on an env that observes none, what a teacher of its robot would
        see beyond this env's policy group (distillation's ``teacher`` group). Noise-free, current."""
        values = self._term_values()
        return torch.cat([values[name]() * TERMS[name].scale for name in PRIVILEGED_TERMS], dim=1).to(torch.float32)

    def observation_layouts(self) -> dict[str, dict]:
        """Every group's layout (term name → slice, scale, noise, unit), JSON-ready."""
        return {name: layout.to_dict() for name, layout in self.layouts.items()}

    def action_scales_rad(self, body_action_scale: float | None = None) -> torch.Tensor:
        """(A − 1,) float64 rad per unit action of each driven joint: its action scale, the body's
        times the curriculum's body-action scale (``body_action_scale``; None: the env's current)."""
        body = self.difficulty.body_action_scale if body_action_scale is None else body_action_scale
        return torch.where(self.is_body_action, self.action_scale_rad * body, self.action_scale_rad)

    # --- internals --------------------------------------------------------------------------

    def _joint_targets(self, action: torch.Tensor, release_commanded: torch.Tensor) -> torch.Tensor:
        """(N, J) absolute targets (rad): :func:`throwlab.throw_protocol.joint_targets` of the scaled actions."""
        offsets = action[:, :-1].to(torch.float64) * self.action_scales_rad()
        return throw_protocol.joint_targets(
            self.home_joint_pos, self._driven_cols, offsets, self._hand_cols, self.hand_open_pos,
            release_commanded, self.joint_limits,
        )  # fmt: skip

    def _reward(self, inputs: RewardInputs) -> torch.Tensor:
        """r = Σ_k λ_k r_k (N,) over :data:`REWARD_TERMS` in order, terms of weight 0 skipped; each
        term's λ_k r_k is also summed over the episode (``Episode_Reward/<term>`` in the log)."""
        reward = torch.zeros(self.num_envs, device=self.device)
        for k, term in enumerate(REWARD_TERMS):
            weight = self.reward_step_weights[term.name]
            if weight != 0.0:
                paid = weight * term.value(inputs)
                self._episode_reward_sums[:, k] += paid
                reward = reward + paid
        return reward

    def _reset_envs(self, env_ids: torch.Tensor) -> None:
        n = int(env_ids.numel())
        cfg, g, dr = self.cfg, self.generator, self.cfg.domain_randomization
        r_range = self.difficulty.target_r_range_m
        if cfg.task == "distance":
            command = sample_distance_targets(n, r_range, generator=g)
        else:
            command = sample_general_targets(
                n, r_range, theta_tilde_range=cfg.theta_tilde_range, phi_range_rad=cfg.phi_range_rad, generator=g
            )
        offsets = None
        if dr.enabled:
            offsets = randomization.joint_init_offsets(
                n, self.throwing_arm_mask, dr.throwing_arm_init_rad, dr.other_joint_init_rad, g
            )
        self.sim.reset(env_ids, joint_pos_offset=offsets)
        self._fresh[env_ids] = True
        if self._action_latency:
            self._target_hist[:, env_ids] = self.home_joint_pos.to(self._target_hist.dtype)
        st = self.state
        st.clear(env_ids)
        self._episode_reward_sums[env_ids] = 0.0
        st.command[env_ids] = command.to(self.device)
        st.command_obs[env_ids] = observations.command_obs(st.command[env_ids])
        s = self.sim.state
        target = target_position_w(
            s.base_pos_w[env_ids].to(torch.float32), s.base_quat_w[env_ids].to(torch.float32), command.to(self.device)
        )
        st.target_pos_w[env_ids] = target
        st.command_yaw_rad[env_ids] = heading_rad(s.base_quat_w[env_ids].to(torch.float32))
        delay = torch.full((n,), self.release_delay_steps, dtype=torch.long)
        if self.release_delay_jitter_steps:
            # Drawn last, and only when on, so that every other draw is the same with and without it.
            delay += randomization.release_delay_offsets(n, self.release_delay_jitter_steps, g)
        st.release_delay_steps[env_ids] = delay.to(self.device)

    def _term_values(self) -> dict:
        """Every observation term's value function (name → callable returning (N, dim)), in the
        term's unit, before its layout scale."""
        s, st = self.sim.state, self.state
        since_release = torch.where(st.released, (st.step - st.release_step) * self.control_dt_s, 0.0)
        knobs = torch.tensor([self.difficulty.body_action_scale, self.difficulty.stability_wait_s])
        return {
            "base_lin_vel_b": lambda: s.base_lin_vel_b,
            "command": lambda: st.command_obs,
            "joint_pos_rel": lambda: observations.joint_pos_rel(s.joint_pos, self.home_joint_pos),
            "joint_vel": lambda: s.joint_vel,
            "prev_action": lambda: st.action,
            "action_history": lambda: st.action_history,
            "joint_history": lambda: st.joint_history,
            "ball_released": lambda: st.released[:, None],
            "displacement_if_released": lambda: observations.displacement_if_released_m(
                s.ball_pos_w, s.ball_lin_vel_w, st.target_pos_w
            )[:, None],
            "base_roll": lambda: base_roll_rad(s.base_quat_w)[:, None],
            "foot_pitch_w": lambda: observations.foot_pitch_w_rad(s.foot_quat_w),
            "release_velocity_error": lambda: observations.release_velocity_error_c(
                s.ball_pos_w, s.ball_lin_vel_w, st.target_pos_w, st.command_yaw_rad, st.released
            ),
            "release_velocity_error_t": lambda: observations.release_velocity_error_t(
                s.ball_pos_w, s.ball_lin_vel_w, st.target_pos_w, st.command_yaw_rad, st.command[:, 1], st.released
            ),
            "release_delay": lambda: st.release_delay_steps[:, None] * self.control_dt_s,
            "latency": lambda: self._latency_s,
            "robot_physics": lambda: self._robot_physics,
            "base_height": lambda: s.base_pos_w[:, 2:3],
            "projected_gravity_b": lambda: observations.projected_gravity_b(s.base_quat_w),
            "base_ang_vel_b": lambda: s.base_ang_vel_b,
            "ball_pos_rel_hand_w": lambda: s.ball_pos_w - s.hand_pos_w,
            "ball_lin_vel_w": lambda: s.ball_lin_vel_w,
            "time_since_reset": lambda: st.step[:, None] * self.control_dt_s,
            "time_since_release": lambda: since_release[:, None],
            "body_action_scale": lambda: knobs[0:1].expand(self.num_envs, 1),
            "stability_wait": lambda: knobs[1:2].expand(self.num_envs, 1),
        }

    def _compute_observations(self) -> TensorDict:
        """Both groups from one concatenation: the policy group is the critic's first terms as the
        robot's sensors give them, plus noise."""
        g, values = self.generator, self._term_values()
        # One concatenation in the terms' promoted dtype (float64 where a term is), then one cast:
        # the same float32 values as casting each term first, in fewer operations.
        critic = scaled(torch.cat([values[t.name]() for t in self.layouts["critic"].terms], dim=1), self._critic_scale)
        policy = critic[:, : self.layouts["policy"].dim].clone()
        # Where the readings start anew (_sensed starts their history and clears the flags).
        fresh = self._fresh.clone() if self.cfg.compensate_latency or self.cfg.observe_joint_history else None
        self._sensed(policy)
        if self._noise_terms:
            width = sum(cols.stop - cols.start for cols, _ in self._noise_terms)
            noise, start = self._noise_rng.uniform_pm1((self.num_envs, width)), 0
            for cols, half_width in self._noise_terms:
                stop = start + cols.stop - cols.start
                policy[:, cols] += half_width * noise[:, start:stop]
                start = stop
        if self.cfg.compensate_latency:
            self._compensate(policy, fresh)
        blend = self.difficulty.privileged_noise_blend
        if blend > 0 and self._displacement_column is not None:
            d = self._displacement_column
            if self.displacement_pool is None:
                policy[:, d : d + 1] = observations.blend_with_noise(policy[:, d : d + 1], blend, g)
            else:
                policy[:, d : d + 1] = observations.blend_with_pool(
                    policy[:, d : d + 1], blend, self.displacement_pool, g
                )
        if self.cfg.observe_joint_history:
            self._observe_joint_history(policy, critic, fresh)
        return TensorDict({"policy": policy, "critic": critic}, batch_size=[self.num_envs], device=self.device)
