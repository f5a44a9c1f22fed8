"""The throwing task's observation terms, declared once (stdlib only).

Each term is one :class:`ObservationTermSpec`: its name, size, unit, scale, training noise, and
which group sees it. :class:`~throwlab.tasks.throw.env.ThrowEnv` builds both observation groups'
layouts from this table (and has one value function per term); the deploy contract's known terms
(:data:`DEPLOYABLE_TERMS`) and the runtime's observation builder follow the same names. Adding a
term is one entry here, one value function in the env and, if a robot can compute it, one in the
runtime.

Groups (the paper's asymmetric actor-critic): the *policy* group is what a real robot can compute;
the *critic* group starts with the policy group's terms without noise, then the terms the policy
does not see (the switchable ones switched off, unless they follow from what the critic already
has), then terms only a simulator knows.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

Role = Literal["policy", "switchable", "critic"]
SizeName = Literal["joints", "actions", "feet", "action_history", "joint_history"]

ACTION_HISTORY_STEPS = 3
"""Control steps of the ``action_history`` term: the actions sent 2 to 4 steps ago, which with
``prev_action`` cover the 80 ms that ``--robust``'s longest sensor plus actuation latency hold in
flight (4 steps of 20 ms)."""

JOINT_HISTORY_STEPS = 3
"""Control steps of the ``joint_history`` term: the joint positions and velocities the policy
observed at its 3 previous ticks (60 ms). With the actions it sent then (``prev_action``,
``action_history``), how its joints answered its targets: what tells a policy its drives' gains
and its links' inertia."""


def term_sizes(*, joints: int, actions: int, feet: int) -> dict[str, int]:
    """The entries of each named size (:attr:`ObservationTermSpec.dim`) on a robot with these counts."""
    return {
        "joints": joints,
        "actions": actions,
        "feet": feet,
        "action_history": ACTION_HISTORY_STEPS * actions,
        "joint_history": JOINT_HISTORY_STEPS * 2 * joints,
    }


@dataclass(frozen=True)
class ObservationTermSpec:
    """One observation term: observed = scale · value (+ uniform noise of half-width ``noise`` in the policy group)."""

    name: str
    dim: int | SizeName
    """Entries: a number, or a size of the robot's (:func:`term_sizes`)."""
    unit: str
    role: Role
    """policy: always in the policy group; switchable: in it when the env flag ``switch`` is on;
    critic: only in the critic group (simulator-only)."""
    scale: float = 1.0
    noise_field: str | None = None
    """The ``DomainRandomizationCfg`` field holding the training noise's half-width (None: no noise)."""
    switch: str | None = None
    """switchable terms: the ``ThrowEnvCfg`` flag that puts the term in the policy group."""
    critic_when_off: bool = True
    """switchable terms: the critic observes the term while the policy does not (False where it
    follows from the critic's other terms)."""
    measured: bool = False
    """Read from the robot's sensors (IMU, joint encoders, and what is computed from them): what a
    sensor latency delays. The command, the previous action and the release flags are the
    controller's own and current."""
    privileged: bool = False
    """Only a simulator knows it: a policy that observes it is a teacher (a study of what knowing
    it is worth, or a source to distil), never exported to a robot."""


OBSERVATION_TERMS: tuple[ObservationTermSpec, ...] = (
    # The paper's policy state.
    ObservationTermSpec("base_lin_vel_b", 3, "m/s", "policy", noise_field="base_lin_vel_noise_mps", measured=True),
    ObservationTermSpec("command", 4, "(θ̃, cos φ, sin φ, r m)", "policy"),
    ObservationTermSpec("joint_pos_rel", "joints", "rad", "policy", noise_field="joint_pos_noise_rad", measured=True),
    ObservationTermSpec(
        "joint_vel", "joints", "rad/s", "policy", scale=0.1, noise_field="joint_vel_noise_rad_s", measured=True
    ),
    ObservationTermSpec("prev_action", "actions", "1", "policy"),
    # Switchable (tuning, paper Table III; the guidance: docs/efficiency.md).
    ObservationTermSpec("ball_released", 1, "1", "switchable", switch="observe_ball_released"),
    ObservationTermSpec("displacement_if_released", 1, "m", "switchable", switch="observe_displacement", measured=True),
    # (The roll is already in the critic's projected gravity; the feet's pitch follows from the base
    # orientation and the joint positions; the guidance from the ball's state and the command.)
    ObservationTermSpec(
        "base_roll", 1, "rad", "switchable", switch="observe_body_roll", critic_when_off=False, measured=True
    ),
    ObservationTermSpec(
        "foot_pitch_w", "feet", "rad", "switchable", switch="observe_foot_pitch", critic_when_off=False, measured=True
    ),
    ObservationTermSpec(
        "release_velocity_error",
        3,
        "m/s",
        "switchable",
        switch="observe_release_guidance",
        critic_when_off=False,
        measured=True,
    ),
    ObservationTermSpec(
        "release_velocity_error_t",
        3,
        "m/s",
        "switchable",
        switch="observe_release_guidance_target_frame",
        critic_when_off=False,
        measured=True,
    ),
    # The gripper's opening delay, measured once on the robot (the critic sees it only where the
    # policy does, so that layouts without it stay as they were).
    ObservationTermSpec("release_delay", 1, "s", "switchable", switch="observe_release_delay", critic_when_off=False),
    # The robot's sensor and actuation latency (s), measured on it: the reading's age and the time
    # from a command to the drives (the critic sees them only where the policy does).
    ObservationTermSpec("latency", 2, "s", "switchable", switch="observe_latency", critic_when_off=False),
    # The policy's own earlier actions (a_{t-2}, …, newest first): with prev_action, what a
    # latency still holds in flight, so that a delayed reading and the actions since make a state.
    ObservationTermSpec(
        "action_history", "action_history", "1", "switchable", switch="observe_action_history", critic_when_off=False
    ),
    # The joint readings the policy observed at its previous ticks (the controller's own memory of
    # its observations, as observed: scaled, late, offset, noisy and compensated as they were):
    # (joint_pos_rel, joint_vel) of t−1, t−2, t−3, newest first, the current ones repeated where an
    # episode starts (a robot that stood still). Its scale is 1: the entries are already scaled.
    ObservationTermSpec(
        "joint_history",
        "joint_history",
        "rad, 0.1 rad/s (as observed)",
        "switchable",
        switch="observe_joint_history",
        critic_when_off=False,
    ),
    # The robot's physics departures from its model, as drawn (privileged: a teacher's input).
    ObservationTermSpec(
        "robot_physics",
        9,
        "1, m (kp, kd, τ limit, friction, link mass factors − 1; base CoM offset x, y, z m; ball mass factor − 1)",
        "switchable",
        switch="observe_robot_physics",
        critic_when_off=False,
        privileged=True,
    ),
    # Only a simulator knows these.
    ObservationTermSpec("base_height", 1, "m", "critic"),
    ObservationTermSpec("projected_gravity_b", 3, "1", "critic"),
    ObservationTermSpec("base_ang_vel_b", 3, "rad/s", "critic"),
    ObservationTermSpec("ball_pos_rel_hand_w", 3, "m", "critic"),
    ObservationTermSpec("ball_lin_vel_w", 3, "m/s", "critic"),
    ObservationTermSpec("time_since_reset", 1, "s", "critic"),
    ObservationTermSpec("time_since_release", 1, "s", "critic"),
    ObservationTermSpec("body_action_scale", 1, "1", "critic"),
    ObservationTermSpec("stability_wait", 1, "s", "critic"),
)

TERMS: dict[str, ObservationTermSpec] = {t.name: t for t in OBSERVATION_TERMS}
"""The table by name."""

DEPLOYABLE_TERMS: tuple[str, ...] = tuple(t.name for t in OBSERVATION_TERMS if t.role != "critic" and not t.privileged)
"""Terms a deployed policy may observe, so the deploy runtime must be able to build."""

PRIVILEGED_TERMS: tuple[str, ...] = tuple(t.name for t in OBSERVATION_TERMS if t.privileged)
"""Policy terms only a simulator knows: a policy observing one is a teacher, not deployable."""

EXTRAPOLATED_TERMS: tuple[str, ...] = tuple(
    t.name for t in OBSERVATION_TERMS if t.measured and t.name != "displacement_if_released"
)
"""The terms the latency compensation extrapolates (``ThrowEnvCfg.compensate_latency``), in env
and runtime alike: the measured ones but the privileged displacement E, which the runtime draws
from its recorded distribution each tick, a sample and not a reading."""

GUIDANCE_TERMS: tuple[str, ...] = ("release_velocity_error", "release_velocity_error_t")
"""The ballistic guidance in its two frames (command, target): both built from the held ball's
state, so the deploy runtime needs the same two readings for either."""

SWITCHES: tuple[str, ...] = tuple(t.switch for t in OBSERVATION_TERMS if t.switch)
"""The env flags that switch terms into the policy group."""


def policy_terms(switches: Mapping[str, bool]) -> list[ObservationTermSpec]:
    """The policy group's terms, in order, for the env flags ``switches`` (flag → on)."""
    return [t for t in OBSERVATION_TERMS if t.role == "policy" or (t.role == "switchable" and switches[t.switch])]


def critic_terms(switches: Mapping[str, bool]) -> list[ObservationTermSpec]:
    """The critic group's terms, in order: the policy group's, the switched-off ones it still
    observes, then the simulator-only ones."""
    off = [t for t in OBSERVATION_TERMS if t.role == "switchable" and not switches[t.switch] and t.critic_when_off]
    return policy_terms(switches) + off + [t for t in OBSERVATION_TERMS if t.role == "critic"]
