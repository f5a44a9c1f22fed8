"""The throw's per-tick rules, written once: the env (torch, every env at once) and the deploy
runtime (numpy, one robot) call the same functions.

Each rule is a comparison of step counts, so it is written with ``>``, ``>=``, ``<``, ``-``, ``&``
and ``~`` only, which torch tensors and numpy arrays (and numpy scalars: the runtime passes its
flags as ``np.bool_``) evaluate alike. Steps are control steps (the env's ``state.step``, the
runtime's tick count); ``-1`` marks "not yet" (no release command, no release).
"""

from __future__ import annotations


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
