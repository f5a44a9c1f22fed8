"""A flight recorder for the deploy runtime: every tick written to an MCAP file (numpy + mcap).

What diagnoses a miss on a robot is what each tick read, observed, commanded, and why it held.
:class:`FlightRecorder` writes that, tick by tick, to an `MCAP <https://mcap.dev>`_ file (the
robotics log format; Foxglove opens it), as JSON messages on two channels:

- ``/throwlab/throw``: one message per throw, at its start: the target (θ̃, φ rad, r m), the
  gripper's delay and the latencies the controller was given, and the state of the controller's
  random generator (JSON text; the draws of the unmeasurable privileged observation), so that the
  same export replays the throw's very draws (``throwlab view --log``'s plan).
- ``/throwlab/tick``: one message per control tick: the tick number and the loop's clock (s); the
  reading (stamp, age, joint positions and velocities, the IMU's velocity and gravity direction;
  null where the driver returned none); the observation and the action the policy was given and
  returned this tick (null where the tick held before it); the joint targets sent; whether the
  release was sent and the pose is held; the faults raised this tick (kind, message); the tick's
  compute time (s); and, where the robot offers one (``world_state()``: a simulator's truth, or a
  motion-capture system's), the world as it was when the tick read its sensors (base position and
  orientation, true joint positions, the ball's position and velocity, whether it has left the
  hand), which ``throwlab view --log`` draws; null otherwise.

The file's metadata record ``throwlab`` names the policy (preset, ONNX digest, joint names and the
observation's terms), so a log can be read against its export. :func:`read_flight_log` reads a
file back. :func:`throwlab.deploy.runtime.run_loop` records with ``recorder=``; ``throwlab sim2sim``
always does (``flight.mcap`` in its export directory, or ``--log``).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from throwlab.deploy.contract import PolicyContract
from throwlab.deploy.robot import RobotState, TickOutput

TICK_TOPIC = "/throwlab/tick"
THROW_TOPIC = "/throwlab/throw"
METADATA_NAME = "throwlab"
FLIGHT_LOG_VERSION = 1

_TICK_SCHEMA = {
    "title": "throwlab.Tick",
    "type": "object",
    "properties": {
        "tick": {"type": "integer"},
        "time_s": {"type": "number"},
        "reading": {"type": ["object", "null"]},
        "observation": {"type": ["array", "null"], "items": {"type": "number"}},
        "action": {"type": ["array", "null"], "items": {"type": "number"}},
        "joint_targets_rad": {"type": "array", "items": {"type": "number"}},
        "release": {"type": "boolean"},
        "holding": {"type": "boolean"},
        "faults": {"type": "array", "items": {"type": "object"}},
        "compute_s": {"type": "number"},
        "world": {"type": ["object", "null"]},
    },
}
_THROW_SCHEMA = {
    "title": "throwlab.Throw",
    "type": "object",
    "properties": {
        "throw": {"type": "integer"},
        "target": {"type": "array", "items": {"type": "number"}},
        "release_delay_s": {"type": "number"},
        "sensor_latency_s": {"type": "number"},
        "actuation_latency_s": {"type": "number"},
        "rng_state": {"type": ["string", "null"]},
    },
}


def _floats(values) -> list[float] | None:
    """A JSON-ready list of floats (non-finite values as None: JSON has no NaN)."""
    if values is None:
        return None
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, dtype=np.float64).reshape(-1)]


_WORLD_FIELDS = ("base_pos_w_m", "base_quat_w", "joint_pos_rad", "ball_pos_w_m", "ball_vel_w_mps")
"""A world state's arrays (a robot's ``world_state()`` gives these and ``released``)."""


def _world(world: dict[str, Any] | None) -> dict[str, Any] | None:
    if world is None:
        return None
    out: dict[str, Any] = {name: _floats(world[name]) for name in _WORLD_FIELDS if world.get(name) is not None}
    out["released"] = bool(world.get("released", False))
    return out


def _reading(state: RobotState | None) -> dict[str, Any] | None:
    if state is None:
        return None
    out: dict[str, Any] = {
        "stamp_s": float(state.stamp_s),
        "age_s": None if state.age_s is None else float(state.age_s),
        "joint_pos_rad": _floats(state.joint_pos_rad),
        "joint_vel_rad_s": _floats(state.joint_vel_rad_s),
        "base_lin_vel_b_mps": _floats(state.base_lin_vel_b_mps),
        "projected_gravity_b": _floats(state.projected_gravity_b),
    }
    for name in ("foot_pitch_w_rad", "ball_pos_c_m", "ball_vel_c_mps"):
        value = getattr(state, name)
        if value is not None:
            out[name] = _floats(value)
    return out


def _rng_state(controller) -> str | None:
    """The controller's numpy generator state as JSON text (its 128-bit integers kept exact)."""
    rng = getattr(controller, "rng", None)
    return None if rng is None else json.dumps(rng.bit_generator.state)


class FlightRecorder:
    """Writes a deploy runtime's ticks to an MCAP file (see the module docstring); a context manager.

    ``start_throw`` at each throw's start (after the controller's reset), ``record`` after each tick.
    The file is complete (readable, indexed) once :meth:`close` has run.
    """

    def __init__(self, path: str | Path, contract: PolicyContract) -> None:
        from mcap.writer import Writer

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self._file = open(self.path, "wb")  # noqa: SIM115 (closed by close())
        except OSError as err:
            raise ValueError(f"cannot write the flight log {self.path}: {err}") from None
        self._writer = Writer(self._file)
        self._writer.start(profile="", library="throwlab")
        tick_schema = self._writer.register_schema("throwlab.Tick", "jsonschema", json.dumps(_TICK_SCHEMA).encode())
        throw_schema = self._writer.register_schema("throwlab.Throw", "jsonschema", json.dumps(_THROW_SCHEMA).encode())
        self._tick_channel = self._writer.register_channel(TICK_TOPIC, "json", tick_schema)
        self._throw_channel = self._writer.register_channel(THROW_TOPIC, "json", throw_schema)
        self._writer.add_metadata(
            METADATA_NAME,
            {
                "version": str(FLIGHT_LOG_VERSION),
                "preset": contract.preset,
                "onnx_sha256": contract.onnx_sha256,
                "control_dt_s": repr(contract.control_dt_s),
                "joint_names": json.dumps(list(contract.joint_names)),
                "observation_terms": json.dumps(
                    [{"name": t.name, "start": t.start, "stop": t.stop} for t in contract.observation_terms]
                ),
            },
        )
        self._sequence = 0
        self._throws = 0
        self._faults_seen = 0
        self._last_time_s = 0.0
        self.closed = False

    def _write(self, channel: int, time_s: float, message: dict[str, Any]) -> None:
        # MCAP times are integer nanoseconds; a log's must not go backwards.
        self._last_time_s = max(self._last_time_s, float(time_s))
        stamp = int(round(self._last_time_s * 1e9))
        self._writer.add_message(
            channel, log_time=stamp, data=json.dumps(message).encode(), publish_time=stamp, sequence=self._sequence
        )
        self._sequence += 1

    def start_throw(self, controller, target: tuple[float, float, float], time_s: float) -> None:
        """One ``/throwlab/throw`` message: the throw's target and what the controller was told."""
        self._faults_seen = len(controller.faults)
        self._write(
            self._throw_channel,
            time_s,
            {
                "throw": self._throws,
                "target": [float(v) for v in target],
                "release_delay_s": float(getattr(controller, "release_delay_s", math.nan)),
                "sensor_latency_s": float(getattr(controller, "sensor_latency_s", 0.0)),
                "actuation_latency_s": float(getattr(controller, "actuation_latency_s", 0.0)),
                "rng_state": _rng_state(controller),
            },
        )
        self._throws += 1

    def record(
        self,
        tick: int,
        time_s: float,
        state: RobotState | None,
        controller,
        out: TickOutput,
        compute_s: float,
        world: dict[str, Any] | None = None,
    ) -> None:
        """One ``/throwlab/tick`` message for the tick just run (``controller`` after its tick;
        ``world``: the robot's ``world_state()`` when the tick read its sensors, if it has one)."""
        faults = controller.faults[self._faults_seen :]
        self._faults_seen = len(controller.faults)
        self._write(
            self._tick_channel,
            time_s,
            {
                "tick": int(tick),
                "time_s": float(time_s),
                "reading": _reading(state),
                "observation": _floats(getattr(controller, "last_obs", None)),
                "action": _floats(getattr(controller, "last_action", None)),
                "joint_targets_rad": _floats(out.joint_targets_rad),
                "release": bool(out.release),
                "holding": bool(out.holding),
                "faults": [{"tick": f.tick, "kind": f.kind, "message": f.message} for f in faults],
                "compute_s": float(compute_s),
                "world": _world(world),
            },
        )

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            try:
                self._writer.finish()
            finally:
                self._file.close()

    def __enter__(self) -> FlightRecorder:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


@dataclass
class FlightLog:
    """A flight log read back: its metadata, its throws and its ticks (messages as written)."""

    metadata: dict[str, Any]
    throws: list[dict[str, Any]] = field(default_factory=list)
    ticks: list[dict[str, Any]] = field(default_factory=list)
    tick_times_ns: list[int] = field(default_factory=list)
    """Each tick message's MCAP log time (ns)."""
    throw_first_tick: list[int] = field(default_factory=list)
    """For each throw, the index in :attr:`ticks` of its first tick (messages in the order written)."""

    def throw_ticks(self, throw: int) -> list[dict[str, Any]]:
        """The ticks of throw ``throw`` (from its start to the next throw's); a one-line error for
        a throw the log does not hold."""
        if not (isinstance(throw, int) and 0 <= throw < len(self.throws)):
            raise ValueError(
                f"the flight log holds {len(self.throws)} throws (0-{len(self.throws) - 1}), not {throw!r}"
            )
        stop = self.throw_first_tick[throw + 1] if throw + 1 < len(self.throws) else len(self.ticks)
        return self.ticks[self.throw_first_tick[throw] : stop]

    def array(self, key: str, sub: str | None = None) -> np.ndarray:
        """(T, K) one field of every tick (``sub``: a field of the reading; a number is one column),
        NaN where absent."""
        rows = [(t.get(key) if sub is None else (t.get(key) or {}).get(sub)) for t in self.ticks]
        rows = [[r] if isinstance(r, int | float) else r for r in rows]
        width = max((len(r) for r in rows if r is not None), default=0)
        out = np.full((len(rows), width), np.nan)
        for k, r in enumerate(rows):
            if r is not None:
                out[k] = [np.nan if v is None else v for v in r]
        return out


def read_flight_log(path: str | Path) -> FlightLog:
    """Read a :class:`FlightRecorder` file; a one-line ValueError for a file that is not one."""
    from mcap.exceptions import McapError
    from mcap.reader import make_reader

    try:
        with open(path, "rb") as f:
            reader = make_reader(f)
            meta = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
            if METADATA_NAME not in meta:
                raise ValueError(
                    f"{path} is an MCAP file but not a throwlab flight log (no '{METADATA_NAME}' metadata)"
                )
            info = meta[METADATA_NAME]
            log = FlightLog(
                metadata={
                    **info,
                    "joint_names": json.loads(info["joint_names"]),
                    "observation_terms": json.loads(info["observation_terms"]),
                }
            )
            # In the order written (a throw's message shares its first tick's time).
            messages = reader.iter_messages(topics=[TICK_TOPIC, THROW_TOPIC], log_time_order=False)
            for _, channel, message in sorted(messages, key=lambda m: m[2].sequence):
                data = json.loads(message.data)
                if channel.topic == TICK_TOPIC:
                    log.ticks.append(data)
                    log.tick_times_ns.append(int(message.log_time))
                else:
                    log.throws.append(data)
                    log.throw_first_tick.append(len(log.ticks))
    except (OSError, McapError, json.JSONDecodeError, KeyError, EOFError) as err:
        raise ValueError(f"cannot read the flight log {path}: {type(err).__name__}: {err}") from None
    return log
