"""Recorded evaluation episodes: the motion is the evaluation's own (its ball passes the target as
closely as the evaluation scored), the file round-trips, and a malformed file is a one-line error."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from throwlab.episode_file import from_records, load_episodes
from throwlab.robots.specs import get_robot_spec


@pytest.fixture(scope="module")
def recorded():
    from throwlab.evaluate import evaluate_episodes
    from throwlab.policies import load_policy

    policy = load_policy("quadruped_arm-general-3to8m")
    rec = evaluate_episodes(policy, num_episodes=6, record_motion=True)
    return policy, rec


def _closest_chord(ball: torch.Tensor, released: torch.Tensor, target: torch.Tensor, radius: float):
    """(distance m, segment index, segments) of the recorded ball path's closest approach to the
    target, over the straight segments between frames from the release until it is on the ground."""
    pts = ball[released].double()
    ground = torch.nonzero(pts[:, 2] <= radius + 2e-3)
    pts = pts[: int(ground[0])] if ground.numel() else pts
    a, d = pts[:-1], pts[1:] - pts[:-1]
    s = torch.clamp(((target - a) * d).sum(-1) / (d * d).sum(-1).clamp(min=1e-12), 0.0, 1.0)
    dist = torch.linalg.vector_norm(a + s[:, None] * d - target, dim=-1)
    return float(dist.min()), int(dist.argmin()), int(dist.numel())


@pytest.mark.slow
def test_the_recorded_ball_passes_the_target_as_closely_as_the_evaluation_scored(recorded):
    policy, rec = recorded
    m = rec.motion
    n = rec.command.shape[0]
    assert m.frames.shape == (n,) and int(m.frames.max()) == m.base_pos_w.shape[0]
    assert m.joint_pos.shape[1:] == (n, len(get_robot_spec(policy.env_cfg.robot).actuated_joints))
    radius = 0.0335  # the tennis ball (m)
    equal = 0
    for i in range(n):
        if torch.isnan(rec.simulated_error_m[i]):
            continue
        f = int(m.frames[i])
        chord, at, segments = _closest_chord(m.ball_pos_w[:f, i], m.released[:f, i], m.target_pos_w[i].double(), radius)
        # The env scores the flight as the closest of the same chords, or of the free parabola
        # from the last airborne frame to the ground (or on, past the episode's end).
        simulated = float(rec.simulated_error_m[i])
        assert simulated <= chord + 1e-4, i
        if at < segments - 1:  # closest mid-flight: the chords decide
            assert chord == pytest.approx(simulated, abs=1e-4), i
            equal += 1
    assert equal >= 3
    # Before the release the ball is in the hand: it moves with the base, off the ground.
    assert bool((m.ball_pos_w[0, :, 2] > 0.3).all())
    assert not bool(m.released[0].any())


@pytest.mark.slow
def test_an_episode_file_round_trips_and_orders_its_episodes(recorded, tmp_path):
    policy, rec = recorded
    meta = {"policy": "p", "robot": policy.env_cfg.robot, "actions": "mean"}
    path = from_records(rec, meta).save(tmp_path / "episodes_mean.npz")
    f = load_episodes(path)
    assert f.num_episodes == rec.command.shape[0] and f.robot == policy.env_cfg.robot
    assert f.control_dt_s == pytest.approx(policy.env_cfg.control_dt_s)
    np.testing.assert_array_equal(f.arrays["joint_pos"], rec.motion.joint_pos.numpy())
    e = rec.throw_error_m.numpy()
    worst = f.order("worst")
    assert sorted(worst) == list(range(f.num_episodes))
    thrown = [i for i in worst if not np.isnan(e[i])]
    assert [e[i] for i in thrown] == sorted((e[i] for i in thrown), reverse=True)
    assert f.order("unstable") == [i for i in range(f.num_episodes) if not bool(rec.stable[i])]
    info = f.episode(0)
    assert info["frames"] == int(rec.motion.frames[0]) and info["failure"] == rec.failure[0]
    with pytest.raises(ValueError, match="episode 99 is not in the file"):
        f.episode(99)


def test_a_malformed_episode_file_is_a_one_line_error(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="is not a throwlab episode file"):
        load_episodes(bad)
    with pytest.raises(ValueError, match="no episode file at"):
        load_episodes(tmp_path / "missing.npz")
    other = tmp_path / "other.npz"
    np.savez(other, meta=np.array(json.dumps({"format": "something-else"})))
    with pytest.raises(ValueError, match="is not a throwlab-episodes-1 file"):
        load_episodes(other)
    n, frames = 2, 3
    arrays = {
        "command": np.zeros((n, 3), np.float32),
        "target_pos_w": np.zeros((n, 3), np.float32),
        "throw_error_m": np.zeros(n, np.float32),
        "release_speed_mps": np.zeros(n, np.float32),
        "stable": np.ones(n, bool),
        "fell": np.zeros(n, bool),
        "failure": np.array(["", ""]),
        "frames": np.array([3, 4], np.int32),  # 4 > the 3 frames recorded
        "base_pos_w": np.zeros((frames, n, 3), np.float32),
        "base_quat_w": np.zeros((frames, n, 4), np.float32),
        "joint_pos": np.zeros((frames, n, 5), np.float32),
        "ball_pos_w": np.zeros((frames, n, 3), np.float32),
        "released": np.zeros((frames, n), bool),
    }
    meta = {"format": "throwlab-episodes-1", "robot": "quadruped_arm", "control_dt_s": 0.02}
    np.savez(tmp_path / "frames.npz", meta=np.array(json.dumps(meta)), **arrays)
    with pytest.raises(ValueError, match=r"frames must be integers in \[1, 3\]"):
        load_episodes(tmp_path / "frames.npz")
    arrays["frames"] = np.array([3, 3], np.int32)
    arrays["base_pos_w"] = np.zeros((frames, n + 1, 3), np.float32)
    np.savez(tmp_path / "shape.npz", meta=np.array(json.dumps(meta)), **arrays)
    with pytest.raises(ValueError, match="base_pos_w has shape"):
        load_episodes(tmp_path / "shape.npz")
