"""The command line, run as a user would (in-process)."""

import dataclasses
import json

import pytest

from throwlab.cli import main


def test_render_writes_a_png(tmp_path):
    out = tmp_path / "quad.png"
    assert main(["render", "--robot", "quadruped_arm", "--out", str(out), "--width", "160", "--height", "120"]) == 0
    import imageio.v3 as iio

    image = iio.imread(out)
    assert image.shape == (120, 160, 3)
    assert image.std() > 5  # not a blank frame


def test_offscreen_pictures_use_a_smaller_shadow_map_and_bench_render_compares_both(capsys):
    from throwlab.render import SHADOW_MAP_PX, offscreen_renderer
    from throwlab.robots.loader import load_model
    from throwlab.robots.specs import get_robot_spec

    model = load_model(get_robot_spec("humanoid"))
    assert model.vis.quality.shadowsize == 4096  # MuJoCo's default: the models do not set it
    with offscreen_renderer(model, 32, 32):
        assert model.vis.quality.shadowsize == SHADOW_MAP_PX == 1024
    model.vis.quality.shadowsize = 512  # a model asking for less keeps it
    with offscreen_renderer(model, 32, 32):
        assert model.vis.quality.shadowsize == 512
    assert main(["bench", "render", "--robot", "humanoid", "--frames", "1", "--width", "64", "--height", "48"]) == 0
    out = capsys.readouterr().out
    assert "shadow map 4096² (MuJoCo's default)" in out and "shadow map 1024² (throwlab's)" in out
    assert "speed-up" in out and "the pictures differ by" in out
    assert main(["bench", "render", "--frames", "0"]) == 2
    assert "frames must be >= 1" in capsys.readouterr().err


def test_bench_sim_prints_both_rates_and_ratio(capsys):
    assert main(["bench", "sim", "--robot", "humanoid", "--num-envs", "8", "--rounds", "1"]) == 0
    out = capsys.readouterr().out
    assert "raw mujoco.batch" in out and "throwlab simulator" in out and "ratio simulator/raw" in out


def test_unknown_command_is_a_one_line_error(capsys):
    assert main(["jump"]) == 2
    assert "unknown command 'jump'" in capsys.readouterr().err
    assert main(["bench"]) == 2


def test_bad_value_is_a_one_line_error(capsys):
    assert main(["bench", "sim", "--num-envs", "0"]) == 2
    assert "error: num-envs" in capsys.readouterr().err


def test_unknown_robot_is_rejected_by_the_parser():
    with pytest.raises(SystemExit):
        main(["render", "--robot", "spot"])


def test_bench_env_prints_both_rates_ratio_and_physics_share(capsys):
    args = ["bench", "env", "--robot", "quadruped_arm", "--num-envs", "8", "--rounds", "1", "--steps-per-round", "3"]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "raw mujoco.batch" in out and "ThrowEnv.step" in out and "ratio env/raw" in out and "physics share" in out
    # Where the task's own time goes, part by part, the rest as "other".
    parts = out.split("task ms per step")[1].split("\n")[0]
    assert all(f"{name} " in parts for name in ("resets", "sim.reset", "observations", "scoring", "logging", "other"))
    assert main(["bench", "env", "--torch-threads", "0"]) == 2
    assert "torch-threads must be >= 1" in capsys.readouterr().err
    assert main(["bench", "env", "--sizes", "16", "32"]) == 2
    assert "--sizes and --device apply to --sim warp" in capsys.readouterr().err
    assert main(["bench", "env", "--device", "cuda"]) == 2  # even the warp default, named, is refused
    assert "--sizes and --device apply to --sim warp" in capsys.readouterr().err


def test_bench_env_times_a_presets_env_when_asked(monkeypatch, capsys):
    import throwlab.tasks.throw as throw

    built = []

    class Spy(throw.ThrowEnv):
        def __init__(self, cfg, sim=None):
            built.append(cfg)
            super().__init__(cfg, sim)

    monkeypatch.setattr(throw, "ThrowEnv", Spy)
    args = ["bench", "env", "--preset", "humanoid-general-full", "--num-envs", "8", "--rounds", "1"]
    assert main([*args, "--steps-per-round", "2"]) == 0
    assert "robot=humanoid preset=humanoid-general-full envs=8" in capsys.readouterr().out
    (cfg,) = built  # the preset's env (its task and observations), at the benchmark's size
    assert (cfg.robot, cfg.task, cfg.num_envs, cfg.observe_release_guidance) == ("humanoid", "general", 8, True)
    assert main(["bench", "env", "--preset", "humanoid-general-full", "--robot", "quadruped_arm"]) == 2
    assert "preset humanoid-general-full is the humanoid's, not the quadruped_arm's" in capsys.readouterr().err


def test_bench_train_reports_when_the_target_is_not_reached(tmp_path, capsys):
    args = ["bench", "train", "--num-envs", "16", "--max-iterations", "2", "--run-dir", str(tmp_path / "b")]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "bench train: quadruped_arm-distance-full, 16 envs" in out
    assert "not reached in 2 iterations" in out and "PPO update:" in out


@pytest.mark.slow
def test_bench_train_general_evaluates_on_the_paper_range_and_writes_the_curve(tmp_path, capsys):
    import csv

    run = tmp_path / "g"
    args = ["bench", "train", "--task", "general", "--robot", "humanoid", "--num-envs", "16"]
    args += ["--max-iterations", "2", "--eval-every", "1", "--eval-episodes", "16", "--run-dir", str(run)]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "bench train --task general: humanoid-general-full, 16 envs, seed 0" in out
    assert (
        "held-out E <= 0.9 m (mean actions, every target: one not thrown a miss, >= 99% thrown) with >= 85% "
        "stable (sampled actions) on 1-5 m targets"
    ) in out
    assert "not reached in 2 iterations" in out and "evaluations and setup" in out
    rows = list(csv.DictReader(open(run / "eval.csv")))
    assert len(rows) == 2 and all(0.0 <= float(r["sampled_stability"]) <= 1.0 for r in rows)
    assert all(float(r["sampled_throw_error_m"]) == float(r["sampled_throw_error_m"]) for r in rows)  # finite
    assert all(float(r["target_error_m"]) > 0 and 0.0 <= float(r["thrown_rate"]) <= 1.0 for r in rows)
    assert (run / "bench_curve.png").stat().st_size > 10_000
    cfg = json.loads((run / "config.json").read_text())
    # Evaluated on the paper's 1–5 m whatever the curriculum's range, as deployed, stability sampled.
    assert cfg["eval_r_range_m"] == [1.0, 5.0] and cfg["eval_sampled"] and cfg["eval_deployed"]
    assert cfg["eval_episodes"] == 16
    assert cfg["stop"] == {
        "throw_error_m": 0.9,
        "stability": 0.85,
        "require_final_difficulty": False,
        "stop_at_target": True,
        "every_target": True,
        "min_thrown": 0.99,
        "max_minutes": 60.0,
    }
    assert cfg["env"]["observe_release_guidance"]  # the preset's efficiency change (docs/efficiency.md)


@pytest.mark.slow
def test_bench_train_general_runs_a_given_config_on_past_the_bar(tmp_path, capsys):
    """--config benchmarks a variant (here the paper's observations, written by a first run, with a
    release threshold every action passes) and --continue-after-bar records the first iteration at
    the bar and trains on to the end."""
    first = tmp_path / "paper-obs"
    args = ["bench", "train", "--task", "general", "--robot", "humanoid", "--num-envs", "16", "--max-iterations", "1"]
    args += ["--eval-episodes", "16"]
    assert main(args + ["--eval-every", "1", "--run-dir", str(first), "--no-efficiency-changes"]) == 0
    assert not json.loads((first / "config.json").read_text())["env"]["observe_release_guidance"]
    variant = json.loads((first / "config.json").read_text())
    variant["env"]["timing"]["release_threshold"] = -1.0  # every episode throws at once, even with the mean actions
    (tmp_path / "variant.json").write_text(json.dumps(variant))
    again = tmp_path / "again"
    args = ["bench", "train", "--task", "general", "--robot", "humanoid", "--config", str(tmp_path / "variant.json")]
    args += ["--max-iterations", "2", "--eval-every", "1", "--eval-episodes", "16", "--throw-error", "100"]
    args += ["--stability", "0"]
    assert main(args + ["--continue-after-bar", "--seed", "3", "--run-dir", str(again)]) == 0
    out = capsys.readouterr().out
    assert "reached at iteration 1:" in out and "16 envs, seed 3" in out
    cfg = json.loads((again / "config.json").read_text())
    assert not cfg["env"]["observe_release_guidance"] and cfg["stop"]["stop_at_target"] is False
    assert cfg["env"]["seed"] == 3 and variant["env"]["seed"] == 0  # --seed replaces the config's own
    assert json.loads((again / "metrics.json").read_text())["iterations"] == 2
    quad = ["bench", "train", "--task", "general", "--robot", "quadruped_arm", "--config", str(first / "config.json")]
    assert main(quad + ["--run-dir", str(tmp_path / "x")]) == 2
    assert "the benchmark needs quadruped_arm's general task" in capsys.readouterr().err
    assert main(args + ["--no-efficiency-changes", "--run-dir", str(tmp_path / "y")]) == 2
    assert "the config file already fixes it" in capsys.readouterr().err
    assert main(["bench", "train", "--config", str(tmp_path / "variant.json")]) == 2
    assert "--config applies to --task general" in capsys.readouterr().err


def test_training_budget_stops_a_run(tmp_path):
    from throwlab import presets
    from throwlab import train as tr

    cfg = presets.make_preset("humanoid-general-full", num_envs=16, max_iterations=50)
    cfg = dataclasses.replace(cfg, stop=tr.StopCfg(max_minutes=1e-6))
    metrics = tr.train(cfg, tmp_path / "r", quiet=True)
    assert metrics["iterations"] == 1 and metrics["stopped_early"]
    with pytest.raises(ValueError, match="max_minutes must be > 0"):
        tr.StopCfg(max_minutes=0)


def test_explicit_zeros_and_bad_sizes_are_one_line_errors_before_any_work(tmp_path, capsys):
    assert main(["train", "--num-envs", "0", "--run-dir", str(tmp_path / "a")]) == 2
    assert "num_envs must be 1-1,048,576, got 0" in capsys.readouterr().err
    assert main(["train", "--max-iterations", "0", "--run-dir", str(tmp_path / "b")]) == 2
    assert "max_iterations must be >= 1" in capsys.readouterr().err
    assert main(["render", "--width", "0", "--out", str(tmp_path / "r.png")]) == 2
    assert "must be 16-8192 pixels" in capsys.readouterr().err and not (tmp_path / "r.png").exists()
    assert main(["play", "--width", "0", "--out", str(tmp_path / "p.mp4")]) == 2
    assert "must be 16-8192 pixels" in capsys.readouterr().err and not (tmp_path / "p.mp4").exists()
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    assert main(["eval", "--episodes", "2", "--out", str(blocker / "out")]) == 2
    assert f"cannot write into {blocker / 'out'}" in capsys.readouterr().err


def test_a_command_that_fails_after_its_checks_leaves_no_directory_behind(tmp_path, capsys):
    from throwlab.config_check import check_writable_dir

    out = tmp_path / "new" / "eval"
    assert main(["eval", "--policy", str(tmp_path / "missing.pt"), "--out", str(out)]) == 2
    assert "missing.pt" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []  # the check made new/eval to write into it, then removed both
    (tmp_path / "kept").mkdir()
    check_writable_dir(tmp_path / "kept" / "a" / "b")
    assert [p.name for p in tmp_path.rglob("*")] == ["kept"]  # what was there stays


def test_a_damaged_policy_file_is_a_clear_error(tmp_path):
    import torch

    from throwlab.policies import load_policy, shipped_path

    data = torch.load(shipped_path("humanoid-distance-4m"), weights_only=False)
    del data["difficulty"]
    torch.save(data, tmp_path / "p.pt")
    with pytest.raises(ValueError, match="damaged policy file: it lacks difficulty"):
        load_policy(tmp_path / "p.pt")


def test_run_directories_are_never_silently_reused(tmp_path, capsys):
    from throwlab import train as tr

    run = tmp_path / "run"
    args = ["train", "--preset", "humanoid-general-full", "--num-envs", "16", "--max-iterations", "2"]
    assert main([*args, "--run-dir", str(run)]) == 0
    metrics = (run / "metrics.json").read_text()
    capsys.readouterr()
    # A second run into it is refused (a later --resume would continue the old checkpoints).
    assert main([*args, "--run-dir", str(run)]) == 2
    assert "already holds a run" in capsys.readouterr().err
    # --resume cannot honour other flags: refused, not ignored.
    assert main(["train", "--resume", str(run), "--num-envs", "8"]) == 2
    assert "drop --num-envs" in capsys.readouterr().err
    # Resuming a finished run says so and changes nothing.
    assert main(["train", "--resume", str(run)]) == 0
    assert "has finished (2 iterations); nothing to resume" in capsys.readouterr().out
    assert (run / "metrics.json").read_text() == metrics
    # --overwrite deletes the old run first.
    assert tr.prepare_run_dir(run, overwrite=True) == run and not run.exists()


def test_outputs_are_checked_for_writability_before_the_work(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    for args in (
        ["capacity", "--out", str(blocker / "cap.json")],
        ["export", "--out", str(blocker / "export")],
        ["play", "--out", str(blocker / "t.mp4")],
        ["heatmap", "--full", "x", "--arm", "y", "--out", str(blocker / "hm")],
    ):
        assert main(args) == 2, args
        assert "cannot write into" in capsys.readouterr().err


def test_paired_ratio_is_the_median_of_per_round_ratios():
    from throwlab.bench import PairedRatio

    # Rounds of (reference, measured) seconds: ratios 1.0, 0.5 (a noisy round), 0.9 → median 0.9.
    r = PairedRatio.of([1.0, 1.0, 0.9], [1.0, 2.0, 1.0])
    assert (r.median, r.low, r.high, r.rounds) == (0.9, 0.5, 1.0, 3)
    assert str(r) == "0.900 (median of 3 paired rounds; range 0.500–1.000)"
