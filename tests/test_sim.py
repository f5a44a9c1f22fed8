"""The batched simulator on real MuJoCo physics."""

import numpy as np
import pytest
import torch

from throwlab.sim import Simulator
from throwlab.sim.mujoco_cpu import MujocoBatchSim


@pytest.fixture(scope="module", params=["quadruped_arm", "humanoid"])
def sim(request):
    return MujocoBatchSim(request.param, 4)


def test_implements_protocol_and_shapes(sim):
    assert isinstance(sim, Simulator)
    s = sim.state
    n, nu = sim.num_envs, sim.num_actuators
    assert s.joint_pos.shape == (n, nu) and s.joint_vel.shape == (n, nu)
    for name in ("base_pos_w", "base_lin_vel_b", "hand_pos_w", "ball_pos_w", "ball_lin_vel_w"):
        assert getattr(s, name).shape == (n, 3)
    assert s.foot_floor_contacts.shape == (n, len(sim.robot.foot_geoms))


def test_state_is_zero_copy(sim):
    before = sim.state.joint_pos
    sim.reset(torch.arange(sim.num_envs))
    sim.set_joint_targets(sim.home_joint_pos.expand(sim.num_envs, -1).clone())
    sim.step(4)
    assert sim.state.joint_pos.data_ptr() == before.data_ptr()
    assert np.shares_memory(sim.state.ball_pos_w.numpy(), sim.batch.bind("qpos"))


def test_ball_stays_in_hand_until_released_then_flies(sim):
    ids = torch.arange(sim.num_envs)
    offset = torch.zeros(sim.num_envs, sim.num_actuators, dtype=torch.float64)
    sim.reset(ids, joint_pos_offset=offset)
    targets = sim.home_joint_pos.expand(sim.num_envs, -1).clone()
    # Swing the throwing arm: the ball must follow the hand.
    arm = [sim.robot.actuated_joints.index(j) for j in sim.robot.arm_joints]
    targets[:, arm[1]] += 0.5
    sim.set_joint_targets(targets)
    s = sim.state
    start = s.hand_pos_w.clone()
    for _ in range(25):
        assert not sim.step(4).any()
        assert torch.all(torch.linalg.vector_norm(s.ball_pos_w - s.hand_pos_w, dim=1) < 0.01)
    assert torch.all(torch.linalg.vector_norm(s.hand_pos_w - start, dim=1) > 0.02)
    sim.release_ball(torch.tensor([0]))
    z0 = s.ball_pos_w[:, 2].clone()
    for _ in range(10):
        sim.step(4)
    assert s.ball_held[0] == 0 and torch.all(s.ball_held[1:] == 1)
    # Env 0's ball fell away from the hand; the others still hold theirs.
    # (The humanoid's lowered hand is 6 cm above the floor, so its ball can only drop ~2.6 cm.)
    assert torch.linalg.vector_norm(s.ball_pos_w[0] - s.hand_pos_w[0]) > 0.02
    assert s.ball_pos_w[0, 2] < z0[0] - 0.02
    assert torch.all(torch.linalg.vector_norm(s.ball_pos_w[1:] - s.hand_pos_w[1:], dim=1) < 0.01)
    # Reset puts the ball back in the hand.
    sim.reset(torch.tensor([0]))
    assert s.ball_held[0] == 1
    assert torch.linalg.vector_norm(s.ball_pos_w[0] - s.hand_pos_w[0]) < 1e-6


def test_reset_perturbs_selected_envs_and_moves_ball_with_hand(sim):
    ids = torch.tensor([1, 3])
    offset = torch.zeros(2, sim.num_actuators, dtype=torch.float64)
    arm = [sim.robot.actuated_joints.index(j) for j in sim.robot.arm_joints]
    offset[:, arm] = 0.3
    sim.reset(torch.arange(sim.num_envs))
    sim.reset(ids, joint_pos_offset=offset, base_lin_vel_w=torch.full((2, 3), 0.05, dtype=torch.float64))
    s = sim.state
    rest = sim.rest_joint_pos
    assert torch.allclose(
        s.joint_pos[1, arm], torch.clamp(rest[arm] + 0.3, max=sim.joint_pos_limits[arm, 1]), atol=1e-9
    )
    assert torch.allclose(s.joint_pos[0], s.joint_pos[2])  # untouched envs equal
    assert torch.allclose(s.base_lin_vel_w[3], torch.full((3,), 0.05, dtype=torch.float64))
    assert torch.linalg.vector_norm(s.ball_pos_w[1] - s.hand_pos_w[1]) < 1e-6
    assert torch.linalg.vector_norm(s.hand_pos_w[1] - s.hand_pos_w[0]) > 0.05


def test_per_env_base_mass(sim):
    nominal = sim.nominal_base_mass_kg
    sim.set_base_mass(torch.tensor([0, 1]), torch.tensor([nominal - 0.5, nominal + 0.5]))
    mass = sim.batch.expand("body_mass")[:, sim.model.body(sim.robot.base_body).id]
    assert mass[0] == pytest.approx(nominal - 0.5) and mass[1] == pytest.approx(nominal + 0.5)
    assert mass[2] == pytest.approx(nominal)
    with pytest.raises(ValueError):
        sim.set_base_mass(torch.tensor([0]), torch.tensor([-1.0]))


def test_divergence_is_detected_per_env():
    sim = MujocoBatchSim("quadruped_arm", 3)
    sim.reset(torch.arange(3))
    qvel = sim.batch.bind("qvel")
    qvel[1, 6] = 1e12  # a joint velocity no integrator survives
    sim.set_joint_targets(sim.home_joint_pos.expand(3, -1).clone())
    diverged = sim.step(4)
    assert diverged.tolist() == [False, True, False]
    assert sim.divergences_total == 1
    sim.reset(torch.tensor([1]))
    assert not sim.step(4).any()


def test_an_env_reset_after_diverging_is_caught_diverging_again_even_at_once():
    # MuJoCo resets a diverging simulation itself and counts one warning; the reset must clear
    # the counter (as mj_resetData does) or the next divergence leaves it at one, unseen.
    sim = MujocoBatchSim("quadruped_arm", 3)
    sim.set_joint_targets(sim.home_joint_pos.expand(3, -1).clone())
    for settle_steps in (0, 1, 0):
        for _ in range(settle_steps):
            assert not sim.step(4).any()
        sim.batch.bind("qvel")[1, 6] = 1e12
        assert sim.step(4).tolist() == [False, True, False]
        sim.reset(torch.tensor([1]))
    assert sim.divergences_total == 3


def test_contact_flags_detect_a_fallen_robot():
    sim = MujocoBatchSim("quadruped_arm", 2)
    sim.reset(torch.arange(2))
    assert not sim.state.nonfoot_contact.any()
    # Drop env 1 on its side from 0.4 m: its trunk and legs hit the floor.
    qpos = sim.batch.bind("qpos")
    qpos[1, 2] = 0.4
    qpos[1, 3:7] = [0.7071068, 0.7071068, 0.0, 0.0]
    sim.set_joint_targets(sim.home_joint_pos.expand(2, -1).clone())
    touched = torch.zeros(2, dtype=torch.bool)
    for _ in range(25):
        assert not sim.step(4).any()
        touched |= sim.state.nonfoot_contact
    assert touched.tolist() == [False, True]
    assert torch.all(sim.state.foot_floor_contacts[0] >= 1)


def test_bad_arguments_are_clear_errors():
    with pytest.raises(ValueError, match="num_envs"):
        MujocoBatchSim("humanoid", 0)
    with pytest.raises(ValueError, match="unknown robot"):
        MujocoBatchSim("atlas", 1)
    sim = MujocoBatchSim("humanoid", 2)
    with pytest.raises(ValueError, match="targets must be"):
        sim.set_joint_targets(torch.zeros(2, 3))


def test_all_cpus_means_the_cpus_this_process_may_use(monkeypatch):
    """ "0: all CPUs" resolves to OMP_NUM_THREADS where set (Ray sets it to a task's CPU share), else
    the affinity mask: a 1-CPU Ray task's physics and PPO threads are one, not the machine's."""
    import os

    from throwlab.cpus import usable_cpus
    from throwlab.sim.mujoco_cpu import MujocoBatchSim

    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert usable_cpus() == len(os.sched_getaffinity(0))
    monkeypatch.setenv("OMP_NUM_THREADS", "1")
    assert usable_cpus() == 1
    assert MujocoBatchSim("humanoid", 4).batch.nthread == 1
    assert MujocoBatchSim("humanoid", 4, num_threads=3).batch.nthread == 3
    monkeypatch.setenv("OMP_NUM_THREADS", "two")
    assert usable_cpus() == len(os.sched_getaffinity(0))
