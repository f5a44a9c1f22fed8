"""`throwlab plot`: runs grouped by their configuration without the seed, mean over seeds, PNG written."""

import csv
import json

import pytest

from throwlab import cli
from throwlab.plot import load_run, plot_runs

PROGRESS = ["iteration", "elapsed_s", "env_steps", "throw_error_m", "target_r_max_m"]
EVALS = ["iteration", "elapsed_s", "env_steps", "throw_error_m", "sampled_stability"]


def _run(root, name, *, seed, guided, errors, minutes=60.0):
    d = root / name
    d.mkdir()
    config = {
        "preset": "quadruped_arm-general-full",
        "env": {"seed": seed, "observe_release_guidance": guided},
        "stop": {"max_minutes": minutes},
        "notes": f"run {name}",
    }
    (d / "config.json").write_text(json.dumps(config))
    with open(d / "progress.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(PROGRESS)
        for i, e in enumerate(errors):
            w.writerow([i, 6.0 * (i + 1), 13312 * (i + 1), e + 1.0, 3.0])
    with open(d / "eval.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(EVALS)
        for i, e in enumerate(errors):
            w.writerow([i, 6.0 * (i + 1), 13312 * (i + 1), e, 0.95])
    return d


def test_runs_differing_only_in_seed_are_one_group_with_their_mean(tmp_path):
    a = _run(tmp_path, "guided-s0", seed=0, guided=True, errors=[4.0, 3.0])
    b = _run(tmp_path, "guided-s1", seed=1, guided=True, errors=[5.0, 2.0], minutes=200.0)  # budget, notes: same run
    c = _run(tmp_path, "base-s0", seed=0, guided=False, errors=[5.0, 4.5])
    assert load_run(a).group_key == load_run(b).group_key != load_run(c).group_key
    path, summary = plot_runs([a, b, c], tmp_path / "out" / "curves.png", x="minutes")
    assert path.stat().st_size > 10_000
    lines = summary.splitlines()
    # guided: mean of (4, 5) = 4.5 at iteration 1 and of (3, 2) = 2.5 at iteration 2.
    assert lines[0] == "guided (2 seeds): held-out E 2.500 m at iteration 2 (best 2.500 m at 2)"
    assert lines[1] == "base: held-out E 4.500 m at iteration 2 (best 4.500 m at 2)"


def test_a_config_written_before_a_field_existed_groups_with_one_that_has_its_default(tmp_path):
    a = _run(tmp_path, "guided-s0", seed=0, guided=True, errors=[4.0, 3.0])
    b = _run(tmp_path, "guided-s1", seed=1, guided=True, errors=[5.0, 2.0])
    c = _run(tmp_path, "guided-s2", seed=2, guided=True, errors=[5.0, 2.0])
    for d, tilt in ((b, None), (c, 1.0)):  # b: the field at its default; c: set
        config = json.loads((d / "config.json").read_text())
        config["env"]["max_base_tilt_rad"] = tilt
        (d / "config.json").write_text(json.dumps(config))
    assert load_run(a).group_key == load_run(b).group_key != load_run(c).group_key


def test_thread_counts_do_not_split_a_group_but_a_learning_setting_does(tmp_path):
    a = _run(tmp_path, "guided-s0", seed=0, guided=True, errors=[4.0, 3.0])
    b = _run(tmp_path, "guided-s1", seed=1, guided=True, errors=[5.0, 2.0])
    c = _run(tmp_path, "guided-s2", seed=2, guided=True, errors=[5.0, 2.0])
    for d, changes in ((a, {"num_threads": 1}), (c, {"num_envs": 1024})):
        config = json.loads((d / "config.json").read_text())
        config["env"].update(changes)
        config.update({"update_torch_threads": 1, "rollout_torch_threads": 1} if d is a else {})
        (d / "config.json").write_text(json.dumps(config))
    assert load_run(a).group_key == load_run(b).group_key != load_run(c).group_key


def test_plot_command_and_its_errors(tmp_path, capsys):
    a = _run(tmp_path, "guided-s0", seed=0, guided=True, errors=[4.0, 3.0])
    assert cli.main(["plot", str(a), "--out", str(tmp_path / "c.png"), "--x", "iterations"]) == 0
    assert (tmp_path / "c.png").exists() and "wrote" in capsys.readouterr().out
    assert cli.main(["plot", str(tmp_path)]) == 2
    assert "not a training run directory" in capsys.readouterr().err
    (a / "progress.csv").write_text(",".join(PROGRESS) + "\n")
    with pytest.raises(ValueError, match="no iterations yet"):
        load_run(a)
