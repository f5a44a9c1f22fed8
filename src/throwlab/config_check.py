"""Values from a JSON config checked against a typed config dataclass, with the field's name in the error.

``from_dict`` of every config calls :func:`coerce_fields`: a config file with ``num_envs: 16.5``,
``learning_rate: "fast"`` or ``"ppo": null`` gets one line naming the field, not a ``TypeError``
deep inside MuJoCo or torch. JSON lists become the tuples the dataclasses declare.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import types
import typing
from pathlib import Path
from typing import Any, Literal, Union


def short_repr(value: Any, limit: int = 60) -> str:
    """``value`` as an error message echoes it: its repr, cut to ``limit`` characters (a bad value
    of megabytes must not become a line of megabytes)."""
    text = repr(value)
    return text if len(text) <= limit else text[:limit] + "…"


def name_list(names, limit: int = 200) -> str:
    """Key names for an error line: as they are where printable, else as their repr; cut to ``limit``."""
    text = ", ".join(n if isinstance(n, str) and n.isprintable() and n else repr(n) for n in names)
    return text if len(text) <= limit else text[:limit] + "…"


def section(data: dict[str, Any], key: str, where: str) -> dict[str, Any]:
    """``data[key]`` as a dict (missing: empty), or a one-line error naming it."""
    value = data.get(key, {})
    if not isinstance(value, dict):
        raise ValueError(f"config field {where}{key} must be an object, got {type(value).__name__}")
    return dict(value)


def coerce_fields(cls: type, data: dict[str, Any], where: str = "") -> dict[str, Any]:
    """``data`` with every value that has a field in ``cls`` checked (and lists made tuples).

    Nested dataclass fields are left to their own ``from_dict``; unknown keys are the caller's.
    """
    hints = typing.get_type_hints(cls)
    out = dict(data)
    for f in dataclasses.fields(cls):
        if f.name not in out:
            continue
        kind = hints[f.name]
        if _is_dataclass_type(kind):
            continue
        out[f.name] = _coerce(out[f.name], kind, f"{where}{f.name}")
    return out


def _is_dataclass_type(kind: Any) -> bool:
    args = typing.get_args(kind) if _is_union(kind) else (kind,)
    return any(dataclasses.is_dataclass(a) for a in args)


def _is_union(kind: Any) -> bool:
    return typing.get_origin(kind) in (Union, types.UnionType)


def _coerce(value: Any, kind: Any, name: str) -> Any:
    def fail() -> typing.NoReturn:
        raise ValueError(f"config field {name} must be {_describe(kind)}, got {short_repr(value)}")

    origin = typing.get_origin(kind)
    if kind is Any:
        return value
    if _is_union(kind):
        for option in typing.get_args(kind):
            try:
                return _coerce(value, option, name)
            except ValueError:
                continue
        fail()
    if kind is type(None):
        if value is not None:
            fail()
        return None
    if origin is Literal:
        if value not in typing.get_args(kind):
            fail()
        return value
    if kind is bool:
        if not isinstance(value, bool):
            fail()
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            fail()
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            fail()
        return float(value)
    if kind is str:
        if not isinstance(value, str):
            fail()
        return value
    if origin is tuple:
        args = typing.get_args(kind)
        if not isinstance(value, list | tuple):
            fail()
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{name}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            fail()
        return tuple(_coerce(v, a, f"{name}[{i}]") for i, (v, a) in enumerate(zip(value, args, strict=True)))
    if origin in (dict, list) or kind in (dict, list):
        if not isinstance(value, origin or kind):
            fail()
        return value
    return value


def _describe(kind: Any) -> str:
    if _is_union(kind):
        return " or ".join(_describe(a) for a in typing.get_args(kind))
    if kind is type(None):
        return "null"
    if typing.get_origin(kind) is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(kind))
    if typing.get_origin(kind) is tuple:
        args = typing.get_args(kind)
        if len(args) == 2 and args[1] is Ellipsis:
            return f"a list of {_describe(args[0])}"
        return f"a list of {len(args)} ({', '.join(_describe(a) for a in args)})"
    return {bool: "true or false", int: "an integer", float: "a number", str: "a string"}.get(
        kind, getattr(kind, "__name__", str(kind))
    )


def check_r_range(r_range_m: tuple[float, float]) -> None:
    lo, hi = r_range_m
    if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
        raise ValueError(f"target distance range must satisfy 0 < low <= high (m), got {tuple(r_range_m)}")


def check_unit_interval(name: str, value: float) -> None:
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must lie in [0, 1], got {value}")


def check_wait(wait_s: float) -> None:
    if not 0.0 <= wait_s <= 2.0 + 1e-9:
        raise ValueError(f"stability wait must lie in [0, 2] s, got {wait_s}")


def check_writable_dir(path: str | Path) -> None:
    """Check that the directory ``path`` can be made and written into, before any long work starts.

    The check makes what is missing of ``path`` and writes a temporary file there, then removes
    the directories it made, so that a command that fails later leaves nothing behind: each
    writer makes its own directory when it writes.
    """
    import tempfile

    made: list[Path] = []  # the directories this check creates, deepest first
    missing = Path(path).absolute()
    while not missing.exists() and missing != missing.parent:
        made.append(missing)
        missing = missing.parent
    try:
        Path(path).mkdir(parents=True, exist_ok=True)
        with tempfile.TemporaryFile(dir=path):
            pass
    except OSError as err:
        raise ValueError(f"cannot write into {path}: {err.strerror or err}") from None
    finally:
        for directory in made:
            with contextlib.suppress(OSError):  # not made (the error above), or no longer empty
                directory.rmdir()
