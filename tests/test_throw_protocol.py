"""The throw's per-tick rules at hand-computed steps, the same on torch tensors (the env) and on
numpy values (the deploy runtime)."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from throwlab import throw_protocol as tp


def _both(fn, *columns):
    """``fn`` on torch tensors and on numpy arrays of the same columns, and on each row's numpy
    scalars as the runtime passes them: all three must agree."""
    as_torch = fn(*(torch.tensor(c) for c in columns)).tolist()
    as_numpy = fn(*(np.array(c) for c in columns)).tolist()
    rows = [bool(fn(*(np.array(c)[k][()] for c in columns))) for k in range(len(columns[0]))]
    assert as_torch == as_numpy == rows
    return as_torch


def test_the_release_is_commanded_above_the_threshold_once_after_the_minimum_time():
    # (release action, threshold, earlier command step, step, minimum steps)
    got = _both(
        tp.release_commanded,
        [1.5, 1.5, 1.0, 1.5, 1.5],
        [1.0, 1.0, 1.0, 1.0, 1.0],
        [-1, -1, -1, 12, -1],
        [15, 14, 20, 20, 0],
        [15, 15, 15, 15, 0],
    )
    # at the minimum: yes; one step early: no; at the threshold exactly: no (strictly above);
    # commanded before: no; no minimum: yes
    assert got == [True, False, False, False, True]


def test_the_ball_leaves_the_opening_delay_after_the_command_and_only_once():
    # (command step, released, step, wait steps): commanded at 20, a 5-step wait
    got = _both(
        tp.ball_leaves, [20, 20, 20, -1, 20], [False, False, True, False, False], [24, 25, 30, 30, 20], [5, 5, 5, 5, 0]
    )
    assert got == [False, True, False, False, True]


def test_actions_are_zeroed_from_the_given_steps_after_the_release():
    # (released, step, release step, steps): released at 30, zeroed 12 steps later
    got = _both(tp.actions_zeroed, [True, True, False, True], [41, 42, 42, 30], [30, 30, -1, 30], [12, 12, 12, 0])
    assert got == [False, True, False, True]


def test_the_joint_targets_are_home_plus_the_scaled_actions_the_hand_open_once_commanded_and_clipped():
    # 5 joints: 0 and 2 driven, 3 and 4 the hand, 1 neither; limits ±1 rad except joint 2's [−0.5, 0.5]
    home = [0.1, 0.2, 0.3, 0.0, 0.05]
    limits = [[-1.0, 1.0], [-1.0, 1.0], [-0.5, 0.5], [-1.0, 1.0], [-1.0, 1.0]]
    offsets = [[0.4, 0.1], [0.4, 0.4], [-2.0, -1.0]]  # (3 steps, 2 driven joints) rad
    commanded = [False, True, True]
    want = [
        [0.5, 0.2, 0.4, 0.0, 0.05],  # home + offsets, hand at home
        [0.5, 0.2, 0.5, -0.6, -0.7],  # joint 2 clipped at 0.5; the hand open
        [-1.0, 0.2, -0.5, -0.6, -0.7],  # both driven joints clipped below
    ]
    cols, hand, hand_open = [0, 2], [3, 4], [-0.6, -0.7]
    for lib in (lambda x: torch.as_tensor(np.array(x)), np.array):  # float64 both
        got = tp.joint_targets(
            lib(home), lib(cols), lib(offsets), lib(hand), lib(hand_open), lib(commanded), lib(limits)
        )
        np.testing.assert_allclose(np.asarray(got), want, rtol=0, atol=1e-12)
    # one robot, as the runtime passes it: a Python bool for the command
    one = tp.joint_targets(np.array(home), np.array(cols), np.array(offsets[1]), np.array(hand), np.array(hand_open),
                           True, np.array(limits))  # fmt: skip
    np.testing.assert_allclose(one, want[1], rtol=0, atol=1e-12)


def test_the_timing_record_counts_whole_control_steps_and_refuses_what_is_between_them():
    t = tp.ThrowTiming(
        control_dt_s=0.02, release_threshold=1.0, release_delay_s=0.1, release_delay_jitter_s=0.02,
        min_release_time_s=0.3, zero_actions_after_s=0.25,
    )  # fmt: skip
    # 0.1 / 0.02 = 5, 0.02 / 0.02 = 1, 0.3 / 0.02 = 15; 0.25 / 0.02 = 12.5 → the first step after it, 13
    assert (t.release_delay_steps, t.release_delay_jitter_steps, t.min_release_steps) == (5, 1, 15)
    assert t.zero_actions_after_steps == 13 and tp.steps_at_or_after(0.24, 0.02) == 12
    assert tp.steps_at_or_after(0.1 + 1e-9, 0.02) == 5  # float noise above a whole step is that step
    base = dict(vars(t))
    for change, message in (
        ({"release_delay_s": 0.11}, r"release_delay_s \(0.11 s\) must be a multiple of the control step"),
        ({"min_release_time_s": 0.01}, "min_release_time_s .* multiple of the control step"),
        ({"release_delay_jitter_s": 0.12}, "must not exceed release_delay_s"),
        ({"release_delay_s": float("nan")}, "release_delay_s must be finite"),
        ({"control_dt_s": 0.0}, "control_dt_s must be > 0"),
        ({"zero_actions_after_s": -0.1}, "zero_actions_after_s must be >= 0"),
    ):
        with pytest.raises(ValueError, match=message):
            tp.ThrowTiming(**{**base, **change})
    with pytest.raises(ValueError, match="at most 60 s"):
        tp.ThrowTiming(**{**base, "zero_actions_after_s": 61.0})


def test_the_timing_record_reads_back_what_it_writes_and_names_what_is_wrong():
    t = tp.ThrowTiming(release_delay_jitter_s=0.02, min_release_time_s=0.3)
    assert tp.ThrowTiming.from_dict(t.to_dict()) == t and list(t.to_dict()) == list(tp.TIMING_KEYS)
    # Keys left out take the defaults: the paper's 50 Hz, threshold 1, 0.1 s hand, zeroed after 0.25 s.
    assert tp.ThrowTiming.from_dict({"min_release_time_s": 0.3}) == tp.ThrowTiming(min_release_time_s=0.3)
    assert vars(tp.ThrowTiming()) == {
        "control_dt_s": 0.02, "release_threshold": 1.0, "release_delay_s": 0.1, "release_delay_jitter_s": 0.0,
        "min_release_time_s": 0.0, "zero_actions_after_s": 0.25,
    }  # fmt: skip
    assert t.without_jitter() == tp.ThrowTiming(min_release_time_s=0.3)
    for data, message in (
        ([], "env.timing must be an object, got list"),
        ({"release_dealy_s": 0.1}, "unknown env.timing keys: release_dealy_s"),
        ({"release_delay_s": "0.1"}, "env.timing.release_delay_s must be a number"),
        ({"release_delay_s": True}, "env.timing.release_delay_s must be a number"),
        ({"release_delay_s": 0.13}, r"env.timing: release_delay_s \(0.13 s\) must be a multiple"),
    ):
        with pytest.raises(ValueError, match=message):
            tp.ThrowTiming.from_dict(data, "env.timing")
