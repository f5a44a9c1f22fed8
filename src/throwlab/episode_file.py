"""Recorded evaluation episodes on disk (``throwlab eval --record-episodes``), for replays in
``throwlab view --episodes``: each episode's target and outcome and its motion at every control
step, as one compressed ``.npz`` (numpy only: reading one needs neither torch nor MuJoCo).

Arrays (n episodes, F frames, J actuated joints): ``command`` (n, 3) (θ̃, φ rad, r m);
``target_pos_w`` (n, 3) m; ``throw_error_m``, ``release_speed_mps`` (n,) (NaN where not thrown);
``stable``, ``fell`` (n,); ``failure`` (n,) strings ("" when stable); ``frames`` (n,); and the
motion ``base_pos_w`` (F, n, 3), ``base_quat_w`` (F, n, 4), ``joint_pos`` (F, n, J),
``ball_pos_w`` (F, n, 3), ``released`` (F, n). ``meta`` is a JSON string: the format version,
the policy, robot and actuator model, the action mode, the control period, the command that
reproduces the evaluation.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "throwlab-episodes-1"

_PER_EPISODE = ("command", "target_pos_w", "throw_error_m", "release_speed_mps", "stable", "fell", "failure", "frames")
_MOTION = ("base_pos_w", "base_quat_w", "joint_pos", "ball_pos_w", "released")
_TRAILING = {"command": (3,), "target_pos_w": (3,), "base_pos_w": (3,), "base_quat_w": (4,), "ball_pos_w": (3,)}


@dataclass(frozen=True)
class EpisodeFile:
    """One evaluation's episodes, as written by :func:`from_records` / :meth:`save`."""

    meta: dict[str, Any]
    arrays: dict[str, np.ndarray]

    @property
    def num_episodes(self) -> int:
        return int(self.arrays["frames"].shape[0])

    @property
    def control_dt_s(self) -> float:
        return float(self.meta["control_dt_s"])

    @property
    def robot(self) -> str:
        return str(self.meta["robot"])

    def episode(self, i: int) -> dict[str, Any]:
        """Episode ``i``'s target and outcome (plain Python values)."""
        if not 0 <= i < self.num_episodes:
            raise ValueError(f"episode {i} is not in the file (it has {self.num_episodes}: 0-{self.num_episodes - 1})")
        a = self.arrays
        return {
            "index": i,
            "command": tuple(float(v) for v in a["command"][i]),
            "target_pos_w": tuple(float(v) for v in a["target_pos_w"][i]),
            "throw_error_m": float(a["throw_error_m"][i]),
            "release_speed_mps": float(a["release_speed_mps"][i]),
            "stable": bool(a["stable"][i]),
            "fell": bool(a["fell"][i]),
            "failure": str(a["failure"][i]),
            "frames": int(a["frames"][i]),
        }

    def order(self, by: str) -> list[int]:
        """Episode indices: ``"evaluated"`` (as run), ``"worst"`` (largest E first, unthrown ones
        first of all) or ``"unstable"`` (the unstable ones, in order)."""
        n = self.num_episodes
        if by == "evaluated":
            return list(range(n))
        if by == "worst":
            e = np.where(np.isnan(self.arrays["throw_error_m"]), np.inf, self.arrays["throw_error_m"])
            return [int(i) for i in np.argsort(-e, kind="stable")]
        if by == "unstable":
            return [int(i) for i in np.flatnonzero(~self.arrays["stable"])]
        raise ValueError(f"unknown episode order {by!r}; choose evaluated, worst or unstable")

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        with path.open("wb") as f:
            np.savez_compressed(f, meta=np.array(json.dumps(self.meta)), **self.arrays)
        return path


def from_records(rec, meta: dict[str, Any]) -> EpisodeFile:
    """The file of an :class:`throwlab.evaluate.EpisodeRecords` evaluated with ``record_motion``;
    ``meta`` names the policy, robot, actuator model, action mode and command."""
    m = rec.motion
    if m is None:
        raise ValueError("these episodes were evaluated without record_motion: nothing to replay")
    arrays = {
        "command": rec.command.float().numpy(),
        "target_pos_w": m.target_pos_w.numpy(),
        "throw_error_m": rec.throw_error_m.float().numpy(),
        "release_speed_mps": rec.release_speed_mps.float().numpy(),
        "stable": rec.stable.numpy(),
        "fell": rec.fell.numpy(),
        "failure": np.array(rec.failure, dtype=str),
        "frames": m.frames.numpy().astype(np.int32),
        "base_pos_w": m.base_pos_w.numpy(),
        "base_quat_w": m.base_quat_w.numpy(),
        "joint_pos": m.joint_pos.numpy(),
        "ball_pos_w": m.ball_pos_w.numpy(),
        "released": m.released.numpy(),
    }
    # An episode that diverged ends at its last finite frame (the env resets it, but a frame of
    # it may already hold NaN); what lies past an episode's end is never shown.
    finite = np.ones(arrays["released"].shape, dtype=bool)
    for k in _MOTION[:4]:
        finite &= np.isfinite(arrays[k]).reshape(finite.shape + (-1,)).all(axis=-1)
        arrays[k] = np.nan_to_num(arrays[k], nan=0.0, posinf=0.0, neginf=0.0)
    first_bad = np.where(finite.all(axis=0), finite.shape[0], np.argmin(finite, axis=0))
    arrays["frames"] = np.maximum(np.minimum(arrays["frames"], first_bad), 1).astype(np.int32)
    out = EpisodeFile(meta={"format": FORMAT, "control_dt_s": m.control_dt_s, **meta}, arrays=arrays)
    _check(out, "the records")
    return out


def load_episodes(path: str | Path) -> EpisodeFile:
    """Read and check an episode file; anything malformed is a one-line ``ValueError``."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no episode file at {path} (throwlab eval --out DIR --record-episodes writes one)")
    try:
        with np.load(path, allow_pickle=False) as z:
            data = {k: z[k] for k in z.files}
        meta = json.loads(str(data.pop("meta")))
    except (OSError, ValueError, KeyError, zipfile.BadZipFile, json.JSONDecodeError) as e:
        raise ValueError(f"{path} is not a throwlab episode file ({type(e).__name__}: {e})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ValueError(f"{path} is not a {FORMAT} file (its meta says {str(meta)[:80]!r})")
    out = EpisodeFile(meta=meta, arrays=data)
    _check(out, str(path))
    return out


def _check(f: EpisodeFile, where: str) -> None:
    a = f.arrays
    missing = [k for k in (*_PER_EPISODE, *_MOTION) if k not in a]
    if missing:
        raise ValueError(f"{where}: missing arrays {', '.join(missing)}")
    for key in ("robot", "control_dt_s"):
        if key not in f.meta:
            raise ValueError(f"{where}: meta has no {key!r}")
    if not (isinstance(f.meta["control_dt_s"], (int, float)) and f.meta["control_dt_s"] > 0):
        raise ValueError(f"{where}: control_dt_s must be > 0, got {f.meta['control_dt_s']!r}")
    n = a["frames"].shape[0] if a["frames"].ndim == 1 else -1
    if n < 1:
        raise ValueError(f"{where}: frames must be a non-empty (n,) array")
    num_frames = a["base_pos_w"].shape[0] if a["base_pos_w"].ndim >= 1 else 0
    for k in _PER_EPISODE:
        if a[k].shape[:1] != (n,) or a[k].shape[1:] != _TRAILING.get(k, a[k].shape[1:]):
            raise ValueError(f"{where}: {k} has shape {a[k].shape}, expected ({n}, …) per episode")
    for k in _MOTION:
        if a[k].shape[:2] != (num_frames, n) or a[k].shape[2:] != _TRAILING.get(k, a[k].shape[2:]):
            raise ValueError(f"{where}: {k} has shape {a[k].shape}, expected ({num_frames}, {n}, …)")
    if a["joint_pos"].ndim != 3:
        raise ValueError(f"{where}: joint_pos must be (frames, episodes, joints)")
    frames = a["frames"]
    if not np.issubdtype(frames.dtype, np.integer) or frames.min() < 1 or frames.max() > num_frames:
        raise ValueError(f"{where}: frames must be integers in [1, {num_frames}]")
    for k in ("command", "target_pos_w", *_MOTION[:4]):
        if not np.isfinite(a[k]).all():
            raise ValueError(f"{where}: {k} holds non-finite values")
