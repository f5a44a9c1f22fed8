"""Distilling a teacher (a policy that observes its robot's physics) into a deployable student."""

from __future__ import annotations

import dataclasses
import io

import pytest
import torch

from throwlab import presets
from throwlab import train as tr
from throwlab.cli import main
from throwlab.options import TrainOptions
from throwlab.policies import load_policy
from throwlab.tasks.throw import ThrowEnv


def _cfg(iterations: int, *, teacher: bool, num_envs: int = 8) -> tr.TrainCfg:
    cfg = presets.make_preset("humanoid-general-full", num_envs=num_envs, max_iterations=iterations)
    ppo = dataclasses.replace(cfg.ppo, hidden_dims=(32, 32), num_steps_per_env=8, num_mini_batches=2)
    robust = {"observe_latency": True, "observe_action_history": True, "compensate_latency": True}
    env = dataclasses.replace(
        cfg.env, robot_variation=presets.robust_variation(), observe_robot_physics=teacher, **robust
    )
    return dataclasses.replace(cfg, ppo=ppo, env=env, save_every=2)


@pytest.fixture(scope="module")
def teacher_file(tmp_path_factory):
    run = tmp_path_factory.mktemp("teacher") / "run"
    tr.train(_cfg(1, teacher=True), run, quiet=True)
    return run / "policy.pt"


def test_the_teacher_group_is_what_the_teacher_observes_on_the_same_robots():
    """A student env's policy group followed by its privileged observations is, entry for entry,
    the policy group of a teacher env of the same seed (same robots, noise, latencies), step by step."""
    teacher_env = ThrowEnv(_cfg(1, teacher=True).env)
    student_env = ThrowEnv(_cfg(1, teacher=False).env)
    physics_dim = teacher_env.layouts["policy"].dim - student_env.layouts["policy"].dim
    assert physics_dim == student_env.privileged_observations().shape[1] == 9
    gen = torch.Generator().manual_seed(1)
    for _ in range(5):
        teacher_obs = teacher_env.get_observations()["policy"]
        student = student_env.get_observations()["policy"]
        torch.testing.assert_close(
            teacher_obs, torch.cat([student, student_env.privileged_observations()], dim=1), rtol=0, atol=0
        )
        actions = torch.rand(8, student_env.num_actions, generator=gen) * 2 - 1
        teacher_env.step(actions)
        student_env.step(actions)
    # Not a constant: each env's own draw (the kp factor − 1 first).
    kp = student_env.privileged_observations()[:, 0]
    torch.testing.assert_close(kp.double(), student_env.variation.physics.kp_scale - 1, rtol=0, atol=1e-6)
    assert kp.std() > 0


def test_a_student_starts_as_its_teacher_and_learns_to_act_like_it(tmp_path, teacher_file):
    """The student starts from the teacher's weights, its privileged inputs held at their
    normaliser's means; distillation moves the student's weights and not the teacher's; the policy
    file is a deployable one (no privileged term) that evaluates, exports and resumes."""
    teacher = load_policy(str(teacher_file))
    cfg = dataclasses.replace(_cfg(3, teacher=False), distill_from=str(teacher_file))
    trainer = tr.Trainer(cfg, tmp_path / "student", quiet=True)
    try:
        obs = trainer.wrapped.get_observations()
        student, teacher_net = trainer.runner.alg.student, trainer.runner.alg.teacher
        held = obs["teacher"].clone()
        width = obs["policy"].shape[1]
        held[:, width:] = teacher_net.obs_normalizer._mean[0, width:]
        with torch.no_grad():
            torch.testing.assert_close(student(obs), teacher_net(obs.__class__({"teacher": held}, batch_size=[8])))
            # The real physics inputs make a difference: the student is not the teacher on them.
            assert not torch.allclose(student(obs), teacher_net(obs))
        before_teacher = {k: v.clone() for k, v in teacher_net.state_dict().items()}
        before_student = {k: v.clone() for k, v in student.state_dict().items()}
        trainer.run()
    finally:
        trainer.close()
    after_teacher, after_student = trainer.runner.alg.teacher.state_dict(), trainer.runner.alg.student.state_dict()
    assert all(torch.equal(before_teacher[k], after_teacher[k]) for k in before_teacher)
    assert not torch.equal(before_student["mlp.0.weight"], after_student["mlp.0.weight"])
    policy = load_policy(str(tmp_path / "student" / "policy.pt"))
    names = [t["name"] for t in policy.observation_layouts["policy"]["terms"]]
    assert "robot_physics" not in names
    assert names == [t["name"] for t in teacher.observation_layouts["policy"]["terms"]][:-1]
    assert not policy.env_cfg.observe_robot_physics
    assert main(["eval", "--policy", str(tmp_path / "student" / "policy.pt"), "--episodes", "2"]) == 0
    assert main(["export", "--policy", str(tmp_path / "student" / "policy.pt"), "--out", str(tmp_path / "x")]) == 0
    metrics = tr.resume(tmp_path / "student", max_iterations=4, out=io.StringIO())
    assert metrics["iterations"] == 4


def test_distillation_options_and_configs_refuse_what_cannot_work(tmp_path, teacher_file, capsys):
    with pytest.raises(ValueError, match="drop init_policy"):
        dataclasses.replace(_cfg(1, teacher=False), distill_from=str(teacher_file), init_policy=str(teacher_file))
    with pytest.raises(ValueError, match="observe_robot_physics must be off"):
        dataclasses.replace(_cfg(1, teacher=True), distill_from=str(teacher_file))
    with pytest.raises(ValueError, match=r"gradient_length \(3\) must divide"):
        dataclasses.replace(
            _cfg(1, teacher=False), distill_from=str(teacher_file), distill=tr.DistillCfg(gradient_length=3)
        )
    with pytest.raises(ValueError, match="drop --robust"):
        presets.resolve_train_cfg(TrainOptions(distill_from=str(teacher_file), robust=True))
    # From the options: the teacher's env without the privileged term, the run's seed and envs.
    cfg = presets.resolve_train_cfg(TrainOptions(distill_from=str(teacher_file), num_envs=4, seed=3))
    teacher_env = load_policy(str(teacher_file)).env_cfg
    assert cfg.env == dataclasses.replace(teacher_env, observe_robot_physics=False, num_envs=4, seed=3)
    assert cfg.distill_from == str(teacher_file) and cfg.preset == "humanoid-general-full"
    assert tr.TrainCfg.from_dict(cfg.to_dict()) == cfg
    # A policy that is not a teacher: one line.
    plain = tmp_path / "plain"
    tr.train(_cfg(1, teacher=False), plain, quiet=True)
    args = ["train", "--distill-from", str(plain / "policy.pt"), "--num-envs", "8", "--max-iterations", "1"]
    assert main([*args, "--run-dir", str(tmp_path / "s")]) == 2
    err = capsys.readouterr().err.strip()
    assert "observes no privileged term: it is not a teacher to distil" in err and "\n" not in err
