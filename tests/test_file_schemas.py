"""Every file format is checked against what a good file is: a loader returns a valid object or
raises its one-line ValueError, never another exception, for any JSON and arrays (hypothesis)."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import torch
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from throwlab.deploy import SafetyCfg, load_contract
from throwlab.deploy.contract import PolicyContract
from throwlab.deploy.runtime import OnnxPolicy
from throwlab.deploy.safety import SAFETY_BOUNDS
from throwlab.episode_file import load_episodes
from throwlab.policies import load_policy, shipped_path
from throwlab.sim2sim.replay import Trajectory
from throwlab.train import TrainCfg

JSON = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=True) | st.text(max_size=12),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=4),
    max_leaves=12,
)
SETTINGS = settings(
    max_examples=80, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture]
)


@pytest.fixture(scope="module")
def export(quad_export):
    out = quad_export[0]
    return out, json.loads((out / "metadata.json").read_text())


def _one_line(err: Exception) -> None:
    assert isinstance(err, ValueError) and "\n" not in str(err) and len(str(err)) < 400, repr(err)


def _refused(meta: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match) as err:
        PolicyContract.from_dict(meta)
    _one_line(err.value)


def test_the_contract_is_checked_for_what_it_means(export):
    """Each case loaded and ran before (issue 42's probe); now each is refused in one line."""
    out, good = export
    PolicyContract.from_dict(good)
    cases = []

    def case(match, **changes):
        meta = copy.deepcopy(good)
        for key, fn in changes.items():
            meta[key] = fn(meta[key])
        cases.append((meta, match))

    case("joint_names lists LF_HAA more than once", joint_names=lambda v: [v[0], v[0], *v[2:]])
    case("action_joints lists", action_joints=lambda v: [v[0], *v[:-1]])
    case("action_joints must be body or arm joints, not", action_joints=lambda v: [*v[:-1], good["hand_joints"][0]])
    case("action_joints are not the quadruped_arm's driven joints", action_joints=lambda v: [v[1], v[0], *v[2:]])
    case("action_scale_rad must be > 0", action_scale_rad=lambda v: [-v[0], *v[1:]])
    case("kp_nm_per_rad must be > 0", kp_nm_per_rad=lambda v: [0.0, *v[1:]])
    case("exceed the robot's", joint_pos_limits_rad=lambda v: [[-1e30, 1e30], *v[1:]])
    case("control_dt_s must be at most 60 s", timing=lambda v: {**v, "control_dt_s": 3600.0})
    # 0.2 s steps with a hand and a release gate in whole ones: a period the runtime does not run.
    slow = {"control_dt_s": 0.2, "release_delay_s": 0.2, "release_delay_jitter_s": 0.0, "min_release_time_s": 0.4}
    case("control_dt_s must be <= 0.1", timing=lambda v: {**v, **slow})
    case("control_dt_s must be >= 0.002", timing=lambda v: {**v, "control_dt_s": 1e-300})
    case(
        "release_delay_s \\(0.1 s\\) must be a multiple of the control step",
        timing=lambda v: {**v, "control_dt_s": 0.021},
    )
    case("whole number of physics_dt_s", timing=lambda v: {**v, "control_dt_s": 0.0125})
    case("onnx_file must be a file name in the export directory", onnx_file=lambda v: "../elsewhere.onnx")
    case("onnx_sha256 must be", onnx_sha256=lambda v: "")
    case("robot 'spot' is not one of", robot=lambda v: "spot")
    for meta, match in cases:
        _refused(meta, match)


def test_an_onnx_file_that_is_not_the_contracts_is_refused(export, tmp_path):
    out, good = export
    contract = load_contract(out)
    OnnxPolicy(out / "policy.onnx", contract)
    other = tmp_path / "policy.onnx"
    data = bytearray((out / "policy.onnx").read_bytes())
    data[-1] ^= 1
    other.write_bytes(bytes(data))
    with pytest.raises(ValueError, match="is not the ONNX file its metadata describes") as err:
        OnnxPolicy(other, contract)
    _one_line(err.value)


@SETTINGS
@given(value=JSON, key=st.sampled_from(sorted(PolicyContract.__dataclass_fields__)))
def test_any_value_in_any_contract_field_loads_or_is_one_line(export, value, key):
    _, good = export
    meta = copy.deepcopy(good)
    meta[key] = value
    try:
        PolicyContract.from_dict(meta)
    except Exception as err:  # noqa: BLE001 (what is checked is the kind)
        _one_line(err)


@SETTINGS
@given(data=JSON)
def test_any_json_as_a_contract_is_one_line(tmp_path, data):
    (tmp_path / "metadata.json").write_text(json.dumps(data))
    try:
        load_contract(tmp_path)
    except Exception as err:  # noqa: BLE001
        _one_line(err)


@SETTINGS
@given(name=st.sampled_from(sorted(SAFETY_BOUNDS)), value=st.floats(allow_nan=True) | st.integers() | st.booleans())
def test_safety_limits_are_finite_and_bounded(name, value):
    """A NaN or infinite limit switched its check off; now any value outside its band is refused."""
    low, high, strict = SAFETY_BOUNDS[name]
    valid = (
        not isinstance(value, bool)
        and math.isfinite(value)
        and (value > low if strict else value >= low)
        and value <= high
        and (name != "max_stale_ticks" or float(value).is_integer())
    )
    try:
        SafetyCfg(**{name: value})
        assert valid, (name, value)
    except ValueError as err:
        _one_line(err)
        assert not valid, (name, value)


def test_named_safety_cases_are_refused():
    for kw in ({"max_stale_ticks": math.nan}, {"joint_limit_margin_rad": math.inf}, {"max_tilt_rad": 0.0}):
        with pytest.raises(ValueError, match="must be a finite number in"):
            SafetyCfg(**kw)


@SETTINGS
@given(
    data=JSON,
    key=st.sampled_from(["robot", "joint_names", "control_dt_s", "joint_targets_rad", "release_tick", "target"]),
)
def test_any_trajectory_file_loads_or_is_one_line(tmp_path, data, key):
    from throwlab.robots.specs import get_robot_spec

    joints = list(get_robot_spec("humanoid").actuated_joints)
    good = {
        "format": "throwlab-trajectory-1",
        "robot": "humanoid",
        "joint_names": joints,
        "control_dt_s": 0.02,
        "joint_targets_rad": [[0.0] * len(joints)] * 3,
        "release_tick": 0,
        "target": [0.5, 0.0, 3.0],
        "recorded_landing_point_w": None,
        "recorded_throw_error_m": 0.1,
        "export_dir": str(tmp_path),
    }
    (tmp_path / "t.json").write_text(json.dumps(good))
    assert Trajectory.load(tmp_path / "t.json").release_tick == 0
    for doc in (data, {**good, key: data}):
        (tmp_path / "t.json").write_text(json.dumps(doc))
        try:
            Trajectory.load(tmp_path / "t.json")
        except Exception as err:  # noqa: BLE001
            _one_line(err)


ARRAYS = st.one_of(
    st.just(np.zeros(0)),
    st.just(np.array(["x", "y"])),
    st.just(np.zeros((2, 3, 4, 5))),
    st.just(np.full(3, np.inf)),
    st.lists(st.floats(allow_nan=True), max_size=5).map(np.array),
)


@SETTINGS
@given(
    arrays=st.dictionaries(st.sampled_from(["meta", "throw_error_m", "joint_pos", "command", "x"]), ARRAYS, max_size=4),
    meta=JSON,
)
def test_any_episode_file_loads_or_is_one_line(tmp_path, arrays, meta):
    path = tmp_path / "e.npz"
    np.savez(path, **{k: v for k, v in arrays.items() if k != "meta"}, meta=np.array(json.dumps(meta)))
    try:
        load_episodes(path)
    except Exception as err:  # noqa: BLE001
        _one_line(err)


@SETTINGS
@given(
    value=JSON,
    key=st.sampled_from(
        ["actor_cfg", "obs_groups", "num_actions", "env_cfg", "difficulty", "observation_layouts", "meta"]
    ),
)
def test_any_policy_file_loads_or_is_one_line(tmp_path, value, key):
    data = torch.load(shipped_path("humanoid-distance-4m"), weights_only=True)
    data[key] = value
    torch.save(data, tmp_path / "p.pt")
    try:
        load_policy(tmp_path / "p.pt")
    except Exception as err:  # noqa: BLE001
        _one_line(err)


@SETTINGS
@given(
    value=JSON,
    key=st.sampled_from(["env", "ppo", "curriculum", "max_iterations", "stop", "eval_r_range_m", "init_policy"]),
)
def test_any_run_config_loads_or_is_one_line(value, key):
    good = TrainCfg().to_dict()
    for doc in (value, {**good, key: value}):
        try:
            TrainCfg.from_dict(doc)
        except Exception as err:  # noqa: BLE001
            _one_line(err)
