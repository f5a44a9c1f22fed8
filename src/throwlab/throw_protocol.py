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

from array_api_compat import array_namespace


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
