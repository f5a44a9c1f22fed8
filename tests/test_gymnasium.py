"""throwlab/Throw-v0 through Gymnasium: its checker, the batched env underneath, a PPO loop on it."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.utils.env_checker import check_env

import throwlab.gymnasium_env as tg
from throwlab.tasks.throw import ThrowEnv, ThrowEnvCfg

pytestmark = pytest.mark.filterwarnings("ignore::UserWarning")  # the checker's advice on unbounded Boxes


def test_importing_throwlab_registers_the_env_by_name_without_importing_it():
    """In a fresh interpreter: ``import throwlab`` registers throwlab/Throw-v0 (Gymnasium's
    ``register_envs`` convention) without importing torch, MuJoCo or the env; ``gym.make`` then
    imports and builds it."""
    import subprocess
    import sys

    code = (
        "import sys, gymnasium as gym, throwlab\n"
        "gym.register_envs(throwlab)\n"
        "spec = gym.spec('throwlab/Throw-v0')\n"
        "print(spec.entry_point, 'torch' in sys.modules, 'mujoco' in sys.modules, 'throwlab.gymnasium_env' in sys.modules)\n"
        "env = gym.make('throwlab/Throw-v0', robot='humanoid', task='general')\n"
        "print(type(env.unwrapped).__name__, env.observation_space.shape[0] > 0)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert out == ["throwlab.gymnasium_env:ThrowGymEnv", "False", "False", "False", "ThrowGymEnv", "True"]


def test_single_env_passes_gymnasiums_checker_and_reports_the_time_limit_as_truncation():
    """Gymnasium's checker, rendering included, passes with only the warnings docs/environment.md
    explains (an unbounded observation Box; an action Box that is each joint's reach, not [-1, 1])."""
    import warnings

    env = gym.make(tg.ENV_ID, robot="quadruped_arm", task="distance", render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped)
    said = {str(w.message) for w in caught}
    expected = ("minimum value is -infinity", "maximum value is infinity", "symmetric and normalized space")
    assert said and all(any(e in m for e in expected) for m in said), said
    obs, info = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape and info["critic"].shape[0] > obs.shape[0]
    # Release column 0 (< 1): never released, so the episode runs to the 5 s (250-step) limit.
    hold = np.zeros(env.action_space.shape, dtype=np.float32)
    flags = [env.step(hold)[2:4] for _ in range(250)]
    assert all(not t and not tr for t, tr in flags[:-1])
    terminated, truncated = flags[-1]
    assert truncated and not terminated
    # The action space: per joint, what reaches its range from home; the release column [0, 2].
    low, high = env.action_space.low, env.action_space.high
    assert (low[:-1] < 0).all() and (high[:-1] > 0).all() and (low[-1], high[-1]) == tg.RELEASE_ACTION_RANGE
    inner = env.unwrapped.env
    elbow = list(inner.action_joint_names).index("joint_3")
    j = int(inner.action_joint_ids[elbow])
    reach = float(inner.home_joint_pos[j] + high[elbow] * inner.action_scale_rad[elbow])
    assert reach == pytest.approx(float(inner.joint_limits[j, 1]), abs=1e-5)


def test_vector_env_is_the_batched_throwenv_with_same_step_resets():
    envs = gym.make_vec(tg.ENV_ID, num_envs=4, robot="humanoid", task="general", target_r_range_m=(1.0, 5.0))
    assert isinstance(envs, tg.ThrowVectorEnv) and envs.metadata["autoreset_mode"] == gym.vector.AutoresetMode.SAME_STEP
    ref = ThrowEnv(ThrowEnvCfg(robot="humanoid", task="general", target_r_range_m=(1.0, 5.0), num_envs=4, seed=3))
    ref.report_final_observations = True
    obs, _ = envs.reset(seed=3)
    np.testing.assert_array_equal(obs, ref.reset()["policy"].numpy())
    rng = np.random.default_rng(0)
    ended = 0
    for _ in range(120):
        a = rng.normal(0.0, 1.0, envs.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = envs.step(a)
        ref_obs, ref_reward, ref_dones, extras = ref.step(torch.as_tensor(a))
        np.testing.assert_array_equal(obs, ref_obs["policy"].numpy())
        np.testing.assert_array_equal(reward, ref_reward.numpy())
        done = terminated | truncated
        np.testing.assert_array_equal(done, ref_dones.numpy().astype(bool))
        if done.any():
            ended += int(done.sum())
            final = info["final_obs"]
            np.testing.assert_array_equal(final[done], extras["final_observations"]["policy"].numpy()[done])
            assert np.isnan(final[~done]).all() and (info["_final_obs"] == done).all()
            # The returned observation is the next episode's first: its time-since-reset is 0.
            t_col = ref.layouts["critic"].term("time_since_reset").start
            assert (info["critic"][done, t_col] == 0).all()
    assert ended > 0  # random humanoid actions end episodes (falls) within 120 steps


def test_the_vector_env_renders_a_frame_per_env_each_framed_on_its_own_throw():
    """``render_mode="rgb_array"``: one frame per env (or the first ``render_envs``), env i's the
    single env's framing of the batch's env i: frames of envs at different targets differ."""
    envs = gym.make_vec(tg.ENV_ID, num_envs=3, robot="humanoid", task="general", render_mode="rgb_array", render_envs=2)
    envs.reset(seed=1)
    frames = envs.render()
    assert len(frames) == 2 and all(f.shape == (480, 640, 3) and f.dtype == np.uint8 for f in frames)
    assert np.abs(frames[0].astype(int) - frames[1].astype(int)).mean() > 0.5  # each env's own target and camera
    assert envs.metadata["render_fps"] == 50
    red = [int(((f[..., 0] > 150) & (f[..., 1] < 80) & (f[..., 2] < 80)).sum()) for f in frames]
    assert min(red) > 0  # each frame shows its target
    envs.close()
    assert gym.make_vec(tg.ENV_ID, num_envs=2, robot="humanoid").render() is None
    with pytest.raises(ValueError, match="render_envs must be 1-2"):
        tg.ThrowVectorEnv(num_envs=2, robot="humanoid", render_mode="rgb_array", render_envs=3)


def test_a_cleanrl_style_ppo_loop_trains_through_the_vector_env():
    """Three updates of a minimal PPO (GAE, clipped surrogate, value loss) on 8 envs × 16 steps."""
    torch.manual_seed(0)
    envs = gym.make_vec(tg.ENV_ID, num_envs=8, robot="quadruped_arm", task="distance")
    n_obs, n_act = envs.single_observation_space.shape[0], envs.single_action_space.shape[0]
    actor = torch.nn.Sequential(torch.nn.Linear(n_obs, 32), torch.nn.Tanh(), torch.nn.Linear(32, n_act))
    critic = torch.nn.Sequential(torch.nn.Linear(n_obs, 32), torch.nn.Tanh(), torch.nn.Linear(32, 1))
    log_std = torch.nn.Parameter(torch.full((n_act,), -0.5))
    params = [*actor.parameters(), *critic.parameters(), log_std]
    before = [p.detach().clone() for p in params]
    opt = torch.optim.Adam(params, lr=3e-4)
    low, high = (torch.as_tensor(b) for b in (envs.single_action_space.low, envs.single_action_space.high))
    obs = torch.as_tensor(envs.reset(seed=0)[0])
    steps, gamma, lam = 16, 0.99, 0.95
    for _ in range(3):
        buf = {k: [] for k in ("obs", "act", "logp", "rew", "done", "val")}
        for _ in range(steps):
            with torch.no_grad():
                dist = torch.distributions.Normal(actor(obs), log_std.exp())
                act = dist.sample()
                buf["logp"].append(dist.log_prob(act).sum(-1))
                buf["val"].append(critic(obs).squeeze(-1))
            next_obs, rew, term, trunc, _ = envs.step(torch.clamp(act, low, high).numpy())
            buf["obs"].append(obs)
            buf["act"].append(act)
            buf["rew"].append(torch.as_tensor(rew))
            buf["done"].append(torch.as_tensor(term | trunc, dtype=torch.float32))
            obs = torch.as_tensor(next_obs)
        with torch.no_grad():
            next_val = critic(obs).squeeze(-1)
        adv, last = torch.zeros(steps, envs.num_envs), torch.zeros(envs.num_envs)
        for t in reversed(range(steps)):
            nv = next_val if t == steps - 1 else buf["val"][t + 1]
            delta = buf["rew"][t] + gamma * nv * (1 - buf["done"][t]) - buf["val"][t]
            last = delta + gamma * lam * (1 - buf["done"][t]) * last
            adv[t] = last
        ret = adv + torch.stack(buf["val"])
        b_obs, b_act = torch.stack(buf["obs"]).flatten(0, 1), torch.stack(buf["act"]).flatten(0, 1)
        b_logp, b_adv, b_ret = torch.stack(buf["logp"]).flatten(), adv.flatten(), ret.flatten()
        for _ in range(2):
            dist = torch.distributions.Normal(actor(b_obs), log_std.exp())
            ratio = (dist.log_prob(b_act).sum(-1) - b_logp).exp()
            a = (b_adv - b_adv.mean()) / (b_adv.std() + 1e-8)
            pg = -torch.min(ratio * a, torch.clamp(ratio, 0.8, 1.2) * a).mean()
            loss = pg + 0.5 * ((critic(b_obs).squeeze(-1) - b_ret) ** 2).mean()
            opt.zero_grad()
            loss.backward()
            opt.step()
        assert torch.isfinite(loss)
    assert all(not torch.equal(p, q) for p, q in zip(params, before, strict=True))


def test_bad_arguments_are_one_line_errors():
    with pytest.raises(ValueError, match="Throw-v0: .*no_such_field"):
        gym.make(tg.ENV_ID, no_such_field=1)
    with pytest.raises(ValueError, match="unknown robot|robot"):
        gym.make_vec(tg.ENV_ID, num_envs=2, robot="spot")
    with pytest.raises(ValueError, match="render_mode must be None or 'rgb_array', got 'ansi'"):
        tg.ThrowGymEnv(render_mode="ansi")


def test_bad_actions_are_one_line_errors_in_the_callers_shapes():
    env = gym.make(tg.ENV_ID, robot="humanoid", task="general").unwrapped
    env.reset(seed=0)
    n = env.action_space.shape[0]
    with pytest.raises(ValueError, match=rf"actions must have shape \({n},\) .*got \(1, {n}\)"):
        env.step(np.zeros((1, n)))
    bad = np.zeros(n)
    bad[2] = np.nan
    with pytest.raises(ValueError, match=r"the actions hold NaN or Inf \(at \[2\]\)"):
        env.step(bad)
    with pytest.raises(ValueError, match="actions must be numbers"):
        env.step(["a"] * n)
    envs = gym.make_vec(tg.ENV_ID, num_envs=3, robot="humanoid", task="general")
    envs.reset(seed=0)
    with pytest.raises(ValueError, match=rf"actions must have shape \(3, {n}\) .*got \(2, {n}\)"):
        envs.step(np.zeros((2, n)))


def test_rgb_array_frames_record_a_video_and_an_unthrown_target_reports_no_error(tmp_path):
    """render_mode="rgb_array" renders each step's robot and target (frames differ as it moves)
    for Gymnasium's RecordVideo; an episode that ends without a throw reports E and the release
    speed as NaN, not 0."""
    from gymnasium.wrappers import RecordVideo

    env = gym.make(tg.ENV_ID, robot="humanoid", task="general", render_mode="rgb_array", episode_length_s=0.5)
    env.reset(seed=0)
    assert env.metadata["render_fps"] == 50  # one frame per 20 ms control step
    first = env.render()
    assert first.shape == (*tg.RENDER_SIZE, 3) and first.dtype == np.uint8 and first.std() > 10
    rng = np.random.default_rng(0)
    for _ in range(10):
        env.step(np.clip(rng.normal(0, 1, env.action_space.shape), 0, 0.9).astype(np.float32))
    assert np.abs(env.render().astype(int) - first.astype(int)).mean() > 0.5  # the robot moved
    env.close()
    video = RecordVideo(
        gym.make(tg.ENV_ID, robot="humanoid", task="general", render_mode="rgb_array", episode_length_s=0.3),
        str(tmp_path),
        episode_trigger=lambda episode: True,
        disable_logger=True,
    )
    video.reset(seed=0)
    hold = np.zeros(video.action_space.shape, dtype=np.float32)  # release column 0: never thrown
    done, info = False, {}
    while not done:
        _, _, terminated, truncated, info = video.step(hold)
        done = terminated or truncated
    video.close()
    assert not info["thrown"] and np.isnan(info["throw_error_m"]) and np.isnan(info["release_speed_mps"])
    assert [p.suffix for p in tmp_path.iterdir()] == [".mp4"] and next(tmp_path.iterdir()).stat().st_size > 1000
