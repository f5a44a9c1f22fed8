"""Latency compensation's rule (``ThrowEnvCfg.compensate_latency``), written once for the env
(torch tensors, a batch of envs) and the deploy runtime (numpy arrays, one robot)."""

from __future__ import annotations

from typing import TypeVar

Array = TypeVar("Array")


def extrapolated(x: Array, x_prev: Array, lead: Array | float) -> Array:
    """x̂ = x + lead · (x − x₋): readings ``x`` carried ``lead`` = a / Δ of their own change ahead,
    where x₋ is the previous control step's reading, Δ the time between the two and a how far
    ahead they are wanted (the readings' age plus the actuation latency: when the action chosen
    from them reaches the drives). ``lead`` broadcasts over ``x`` (per env: shape (N, 1))."""
    return x + lead * (x - x_prev)
