"""MuJoCo Warp backend vs the CPU backend, on Warp's CPU device (no GPU needed).

Slow (Warp compiles its kernels for the CPU on first use, ~2-4 min on 2 cores); needs the
``gpu`` extra (part of ``.[dev]``, which ``.ci/run`` installs).
"""

from __future__ import annotations

import math

import pytest
import torch

pytest.importorskip("mujoco_warp", reason="the MuJoCo Warp backend needs the gpu extra")

from throwlab.sim import make_simulator  # noqa: E402
from throwlab.sim.mujoco_cpu import MujocoBatchSim  # noqa: E402
from throwlab.sim.mujoco_warp import MujocoWarpSim  # noqa: E402
from throwlab.tasks.throw import ThrowEnv, ThrowEnvCfg  # noqa: E402

pytestmark = pytest.mark.slow

NUM_WORLDS = 64


@pytest.fixture(scope="module")
def sims():
    return (
        MujocoBatchSim("quadruped_arm", NUM_WORLDS, num_threads=1),
        MujocoWarpSim("quadruped_arm", NUM_WORLDS, device="cpu"),
    )


def test_state_views_and_commands_match_the_cpu_backend(sims):
    cpu, warp = sims
    assert warp.device == torch.device("cpu") and warp.physics_dt_s == cpu.physics_dt_s
    assert torch.equal(warp.home_joint_pos, cpu.home_joint_pos)
    assert torch.equal(warp.joint_pos_limits, cpu.joint_pos_limits)
    assert warp.ball_radius_m == cpu.ball_radius_m and warp.nominal_base_mass_kg == cpu.nominal_base_mass_kg
    ids = torch.arange(NUM_WORLDS)
    offset = 0.05 * torch.randn(NUM_WORLDS, cpu.num_actuators, generator=torch.Generator().manual_seed(1))
    cpu.reset(ids, joint_pos_offset=offset.double())
    warp.reset(ids, joint_pos_offset=offset)
    for name in ("base_pos_w", "base_quat_w", "joint_pos", "hand_pos_w", "ball_pos_w", "foot_quat_w"):
        assert torch.allclose(getattr(warp.state, name).double(), getattr(cpu.state, name), atol=1e-5), name
    assert torch.equal(warp.state.foot_floor_contacts.double(), cpu.state.foot_floor_contacts)
    # The views are live: a command changes what the state shows after a step.
    before = warp.state.ball_pos_w[:4].clone()
    warp.release_ball(ids[:2])
    assert not bool(warp.state.ball_held[0]) and bool(warp.state.ball_held[2])
    warp.set_base_mass(ids[:1], torch.tensor([cpu.nominal_base_mass_kg + 5.0]))
    assert float(warp._mass[0, warp._adr.base_body]) == pytest.approx(cpu.nominal_base_mass_kg + 5.0)
    assert float(warp._mass[1, warp._adr.base_body]) == pytest.approx(cpu.nominal_base_mass_kg)
    warp.step(4)
    assert not torch.equal(warp.state.ball_pos_w[:4], before)
    with pytest.raises(ValueError, match="targets must be"):
        warp.set_joint_targets(torch.zeros(3, 3))
    with pytest.raises(ValueError, match="cpu' or 'cuda"):
        MujocoWarpSim("quadruped_arm", 1, device="mps")
    with pytest.raises(ValueError, match="mujoco_cpu backend runs on device 'cpu'"):
        make_simulator("mujoco_cpu", "quadruped_arm", 1, device="cuda")


def test_qpos_parity_after_200_physics_steps(sims):
    """Same states and actions: after 200 physics steps (50 control steps of 4), qpos agrees within
    1e-3 for >= 95 % of the worlds (float32 Warp vs float64 C MuJoCo)."""
    cpu, warp = sims
    ids = torch.arange(NUM_WORLDS)
    g = torch.Generator().manual_seed(0)
    offset = 0.02 * torch.randn(NUM_WORLDS, cpu.num_actuators, generator=g, dtype=torch.float64)
    cpu.reset(ids, joint_pos_offset=offset)
    warp.reset(ids, joint_pos_offset=offset)
    warp.set_base_mass(ids, torch.full((NUM_WORLDS,), warp.nominal_base_mass_kg))
    home = cpu.home_joint_pos
    for _ in range(50):  # a new target every control step, like a policy
        targets = home + 0.05 * torch.randn(NUM_WORLDS, cpu.num_actuators, generator=g, dtype=torch.float64)
        cpu.set_joint_targets(targets)
        warp.set_joint_targets(targets.float())
        assert not bool(cpu.step(4).any()) and not bool(warp.step(4).any())
    err = (torch.from_numpy(cpu._qpos) - warp._qpos.double()).abs().max(dim=1).values
    share = float((err < 1e-3).double().mean())
    assert share >= 0.95, f"only {share:.0%} of worlds within 1e-3 (errors {err.tolist()})"
    assert float(err.median()) < 1e-4


def test_env_statistics_agree_on_a_random_action_rollout():
    """ThrowEnv on either backend, same seed and random actions: reward, throws, falls and the
    throw error agree within sampling noise (task code is unchanged: the env takes the backend
    from its config)."""
    num_envs, steps = 48, 60
    stats = {}
    for backend in ("mujoco_cpu", "mujoco_warp"):
        env = ThrowEnv(ThrowEnvCfg(num_envs=num_envs, seed=0, sim_backend=backend, sim_device="cpu", num_threads=1))
        g = torch.Generator().manual_seed(0)
        rewards = []
        for _ in range(steps):
            _, reward, _, _ = env.step(0.5 * torch.randn(num_envs, env.num_actions, generator=g))
            rewards.append(reward.double())
        s = env.stats
        stats[backend] = (torch.cat(rewards), s.episodes, s.throws, s.falls, s.throw_error_sum_m / max(s.throws, 1))
    (r_c, ep_c, th_c, fa_c, e_c), (r_w, ep_w, th_w, fa_w, e_w) = stats["mujoco_cpu"], stats["mujoco_warp"]
    assert ep_c > 20 and th_c > 10  # the rollout has episodes to compare
    se = math.sqrt(float(r_c.var()) / r_c.numel() + float(r_w.var()) / r_w.numel())
    assert abs(float(r_c.mean() - r_w.mean())) < 3 * se
    for a, b, n in ((ep_c, ep_w, ep_c), (th_c, th_w, th_c), (fa_c, fa_w, ep_c)):
        assert abs(a - b) <= 3 * math.sqrt(max(n, 1)) + 1, (a, b)
    assert abs(e_c - e_w) < 0.1 * e_c


def test_cli_trains_and_benches_on_the_warp_backend(tmp_path, capsys):
    """`throwlab train --sim warp` runs the same trainer on MuJoCo Warp (task code unchanged); the
    saved policy evaluates on the CPU backend; `bench env --sim warp` reports; no GPU: one line."""
    import json

    from throwlab.cli import main
    from throwlab.policies import load_policy

    run = tmp_path / "run"
    args = ["train", "--sim", "warp", "--device", "cpu", "--num-envs", "8", "--max-iterations", "1"]
    assert main([*args, "--run-dir", str(run)]) == 0
    assert json.loads((run / "config.json").read_text())["env"]["sim_backend"] == "mujoco_warp"
    assert load_policy(run / "policy.pt").env_cfg.sim_backend == "mujoco_cpu"
    bench = ["bench", "env", "--sim", "warp", "--device", "cpu", "--num-envs", "4"]
    assert main([*bench, "--rounds", "1", "--steps-per-round", "2"]) == 0
    out = capsys.readouterr().out
    assert "sim=mujoco_warp device=cpu envs=4" in out and "ThrowEnv" in out
    assert main(["bench", "parity", "--worlds", "8"]) == 0
    assert "parity quadruped_arm: C MuJoCo vs MuJoCo Warp (CPU device), 8 worlds" in capsys.readouterr().out
    if not __import__("warp").is_cuda_available():
        assert main([*args[:3], "--device", "cuda", "--run-dir", str(tmp_path / "r2")]) == 2
        assert "Warp finds no CUDA device" in capsys.readouterr().err


def test_bench_gpu_measures_speed_parity_and_training_in_one_table(tmp_path, capsys):
    """The GPU check at tiny sizes on Warp's CPU device: every part runs and lands in the JSON and table."""
    import json

    from throwlab.cli import main
    from throwlab.presets import make_preset

    out = tmp_path / "gpu" / "cpu.json"
    args = ["bench", "gpu", "--device", "cpu", "--sizes", "4", "8", "--rounds", "1", "--steps-per-round", "2"]
    assert main([*args, "--parity-worlds", "2", "--train-envs", "8", "--train-iterations", "1", "--out", str(out)]) == 0
    result = json.loads(out.read_text())
    assert [r["num_envs"] for r in result["env"]] == [4, 8] and all(r["env_steps_per_s"] > 0 for r in result["env"])
    assert result["parity"]["num_worlds"] == 2 and result["parity"]["share_within_1e3"] == 1.0
    train = result["train"]
    steps_per_env = make_preset("quadruped_arm-distance-full", paper=True).ppo.num_steps_per_env
    assert train["num_envs"] == 8 and train["iterations"] == 1 and train["env_steps"] == 8 * steps_per_env
    text = capsys.readouterr().out
    assert (
        "| ThrowEnv, 8 envs |" in text and "| parity C MuJoCo vs Warp, 2 worlds" in text and "--paper, 8 envs" in text
    )
    assert main(["bench", "gpu", "--sizes", "0"]) == 2
