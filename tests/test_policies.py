"""The shipped policies: they load, and on fresh held-out targets they throw as their metrics say."""

import math

import pytest

from throwlab.evaluate import evaluate_policy
from throwlab.policies import SHIPPED, load_policy, shipped_metrics


@pytest.mark.parametrize("name", SHIPPED)
def test_shipped_policy_reproduces_its_metrics(name):
    shipped = shipped_metrics(name)["eval"]
    policy = load_policy(name)
    # On the target range the shipped figure was measured on (general policies: the paper's range).
    r_range = tuple(shipped["target_r_range_m"])
    result = evaluate_policy(policy, num_episodes=64, seed=4242, target_r_range_m=r_range)
    assert result.episodes == 64 and result.throws >= 60
    # 64 fresh targets: the mean within 4 standard errors (+2 cm) of the 1000-target figure.
    tolerance = 4 * shipped["std_throw_error_m"] / math.sqrt(64) + 0.02
    assert abs(result.mean_throw_error_m - shipped["mean_throw_error_m"]) < tolerance
    assert result.stability_rate >= shipped["stability_rate"] - 0.15


def test_unknown_shipped_name_and_missing_file_are_clear_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="no policy file"):
        load_policy(tmp_path / "missing.pt")
    with pytest.raises(ValueError, match="not a throwlab policy file"):
        import torch

        torch.save({"format": "other"}, tmp_path / "other.pt")
        load_policy(tmp_path / "other.pt")
