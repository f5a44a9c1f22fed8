"""The command line, run as a user would (in-process)."""

import pytest

from throwlab.cli import main


def test_render_writes_a_png(tmp_path):
    out = tmp_path / "quad.png"
    assert main(["render", "--robot", "quadruped_arm", "--out", str(out), "--width", "160", "--height", "120"]) == 0
    import imageio.v3 as iio

    image = iio.imread(out)
    assert image.shape == (120, 160, 3)
    assert image.std() > 5  # not a blank frame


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
    assert main(["bench", "env", "--torch-threads", "0"]) == 2
    assert "torch-threads must be >= 1" in capsys.readouterr().err


def test_bench_train_reports_when_the_target_is_not_reached(tmp_path, capsys):
    args = ["bench", "train", "--num-envs", "16", "--max-iterations", "2", "--run-dir", str(tmp_path / "b")]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "bench train: quadruped_arm-distance-full, 16 envs" in out
    assert "not reached in 2 iterations" in out and "PPO update:" in out
