"""Gymnasium's API over :class:`~throwlab.tasks.throw.ThrowEnv`: ``throwlab/Throw-v0``.

```python
import gymnasium as gym
import throwlab  # registers throwlab/Throw-v0 (gym.register_envs(throwlab) keeps linters quiet)

env = gym.make("throwlab/Throw-v0", robot="humanoid", task="general")            # one env
envs = gym.make_vec("throwlab/Throw-v0", num_envs=64, robot="quadruped_arm")      # one batched ThrowEnv
```

Keyword arguments are :class:`~throwlab.tasks.throw.ThrowEnvCfg` fields (``robot``, ``task``,
``body_mode``, ``target_r_range_m``, ...). The observation is the policy group (what a robot can
compute, with its training noise); ``info["critic"]`` holds the critic group (privileged) for
asymmetric actor-critic methods. The reward is the paper's (:data:`throwlab.tasks.throw.rewards.REWARD_TERMS`).

**Actions** (one per driven joint, then release): joint target = home + a · scale, clipped to the
joint's range, so the action space is, per joint, the interval that reaches its range from home
(beyond it nothing changes); the last column commands the release where it exceeds 1, so its
interval is [0, 2].

**Episodes.** ``terminated``: the throw was scored and its stability wait passed, or the robot fell;
``truncated``: the 5 s time limit (or a diverged simulation, which the env counts and resets). The
vector env resets ended episodes in the same step (``AutoresetMode.SAME_STEP``: the returned
observation starts the next episode; ``info["final_obs"]`` and ``info["final_info"]`` hold the
ended ones'), as Isaac Lab's envs do; the single env returns the final observation and starts a
new episode on :meth:`reset`. ``reset(seed=s)`` rebuilds the env with ``seed = s`` (targets, domain
randomisation and observation noise all follow it), so equal seeds give equal episodes.
"""

from __future__ import annotations

from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from throwlab import GYMNASIUM_ENV_ID
from throwlab.tasks.throw import ThrowEnv, ThrowEnvCfg

ENV_ID = GYMNASIUM_ENV_ID
RENDER_SIZE = (480, 640)
"""(height, width) of a rendered frame (pixels)."""
RELEASE_ACTION_RANGE = (0.0, 2.0)
"""The release column's interval: it commands the release above 1 (ThrowEnv's threshold)."""


def action_bounds(env: ThrowEnv) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) per action: a joint's (limit − home) / scale at full body-action scale, and
    :data:`RELEASE_ACTION_RANGE` for the release column."""
    ids = env.action_joint_ids
    home = env.home_joint_pos[ids]
    limits = env.joint_limits[ids]
    scale = env.action_scale_rad
    low = ((limits[:, 0] - home) / scale).numpy()
    high = ((limits[:, 1] - home) / scale).numpy()
    return (
        np.append(low, RELEASE_ACTION_RANGE[0]).astype(np.float32),
        np.append(high, RELEASE_ACTION_RANGE[1]).astype(np.float32),
    )


def _make_throw_env(num_envs: int, seed: int, kwargs: dict[str, Any]) -> ThrowEnv:
    try:
        cfg = ThrowEnvCfg(**{**kwargs, "num_envs": num_envs, "seed": seed})
    except TypeError as err:  # an argument that is not a ThrowEnvCfg field
        raise ValueError(f"{ENV_ID}: {err}") from None
    env = ThrowEnv(cfg)
    env.report_final_observations = True
    return env


def _numpy(t: torch.Tensor) -> np.ndarray:
    return t.detach().cpu().numpy()


OUTCOME_INFO = ("thrown", "throw_error_m", "stable", "fell", "release_speed_mps", "target_r_m", "timed_out")
"""The :class:`~throwlab.tasks.throw.state.EpisodeOutcomes` fields reported in an ended episode's info."""


def _outcome_info(outcomes, rows: slice) -> dict[str, np.ndarray]:
    """The ended episodes' outcomes (:data:`OUTCOME_INFO`) for ``rows``; E and the release speed
    NaN where nothing was thrown (a throw that did not happen has no error)."""
    info = {name: _numpy(getattr(outcomes, name))[rows] for name in OUTCOME_INFO}
    for name in ("throw_error_m", "release_speed_mps"):
        info[name] = np.where(info["thrown"], info[name], np.nan).astype(np.float32)
    return info


def _checked_actions(actions: Any, shape: tuple[int, ...]) -> torch.Tensor:
    """``actions`` as a float32 tensor of ``shape``; a one-line error in the caller's terms for
    another shape or a non-finite entry."""
    try:
        a = np.asarray(actions, dtype=np.float32)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{ENV_ID}: actions must be numbers of shape {shape}: {err}") from None
    if a.shape != shape:
        raise ValueError(
            f"{ENV_ID}: actions must have shape {shape} (one per driven joint, then the release), got {a.shape}"
        )
    if not np.isfinite(a).all():
        raise ValueError(f"{ENV_ID}: the actions hold NaN or Inf (at {np.argwhere(~np.isfinite(a))[0].tolist()})")
    return torch.from_numpy(a)


class _FrameRenderer:
    """Frames of one env of a batch: the robot, the ball and the target (red), framed for the throw."""

    def __init__(self, env) -> None:
        import mujoco

        from throwlab.render import offscreen_renderer

        self.env = env
        self.renderer = offscreen_renderer(env.sim.model, RENDER_SIZE[0], RENDER_SIZE[1])
        self.data = mujoco.MjData(env.sim.model)

    def frame(self, i: int) -> np.ndarray:
        from throwlab.render import TARGET_RGBA, add_sphere, throw_camera

        sim = self.env.sim
        sim.batch.get_data(i, self.data)
        target = self.env.state.target_pos_w[i].double().numpy()
        self.renderer.update_scene(self.data, throw_camera(sim.state.base_pos_w[i].numpy(), target))
        add_sphere(self.renderer.scene, target, 0.08, TARGET_RGBA)
        return self.renderer.render()

    def close(self) -> None:
        self.renderer.close()


class ThrowGymEnv(gymnasium.Env):
    """One throwing env through Gymnasium's ``Env`` API (``gymnasium.make(ENV_ID, ...)``)."""

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"]}
    """With ``render_fps`` added per env: one frame per control step."""

    def __init__(self, seed: int = 0, render_mode: str | None = None, **kwargs: Any) -> None:
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"{ENV_ID}: render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.render_mode = render_mode
        self._kwargs = kwargs
        self.env = _make_throw_env(1, seed, kwargs)
        self.metadata = {**self.metadata, "render_fps": round(1 / self.env.control_dt_s)}
        dim = self.env.layouts["policy"].dim
        self.observation_space = spaces.Box(-np.inf, np.inf, (dim,), np.float32)
        self.action_space = spaces.Box(*action_bounds(self.env), dtype=np.float32)
        self._renderer = None

    def render(self) -> np.ndarray | None:
        """With ``render_mode="rgb_array"``: a (480, 640, 3) uint8 frame of the robot, the ball and
        the target (red), framed for the throw; None otherwise."""
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = _FrameRenderer(self.env)
        return self._renderer.frame(0)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.env = _make_throw_env(1, seed, self._kwargs)
            self.close()  # the renderer drew the replaced env
        obs = self.env.reset()
        return _numpy(obs["policy"][0]), {"critic": _numpy(obs["critic"][0])}

    def step(self, action):
        a = _checked_actions(action, self.action_space.shape)[None]
        obs, reward, dones, extras = self.env.step(a)
        info: dict[str, Any] = {"critic": _numpy(obs["critic"][0])}
        done = bool(dones[0])
        truncated = done and bool(extras["time_outs"][0])
        if done:  # the env has started the next episode: report the ended one's last observation
            obs = extras["final_observations"]
            info = {"critic": _numpy(obs["critic"][0])}
            info.update({k: v[0].item() for k, v in _outcome_info(extras["outcomes"], slice(0, 1)).items()})
        return _numpy(obs["policy"][0]), float(reward[0]), done and not truncated, truncated, info


class ThrowVectorEnv(VectorEnv):
    """``num_envs`` throwing envs as one batched :class:`ThrowEnv` through Gymnasium's vector API
    (``gymnasium.make_vec(ENV_ID, num_envs=N, ...)``)."""

    metadata: dict[str, Any] = {"autoreset_mode": AutoresetMode.SAME_STEP, "render_modes": ["rgb_array"]}

    def __init__(
        self,
        num_envs: int = 16,
        seed: int = 0,
        render_mode: str | None = None,
        render_envs: int | None = None,
        **kwargs: Any,
    ) -> None:
        """``render_mode="rgb_array"``: :meth:`render` returns one frame per env, as Gymnasium's
        vector envs do, or of the first ``render_envs`` only (a frame costs ~5 ms: 1024 of them
        are 5 s a step)."""
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"{ENV_ID}: render_mode must be None or 'rgb_array', got {render_mode!r}")
        if render_envs is not None and not (isinstance(render_envs, int) and 1 <= render_envs <= num_envs):
            raise ValueError(f"{ENV_ID}: render_envs must be 1-{num_envs} (the envs to render), got {render_envs!r}")
        self.render_mode = render_mode
        self.render_envs = num_envs if render_envs is None else render_envs
        self._renderer = None
        self._kwargs = kwargs
        self.num_envs = num_envs
        self.env = _make_throw_env(num_envs, seed, kwargs)
        self.metadata = {**self.metadata, "render_fps": round(1 / self.env.control_dt_s)}
        dim = self.env.layouts["policy"].dim
        self.single_observation_space = spaces.Box(-np.inf, np.inf, (dim,), np.float32)
        self.single_action_space = spaces.Box(*action_bounds(self.env), dtype=np.float32)
        self.observation_space = gymnasium.vector.utils.batch_space(self.single_observation_space, num_envs)
        self.action_space = gymnasium.vector.utils.batch_space(self.single_action_space, num_envs)

    def render(self) -> tuple[np.ndarray, ...] | None:
        """With ``render_mode="rgb_array"``: a (480, 640, 3) uint8 frame of each rendered env
        (:class:`ThrowGymEnv`'s framing); None otherwise."""
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = _FrameRenderer(self.env)
        return tuple(self._renderer.frame(i) for i in range(self.render_envs))

    def close_extras(self, **kwargs: Any) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None:
            self.env = _make_throw_env(self.num_envs, seed, self._kwargs)
            self.close_extras()  # the renderer drew the replaced env
        obs = self.env.reset()
        return _numpy(obs["policy"]), {"critic": _numpy(obs["critic"])}

    def step(self, actions):
        a = _checked_actions(actions, self.action_space.shape)
        obs, reward, dones, extras = self.env.step(a)
        done = _numpy(dones).astype(bool)
        truncated = done & _numpy(extras["time_outs"]).astype(bool)
        info: dict[str, Any] = {"critic": _numpy(obs["critic"])}
        if done.any():
            final = extras["final_observations"]
            info["final_obs"] = np.where(done[:, None], _numpy(final["policy"]), np.nan).astype(np.float32)
            info["final_info"] = {**_outcome_info(extras["outcomes"], slice(None)), "_final": done}
            info["_final_obs"] = done
        return _numpy(obs["policy"]), _numpy(reward).astype(np.float32), done & ~truncated, truncated, info
