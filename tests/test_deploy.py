"""Export and deployment: ONNX/TorchScript parity, the runtime's observation and action contract against
ThrowEnv, every safety hold, sim-to-sim against `throwlab eval`, open-loop replay."""

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest
import torch
from tensordict import TensorDict

from throwlab.deploy import SafetyCfg, ThrowController, load_contract, load_exported, run_loop
from throwlab.deploy.contract import PolicyContract
from throwlab.deploy.robot import RobotState
from throwlab.deploy.runtime import OnnxPolicy
from throwlab.deploy.safety import tilt_rad
from throwlab.export import _onnx_wrapper, export_policy
from throwlab.policies import Policy, build_actor, load_policy
from throwlab.sim2sim.mujoco_robot import MujocoRobot
from throwlab.sim2sim.replay import Trajectory, record_trajectory, replay_in_sim
from throwlab.tasks.throw import DomainRandomizationCfg, ThrowEnv, ThrowEnvCfg
from throwlab.throw_protocol import ThrowTiming
from throwlab.train import PPOCfg

# --- export -----------------------------------------------------------------------------------


def test_onnx_and_torchscript_match_torch_on_recorded_observations(quad_export):
    out, result = quad_export
    ref = np.load(out / "reference.npz")
    obs = ref["observations"]
    dim = load_contract(out).observation_dim
    assert obs.ndim == 3 and obs.shape[0] == 4 and obs.shape[2] == dim
    # Recompute the torch actions here, independently of the export's own check.
    actor = load_policy("quadruped_arm-distance-4m").actor
    with torch.inference_mode():
        torch_actions = actor(
            TensorDict({"policy": torch.from_numpy(obs.reshape(-1, dim))}, batch_size=[obs.shape[0] * obs.shape[1]])
        )
    onnx = OnnxPolicy(out / "policy.onnx", load_contract(out))
    onnx_actions = np.stack([onnx(o) for o in obs.reshape(-1, dim)])
    assert np.abs(onnx_actions - torch_actions.numpy()).max() <= 1e-5
    jit = torch.jit.load(str(out / "policy.jit.pt"))
    with torch.inference_mode():
        jit_actions = torch.cat([jit(torch.from_numpy(o[None])) for o in obs.reshape(-1, dim)])
    assert (jit_actions - torch_actions).abs().max() <= 1e-5
    assert result.max_abs_diff_onnx <= 1e-5 and result.reference_steps == obs.shape[0] * obs.shape[1]
    # The actions are not trivially equal: they vary across the recorded observations.
    assert torch_actions.std(dim=0).max() > 0.05


def test_gru_policy_exports_with_its_recurrent_state(tmp_path):
    cfg = ThrowEnvCfg(num_envs=2, seed=3)
    env = ThrowEnv(cfg)
    rsl = PPOCfg(gru=True, gru_hidden_dim=32).to_rsl_rl(save_interval=1)
    layouts = env.observation_layouts()
    torch.manual_seed(0)
    fresh = build_actor(rsl["actor"], rsl["obs_groups"], layouts, env.num_actions, None)
    policy = Policy(fresh, cfg, env.difficulty, layouts, {"preset": "test-gru"}, rsl["actor"])
    result = export_policy(policy, tmp_path)
    contract = load_contract(tmp_path)
    assert contract.recurrent == {"type": "gru", "num_layers": 1, "hidden_size": 32}
    assert contract.onnx_inputs == ("obs", "h_in") and result.max_abs_diff_onnx <= 1e-5
    # The state is carried: the same observation twice gives different actions.
    onnx = OnnxPolicy(tmp_path / "policy.onnx", contract)
    o = np.load(tmp_path / "reference.npz")["observations"][0, 5]
    a1, a2 = onnx(o), onnx(o)
    assert np.abs(a1 - a2).max() > 1e-4
    onnx.reset()
    assert np.abs(onnx(o) - a1).max() <= 1e-6


def _with_timing(contract: PolicyContract, **changes) -> PolicyContract:
    """``contract`` with these fields of its timing record changed."""
    return dataclasses.replace(contract, timing=dataclasses.replace(contract.timing, **changes))


def test_metadata_describes_the_contract(quad_export):
    out, _ = quad_export
    c = load_contract(out)
    env = ThrowEnv(dataclasses.replace(load_policy("quadruped_arm-distance-4m").env_cfg, num_envs=1))
    assert c.robot == "quadruped_arm" and c.control_dt_s == 0.02 and c.timing.release_delay_s == 0.1
    guidance = c.term("release_velocity_error")
    assert c.timing.min_release_time_s == 0.3 and guidance.stop - guidance.start == 3
    assert c.joint_names == env.robot.actuated_joints and len(c.kp_nm_per_rad) == len(c.joint_names)
    assert c.action_joints == env.action_joint_names and c.num_actions == env.num_actions
    assert [t.name for t in c.observation_terms] == [t.name for t in env.layouts["policy"].terms]
    assert c.observation_dim == env.layouts["policy"].dim
    assert c.privileged_noise_blend == 1.0 and len(c.displacement_samples_m) == 512
    assert min(c.displacement_samples_m) >= 0.0 and max(c.displacement_samples_m) > 1.0
    assert c.trained_difficulty.stability_wait_s == 2.0
    # the runtime's timing record is the one the env was trained with
    assert c.timing == load_policy("quadruped_arm-distance-4m").env_cfg.run_timing


def test_malformed_metadata_is_a_clear_error(quad_export, tmp_path):
    out, _ = quad_export
    data = json.loads((out / "metadata.json").read_text())
    with pytest.raises(FileNotFoundError, match="throwlab export"):
        load_contract(tmp_path)
    (tmp_path / "metadata.json").write_text("{not json")
    with pytest.raises(ValueError, match="cannot read"):
        load_contract(tmp_path)
    for change, match in (
        ({"format": "x"}, "not a throwlab deploy metadata"),
        ({"home_joint_pos_rad": [0.0]}, "home_joint_pos_rad has 1 entries"),
        ({"observation_dim": data["observation_dim"] - 1}, f"cover {data['observation_dim']} entries"),
        ({"extra": 1}, "unknown keys: extra"),
        ({"foot_names": None}, "foot_names must be a list of strings, got None"),
        (
            {"timing": {**data["timing"], "release_delay_s": 0.11}},
            "metadata timing: release_delay_s \\(0.11 s\\) must be a multiple of the control step",
        ),
        ({"timing": {**data["timing"], "release_delay": 0.1}}, "unknown metadata timing keys: release_delay"),
        ({"timing": {"control_dt_s": 0.02}}, "metadata timing lacks release_threshold, release_delay_s"),
        ({"timing": 0.02}, "metadata timing must be an object, got 0.02"),
        ({"release_delay_s": 0.1}, "gives the throw's timing twice: in timing and as release_delay_s"),
    ):
        (tmp_path / "metadata.json").write_text(json.dumps({**data, **change}))
        with pytest.raises(ValueError, match=match):
            load_contract(tmp_path)
    bad_term = dict(data)
    bad_term["observation_terms"] = [dict(data["observation_terms"][0], name="lidar")] + data["observation_terms"][1:]
    (tmp_path / "metadata.json").write_text(json.dumps(bad_term))
    with pytest.raises(ValueError, match="'lidar' is unknown"):
        load_contract(tmp_path)


# --- the runtime's contract against ThrowEnv --------------------------------------------------


class _Scripted:
    """A 'policy' that returns a fixed action sequence (one row per call)."""

    def __init__(self, actions: np.ndarray) -> None:
        self.actions, self.i = actions, 0

    def reset(self) -> None:
        self.i = 0

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        a = self.actions[min(self.i, len(self.actions) - 1)]
        self.i += 1
        return a


def test_runtime_reproduces_the_env_step_for_step(quad_export):
    """Same actions → the runtime's observations (bar the privileged term) and the simulated robot
    match ThrowEnv's exactly: action scales, release command and delay, finger opening, zeroing."""
    out, _ = quad_export
    # Releases from the first step on both sides (the policy's 0.3 s minimum has its own test below);
    # the env observes what the policy does, the ballistic guidance included.
    contract = _with_timing(load_contract(out), min_release_time_s=0.0)
    steps = 40
    gen = np.random.default_rng(0)
    actions = gen.normal(0.0, 0.6, (steps, contract.num_actions)).astype(np.float32).astype(np.float64)
    actions[:, -1] = -1.0
    actions[3, -1] = 2.0  # release command at step 3; the ball leaves at step 8, zeroing from step 21
    cfg = dataclasses.replace(
        load_policy("quadruped_arm-distance-4m").env_cfg,
        num_envs=1,
        domain_randomization=DomainRandomizationCfg(enabled=False),
        stability_wait_s=2.0,
        seed=5,
    )
    cfg = dataclasses.replace(cfg, timing=dataclasses.replace(cfg.timing, min_release_time_s=0.0))
    assert cfg.observe_release_guidance
    env = ThrowEnv(cfg)
    env.set_difficulty(body_action_scale=1.0, target_r_range_m=(4.0, 4.0))
    obs = env.reset()
    controller = ThrowController(contract, _Scripted(actions))
    robot = MujocoRobot.from_contract(contract)
    controller.reset(tuple(env.state.command[0].tolist()))
    e_col = contract.term("displacement_if_released").start
    keep = np.ones(contract.observation_dim, dtype=bool)
    keep[e_col] = False
    for k in range(steps):
        state = robot.read_state()
        out_k = controller.tick(state)
        np.testing.assert_allclose(controller.last_obs[keep], obs["policy"][0].numpy()[keep], atol=1e-5)
        robot.write_joint_targets(out_k.joint_targets_rad)
        if out_k.release:
            robot.command_release()
            assert k == 3
        robot.advance(contract.control_dt_s)
        obs, _, dones, _ = env.step(torch.as_tensor(actions[k], dtype=torch.float32)[None])
        assert not bool(dones[0])
        np.testing.assert_allclose(robot.read_state().joint_pos_rad, env.sim.state.joint_pos[0].numpy(), atol=1e-9)
        np.testing.assert_allclose(robot.ball_pos_w, env.sim.state.ball_pos_w[0].numpy(), atol=1e-9)
        assert robot.released == bool(env.state.released[0])
    assert controller.release_tick == 8 and robot.released
    assert not controller.faults and not controller.holding


def test_runtime_ignores_release_commands_before_the_minimum_release_time(quad_export):
    out, _ = quad_export
    contract = _with_timing(load_contract(out), min_release_time_s=0.1)
    actions = np.zeros((12, contract.num_actions))
    actions[[2, 6], -1] = 2.0  # tick 2: before the 5 ticks, ignored; tick 6 commands it
    controller = ThrowController(contract, _Scripted(actions))
    robot = MujocoRobot.from_contract(contract)
    controller.reset((0.5, 0.0, 4.0))
    released_at = []
    for k in range(12):
        if controller.tick(robot.read_state()).release:
            released_at.append(k)
        robot.advance(contract.control_dt_s)
    assert released_at == [6] and controller.release_cmd_tick == 6 and controller.release_tick == 11
    with pytest.raises(ValueError, match="min_release_time_s"):
        _with_timing(contract, min_release_time_s=-0.1)


@pytest.mark.parametrize(("delay_s", "leaves_at_step"), [(None, 7), (0.14, 9), (0.06, 5)])
def test_simulated_robot_hand_opens_after_the_contracts_delay_or_the_one_given(quad_export, delay_s, leaves_at_step):
    out, _ = quad_export
    robot = MujocoRobot.from_contract(load_contract(out), release_delay_s=delay_s)
    released = []
    for k in range(12):
        if k == 2:
            robot.command_release()
        robot.advance(0.02)
        released.append(robot.released)
    # Commanded at the start of step 2 (t = 0.04 s): the ball leaves in the step that begins then + delay.
    assert released.index(True) == leaves_at_step
    with pytest.raises(ValueError, match="release delay must be >= 0"):
        MujocoRobot.from_contract(load_contract(out), release_delay_s=-0.02)


# One general-task env on 3-8 m targets, no randomisation: the runtime/env tick-by-tick tests.
GENERAL_ONE_ENV = {
    "num_envs": 1,
    "seed": 6,
    "task": "general",
    "target_r_range_m": (3.0, 8.0),
    "domain_randomization": DomainRandomizationCfg(enabled=False),
}


def _export_untrained(cfg: ThrowEnvCfg, out, *, torch_seed: int):
    """An untrained small actor for ``cfg``'s observations, exported to ``out``: (env, contract)."""
    env = ThrowEnv(cfg)
    rsl = PPOCfg(hidden_dims=(16,)).to_rsl_rl(save_interval=1)
    layouts = env.observation_layouts()
    torch.manual_seed(torch_seed)
    actor = build_actor(rsl["actor"], rsl["obs_groups"], layouts, env.num_actions, None)
    export_policy(Policy(actor, cfg, env.difficulty, layouts, {"preset": "untrained"}, rsl["actor"]), out)
    return env, load_contract(out)


def test_runtime_builds_switched_observations_like_the_env(tmp_path):
    """A policy trained without ball-released/displacement and with body roll, feet pitch and its
    earlier actions: the runtime's vector equals the env's entry for entry (roll from the IMU's
    gravity vector, feet pitch from the reading, the actions it sent 2-4 ticks ago from its own
    memory); a reading without the feet pitch holds the pose."""
    cfg = ThrowEnvCfg(
        num_envs=1,
        seed=4,
        domain_randomization=DomainRandomizationCfg(enabled=False),
        observe_displacement=False,
        observe_ball_released=False,
        observe_body_roll=True,
        observe_foot_pitch=True,
        observe_action_history=True,
    )
    env, contract = _export_untrained(cfg, tmp_path, torch_seed=1)
    assert [t.name for t in contract.observation_terms][-3:] == ["base_roll", "foot_pitch_w", "action_history"]
    assert contract.foot_names == ("LF_foot", "RF_foot", "LH_foot", "RH_foot")
    with pytest.raises(ValueError, match="'foot_pitch_w' has 4 entries, expected 3"):
        dataclasses.replace(contract, foot_names=contract.foot_names[:3])
    env.set_difficulty(body_action_scale=1.0)
    obs = env.reset()
    gen = np.random.default_rng(1)
    actions = gen.normal(0.0, 0.8, (15, contract.num_actions)).astype(np.float32).astype(np.float64)
    controller = ThrowController(contract, _Scripted(actions))
    robot = MujocoRobot.from_contract(contract)
    controller.reset(tuple(env.state.command[0].tolist()))
    for k in range(15):
        out_k = controller.tick(robot.read_state())
        np.testing.assert_allclose(controller.last_obs, obs["policy"][0].numpy(), atol=1e-5)
        robot.write_joint_targets(out_k.joint_targets_rad)
        robot.advance(contract.control_dt_s)
        obs = env.step(torch.as_tensor(actions[k], dtype=torch.float32)[None])[0]
    pitch = controller.last_obs[contract.term("foot_pitch_w").start : contract.term("foot_pitch_w").stop]
    assert np.abs(pitch).max() > 1e-3  # the legs moved: a term that is not constant
    history = controller.last_obs[contract.term("action_history").start : contract.term("action_history").stop]
    np.testing.assert_allclose(history, actions[12:9:-1].reshape(-1), atol=1e-6)  # tick 14 sees a_12, a_11, a_10
    controller.reset((0.5, 0.0, 4.0))
    out = controller.tick(dataclasses.replace(robot.read_state(), foot_pitch_w_rad=None))
    assert out.holding and controller.faults[-1].kind == "missing_reading"
    assert "foot_pitch_w_rad" in controller.faults[-1].message
    np.testing.assert_array_equal(out.joint_targets_rad, np.asarray(contract.home_joint_pos_rad))


@pytest.mark.parametrize(
    ("switch", "name"),
    [
        ("observe_release_guidance", "release_velocity_error"),
        ("observe_release_guidance_target_frame", "release_velocity_error_t"),
    ],
)
def test_runtime_builds_the_ballistic_guidance_like_the_env(tmp_path, switch, name):
    """A general-task policy that observes the release-velocity error (in the command or the target
    frame): the runtime computes it from the reading's ball state in the command frame and its own
    target, entry for entry the env's, through a release (zero from the tick the ball has left); a
    reading without it holds the pose."""
    cfg = ThrowEnvCfg(**GENERAL_ONE_ENV, **{switch: True})
    env, contract = _export_untrained(cfg, tmp_path, torch_seed=2)
    term = contract.term(name)
    assert term.stop - term.start == 3 and term.unit == "m/s"
    obs = env.reset()
    gen = np.random.default_rng(3)
    actions = gen.normal(0.0, 0.8, (20, contract.num_actions)).astype(np.float32).astype(np.float64)
    actions[:, -1] = -1.0
    actions[4, -1] = 2.0  # the ball leaves at tick 9
    controller = ThrowController(contract, _Scripted(actions))
    robot = MujocoRobot.from_contract(contract)
    controller.reset(tuple(env.state.command[0].tolist()))
    keep = np.ones(contract.observation_dim, dtype=bool)
    keep[contract.term("displacement_if_released").start] = False
    seen = []
    for k in range(20):
        out_k = controller.tick(robot.read_state())
        np.testing.assert_allclose(controller.last_obs[keep], obs["policy"][0].numpy()[keep], atol=1e-4)
        seen.append(controller.last_obs[term.start : term.stop].copy())
        robot.write_joint_targets(out_k.joint_targets_rad)
        if out_k.release:
            robot.command_release()
        robot.advance(contract.control_dt_s)
        obs, _, done, _ = env.step(torch.as_tensor(actions[k], dtype=torch.float32)[None])
        if done.any():  # the throw was scored (no stability wait): the env starts a new episode
            break
    assert len(seen) >= 15 and np.abs(seen[0]).max() > 1.0 and not np.any(seen[-1]) and controller.release_tick == 9
    controller.reset((0.5, 0.0, 4.0))
    out = controller.tick(dataclasses.replace(robot.read_state(), ball_vel_c_mps=None))
    assert out.holding and controller.faults[-1].kind == "missing_reading"
    assert "ball_vel_c_mps" in controller.faults[-1].message


def test_a_policy_that_observes_its_grippers_delay_is_told_the_one_measured(tmp_path, quad_export):
    """A policy trained over opening delays 0.08-0.12 s that observes its episode's: the export
    records the range; the runtime observes the delay it is given (default the contract's 0.1 s),
    counts the ball released that long after the command, and refuses a delay outside the range or
    between control periods with one line. A policy that does not observe it takes any delay, and
    an export written before the range was recorded loads with none."""
    cfg = ThrowEnvCfg(
        num_envs=1,
        seed=8,
        timing=ThrowTiming(release_delay_jitter_s=0.02),
        observe_release_delay=True,
    )
    _, contract = _export_untrained(cfg, tmp_path / "observes", torch_seed=3)
    assert contract.timing.release_delay_jitter_s == pytest.approx(0.02)
    assert contract.release_delay_range_s == pytest.approx((0.08, 0.12))
    term = contract.term("release_delay")
    actions = np.zeros((25, contract.num_actions))
    actions[:, -1] = -1.0
    actions[16, -1] = 2.0
    robot = MujocoRobot.from_contract(contract)
    for delay_s, ticks in ((None, 5), (0.12, 6), (0.08, 4)):
        controller = ThrowController(contract, _Scripted(actions), release_delay_s=delay_s)
        controller.reset((0.5, 0.0, 4.0))
        for _ in range(25):
            controller.tick(robot.read_state())
            robot.advance(contract.control_dt_s)
        assert controller.last_obs[term.start] == pytest.approx(0.1 if delay_s is None else delay_s)
        assert controller.release_cmd_tick == 16 and controller.release_tick == 16 + ticks
    for delay_s, match in (
        (0.14, "trained for opening delays of 0.08-0.12 s"),
        (0.09, "must be a multiple of the control step"),
        (float("nan"), "finite delay"),
        (True, "finite delay"),
    ):
        with pytest.raises(ValueError, match=match):
            ThrowController(contract, _Scripted(actions), release_delay_s=delay_s)
    # The shipped 4 m policy does not observe it: any delay (it throws for its own 0.1 s).
    other = load_contract(quad_export[0])
    assert contract.observes_release_delay and not other.observes_release_delay
    assert other.release_delay_range_s == (0.1, 0.1)
    assert ThrowController(other, _Scripted(actions), release_delay_s=0.14).delay_ticks == 7
    # An export written before the timing was one record held it flat, and before the range was
    # recorded had no jitter (nor a minimum release time): it loads with neither.
    data = json.loads((quad_export[0] / "metadata.json").read_text())
    timing = data.pop("timing")
    old = {**data, **{k: v for k, v in timing.items() if k not in ("release_delay_jitter_s", "min_release_time_s")}}
    (tmp_path / "metadata.json").write_text(json.dumps(old))
    assert load_contract(tmp_path).timing == ThrowTiming(
        **{**timing, "release_delay_jitter_s": 0.0, "min_release_time_s": 0.0}
    )
    assert load_contract(tmp_path).timing.zero_actions_after_s == timing["zero_actions_after_s"]
    (tmp_path / "metadata.json").write_text(json.dumps({**old, "release_delay_jitter_s": 0.2}))
    with pytest.raises(ValueError, match="release_delay_jitter_s \\(0.2 s\\) must not exceed release_delay_s"):
        load_contract(tmp_path)


def test_each_terms_readings_are_declared_once_and_checked_until_release():
    from throwlab.deploy.contract import KNOWN_TERMS
    from throwlab.deploy.readings import OBSERVATION_BUILDERS, TERM_READINGS
    from throwlab.obs_terms import OBSERVATION_TERMS

    fields = {f.name for f in dataclasses.fields(RobotState)}
    # The runtime builds exactly the terms a deployed policy may observe in the task's table: not
    # the simulator-only ones, nor the privileged ones a teacher observes.
    deployable = tuple(t.name for t in OBSERVATION_TERMS if t.role != "critic" and not t.privileged)
    assert tuple(OBSERVATION_BUILDERS) == KNOWN_TERMS == deployable
    assert "robot_physics" not in KNOWN_TERMS and "robot_physics" in [t.name for t in OBSERVATION_TERMS]
    assert set(TERM_READINGS) <= set(KNOWN_TERMS)
    assert all(r.term == term and r.field in fields for term, rs in TERM_READINGS.items() for r in rs)
    pos, vel = TERM_READINGS["release_velocity_error"]
    state = RobotState(np.zeros(3), np.zeros(3), np.zeros(3), np.array([0.0, 0.0, -1.0]), 0.0, ball_pos_c_m=np.zeros(3))
    assert pos.check(state, None, released=False) == ""
    assert (
        "ball_vel_c_mps must be the held ball's velocity (m/s) in the throw's command frame (3,); got None"
        in vel.check(state, None, released=False)
    )
    assert vel.check(state, None, released=True) == ""  # the term is 0 once the ball has left
    bad = dataclasses.replace(state, ball_vel_c_mps=np.zeros(2))
    assert "got (2,)" in vel.check(bad, None, released=False)


# --- safety -----------------------------------------------------------------------------------


class _Faulty:
    """MujocoRobot seen through a faulty driver: readings can be withheld, frozen or altered."""

    def __init__(self, robot: MujocoRobot) -> None:
        self.robot = robot
        self.mode: str | None = None
        self.frozen: RobotState | None = None
        self.alter = None
        self.written: list[np.ndarray] = []

    def read_state(self):
        if self.mode == "none":
            return None
        if self.mode == "raise":
            raise OSError("bus timeout")
        if self.mode == "frozen":
            return self.frozen
        s = self.robot.read_state()
        self.frozen = s
        return self.alter(s) if self.alter else s

    def write_joint_targets(self, targets):
        if self.mode == "write_raise":
            raise OSError("bus down")
        self.written.append(np.asarray(targets).copy())
        self.robot.write_joint_targets(targets)

    def command_release(self):
        self.robot.command_release()

    def advance(self, duration_s):
        self.robot.advance(duration_s)


@pytest.fixture(scope="module")
def quad_controller(quad_export):
    out, _ = quad_export
    return load_exported(out)


def _start(controller, ticks=5):
    robot = _Faulty(MujocoRobot.from_contract(controller.contract))
    controller.reset((0.0, 0.0, 4.0))
    run_loop(robot, controller, ticks=ticks, realtime=False)
    assert not controller.holding
    return robot


def _assert_holds_home(controller, robot, ticks=50):
    """After a fault the loop keeps running, writes home every tick and the robot stays up."""
    n = len(robot.written)
    run_loop(robot, controller, ticks=ticks, realtime=False)
    home = np.asarray(controller.contract.home_joint_pos_rad)
    assert controller.holding and len(robot.written) == n + ticks
    for targets in robot.written[n:]:
        np.testing.assert_array_equal(targets, home)
    robot.mode, robot.alter = None, None
    assert not robot.robot.fallen()


@pytest.mark.parametrize("mode", ["frozen", "none", "raise"])
def test_stale_state_beyond_two_periods_holds_the_pose(quad_controller, mode):
    c = quad_controller
    robot = _start(c)
    before = len(c.faults)
    robot.mode = mode
    run_loop(robot, c, ticks=2, realtime=False)  # two stale periods are tolerated
    assert not c.holding and len(c.faults) == before
    robot.mode = None
    run_loop(robot, c, ticks=2, realtime=False)  # fresh again: goes on
    robot.mode = mode
    run_loop(robot, c, ticks=3, realtime=False)
    assert c.holding and c.faults[-1].kind == "stale_state"
    _assert_holds_home(c, robot)


def _nan_joint(s):
    q = s.joint_pos_rad.copy()
    q[3] = math.nan
    return dataclasses.replace(s, joint_pos_rad=q)


def _beyond_limit(s):
    q = s.joint_pos_rad.copy()
    q[13] = 10.0
    return dataclasses.replace(s, joint_pos_rad=q)


def _tilted(s):
    a = 1.2  # rad
    return dataclasses.replace(s, projected_gravity_b=np.array([math.sin(a), 0.0, -math.cos(a)]))


@pytest.mark.parametrize(
    ("alter", "kind"), [(_nan_joint, "nan_state"), (_beyond_limit, "joint_limit"), (_tilted, "tilt")]
)
def test_bad_readings_hold_the_pose(quad_controller, alter, kind):
    c = quad_controller
    robot = _start(c)
    robot.alter = alter
    run_loop(robot, c, ticks=1, realtime=False)
    assert c.holding and c.faults[-1].kind == kind
    robot.alter = alter
    _assert_holds_home(c, robot)


def test_the_open_finger_may_pass_its_limit_by_the_hand_margin_not_an_arm_joint(quad_export):
    from throwlab.deploy.safety import SafetyMonitor

    contract = load_contract(quad_export[0])
    monitor = SafetyMonitor(contract, SafetyCfg(joint_limit_margin_rad=0.1, hand_joint_limit_margin_rad=0.2))
    names = list(contract.joint_names)
    home = np.asarray(contract.home_joint_pos_rad, dtype=np.float64)
    lower = {j: contract.joint_pos_limits_rad[k][0] for k, j in enumerate(names)}
    n = len(names)

    def reading(joint: str, below_rad: float) -> RobotState:
        q = home.copy()
        q[names.index(joint)] = lower[joint] - below_rad
        return RobotState(
            stamp_s=1.0,
            joint_pos_rad=q,
            joint_vel_rad_s=np.zeros(n),
            base_lin_vel_b_mps=np.zeros(3),
            projected_gravity_b=np.array([0.0, 0.0, -1.0]),
        )

    finger, arm = contract.hand_joints[0], "joint_2"
    assert monitor.problem(reading(finger, 0.15)) is None  # the sim-to-sim run's 0.101 rad, and more
    assert monitor.problem(reading(finger, 0.25))[0] == "joint_limit"
    assert monitor.problem(reading(arm, 0.05)) is None
    kind, message = monitor.problem(reading(arm, 0.15))
    low, high = contract.joint_pos_limits_rad[names.index(arm)]
    assert kind == "joint_limit"
    assert message == f"joint_2 at {lower[arm] - 0.15:.3f} rad, range [{low:.3f}, {high:.3f}] rad"
    with pytest.raises(ValueError, match="hand_joint_limit_margin_rad must be a finite number in \\[0, 1\\]"):
        SafetyCfg(hand_joint_limit_margin_rad=-0.1)


def test_policy_failures_and_write_errors_hold_the_pose(quad_export):
    out, _ = quad_export
    contract = load_contract(out)
    for policy, kind in (
        (lambda obs: np.full(contract.num_actions, np.nan), "nan_action"),
        (lambda obs: (_ for _ in ()).throw(RuntimeError("onnx session died")), "policy_error"),
    ):
        c = ThrowController(contract, policy)
        robot = _Faulty(MujocoRobot.from_contract(contract))
        run_loop(robot, c, ticks=3, realtime=False)
        assert c.holding and c.faults[0].kind == kind and c.faults[0].tick == 0
        _assert_holds_home(c, robot)
    c = load_exported(out)
    robot = _start(c)
    robot.mode = "write_raise"
    stats = run_loop(robot, c, ticks=3, realtime=False)
    assert stats.io_errors == 3 and c.holding and c.faults[-1].kind == "write_error"
    robot.mode = None
    _assert_holds_home(c, robot)


def test_a_malformed_reading_holds_instead_of_raising(quad_controller):
    c = quad_controller
    robot = _start(c)
    robot.alter = lambda s: dataclasses.replace(s, joint_pos_rad=np.array(["x"] * len(s.joint_pos_rad)))
    run_loop(robot, c, ticks=1, realtime=False)
    assert c.holding and c.faults[-1].kind == "runtime_error"
    _assert_holds_home(c, robot)


def test_targets_are_clipped_to_the_joint_limits(quad_export):
    contract = load_contract(out := quad_export[0])
    del out
    c = ThrowController(contract, lambda obs: np.full(contract.num_actions, -50.0))
    robot = _Faulty(MujocoRobot.from_contract(contract))
    run_loop(robot, c, ticks=3, realtime=False)
    limits = np.asarray(contract.joint_pos_limits_rad)
    assert c.clipped_ticks == 3 and not c.holding
    for targets in robot.written:
        assert (targets >= limits[:, 0]).all() and (targets <= limits[:, 1]).all()
        assert np.isclose(targets, limits[:, 0]).sum() >= len(contract.action_joints) - 2


def test_safety_helpers_at_hand_computed_points():
    assert tilt_rad(np.array([0.0, 0.0, -1.0])) == 0.0
    assert math.isclose(tilt_rad(np.array([1.0, 0.0, -1.0])), math.pi / 4, rel_tol=1e-12)
    assert math.isclose(tilt_rad(np.array([0.0, 1.0, 0.0])), math.pi / 2, rel_tol=1e-12)
    with pytest.raises(ValueError):
        SafetyCfg(max_tilt_rad=0.0)


def test_bad_targets_are_rejected(quad_controller):
    for target in ((1.5, 0.0, 4.0), (0.0, 0.0, -1.0), (0.0, math.nan, 4.0)):
        with pytest.raises(ValueError, match="theta_tilde"):
            quad_controller.reset(target)


# --- sim-to-sim and replay --------------------------------------------------------------------


@pytest.mark.slow
def test_sim_to_sim_matches_eval_on_the_same_targets(quad_export):
    from throwlab.sim2sim.throws import sim_to_sim

    out, _ = quad_export
    result = sim_to_sim("quadruped_arm-distance-4m", export_dir=out, num_episodes=40, seed=777)
    assert math.isfinite(result.eval_mean_error_m) and result.deploy_mean_error_m < 1.0
    gap = abs(result.deploy_mean_error_m - result.eval_mean_error_m)
    assert gap <= max(0.05 * result.eval_mean_error_m, 0.05), result.report()
    assert result.deploy_stability >= 0.9 and result.faults == 0


def test_each_throw_reports_only_its_own_faults(quad_export):
    """The controller keeps every fault it latched; a throw's record, and so sim2sim's count, holds
    only those of that throw: a policy that fails in the first throw and not in the second."""
    from throwlab.sim2sim.throws import run_throw

    contract = load_contract(quad_export[0])

    class _FailsOnce:
        calls = 0

        def __call__(self, obs):
            self.calls += 1
            return np.full(contract.num_actions, np.nan if self.calls == 1 else -1.0)

    controller = ThrowController(contract, _FailsOnce())
    robot = MujocoRobot.from_contract(contract)
    first = run_throw(robot, controller, (0.5, 0.0, 4.0), episode_length_s=0.2)
    second = run_throw(robot, controller, (0.5, 0.0, 4.0), episode_length_s=0.2)
    assert [f.kind for f in first.faults] == ["nan_action"] and second.faults == []
    assert len(controller.faults) == 1


def test_the_flight_recorder_logs_every_tick_of_a_sim_to_sim_run_as_mcap(quad_export, tmp_path):
    """sim_to_sim writes the runtime's flight log; read back with the mcap reader, it holds one
    throw message per target and one tick message per tick the throws ran (the targets the runs
    recorded, tick by tick), each tick's observation mapping to its logged action through the
    exported ONNX policy, the readings' joints and the robot's clock; a throw that faults logs the
    fault at its tick and holds from there (observation and action absent)."""
    from mcap.reader import make_reader

    from throwlab.deploy.flight_log import FlightRecorder, read_flight_log
    from throwlab.deploy.runtime import OnnxPolicy
    from throwlab.sim2sim.throws import run_throw, sim_to_sim

    out, _ = quad_export
    contract = load_contract(out)
    result = sim_to_sim(
        "quadruped_arm-distance-4m", export_dir=out, num_episodes=2, seed=777, log_path=tmp_path / "s.mcap"
    )
    assert result.log_path == str(tmp_path / "s.mcap") and "flight log" in result.report()
    with open(tmp_path / "s.mcap", "rb") as f:  # an MCAP file any reader opens (Foxglove's format)
        topics = [channel.topic for _, channel, _ in make_reader(f).iter_messages()]
    assert topics.count("/throwlab/throw") == 2 and topics.count("/throwlab/tick") > 50
    log = read_flight_log(tmp_path / "s.mcap")
    assert log.metadata["onnx_sha256"] == contract.onnx_sha256
    assert log.metadata["joint_names"] == list(contract.joint_names)
    target = tuple(log.throws[0]["target"])  # a held-out target of the policy's own task

    # One throw by hand, recorded both ways: the log's targets are the run's, tick by tick.
    robot = MujocoRobot.from_contract(contract)
    controller = load_exported(out)
    rng_at_start = json.dumps(controller.rng.bit_generator.state)
    with FlightRecorder(tmp_path / "one.mcap", contract) as recorder:
        rec = run_throw(robot, controller, target, record=True, recorder=recorder)
    log = read_flight_log(tmp_path / "one.mcap")
    assert log.throws == [
        {
            "throw": 0,
            "target": list(target),
            "release_delay_s": 0.1,
            "sensor_latency_s": 0.0,
            "actuation_latency_s": 0.0,
            "rng_state": rng_at_start,  # the throw's own draws can be replayed
        }
    ]
    # The world as the simulation had it when each tick read its sensors: the joints the (nominal)
    # encoders read, the ball out of the hand from the tick after the hand opened (0.1 s after the
    # release command) on, and where the robot was left at the end.
    world = log.array("world", "joint_pos_rad")
    np.testing.assert_array_equal(world, log.array("reading", "joint_pos_rad"))
    released = [t["world"]["released"] for t in log.ticks]
    assert released.index(True) == rec.release_tick + round(0.1 / contract.control_dt_s) + 1
    assert all(released[released.index(True) :])
    assert log.ticks[0]["world"]["base_pos_w_m"][2] > 0.3
    assert rec.thrown and [t["tick"] for t in log.ticks] == list(range(rec.ticks))
    np.testing.assert_array_equal(log.array("joint_targets_rad"), rec.joint_targets_rad)
    assert [t["release"] for t in log.ticks].index(True) == rec.release_tick
    onnx = OnnxPolicy(out / "policy.onnx", contract)
    obs, action = log.array("observation"), log.array("action")
    np.testing.assert_allclose(onnx(obs[10].astype(np.float32)), action[10], atol=1e-5)
    np.testing.assert_allclose(np.diff(log.array("reading", "stamp_s")[:, 0]), contract.control_dt_s, atol=1e-9)
    assert np.abs(np.diff(log.array("reading", "joint_pos_rad"), axis=0)).max() > 0.01  # the arm moved
    assert np.diff(log.tick_times_ns).min() > 0 and all(not t["holding"] and not t["faults"] for t in log.ticks)

    class _FailsAtTick5:
        calls = 0

        def __call__(self, o):
            self.calls += 1
            return np.full(contract.num_actions, np.nan if self.calls == 6 else -1.0)

    controller = ThrowController(contract, _FailsAtTick5())
    with FlightRecorder(tmp_path / "fault.mcap", contract) as recorder:
        run_throw(robot, controller, (0.5, 0.0, 4.0), episode_length_s=0.2, recorder=recorder)
    ticks = read_flight_log(tmp_path / "fault.mcap").ticks
    assert [t["faults"] for t in ticks][5] == [{"tick": 5, "kind": "nan_action", "message": "non-finite action"}]
    assert [t["holding"] for t in ticks] == [False] * 5 + [True] * 5
    assert ticks[6]["observation"] is None and ticks[6]["action"] is None and ticks[4]["action"] is not None
    np.testing.assert_array_equal(ticks[7]["joint_targets_rad"], contract.home_joint_pos_rad)
    with pytest.raises(ValueError, match="cannot read the flight log"):
        read_flight_log(out / "metadata.json")


def test_a_flight_the_throw_end_cuts_short_goes_on_as_the_drag_free_parabola():
    """The deploy scorer's E along the simulated flight follows the env's rule: a ball still in the
    air when the throw ends is followed along its drag-free parabola from the last sample."""
    from types import SimpleNamespace

    from throwlab.sim2sim.throws import ThrowRecord, ThrowScorer

    pos, vel = np.array([0.0, 0.0, 1.0]), np.array([2.0, 0.0, 0.0])
    t = 0.3  # s: the target lies on the parabola, 0.3 s on
    target = np.array([2.0 * t, 0.0, 1.0 - 0.5 * 9.81 * t * t])
    robot = SimpleNamespace(
        released=True,
        release_speed_mps=2.0,
        ball_pos_w=pos,
        ball_vel_w=vel,
        ball_radius_m=0.03,
        hand_pos_w=np.array([0.0, 0.0, 2.0]),  # 1 m from the ball: the flight has started
    )
    rec = ThrowRecord(target=(0.0, 0.0, 1.0), target_w=target)
    scorer = ThrowScorer(robot, target, rec)  # type: ignore[arg-type]
    scorer.update(0)
    assert rec.thrown and rec.throw_error_m == pytest.approx(0.0, abs=1e-6)
    assert rec.simulated_error_m == pytest.approx(float(np.linalg.norm(pos - target)))  # 0.75 m so far
    scorer.finish()
    assert rec.flight_truncated and rec.simulated_error_m == pytest.approx(0.0, abs=1e-6)
    # A policy trained with drag is scored with it: the drag-free parabola now misses the target,
    # by the env's own predicted E under that drag; a flight start beyond the hand's 1 m is not yet one.
    from throwlab.ballistics import min_distance

    dragged = dataclasses.replace(ThrowEnvCfg(), drag_per_m=0.5)
    rec = ThrowRecord(target=(0.0, 0.0, 1.0), target_w=target)
    ThrowScorer(robot, target, rec, scoring=dragged).update(0)  # type: ignore[arg-type]
    want = float(min_distance(*(torch.from_numpy(v) for v in (pos, vel, target)), drag=0.5, dt=dragged.drag_dt_s))
    assert rec.throw_error_m == pytest.approx(want, abs=1e-9) and want > 0.01
    rec = ThrowRecord(target=(0.0, 0.0, 1.0), target_w=target)
    far = dataclasses.replace(ThrowEnvCfg(), flight_start_distance_m=1.5)
    ThrowScorer(robot, target, rec, scoring=far).update(0)  # type: ignore[arg-type]
    assert not rec.thrown


def test_replay_reproduces_the_recorded_landing_point(quad_export, tmp_path):
    out, _ = quad_export
    traj, rec = record_trajectory(out, (0.0, 0.0, 4.0))
    assert rec.thrown and rec.landing_point_w is not None and 3.0 < rec.landing_point_w[0] < 5.0
    path = traj.save(tmp_path / "traj.json")
    loaded = Trajectory.load(path)
    np.testing.assert_array_equal(loaded.joint_targets_rad, traj.joint_targets_rad)
    result = replay_in_sim(loaded)
    assert result.landing_diff_m < 0.10 and abs(result.throw_error_m - rec.throw_error_m) < 0.10
    # The replay follows the file: a trajectory released 5 ticks later lands elsewhere.
    late = dataclasses.replace(loaded, release_tick=loaded.release_tick + 5)
    assert replay_in_sim(late).landing_diff_m > 0.10


def test_contract_type_is_what_export_writes(quad_export):
    out, result = quad_export
    assert isinstance(result.contract, PolicyContract)
    assert load_contract(out) == result.contract


def test_cli_deploy_commands(quad_export, tmp_path, capsys):
    from throwlab.cli import main

    out, _ = quad_export
    assert main(["replay", "--export-dir", str(out), "--out", str(tmp_path / "t.json")]) == 0
    text = capsys.readouterr().out
    assert "recorded" in text and "0.00 cm from the recorded landing point" in text
    assert main(["replay", "--trajectory", str(tmp_path / "t.json")]) == 0
    assert main(["sim2sim", "--export-dir", str(out), "--episodes", "3"]) == 0
    assert "sim-to-sim on 3 targets" in capsys.readouterr().out
    assert main(["bench", "deploy", "--export-dir", str(out), "--calls", "20", "--seconds", "0.1"]) == 0
    assert "inference per step" in capsys.readouterr().out
    assert main(["replay", "--trajectory", str(tmp_path / "missing.json")]) == 2
    # --policy is not ignored: an export of another policy is refused.
    assert main(["replay", "--policy", "humanoid-distance-4m", "--export-dir", str(out)]) == 2
    assert "holds an export of another policy" in capsys.readouterr().err
    assert main(["sim2sim", "--export-dir", str(tmp_path), "--episodes", "3"]) == 2
    assert "throwlab export" in capsys.readouterr().err


def test_sim_to_sim_refuses_an_export_of_another_policy(quad_export):
    from throwlab.sim2sim.throws import sim_to_sim

    with pytest.raises(ValueError, match="another policy"):
        sim_to_sim("humanoid-distance-4m", export_dir=quad_export[0], num_episodes=2)


def test_deploy_docs_robot_interface_example_runs(quad_export, tmp_path, monkeypatch):
    """docs/deploy.md's robot-interface code, with its driver objects backed by MujocoRobot."""
    import re
    from pathlib import Path
    from types import SimpleNamespace

    page = (Path(__file__).resolve().parents[1] / "docs" / "deploy.md").read_text()
    code = re.search(r"```python\n(.*?)```", page, re.S).group(1)
    robot = MujocoRobot.from_contract(load_contract(quad_export[0]))

    def set_targets(targets):  # a real robot moves on its own; the sim moves one period per write
        robot.write_joint_targets(targets)
        robot.advance(0.02)

    state = robot.read_state
    names = {
        "my_driver": SimpleNamespace(
            joints=lambda: (state().joint_pos_rad, state().joint_vel_rad_s),
            stamp=lambda: state().stamp_s,
            set_position_targets=set_targets,
        ),
        "my_state_estimator": SimpleNamespace(base_velocity=lambda: state().base_lin_vel_b_mps),
        "my_imu": SimpleNamespace(gravity_in_base=lambda: state().projected_gravity_b),
        "my_gripper": SimpleNamespace(open=robot.command_release),
        "my_kinematics": SimpleNamespace(held_ball=lambda: (state().ball_pos_c_m, state().ball_vel_c_mps)),
    }
    monkeypatch.chdir(tmp_path)
    (tmp_path / "export").symlink_to(quad_export[0])
    scope = dict(names)
    exec(compile(code, "docs/deploy.md", "exec"), scope)
    assert scope["controller"].faults == [] and scope["stats"].ticks == 150
    assert robot.released and not robot.fallen()
    # The throw flew: the ball is on the ground (rolling) more than 3 m ahead.
    assert robot.ball_pos_w[0] > 3.0 and robot.ball_pos_w[2] < robot.ball_radius_m + 0.01


def test_onnx_wrapper_calls_either_rsl_rl_signature():
    # rsl-rl-lib <= 5.5.1: as_onnx(verbose) (required); 5.5.2: as_onnx() (the installed one is
    # exercised by every export above).
    class Before:
        def as_onnx(self, verbose):
            return ("before", verbose)

    class After:
        def as_onnx(self):
            return "after"

    assert _onnx_wrapper(Before()) == ("before", False)
    assert _onnx_wrapper(After()) == "after"


# --- a runtime that cannot fail open ------------------------------------------------------------


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("home_joint_pos_rad", "nan0", "home_joint_pos_rad must be finite"),
        ("home_joint_pos_rad", "far0", "home_joint_pos_rad of LF_HAA .* outside its range"),
        ("timing.release_threshold", float("nan"), "release_threshold must be finite"),
        ("timing.release_threshold", "high", "release_threshold must be a number"),
        ("timing.control_dt_s", 0.0, "control_dt_s must be > 0"),
        ("timing.control_dt_s", 0.001, "control_dt_s must be >= 0.002"),
        ("kp_nm_per_rad", "neg0", "kp_nm_per_rad must be > 0"),
        ("privileged_noise_blend", 1.5, "privileged_noise_blend must be <= 1"),
        ("displacement_samples_m", [float("inf")], "displacement_samples_m must be finite"),
        ("joint_pos_limits_rad", "flip0", "every low must be < its high"),
        ("dc_motors", "speed0", "no_load_speed_rad_s must be > 0"),
    ],
)
def test_a_contract_with_a_bad_number_is_refused_at_load(quad_export, tmp_path, key, value, match):
    data = json.loads((quad_export[0] / "metadata.json").read_text())
    if value == "nan0":
        data[key][0] = float("nan")
    elif value == "far0":
        data[key][0] = 10.0
    elif value == "neg0":
        data[key][0] = -1.0
    elif value == "flip0":
        data[key][0] = data[key][0][::-1]
    elif value == "speed0":
        data[key]["LF_HAA"]["no_load_speed_rad_s"] = 0.0
    elif key.startswith("timing."):
        data["timing"][key.removeprefix("timing.")] = value
    else:
        data[key] = value
    (tmp_path / "metadata.json").write_text(json.dumps(data))  # NaN and Infinity as JSON allows
    with pytest.raises(ValueError, match=match):
        load_contract(tmp_path)


def test_an_onnx_file_of_another_robot_is_refused(quad_export, tmp_path):
    import shutil

    export_policy("humanoid-distance-4m", tmp_path / "humanoid")
    mixed = tmp_path / "mixed"
    shutil.copytree(quad_export[0], mixed)
    shutil.copyfile(tmp_path / "humanoid" / "policy.onnx", mixed / "policy.onnx")
    with pytest.raises(ValueError, match="is not the ONNX file its metadata describes"):
        load_exported(mixed)
    # With its hash written in as well (a hand-edited export), the graph's own sizes still refuse it.
    meta = json.loads((mixed / "metadata.json").read_text())
    meta["onnx_sha256"] = json.loads((tmp_path / "humanoid" / "metadata.json").read_text())["onnx_sha256"]
    (mixed / "metadata.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="belongs to another policy"):
        load_exported(mixed)


def test_the_trajectory_player_holds_on_a_malformed_reading(quad_export):
    from throwlab.deploy.runtime import TrajectoryPlayer

    contract = load_contract(quad_export[0])
    home = np.asarray(contract.home_joint_pos_rad)
    player = TrajectoryPlayer(contract, np.tile(home, (10, 1)), release_tick=5)
    robot = _Faulty(MujocoRobot.from_contract(contract))
    run_loop(robot, player, ticks=2, realtime=False)
    robot.alter = lambda s: dataclasses.replace(s, stamp_s="soon")
    run_loop(robot, player, ticks=2, realtime=False)  # raised out of run_loop before
    assert [f.kind for f in player.faults] == ["runtime_error"] and player.monitor.holding
    for targets in robot.written[2:]:
        np.testing.assert_array_equal(targets, home)
    player2 = TrajectoryPlayer(contract, np.tile(home, (10, 1)), release_tick=5)
    robot2 = _Faulty(robot.robot)
    robot2.read_state = lambda: {"joint_pos_rad": home}
    run_loop(robot2, player2, ticks=1, realtime=False)
    assert [f.kind for f in player2.faults] == ["runtime_error"]


def test_implausible_readings_hold_the_pose(quad_controller):
    for alter in (
        lambda s: dataclasses.replace(s, joint_vel_rad_s=np.full_like(s.joint_vel_rad_s, 1e6)),
        lambda s: dataclasses.replace(s, base_lin_vel_b_mps=np.array([50.0, 0.0, 0.0])),
        lambda s: dataclasses.replace(s, stamp_s=s.stamp_s + 5.0),
    ):
        robot = _start(quad_controller)
        robot.alter = alter
        run_loop(robot, quad_controller, ticks=1, realtime=False)
        assert quad_controller.faults[-1].kind == "implausible_state"
        _assert_holds_home(quad_controller, robot, ticks=5)


def test_a_slow_driver_is_an_overrun_that_holds(quad_export):
    import time

    controller = load_exported(quad_export[0])
    robot = _Faulty(MujocoRobot.from_contract(controller.contract))
    controller.reset((0.0, 0.0, 4.0))
    slow = robot.read_state

    def read_state():
        time.sleep(0.1)  # 100 ms: the "50 Hz" loop would run at 10 Hz
        return slow()

    robot.read_state = read_state
    run_loop(robot, controller, ticks=3, realtime=True)
    assert [f.kind for f in controller.faults] == ["overrun"] and controller.holding
    np.testing.assert_array_equal(robot.written[-1], controller.contract.home_joint_pos_rad)


def test_whatever_the_readings_the_targets_are_finite_and_inside_the_limits(quad_export):
    """Property: arbitrary readings and policy outputs never produce a non-finite or out-of-range
    target, and every fault holds the home pose."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    contract = load_contract(quad_export[0])
    n, a = len(contract.joint_names), contract.num_actions
    limits = np.asarray(contract.joint_pos_limits_rad)
    home = np.asarray(contract.home_joint_pos_rad)
    value = st.one_of(
        st.floats(allow_nan=True, allow_infinity=True, width=64),
        st.floats(min_value=-5, max_value=5),
    )

    def vec(k):
        return st.one_of(st.lists(value, min_size=k, max_size=k).map(np.array), st.lists(value, max_size=4))

    reading = st.one_of(
        st.none(),
        st.builds(
            RobotState,
            joint_pos_rad=vec(n),
            joint_vel_rad_s=vec(n),
            base_lin_vel_b_mps=vec(3),
            projected_gravity_b=vec(3),
            stamp_s=st.one_of(st.floats(allow_nan=True), st.text(max_size=2)),
        ),
        st.dictionaries(st.text(max_size=3), value, max_size=2),
    )
    actions = st.lists(value, min_size=a, max_size=a).map(np.array)

    @settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(st.lists(st.tuples(reading, actions), min_size=1, max_size=12))
    def run(ticks):
        outputs = iter([act for _, act in ticks])
        controller = ThrowController(contract, lambda obs: next(outputs))
        controller.reset((0.0, 0.0, 4.0))
        for state, _ in ticks:
            out = controller.tick(state)
            t = out.joint_targets_rad
            assert t.shape == (n,) and np.isfinite(t).all()
            assert (t >= limits[:, 0] - 1e-12).all() and (t <= limits[:, 1] + 1e-12).all()
            if controller.faults:
                assert out.holding and controller.holding
                np.testing.assert_array_equal(t, home)

    run()


_TORCH_FREE_SCRIPT = r"""
import sys

import numpy as np

BLOCKED = ("torch", "tensordict", "rsl_rl", "mujoco", "warp", "mujoco_warp", "matplotlib", "optuna")


class Block:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in BLOCKED:
            raise ImportError(f"{name} is not installed here")


sys.meta_path.insert(0, Block())
import throwlab.deploy as d

controller = d.load_exported(sys.argv[1])
c = controller.contract
home = np.asarray(c.home_joint_pos_rad)


class Robot:  # a robot holding still at home, level, the ball held still in its hand
    def __init__(self):
        self.t, self.targets, self.released = 0.0, [], False

    def read_state(self):
        self.t += 0.02
        zero = np.zeros(len(home))
        ball = {"ball_pos_c_m": np.array([0.3, 0.0, 0.9]), "ball_vel_c_mps": np.zeros(3)}
        return d.RobotState(home.copy(), zero, np.zeros(3), np.array([0.0, 0.0, -1.0]), self.t, **ball)

    def write_joint_targets(self, targets_rad):
        self.targets.append(np.array(targets_rad))

    def command_release(self):
        self.released = True


robot = Robot()
controller.reset((0.0, 0.0, 4.0))
log_path = sys.argv[2]
with d.FlightRecorder(log_path, c) as recorder:
    recorder.start_throw(controller, (0.0, 0.0, 4.0), 0.0)
    d.run_loop(robot, controller, ticks=10, realtime=False, recorder=recorder)
assert [t["tick"] for t in d.read_flight_log(log_path).ticks] == list(range(10))
limits = np.asarray(c.joint_pos_limits_rad)
written = np.stack(robot.targets)
assert len(written) == 10 and np.isfinite(written).all()
assert (written >= limits[:, 0] - 1e-9).all() and (written <= limits[:, 1] + 1e-9).all()
assert not controller.holding, controller.faults
leaked = sorted(m for m in sys.modules if m.split(".")[0] in BLOCKED)
assert not leaked, leaked
print("ok", len(written), "ticks")
"""


def test_the_deploy_runtime_runs_an_export_without_torch_or_mujoco(quad_export, tmp_path):
    """`import throwlab.deploy` and a real 10-tick throw loop on an export, its flight log written
    and read back, in a process where torch, mujoco, rsl_rl, warp, matplotlib and optuna cannot be
    imported (a robot's computer)."""
    out, _ = quad_export
    script = tmp_path / "deploy_without_torch.py"
    script.write_text(_TORCH_FREE_SCRIPT)
    log = tmp_path / "flight.mcap"
    run = subprocess.run([sys.executable, str(script), str(out), str(log)], capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr[-2000:]
    assert run.stdout.strip() == "ok 10 ticks"


def test_a_reading_older_than_the_policy_was_trained_for_holds_the_pose(quad_export, tmp_path):
    """The contract records the sensor latency the policy was trained for; a robot whose readings
    are older (their age reported) holds the home pose, one within it throws."""
    import shutil

    from throwlab.tasks.throw.cfg import RobotVariationCfg

    assert load_contract(quad_export[0]).max_sensor_latency_s == 0.0  # trained on exact readings
    late = RobotVariationCfg(obs_latency_s=(0.02, 0.02))
    controller = load_exported(quad_export[0])
    robot = MujocoRobot.from_contract(controller.contract, variation=late)
    controller.reset((0.0, 0.0, 4.0))
    run_loop(robot, controller, ticks=3)
    assert [f.kind for f in controller.faults] == ["late_state"] and controller.holding
    assert "20 ms old" in controller.faults[0].message

    told = tmp_path / "told"
    shutil.copytree(quad_export[0], told)
    meta = json.loads((told / "metadata.json").read_text())
    meta["max_sensor_latency_s"] = 0.02
    (told / "metadata.json").write_text(json.dumps(meta))
    controller = load_exported(told)
    robot = MujocoRobot.from_contract(controller.contract, variation=late)
    controller.reset((0.0, 0.0, 4.0))
    run_loop(robot, controller, ticks=10)
    assert controller.faults == [] and not controller.holding


def test_a_robust_policys_export_records_its_latencies(tmp_path):
    from throwlab.tasks.throw.cfg import RobotVariationCfg

    policy = load_policy("humanoid-general-1to5m")
    variation = RobotVariationCfg(obs_latency_s=(0.0, 0.04), action_latency_s=(0.0, 0.021))
    robust = dataclasses.replace(policy, env_cfg=dataclasses.replace(policy.env_cfg, robot_variation=variation))
    export_policy(robust, tmp_path / "export")
    contract = load_contract(tmp_path / "export")
    assert contract.max_sensor_latency_s == pytest.approx(0.04)
    assert contract.max_actuation_latency_s == pytest.approx(0.02)  # as the env draws it: whole 5 ms steps


def test_a_policy_that_observes_its_latencies_is_told_the_robots(tmp_path, quad_export):
    """A policy trained over 0-20 ms of sensor and actuation latency that observes them: the
    runtime observes each reading's age (10 ms on this robot) and the actuation latency it is given
    (15 ms), the sensor latency it is given where a driver reports no age; a latency beyond the
    trained ones or not a number is refused in one line, and a policy that does not observe them
    takes any."""
    from throwlab.tasks.throw.cfg import RobotVariationCfg

    trained = RobotVariationCfg(obs_latency_s=(0.0, 0.02), action_latency_s=(0.0, 0.02))
    cfg = ThrowEnvCfg(num_envs=2, seed=8, robot_variation=trained, observe_latency=True)
    _, contract = _export_untrained(cfg, tmp_path / "observes", torch_seed=3)
    assert contract.observes_latency and contract.max_actuation_latency_s == pytest.approx(0.02)
    term = contract.term("latency")
    robot = MujocoRobot.from_contract(
        contract, variation=RobotVariationCfg(obs_latency_s=(0.01, 0.01), action_latency_s=(0.015, 0.015))
    )
    assert robot.actuation_latency_s == pytest.approx(0.015)
    actions = np.zeros((6, contract.num_actions))
    actions[:, -1] = -1.0
    controller = ThrowController(contract, _Scripted(actions), actuation_latency_s=robot.actuation_latency_s)
    controller.reset((0.5, 0.0, 4.0))
    for _ in range(6):
        controller.tick(robot.read_state())
        robot.advance(contract.control_dt_s)
    assert controller.faults == []
    np.testing.assert_allclose(controller.last_obs[term.start : term.stop], [0.01, 0.015], atol=1e-6)
    told = ThrowController(contract, _Scripted(actions), sensor_latency_s=0.005)
    told.reset((0.5, 0.0, 4.0))
    told.tick(dataclasses.replace(robot.read_state(), age_s=None))
    np.testing.assert_allclose(told.last_obs[term.start : term.stop], [0.005, 0.0], atol=1e-6)
    for kw, match in (
        ({"actuation_latency_s": 0.03}, "trained for actuation latencies of 0-0.02 s"),
        ({"sensor_latency_s": 0.025}, "trained for sensor latencies of 0-0.02 s"),
        ({"actuation_latency_s": float("nan")}, "finite latency"),
        ({"sensor_latency_s": "soon"}, "finite latency"),
    ):
        with pytest.raises(ValueError, match=match):
            ThrowController(contract, _Scripted(actions), **kw)
    other = load_contract(quad_export[0])
    assert not other.observes_latency
    assert ThrowController(other, _Scripted(actions), actuation_latency_s=0.03).actuation_latency_s == 0.03


@pytest.mark.parametrize("stop", [RuntimeError("recorder died"), KeyboardInterrupt()])
def test_a_loop_left_early_leaves_the_robot_holding_home(quad_export, stop):
    """on_tick raising, or Ctrl-C mid-throw: the last target written is the home pose (not the
    policy's last), the fault is recorded, and the exception still reaches the caller."""
    out = quad_export[0]
    controller = load_exported(out)
    robot = MujocoRobot.from_contract(controller.contract)
    written = []
    real_write = robot.write_joint_targets

    def write(targets):
        written.append(np.array(targets))
        real_write(targets)

    robot.write_joint_targets = write
    controller.reset((0.0, 0.0, 4.0))

    def on_tick(tick, output):
        if tick == 12:
            raise stop

    with pytest.raises(type(stop)):
        run_loop(robot, controller, ticks=40, on_tick=on_tick)
    assert not np.allclose(written[-2], controller.home)  # the policy was moving the robot
    np.testing.assert_array_equal(written[-1], controller.home)
    assert controller.holding
    assert controller.faults[-1].kind == ("interrupted" if isinstance(stop, KeyboardInterrupt) else "runtime_error")


def test_the_release_hold_is_the_actuation_latency_in_whole_control_steps_rounded_up():
    """throwlab.latency.release_hold_steps, the one rule env (torch, per env) and runtime (a float)
    share: ⌈l / 20 ms⌉, a whole number of periods up to float rounding staying that number."""
    from throwlab.latency import release_hold_steps

    latency_s = [0.0, 0.005, 0.02, 0.025, 0.04, 0.06, 0.0601]
    expected = [0, 1, 1, 2, 2, 3, 4]  # 0.06 / 0.02 is 2.9999999999999996 in floats
    assert [int(release_hold_steps(x, 0.02)) for x in latency_s] == expected
    assert release_hold_steps(torch.tensor(latency_s, dtype=torch.float64), 0.02).long().tolist() == expected
    assert release_hold_steps(np.array(latency_s), 0.02).astype(int).tolist() == expected


def test_latency_compensation_extrapolates_the_readings_and_holds_the_release_alike_in_env_and_runtime(tmp_path):
    """A policy trained with latency compensation, on a robot with 10 ms of sensor and 20 ms of
    actuation latency: the env's measured terms are x + 1.5 (x − x₋) of the uncompensated env's
    (a / Δ = (10 + 20) / 20 ms), the rest (the privileged displacement E among them) unchanged;
    the ball leaves one tick later (⌈20 / 20⌉); and the deploy runtime on the same robot observes
    the same vectors tick by tick (but E, a sample there), sends the release command that tick late
    and counts the ball released when the env does."""
    from throwlab.obs_terms import EXTRAPOLATED_TERMS
    from throwlab.tasks.throw.cfg import RobotVariationCfg

    late = RobotVariationCfg(obs_latency_s=(0.01, 0.01), action_latency_s=(0.02, 0.02))
    cfg = ThrowEnvCfg(
        **GENERAL_ONE_ENV,
        observe_displacement=True,
        observe_release_guidance=True,
        robot_variation=late,
        compensate_latency=True,
    )
    env, contract = _export_untrained(cfg, tmp_path, torch_seed=2)
    plain = ThrowEnv(dataclasses.replace(cfg, compensate_latency=False))
    assert contract.compensates_latency
    measured = np.array(
        [t.name in EXTRAPOLATED_TERMS for t in contract.observation_terms for _ in range(t.start, t.stop)]
    )
    assert measured.sum() == 3 + 2 * len(contract.joint_names) + 3  # IMU velocity, joints, the guidance
    keep = np.ones(contract.observation_dim, dtype=bool)
    keep[contract.term("displacement_if_released").start] = False
    gen = np.random.default_rng(3)
    actions = gen.normal(0.0, 0.8, (20, contract.num_actions)).astype(np.float32).astype(np.float64)
    actions[:, -1] = -1.0
    actions[15, -1] = 2.0  # release commanded at tick 15: the ball leaves at 15 + 5 + 1
    robot = MujocoRobot.from_contract(contract, variation=late)
    controller = ThrowController(contract, _Scripted(actions), actuation_latency_s=robot.actuation_latency_s)
    assert controller.release_hold_ticks == 1
    obs, plain_obs = env.reset(), plain.reset()
    controller.reset(tuple(env.state.command[0].tolist()))
    previous = None
    sent = []
    for k in range(20):
        out_k = controller.tick(robot.read_state())
        np.testing.assert_allclose(controller.last_obs[keep], obs["policy"][0].numpy()[keep], atol=1e-4)
        x = plain_obs["policy"][0].numpy()
        expected = x if previous is None else np.where(measured, x + 1.5 * (x - previous), x)
        np.testing.assert_allclose(obs["policy"][0].numpy(), expected, atol=1e-4)
        previous = x
        sent.append(out_k.release)
        robot.write_joint_targets(out_k.joint_targets_rad)
        if out_k.release:
            robot.command_release()
        robot.advance(contract.control_dt_s)
        action = torch.as_tensor(actions[k], dtype=torch.float32)[None]
        obs, plain_obs = env.step(action)[0], plain.step(action)[0]
    assert np.abs(obs["policy"][0].numpy() - plain_obs["policy"][0].numpy()).max() > 0.1  # not a no-op
    assert sent.index(True) == 16 and sum(sent) == 1  # the gripper's command, one tick after the policy's
    assert not bool(env.state.released[0]) and not bool(plain.state.released[0])
    for _ in range(2):
        env.step(torch.as_tensor(actions[-1], dtype=torch.float32)[None])
        plain.step(torch.as_tensor(actions[-1], dtype=torch.float32)[None])
    # The plain env's ball left at step 20 (15 + 5), the compensating one's at 21, as the runtime's.
    assert int(plain.state.release_step[0]) == 20 and int(env.state.release_step[0]) == 21
    assert controller.release_cmd_tick == 15
    for _ in range(2):
        controller.tick(robot.read_state())
        robot.advance(contract.control_dt_s)
    assert controller.release_tick == 21 and robot.released


def test_the_joint_history_is_the_joints_as_observed_at_the_previous_ticks_alike_in_env_and_runtime(tmp_path):
    """A policy that observes its joint history, with 10 ms of sensor and 20 ms of actuation
    latency compensated: at every tick the env's ``joint_history`` is the ``joint_pos_rel`` and
    ``joint_vel`` entries of its observations of the 3 previous ticks, newest first (the current
    ones repeated before there are 3), as observed (late and extrapolated); the deploy runtime on
    the same robot observes the same vectors tick by tick; and computing the env's observations
    twice in a step (Gymnasium's final observations) shifts the history once."""
    from throwlab.obs_terms import JOINT_HISTORY_STEPS
    from throwlab.tasks.throw.cfg import RobotVariationCfg

    late = RobotVariationCfg(obs_latency_s=(0.01, 0.01), action_latency_s=(0.02, 0.02))
    cfg = ThrowEnvCfg(
        **GENERAL_ONE_ENV,
        observe_displacement=False,  # the runtime draws it: a sample, not a reading
        robot_variation=late,
        compensate_latency=True,
        observe_joint_history=True,
    )
    env, contract = _export_untrained(cfg, tmp_path, torch_seed=2)
    twice = ThrowEnv(cfg)  # computes its observations twice a step, as where it reports final observations
    pos, vel, hist = (contract.term(n) for n in ("joint_pos_rel", "joint_vel", "joint_history"))
    j = len(contract.joint_names)
    assert JOINT_HISTORY_STEPS == 3 and hist.stop - hist.start == 3 * 2 * j and hist.scale == 1.0
    gen = np.random.default_rng(4)
    actions = gen.normal(0.0, 0.8, (12, contract.num_actions)).astype(np.float32).astype(np.float64)
    actions[:, -1] = -1.0
    robot = MujocoRobot.from_contract(contract, variation=late)
    controller = ThrowController(contract, _Scripted(actions), actuation_latency_s=robot.actuation_latency_s)
    obs, obs_twice = env.reset(), twice.reset()
    controller.reset(tuple(env.state.command[0].tolist()))
    seen = []  # the joint entries observed at each tick
    for k in range(12):
        out_k = controller.tick(robot.read_state())
        o = obs["policy"][0].numpy()
        np.testing.assert_allclose(controller.last_obs, o, atol=1e-4)
        np.testing.assert_array_equal(obs_twice["policy"][0].numpy(), o)
        seen.append(np.concatenate((o[pos.start : pos.stop], o[vel.start : vel.stop])))
        earlier = [seen[max(k - b, 0)] for b in (1, 2, 3)]
        np.testing.assert_array_equal(o[hist.start : hist.stop], np.concatenate(earlier))
        robot.write_joint_targets(out_k.joint_targets_rad)
        robot.advance(contract.control_dt_s)
        action = torch.as_tensor(actions[k], dtype=torch.float32)[None]
        obs, obs_twice = env.step(action)[0], twice.step(action)[0]
        twice._compute_observations()
    assert np.abs(seen[-1] - seen[-4]).max() > 0.1  # the joints moved: the history is not constant


def test_the_runtime_compensation_bounds_close_stamps_and_sends_a_held_release_after_a_stale_tick(quad_export):
    """Compensating with 20 ms of actuation latency: a reading stamped 1 ms after the previous is
    extrapolated over half a period (a / Δ = 20 / 10 ms), not 1 ms (20×); and the release held one
    tick, when that tick's reading is stale, goes to the robot at the next tick, once."""
    contract = dataclasses.replace(load_contract(quad_export[0]), compensates_latency=True)
    actions = np.zeros((30, contract.num_actions))
    actions[:, -1] = -1.0
    actions[16, -1] = 2.0  # after the 0.3 s before which a release is ignored
    controller = ThrowController(contract, _Scripted(actions), actuation_latency_s=0.02)
    base = MujocoRobot.from_contract(contract).read_state()
    q = np.asarray(base.joint_pos_rad)
    cols = slice(contract.term("joint_pos_rel").start, contract.term("joint_pos_rel").stop)
    controller.reset((0.5, 0.0, 4.0))
    controller.tick(dataclasses.replace(base, stamp_s=0.0, age_s=0.0))
    first = controller.last_obs[cols].copy()
    controller.tick(dataclasses.replace(base, joint_pos_rad=q + 0.01, stamp_s=0.001, age_s=0.0))
    np.testing.assert_allclose(controller.last_obs[cols] - first, 0.01 + 2.0 * 0.01, atol=1e-6)
    sent = []
    for k in range(2, 22):
        stale = k == 17  # the tick the held release is due
        stamp = 0.02 * (k - 1) if stale else 0.02 * k
        out = controller.tick(dataclasses.replace(base, joint_pos_rad=q + 0.01, stamp_s=stamp, age_s=0.0))
        sent.append(out.release)
    assert controller.release_cmd_tick == 16 and controller.faults == []
    assert [k for k, s in zip(range(2, 22), sent, strict=True) if s] == [18]
