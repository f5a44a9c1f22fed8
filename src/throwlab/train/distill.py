"""Distillation's teacher: a policy that observes its robot's physics, checked against a student's env.

rsl_rl's ``DistillationRunner`` (unmodified) trains the student; :class:`~throwlab.train.Trainer`
gives it the ``teacher`` observation group (the student's policy group followed by
:meth:`ThrowEnv.privileged_observations`) and starts the student from the teacher's weights.
"""

from __future__ import annotations

from throwlab.obs_terms import PRIVILEGED_TERMS


def load_teacher(path: str, env):
    """The policy at ``path`` as the teacher of a student on ``env`` (a ``ThrowEnv``): a policy of the
    same robot and body, an MLP, whose observations are ``env``'s policy group followed by every
    privileged term, so that the student sees all it sees but what only a simulator knows; a
    one-line error otherwise."""
    from throwlab.policies import load_policy

    teacher = load_policy(path)
    t_cfg, env_cfg = teacher.env_cfg, env.cfg
    if (t_cfg.robot, t_cfg.body_mode) != (env_cfg.robot, env_cfg.body_mode):
        raise ValueError(
            f"cannot distil a {t_cfg.robot} ({t_cfg.body_mode} body) teacher into a {env_cfg.robot} "
            f"({env_cfg.body_mode} body) student"
        )
    if (teacher.actor_cfg or {}).get("class_name") != "MLPModel":
        raise ValueError("the teacher's actor is not an MLP: distillation here takes an MLP teacher")
    theirs = [(t["name"], t["stop"] - t["start"]) for t in teacher.observation_layouts["policy"]["terms"]]
    ours = [(t.name, t.stop - t.start) for t in env.layouts["policy"].terms]
    names = [n for n, _ in theirs]
    if not any(n in PRIVILEGED_TERMS for n in names):
        raise ValueError(f"{path} observes no privileged term: it is not a teacher to distil")
    width = sum(k for n, k in theirs if n in PRIVILEGED_TERMS)
    if (
        theirs[: len(ours)] != ours
        or names[len(ours) :] != list(PRIVILEGED_TERMS)
        or width != env.privileged_observations().shape[1]
    ):
        raise ValueError(
            f"the teacher's observations are not this run's policy group plus {', '.join(PRIVILEGED_TERMS)}: "
            f"teacher {', '.join(names)}; student {', '.join(n for n, _ in ours)}"
        )
    return teacher
