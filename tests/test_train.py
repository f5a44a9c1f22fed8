"""Training on real simulation: the run directory, resume, policy files, the CLI, and that it learns."""

from __future__ import annotations

import csv
import dataclasses
import json
import math

import numpy as np
import pytest
import torch

from throwlab import presets
from throwlab import train as tr
from throwlab.cli import main
from throwlab.policies import load_policy


def tiny(iterations: int = 3, num_envs: int = 16, **kw) -> tr.TrainCfg:
    cfg = presets.make_preset("quadruped_arm-distance-full", num_envs=num_envs, max_iterations=iterations, **kw)
    ppo = dataclasses.replace(cfg.ppo, hidden_dims=(32, 32), num_steps_per_env=8, num_mini_batches=2)
    return dataclasses.replace(cfg, ppo=ppo, save_every=2)


def test_run_directory_has_config_logs_checkpoints_metrics_and_policy(tmp_path):
    run = tmp_path / "run"
    metrics = tr.train(tiny(3), run, quiet=True)
    assert metrics["iterations"] == 3 and metrics["env_steps"] == 3 * 16 * 8
    assert json.loads((run / "config.json").read_text())["env"]["robot"] == "quadruped_arm"
    # After the first iteration (a stopped run always has one to resume), every save_every and the last.
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == [
        "model_00000.pt",
        "model_00001.pt",
        "model_00002.pt",
    ]
    rows = list(csv.DictReader(open(run / "progress.csv")))
    assert [int(r["iteration"]) for r in rows] == [0, 1, 2]
    assert 0.0 < float(rows[-1]["ppo_share"]) < 1.0
    assert list((run / "tensorboard").glob("events.out.tfevents.*"))
    assert not list((run / "tensorboard").glob("model_*.pt"))  # rsl_rl's copies: checkpoints/ holds them
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    tags = EventAccumulator(str(run / "tensorboard")).Reload().Tags()["scalars"]
    assert {"Curriculum/target_r_max_m", "Curriculum/accuracy", "Sim/divergences_total", "Loss/learning_rate"} <= set(
        tags
    )
    assert not [t for t in tags if t.startswith("/")], tags  # one scheme: Group/name
    assert (run / "rsl_rl.log").read_text().count("Learning iteration") == 3
    assert json.loads((run / "metrics.json").read_text())["iterations"] == 3
    assert not list(run.rglob("*.tmp"))  # atomic writes leave nothing behind


def test_resume_restores_iteration_curriculum_optimizer_and_rngs(tmp_path, monkeypatch):
    from throwlab.tasks.throw import ThrowEnv

    staggered = []
    real_stagger = ThrowEnv.stagger_episodes
    monkeypatch.setattr(ThrowEnv, "stagger_episodes", lambda env, g: staggered.append(1) or real_stagger(env, g))
    run = tmp_path / "run"
    cfg = tiny(2)
    tr.train(cfg, run, quiet=True)
    assert staggered == []  # a run from its start keeps its episodes as they start
    saved = torch.load(tr.latest_checkpoint(run), weights_only=False)
    trainer = tr.Trainer(dataclasses.replace(cfg, max_iterations=4), run, quiet=True)
    try:
        trainer.load(tr.latest_checkpoint(run))
        assert trainer.iteration == 2 and trainer.env_steps == 2 * 16 * 8
        assert trainer.cur_state.to_dict() == saved["infos"]["curriculum"]
        assert torch.equal(trainer.env.generator.get_state(), saved["infos"]["env_rng"])
        opt = trainer.runner.alg.optimizer.state_dict()
        assert opt["state"] and all(
            torch.equal(a["exp_avg"], b["exp_avg"])
            for a, b in zip(opt["state"].values(), saved["optimizer_state_dict"]["state"].values(), strict=True)
        )
        actor = trainer.runner.alg.get_policy().state_dict()
        assert all(torch.equal(actor[k], v) for k, v in saved["actor_state_dict"].items())
        metrics = trainer.run()
    finally:
        trainer.close()
    assert metrics["iterations"] == 4
    assert staggered == [1]  # a resumed one starts at its difficulty of the time: its episodes are staggered
    rows = list(csv.DictReader(open(run / "progress.csv")))
    assert [int(r["iteration"]) for r in rows] == [0, 1, 2, 3]
    assert (run / "checkpoints" / "model_00003.pt").exists()


def test_periodic_held_out_evaluation_is_logged_and_excluded_from_training_time(tmp_path):
    run = tmp_path / "run"
    cfg = dataclasses.replace(tiny(2), eval_every=1, eval_episodes=4)  # incl. the evaluation after the last update
    trainer = tr.Trainer(cfg, run, quiet=True)
    try:
        trainer.run()
        assert len(trainer.evals) == 2 and trainer._eval_s > 0
        wall = trainer.history[-1].elapsed_s + trainer._eval_s
        assert trainer.history[-1].elapsed_s < wall
    finally:
        trainer.close()
    rows = list(csv.DictReader(open(run / "eval.csv")))
    assert [int(r["iteration"]) for r in rows] == [0, 1]
    assert all(0.0 <= float(r["stability"]) <= 1.0 for r in rows)


def test_same_seed_same_run_and_evaluation_does_not_change_it(tmp_path):
    def weights(cfg, name):
        trainer = tr.Trainer(cfg, tmp_path / name, quiet=True)
        try:
            trainer.run()
            return {k: v.clone() for k, v in trainer.runner.alg.get_policy().state_dict().items()}
        finally:
            trainer.close()

    plain = weights(tiny(2), "a")
    again = weights(tiny(2), "b")
    evaluated = weights(dataclasses.replace(tiny(2), eval_every=1, eval_episodes=4), "c")
    other_seed = weights(tiny(2, seed=1), "d")
    assert all(torch.equal(plain[k], again[k]) for k in plain)
    assert all(torch.equal(plain[k], evaluated[k]) for k in plain)
    assert not all(torch.equal(plain[k], other_seed[k]) for k in plain)


def test_policy_file_reproduces_the_trained_actor(tmp_path):
    run = tmp_path / "run"
    trainer = tr.Trainer(tiny(2), run, quiet=True)
    try:
        trainer.run()
        obs = trainer.env.get_observations()
        expected = trainer.runner.alg.get_policy()(obs)
    finally:
        trainer.close()
    policy = load_policy(run / "policy.pt")
    assert torch.allclose(policy(obs), expected)
    assert policy.env_cfg.robot == "quadruped_arm" and "policy" in policy.observation_layouts


def test_gru_variant_trains_and_its_policy_evaluates(tmp_path):
    cfg = tiny(1)
    cfg = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, gru=True, gru_hidden_dim=16))
    tr.train(cfg, tmp_path / "gru", quiet=True)
    from throwlab.evaluate import evaluate_policy

    policy = load_policy(tmp_path / "gru" / "policy.pt")
    assert policy.actor.is_recurrent
    assert evaluate_policy(policy, num_episodes=4).episodes == 4


@pytest.mark.slow
def test_cli_train_resume_eval_play_and_errors(tmp_path, capsys):
    run = tmp_path / "cli-run"
    args = ["train", "--num-envs", "16", "--max-iterations", "2", "--run-dir", str(run)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "it    1/2" in out and "it    2/2" in out and "done: 2 iterations" in out
    assert main(["train", "--resume", str(run), "--max-iterations", "3"]) == 0
    assert "resuming" in capsys.readouterr().out
    assert main(["eval", "--policy", str(run / "policy.pt"), "--episodes", "8"]) == 0
    assert "8 episodes" in capsys.readouterr().out
    # Two videos of the same throw: slow motion (annotated) writes every frame twice; the caption
    # (white text on a dark band) is on its frames and not on the bare one's.
    import imageio.v3 as iio

    slow, bare = tmp_path / "slow.mp4", tmp_path / "bare.mp4"
    common = ["play", "--policy", str(run / "policy.pt"), "--width", "160", "--height", "120"]
    assert main([*common, "--out", str(slow), "--slow-motion", "2"]) == 0
    assert main([*common, "--out", str(bare), "--no-annotate"]) == 0
    assert bare.stat().st_size > 1000
    frames, bare_frames = iio.imread(slow), iio.imread(bare)
    assert bare_frames.shape[0] > 5 and bare_frames.shape[1:] == (120, 160, 3)
    assert frames.shape[0] == 2 * bare_frames.shape[0]
    band = (slice(0, 12), slice(0, 120))
    assert np.abs(frames[0][band].astype(int) - bare_frames[0][band].astype(int)).max() > 100
    assert main([*common, "--out", str(slow), "--slow-motion", "0"]) == 2
    assert "slow_motion must be a whole factor of 1-20" in capsys.readouterr().err
    # Bad input: one line, exit 2.
    assert main(["train", "--resume", str(tmp_path / "nope")]) == 2
    assert "not a throwlab run directory" in capsys.readouterr().err
    assert main(["train", "--preset", "spot-distance-full"]) == 2
    assert "unknown preset" in capsys.readouterr().err
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"not a checkpoint")
    assert main(["eval", "--policy", str(bad)]) == 2
    assert "cannot read policy file" in capsys.readouterr().err  # garbage is damaged, not refused as code


def test_action_std_schedule_caps_the_learned_std(tmp_path):
    cfg = tiny(5)
    cfg = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, init_noise_std=0.5, final_noise_std=0.1))
    trainer = tr.Trainer(cfg, tmp_path / "run", quiet=True)
    trainer.run()
    std = trainer.runner.alg.get_policy().distribution.std_param.detach()
    trainer.close()
    # Capped at the line's value for the last iteration that started (4 of 0..4): 0.5 + (0.1 - 0.5) * 4 / 4.
    assert float(std.max()) <= 0.1 + 1e-7
    with pytest.raises(ValueError, match="final_noise_std"):
        tr.PPOCfg(final_noise_std=0.0)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"gamma": 2.0}, r"gamma \(the discount\) must be in \(0, 1\], got 2.0"),
        ({"gamma": 0.0}, "gamma"),
        ({"lam": -0.1}, r"lam \(GAE λ\) must be in \[0, 1\]"),
        ({"learning_rate": 0.0}, "learning_rate must be > 0"),
        ({"clip_param": -0.2}, "clip_param must be > 0"),
        ({"max_grad_norm": 0.0}, "max_grad_norm must be > 0"),
        ({"entropy_coef": -0.01}, "entropy_coef must be >= 0"),
        ({"hidden_dims": ()}, "hidden_dims must be one or more layer widths"),
        ({"hidden_dims": (64, 0)}, "hidden_dims"),
        ({"num_learning_epochs": 0}, "num_learning_epochs"),
        ({"schedule": "cosine"}, "schedule must be 'adaptive' or 'fixed'"),
        ({"desired_kl": -1.0}, "desired_kl must be > 0 with the adaptive schedule"),
    ],
)
def test_ppo_config_rejects_values_rsl_rl_would_train_with_silently(change, message):
    with pytest.raises(ValueError, match=message):
        tr.PPOCfg(**change)


def test_ppo_config_a_fixed_schedule_needs_no_kl_target():
    assert tr.PPOCfg(schedule="fixed", desired_kl=0.0).to_rsl_rl(save_interval=1)["algorithm"]["schedule"] == "fixed"


def test_a_training_config_file_with_a_bad_ppo_value_is_a_one_line_error(tmp_path, capsys):
    data = presets.make_preset("humanoid-general-full").to_dict()
    data["ppo"]["gamma"] = 2.0
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    assert main(["train", "--config", str(path), "--max-iterations", "1", "--run-dir", str(tmp_path / "run")]) == 2
    err = capsys.readouterr().err
    assert err.strip() == "throwlab: error: gamma (the discount) must be in (0, 1], got 2.0"
    assert not (tmp_path / "run").exists()


def test_presets_cover_the_paper_and_say_where_they_differ():
    names = presets.preset_names()
    assert len(names) == 8
    for name in names:
        cfg = presets.make_preset(name)
        assert cfg.ppo.hidden_dims == (256, 128, 64) and cfg.ppo.clip_param == 0.15 and cfg.ppo.num_steps_per_env == 26
        assert cfg.ppo.lam == 0.93 and cfg.ppo.num_mini_batches == 6
        assert "4096" in cfg.notes
        paper = presets.make_preset(name, paper=True).ppo
        # The paper's §III-E and Table III (desired KL 0.02, value-loss coefficient 0.98).
        assert (paper.init_noise_std, paper.final_noise_std, paper.desired_kl, paper.gamma) == (0.5, None, 0.02, 0.99)
        assert paper.value_loss_coef == 0.98 and "Table III" in presets.make_preset(name, paper=True).notes
        assert presets.make_preset(name, efficiency_changes=False).ppo == dataclasses.replace(
            paper,
            num_learning_epochs=3,
            **(presets.CPU_QUADRUPED_DISTANCE_PPO if name.startswith("quadruped_arm-distance") else {}),
        )
        # The CPU presets discount less (γ 0.998) and ignore release commands for 0.3 s; the paper's
        # setup and --no-efficiency-changes keep γ 0.99 and release at once.
        quadruped = name.startswith("quadruped_arm")
        general = "-general-" in name
        assert cfg.ppo.gamma == 0.998 and "Discount γ = 0.998" in cfg.notes
        assert cfg.env.timing.min_release_time_s == 0.3
        for original in (presets.make_preset(name, paper=True), presets.make_preset(name, efficiency_changes=False)):
            assert original.ppo.gamma == 0.99 and original.env.timing.min_release_time_s == 0.0
        # The CPU quadruped presets explore more (and say so); the humanoid's keep the paper's.
        if quadruped:
            assert (cfg.ppo.init_noise_std, cfg.ppo.final_noise_std, cfg.ppo.desired_kl) == (0.8, 0.25, 0.02)
            assert "initial action std 0.8" in cfg.notes and "`--paper` restores" in cfg.notes
            off = {"efficiency_changes": False} | ({"cpu_exploration": False} if "distance" in name else {})
            assert presets.make_preset(name, **off).ppo == dataclasses.replace(paper, num_learning_epochs=3)
        else:
            # The humanoid's keep the paper's std 0.5 and rsl_rl's value-loss coefficient 1; its
            # distance presets keep rsl_rl's KL 0.01 and cap the std down to 0.25 over the run, its
            # general ones take the paper's KL 0.02.
            assert cfg.ppo.init_noise_std == 0.5 and cfg.ppo.value_loss_coef == 1.0
            assert cfg.ppo.desired_kl == (0.02 if general else 0.01) and ("Desired KL 0.02" in cfg.notes) == general
            assert cfg.ppo.final_noise_std == (None if general else 0.25)
            assert ("Action std capped" in cfg.notes) == (not general)
        # The humanoid's CPU general presets sample the whole range [1, 5] m from the first
        # iteration; the quadruped's and the paper's method widen [1, 3] m to it.
        if general:
            whole = not quadruped
            start = presets.make_preset(name).curriculum.start_range_m
            assert start == ((1.0, 5.0) if whole else (1.0, 3.0)) and cfg.env.target_r_range_m == start
            assert ("The whole range [1, 5] m" in cfg.notes) == whole
            for original in (
                presets.make_preset(name, paper=True),
                presets.make_preset(name, efficiency_changes=False),
            ):
                assert original.curriculum.start_range_m == original.env.target_r_range_m == (1.0, 3.0)
        # Every CPU preset observes the ballistic guidance; the paper's setup does not.
        assert cfg.env.observe_release_guidance and "Ballistic guidance" in cfg.notes
        assert not presets.make_preset(name, paper=True).env.observe_release_guidance
        assert not presets.make_preset(name, efficiency_changes=False).env.observe_release_guidance
        # The general ones drop the privileged displacement observation, which the paper's setup keeps.
        assert cfg.env.observe_displacement == (not general) and ("No privileged" in cfg.notes) == general
        assert presets.make_preset(name, paper=True).env.observe_displacement
        assert presets.make_preset(name, efficiency_changes=False).env.observe_displacement
        stability = cfg.env.resolved_rewards.stability
        # The humanoid's CPU presets weigh stability 0.5 instead of the paper's 0.051.
        assert stability == (0.1 if quadruped else 0.5)
        assert presets.make_preset(name, efficiency_changes=False).env.resolved_rewards.stability == (
            0.1 if quadruped else 2.54 * 0.02
        )
    assert presets.make_preset("humanoid-general-full").curriculum.final_range_m == (1.0, 5.0)
    assert presets.make_preset("quadruped_arm-general-full").curriculum.final_range_m == (1.0, 8.0)
    assert presets.make_preset("quadruped_arm-distance-full", distance_m=25.0).env.target_r_range_m == (25.0, 25.0)
    # The quadruped's throws of 20 m or more train 500 iterations on the CPU, with either method
    # (the privileged fade over their last 100); shorter ones and the humanoid's 200; the paper's scale 1500.
    for mode in ("full", "arm"):
        for d, paper_method in ((25.0, False), (35.0, True)):
            long = presets.make_preset(
                f"quadruped_arm-distance-{mode}", distance_m=d, efficiency_changes=not paper_method
            )
            assert (long.max_iterations, long.curriculum.privileged_fade_start_iteration) == (500, 400)
        assert presets.make_preset(f"quadruped_arm-distance-{mode}", distance_m=14.0).max_iterations == 200
        assert presets.make_preset(f"humanoid-distance-{mode}", distance_m=16.0).max_iterations == 200
    assert presets.make_preset("quadruped_arm-general-full").max_iterations == 200
    assert presets.make_preset("quadruped_arm-distance-full", distance_m=35.0, paper=True).max_iterations == 1500
    assert presets.make_preset("humanoid-distance-full", distance_m=16.0).env.target_r_range_m == (4.0, 4.0)
    assert presets.make_preset("quadruped_arm-distance-full", paper=True).env.num_envs == 4096
    cfg = presets.make_preset("humanoid-general-arm")
    assert tr.TrainCfg.from_dict(json.loads(json.dumps(cfg.to_dict()))) == dataclasses.replace(
        cfg,
        env=dataclasses.replace(cfg.env, rewards=cfg.env.resolved_rewards, actuator_model="paper", home_targets="pose"),
    )


@pytest.mark.slow
def test_presets_are_a_typed_registry_and_options_resolve_to_one_config(tmp_path):
    assert presets.get_preset("humanoid-general-arm") == presets.Preset("humanoid", "general", "arm")
    assert all(presets.get_preset(name).name == name for name in presets.PRESETS)
    with pytest.raises(
        ValueError, match="unknown preset 'humanoid-throw-full'; choose one of: quadruped_arm-distance-full"
    ):
        presets.get_preset("humanoid-throw-full")
    from throwlab.options import TrainOptions

    # Every override lands in the config, each where it belongs.
    opts = TrainOptions(
        preset="quadruped_arm-general-arm", num_envs=64, max_iterations=30, seed=5, gru=True, eval_every=10,
        stop_at_error_m=0.4, actuator_model="gen3-rated", efficiency_changes=False, release_delay_jitter_s=0.04,
        observe_release_delay=True, max_joint_overshoot_rad=0.08, observe_joint_history=True,
    )  # fmt: skip
    cfg = presets.resolve_train_cfg(opts)
    assert (cfg.preset, cfg.env.num_envs, cfg.max_iterations, cfg.env.seed, cfg.ppo.gru) == (
        "quadruped_arm-general-arm",
        64,
        30,
        5,
        True,
    )
    assert (cfg.eval_every, cfg.stop.throw_error_m, cfg.env.actuator_model) == (10, 0.4, "gen3-rated")
    assert cfg.env.timing.release_delay_jitter_s == 0.04 and cfg.env.observe_release_delay
    assert cfg.env.max_joint_overshoot_rad == 0.08 and cfg.env.observe_joint_history
    default = presets.resolve_train_cfg(TrainOptions()).env
    assert not default.observe_release_delay and default.max_joint_overshoot_rad is None
    assert not default.observe_joint_history
    # A jitter the hand cannot run is refused while the config is built, before a run directory exists.
    for jitter, message in ((0.03, "multiple of the control step"), (0.12, "must not exceed release_delay_s")):
        with pytest.raises(ValueError, match=message):
            presets.resolve_train_cfg(TrainOptions(release_delay_jitter_s=jitter))
    assert not cfg.env.observe_release_guidance and cfg.ppo.gamma == 0.99
    assert presets.resolve_train_cfg(TrainOptions(quick=True)).max_iterations == 60
    # A config file: its own settings; only --max-iterations (and the explicit overrides) change it.
    path = tmp_path / "c.json"
    path.write_text(json.dumps(cfg.to_dict()))
    again = presets.resolve_train_cfg(TrainOptions(config=str(path), max_iterations=12))
    assert again == dataclasses.replace(
        cfg,
        max_iterations=12,
        env=dataclasses.replace(cfg.env, rewards=cfg.env.resolved_rewards, home_targets="standing"),
    )
    # ... --seed and --num-envs replace its own; the preset-building options are refused.
    seeded = presets.resolve_train_cfg(TrainOptions(config=str(path), seed=7, num_envs=32, release_delay_jitter_s=0.0))
    assert (seeded.env.seed, seeded.env.num_envs, seeded.max_iterations) == (7, 32, 30)
    assert seeded.env.timing.release_delay_jitter_s == 0.0
    # A fade the presets placed over the final 100 iterations moves with --max-iterations (900 → 500:
    # from iteration 800 to 400); one the config placed elsewhere stays.
    long = presets.make_preset("quadruped_arm-distance-full", distance_m=25.0, max_iterations=900)
    assert long.curriculum.privileged_fade_start_iteration == 800
    for fade_start, expected in ((800, 400), (50, 50)):
        c = dataclasses.replace(
            long, curriculum=dataclasses.replace(long.curriculum, privileged_fade_start_iteration=fade_start)
        )
        path.write_text(json.dumps(c.to_dict()))
        shorter = presets.resolve_train_cfg(TrainOptions(config=str(path), max_iterations=500))
        assert (shorter.max_iterations, shorter.curriculum.privileged_fade_start_iteration) == (500, expected)
    path.write_text(json.dumps(cfg.to_dict()))
    for refused, flag in (({"distance_m": 3.0}, "--distance-m"), ({"paper": True}, "--paper")):
        with pytest.raises(ValueError, match=f"{flag} build a preset's config"):
            presets.resolve_train_cfg(TrainOptions(config=str(path), **refused))
    # --resume continues a run as it was configured: any other option is refused before anything runs.
    with pytest.raises(ValueError, match="drop --seed, --gru"):
        presets.launch(TrainOptions(seed=3, gru=True), resume=str(tmp_path / "run"))


@pytest.mark.slow
def test_short_training_run_reduces_the_throw_error(tmp_path):
    cfg = presets.make_preset("quadruped_arm-distance-full", num_envs=128, max_iterations=40, seed=3)
    metrics = tr.train(cfg, tmp_path / "run", quiet=True)
    rows = list(csv.DictReader(open(tmp_path / "run" / "progress.csv")))
    # An iteration in which no throw ended logs NaN (the first, when releases wait 0.3 s).
    errors = [float(r["throw_error_m"]) for r in rows if math.isfinite(float(r["throw_error_m"]))]
    assert len(errors) >= 35
    first, last = sum(errors[:5]) / 5, sum(errors[-5:]) / 5
    assert metrics["iterations"] == 40
    assert last < 0.8 * first, (first, last)


def test_torchrun_ranks_get_their_own_gpu_seed_and_run_directory():
    """Under torchrun (WORLD_SIZE > 1) each process simulates on cuda:LOCAL_RANK with seed + RANK, as
    rsl_rl's distributed mode requires; without it the config is unchanged; the CPU backend refuses."""
    from throwlab.train import distributed_rank_cfg

    cfg = presets.make_preset("quadruped_arm-distance-full", seed=7)
    assert distributed_rank_cfg(cfg, {}) == (cfg, 0, 1)
    with pytest.raises(ValueError, match="needs the GPU backend: add --sim warp"):
        distributed_rank_cfg(cfg, {"WORLD_SIZE": "2", "RANK": "1", "LOCAL_RANK": "1"})
    gpu = dataclasses.replace(cfg, env=dataclasses.replace(cfg.env, sim_backend="mujoco_warp"))
    rank_cfg, rank, world = distributed_rank_cfg(gpu, {"WORLD_SIZE": "4", "RANK": "3", "LOCAL_RANK": "1"})
    assert (rank, world) == (3, 4)
    assert rank_cfg.env.sim_device == "cuda:1" and rank_cfg.env.seed == 10
    assert rank_cfg.ppo == gpu.ppo and rank_cfg.env.num_envs == gpu.env.num_envs


def test_eta_counts_only_the_iterations_since_a_resume():
    # 400 s before the resume, 200 s for the 20 iterations since: 10 s/it, 100 left -> 1000 s
    # (dividing the run's 600 s by the 20 iterations would say 3000 s).
    assert tr.eta_s(600.0 - 400.0, 20, 100) == pytest.approx(1000.0)
    assert tr.eta_s(50.0, 5, 0) == 0.0 and tr.eta_s(0.0, 0, 100) == 0.0


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "code"), [("SIGTERM", 143), ("SIGINT", 130), ("SIGKILL", -9)])
def test_a_stopped_run_keeps_an_exact_checkpoint_and_resumes(tmp_path, sig, code):
    """A real `throwlab train` process is stopped mid-run. SIGTERM/SIGINT: it finishes the iteration
    under way and saves a checkpoint equal, to the bit, to the uninterrupted run's at that iteration;
    SIGKILL: the last periodic checkpoint stands. `--resume` drops the progress rows written after
    the checkpoint and completes the run. (The continuation is not bit-identical to an uninterrupted
    run: a checkpoint holds the learner, the curriculum and the random generators, not the physics
    state of the envs mid-episode, so the resumed rollouts start from fresh episodes.)"""
    import signal
    import subprocess
    import sys

    cfg = dataclasses.replace(tiny(8), save_every=3)
    (tmp_path / "cfg.json").write_text(json.dumps(cfg.to_dict()))
    tr.train(dataclasses.replace(cfg, save_every=1), tmp_path / "whole", quiet=True)
    run = tmp_path / "stopped"
    cmd = [sys.executable, "-m", "throwlab.cli", "train", "--config", str(tmp_path / "cfg.json"), "--run-dir", str(run)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    for line in proc.stdout:  # stop it once iteration 4 of 8 has been reported
        if line.startswith("it    4/8"):
            proc.send_signal(getattr(signal, sig))
            break
    out = proc.stdout.read()
    assert proc.wait(timeout=120) == code, out
    ckpt = torch.load(tr.latest_checkpoint(run), weights_only=False)
    k = ckpt["infos"]["throwlab_iteration"]
    rows = [int(r["iteration"]) for r in csv.DictReader(open(run / "progress.csv"))]
    if sig == "SIGKILL":
        assert k == 3 and rows[:4] == [0, 1, 2, 3]  # the periodic checkpoint; row 3 is orphaned
    else:
        assert f"{sig}: stopped after iteration {k}" in out and 4 <= k < 8
        assert rows == list(range(k))
    assert not (run / "policy.pt").exists() and not (run / "metrics.json").exists()
    whole = torch.load(tmp_path / "whole" / "checkpoints" / f"model_{k - 1:05d}.pt", weights_only=False)
    for part in ("actor_state_dict", "critic_state_dict"):
        assert all(torch.equal(whole[part][n], ckpt[part][n]) for n in whole[part])
    assert whole["optimizer_state_dict"]["param_groups"] == ckpt["optimizer_state_dict"]["param_groups"]
    assert main(["train", "--resume", str(run)]) == 0
    rows = [int(r["iteration"]) for r in csv.DictReader(open(run / "progress.csv"))]
    assert rows == list(range(8))  # rows after the checkpoint were dropped, then made once
    assert json.loads((run / "metrics.json").read_text())["iterations"] == 8


@pytest.mark.parametrize(
    ("path", "value", "message"),
    [
        (("env", "num_envs"), 16.5, "config field env.num_envs must be an integer, got 16.5"),
        (("ppo", "learning_rate"), "fast", "config field ppo.learning_rate must be a number, got 'fast'"),
        (("ppo",), None, "config field ppo must be an object, got NoneType"),
        (("env", "task"), "juggle", "config field env.task must be one of 'distance', 'general'"),
        (("env", "rewards", "throw"), "x", "config field env.rewards.throw must be a number"),
        (("curriculum", "final_range_m"), [1], "config field curriculum.final_range_m must be a list of 2"),
        (("stop", "wait"), 1, "unknown stop keys: wait"),
    ],
)
def test_a_config_file_with_a_wrong_value_is_one_line_naming_the_field(tmp_path, capsys, path, value, message):
    data = json.loads(json.dumps(tiny(2).to_dict()))
    part = data
    for key in path[:-1]:
        part = part[key]
    part[path[-1]] = value
    (tmp_path / "cfg.json").write_text(json.dumps(data))
    assert main(["train", "--config", str(tmp_path / "cfg.json"), "--run-dir", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1 and not (tmp_path / "r").exists()


def test_the_progress_line_says_no_throw_instead_of_a_nan_error():
    """Early in a run whose releases wait 0.3 s the deterministic policy may not release at all: its
    held-out E is undefined, and the line says so rather than printing "err nan ± nan m"."""
    from types import SimpleNamespace

    from throwlab.train.records import eval_error_text as _eval_error_text

    none = SimpleNamespace(throws=0, episodes=256, mean_throw_error_m=math.nan, std_throw_error_m=math.nan)
    assert _eval_error_text(none) == "no throw scored"
    some = SimpleNamespace(throws=200, episodes=256, mean_throw_error_m=1.25, std_throw_error_m=0.5)
    assert _eval_error_text(some) == "err 1.250 ± 0.500 m over 200 throws"
    every = SimpleNamespace(**{**vars(some), "throws": 256})
    assert _eval_error_text(every) == "err 1.250 ± 0.500 m"
    assert _eval_error_text(some, std=False) == "err 1.250 m over 200 throws"


def test_the_iteration_line_says_none_ended_instead_of_zero_stability():
    """An iteration in which no episode ended has no accuracy or stability (not 0: nothing fell);
    one with episodes but no scored throw has no error. Both say "—"."""
    from throwlab.train.records import IterationRecord, iteration_line

    rec = IterationRecord(
        iteration=6,
        elapsed_s=125.0,
        env_steps=93_184,
        steps_per_s=3_000.0,
        ppo_share=0.2,
        throw_error_m=0.5,
        accuracy=0.75,
        stability=0.875,
        episodes=8,
        falls=1,
        divergences=0,
        target_r_max_m=4.0,
        body_action_scale=1.0,
        stability_wait_s=2.0,
        privileged_noise_blend=0.0,
    )
    line = iteration_line(rec, 7, 500, 600.0)
    assert "| err  0.50 m | acc 0.75 | stable 0.88 |" in line and line.startswith("it    7/500 |  3,000 steps/s")
    assert "2:05 elapsed, ETA 10:00" in line and "robot spread" not in line
    none_ended = dataclasses.replace(rec, episodes=0, accuracy=0.0, stability=0.0)
    assert "| acc   —  | stable   —  |" in iteration_line(none_ended, 7, 500, 600.0)
    unscored = dataclasses.replace(rec, throw_error_m=math.nan)
    assert "| err   —    | acc 0.75 |" in iteration_line(unscored, 7, 500, 600.0, 0.25)
    assert iteration_line(unscored, 7, 500, 600.0, 0.25).endswith(" | robot spread 0.25")


def test_fine_tuning_starts_from_the_policy_and_holds_the_curriculum_at_its_end(tmp_path):
    """--init-policy: the new run's actor computes what the policy computes (a term the policy does
    not observe, here the robust run's latency, enters at zero weight, its normaliser at the batch's
    statistics), the curriculum starts at its end and stays there; a policy of another robot or
    one that observes a term the run lacks is refused in one line."""
    from tensordict import TensorDict

    from throwlab import curriculum as cur
    from throwlab.policies import load_policy, transfer_actor

    tr.train(tiny(2), tmp_path / "source", quiet=True)
    source = load_policy(tmp_path / "source" / "policy.pt")
    base = tiny(2)
    env = dataclasses.replace(base.env, robot_variation=presets.robust_variation(), observe_latency=True)
    cfg = dataclasses.replace(
        base, env=env, init_policy=str(tmp_path / "source" / "policy.pt"), critic_warmup_iterations=1
    )
    weights = []

    rates = []  # the learning rate set for the next iteration

    def snapshot(rec):
        alg = trainer.runner.alg
        weights.append([m.state_dict()["mlp.0.weight"].clone() for m in (alg.get_policy(), alg.critic)])
        rates.append(alg.optimizer.param_groups[0]["lr"])

    trainer = tr.Trainer(cfg, tmp_path / "tuned", quiet=True, on_iteration=snapshot)
    try:
        assert trainer.cur_state == cur.final_state(cfg.curriculum)
        assert trainer.env.difficulty.body_action_scale == 1.0 and trainer.env.difficulty.stability_wait_s == 2.0
        obs = trainer.env.get_observations()
        lat = trainer.env.layouts["policy"].term("latency")
        policy = obs["policy"]
        latency = policy[:, lat.start : lat.stop]
        assert float(latency.std()) > 0  # the draws differ per env
        without = torch.cat([policy[:, : lat.start], policy[:, lat.stop :]], dim=1)
        before = source.actor(TensorDict({"policy": without}, batch_size=[policy.shape[0]]))
        actor = trainer.runner.alg.get_policy()
        torch.testing.assert_close(actor(obs), before)
        norm = actor.state_dict()
        torch.testing.assert_close(norm["obs_normalizer._mean"][0, lat.start : lat.stop], latency.mean(0))
        start = [m.state_dict()["mlp.0.weight"].clone() for m in (actor, trainer.runner.alg.critic)]
        trainer.run()
        assert trainer.cur_state == cur.final_state(cfg.curriculum)
        # The warm-up iteration trains the critic alone; the next one the actor too.
        assert torch.equal(weights[0][0], start[0]) and not torch.equal(weights[0][1], start[1])
        assert not torch.equal(weights[1][0], start[0])
        # The critic warms up at the run's rate; the actor's first update starts at the schedule's
        # floor, from where each mini-batch raises it by at most 1.5.
        assert trainer.cfg.ppo.learning_rate == 1e-3 and rates[0] == tr.FINE_TUNE_START_LEARNING_RATE
        steps = cfg.ppo.num_mini_batches * cfg.ppo.num_learning_epochs
        assert rates[1] <= tr.FINE_TUNE_START_LEARNING_RATE * 1.5**steps < 1e-3
    finally:
        trainer.close()
    other = presets.make_preset("humanoid-distance-full", num_envs=8)
    humanoid = tr.Trainer(dataclasses.replace(other, max_iterations=1), tmp_path / "h", quiet=True)
    try:
        with pytest.raises(ValueError, match="cannot fine-tune a quadruped_arm .* as a humanoid"):
            transfer_actor(source, humanoid.runner.alg.get_policy(), humanoid.env)
    finally:
        humanoid.close()
    lacking = dataclasses.replace(base.env, observe_ball_released=False)
    plain = tr.Trainer(dataclasses.replace(base, env=lacking), tmp_path / "p", quiet=True)
    try:
        with pytest.raises(ValueError, match="observes ball_released, which this run does not"):
            transfer_actor(source, plain.runner.alg.get_policy(), plain.env)
    finally:
        plain.close()


def test_fine_tuning_a_policy_made_for_other_home_targets_keeps_its_absolute_joint_targets(tmp_path):
    """A ``pose`` policy fine-tuned on the ``standing`` quadruped (whose zero action and
    ``joint_pos_rel`` reference differ by d = h_standing − h_pose) starts commanding, for the same
    robot state, the same absolute targets h + s·a as before: both robots' keyframes give d, the
    old policy sees q − h_pose (now and in its joint history) and its own actions a, the new one
    q − h_standing and a − d/s."""
    from tensordict import TensorDict

    from throwlab.policies import load_policy
    from throwlab.robots.loader import load_model
    from throwlab.robots.specs import get_robot_spec

    base = tiny(2)
    base = dataclasses.replace(base, env=dataclasses.replace(base.env, observe_joint_history=True))
    tr.train(
        dataclasses.replace(base, env=dataclasses.replace(base.env, home_targets="pose")), tmp_path / "s", quiet=True
    )
    source = load_policy(tmp_path / "s" / "policy.pt")
    assert source.env_cfg.home_targets == "pose"
    cfg = dataclasses.replace(base, init_policy=str(tmp_path / "s" / "policy.pt"), critic_warmup_iterations=1)
    trainer = tr.Trainer(cfg, tmp_path / "tuned", quiet=True)
    try:
        env = trainer.env
        assert env.cfg.robot_spec.home_targets == "standing"
        homes = [
            torch.as_tensor(load_model(get_robot_spec("quadruped_arm", None, h)).key("home").ctrl)
            for h in ("pose", "standing")
        ]
        d = homes[1] - homes[0]
        assert float(d.abs().max()) > 0.2
        torch.testing.assert_close(env.home_joint_pos, homes[1])
        obs = env.get_observations()["policy"].clone()
        layout = env.layouts["policy"]
        pos, prev = layout.term("joint_pos_rel"), layout.term("prev_action")
        scale = env.action_scale_rad  # body and arm, the curriculum's final body scale of 1
        shift = torch.zeros(env.num_actions, dtype=torch.float64)
        shift[:-1] = d[env.action_joint_ids] / scale
        obs[:, prev.start : prev.stop] = 0.3 * torch.randn(obs.shape[0], prev.stop - prev.start)  # some earlier actions
        hist = layout.term("joint_history")  # (joint_pos_rel, joint_vel) of 3 earlier steps
        obs[:, hist.start : hist.stop] = 0.3 * torch.randn(obs.shape[0], hist.stop - hist.start)
        seen_before = obs.clone()
        seen_before[:, pos.start : pos.stop] += d.float()
        seen_before[:, prev.start : prev.stop] += shift.float()
        j = pos.stop - pos.start
        for k in range(3):
            seen_before[:, hist.start + 2 * j * k : hist.start + 2 * j * k + j] += d.float()
        batch = [obs.shape[0]]
        before = source.actor(TensorDict({"policy": seen_before}, batch_size=batch)).to(torch.float64)
        after = trainer.runner.alg.get_policy()(TensorDict({"policy": obs}, batch_size=batch)).to(torch.float64)
        cols = env.action_joint_ids
        torch.testing.assert_close(
            homes[1][cols] + after[:, :-1] * scale, homes[0][cols] + before[:, :-1] * scale, atol=1e-5, rtol=0
        )
        torch.testing.assert_close(after[:, -1], before[:, -1], atol=1e-5, rtol=0)  # the release command
    finally:
        trainer.close()


def test_the_variation_ramp_grows_the_robots_spread_after_the_warm_up_and_resumes_where_it_was(tmp_path):
    """variation_ramp_iterations N: the spread at iteration k is (k − warm-up) / N in [0, 1], in the
    env while iteration k runs, and again after a resume; it needs a robot variation."""
    base = tiny(4)
    env = dataclasses.replace(base.env, robot_variation=presets.robust_variation(), observe_latency=True)
    cfg = dataclasses.replace(base, env=env, variation_ramp_iterations=2, save_every=1)
    seen = []  # (iteration just run, the env's spread then set for the next one)
    trainer = tr.Trainer(
        cfg, tmp_path / "run", quiet=True, on_iteration=lambda rec: seen.append(trainer.env.variation_spread)
    )
    try:
        assert trainer.env.variation_spread == 0.0 and bool((trainer.env.variation.obs_latency_steps == 0).all())
        trainer.run()
    finally:
        trainer.close()
    assert seen == [0.5, 1.0, 1.0, 1.0]
    assert [trainer.variation_spread(k) for k in range(4)] == [0.0, 0.5, 1.0, 1.0]
    resumed = tr.Trainer(cfg, tmp_path / "run2", quiet=True)
    try:
        resumed.load(tmp_path / "run" / "checkpoints" / "model_00000.pt")  # after iteration 0
        assert resumed.iteration == 1 and resumed.env.variation_spread == 0.5
    finally:
        resumed.close()
    with pytest.raises(ValueError, match="ramps a robot variation: use it with one"):
        dataclasses.replace(base, variation_ramp_iterations=2)


def test_a_run_directory_has_one_writer(tmp_path, capsys):
    """While a training holds its run directory, a second training, a --resume and an --overwrite
    into it are refused in one line naming the holder; once it is closed, --resume continues it."""
    run = tmp_path / "run"
    first = tr.Trainer(tiny(2), run, quiet=True)
    try:
        first.run()
        for args in (
            ["train", "--num-envs", "8", "--max-iterations", "1", "--run-dir", str(run)],
            ["train", "--num-envs", "8", "--max-iterations", "1", "--run-dir", str(run), "--overwrite"],
            ["train", "--resume", str(run), "--max-iterations", "3"],
        ):
            assert main(args) == 2
            err = capsys.readouterr().err
            assert "is in use by another training (pid " in err and err.count("\n") == 1, err
        assert (run / "policy.pt").exists()  # the --overwrite deleted nothing
    finally:
        first.close()
    for extra in (["--run-dir", str(tmp_path / "other")], ["--overwrite"]):
        assert main(["train", "--resume", str(run), *extra]) == 2
        assert "continues" in capsys.readouterr().err
    assert main(["train", "--resume", str(run), "--max-iterations", "3"]) == 0
    rows = list(csv.DictReader(open(run / "progress.csv")))
    assert [int(r["iteration"]) for r in rows] == [0, 1, 2]


def test_a_failed_write_loses_no_run(tmp_path, monkeypatch, capsys):
    """The disk full at the policy's write: the run is not marked finished and --resume writes the
    policy and metrics; full at the metrics' write: the policy is there and --resume writes metrics
    from the iterations done (not NaN); a run stopped before its first checkpoint does not block a
    rerun; the first iteration leaves a checkpoint."""
    import errno

    from throwlab.train import trainer as trainer_module

    real_save, real_write = torch.save, trainer_module._atomic_write_text

    def full_at(suffix):
        def save(obj, path, *a, **kw):
            if str(path).endswith(suffix):
                raise OSError(errno.ENOSPC, "No space left on device", str(path))
            return real_save(obj, path, *a, **kw)

        return save

    args = ["train", "--num-envs", "8", "--max-iterations", "2", "--run-dir"]
    run = tmp_path / "policy-full"
    monkeypatch.setattr(torch, "save", full_at("policy.pt.tmp"))
    assert main([*args, str(run)]) == 2
    assert "No space left on device" in capsys.readouterr().err
    assert not (run / "metrics.json").exists() and not (run / "policy.pt").exists()
    monkeypatch.setattr(torch, "save", real_save)
    assert main(["train", "--resume", str(run)]) == 0
    assert (run / "policy.pt").exists() and json.loads((run / "metrics.json").read_text())["iterations"] == 2

    run = tmp_path / "metrics-full"

    def write(path, text):
        if path.name == "metrics.json":
            raise OSError(errno.ENOSPC, "No space left on device", str(path))
        real_write(path, text)

    monkeypatch.setattr(trainer_module, "_atomic_write_text", write)
    assert main([*args, str(run)]) == 2
    assert (run / "policy.pt").exists() and not (run / "metrics.json").exists()
    monkeypatch.setattr(trainer_module, "_atomic_write_text", real_write)
    capsys.readouterr()
    assert main(["train", "--resume", str(run)]) == 0
    metrics = json.loads((run / "metrics.json").read_text())
    assert metrics["iterations"] == 2 and math.isfinite(metrics["last5_mean_stability"])

    run = tmp_path / "failed-start"
    monkeypatch.setattr(torch, "save", full_at(".pt.tmp"))  # no checkpoint can be written
    assert main([*args, str(run)]) == 2
    assert (run / "config.json").exists() and not list((run / "checkpoints").glob("*.pt"))
    capsys.readouterr()
    assert main(["train", "--resume", str(run)]) == 2
    assert "nothing to resume; start it again" in capsys.readouterr().err
    monkeypatch.setattr(torch, "save", real_save)
    assert main([*args, str(run)]) == 0  # the same command again
    assert [p.name for p in sorted((run / "checkpoints").glob("*.pt"))] == ["model_00000.pt", "model_00001.pt"]


def test_a_teacher_needs_a_variation_trains_and_is_never_exported(tmp_path, capsys):
    """--teacher: the policy observes its robot's drawn physics (privileged), so a real run of one
    trains and evaluates, and export refuses it in one line, writing nothing."""
    from throwlab.options import TrainOptions

    with pytest.raises(ValueError, match=r"a teacher \(observe_robot_physics\) observes a robot variation"):
        presets.resolve_train_cfg(TrainOptions(preset="humanoid-general-full", teacher=True))
    assert presets.resolve_train_cfg(TrainOptions(teacher=True, robust=True)).env.observe_robot_physics
    cfg = tiny(1)
    cfg = dataclasses.replace(
        cfg, env=dataclasses.replace(cfg.env, robot_variation=presets.robust_variation(), observe_robot_physics=True)
    )
    tr.train(cfg, tmp_path / "run", quiet=True)
    policy = tmp_path / "run" / "policy.pt"
    assert "robot_physics" in [t["name"] for t in load_policy(str(policy)).observation_layouts["policy"]["terms"]]
    assert main(["eval", "--policy", str(policy), "--episodes", "2"]) == 0
    capsys.readouterr()
    assert main(["export", "--policy", str(policy), "--out", str(tmp_path / "export")]) == 2
    err = capsys.readouterr().err.strip()
    assert "observes robot_physics, which only a simulator knows" in err and "\n" not in err
    assert not (tmp_path / "export").exists()


def test_robust_is_the_measured_recipe_and_a_robust_run_exports_its_compensation(tmp_path):
    """--robust: every range of the benchmark's combined draw with a quarter of the envs at the
    model, the latencies and the actions in flight observed, the latencies compensated; a run of it
    trains, and its export tells the runtime to compensate."""
    from throwlab.deploy import load_contract
    from throwlab.export import export_policy
    from throwlab.options import TrainOptions
    from throwlab.robustness import combined_perturbation

    env = presets.resolve_train_cfg(TrainOptions(preset="humanoid-general-full", robust=True)).env
    assert env.observe_latency and env.observe_action_history and env.compensate_latency
    assert env.robot_variation == dataclasses.replace(combined_perturbation().variation, nominal_share=0.25)
    assert not presets.resolve_train_cfg(TrainOptions(preset="humanoid-general-full")).env.compensate_latency
    cfg = tiny(1)
    robust = {"observe_latency": True, "observe_action_history": True, "compensate_latency": True}
    cfg = dataclasses.replace(
        cfg, env=dataclasses.replace(cfg.env, robot_variation=presets.robust_variation(), **robust)
    )
    tr.train(cfg, tmp_path / "run", quiet=True)
    export_policy(str(tmp_path / "run" / "policy.pt"), tmp_path / "export")
    contract = load_contract(tmp_path / "export")
    assert contract.compensates_latency and contract.max_actuation_latency_s == pytest.approx(0.04)
