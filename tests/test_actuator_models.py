"""Actuator models as a recorded choice: every run, policy file and export names its model, and
running a policy on another model than it was trained with is refused unless explicitly allowed."""

import json

import pytest
import torch

from throwlab.cli import main
from throwlab.deploy import load_exported, run_loop
from throwlab.deploy.contract import load_contract
from throwlab.export import export_policy
from throwlab.policies import load_policy, on_actuator_model
from throwlab.presets import make_preset
from throwlab.reproduce import recorded_actuator_model
from throwlab.robots.specs import get_robot_spec
from throwlab.sim import make_simulator
from throwlab.sim2sim.mujoco_robot import MujocoRobot
from throwlab.tasks.throw import ThrowEnv, ThrowEnvCfg


def test_configs_record_the_resolved_actuator_model():
    assert ThrowEnvCfg().to_dict()["actuator_model"] == "paper"
    assert ThrowEnvCfg(actuator_model="gen3-rated").to_dict()["actuator_model"] == "gen3-rated"
    assert make_preset("quadruped_arm-general-full", actuator_model="gen3-rated").to_dict()["env"][
        "actuator_model"
    ] == ("gen3-rated")
    assert ThrowEnvCfg.from_dict(ThrowEnvCfg(actuator_model="gen3-rated").to_dict()).actuator_model == "gen3-rated"
    with pytest.raises(ValueError, match="unknown actuator model 'gen3-rated' for humanoid"):
        ThrowEnvCfg(robot="humanoid", actuator_model="gen3-rated")


def test_files_from_before_models_were_recorded():
    old_humanoid = ThrowEnvCfg(robot="humanoid").to_dict()
    del old_humanoid["actuator_model"]
    # The humanoid's drives never changed: such a file is the paper model.
    assert ThrowEnvCfg.from_dict(old_humanoid).resolved_actuator_model == "paper"
    old_quadruped = ThrowEnvCfg().to_dict()
    del old_quadruped["actuator_model"]
    # The quadruped's arm then was the retired 10 / 12 rad/s one: refused, never silently 'paper'.
    with pytest.raises(ValueError, match="retired 10 / 12 rad/s Kinova arm"):
        ThrowEnvCfg.from_dict(old_quadruped)
    assert recorded_actuator_model({"mean": {"mean_throw_error_m": 1.0}}, "quadruped_arm") is None
    assert recorded_actuator_model({"mean": {"actuator_model": "paper"}}, "quadruped_arm") == "paper"
    assert recorded_actuator_model({"env": {"robot": "humanoid"}}, "humanoid") == "paper"


def test_env_refuses_a_simulator_of_another_model():
    cfg = ThrowEnvCfg(num_envs=2)
    sim = make_simulator("mujoco_cpu", get_robot_spec("quadruped_arm", "gen3-rated"), 2, num_threads=1)
    with pytest.raises(ValueError, match="made for the actuator model 'paper' but would run on 'gen3-rated'"):
        ThrowEnv(cfg, sim=sim)
    env = ThrowEnv(ThrowEnvCfg(num_envs=2, actuator_model="gen3-rated"), sim=sim)
    assert env.robot.actuator_model == "gen3-rated"


def test_the_two_quadruped_models_are_different_robots():
    """Same targets, same actions: the torque-limited arm moves the hand far faster than the rated one."""
    speeds = {}
    for model in ("paper", "gen3-rated"):
        env = ThrowEnv(ThrowEnvCfg(num_envs=4, seed=1, actuator_model=model))
        env.reset()
        column = list(env.action_joint_names).index("joint_2")
        action = torch.zeros(4, env.num_actions)
        action[:, column] = 3.0  # swing the shoulder by +1.5 rad
        top = 0.0
        for _ in range(15):
            env.step(action)
            top = max(top, float(env.sim.state.joint_vel[:, env.action_joint_ids[column]].abs().max()))
        speeds[model] = top
    # Past its 80 deg/s (1.40 rad/s) no-load speed the rated motor only brakes; gravity can carry the
    # arm a little beyond it, never past the corner 2 · 1.40 rad/s where braking reaches its limit.
    assert speeds["gen3-rated"] < 2 * 1.3963
    assert speeds["paper"] > 2 * speeds["gen3-rated"]


def test_policy_on_another_model_needs_the_override(capsys):
    policy = load_policy("quadruped_arm-distance-4m")
    assert policy.env_cfg.resolved_actuator_model == "paper"
    assert on_actuator_model(policy, None) is policy and on_actuator_model(policy, "paper") is policy
    with pytest.raises(ValueError, match="--allow-actuator-mismatch"):
        on_actuator_model(policy, "gen3-rated")
    moved = on_actuator_model(policy, "gen3-rated", allow_mismatch=True)
    assert moved.env_cfg.actuator_model == "gen3-rated" and moved.meta["trained_actuator_model"] == "paper"
    assert "warning:" in capsys.readouterr().err
    # The CLI: a one-line error without the flag, an evaluation on the other model with it.
    args = ["eval", "--policy", "quadruped_arm-distance-4m", "--episodes", "2", "--actions", "mean"]
    assert main([*args, "--actuator-model", "gen3-rated"]) == 2
    assert "--allow-actuator-mismatch" in capsys.readouterr().err
    assert main([*args, "--actuator-model", "gen3-rated", "--allow-actuator-mismatch"]) == 0
    assert "actuators gen3-rated" in capsys.readouterr().out


def test_export_records_the_model_and_deploy_refuses_another(tmp_path):
    export_policy("quadruped_arm-distance-4m", tmp_path)
    contract = load_contract(tmp_path)
    meta = json.loads((tmp_path / "metadata.json").read_text())
    assert contract.actuator_model == meta["actuator_model"] == "paper"
    # The paper arm is torque-limited: JSON null for "no speed cap"; the legs keep their DC motor line.
    assert meta["dc_motors"]["joint_2"] == {
        "stall_torque_nm": 39.0,
        "continuous_torque_nm": 39.0,
        "no_load_speed_rad_s": None,
    }
    assert meta["dc_motors"]["LF_KFE"]["no_load_speed_rad_s"] == 7.5
    with pytest.raises(ValueError, match="made for the actuator model 'paper' but would run on 'gen3-rated'"):
        MujocoRobot.from_contract(contract, actuator_model="gen3-rated")
    # Its home targets: the pose's own angles (a policy file from before they were recorded); the
    # simulated robot is built with the same, an export without the key reads so, a wrong value is refused.
    assert contract.home_targets == meta["home_targets"] == "pose"
    assert MujocoRobot.from_contract(contract).spec.home_targets == "pose"
    from throwlab.deploy.contract import PolicyContract

    assert PolicyContract.from_dict({k: v for k, v in meta.items() if k != "home_targets"}).home_targets == "pose"
    with pytest.raises(ValueError, match="metadata home_targets must be one of pose, standing, got 'crouch'"):
        PolicyContract.from_dict({**meta, "home_targets": "crouch"})
    # A robot that declares another model is refused by the loop before any target is written.
    controller = load_exported(tmp_path)
    robot = MujocoRobot("quadruped_arm", actuator_model="gen3-rated")
    before = robot.sim.state.joint_pos.clone()
    with pytest.raises(ValueError, match="another actuator model|would run on 'gen3-rated'"):
        run_loop(robot, controller, ticks=3, realtime=False)
    assert torch.equal(robot.sim.state.joint_pos, before)
    stats = run_loop(robot, controller, ticks=3, realtime=False, allow_actuator_mismatch=True)
    assert stats.ticks == 3
    # An export from before models were recorded lacks the key: a one-line error.
    del meta["actuator_model"]
    (tmp_path / "metadata.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match="metadata lacks actuator_model"):
        load_contract(tmp_path)


def test_reproduce_retires_results_of_another_actuator_model_or_other_home_targets(tmp_path):
    from throwlab.reproduce.pipeline import retire_stale

    evals = tmp_path / "evals"
    evals.mkdir()
    old_quad = evals / "quadruped_arm-distance14-full-s0.json"
    old_quad.write_text(json.dumps({"mean": {"mean_throw_error_m": 9.2}}))  # before models were recorded
    pose_quad = evals / "quadruped_arm-distance25-full-s0.json"  # before home targets were recorded: pose
    pose_quad.write_text(json.dumps({"mean": {"mean_throw_error_m": 0.5, "actuator_model": "paper"}}))
    new_quad = evals / "quadruped_arm-distance3-full-s0.json"
    new_quad.write_text(
        json.dumps({"mean": {"mean_throw_error_m": 0.2, "actuator_model": "paper", "home_targets": "standing"}})
    )
    old_hum = evals / "humanoid-distance4-full-s0.json"
    old_hum.write_text(json.dumps({"mean": {"mean_throw_error_m": 0.2}}))
    run = tmp_path / "runs" / "quadruped_arm-distance14-full-s0"
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"env": {"robot": "quadruped_arm", "actuator_model": "gen3-rated"}}))
    # A job whose files are stale is not done (a sweep on Ray submits it again).
    from throwlab.reproduce.pipeline import job_done
    from throwlab.reproduce.plan import SCALES, TrainJob

    job = TrainJob("quadruped_arm-distance25-full-s0", "quadruped_arm-distance-full", 25.0, 0)
    fresh = TrainJob("quadruped_arm-distance3-full-s0", "quadruped_arm-distance-full", 3.0, 0)
    assert not job_done(job, SCALES["cpu"], tmp_path) and job_done(fresh, SCALES["cpu"], tmp_path)
    lines = []
    retire_stale([old_quad], run, "quadruped_arm", tmp_path, lines.append)  # the run's job
    for path, robot in ((pose_quad, "quadruped_arm"), (new_quad, "quadruped_arm"), (old_hum, "humanoid")):
        retire_stale([path], None, robot, tmp_path, lines.append)
    for retired in (old_quad, pose_quad):
        assert not retired.exists() and (evals / "stale" / retired.name).exists()
    assert not run.exists() and (tmp_path / "runs" / "stale" / run.name / "config.json").exists()
    assert new_quad.exists() and old_hum.exists()
    assert len(lines) == 3 and all("actuators 'paper', home targets 'standing'" in line for line in lines)


def test_reproduce_retires_results_trained_for_another_budget(tmp_path):
    from throwlab.reproduce.pipeline import job_done, retire_stale
    from throwlab.reproduce.plan import SCALES, TrainJob

    evals, model = tmp_path / "evals", {"actuator_model": "paper", "home_targets": "standing"}
    evals.mkdir()
    # The quadruped's 35 m job trains 500 iterations at the cpu scale; its 3 m job 200.
    long = TrainJob(
        "throwlab-quadruped_arm-distance35-full-s0", "quadruped_arm-distance-full", 35.0, 0, method="throwlab"
    )
    short = TrainJob(
        "throwlab-quadruped_arm-distance3-full-s0", "quadruped_arm-distance-full", 3.0, 0, method="throwlab"
    )
    for job in (long, short):
        (evals / f"{job.name}.json").write_text(json.dumps({"training": {"iterations": 200}, "mean": model}))
    run = tmp_path / "runs" / long.name
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps({"env": {"robot": "quadruped_arm", **model}, "max_iterations": 200}))
    assert not job_done(long, SCALES["cpu"], tmp_path) and job_done(short, SCALES["cpu"], tmp_path)
    lines = []
    retire_stale([evals / f"{long.name}.json"], run, "quadruped_arm", tmp_path, lines.append, 500)
    retire_stale([evals / f"{short.name}.json"], None, "quadruped_arm", tmp_path, lines.append, 200)
    assert (evals / "stale" / f"{long.name}.json").exists() and (tmp_path / "runs" / "stale" / long.name).is_dir()
    assert (evals / f"{short.name}.json").exists() and not run.exists()
    assert len(lines) == 2 and all("was trained 200 iterations, the job's budget is 500" in line for line in lines)


def test_reproduce_retires_results_trained_with_another_config_and_keeps_other_threads_or_physics(tmp_path):
    """A job's presets changed since its run (the humanoid's general range and KL, 2026-12-25): its
    evaluation, heat map and run are retired together; threads, the physics' device and prose are
    not what a run learns, and a config from before a field was added reads with its default."""
    import dataclasses

    from throwlab.reproduce.pipeline import job_done, retire_stale, training_record
    from throwlab.reproduce.plan import SCALES, TrainJob, job_cfg, learning_config

    scale, model = SCALES["cpu"], {"actuator_model": "paper", "home_targets": "pose"}  # the humanoid's
    evals = tmp_path / "evals"
    evals.mkdir()
    job = TrainJob("throwlab-humanoid-general-full-s0", "humanoid-general-full", None, 0, method="throwlab")
    cfg = job_cfg(job, scale)
    old = dataclasses.replace(
        cfg,
        ppo=dataclasses.replace(cfg.ppo, desired_kl=0.01),
        curriculum=dataclasses.replace(cfg.curriculum, start_range_m=(1.0, 3.0)),
    ).to_dict()
    other_machine = dataclasses.replace(
        cfg, env=dataclasses.replace(cfg.env, num_threads=1, sim_backend="mujoco_warp"), notes="other prose"
    ).to_dict()
    before_a_field = cfg.to_dict()
    del before_a_field["variation_ramp_iterations"]  # its default is what the job has
    paths = {"eval": evals / f"{job.name}.json", "heatmap": evals / f"heatmap-{job.name}.json"}
    paths["heatmap"].write_text(json.dumps({"mean_error_m": [[1.0]], **model}))  # records no config
    for recorded in (other_machine, before_a_field, None):
        training = {"iterations": 200} | ({"config": recorded} if recorded is not None else {})
        paths["eval"].write_text(json.dumps({"training": training, "mean": model}))
        assert job_done(job, scale, tmp_path)  # the job's (none recorded: taken as the job's)
    paths["eval"].write_text(json.dumps({"training": {"iterations": 200, "config": old}, "mean": model}))
    assert not job_done(job, scale, tmp_path)
    run = tmp_path / "runs" / job.name
    run.mkdir(parents=True)
    (run / "config.json").write_text(json.dumps(old))
    (run / "metrics.json").write_text(json.dumps({"iterations": 200, "env_steps": 2662400, "minutes": 14.4}))
    assert training_record(run)["config"] == json.loads(json.dumps(old))  # what an evaluation of it records
    lines = []
    retire_stale(list(paths.values()), run, "humanoid", tmp_path, lines.append, 200, learning_config(cfg))
    for path in paths.values():
        assert not path.exists() and (evals / "stale" / path.name).exists()
    assert not run.exists() and (tmp_path / "runs" / "stale" / run.name / "config.json").exists()
    assert len(lines) == 3
    assert all("was trained with another config than the job's (differs in curriculum, ppo)" in x for x in lines)


def test_the_report_lists_each_result_against_the_one_it_replaced(tmp_path):
    from throwlab.reproduce.report import _against_stale

    stale = tmp_path / "evals" / "stale"
    stale.mkdir(parents=True)
    old_eval = {"mean": {"mean_throw_error_m": 9.437, "mean_release_speed_mps": 5.58}}
    (stale / "quadruped_arm-distance14-full-s0.json").write_text(json.dumps(old_eval))
    (stale / "heatmap-quadruped_arm-general-full-s0.json").write_text(json.dumps({"mean_error_m": [[1.0]]}))
    (stale / "capacity-quadruped_arm-arm.json").write_text(
        json.dumps({"best_distance_m": 9.65, "speed_at_best_mps": 8.93})
    )
    evals = {
        "quadruped_arm-distance14-full-s0": {
            "mean": {"mean_throw_error_m": 1.655, "mean_release_speed_mps": 11.01, "actuator_model": "paper"}
        }
    }
    capacity = {("quadruped_arm", "arm"): {"best_distance_m": 36.68, "speed_at_best_mps": 18.53}}
    text = "\n".join(_against_stale(evals, capacity, tmp_path))
    assert (
        "| quadruped_arm-distance14-full-s0 | retired (10 / 12 rad/s arm) | 9.437 → **1.655** m | 5.6 → 11.0 m/s |"
        in text
    )
    assert "| capacity-quadruped_arm-arm (probe reach) | retired (10 / 12 rad/s arm) | 9.7 → **36.7** m |" in text
    assert "heatmap" not in text
    # A result retired by the pipeline records why, and the report says it.
    from throwlab.reproduce.pipeline import retire_stale

    evals_dir = tmp_path / "evals"
    over_budget = evals_dir / "quadruped_arm-distance35-full-s0.json"
    model = {"actuator_model": "paper", "home_targets": "standing"}
    over_budget.write_text(json.dumps({"training": {"iterations": 200}, "mean": model | old_eval["mean"]}))
    retire_stale([over_budget], None, "quadruped_arm", tmp_path, lambda _: None, 500)
    retired = json.loads((stale / over_budget.name).read_text())
    assert retired["retired_because"] == "was trained 200 iterations, the job's budget is 500"
    evals[over_budget.stem] = evals["quadruped_arm-distance14-full-s0"]
    text = "\n".join(_against_stale(evals, capacity, tmp_path))
    assert "| quadruped_arm-distance35-full-s0 | was trained 200 iterations, the job's budget is 500 | 9.437 →" in text
