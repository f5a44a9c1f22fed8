"""No file a user is handed runs code: a crafted pickle payload through every command that takes one."""

from __future__ import annotations

import pytest
import torch

from throwlab.cli import main
from throwlab.policies import SHIPPED, build_actor, checked_actor_cfg, load_policy, shipped_path


class _Payload:
    """Unpickling this runs ``open(marker, "w")`` (any callable would do: os.system, exec)."""

    def __init__(self, marker: str) -> None:
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _crafted(path, marker, *, inside: dict | None = None) -> None:
    """A file that looks like throwlab's (its keys) with the payload among them."""
    data = dict(inside or {"format": "throwlab-policy-1"})
    data["meta"] = {"note": _Payload(str(marker))}
    torch.save(data, path)


@pytest.fixture
def crafted(tmp_path):
    marker = tmp_path / "payload-ran"
    policy_file = tmp_path / "policy.pt"
    real = torch.load(shipped_path("quadruped_arm-distance-4m"), weights_only=True)
    _crafted(policy_file, marker, inside=real)
    # A run directory whose latest checkpoint carries the payload.
    run = tmp_path / "run"
    assert main(["train", "--num-envs", "8", "--max-iterations", "1", "--run-dir", str(run)]) == 0
    (ckpt,) = (run / "checkpoints").glob("model_*.pt")
    _crafted(ckpt, marker, inside=torch.load(ckpt, weights_only=True))
    (run / "metrics.json").unlink()
    return marker, policy_file, run


def test_a_crafted_payload_never_runs_through_any_command(crafted, tmp_path, capsys):
    marker, evil, run = crafted
    commands = [
        ["eval", "--policy", str(evil), "--episodes", "4"],
        ["play", "--policy", str(evil), "--out", str(tmp_path / "x.mp4")],
        ["heatmap", "--full", str(evil), "--arm", str(evil), "--out", str(tmp_path / "hm")],
        ["export", "--policy", str(evil), "--out", str(tmp_path / "exp")],
        ["sim2sim", "--policy", str(evil), "--episodes", "2"],
        ["replay", "--policy", str(evil), "--export-dir", str(tmp_path / "rexp"), "--out", str(tmp_path / "t.json")],
        ["bench", "deploy", "--policy", str(evil)],
        ["view", "--policy", str(evil)],
        [
            "train",
            "--init-policy",
            str(evil),
            "--num-envs",
            "8",
            "--max-iterations",
            "1",
            "--run-dir",
            str(tmp_path / "ft"),
        ],
        ["train", "--resume", str(run), "--max-iterations", "2"],
    ]
    for args in commands:
        assert main(args) == 2, args
        err = capsys.readouterr().err
        assert "nothing in it was run" in err and err.count("\n") == 1, (args, err)
        assert not marker.exists(), args


def test_every_shipped_policy_loads_with_the_safe_loader():
    """Every policy throwlab ships (and so every file it writes, the same format) holds tensors and
    plain data only: nothing to convert."""
    for name in SHIPPED:
        data = torch.load(shipped_path(name), weights_only=True)
        assert data["format"] == "throwlab-policy-1"
        load_policy(name)


def test_the_network_class_comes_from_a_fixed_registry(tmp_path):
    """A policy file names its network; anything but rsl_rl's MLP/RNN models and the Gaussian
    distribution is refused before it is resolved (an import path such as os:system is never called)."""
    data = torch.load(shipped_path("humanoid-distance-4m"), weights_only=True)
    good = data["actor_cfg"]
    cls, kwargs = checked_actor_cfg(good)
    assert cls.__name__ == "MLPModel" and "class_name" not in kwargs
    cases = [
        ({**good, "class_name": "os:system"}, "actor class 'os:system' is not one of MLPModel, RNNModel"),
        ({**good, "distribution_cfg": {"class_name": "os:system"}}, "action distribution 'os:system'"),
        ({**good, "hidden_dims": "256"}, "hidden_dims has the wrong type"),
        ({**good, "hidden_dims": [10**9]}, "hidden_dims must be"),
        ({**good, "callback": "os:system"}, "unknown actor option 'callback'"),
        ("MLPModel", "actor_cfg must be a mapping"),
    ]
    for cfg, match in cases:
        with pytest.raises(ValueError, match=match):
            checked_actor_cfg(cfg)
        bad = dict(data, actor_cfg=cfg)
        torch.save(bad, tmp_path / "bad.pt")
        with pytest.raises(ValueError, match="is a damaged policy file: its actor"):
            load_policy(tmp_path / "bad.pt")
    with pytest.raises(ValueError, match="not one of"):
        build_actor({**good, "class_name": "builtins:exec"}, data["obs_groups"], data["observation_layouts"], 13, None)
