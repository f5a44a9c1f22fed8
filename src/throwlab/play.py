"""Watch a policy throw: an MP4 of one episode with the target marked, or ``mujoco.viewer``."""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

import mujoco
import numpy as np
import torch

from throwlab.evaluate import displacement_distribution
from throwlab.policies import Policy, load_policy
from throwlab.tasks.throw import ThrowEnv

_BALL_TRAIL_RGBA = np.array([1.0, 0.85, 0.1, 0.8], dtype=np.float32)


def make_play_env(policy: Policy, *, seed: int, distance_m: float | None, target: tuple[float, float, float] | None):
    """One env, nominal (no randomisation), at the policy's final difficulty, with an optional target."""
    cfg = dataclasses.replace(
        policy.env_cfg,
        num_envs=1,
        seed=seed,
        domain_randomization=dataclasses.replace(policy.env_cfg.domain_randomization, enabled=False),
    )
    knobs = policy.difficulty
    if target is not None:
        theta, phi, r = target
        # The general task's sampler with degenerate ranges draws exactly this target (the distance
        # task's would put it straight ahead on the ground).
        cfg = dataclasses.replace(cfg, task="general", theta_tilde_range=(theta, theta), phi_range_rad=(phi, phi))
        knobs = dataclasses.replace(knobs, target_r_range_m=(r, r))
    elif distance_m is not None:
        knobs = dataclasses.replace(knobs, target_r_range_m=(distance_m, distance_m))
    env = ThrowEnv(cfg)
    env.set_difficulty(knobs)
    if env.difficulty.privileged_noise_blend > 0:
        env.set_displacement_pool(displacement_distribution(policy))
    env.reset()
    policy.reset()
    return env


class EpisodeRun:
    """Env 0's episode under ``policy`` (deterministic actions), one control step per iteration.

    Iterating steps the env and yields after every step that still belongs to the episode (the
    step that ends it is not yielded: the env has reset by then); afterwards :attr:`outcome`
    holds the throw's result (``throw_error_m`` NaN when the ball was not thrown). At most
    ``max_episode_length + extra_steps`` steps.
    """

    def __init__(self, env: ThrowEnv, policy: Policy, *, extra_steps: int = 0) -> None:
        self.env, self.policy, self.extra_steps = env, policy, extra_steps
        self.outcome: dict = {"throw_error_m": math.nan, "stable": False, "fell": False, "release_speed_mps": math.nan}
        self.steps = 0

    def __iter__(self):
        env = self.env
        obs = env.get_observations()
        for _ in range(env.max_episode_length + self.extra_steps):
            with torch.inference_mode():
                obs, _, dones, extras = env.step(self.policy(obs))
            self.steps += 1
            if bool(dones[0]):
                o = extras["outcomes"]
                self.outcome = {
                    "throw_error_m": float(o.throw_error_m[0]) if bool(o.thrown[0]) else math.nan,
                    "stable": bool(o.stable[0]),
                    "fell": bool(o.fell[0]),
                    "release_speed_mps": float(o.release_speed_mps[0]),
                }
                return
            yield self.steps


def _caption(t_s: float, command: tuple[float, float, float], outcome: dict, released: bool) -> str:
    """The text on a frame: the target, the time and, once the ball has left, the throw's result."""
    theta, phi, r = command
    text = f"target r {r:.2f} m, phi {math.degrees(phi):+.0f} deg, theta~ {theta:.2f}   t {t_s:.2f} s"
    if released:
        e = outcome["throw_error_m"]
        text += (
            "\n"
            + (f"E {e:.2f} m" if e == e else "not scored")
            + f", released at {outcome['release_speed_mps']:.1f} m/s"
        )
    return text


def _annotated(frame: np.ndarray, text: str) -> np.ndarray:
    """``frame`` with ``text`` written in white on a dark band at its top-left."""
    from PIL import Image, ImageDraw

    image = Image.fromarray(frame)
    draw = ImageDraw.Draw(image)
    left, top, right, bottom = draw.multiline_textbbox((6, 4), text)
    draw.rectangle((0, 0, right + 6, bottom + 4), fill=(20, 20, 20))
    draw.multiline_text((6, 4), text, fill=(255, 255, 255))
    return np.asarray(image)


@torch.inference_mode()
def record_throw(
    policy_name_or_path: str = "quadruped_arm-distance-4m",
    out: str | Path = "throw.mp4",
    *,
    seed: int = 0,
    distance_m: float | None = None,
    target: tuple[float, float, float] | None = None,
    width: int = 640,
    height: int = 480,
    extra_s: float = 0.5,
    slow_motion: int = 1,
    annotate: bool = True,
) -> dict:
    """Render one episode at 50 frames/s (every control step) and write it as an MP4.

    Returns the episode's outcome (throw error, stability, frames). The episode is nominal: no
    domain randomisation, deterministic actions. ``slow_motion`` K writes every frame K times (the
    video plays at 1/K speed); ``annotate`` writes the target, the time and, from the release, the
    throw's E and release speed on each frame.
    """
    import imageio.v2 as imageio

    from throwlab.render import TARGET_RGBA, add_sphere, check_image_size, offscreen_renderer, throw_camera

    check_image_size(width, height)
    if not (isinstance(slow_motion, int) and 1 <= slow_motion <= 20):
        raise ValueError(f"slow_motion must be a whole factor of 1-20, got {slow_motion!r}")
    if width % 2 or height % 2:
        raise ValueError(f"an H.264 video needs an even width and height, got {width} × {height}")
    if Path(out).suffix.lower() != ".mp4":
        raise ValueError(f"the video is written as MP4: give --out a path ending in .mp4, got {str(out)[:80]!r}")
    policy = load_policy(policy_name_or_path)
    env = make_play_env(policy, seed=seed, distance_m=distance_m, target=target)
    sim = env.sim
    model = sim.model
    data = mujoco.MjData(model)
    target_w = env.state.target_pos_w[0].double().numpy()
    camera = throw_camera(env.sim.state.base_pos_w[0].numpy(), target_w)
    command = tuple(float(v) for v in env.state.command[0])
    frames, trail, released_at = [], [], None
    episode = EpisodeRun(env, policy, extra_steps=int(round(extra_s / env.control_dt_s)))
    with offscreen_renderer(model, height, width) as renderer:
        for _ in episode:
            sim.batch.get_data(0, data)
            if bool(env.state.released[0]):
                trail.append(sim.state.ball_pos_w[0].numpy().copy())
                released_at = len(frames) if released_at is None else released_at
            renderer.update_scene(data, camera)
            add_sphere(renderer.scene, target_w, 0.08, TARGET_RGBA)
            for p in trail[::2]:
                add_sphere(renderer.scene, p, 0.015, _BALL_TRAIL_RGBA)
            frames.append(renderer.render())
    outcome = dict(episode.outcome)
    if annotate:
        released_at = len(frames) if released_at is None else released_at
        frames = [
            _annotated(frame, _caption(k * env.control_dt_s, command, outcome, k >= released_at))
            for k, frame in enumerate(frames)
        ]
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with imageio.get_writer(out, fps=round(1 / env.control_dt_s), codec="libx264", macro_block_size=1) as writer:
        for frame in frames:
            for _ in range(slow_motion):
                writer.append_data(frame)
    outcome.update(
        {
            "frames": len(frames) * slow_motion,
            "path": str(out),
            "target_w": target_w.tolist(),
            "slow_motion": slow_motion,
        }
    )
    return outcome


def open_viewer(policy_name_or_path: str, *, seed: int = 0, distance_m: float | None = None) -> None:
    """Interactive ``mujoco.viewer`` of the policy throwing, episode after episode (needs a display)."""
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY"):
        raise RuntimeError("--viewer needs a display (DISPLAY is not set); write an MP4 instead (the default)")
    import time

    import mujoco.viewer

    policy = load_policy(policy_name_or_path)
    env = make_play_env(policy, seed=seed, distance_m=distance_m, target=None)
    data = mujoco.MjData(env.sim.model)
    obs = env.get_observations()
    with mujoco.viewer.launch_passive(env.sim.model, data) as viewer:
        while viewer.is_running():
            t = time.perf_counter()
            obs, _, dones, _ = env.step(policy(obs))
            policy.reset(dones)
            env.sim.batch.get_data(0, data)
            viewer.sync()
            time.sleep(max(0.0, env.control_dt_s - (time.perf_counter() - t)))
