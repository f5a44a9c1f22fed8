"""How :class:`ThrowEnv` scores a throw and reports the episodes that end.

:class:`ThrowScoring` is the part of :class:`~throwlab.tasks.throw.env.ThrowEnv` after the physics
of a step: following each ball's flight once it is out of the hand (E predicted at the flight's
start, or the simulated path's closest approach until it lands; the rules of
:mod:`throwlab.tasks.throw.scoring`), and for the episodes that ended their outcomes
(:class:`~throwlab.tasks.throw.state.EpisodeOutcomes`) and the step's log (``extras["log"]``: the
names docs/training.md lists). One class with the env (a mixin): it reads and writes the env's
state.
"""

from __future__ import annotations

import torch

from throwlab import ballistics
from throwlab.tasks.throw.rewards import REWARD_TERMS, throw_reward
from throwlab.tasks.throw.scoring import ball_on_ground, flight_started, with_parabola_tail_m
from throwlab.tasks.throw.state import EpisodeOutcomes


class ThrowScoring:
    """The throw's score and the ended episodes' outcomes (see the module docstring)."""

    def _score_throws(self) -> torch.Tensor:
        """Advance the throw score; returns which envs' throws were scored this step (N,) bool."""
        st, s, cfg = self.state, self.sim.state, self.cfg
        ball_pos, ball_vel = s.ball_pos_w.to(torch.float32), s.ball_lin_vel_w.to(torch.float32)
        target = st.target_pos_w
        on_ground = ball_on_ground(ball_pos, self.sim.ball_radius_m)
        starts = (
            st.released
            & ~st.in_flight
            & flight_started(ball_pos, s.hand_pos_w.to(torch.float32), on_ground, cfg.flight_start_distance_m)
        )
        scored_now = torch.zeros_like(starts)

        # Follow the simulated flight (in both modes: the reward uses it in ``simulated`` mode,
        # evaluation reports it in both). Before this step's sample the ball was airborne at
        # (last_pos, last_vel); it touched the ground during the step if its free parabola from
        # there reaches the ball's resting height within one control step.
        following = st.in_flight & ~st.flight_landed
        lands = on_ground & starts
        if bool(following.any()):
            r_ball = self.sim.ball_radius_m
            t_ground = ballistics.ground_time(
                st.flight_last_pos_w[:, 2] - r_ball, st.flight_last_vel_w[:, 2], ballistics.GRAVITY_M_S2
            )
            lands_now = following & ((t_ground <= self.control_dt_s) | on_ground)
            airborne = following & ~lands_now
            chord = ballistics.segment_distance(st.flight_last_pos_w, ball_pos, target)
            st.flight_error_m[:] = torch.where(airborne, torch.minimum(st.flight_error_m, chord), st.flight_error_m)
            lands = lands | lands_now
        else:
            airborne = following
        st.flight_error_m[:] = torch.where(
            starts, torch.linalg.vector_norm(ball_pos - target, dim=1), st.flight_error_m
        )
        track = airborne | starts
        st.flight_last_pos_w[:] = torch.where(track[:, None], ball_pos, st.flight_last_pos_w)
        st.flight_last_vel_w[:] = torch.where(track[:, None], ball_vel, st.flight_last_vel_w)
        if bool(lands.any()):
            # The final partial step, where the floor contact would bend the path: the free parabola.
            st.flight_error_m[lands] = with_parabola_tail_m(
                st.flight_error_m[lands], st.flight_last_pos_w[lands], st.flight_last_vel_w[lands], target[lands]
            )
        st.flight_landed |= lands

        if cfg.throw_eval == "predicted":
            if bool(starts.any()):
                e = ballistics.min_distance(
                    ball_pos[starts], ball_vel[starts], target[starts], drag=cfg.drag_per_m, dt=cfg.drag_dt_s
                )
                st.throw_error_m[starts] = e
                scored_now = starts
        else:
            st.throw_error_m[:] = torch.where(lands, st.flight_error_m, st.throw_error_m)
            scored_now = lands
        st.in_flight |= starts
        st.throw_scored |= scored_now
        return scored_now

    def _log(
        self,
        dones: torch.Tensor,
        diverged: torch.Tensor,
        timeout: torch.Tensor,
        stable: torch.Tensor,
        scored_now: torch.Tensor,
    ) -> tuple[dict[str, float | torch.Tensor], EpisodeOutcomes]:
        """``extras["log"]`` for this step (rsl_rl averages every key over the iteration), updating
        the sums, and ``extras["outcomes"]``, the ended episodes' outcomes."""
        st, stats = self.state, self.stats
        n_div = int(diverged.sum())
        self.divergences_total += n_div
        ended = dones & ~diverged
        simulated = st.flight_error_m.clone()
        truncated = ended & st.in_flight & ~st.flight_landed
        if bool(truncated.any()):
            simulated[truncated] = with_parabola_tail_m(
                simulated[truncated],
                st.flight_last_pos_w[truncated],
                st.flight_last_vel_w[truncated],
                st.target_pos_w[truncated],
            )
        outcomes = EpisodeOutcomes(
            ended=ended,
            thrown=st.throw_scored.clone(),
            throw_error_m=st.throw_error_m.clone(),
            release_speed_mps=st.release_speed_mps.clone(),
            stable=stable > 0,
            fell=st.fell.clone(),
            target_r_m=st.command[:, 2].clone(),
            simulated_error_m=simulated,
            flight_truncated=truncated,
            release_commanded=st.release_cmd_step >= 0,
            released=st.released.clone(),
            timed_out=timeout.clone(),
            max_joint_overshoot_rad=st.max_joint_overshoot_rad.clone(),
            ball_to_target_m=torch.linalg.vector_norm(
                self.sim.state.ball_pos_w.to(torch.float32) - st.target_pos_w, dim=1
            ),
        )
        log: dict[str, float | torch.Tensor] = {
            "Sim/divergences_total": float(self.divergences_total),
            "Curriculum/target_r_max_m": self.difficulty.target_r_range_m[1],
            "Curriculum/body_action_scale": self.difficulty.body_action_scale,
            "Curriculum/stability_wait_s": self.difficulty.stability_wait_s,
            "Curriculum/privileged_noise_blend": self.difficulty.privileged_noise_blend,
        }
        if bool(scored_now.any()):
            errors = st.throw_error_m[scored_now]
            log["Throw/error_m"] = errors
            log["Throw/release_speed_mps"] = st.release_speed_mps[scored_now]
            stats.throws += int(errors.numel())
            stats.throw_error_sum_m += float(errors.sum())
        if bool(ended.any()):
            episode_r_throw = torch.where(st.throw_scored, throw_reward(st.throw_error_m, st.command[:, 2]), 0.0)[ended]
            stable, fell, timed_out = stable[ended], st.fell[ended].float(), timeout[ended].float()
            log["Episode/stable"] = stable
            log["Episode/fell"] = fell
            log["Episode/timed_out"] = timed_out
            log["Episode/throw_reward"] = episode_r_throw
            sums = self._episode_reward_sums[ended]
            for k, term in enumerate(REWARD_TERMS):
                if self.reward_step_weights[term.name] != 0.0:
                    log[f"Episode_Reward/{term.name}"] = sums[:, k]
            stats.episodes += int(ended.sum())
            stats.throw_reward_sum += float(episode_r_throw.sum())
            stats.stable += int(stable.sum())
            stats.falls += int(fell.sum())
            stats.timeouts += int(timed_out.sum())
        stats.divergences += n_div
        return log, outcomes
