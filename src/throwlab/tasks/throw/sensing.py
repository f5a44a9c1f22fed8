"""What a robot's sensors and drives do to the throw's signals, as :class:`ThrowEnv` simulates them.

:class:`RobotSignals` is the part of :class:`~throwlab.tasks.throw.env.ThrowEnv` between the
simulator and the policy: the sensor latency (the measured terms kept after every physics step,
each env reading its own delay back), the actuation latency (each drive getting the target sent its
delay ago), the IMU's misalignment and the encoders' offsets applied to the readings, the latency
compensation (readings extrapolated over the delay) and the joint history (the joints the policy
observed at its previous steps). It keeps its buffers on the env and is one class with it (a
mixin): the methods read the env's variation draw, layouts, state and simulator.
"""

from __future__ import annotations

import torch

from throwlab.latency import extrapolated
from throwlab.obs_terms import EXTRAPOLATED_TERMS, JOINT_HISTORY_STEPS, TERMS


class RobotSignals:
    """The sensing and actuation path of :class:`~throwlab.tasks.throw.env.ThrowEnv` (see the module docstring)."""

    def _setup_latency(self, policy_layout) -> None:
        """Buffers of the latencies (only where a latency is on): the measured policy terms after
        each physics step, and the joint targets of the last control steps."""
        v, n = self.variation, self.num_envs
        self._obs_latency = int(v.obs_latency_steps.max()) > 0
        self._action_latency = int(v.action_latency_steps.max()) > 0
        self._latency = self._obs_latency or self._action_latency
        self._measured_terms = [t for t in policy_layout.terms if TERMS[t.name].measured]
        self._measured_cols = torch.cat([torch.arange(t.start, t.stop) for t in self._measured_terms])
        self._measured_scale = column_scales(self._measured_terms)
        self._fresh = torch.zeros(n, dtype=torch.bool)
        """Envs whose observation history starts anew at the next observation (reset, new command)."""
        if self.cfg.compensate_latency:
            self._extrapolated_cols = torch.cat(
                [torch.arange(t.start, t.stop) for t in policy_layout.terms if t.name in EXTRAPOLATED_TERMS]
            )
            m = int(self._extrapolated_cols.numel())
            self._last_reading = torch.zeros(n, m, device=self.device)
            """(N, M) the measured terms of the latest observation, as sensed, before extrapolation."""
            self._prev_reading = torch.zeros(n, m, device=self.device)
            """(N, M) those of the observation the current step's action was chosen from (x₋)."""
        if self._obs_latency:
            depth = int(v.obs_latency_steps.max()) + 1
            self._measured_hist = torch.zeros(depth, n, int(self._measured_cols.numel()))
            """(depth, N, M): the measured terms after each of the last physics steps, newest first."""
        if self._action_latency:
            depth = -(-int(v.action_latency_steps.max()) // self.decimation) + 1
            self._target_hist = self.home_joint_pos.expand(depth, n, -1).clone()
            """(depth, N, J): the joint targets of the last control steps, newest first."""
        cols = {t.name: slice(t.start, t.stop) for t in policy_layout.terms}
        self._sensor_cols = {name: cols.get(name) for name in ("base_lin_vel_b", "joint_pos_rel", "base_roll")}

    def _step_with_latency(self, targets: torch.Tensor) -> torch.Tensor:
        """The physics of one control step one physics step at a time: each drive gets the target
        sent its latency ago (ceil((l − j)/D) control steps back at physics step j of D), and the
        measured terms are kept after every physics step. Returns the diverged envs (N,)."""
        n, d, rows = self.num_envs, self.decimation, torch.arange(self.num_envs)
        if self._action_latency:
            hist = self._target_hist
            hist[1:] = hist[:-1].clone()
            hist[0] = targets
        diverged = torch.zeros(n, dtype=torch.bool)
        for j in range(d):
            if self._action_latency:
                back = torch.clamp(
                    torch.div(self.variation.action_latency_steps - j + d - 1, d, rounding_mode="floor"), min=0
                )
                self.sim.set_joint_targets(self._target_hist[back, rows])
            elif j == 0:
                self.sim.set_joint_targets(targets)
            diverged |= self.sim.step(1).cpu()
            if self._obs_latency:
                hist = self._measured_hist
                hist[1:] = hist[:-1].clone()
                hist[0] = self._measured_values()
        return diverged

    def _measured_values(self) -> torch.Tensor:
        """(N, M) the policy group's measured terms at the simulator's current state, scaled as observed, without noise."""
        values = self._term_values()
        return scaled(torch.cat([values[t.name]() for t in self._measured_terms], dim=1), self._measured_scale)

    def _sensed(self, policy: torch.Tensor) -> None:
        """The policy's readings as the robot's sensors give them, in place: delayed by the sensor
        latency (the history starts anew where an env was reset), then the IMU's misalignment and
        the encoders' offsets."""
        v, cols = self.variation, self._measured_cols
        if self._obs_latency:
            hist, fresh = self._measured_hist, self._fresh
            if bool(fresh.any()):
                hist[:, fresh] = policy[fresh][:, cols]
            policy[:, cols] = hist[v.obs_latency_steps, torch.arange(self.num_envs)]
        self._fresh[:] = False
        sc = self._sensor_cols
        if v.imu_rotation is not None:
            if sc["base_lin_vel_b"] is not None:
                lin = policy[:, sc["base_lin_vel_b"]]
                policy[:, sc["base_lin_vel_b"]] = (v.imu_rotation.float() @ lin[:, :, None])[:, :, 0]
            if sc["base_roll"] is not None:
                policy[:, sc["base_roll"]] += v.imu_roll_error_rad.float()[:, None]
        if v.encoder_offset_rad is not None and sc["joint_pos_rel"] is not None:
            policy[:, sc["joint_pos_rel"]] += (
                v.encoder_offset_rad.float() * self.layouts["policy"].term("joint_pos_rel").scale
            )

    def _compensate(self, policy: torch.Tensor, fresh: torch.Tensor) -> None:
        """Latency compensation of the measured terms, in place (``ThrowEnvCfg.compensate_latency``):
        x̂ = x + (a / Δ)(x − x₋), x the readings as sensed (late, misaligned, noisy), x₋ those one
        control period earlier (x itself where the readings start anew, ``fresh``: a reset or a new
        command), a / Δ each env's ``_lead``."""
        cols = self._extrapolated_cols
        x = policy[:, cols]
        prev = torch.where(fresh.to(self.device)[:, None], x, self._prev_reading)
        policy[:, cols] = extrapolated(x, prev, self._lead[:, None])
        self._last_reading = x

    def _observe_joint_history(self, policy: torch.Tensor, critic: torch.Tensor, fresh: torch.Tensor) -> None:
        """The ``joint_history`` term, in place in both groups: the ``joint_pos_rel`` and
        ``joint_vel`` entries the policy observed at its previous steps (``state.joint_history``,
        shifted at each step's start), this observation's repeated where the readings start anew
        (``fresh``: a reset or a new command; a robot that stood still). This observation's entries
        are kept for the next step's shift, so computing the observations twice in one step (the
        final observations) shifts the history once."""
        pos, vel, cols = self._joint_history_cols
        now = torch.cat((policy[:, pos], policy[:, vel]), dim=1)
        hist = self.state.joint_history
        if bool(fresh.any()):
            hist[fresh] = now[fresh].repeat(1, JOINT_HISTORY_STEPS)
        policy[:, cols] = hist
        critic[:, cols] = hist
        self._last_joints = now


def column_scales(terms) -> torch.Tensor | None:
    """(D,) each column's layout scale over ``terms`` in order, or None where every scale is 1."""
    scales = [t.scale for t in terms for _ in range(t.stop - t.start)]
    return None if all(x == 1.0 for x in scales) else torch.tensor(scales, dtype=torch.float64)


def scaled(values: torch.Tensor, scales: torch.Tensor | None) -> torch.Tensor:
    """``values`` (N, D) times each column's scale (none: as they are), in their own dtype, then as
    float32 (the same numbers as scaling each term before the concatenation)."""
    return (values if scales is None else values * scales.to(values.dtype)).to(torch.float32)
