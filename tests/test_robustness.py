"""The robustness benchmark: perturbations parsed, applied through evaluation, tabled."""

import dataclasses
import json
import math

import pytest

from throwlab import robustness
from throwlab.cli import main
from throwlab.evaluate import evaluate_policy
from throwlab.policies import load_policy
from throwlab.robustness import STANDARD_SET, StandardPerturbation, parse_perturbations
from throwlab.tasks.throw.cfg import RobotVariationCfg


@pytest.fixture(scope="module")
def humanoid():
    return load_policy("humanoid-general-1to5m")


def test_parse_values_ranges_and_the_hands_delay():
    p = parse_perturbations(["kp_scale=0.8", "obs_latency_s=0:0.04", "release_delay_s=0.12"])
    assert p.variation == RobotVariationCfg(kp_scale=(0.8, 0.8), obs_latency_s=(0.0, 0.04))
    assert p.release_delay_s == 0.12 and parse_perturbations([]).variation.is_nominal


@pytest.mark.parametrize(
    ("specs", "message"),
    [
        (["kp=0.8"], "NAME one of: obs_latency_s"),
        (["kp_scale"], "NAME=VALUE"),
        (["kp_scale=fast"], "not a finite number"),
        (["kp_scale=nan"], "not a finite number"),
        (["kp_scale=0.8", "kp_scale=0.9"], "given twice"),
        (["kp_scale=-1"], "kp_scale must be a finite range"),
        (["release_delay_s=0.08:0.12"], "takes one value"),
        (["x" * 10_000], "…"),
    ],
)
def test_bad_perturbations_are_one_line_errors(specs, message):
    with pytest.raises(ValueError, match=message) as err:
        parse_perturbations(specs)
    assert "\n" not in str(err.value) and len(str(err.value)) < 600


def test_every_standard_entry_is_a_known_perturbation_and_its_points_parse():
    for entry in STANDARD_SET:
        assert entry.name in robustness.PERTURBATION_NAMES
        for value in entry.points:
            parse_perturbations([f"{entry.name}={value!r}"])
        assert entry.draw_range[0] <= min(entry.points) and max(entry.points) <= entry.draw_range[1]
    combined = robustness.combined_perturbation()
    assert combined.variation.kp_scale == (0.8, 1.2) and combined.release_delay_jitter_s == pytest.approx(0.02)


def test_a_perturbation_reaches_the_evaluated_robot(humanoid):
    nominal = evaluate_policy(humanoid, num_episodes=16, seed=5)
    weak = evaluate_policy(humanoid, num_episodes=16, seed=5, robot_variation=RobotVariationCfg(kp_scale=(0.3, 0.3)))
    assert weak.mean_throw_error_m != nominal.mean_throw_error_m
    again = evaluate_policy(humanoid, num_episodes=16, seed=5, robot_variation=RobotVariationCfg())
    assert again.mean_throw_error_m == nominal.mean_throw_error_m  # nominal is the model itself


def test_benchmark_rows_ratios_and_table(humanoid, monkeypatch):
    monkeypatch.setattr(
        robustness,
        "STANDARD_SET",
        (
            StandardPerturbation("kp_scale", (0.3,), (0.3, 1.0), "PD position gains ×"),
            StandardPerturbation("release_delay_s", (0.12,), (0.08, 0.12), "hand's opening delay (s)"),
        ),
    )
    lines = []
    rows = robustness.robustness_benchmark(humanoid, num_episodes=12, seed=7, log=lines.append)
    assert [r.label for r in rows] == ["nominal", "kp_scale=0.3", "release_delay_s=0.12", "combined"]
    nominal = rows[0].result.mean_throw_error_m
    for row in rows[1:]:
        assert row.error_ratio == pytest.approx(row.result.mean_throw_error_m / nominal)
        ratio, stable = row.limits
        assert row.survived == (row.error_ratio <= ratio and row.result.stability_rate >= stable)
    assert rows[0].survived is None and rows[0].error_ratio == pytest.approx(1.0)
    assert rows[2].result.release_delay_s == pytest.approx(0.12)
    assert rows[3].result.release_delay_jitter_s == pytest.approx(0.02)
    text = robustness.robustness_markdown("humanoid-general-1to5m", rows, "throwlab eval --robustness")
    assert "| kp_scale=0.3 |" in text and "Survived" in text and len(lines) == 4
    # A row where the robot fell before every release says so, not "nan ± nan".
    unthrown = dataclasses.replace(
        rows[1].result,
        throws=0,
        mean_throw_error_m=math.nan,
        std_throw_error_m=math.nan,
        stability_rate=0.0,
        thrown_rate=0.0,
        mean_target_error_m=3.25,
    )
    fallen = dataclasses.replace(rows[1], result=unthrown, error_ratio=math.nan)
    text = robustness.robustness_markdown("x", [rows[0], fallen], "throwlab eval --robustness")
    assert "| kp_scale=0.3 | PD position gains × | – (nothing thrown) | – | 0.0 % |" in text and "nan" not in text
    assert "| 0.0 % | 3.250 | **no** |" in text  # thrown at none: E over every target is the ball's distance
    assert fallen.survived is False


def test_cli_perturb_and_its_errors(tmp_path, capsys):
    out = tmp_path / "eval"
    args = ["eval", "--policy", "humanoid-general-1to5m", "--episodes", "8", "--actions", "mean"]
    assert main([*args, "--perturb", "friction_scale=0.5", "obs_latency_s=0.01", "--out", str(out)]) == 0
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["perturb"] == ["friction_scale=0.5", "obs_latency_s=0.01"]
    assert "--perturb friction_scale=0.5 obs_latency_s=0.01" in metrics["command"]
    capsys.readouterr()
    for bad, message in [
        (["--perturb", "gains=2"], "NAME one of"),
        (["--perturb", "kp_scale=0.8", "--robustness"], "--robustness runs its own perturbations"),
        (["--perturb", "release_delay_s=0.12", "--release-delay-s", "0.08"], "give the hand's delay once"),
        (["--perturb", "kp_scale=0.8", "--randomization-sweep"], "runs on the nominal robot"),
    ]:
        assert main([*args, *bad]) == 2
        err = capsys.readouterr().err
        assert message in err and "Traceback" not in err
