"""The throw's per-tick rules, written once: the env (torch, every env at once) and the deploy
runtime (numpy, one robot) call the same functions.

The timing rules are comparisons of step counts, written with ``>``, ``>=``, ``<``, ``-``, ``&``
and ``~`` only, which torch tensors and numpy arrays (and numpy scalars: the runtime passes its
flags as ``np.bool_``) evaluate alike. Steps are control steps (the env's ``state.step``, the
runtime's tick count); ``-1`` marks "not yet" (no release command, no release). The joint targets
need ``where`` and ``clip`` too: they take them from the arrays' own namespace (the array API
standard through ``array_api_compat``), so the runtime still runs without torch.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

from array_api_compat import array_namespace

from throwlab.config_check import name_list

_STEP_SLACK = 1e-6
"""How far (in control steps) a duration may sit from a whole number of steps and count as one."""


def whole_steps(duration_s: float, control_dt_s: float, name: str) -> int:
    """``duration_s`` as a whole number of control steps, or a one-line error naming ``name``: the
    hand opens, and a release is commanded, at the start of a control step."""
    n = duration_s / control_dt_s
    if abs(n - round(n)) > _STEP_SLACK:
        raise ValueError(
            f"{name} ({duration_s:g} s) must be a multiple of the control step ({control_dt_s:g} s): "
            "the hand opens, and a release is commanded, at the start of a control step"
        )
    return int(round(n))


def steps_at_or_after(duration_s: float, control_dt_s: float) -> int:
    """The first control step at or after ``duration_s`` (s): ``⌈t / Δt⌉`` (a duration within
    10⁻⁶ of a step above a whole number counts as that number)."""
    return int(math.ceil(duration_s / control_dt_s - _STEP_SLACK))


MAX_TIMING_S = 60.0
"""The longest of the timing's durations (s): a control period and a hand's delay are fractions of
a second, a release gate or the zeroing of actions seconds at most."""

TIMING_KEYS = (
    "control_dt_s",
    "release_threshold",
    "release_delay_s",
    "release_delay_jitter_s",
    "min_release_time_s",
    "zero_actions_after_s",
)
"""The fields of :class:`ThrowTiming`, as files written before it was one record hold them: flat in
the env config (the jitter in its ``domain_randomization``) and in an export's ``metadata.json``."""


def timing_as_one_record(data: dict[str, Any], what: str, timing_key: str, **flat_defaults: float) -> dict[str, Any]:
    """A file's dict with the throw's timing in ``data["timing"]``: a file written before it was one
    record holds the fields flat (:data:`TIMING_KEYS` at the top level); they move there unchanged,
    over ``flat_defaults`` (the fields such a file may predate). Both spellings at once are a
    one-line error naming ``what`` (the file) and ``timing_key`` (the record's name in it)."""
    flat = {key: data[key] for key in TIMING_KEYS if key in data}
    if not flat:
        return data
    if "timing" in data:
        raise ValueError(f"{what} gives the throw's timing twice: in {timing_key} and as {name_list(sorted(flat))}")
    rest = {key: value for key, value in data.items() if key not in flat}
    return {**rest, "timing": {**flat_defaults, **flat}}


@dataclass(frozen=True)
class ThrowTiming:
    """The throw's timing: one record, a field of the env's config (``ThrowEnvCfg.timing``) and of
    the deploy contract (``PolicyContract.timing``), checked here once, in whole control steps."""

    control_dt_s: float = 0.02
    """The control period (s): one policy step, one tick of the runtime (50 Hz; a multiple of the
    model's 5 ms physics step)."""
    release_threshold: float = 1.0
    """The release is commanded the first step the release action exceeds this."""
    release_delay_s: float = 0.1
    """The ball leaves the hand this long (s) after the release command: the real hand's opening."""
    release_delay_jitter_s: float = 0.0
    """Offset of the opening delay per episode (s), drawn with the domain randomisation only: a whole
    number of control steps, uniform over [−·, +·], so a policy cannot rely on one exact opening time
    (beyond the paper: 0). At most ``release_delay_s``. In a deploy contract: the jitter the policy
    was trained over (0 if its training ran without randomisation)."""
    min_release_time_s: float = 0.0
    """A release command counts only from this long (s) after the throw's start; earlier ones are
    ignored, so the throw has at least this long to wind up (0: the paper's, from the first step).
    A whole number of control steps."""
    zero_actions_after_s: float = 0.25
    """Actions are zeroed (the targets return home) this long (s) after the ball left the hand,
    from the first control step at or after it."""

    def __post_init__(self) -> None:
        for name, value in vars(self).items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"timing {name} must be a number, got {value!r}"[:120])
            if not math.isfinite(value):
                raise ValueError(f"timing {name} must be finite, got {value}")
            if name != "release_threshold" and value < 0:
                raise ValueError(f"timing {name} must be >= 0, got {value:g}")
            if name != "release_threshold" and value > MAX_TIMING_S:
                raise ValueError(f"timing {name} must be at most {MAX_TIMING_S:g} s, got {value:g}")
        if not self.control_dt_s > 0:
            raise ValueError(f"timing control_dt_s must be > 0, got {self.control_dt_s:g}")
        if self.release_delay_jitter_s > self.release_delay_s + 1e-9:
            raise ValueError(
                f"timing release_delay_jitter_s ({self.release_delay_jitter_s:g} s) must not exceed release_delay_s "
                f"({self.release_delay_s:g} s): the ball cannot leave the hand before the command"
            )
        for name in ("release_delay_s", "release_delay_jitter_s", "min_release_time_s"):
            whole_steps(getattr(self, name), self.control_dt_s, name)

    def to_dict(self) -> dict[str, float]:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Any, where: str = "timing") -> ThrowTiming:
        """Inverse of :meth:`to_dict` (missing keys: the defaults), or a one-line error naming ``where``."""
        if not isinstance(data, dict):
            raise ValueError(f"{where} must be an object, got {type(data).__name__}")
        unknown = sorted(set(data) - set(TIMING_KEYS), key=str)
        if unknown:
            raise ValueError(f"unknown {where} keys: {name_list(unknown)}")
        for key, value in data.items():
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ValueError(f"{where}.{key} must be a number, got {value!r}"[:120])
        try:
            return cls(**{k: float(v) for k, v in data.items()})
        except ValueError as err:
            raise ValueError(f"{where}: {str(err).removeprefix('timing ')}") from None

    def without_jitter(self) -> ThrowTiming:
        """This timing with the opening delay exact (what an env without randomisation runs)."""
        return dataclasses.replace(self, release_delay_jitter_s=0.0)

    @property
    def release_delay_steps(self) -> int:
        return whole_steps(self.release_delay_s, self.control_dt_s, "release_delay_s")

    @property
    def release_delay_jitter_steps(self) -> int:
        return whole_steps(self.release_delay_jitter_s, self.control_dt_s, "release_delay_jitter_s")

    @property
    def min_release_steps(self) -> int:
        return whole_steps(self.min_release_time_s, self.control_dt_s, "min_release_time_s")

    @property
    def zero_actions_after_steps(self) -> int:
        return steps_at_or_after(self.zero_actions_after_s, self.control_dt_s)


def actions_zeroed(released, step, release_step, zero_after_steps):
    """Whether this step's actions are zeroed (the targets return home): the ball left the hand
    ``zero_after_steps`` or more control steps ago. ``released & (step − release_step ≥ n)``."""
    return released & (step - release_step >= zero_after_steps)


def release_commanded(release_action, threshold, release_cmd_step, step, min_release_steps):
    """Whether this step commands the release: the release action exceeds ``threshold``, none was
    commanded before, and ``min_release_steps`` have passed since the start.
    ``(a_release > threshold) & (cmd_step < 0) & (step ≥ min)``."""
    return (release_action > threshold) & (release_cmd_step < 0) & (step >= min_release_steps)


def ball_leaves(release_cmd_step, released, step, wait_steps):
    """Whether the ball leaves the hand at this step: a release was commanded ``wait_steps`` or
    more control steps ago (the hand's opening delay, plus any hold of the latency compensation)
    and the ball is still held. ``(cmd_step ≥ 0) & ~released & (step − cmd_step ≥ wait)``."""
    return (release_cmd_step >= 0) & ~released & (step - release_cmd_step >= wait_steps)


def joint_targets(home_rad, driven_cols, driven_offsets_rad, hand_cols, hand_open_rad, release_commanded, limits_rad):
    """(…, J) absolute joint targets (rad) of one step: home, plus each driven joint's scaled action,
    the hand's joints open once a release has been commanded, clipped to the joint limits:
    ``q*_j = clip(h_j + Δ_j, lo_j, hi_j)`` for a driven joint (Δ = its action times its scale, rad),
    ``clip(open_j if commanded else h_j, lo_j, hi_j)`` for a hand joint, ``clip(h_j, …)`` otherwise.

    ``home_rad`` (J,), ``driven_offsets_rad`` (…, D) for the columns ``driven_cols`` (D,),
    ``hand_open_rad`` (H,) for ``hand_cols`` (H,), ``release_commanded`` (…) bool, ``limits_rad``
    (J, 2) [lower, upper]. The env passes (N, …) torch tensors, the runtime one robot's numpy arrays.
    """
    xp = array_namespace(home_rad, driven_offsets_rad)
    commanded = xp.asarray(release_commanded)[..., None]
    targets = xp.zeros((*commanded.shape[:-1], home_rad.shape[-1]), dtype=home_rad.dtype) + home_rad
    targets[..., driven_cols] += driven_offsets_rad
    targets[..., hand_cols] = xp.where(commanded, hand_open_rad, home_rad[hand_cols])
    return xp.clip(targets, limits_rad[:, 0], limits_rad[:, 1])
