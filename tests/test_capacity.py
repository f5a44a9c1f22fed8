"""The throwing-capacity probe: open-loop swings on real simulation, scored by their landing distance."""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch

from throwlab.capacity import CapacityCfg, _Swinger, probe
from throwlab.cli import main
from throwlab.robots.specs import get_robot_spec


def slower_arm(factor: float):
    """The quadruped's ``gen3-rated`` model (DC-motor arm) with its throwing arm's no-load speeds
    scaled by ``factor``."""
    spec = get_robot_spec("quadruped_arm", "gen3-rated")
    drives = {
        name: dataclasses.replace(
            d, motor=dataclasses.replace(d.motor, no_load_speed_rad_s=d.motor.no_load_speed_rad_s * factor)
        )
        if name in spec.throwing_arm_joints
        else d
        for name, d in spec.drives.items()
    }
    return dataclasses.replace(spec, drives=drives)


def test_probe_finds_a_throw_and_keeps_its_best_swing(tmp_path):
    result = probe(CapacityCfg(robot="quadruped_arm", samples=16, iterations=3))
    # A standing quadruped with its arm at rest throws nothing; a swing must send the ball metres.
    assert 1.0 < result.best_distance_m < 40.0 and result.speed_at_best_mps > 2.0
    assert result.max_speed_mps >= result.speed_at_best_mps
    assert result.best_per_iteration_m == sorted(result.best_per_iteration_m)  # elitism: never worse
    assert result.best_per_iteration_m[-1] == result.best_distance_m
    assert len(result.best_swing["joints"]) == 6 and len(result.best_swing["delay_s"]) == 6
    out = tmp_path / "cap.json"
    assert main(["capacity", "--robot", "humanoid", "--samples", "8", "--iterations", "1", "--out", str(out)]) == 0
    saved = json.loads(out.read_text())
    assert saved["robot"] == "humanoid" and saved["best_distance_m"] > 0.5
    assert saved["config"]["samples"] == 8 and saved["config"]["settle_s"] == 1.0


def test_the_same_swings_throw_shorter_with_slower_arm_motors():
    cfg = CapacityCfg(robot="quadruped_arm", actuator_model="gen3-rated", samples=16, iterations=1)
    p = torch.rand(16, 18, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    nominal, nominal_speed = _Swinger(cfg).score(p)
    slow, slow_speed = _Swinger(cfg, slower_arm(0.5)).score(p)
    # Swings that topple the robot score 0 (which ones do is chaotic): compare those that stand.
    both = (nominal > 0) & (slow > 0)
    assert both.sum() >= 4
    # The torque-speed line τ ≤ τs (1 − q̇/ω0): halving ω0 halves the torque left at any speed, so
    # the same swings move the ball slower on average and the best of them lands shorter.
    assert slow_speed[both].mean() < 0.85 * nominal_speed[both].mean()
    assert slow[both].max() < 0.85 * nominal[both].max()


def test_the_paper_arm_throws_far_faster_than_the_rated_gen3():
    p = torch.rand(16, 18, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    speed = {}
    for model in ("paper", "gen3-rated"):
        cfg = CapacityCfg(robot="quadruped_arm", actuator_model=model, samples=16, iterations=1)
        swinger = _Swinger(cfg)
        assert swinger.spec.actuator_model == model
        distance, speed[model] = swinger.score(p)
        assert (distance > 0).sum() >= 2  # (the fast arm topples the robot in most random swings)
    # No speed cap against a torque line that reaches zero at 1.40 / 1.22 rad/s: the same swings
    # move the ball at least twice as fast with the paper's torque-limited arm.
    assert speed["paper"].max() > 2 * speed["gen3-rated"].max()


def test_a_swing_that_ends_in_a_fall_scores_nothing():
    p = torch.rand(16, 9, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    until_swing_end = _Swinger(CapacityCfg(robot="humanoid", samples=16, settle_s=0.0)).score(p)[0]
    with_settle = _Swinger(CapacityCfg(robot="humanoid", samples=16, settle_s=1.0)).score(p)[0]
    # The same swings up to their end; the settle second only removes the ones that then fall.
    kept = with_settle > 0
    assert torch.equal(with_settle[kept], until_swing_end[kept])
    assert (until_swing_end > 0).sum() > kept.sum() >= 4


def test_bad_configs_are_rejected_in_one_line():
    with pytest.raises(ValueError, match="unknown robot"):
        CapacityCfg(robot="dog")
    with pytest.raises(ValueError, match="samples >= 8"):
        CapacityCfg(samples=2)
    with pytest.raises(ValueError, match="'arm' or 'full'"):
        CapacityCfg(joints="legs")
    with pytest.raises(ValueError, match="min_std <= init_std"):
        CapacityCfg(init_std=0.01)


def test_the_cli_options_have_the_config_defaults():
    # The CLI mirrors CapacityCfg (it stays import-light, without torch): the defaults must agree.
    from throwlab.cli import Capacity

    cfg = {f.name: f.default for f in dataclasses.fields(CapacityCfg)}
    cli = {f.name: f.default for f in dataclasses.fields(Capacity) if f.name in cfg}
    assert len(cli) == 9 and all(cli[name] == cfg[name] for name in cli)


def test_the_probe_swings_on_the_robot_it_is_given():
    from throwlab.tasks.throw.cfg import RobotVariationCfg

    slippery = RobotVariationCfg(friction_scale=(0.4, 0.4))
    cfg = CapacityCfg(robot="quadruped_arm", samples=16, iterations=1, robot_variation=slippery)
    swinger, model = _Swinger(cfg), _Swinger(dataclasses.replace(cfg, robot_variation=RobotVariationCfg()))
    m = model.sim.model
    floor = m.geom("floor").id
    for i in (0, 15):  # every swing's world has the floor at 0.4 × its friction
        assert swinger.sim.batch.get_model(i).geom_friction[floor, 0] == pytest.approx(0.4 * m.geom_friction[floor, 0])
    assert model.sim.batch.get_model(0).geom_friction[floor, 0] == m.geom_friction[floor, 0]
    # The same swings on the slippery floor: some that stand on the model's floor slip and fall.
    p = torch.rand(16, 18, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    on_model, on_ice = model.score(p)[0], swinger.score(p)[0]
    assert not torch.equal(on_model, on_ice)
    # The CLI takes the robot as `throwlab eval --perturb` does; what an open-loop swing cannot feel
    # is a one-line error.
    with pytest.raises(ValueError, match="open loop: obs_latency_s"):
        CapacityCfg(robot_variation=RobotVariationCfg(obs_latency_s=(0.02, 0.02)))
    assert main(["capacity", "--samples", "8", "--iterations", "1", "--perturb", "release_delay_s=0.12"]) == 2


def test_the_cli_probes_a_perturbed_robot(tmp_path, capsys):
    out = tmp_path / "cap.json"
    args = ["capacity", "--samples", "8", "--iterations", "1", "--perturb", "friction_scale=0.4", "--out", str(out)]
    assert main(args) == 0
    assert "(arm joints, paper actuators, friction_scale 0.4)" in capsys.readouterr().out
    assert json.loads(out.read_text())["config"]["robot_variation"]["friction_scale"] == [0.4, 0.4]


def test_a_robot_off_its_height_range_is_not_standing():
    """The env's fall test: a base outside the robot's height range is a fall even with only its
    feet (or nothing) touching the floor. A swing that launches the robot scores nothing."""
    p = torch.rand(16, 18, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    cfg = CapacityCfg(robot="quadruped_arm", samples=16, iterations=1)
    spec = get_robot_spec("quadruped_arm")
    assert (_Swinger(cfg, spec).score(p)[0] > 0).sum() >= 2
    # The standing quadruped's base is at 0.54 m: out of a (0.0, 0.3) m range from the start.
    low = dataclasses.replace(spec, base_height_range_m=(0.0, 0.3))
    assert (_Swinger(cfg, low).score(p)[0] == 0).all()
