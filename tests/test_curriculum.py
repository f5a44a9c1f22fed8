"""The adaptive curriculum's pure update rule at hand-computed points."""

import dataclasses
import math

import pytest

from throwlab import curriculum as cur


def step(state, cfg, acc, stab, it, total=1000):
    return cur.update(state, cfg, accuracy=acc, stability=stab, iteration=it, max_iterations=total)


def test_quadruped_distance_advances_body_and_wait_only_when_both_thresholds_met():
    cfg = cur.CurriculumCfg(kind="quadruped_distance", final_range_m=(4.0, 4.0))
    s = cur.initial_state(cfg)
    assert (s.body_action_scale, s.stability_wait_s) == (0.0, 0.0)
    s = step(s, cfg, 0.60, 0.30, 0)  # both met
    assert s.body_action_scale == pytest.approx(0.02) and s.stability_wait_s == pytest.approx(0.02) and s.advances == 1
    s = step(s, cfg, 0.50, 0.90, 1)  # accuracy below 0.51
    assert s.body_action_scale == pytest.approx(0.02) and s.advances == 1
    s = step(s, cfg, 0.90, 0.21, 2)  # stability below 0.22
    assert s.body_action_scale == pytest.approx(0.02)
    s = step(s, cfg, math.nan, 1.0, 3)  # no throw finished: no accuracy
    assert s.advances == 1
    for it in range(4, 200):
        s = step(s, cfg, 0.9, 0.9, it)
    # 50 advances of 2 % reach the full body; 100 advances of 0.02 s the 2 s wait; neither overshoots.
    assert s.body_action_scale == 1.0 and s.stability_wait_s == pytest.approx(2.0)
    assert cur.target_range_m(s, cfg) == (4.0, 4.0)


def test_arm_only_quadruped_keeps_body_scale_zero():
    cfg = cur.CurriculumCfg(kind="quadruped_distance", final_range_m=(4.0, 4.0), ramp_body_scale=False)
    s = cur.initial_state(cfg)
    for it in range(300):
        s = step(s, cfg, 1.0, 1.0, it, total=300)
    assert s.body_action_scale == 0.0 and cur.difficulty(s, cfg, full_body=False).body_action_scale == 0.0


def test_general_range_widens_one_percent_per_advance():
    cfg = cur.CurriculumCfg(kind="general", start_range_m=(1.0, 3.0), final_range_m=(1.0, 8.0))
    s = cur.initial_state(cfg)
    assert cur.target_range_m(s, cfg) == (1.0, 3.0) and s.stability_wait_s == cfg.fixed_wait_s
    s = step(s, cfg, 0.6, 0.3, 0)
    assert cur.target_range_m(s, cfg) == pytest.approx((1.0, 3.05))  # 1 % of the 5 m widening
    for it in range(1, 99):
        s = step(s, cfg, 0.6, 0.3, it)
    assert cur.target_range_m(s, cfg) == pytest.approx((1.0, 7.95))
    s = step(s, cfg, 0.6, 0.3, 99)
    s = step(s, cfg, 0.6, 0.3, 100)
    assert s.level == 1.0 and cur.target_range_m(s, cfg) == pytest.approx((1.0, 8.0))


def test_humanoid_distance_target_rises_from_4_m():
    cfg = cur.CurriculumCfg(kind="humanoid_distance", start_range_m=(4.0, 4.0), final_range_m=(16.0, 16.0))
    s = step(cur.initial_state(cfg), cfg, 0.6, 0.3, 0)
    assert cur.target_range_m(s, cfg) == pytest.approx((4.12, 4.12))


def test_final_ramp_reaches_the_maximum_on_the_last_iteration():
    cfg = cur.CurriculumCfg(
        kind="general", start_range_m=(1.0, 3.0), final_range_m=(1.0, 5.0), final_ramp_iterations=100
    )
    s, total = cur.initial_state(cfg), 300
    levels = []
    for it in range(total):
        s = step(s, cfg, 0.0, 0.0, it, total)  # never meets the thresholds
        levels.append(s.level)
    assert levels[199] == 0.0  # untouched before the final 100 iterations
    assert levels[200] == pytest.approx(0.01)  # 1/100 of the way on the first ramp iteration
    assert levels[249] == pytest.approx(0.5)
    assert levels[-1] == pytest.approx(1.0)
    assert all(b >= a for a, b in zip(levels, levels[1:], strict=False))


def test_privileged_observation_fades_over_100_iterations():
    cfg = cur.CurriculumCfg(kind="quadruped_distance", privileged_fade_start_iteration=10)
    s = cur.initial_state(cfg)
    blends = []
    for it in range(130):
        s = step(s, cfg, 0.0, 0.0, it)
        blends.append(s.privileged_noise_blend)
    assert blends[8] == 0.0 and blends[9] == pytest.approx(0.0)
    assert blends[10] == pytest.approx(0.01) and blends[59] == pytest.approx(0.5) and blends[109] == 1.0


def test_state_round_trips_and_bad_config_is_rejected():
    s = cur.CurriculumState(
        level=0.3, body_action_scale=0.4, stability_wait_s=0.5, privileged_noise_blend=0.6, advances=7
    )
    assert cur.CurriculumState.from_dict(s.to_dict()) == s
    with pytest.raises(ValueError, match="accuracy_threshold"):
        cur.CurriculumCfg(accuracy_threshold=1.5)
    with pytest.raises(ValueError, match="unknown curriculum kind"):
        cur.CurriculumCfg(kind="random")  # type: ignore[arg-type]


def test_difficulty_is_one_validated_type_with_a_json_form():
    d = cur.Difficulty(target_r_range_m=(1, 8), body_action_scale=1, stability_wait_s=1.5, privileged_noise_blend=0.25)
    assert d.target_r_range_m == (1.0, 8.0) and isinstance(d.body_action_scale, float)
    data = d.to_dict()
    assert data == {
        "target_r_range_m": [1.0, 8.0],
        "body_action_scale": 1.0,
        "stability_wait_s": 1.5,
        "privileged_noise_blend": 0.25,
    }
    assert cur.Difficulty.from_dict(data) == d
    for bad, message in (
        ({"target_r_range_m": (3.0, 1.0)}, "0 < low <= high"),
        ({"body_action_scale": 1.5}, "body_action_scale must lie in"),
        ({"stability_wait_s": 2.5}, "stability wait must lie in"),
        ({"privileged_noise_blend": -0.1}, "privileged_noise_blend must lie in"),
    ):
        with pytest.raises(ValueError, match=message):
            dataclasses.replace(d, **bad)
    with pytest.raises(ValueError, match="a difficulty needs exactly target_r_range_m, body_action_scale"):
        cur.Difficulty.from_dict({k: v for k, v in data.items() if k != "stability_wait_s"})
    with pytest.raises(ValueError, match="invalid difficulty"):
        cur.Difficulty.from_dict({**data, "body_action_scale": "high"})
    # The curriculum's output is one: a general state at level 0.
    cfg = cur.CurriculumCfg(kind="general", start_range_m=(1.0, 3.0), final_range_m=(1.0, 8.0))
    assert cur.difficulty(cur.initial_state(cfg), cfg, full_body=True) == cur.Difficulty(
        target_r_range_m=(1.0, 3.0), body_action_scale=1.0, stability_wait_s=1.0, privileged_noise_blend=0.0
    )


def test_final_state_is_the_end_of_each_schedule():
    quad = cur.final_state(cur.CurriculumCfg(kind="quadruped_distance", final_wait_s=2.0))
    assert (quad.level, quad.body_action_scale, quad.stability_wait_s, quad.privileged_noise_blend) == (
        1.0,
        1.0,
        2.0,
        1.0,
    )
    general = cur.CurriculumCfg(kind="general", start_range_m=(1.0, 2.0), final_range_m=(1.0, 5.0), fixed_wait_s=1.0)
    end = cur.final_state(general)
    assert (end.level, end.body_action_scale, end.stability_wait_s, end.privileged_noise_blend) == (1.0, 1.0, 1.0, 1.0)
    assert cur.target_range_m(end, general) == (1.0, 5.0)
