"""ThrowEnv on real simulation: the paper's mechanics, one test per claim."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from throwlab.ballistics import min_distance
from throwlab.tasks.throw import DomainRandomizationCfg, RewardWeights, ThrowEnv, ThrowEnvCfg
from throwlab.tasks.throw.rewards import (
    REWARD_TERMS,
    RewardInputs,
    base_tilt_rad,
    fallen,
    joint_overshoot_rad,
    roll_reward,
    throw_reward,
)
from throwlab.throw_protocol import ThrowTiming

NO_DR = DomainRandomizationCfg(enabled=False)


def make_env(**overrides) -> ThrowEnv:
    cfg = dict(num_envs=4, domain_randomization=NO_DR, target_r_range_m=(3.0, 3.0))
    cfg.update(overrides)
    return ThrowEnv(ThrowEnvCfg(**cfg))


def throw_actions(env: ThrowEnv, release_at: int, steps: int) -> list[torch.Tensor]:
    """A scripted arm throw: elbow (joint_3 / right_elbow) extended, release commanded at one step."""
    elbow = [i for i, j in enumerate(env.action_joint_names) if j in ("joint_3", "right_elbow")][0]
    out = []
    for k in range(steps):
        a = torch.zeros(env.num_envs, env.num_actions)
        a[:, elbow] = 3.0
        a[:, -1] = 2.0 if k == release_at else 0.0
        out.append(a)
    return out


def test_ball_held_until_exactly_release_delay_after_command():
    env = make_env(stability_wait_s=1.0)
    sim = env.sim
    held, gap = [], []
    for a in throw_actions(env, release_at=3, steps=12):
        env.step(a)
        held.append(bool(sim.state.ball_held[0]))
        gap.append(float(torch.linalg.vector_norm(sim.state.ball_pos_w[0] - sim.state.hand_pos_w[0])))
    st = env.state
    # Commanded at the step that began at 3 × 20 ms; the hold is off for the step that begins 100 ms later.
    assert int(st.release_cmd_step[0]) == 3 and int(st.release_step[0]) == 3 + 5
    assert held == [True] * 8 + [False] * 4
    # While held, the ball sits at the hand although the arm swings.
    assert max(gap[:8]) < 5e-3
    assert gap[-1] > 0.05


def test_release_commands_before_the_minimum_release_time_are_ignored():
    env = make_env(num_envs=2, timing=ThrowTiming(min_release_time_s=0.1))
    assert env.min_release_steps == 5
    # Env 0 commands the release at step 2 only (ignored, never released); env 1 at steps 2 and 5.
    for k in range(12):
        a = torch.zeros(2, env.num_actions)
        a[:, -1] = 2.0 if k == 2 else 0.0
        a[1, -1] = 2.0 if k in (2, 5) else 0.0
        env.step(a)
    assert env.state.release_cmd_step.tolist() == [-1, 5]
    assert env.state.released.tolist() == [False, True] and int(env.state.release_step[1]) == 10
    with pytest.raises(ValueError, match="min_release_time_s"):
        make_env(timing=ThrowTiming(min_release_time_s=0.03))


def test_release_delay_jitter_offsets_each_episodes_opening_by_whole_steps():
    # Only the jitter on (±2 steps around 5): every other draw of the randomisation is zero.
    zero = {f.name: 0.0 for f in dataclasses.fields(DomainRandomizationCfg) if f.name != "enabled"}
    jitter = DomainRandomizationCfg(**zero)
    jittered = ThrowTiming(release_delay_jitter_s=0.04)
    env = make_env(
        num_envs=64, domain_randomization=jitter, timing=jittered, task="general", target_r_range_m=(1.0, 5.0)
    )
    fixed = make_env(num_envs=64, domain_randomization=jitter, task="general", target_r_range_m=(1.0, 5.0))
    delays = env.state.release_delay_steps
    assert set(delays.tolist()) == {3, 4, 5, 6, 7}
    assert fixed.state.release_delay_steps.tolist() == [5] * 64
    # Drawn after everything else: the targets are those of the env without it.
    assert torch.equal(env.state.command, fixed.state.command)
    a = torch.zeros(64, env.num_actions)
    for k in range(10):
        a[:, -1] = 2.0 if k == 1 else 0.0
        env.step(a)
    st = env.state
    assert st.release_cmd_step.tolist() == [1] * 64
    assert torch.equal(st.release_step, 1 + delays)
    # Off with the randomisation (evaluation of the nominal system).
    nominal = make_env(domain_randomization=dataclasses.replace(jitter, enabled=False), timing=jittered)
    assert nominal.state.release_delay_steps.tolist() == [5] * 4
    assert env.timing == jittered and nominal.timing == ThrowTiming()


def test_a_policy_that_observes_the_release_delay_sees_its_episodes_own():
    """With the jitter on, the policy's release_delay column is each episode's delay in s (the
    delay steps times 0.02 s: 0.06 ... 0.14), the same after a reset; the critic sees it too; without
    the switch neither group has it (the layouts stay as they were)."""
    zero = {f.name: 0.0 for f in dataclasses.fields(DomainRandomizationCfg) if f.name != "enabled"}
    jitter = DomainRandomizationCfg(**zero)
    jittered = ThrowTiming(release_delay_jitter_s=0.04)
    env = make_env(num_envs=64, domain_randomization=jitter, timing=jittered, observe_release_delay=True)
    pol, critic = env.layouts["policy"], env.layouts["critic"]
    assert pol.term("release_delay").stop - pol.term("release_delay").start == 1
    col = pol.term("release_delay").start
    obs = env.get_observations()
    expected = env.state.release_delay_steps.to(torch.float32) * 0.02
    assert set(torch.round(expected * 100).int().tolist()) == {6, 8, 10, 12, 14}
    torch.testing.assert_close(obs["policy"][:, col], expected)
    torch.testing.assert_close(obs["critic"][:, critic.term("release_delay").start], expected)
    env.reset()
    torch.testing.assert_close(
        env.get_observations()["policy"][:, col], env.state.release_delay_steps.to(torch.float32) * 0.02
    )
    without = make_env(num_envs=4, domain_randomization=jitter, timing=jittered)
    for layout in without.layouts.values():
        assert "release_delay" not in [t.name for t in layout.terms]
    assert without.layouts["policy"].dim == pol.dim - 1


@pytest.mark.parametrize(("jitter_s", "message"), [(0.03, "multiple of the control step"), (0.12, "must not exceed")])
def test_release_delay_jitter_is_whole_steps_and_no_longer_than_the_delay(jitter_s, message):
    with pytest.raises(ValueError, match=message):
        make_env(timing=ThrowTiming(release_delay_jitter_s=jitter_s))


def test_release_below_threshold_never_releases():
    env = make_env()
    a = torch.zeros(env.num_envs, env.num_actions)
    a[:, -1] = 1.0  # must exceed 1
    for _ in range(10):
        env.step(a)
    assert not bool(env.state.released.any()) and bool(env.sim.state.ball_held.all())


def test_throw_reward_paid_once_and_equals_formula():
    env = make_env(rewards=RewardWeights(throw=1.0, stability=0.0, roll=0.0), stability_wait_s=2.0)
    sim, rewards, checked = env.sim, [], 0
    for a in throw_actions(env, release_at=2, steps=60):
        prev_gap = torch.linalg.vector_norm(sim.state.ball_pos_w - sim.state.hand_pos_w, dim=1).clone()
        _, r, dones, _ = env.step(a)
        assert not bool(dones.any())
        rewards.append(r.clone())
        paid = r != 0
        if bool(paid.any()):
            s, st = sim.state, env.state
            gap = torch.linalg.vector_norm(s.ball_pos_w - s.hand_pos_w, dim=1)
            e = min_distance(s.ball_pos_w, s.ball_lin_vel_w, st.target_pos_w.double())
            expected = 1.0 - torch.clamp(e / st.command[:, 2].double(), max=1.0)
            assert torch.allclose(r[paid].double(), expected[paid], atol=1e-5)
            assert bool((gap[paid] >= 0.25).all()) and bool((prev_gap[paid] < 0.25).all())
            checked += int(paid.sum())
    r = torch.stack(rewards)
    assert checked == env.num_envs
    assert torch.equal((r != 0).sum(0), torch.ones(env.num_envs, dtype=torch.long))
    assert bool((r.sum(0) > 0.3).all())  # the scripted throw lands within 2.1 m of a 3 m target


def test_predicted_error_agrees_with_simulated_flight():
    """Both modes see the same throws; each ball is launched (written into the simulation just after
    it left the hand) on the parabola through its target at t = 0.6 s."""
    kwargs = dict(
        num_envs=6,
        task="general",
        target_r_range_m=(1.5, 4.0),
        theta_tilde_range=(0.0, 0.5),
        phi_range_rad=(0.0, 0.6),
        stability_wait_s=2.0,
    )
    predicted, simulated = make_env(**kwargs), make_env(throw_eval="simulated", **kwargs)
    assert torch.equal(predicted.state.target_pos_w, simulated.state.target_pos_w)
    flight_s, g = 0.6, torch.tensor([0.0, 0.0, -9.81], dtype=torch.float64)
    for k in range(80):
        a = torch.zeros(6, predicted.num_actions)
        a[:, -1] = 2.0 if k == 0 else 0.0
        for env in (predicted, simulated):
            env.step(a)
            if k == 5:  # the step in which the ball left the hand
                sim = env.sim
                p0 = sim.state.ball_pos_w.clone()
                v0 = (env.state.target_pos_w.double() - p0 - 0.5 * g * flight_s**2) / flight_s
                sim._qvel[:, sim._adr.ball_dof : sim._adr.ball_dof + 3] = v0.numpy()
        if bool(simulated.state.throw_scored.all()):
            break
    assert bool(predicted.state.throw_scored.all()) and bool(simulated.state.throw_scored.all())
    e_pred, e_sim = predicted.state.throw_error_m, simulated.state.throw_error_m
    assert float(e_pred.max()) < 2e-3  # aimed through the target: the closed form sees a hit
    # MuJoCo's semi-implicit Euler lags the parabola by g·dt·t/2 (1.5 cm at 0.6 s, dt = 5 ms).
    assert float(torch.max(torch.abs(e_pred - e_sim))) < 0.02
    assert float(e_sim.min()) > 1e-3  # the simulated flight was measured, not predicted


def test_arm_only_mode_sends_home_to_every_body_joint():
    env = make_env(body_mode="arm")
    spec = env.robot
    assert env.action_joint_names == spec.arm_joints and env.num_actions == len(spec.arm_joints) + 1
    body = [spec.actuated_joints.index(j) for j in spec.body_joints]
    arm = [spec.actuated_joints.index(j) for j in spec.arm_joints]
    g = torch.Generator().manual_seed(0)
    for _ in range(10):
        env.step(torch.randn(env.num_envs, env.num_actions, generator=g))
        ctrl = torch.from_numpy(env.sim._ctrl.copy())
        assert torch.equal(ctrl[:, body], env.home_joint_pos[body].expand(env.num_envs, -1))
        assert not torch.allclose(ctrl[:, arm], env.home_joint_pos[arm].expand(env.num_envs, -1))
    with pytest.raises(ValueError, match="arm-only"):
        env.set_difficulty(body_action_scale=0.5)


def test_body_action_scale_multiplies_body_actions():
    env = make_env(body_action_scale=0.5)
    a = torch.zeros(env.num_envs, env.num_actions)
    a[:, 0] = 0.4  # first body joint
    env.step(a)
    j = env.robot.actuated_joints.index(env.action_joint_names[0])
    target = float(env.sim._ctrl[0, j])
    assert target == pytest.approx(float(env.home_joint_pos[j]) + 0.4 * env.cfg.action_scale_body_rad * 0.5, abs=1e-9)


def test_actions_zeroed_250_ms_after_release():
    env = make_env(stability_wait_s=2.0)
    arm = [env.robot.actuated_joints.index(j) for j in env.robot.arm_joints]
    home = env.home_joint_pos[arm]
    at_home = []
    for a in throw_actions(env, release_at=0, steps=25):
        env.step(a)
        at_home.append(bool(torch.allclose(torch.from_numpy(env.sim._ctrl[0, arm].copy()), home)))
    released_at = int(env.state.release_step[0])
    assert released_at == 5
    # 250 ms = 12.5 steps: the first 50 Hz step at or after it is release + 13.
    zero_from = released_at + 13
    assert at_home[:zero_from] == [False] * zero_from
    assert all(at_home[zero_from:])


def test_stability_reward_needs_standing_through_the_wait():
    weights = RewardWeights(throw=0.0, stability=1.0, roll=0.0)
    standing = make_env(rewards=weights, stability_wait_s=1.0, num_envs=2)
    pushed = make_env(rewards=weights, stability_wait_s=1.0, num_envs=2)
    # Kick the pushed robots into a roll of 12 rad/s (written into the simulation's state): they fall over.
    pushed.sim._qvel[:, 3] = 12.0
    results = {}
    for name, env in (("standing", standing), ("pushed", pushed)):
        total, ended = torch.zeros(2), torch.zeros(2, dtype=torch.bool)
        for a in throw_actions(env, release_at=0, steps=90):
            a[:, :-1] = 0.0
            _, r, dones, _ = env.step(a)
            live = ~ended
            total += torch.where(live, r, 0.0)
            ended |= dones.bool()
            if bool(ended.all()):
                break
        results[name] = (total, ended)
    total, ended = results["standing"]
    assert bool(ended.all()) and torch.equal(total, torch.ones(2))
    total, ended = results["pushed"]
    assert bool(ended.all()) and torch.equal(total, torch.zeros(2))
    stats = pushed.pop_stats()
    assert stats.falls == 2 and stats.stable == 0


def test_base_tilt_is_the_angle_of_the_base_z_axis_from_up_and_a_fall_beyond_the_limit():
    def quat(axis, angle):
        a = torch.tensor(axis, dtype=torch.float64) * math.sin(angle / 2)
        return torch.cat([torch.tensor([math.cos(angle / 2)], dtype=torch.float64), a])

    q = torch.stack([quat([1, 0, 0], 0.5), quat([0, 1, 0], -1.2), quat([0, 0, 1], 2.0), quat([1, 0, 0], math.pi)])
    assert torch.allclose(base_tilt_rad(q), torch.tensor([0.5, 1.2, 0.0, math.pi], dtype=torch.float64), atol=1e-6)
    no_contact, height = torch.zeros(4, dtype=torch.bool), torch.full((4,), 0.5)
    assert not fallen(no_contact, height, (0.3, 1.0)).any()
    assert fallen(no_contact, height, (0.3, 1.0), base_tilt_rad(q), 1.0).tolist() == [False, True, False, True]
    with pytest.raises(ValueError, match="needs base_tilt"):
        fallen(no_contact, height, (0.3, 1.0), None, 1.0)
    # On real simulation: a roll of 1.5 rad/s tips the standing quadruped past 0.05 rad but not
    # over; only the env with the tilt limit counts it as a fall (and ends the episode).
    falls = {}
    for limit in (None, 0.05):
        env = make_env(num_envs=2, max_base_tilt_rad=limit)
        env.sim._qvel[:, 3] = 1.5
        for _ in range(10):
            env.step(torch.zeros(2, env.num_actions))
        falls[limit] = env.pop_stats().falls
    assert falls == {None: 0, 0.05: 2}


def test_joint_overshoot_is_the_distance_of_the_furthest_joint_beyond_its_range():
    limits = torch.tensor([[-1.0, 1.0], [0.0, 2.0]], dtype=torch.float64)
    q = torch.tensor([[0.0, 1.0], [1.3, 1.0], [0.5, -0.2], [-1.05, 2.4], [1.0, 2.0]], dtype=torch.float64)
    assert joint_overshoot_rad(q, limits).tolist() == pytest.approx([0.0, 0.3, 0.2, 0.4, 0.0])


def test_a_joint_swung_past_its_range_is_recorded_and_with_the_limit_a_fall():
    # joint_3 rests 0.1 rad inside its lower limit; at 20 rad/s towards it, MuJoCo's soft limit
    # lets it pass by ~0.11 rad within the first control step, at 5 rad/s by ~0.04 rad.
    results = {}
    for limit in (None, 0.1):
        env = make_env(num_envs=2, max_joint_overshoot_rad=limit)
        dof = int(env.sim._adr.dof_adr[env.robot.actuated_joints.index("joint_3")])
        env.sim._qvel[:, dof] = torch.tensor([-20.0, -5.0], dtype=torch.float64)
        _, _, dones, extras = env.step(torch.zeros(2, env.num_actions))
        results[limit] = dones.tolist(), extras["outcomes"].fell.tolist(), env.state.max_joint_overshoot_rad.clone()
    dones, fell, overshoot = results[None]
    assert dones == [0, 0] and fell == [False, False]
    assert 0.1 < float(overshoot[0]) < 0.2 and 0.0 < float(overshoot[1]) < 0.1
    dones, fell, _ = results[0.1]
    assert dones == [1, 0] and fell == [True, False]


def test_roll_reward_formula_and_humanoid_pays_it_every_step():
    assert float(roll_reward(torch.tensor(0.0))) == pytest.approx((math.e - 1) / (1 + math.exp(3.0)))
    assert float(roll_reward(torch.tensor(0.1))) == pytest.approx(0.0, abs=1e-7)
    assert float(roll_reward(torch.tensor(-0.3))) == pytest.approx((math.exp(-2.0) - 1) / 2)
    assert float(throw_reward(torch.tensor(1.0), torch.tensor(4.0))) == pytest.approx(0.75)
    assert float(throw_reward(torch.tensor(5.0), torch.tensor(4.0))) == 0.0
    env = make_env(robot="humanoid", num_envs=2)
    w = env.weights
    assert w.roll == pytest.approx(2.54 * 0.17) and w.stability == pytest.approx(2.54 * 0.02)
    _, r, _, _ = env.step(torch.zeros(2, env.num_actions))
    # Standing upright at home: the roll term alone, near its maximum, as a rate per second × 20 ms.
    expected = w.roll * 0.02 * (math.e - 1) / (1 + math.exp(3.0))
    assert torch.allclose(r, torch.full((2,), expected), rtol=0.05)


def test_reward_table_names_the_weights_and_sums_to_the_papers_formula():
    assert [t.name for t in REWARD_TERMS] == [f.name for f in dataclasses.fields(RewardWeights)]
    # Two envs at a hand-computed point: env 0 scores E = 1 m at r = 4 m this step, stands
    # through its wait, upright; env 1 scored earlier, fell, rolled by 0.3 rad (quat about x).
    half = 0.15
    inputs = RewardInputs(
        throw_error_m=torch.tensor([1.0, 0.5]),
        target_r_m=torch.tensor([4.0, 4.0]),
        scored_now=torch.tensor([True, False]),
        episode_finished=torch.tensor([True, True]),
        thrown=torch.tensor([True, True]),
        fell=torch.tensor([False, True]),
        base_quat_w=torch.tensor([[1.0, 0.0, 0.0, 0.0], [math.cos(half), math.sin(half), 0.0, 0.0]]),
    )
    value = {t.name: t.value(inputs) for t in REWARD_TERMS}
    assert value["throw"].tolist() == pytest.approx([0.75, 0.0])
    assert value["stability"].tolist() == [1.0, 0.0]
    roll_0 = (math.e - 1) / (1 + math.exp(3.0))
    assert value["roll"].tolist() == pytest.approx([roll_0, (math.exp(-2.0) - 1) / 2], abs=1e-6)
    # The env pays Σ λ r over the table; the roll per step at 50 Hz as a rate × 20 ms.
    env = make_env(robot="humanoid", num_envs=2)
    w = env.weights
    expected = [
        w.throw * 0.75 + w.stability * 1.0 + w.roll * 0.02 * roll_0,
        w.roll * 0.02 * (math.exp(-2.0) - 1) / 2,
    ]
    assert env._reward(inputs).tolist() == pytest.approx(expected, abs=1e-6)


def test_general_targets_cover_the_hemisphere_uniformly():
    env = make_env(task="general", num_envs=512, target_r_range_m=(1.0, 5.0))
    commands, targets = [], []
    for _ in range(8):
        env.reset()
        commands.append(env.state.command.clone())
        targets.append(env.state.target_pos_w.clone())
    cmd, tgt = torch.cat(commands), torch.cat(targets)
    theta, phi, r = cmd.unbind(1)
    assert float(theta.min()) >= 0 and float(theta.max()) <= 1 and float(phi.max()) < 2 * math.pi
    # Uniform in (θ̃, φ): every cell of a 4 × 8 grid holds 1/32 of 4096 samples (χ², 31 dof, p ≈ 0.001).
    counts = torch.histogramdd(torch.stack((theta, phi), 1).double(), bins=[4, 8], range=[0, 1, 0, 2 * math.pi]).hist
    chi2 = float(((counts - 128.0) ** 2 / 128.0).sum())
    assert chi2 < 61.1
    # The target point is at distance r from the origin on the ground below the base, height r θ̃.
    origin = torch.tensor([0.0, 0.0, 0.0])
    assert torch.allclose(torch.linalg.vector_norm(tgt - origin, dim=1), r, atol=1e-3)
    assert torch.allclose(tgt[:, 2], r * theta, atol=1e-5)


def test_same_seed_same_rollout_other_seed_differs():
    def rollout(seed: int) -> tuple[torch.Tensor, torch.Tensor]:
        env = ThrowEnv(ThrowEnvCfg(num_envs=8, seed=seed, task="general", target_r_range_m=(1.0, 5.0)))
        g = torch.Generator().manual_seed(123)
        obs, rew = [], []
        for _ in range(30):
            o, r, _, _ = env.step(0.8 * torch.randn(8, env.num_actions, generator=g))
            obs.append(o["policy"].clone())
            rew.append(r.clone())
        return torch.stack(obs), torch.stack(rew)

    a, b, c = rollout(7), rollout(7), rollout(8)
    assert torch.equal(a[0], b[0]) and torch.equal(a[1], b[1])
    assert not torch.equal(a[0], c[0])


def test_injected_divergence_is_reset_and_counted():
    env = make_env(num_envs=3)
    env.step(torch.zeros(3, env.num_actions))
    env.sim._qvel[1, 6] = 1e12  # a joint spinning at 1e12 rad/s
    _, r, dones, extras = env.step(torch.zeros(3, env.num_actions))
    assert dones.tolist() == [0, 1, 0] and extras["time_outs"].tolist() == [False, True, False]
    assert float(r[1]) == 0.0
    assert env.divergences_total == 1 and extras["log"]["Sim/divergences_total"] == 1.0
    s = env.sim.state
    assert bool(torch.isfinite(s.joint_vel).all()) and int(env.state.step[1]) == 0
    assert float(s.joint_vel[1].abs().max()) < 1e-6  # back at rest
    obs, _, dones, _ = env.step(torch.zeros(3, env.num_actions))
    assert not bool(dones.any()) and bool(torch.isfinite(obs["policy"]).all())
    assert env.pop_stats().divergences == 1


def test_privileged_displacement_blend_replaces_with_batch_noise():
    env = make_env(num_envs=64, task="general", target_r_range_m=(1.0, 5.0))
    col = env.layouts["policy"].term("displacement_if_released").start
    ccol = env.layouts["critic"].term("displacement_if_released").start
    obs = env.get_observations()
    assert torch.equal(obs["policy"][:, col], obs["critic"][:, ccol])
    env.set_difficulty(privileged_noise_blend=1.0)
    obs, _, _, _ = env.step(torch.zeros(64, env.num_actions))
    true, shown = obs["critic"][:, ccol], obs["policy"][:, col]
    # Every shown value is some env's true value (same distribution), but not the env's own.
    assert all(bool((true == v).any()) for v in shown)
    assert float((shown == true).float().mean()) < 0.2


def test_observation_layout_and_noise():
    env = ThrowEnv(ThrowEnvCfg(num_envs=256))
    layout = env.observation_layouts()
    obs = env.get_observations()
    assert obs["policy"].shape == (256, layout["policy"]["dim"]) and obs["critic"].shape == (
        256,
        layout["critic"]["dim"],
    )
    names = [t["name"] for t in layout["policy"]["terms"]]
    assert names == [
        "base_lin_vel_b",
        "command",
        "joint_pos_rel",
        "joint_vel",
        "prev_action",
        "ball_released",
        "displacement_if_released",
    ]
    jp = env.layouts["policy"].term("joint_pos_rel")
    diff = obs["policy"][:, jp.start : jp.stop] - obs["critic"][:, jp.start : jp.stop]
    assert float(diff.abs().max()) <= 0.01 + 1e-6 and float(diff.abs().max()) > 0.009
    assert abs(float(diff.mean())) < 1e-3  # zero-mean uniform noise


def test_each_reward_terms_episode_sum_is_logged_and_they_add_up_to_the_episodes_reward():
    """``Episode_Reward/<term>``: each weighted term summed over an episode, over the episodes that
    ended in the step; the terms of every ended episode add up to the reward it was paid."""
    from throwlab.tasks.throw.rewards import REWARD_TERMS

    env = ThrowEnv(ThrowEnvCfg(num_envs=4, episode_length_s=0.2, seed=3))
    total = torch.zeros(4)
    logged = None
    for _ in range(12):
        _, reward, dones, extras = env.step(0.3 * torch.randn(4, env.num_actions))
        total += reward
        if bool(dones.any()):
            logged, ended_total = extras["log"], total[dones.bool()].clone()
            break
    assert logged is not None
    names = [t.name for t in REWARD_TERMS if env.reward_step_weights[t.name] != 0.0]
    assert names and all(f"Episode_Reward/{n}" in logged for n in names)
    per_episode = sum(logged[f"Episode_Reward/{n}"] for n in names)
    torch.testing.assert_close(per_episode, ended_total, atol=1e-4, rtol=1e-5)
    assert not [k for k in logged if k.startswith("/")]


def test_every_term_of_the_table_is_built_by_the_env_as_declared():
    """All switches on: the policy group is every policy and switchable term of
    throwlab.obs_terms in table order, the critic adds the simulator-only ones, each with the
    table's unit and scale and the robot's sizes; noise only where the table names a field."""
    from throwlab.obs_terms import OBSERVATION_TERMS, SWITCHES

    env = ThrowEnv(ThrowEnvCfg(num_envs=2, **{flag: True for flag in SWITCHES}))
    policy, critic = env.layouts["policy"], env.layouts["critic"]
    assert [t.name for t in policy.terms] == [t.name for t in OBSERVATION_TERMS if t.role != "critic"]
    assert [t.name for t in critic.terms] == [t.name for t in OBSERVATION_TERMS]
    sizes = {
        "joints": len(env.robot.actuated_joints),
        "actions": env.num_actions,
        "feet": len(env.robot.foot_geoms),
        "action_history": 3 * env.num_actions,
        "joint_history": 3 * 2 * len(env.robot.actuated_joints),
    }
    for spec in OBSERVATION_TERMS:
        term = critic.term(spec.name)
        assert (term.stop - term.start, term.unit, term.scale) == (sizes.get(spec.dim, spec.dim), spec.unit, spec.scale)
        assert term.noise == 0.0
        if spec.role != "critic":
            assert (policy.term(spec.name).noise > 0) == (spec.noise_field is not None)
    obs = env.step(torch.zeros(2, env.num_actions))[0]
    assert obs["critic"].shape == (2, critic.dim) and bool(torch.isfinite(obs["critic"]).all())


def test_domain_randomization_spreads_initial_arm_pose_and_masses():
    env = ThrowEnv(ThrowEnvCfg(num_envs=64))
    q = env.sim.state.joint_pos - env.sim.rest_joint_pos
    arm = [env.robot.actuated_joints.index(j) for j in env.robot.throwing_arm_joints]
    legs = [env.robot.actuated_joints.index(j) for j in env.robot.body_joints]
    assert 0.2 < float(q[:, arm].abs().max()) <= 0.3 + 1e-9
    assert float(q[:, legs].abs().max()) <= 0.025 + 1e-9
    masses = np.asarray(env.sim._mass[:, env.sim._adr.base_body])
    nominal = env.sim.nominal_base_mass_kg
    assert np.all(np.abs(masses - nominal) <= 0.5) and masses.std() > 0.1


@pytest.mark.parametrize(
    "robot,task,mode",
    [(r, t, m) for r in ("quadruped_arm", "humanoid") for t in ("distance", "general") for m in ("full", "arm")],
)
def test_every_preset_builds_and_steps(robot, task, mode):
    env = ThrowEnv(ThrowEnvCfg(robot=robot, task=task, body_mode=mode, num_envs=8, target_r_range_m=(1.0, 5.0)))
    g = torch.Generator().manual_seed(0)
    for _ in range(20):
        obs, r, dones, extras = env.step(torch.randn(8, env.num_actions, generator=g))
    assert obs["policy"].shape == (8, env.layouts["policy"].dim)
    assert bool(torch.isfinite(obs["policy"]).all() and torch.isfinite(obs["critic"]).all())
    assert r.shape == (8,) and dones.shape == (8,) and extras["time_outs"].shape == (8,)
    assert bool(torch.isfinite(r).all())


@pytest.mark.parametrize(
    "overrides,message",
    [
        ({"robot": "spot"}, "unknown robot"),
        ({"target_r_range_m": (-1.0, 3.0)}, "0 < low <= high"),
        ({"target_r_range_m": (0.0, 3.0)}, "0 < low <= high"),
        ({"target_r_range_m": (4.0, 3.0)}, "0 < low <= high"),
        ({"theta_tilde_range": (0.0, 1.5)}, "theta_tilde_range"),
        ({"task": "juggle"}, "unknown task"),
        ({"body_mode": "legs"}, "unknown body_mode"),
        ({"num_envs": 0}, "num_envs"),
        ({"stability_wait_s": 3.0}, "stability wait"),
        ({"body_action_scale": 1.5}, "body_action_scale"),
        ({"max_base_tilt_rad": 0.0}, "max_base_tilt_rad"),
        ({"max_base_tilt_rad": 4.0}, "max_base_tilt_rad"),
        ({"max_joint_overshoot_rad": -0.1}, "max_joint_overshoot_rad"),
        ({"max_joint_overshoot_rad": math.inf}, "max_joint_overshoot_rad"),
    ],
)
def test_invalid_config_fails_at_construction(overrides, message):
    with pytest.raises(ValueError, match=message):
        ThrowEnvCfg(**overrides)


def test_release_delay_must_be_whole_control_steps():
    with pytest.raises(ValueError, match="multiple of the control step"):
        make_env(timing=ThrowTiming(release_delay_s=0.03))


def test_config_round_trips_through_json():
    import json

    cfg = ThrowEnvCfg(robot="humanoid", task="general", target_r_range_m=(1.0, 5.0))
    data = json.loads(json.dumps(cfg.to_dict()))
    back = ThrowEnvCfg.from_dict(data)
    assert back == dataclasses.replace(cfg, rewards=cfg.resolved_rewards, actuator_model="paper", home_targets="pose")
    # The robot's home targets are recorded resolved (the quadruped's default: standing); a file
    # written before they were recorded was trained on the pose's own angles as targets.
    quad = ThrowEnvCfg().to_dict()
    assert quad["home_targets"] == "standing" and ThrowEnvCfg.from_dict(quad).robot_spec.home_targets == "standing"
    del quad["home_targets"]
    assert ThrowEnvCfg.from_dict(quad).robot_spec.home_targets == "pose"
    with pytest.raises(ValueError, match="unknown ThrowEnvCfg keys: nmu_envs"):
        ThrowEnvCfg.from_dict({**data, "nmu_envs": 3})


def test_a_config_written_with_the_timing_flat_reads_into_its_one_record():
    """Files written before the timing was one record (every shipped policy's, every run's
    config.json until then) held its fields flat, the jitter in the randomisation: read unchanged."""
    timing = ThrowTiming(release_delay_jitter_s=0.04, min_release_time_s=0.3, zero_actions_after_s=0.3)
    cfg = ThrowEnvCfg(timing=timing)
    data = cfg.to_dict()
    assert data["timing"] == timing.to_dict() and "release_delay_jitter_s" not in data["domain_randomization"]
    flat = {key: value for key, value in data.items() if key != "timing"}
    flat |= {key: value for key, value in timing.to_dict().items() if key != "release_delay_jitter_s"}
    flat["domain_randomization"] = {**data["domain_randomization"], "release_delay_jitter_s": 0.04}
    assert ThrowEnvCfg.from_dict(flat) == ThrowEnvCfg.from_dict(data)
    assert ThrowEnvCfg.from_dict(flat).timing == timing
    with pytest.raises(ValueError, match="gives the throw's timing twice: in env.timing and as min_release_time_s"):
        ThrowEnvCfg.from_dict({**data, "min_release_time_s": 0.3})
    with pytest.raises(ValueError, match="env.timing: min_release_time_s"):
        ThrowEnvCfg.from_dict({**flat, "min_release_time_s": 0.31})
    # What an env runs, and an export records: the jitter only with the randomisation on.
    assert cfg.run_timing == timing and ThrowEnvCfg(timing=timing, domain_randomization=NO_DR).run_timing == (
        timing.without_jitter()
    )


def test_rsl_rl_runner_collects_and_updates():
    from rsl_rl.runners import OnPolicyRunner

    env = ThrowEnv(ThrowEnvCfg(num_envs=16))
    train_cfg = {
        "num_steps_per_env": 8,
        "save_interval": 1000,
        "obs_groups": {"actor": ["policy"], "critic": ["critic"]},
        "algorithm": {
            "class_name": "PPO",
            "num_learning_epochs": 1,
            "num_mini_batches": 2,
            "learning_rate": 1e-3,
            "schedule": "fixed",
            "gamma": 0.99,
            "lam": 0.93,
            "entropy_coef": 0.0,
            "desired_kl": 0.01,
            "max_grad_norm": 1.0,
            "value_loss_coef": 1.0,
            "use_clipped_value_loss": True,
            "clip_param": 0.15,
            "optimizer": "adamw",
        },
        "actor": {
            "class_name": "MLPModel",
            "hidden_dims": [32, 32],
            "activation": "elu",
            "obs_normalization": True,
            "distribution_cfg": {"class_name": "GaussianDistribution", "init_std": 0.5},
        },
        "critic": {"class_name": "MLPModel", "hidden_dims": [32, 32], "activation": "elu", "obs_normalization": True},
    }
    runner = OnPolicyRunner(env, train_cfg, log_dir=None, device="cpu")
    runner.learn(num_learning_iterations=2)
    assert runner.current_learning_iteration >= 1


def test_reset_applies_a_new_difficulty_and_observes_it():
    env = make_env(num_envs=3)
    r_col = env.layouts["policy"].term("command").start + 3
    assert torch.allclose(env.get_observations()["policy"][:, r_col], torch.full((3,), 3.0))
    env.set_difficulty(target_r_range_m=(5.0, 5.0))
    obs = env.reset()
    assert torch.allclose(obs["policy"][:, r_col], torch.full((3,), 5.0))
    assert torch.equal(env.get_observations()["policy"], obs["policy"])
    assert torch.allclose(torch.linalg.vector_norm(env.state.target_pos_w, dim=1), torch.full((3,), 5.0), atol=1e-4)


def test_set_commands_and_payload():
    cfg = ThrowEnvCfg(num_envs=3, robot="humanoid", task="general", seed=2)
    env = ThrowEnv(cfg)
    env.reset()
    cmd = torch.tensor([[0.0, 0.0, 2.0], [0.5, math.pi / 2, 4.0], [1.0, 1.0, 3.0]])
    obs = env.set_commands(cmd)
    assert torch.equal(env.state.command, cmd)
    base = env.sim.state.base_pos_w.to(torch.float32)
    # Hand-computed: the first straight ahead on the ground, the second to the left at height 2 m,
    # the third straight up (base yaw is ~0 at reset).
    assert torch.allclose(env.state.target_pos_w[0], torch.tensor([base[0, 0] + 2.0, base[0, 1], 0.0]), atol=2e-3)
    assert torch.allclose(
        env.state.target_pos_w[1], torch.tensor([base[1, 0], base[1, 1] + 4.0 * math.sqrt(0.75), 2.0]), atol=5e-3
    )
    assert env.state.target_pos_w[2, 2] == pytest.approx(3.0)
    col = env.layouts["policy"].term("command").start
    assert torch.allclose(obs["policy"][1, col : col + 4], torch.tensor([0.5, 0.0, 1.0, 4.0]), atol=1e-6)
    with pytest.raises(ValueError, match="theta_tilde"):
        env.set_commands(torch.tensor([[1.5, 0.0, 2.0]] * 3))
    env.step(torch.zeros(3, env.num_actions))
    with pytest.raises(ValueError, match="start of episodes"):
        env.set_commands(cmd)
    body = env.sim.model.body(env.robot.base_body).id
    before = env.sim._mass[:, body].copy()
    env.add_payload(1.25)
    assert env.sim._mass[:, body] == pytest.approx(before + 1.25)
    with pytest.raises(ValueError, match="payload"):
        env.add_payload(-1.0)


def test_observation_switches_change_the_policy_group_only():
    from throwlab.tasks.throw.rewards import base_roll_rad

    base = ThrowEnv(ThrowEnvCfg(num_envs=2, seed=1))
    env = ThrowEnv(
        ThrowEnvCfg(num_envs=2, seed=1, observe_displacement=False, observe_ball_released=False, observe_body_roll=True)
    )
    names = [t.name for t in env.layouts["policy"].terms]
    assert "displacement_if_released" not in names and "ball_released" not in names and names[-1] == "base_roll"
    assert env.layouts["policy"].dim == base.layouts["policy"].dim - 1
    critic = [t.name for t in env.layouts["critic"].terms]
    assert {"displacement_if_released", "ball_released", "base_roll"} <= set(critic)
    assert critic[: len(names)] == names and env.layouts["critic"].dim == base.layouts["critic"].dim + 1
    assert base.layouts["critic"].dim == 83 and "base_roll" not in [t.name for t in base.layouts["critic"].terms]
    obs = env.step(0.3 * torch.ones(2, env.num_actions))[0]
    roll = env.layouts["policy"].term("base_roll").start
    assert torch.allclose(obs["policy"][:, roll], base_roll_rad(env.sim.state.base_quat_w).float(), atol=1e-6)
    env.set_difficulty(privileged_noise_blend=1.0)  # nothing to blend: no error, no change
    env.step(torch.zeros(2, env.num_actions))


def test_release_guidance_is_the_velocity_the_held_ball_lacks_in_the_command_frame():
    """The switch adds Δv (3, m/s) to the policy group only; at rest, for a target on the ground
    straight ahead, Δv is the minimum-speed throw from the held ball's position (no y component,
    equal to the one the ballistics give); releasing with v_ball + Δv hits the target; it is 0
    once the ball has left the hand."""
    from throwlab.ballistics import hitting_velocity

    env = make_env(num_envs=2, observe_release_guidance=True, target_r_range_m=(5.0, 5.0))
    base = make_env(num_envs=2)
    term = env.layouts["policy"].term("release_velocity_error")
    assert env.layouts["policy"].dim == base.layouts["policy"].dim + 3
    assert "release_velocity_error" not in [t.name for t in base.layouts["critic"].terms]
    s, st = env.sim.state, env.state
    dv = env.get_observations()["policy"][:, term.start : term.stop].double()
    assert float(st.command_yaw_rad.abs().max()) < 1e-3
    ball, vel = s.ball_pos_w.double(), s.ball_lin_vel_w.double()
    expected = hitting_velocity(ball, st.target_pos_w.double(), vel) - vel
    assert torch.allclose(dv, expected, atol=1e-4)
    assert float(dv[:, 1].abs().max()) < 0.05 and float(dv[:, 0].min()) > 3.0 and float(dv[:, 2].min()) > 3.0
    assert float(min_distance(ball, vel + dv, st.target_pos_w.double()).max()) < 1e-3
    # The command frame: a base turned by ψ₀ = 90° sees the same throw along its own x axis.
    st.command_yaw_rad[:] = math.pi / 2
    turned = env._compute_observations()["policy"][:, term.start : term.stop].double()
    assert torch.allclose(turned, torch.stack((expected[:, 1], -expected[:, 0], expected[:, 2]), -1), atol=1e-4)
    for a in throw_actions(env, release_at=3, steps=12):
        obs = env.step(a)[0]["policy"]
    assert bool(env.state.released.all()) and float(obs[:, term.start : term.stop].abs().max()) == 0.0


def test_release_guidance_in_the_target_frame_is_the_command_frames_turned_by_phi():
    """The target-frame switch adds the same Δv turned by −φ: for a target at φ its first entry is
    along the throw's azimuth and its second across it, so a target straight ahead (φ = 0) reads
    as the command frame does and one to the left (φ = 90°) reads (Δv_y, −Δv_x, Δv_z)."""
    env = make_env(
        num_envs=4,
        task="general",
        observe_release_guidance=True,
        observe_release_guidance_target_frame=True,
        target_r_range_m=(4.0, 4.0),
    )
    pol = env.layouts["policy"]
    c_term, t_term = pol.term("release_velocity_error"), pol.term("release_velocity_error_t")
    assert t_term.stop - t_term.start == 3 and pol.dim == make_env(num_envs=4, task="general").layouts["policy"].dim + 6
    phi = torch.tensor([0.0, math.pi / 2, math.pi, 2.5])
    obs = env.set_commands(torch.stack([torch.full((4,), 0.3), phi, torch.full((4,), 4.0)], dim=1))["policy"].double()
    dv_c, dv_t = obs[:, c_term.start : c_term.stop], obs[:, t_term.start : t_term.stop]
    c, s = torch.cos(phi.double()), torch.sin(phi.double())
    expected = torch.stack((c * dv_c[:, 0] + s * dv_c[:, 1], -s * dv_c[:, 0] + c * dv_c[:, 1], dv_c[:, 2]), -1)
    assert torch.allclose(dv_t, expected, atol=1e-5)
    assert torch.allclose(dv_t[0], dv_c[0], atol=1e-6)
    assert torch.allclose(dv_t[1], torch.stack((dv_c[1, 1], -dv_c[1, 0], dv_c[1, 2])), atol=1e-5)
    # At rest the throw's missing velocity points at the target: mostly along, little across.
    assert float(dv_t[:, 0].min()) > 2.0 and float(dv_t[:, 1].abs().max()) < 0.5 * float(dv_t[:, 0].min())
    # Off: not in the critic either (it follows from the critic's other terms).
    assert "release_velocity_error_t" not in [t.name for t in make_env(num_envs=4).layouts["critic"].terms]


def test_foot_pitch_observation_is_each_foots_world_pitch():
    """The switch adds one entry per foot: the world pitch of the foot geom, checked against the
    rotation matrix MuJoCo's own kinematics gives for the same pose (asin(−R[2, 0]))."""
    import mujoco

    env = ThrowEnv(ThrowEnvCfg(robot="humanoid", num_envs=2, seed=3, observe_foot_pitch=True))
    base = ThrowEnv(ThrowEnvCfg(robot="humanoid", num_envs=2, seed=3))
    term = env.layouts["policy"].term("foot_pitch_w")
    assert term.stop - term.start == 2 and env.layouts["policy"].dim == base.layouts["policy"].dim + 2
    assert "foot_pitch_w" not in [t.name for t in base.layouts["critic"].terms]
    assert env.layouts["critic"].dim == base.layouts["critic"].dim + 2
    obs = env.get_observations()["policy"]
    assert obs[:, term.start : term.stop].abs().max() < 0.05  # feet flat on the floor at rest
    gen = torch.Generator().manual_seed(0)
    for _ in range(12):  # swing the legs so that the feet leave the flat pose
        obs = env.step(torch.randn(2, env.num_actions, generator=gen).clamp(-2, 2))[0]["policy"]
    model, data = env.sim.model, None
    data = mujoco.MjData(model)
    for i in range(2):
        data.qpos[:] = env.sim._qpos[i]
        mujoco.mj_kinematics(model, data)
        for k, geom in enumerate(env.robot.foot_geoms):
            rot = data.geom(geom).xmat.reshape(3, 3)
            assert float(obs[i, term.start + k]) == pytest.approx(math.asin(-rot[2, 0]), abs=1e-5)
    assert obs[:, term.start : term.stop].abs().max() > 0.02
    # Hand-computed: yaw 1 rad then pitch 0.3 rad (q = q_z(1) q_y(0.3)) has pitch 0.3 whatever the yaw.
    from throwlab.tasks.throw.observations import foot_pitch_w_rad

    c1, s1, c2, s2 = math.cos(0.5), math.sin(0.5), math.cos(0.15), math.sin(0.15)
    q = torch.tensor([[c1 * c2, -s1 * s2, c1 * s2, s1 * c2]], dtype=torch.float64)
    assert float(foot_pitch_w_rad(q)) == pytest.approx(0.3, abs=1e-12)


def test_the_action_history_holds_the_actions_before_the_last_and_starts_at_zero():
    """observe_action_history: after actions a_0..a_4 the policy sees prev_action a_4 and the
    history (a_3, a_2, a_1), newest first; an episode starts with zeros; off, the layout lacks it."""
    env = ThrowEnv(ThrowEnvCfg(robot="humanoid", num_envs=2, num_threads=1, observe_action_history=True))
    a, hist = env.num_actions, env.layouts["policy"].term("action_history")
    prev = env.layouts["policy"].term("prev_action")
    assert hist.stop - hist.start == 3 * a
    actions = [torch.full((2, a), 0.01 * (k + 1)) for k in range(5)]
    for k, act in enumerate(actions):
        obs = env.step(act)[0]["policy"]
        if k == 0:
            assert float(obs[:, hist.start : hist.stop].abs().max()) == 0.0
    torch.testing.assert_close(obs[:, prev.start : prev.stop], actions[4])
    torch.testing.assert_close(obs[:, hist.start : hist.stop], torch.cat(actions[3:0:-1], dim=1))
    env.state.clear(torch.tensor([1]))
    assert float(env.state.action_history[1].abs().max()) == 0.0 and float(env.state.action_history[0].abs().min()) > 0
    assert "action_history" not in [t.name for t in ThrowEnv(ThrowEnvCfg(num_envs=1)).layouts["critic"].terms]


def test_every_observed_term_is_its_value_times_its_layout_scale(monkeypatch):
    """The env scales each term by its layout's scale (the deploy runtime does the same), not one
    term by name: with the base velocity's scale set to 0.5 in the term table, the policy and critic
    columns are 0.5 × the IMU velocity, and the joint velocities stay 0.1 × theirs."""
    from throwlab import obs_terms

    patched = tuple(
        dataclasses.replace(t, scale=0.5) if t.name == "base_lin_vel_b" else t for t in obs_terms.OBSERVATION_TERMS
    )
    monkeypatch.setattr(obs_terms, "OBSERVATION_TERMS", patched)
    env = ThrowEnv(ThrowEnvCfg(num_envs=4, seed=2, domain_randomization=DomainRandomizationCfg(enabled=False)))
    obs = env.step(0.5 * torch.randn(4, env.num_actions, generator=torch.Generator().manual_seed(1)))[0]
    s = env.sim.state
    for group in ("policy", "critic"):
        vel, qd = env.layouts[group].term("base_lin_vel_b"), env.layouts[group].term("joint_vel")
        assert vel.scale == 0.5
        torch.testing.assert_close(obs[group][:, vel.start : vel.stop], (0.5 * s.base_lin_vel_b).float())
        torch.testing.assert_close(obs[group][:, qd.start : qd.stop], (0.1 * s.joint_vel).float())
    assert float(s.base_lin_vel_b.abs().max()) > 1e-3


def test_staggered_episodes_end_at_their_drawn_steps_and_the_next_ones_run_their_length():
    """No release (zero actions): every episode times out at the episode length, so envs reset
    together end together; staggered, each env's current episode times out at the step drawn for
    it (uniform in 1..length, the clock unmoved) and the next one runs the full length again."""
    env = make_env(num_envs=6, episode_length_s=0.2, seed=5)  # 10 control steps
    length = env.max_episode_length
    assert length == 10

    def ends(env) -> list[list[int]]:
        """Each env's episode ends (the step counted from now) over two episode lengths."""
        out: list[list[int]] = [[] for _ in range(env.num_envs)]
        for k in range(1, 2 * length + 1):
            _, _, dones, extras = env.step(torch.zeros(env.num_envs, env.num_actions))
            assert bool(extras["time_outs"][dones.bool()].all())
            for i in dones.nonzero().flatten().tolist():
                out[i].append(k)
        return out

    assert ends(env) == [[length, 2 * length]] * 6
    env.reset()
    cut = torch.randint(1, length + 1, (6,), generator=torch.Generator().manual_seed(9)).tolist()
    env.stagger_episodes(torch.Generator().manual_seed(9))
    assert env.state.step.tolist() == [0] * 6 and env.state.cut_at_step.tolist() == cut
    assert len(set(cut)) > 1
    assert ends(env) == [[c, c + length] for c in cut]
