"""The policy contract: everything a robot-side runtime needs to run an exported policy.

``metadata.json`` next to ``policy.onnx`` holds one :class:`PolicyContract`. The runtime
(:mod:`throwlab.deploy.runtime`) builds observations and joint targets from it alone; nothing
here imports torch. Joint vectors are in ``joint_names`` order (the robot's actuated joints:
body, arm, hand), angles in rad, times in s.
"""

from __future__ import annotations

import json
import math
import numbers
from dataclasses import MISSING, asdict, dataclass, fields
from pathlib import Path
from typing import Any

from throwlab.config_check import short_repr
from throwlab.curriculum import Difficulty
from throwlab.obs_layout import ObsTerm
from throwlab.obs_terms import DEPLOYABLE_TERMS, TERMS, term_sizes
from throwlab.robots.specs import HOME_TARGETS
from throwlab.throw_protocol import TIMING_KEYS, ThrowTiming, steps_at_or_after, timing_as_one_record

FORMAT = "throwlab-deploy-1"
METADATA_FILE = "metadata.json"

# Observation terms the runtime knows how to build (readings.OBSERVATION_BUILDERS): every term a
# policy may observe, from the task's term table.
KNOWN_TERMS = DEPLOYABLE_TERMS


# One slice of the policy's observation vector: observed = scale · value (+ training noise; its
# half-width ``noise`` is documentation here, the runtime adds none). The env's own layout type.
ObservationTerm = ObsTerm


@dataclass(frozen=True, kw_only=True)
class PolicyContract:
    """What ``policy.onnx`` expects and what its outputs mean (the file ``metadata.json``)."""

    format: str
    throwlab_version: str
    robot: str
    task: str
    body_mode: str
    preset: str

    # Joints (actuated order) and the low-level controller the policy was trained with.
    joint_names: tuple[str, ...]
    home_joint_pos_rad: tuple[float, ...]
    joint_pos_limits_rad: tuple[tuple[float, float], ...]
    kp_nm_per_rad: tuple[float, ...]
    kd_nms_per_rad: tuple[float, ...]
    actuator_model: str
    """The robot's actuator model the policy was trained with (``throwlab.robots.specs.ACTUATOR_MODELS``);
    a robot that declares another is refused by :func:`throwlab.deploy.runtime.run_loop`."""
    dc_motors: dict[str, dict[str, float | None]]
    """Per joint: stall_torque_nm, continuous_torque_nm, no_load_speed_rad_s (Isaac Lab DCMotor);
    no_load_speed_rad_s null: a torque-limited drive, τ = clip(τ_pd, ±continuous_torque_nm), no speed cap."""
    timing: ThrowTiming
    """The throw's timing the policy was trained with (the env's, ``ThrowEnv.timing``): the control
    period, the release threshold, the hand's opening delay and the jitter it was trained over, the
    minimum release time, when actions are zeroed. Exports that predate the record held its fields
    flat; they are read into it."""
    physics_dt_s: float

    # Actions: target_j = home_j + scale_j · a_j for the driven joints; the last column is release.
    action_joints: tuple[str, ...]
    action_scale_rad: tuple[float, ...]
    """Per driven joint, the effective scale (body joints include the final body-action scale)."""
    hand_joints: tuple[str, ...]
    hand_open_pos_rad: tuple[float, ...]
    """Hand joint targets once the release is commanded (closed: their home)."""

    # Observations.
    foot_names: tuple[str, ...]
    """The feet (foot geoms), in the order of the ``foot_pitch_w`` term's entries."""
    observation_dim: int
    observation_terms: tuple[ObservationTerm, ...]
    displacement_samples_m: tuple[float, ...]
    """The privileged displacement E is not measurable on a robot; the policy was trained with it
    replaced by noise of its own distribution (blend ``privileged_noise_blend``); the runtime draws
    from these samples of that distribution, recorded at export."""
    privileged_noise_blend: float
    command_convention: str

    # Network files.
    onnx_file: str
    torchscript_file: str
    onnx_inputs: tuple[str, ...]
    onnx_outputs: tuple[str, ...]
    recurrent: dict[str, Any] | None
    """None for an MLP; else {"type": "gru", "num_layers", "hidden_size"}: h_in/h_out (L, 1, H)."""

    trained_difficulty: Difficulty
    """The curriculum's knobs the policy was trained to (its distance range, stability wait)."""
    base_height_range_m: tuple[float, float]
    policy_sha256: str
    """Fingerprint of the exported weights (:func:`throwlab.export.policy_fingerprint`)."""
    onnx_sha256: str
    """SHA-256 of ``onnx_file``'s bytes: the runtime loads no other file under this contract."""
    max_sensor_latency_s: float = 0.0
    """The longest sensor latency (s) the policy was trained with (its robot variation's; 0: exact
    readings, and in exports that predate it). The runtime holds the pose on a reading older than
    this by more than ``SafetyCfg.latency_tolerance_s`` (where the driver reports ``age_s``)."""
    max_actuation_latency_s: float = 0.0
    """The longest actuation latency (s) the policy was trained with (0: none, and in older exports)."""
    compensates_latency: bool = False
    """The policy was trained with latency compensation (``ThrowEnvCfg.compensate_latency``): the
    runtime extrapolates its measured terms by the reading's age plus the actuation latency and
    holds the release command by the actuation latency (false in older exports)."""
    home_targets: str = "pose"
    """How ``home_joint_pos_rad`` hold the home pose (``throwlab.robots.specs.HOME_TARGETS``):
    ``pose``, they are its joint angles; ``standing``, they hold it with vertical foot forces (the
    pose plus gravity compensation on the body joints). A simulated robot is built with the same
    (``pose`` in exports that predate it)."""

    def __post_init__(self) -> None:
        if self.format != FORMAT:
            raise ValueError(f"metadata format {self.format!r} is not {FORMAT!r}")
        self._check_names()
        self._check_numbers()
        self._check_meaning()
        if not (isinstance(self.actuator_model, str) and self.actuator_model):
            raise ValueError(f"metadata actuator_model must be a non-empty string, got {self.actuator_model!r}")
        if self.home_targets not in HOME_TARGETS:
            raise ValueError(
                f"metadata home_targets must be one of {', '.join(HOME_TARGETS)}, got {short_repr(self.home_targets)}"
            )
        n = len(self.joint_names)
        for name in ("home_joint_pos_rad", "joint_pos_limits_rad", "kp_nm_per_rad", "kd_nms_per_rad"):
            if len(getattr(self, name)) != n:
                raise ValueError(f"metadata {name} has {len(getattr(self, name))} entries, expected {n} (joints)")
        if len(self.action_scale_rad) != len(self.action_joints):
            raise ValueError("metadata action_scale_rad must have one entry per action joint")
        missing = [j for j in self.action_joints + self.hand_joints if j not in self.joint_names]
        if missing:
            raise ValueError(f"metadata action/hand joints not among joint_names: {missing}")
        if len(self.hand_open_pos_rad) != len(self.hand_joints):
            raise ValueError("metadata hand_open_pos_rad must have one entry per hand joint")
        # Each term's size from the task's table (throwlab.obs_terms), robot-sized ones from the contract.
        sizes = term_sizes(joints=n, actions=self.num_actions, feet=len(self.foot_names))
        stop = 0
        for t in self.observation_terms:
            if t.name not in KNOWN_TERMS:
                raise ValueError(f"metadata observation term {t.name!r} is unknown to this runtime")
            if t.start != stop or t.stop <= t.start:
                raise ValueError(f"metadata observation term {t.name!r} is not contiguous ({t.start}:{t.stop})")
            stop = t.stop
            dim = TERMS[t.name].dim
            expected = sizes.get(dim, dim)
            if t.stop - t.start != expected:
                raise ValueError(
                    f"metadata observation term {t.name!r} has {t.stop - t.start} entries, expected {expected}"
                    + (f" ({dim})" if dim in sizes else "")
                )
        if stop != self.observation_dim:
            raise ValueError(
                f"metadata observation terms cover {stop} entries, observation_dim is {self.observation_dim}"
            )
        if not self.displacement_samples_m:
            raise ValueError("metadata displacement_samples_m is empty")

    def _check_numbers(self) -> None:
        """Every number the runtime acts on is finite and in range, or the contract is refused: a
        NaN home pose would make every safety hold write NaN targets, a NaN threshold never release."""
        n = len(self.joint_names)
        limits = _numbers("joint_pos_limits_rad", [v for pair in self.joint_pos_limits_rad for v in pair])
        if len(limits) != 2 * n:
            raise ValueError(f"metadata joint_pos_limits_rad must hold {n} (low, high) pairs")
        lo, hi = limits[0::2], limits[1::2]
        if any(a >= b for a, b in zip(lo, hi, strict=True)):
            raise ValueError("metadata joint_pos_limits_rad: every low must be < its high")
        home = _numbers("home_joint_pos_rad", self.home_joint_pos_rad)
        for j, q in enumerate(home):
            if not lo[j] <= q <= hi[j]:
                raise ValueError(f"metadata home_joint_pos_rad of {self.joint_names[j]} ({q}) lies outside its range")
        _numbers("kp_nm_per_rad", self.kp_nm_per_rad, low=0.0, strict=True)
        _numbers("kd_nms_per_rad", self.kd_nms_per_rad, low=0.0, strict=True)
        _numbers("action_scale_rad", self.action_scale_rad, low=0.0, high=math.pi, strict=True)
        for j, q in zip(self.hand_joints, _numbers("hand_open_pos_rad", self.hand_open_pos_rad), strict=False):
            k = self.joint_names.index(j) if j in self.joint_names else -1
            if k >= 0 and not lo[k] <= q <= hi[k]:
                raise ValueError(f"metadata hand_open_pos_rad of {j} ({q}) lies outside its range")
        if not isinstance(self.timing, ThrowTiming):
            raise ValueError(f"metadata timing must be a timing record, got {type(self.timing).__name__}")
        _numbers("timing.control_dt_s", [self.timing.control_dt_s], low=0.002, high=0.1)
        _numbers("physics_dt_s", [self.physics_dt_s], low=0.0, strict=True)
        _numbers("max_sensor_latency_s", [self.max_sensor_latency_s], low=0.0, high=1.0)
        _numbers("max_actuation_latency_s", [self.max_actuation_latency_s], low=0.0, high=1.0)
        _numbers("privileged_noise_blend", [self.privileged_noise_blend], low=0.0, high=1.0)
        _numbers("displacement_samples_m", self.displacement_samples_m, low=0.0)
        b_lo, b_hi = _numbers("base_height_range_m", self.base_height_range_m, low=0.0)
        if not b_lo < b_hi:
            raise ValueError("metadata base_height_range_m must be (low, high) with low < high")
        _numbers("observation term scales", [t.scale for t in self.observation_terms])
        if not isinstance(self.dc_motors, dict) or set(self.dc_motors) != set(self.joint_names):
            raise ValueError("metadata dc_motors must hold one entry per joint")
        for joint, motor in self.dc_motors.items():
            try:
                torques = [motor["stall_torque_nm"], motor["continuous_torque_nm"]]
                speed = motor["no_load_speed_rad_s"]
            except (KeyError, TypeError):
                raise ValueError(f"metadata dc_motors[{joint!r}] lacks its torques or no-load speed") from None
            _numbers(f"dc_motors[{joint!r}] torques", torques, low=0.0, strict=True)
            if speed is not None:
                _numbers(f"dc_motors[{joint!r}] no_load_speed_rad_s", [speed], low=0.0, strict=True)

    def _check_names(self) -> None:
        """The names must be this robot's, or the contract is refused: each name once, the robot's
        own joints in its order, the action joints its driven body and arm joints (never the hand's)."""
        from throwlab.robots.specs import ROBOTS, get_robot_spec

        for name in ("joint_names", "action_joints", "hand_joints", "foot_names"):
            names = list(getattr(self, name))
            if not all(isinstance(n, str) for n in names):
                raise ValueError(f"metadata {name} must be strings")
            twice = sorted({n for n in names if names.count(n) > 1})
            if twice:
                raise ValueError(f"metadata {name} lists {', '.join(twice)[:120]} more than once")
        if self.robot not in ROBOTS:
            raise ValueError(f"metadata robot {str(self.robot)[:60]!r} is not one of {', '.join(ROBOTS)}")
        spec = get_robot_spec(self.robot)
        if tuple(self.joint_names) != spec.actuated_joints:
            raise ValueError(f"metadata joint_names are not the {self.robot}'s actuated joints in their order")
        if tuple(self.hand_joints) != spec.hand_joints:
            raise ValueError(f"metadata hand_joints are not the {self.robot}'s hand joints")
        drivable = set(spec.body_joints) | set(spec.arm_joints)
        stray = [j for j in self.action_joints if j not in drivable]
        if stray:
            raise ValueError(f"metadata action_joints must be body or arm joints, not {', '.join(stray)[:120]}")
        driven = (spec.body_joints if self.body_mode == "full" else ()) + spec.arm_joints
        if tuple(self.action_joints) != driven:
            raise ValueError(
                f"metadata action_joints are not the {self.robot}'s driven joints in the policy's order "
                f"({'body then arm' if self.body_mode == 'full' else 'arm'} joints, as throwlab export writes them)"
            )

    def _check_meaning(self) -> None:
        """What the numbers say must be so for this robot, or the contract is refused (their bounds:
        :meth:`_check_numbers`): joint limits inside the robot's own, a control period that is a
        whole number of physics steps, the throw's timing in whole control steps, file names that
        stay in the export directory, a SHA-256 for the ONNX file."""
        ratio = self.control_dt_s / self.physics_dt_s
        if not (self.physics_dt_s <= self.control_dt_s and abs(ratio - round(ratio)) < 1e-6):
            raise ValueError("metadata timing.control_dt_s must be a whole number of physics_dt_s")
        from throwlab.robots.mjcf_ranges import joint_ranges

        ranges = joint_ranges(self.robot)
        for joint, (lo, hi) in zip(self.joint_names, self.joint_pos_limits_rad, strict=True):
            r_lo, r_hi = ranges[joint]
            if lo < r_lo - 1e-6 or hi > r_hi + 1e-6:
                raise ValueError(
                    f"metadata joint_pos_limits_rad of {joint} ({lo:g}, {hi:g}) exceed the robot's ({r_lo:g}, {r_hi:g})"
                )
        for name in ("onnx_file", "torchscript_file"):
            file = getattr(self, name)
            if not (isinstance(file, str) and file and Path(file).name == file and file not in (".", "..")):
                raise ValueError(f"metadata {name} must be a file name in the export directory, got {str(file)[:60]!r}")
        rec = self.recurrent
        if rec is not None:
            sizes = [rec.get("num_layers"), rec.get("hidden_size")] if isinstance(rec, dict) else []
            if not (
                isinstance(rec, dict)
                and set(rec) == {"type", "num_layers", "hidden_size"}
                and rec["type"] == "gru"
                and all(isinstance(v, int) and not isinstance(v, bool) and 1 <= v <= 4096 for v in sizes)
            ):
                raise ValueError(
                    f"metadata recurrent must be null or {{type: gru, num_layers, hidden_size}} (counts), got {short_repr(rec)}"
                )
        io = (("obs", "h_in"), ("actions", "h_out")) if rec is not None else (("obs",), ("actions",))
        if (tuple(self.onnx_inputs), tuple(self.onnx_outputs)) != io:
            raise ValueError(
                f"metadata onnx_inputs/onnx_outputs must be {list(io[0])} / {list(io[1])} for this network"
            )
        sha = self.onnx_sha256
        if not (isinstance(sha, str) and len(sha) == 64 and all(c in "0123456789abcdef" for c in sha)):
            raise ValueError("metadata onnx_sha256 must be the ONNX file's SHA-256 (64 hex digits): export again")

    @property
    def num_actions(self) -> int:
        """Driven joints + the release column."""
        return len(self.action_joints) + 1

    def term(self, name: str) -> ObservationTerm:
        for t in self.observation_terms:
            if t.name == name:
                return t
        raise KeyError(name)

    @property
    def observes_latency(self) -> bool:
        """The policy observes its robot's sensor and actuation latency (the ``latency`` term)."""
        return any(t.name == "latency" for t in self.observation_terms)

    @property
    def observes_release_delay(self) -> bool:
        """The policy observes its gripper's opening delay (the ``release_delay`` term)."""
        return any(t.name == "release_delay" for t in self.observation_terms)

    @property
    def control_dt_s(self) -> float:
        """The control period (s), ``timing.control_dt_s``."""
        return self.timing.control_dt_s

    @property
    def release_delay_range_s(self) -> tuple[float, float]:
        """(shortest, longest) opening delay (s) the policy was trained with."""
        t = self.timing
        return t.release_delay_s - t.release_delay_jitter_s, t.release_delay_s + t.release_delay_jitter_s

    def steps(self, duration_s: float) -> int:
        """A duration in control steps: the first step at or after it
        (:func:`throwlab.throw_protocol.steps_at_or_after`)."""
        return steps_at_or_after(duration_s, self.control_dt_s)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> PolicyContract:
        if not isinstance(data, dict):
            raise ValueError("metadata must be a JSON object")
        if data.get("format") != FORMAT:
            raise ValueError(
                f"not a throwlab deploy metadata file (format {short_repr(data.get('format'))}, expected {FORMAT!r})"
            )
        # An export that predates the timing record holds its fields flat (and, older still, neither
        # the minimum release time nor the jitter: 0 then).
        data = timing_as_one_record(data, "metadata", "timing", min_release_time_s=0.0, release_delay_jitter_s=0.0)
        known = {f.name for f in fields(cls)}
        # Fields with a default were added later: an export that predates them has the default.
        required = {f.name for f in fields(cls) if f.default is MISSING and f.default_factory is MISSING}
        missing = sorted(required - set(data))
        if missing:
            raise ValueError(f"metadata lacks {', '.join(missing)}")
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"metadata has unknown keys: {', '.join(unknown)}")
        for f in fields(cls):
            words, check = _JSON_TYPES[f.type]
            if f.name in data and not check(data[f.name]):
                raise ValueError(f"metadata {f.name} must be {words}, got {short_repr(data[f.name])}")
        d = dict(data)
        lacking = [key for key in TIMING_KEYS if key not in d["timing"]]
        if lacking:
            raise ValueError(f"metadata timing lacks {', '.join(lacking)}")
        d["timing"] = ThrowTiming.from_dict(d["timing"], "metadata timing")
        try:
            d["trained_difficulty"] = Difficulty.from_dict(d["trained_difficulty"])
        except ValueError as err:
            raise ValueError(f"metadata trained_difficulty: {err}") from None
        try:
            d["observation_terms"] = tuple(ObservationTerm(**t) for t in d["observation_terms"])
            d["joint_pos_limits_rad"] = tuple((float(lo), float(hi)) for lo, hi in d["joint_pos_limits_rad"])
        except (TypeError, ValueError) as err:
            raise ValueError(f"metadata observation_terms/joint_pos_limits_rad malformed: {err}") from None
        for key in (
            "joint_names",
            "home_joint_pos_rad",
            "kp_nm_per_rad",
            "kd_nms_per_rad",
            "action_joints",
            "action_scale_rad",
            "hand_joints",
            "hand_open_pos_rad",
            "foot_names",
            "displacement_samples_m",
            "onnx_inputs",
            "onnx_outputs",
            "base_height_range_m",
        ):
            if not isinstance(d[key], list):
                raise ValueError(f"metadata {key} must be a list, got {type(d[key]).__name__}")
            d[key] = tuple(d[key])
        return cls(**d)

    def save(self, directory: str | Path) -> Path:
        path = Path(directory) / METADATA_FILE
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=1, ensure_ascii=False))
        tmp.replace(path)
        return path


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


def _list_of(check) -> Any:
    return lambda v: isinstance(v, list) and all(check(x) for x in v)


# What each field's annotation means in JSON (checked before anything is built from it): its
# description in an error line, and the check.
_JSON_TYPES: dict[str, tuple[str, Any]] = {
    "str": ("a string", lambda v: isinstance(v, str)),
    "float": ("a number", _is_number),
    "int": ("an integer", lambda v: isinstance(v, int) and not isinstance(v, bool)),
    "bool": ("true or false", lambda v: isinstance(v, bool)),
    "tuple[str, ...]": ("a list of strings", _list_of(lambda x: isinstance(x, str))),
    "tuple[float, ...]": ("a list of numbers", _list_of(_is_number)),
    "tuple[float, float]": ("a (low, high) pair of numbers", lambda v: _list_of(_is_number)(v) and len(v) == 2),
    "tuple[tuple[float, float], ...]": (
        "a list of (low, high) pairs of numbers",
        _list_of(lambda x: _list_of(_is_number)(x) and len(x) == 2),
    ),
    "tuple[ObservationTerm, ...]": ("a list of term objects", _list_of(lambda x: isinstance(x, dict))),
    "dict[str, Any] | None": ("an object or null", lambda v: v is None or isinstance(v, dict)),
    "dict[str, dict[str, float | None]]": (
        "an object of objects",
        lambda v: isinstance(v, dict) and all(isinstance(x, dict) for x in v.values()),
    ),
    "Difficulty": ("an object", lambda v: isinstance(v, dict)),
    "ThrowTiming": ("an object", lambda v: isinstance(v, dict)),
}


def _numbers(
    name: str, values, *, low: float | None = None, high: float | None = None, strict: bool = False
) -> list[float]:
    """``values`` as floats, each finite and within [low, high] (``strict``: > low), or a one-line error."""
    values = list(values)
    if any(isinstance(v, bool) or not isinstance(v, numbers.Real) for v in values):
        raise ValueError(f"metadata {name} must be numbers, got {short_repr(values)}")
    out = [float(v) for v in values]
    for v in out:
        if not math.isfinite(v):
            raise ValueError(f"metadata {name} must be finite, got {v}")
        if low is not None and (v <= low if strict else v < low):
            raise ValueError(f"metadata {name} must be {'>' if strict else '>='} {low:g}, got {v}")
        if high is not None and v > high:
            raise ValueError(f"metadata {name} must be <= {high:g}, got {v}")
    return out


def load_contract(directory_or_file: str | Path) -> PolicyContract:
    """The contract of an export directory (or its metadata.json), with a clear error if unusable."""
    path = Path(directory_or_file)
    if path.is_dir():
        path = path / METADATA_FILE
    if not path.exists():
        raise FileNotFoundError(f"no deploy metadata at {path} (run `throwlab export` first)")
    try:
        data = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise ValueError(f"cannot read {path}: {err}") from None
    return PolicyContract.from_dict(data)
