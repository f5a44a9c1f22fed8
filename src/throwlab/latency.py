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


# A latency that is a whole number of control periods up to float rounding holds that many.
_WHOLE_PERIOD_SLACK = 1e-6


def release_hold_steps(actuation_latency_s: Array, control_dt_s: float) -> Array:
    """⌈actuation latency / control period⌉: the control steps the ball's leaving is held beyond
    the hand's delay under latency compensation, so that it leaves when the targets of the release
    command's step reach the drives (the hand's targets pass through the actuation latency like
    every target; the ball's leaving is the gripper's end-to-end delay and is not otherwise delayed).
    Floats in, whole numbers as floats out (``torch`` tensors or numpy arrays or Python floats)."""
    return -((_WHOLE_PERIOD_SLACK - actuation_latency_s / control_dt_s) // 1)
