"""Evaluation: predicted and simulated E, sampled actions, failure reasons, the JSON/Markdown output."""

import dataclasses
import json
import math
import shutil

import numpy as np
import pytest
import torch

from conftest import copy_of
from throwlab.cli import main, parse_target
from throwlab.evaluate import evaluate_episodes, evaluate_policy, summarize_episodes
from throwlab.evaluate_grids import angle_grid_commands, angle_heatmap, randomization_sweep
from throwlab.evaluate_markdown import summary_markdown, sweep_markdown
from throwlab.policies import Policy, load_policy
from throwlab.reproduce import SCALES, full_minus_arm, full_wins_share, train_jobs
from throwlab.tasks.throw import DomainRandomizationCfg, ThrowEnv, ThrowEnvCfg


@pytest.fixture(scope="module")
def quad():
    return load_policy("quadruped_arm-distance-4m")


def test_shipped_policy_eval_is_finite_and_predicted_matches_simulated(quad):
    r = evaluate_policy(quad, num_episodes=48, seed=99)
    assert r.throws == 48 and math.isfinite(r.mean_throw_error_m) and math.isfinite(r.mean_simulated_error_m)
    assert 0.0 < r.mean_throw_error_m < 1.0 and r.mean_release_speed_mps > 3.0
    # Drag-free throws: the projectile prediction and the simulated flight agree within 5 cm.
    assert r.max_abs_predicted_minus_simulated_m < 0.05
    assert r.mean_abs_predicted_minus_simulated_m > 0.0  # two different measurements, not one copied
    assert r.flights_truncated == 0 and sum(r.failures.values()) == round(48 * (1 - r.stability_rate))


def test_miss_components_are_the_predicted_error_split_along_and_across_the_throw(quad):
    rec = evaluate_episodes(quad, num_episodes=24, seed=7)
    thrown = ~torch.isnan(rec.throw_error_m)
    assert thrown.all()
    # Drag-free prediction: the miss vector's length is E itself, from the same flight-start state.
    norm = torch.linalg.vector_norm(rec.miss_m, dim=1)
    assert torch.allclose(norm, rec.throw_error_m.to(norm.dtype), atol=1e-4)
    # Each component is measured, not a constant (which one dominates is the policy's: the policy
    # shipped until 2026-12-18 missed mostly long/short, today's about equally in all three).
    assert (rec.miss_m.std(0) > 0.0).all() and (rec.miss_m.abs().mean(0) > 0.01).all()
    r = evaluate_policy(quad, num_episodes=24, seed=7)
    assert r.mean_miss_long_m == pytest.approx(float(rec.miss_m[:, 0].double().mean()))
    assert r.std_miss_long_m > 0 and r.std_release_speed_mps > 0


@pytest.mark.slow
def test_randomization_sweep_brackets_the_full_and_the_nominal_evaluation(quad):
    rows = dict(randomization_sweep(quad, num_episodes=6, seed=3))
    # Each term the policy's config randomises (its release-delay jitter is 0: skipped).
    dr = quad.env_cfg.domain_randomization
    terms = [f.name for f in dataclasses.fields(DomainRandomizationCfg) if f.name != "enabled" and getattr(dr, f.name)]
    assert quad.env_cfg.timing.release_delay_jitter_s == 0 and "throwing_arm_init_rad" in terms
    assert list(rows) == ["all terms", *terms, "none"]
    full = evaluate_policy(quad, num_episodes=6, seed=3)
    nominal = evaluate_policy(quad, num_episodes=6, seed=3, domain_randomization=False)
    assert rows["all terms"].mean_throw_error_m == full.mean_throw_error_m
    # Every term at zero is the nominal system (the faded displacement observation's noise draws
    # differ, the generator having also drawn the zero offsets, so only statistically: within 3
    # standard errors of 6 episodes).
    spread = max(rows["none"].std_throw_error_m, nominal.std_throw_error_m)
    assert rows["none"].mean_throw_error_m == pytest.approx(nominal.mean_throw_error_m, abs=3 * spread / math.sqrt(6))
    # The arm's initial offset alone changes the throws; with nothing randomised they repeat up to
    # the displacement noise (6 episodes: 0.084 against 0.030 m for the policy shipped 2026-12-18,
    # whose wind-up corrects much of the offset; the one before it spread 3× more).
    assert rows["throwing_arm_init_rad"].std_throw_error_m > 2 * rows["none"].std_throw_error_m
    md = sweep_markdown("p", list(rows.items()), "cmd")
    assert md.count("\n| ") == len(rows) + 1 and "| throwing_arm_init_rad |" in md
    # A policy trained with the hand's jitter: the jitter (its timing's) is a term of the sweep,
    # on in its own row and with every term, off in the others and in none.
    timing = dataclasses.replace(quad.env_cfg.timing, release_delay_jitter_s=0.04)
    jittered = dataclasses.replace(quad, env_cfg=dataclasses.replace(quad.env_cfg, timing=timing))
    jittered.displacement_samples = quad.displacement_samples
    rows = dict(randomization_sweep(jittered, num_episodes=2, seed=3))
    assert list(rows) == ["all terms", *terms, "release_delay_jitter_s", "none"]
    on = {label: r.release_delay_jitter_s for label, r in rows.items()}
    assert on == {label: 0.04 if label in ("all terms", "release_delay_jitter_s") else 0.0 for label in rows}


def test_sampled_actions_are_seeded_and_differ_from_the_mean(quad):
    rng = torch.get_rng_state()
    a = evaluate_policy(quad, num_episodes=16, seed=5, sample_actions=True)
    b = evaluate_policy(quad, num_episodes=16, seed=5, sample_actions=True)
    m = evaluate_policy(quad, num_episodes=16, seed=5)
    assert a.mean_throw_error_m == b.mean_throw_error_m and a.sample_actions and not m.sample_actions
    assert a.mean_throw_error_m != m.mean_throw_error_m
    assert torch.equal(torch.get_rng_state(), rng)  # the caller's random stream is untouched


class _Constant(torch.nn.Module):
    """An 'actor' that always outputs the same action (release column included)."""

    def __init__(self, action: torch.Tensor) -> None:
        super().__init__()
        self.action = action

    def forward(self, obs, stochastic_output: bool = False):
        return self.action.expand(obs["policy"].shape[0], -1)

    def reset(self, dones=None):
        pass


def _constant_policy(release: float, body_mode: str = "full") -> Policy:
    cfg = ThrowEnvCfg(num_envs=1, episode_length_s=1.0, stability_wait_s=0.2, body_mode=body_mode)
    env = ThrowEnv(cfg)
    action = torch.zeros(1, env.num_actions)
    action[0, -1] = release
    knobs = dataclasses.replace(env.difficulty, target_r_range_m=(4.0, 4.0))
    return Policy(_Constant(action), cfg, knobs, env.observation_layouts(), {})


class _ReleaseAtStep(torch.nn.Module):
    """An 'actor' that holds still and commands the release on its k-th call (0-based)."""

    def __init__(self, num_actions: int, k: int) -> None:
        super().__init__()
        self.num_actions, self.k, self.calls = num_actions, k, 0

    def forward(self, obs, stochastic_output: bool = False):
        action = torch.zeros(obs["policy"].shape[0], self.num_actions)
        action[:, -1] = 2.0 if self.calls == self.k else 0.0
        self.calls += 1
        return action

    def reset(self, dones=None):
        pass


def test_release_command_time_is_the_step_the_policy_commanded_it():
    cfg = ThrowEnvCfg(num_envs=1, episode_length_s=1.0, stability_wait_s=0.2)
    env = ThrowEnv(cfg)
    knobs = dataclasses.replace(env.difficulty, target_r_range_m=(4.0, 4.0))
    policy = Policy(_ReleaseAtStep(env.num_actions, 7), cfg, knobs, env.observation_layouts(), {})
    rec = evaluate_episodes(policy, num_episodes=3, seed=1)
    assert torch.allclose(rec.release_command_s, torch.full((3,), 7 * 0.02))
    result = evaluate_policy(
        Policy(_ReleaseAtStep(env.num_actions, 0), cfg, knobs, env.observation_layouts(), {}), num_episodes=3, seed=1
    )
    assert result.mean_release_command_s == 0.0 and result.median_release_command_s == 0.0
    never = evaluate_episodes(_constant_policy(-1.0), num_episodes=2, seed=1)
    assert torch.isnan(never.release_command_s).all()


def test_failure_reasons_at_hand_made_policies():
    never = evaluate_episodes(_constant_policy(-1.0), num_episodes=6, seed=1)
    assert never.failure == ["no_release"] * 6 and torch.isnan(never.throw_error_m).all()
    # Releasing from the home pose drops the ball: scored when it reaches the ground, stable.
    drop = evaluate_policy(_constant_policy(2.0), num_episodes=6, seed=1)
    assert drop.throws == 6 and drop.stability_rate == 1.0 and drop.failures == {}
    assert 3.0 < drop.mean_throw_error_m < 4.5


def test_a_target_not_thrown_at_is_a_miss_by_the_balls_distance_from_it():
    """A policy that never releases: every target is missed by the held ball's distance from it
    at the episode's end (within 1 cm of the motion's last frame, a record of its own a step
    earlier: the step that ends an episode is not recorded); E over the throws stays
    undefined. Hand-made records: E over every target averages the throws' E with those distances."""
    never = evaluate_episodes(_constant_policy(-1.0), num_episodes=3, seed=1, record_motion=True)
    m = never.motion
    last = m.ball_pos_w[m.frames - 1, torch.arange(3)]
    torch.testing.assert_close(never.unthrown_miss_m, (last - m.target_pos_w).norm(dim=1), atol=0.01, rtol=0)
    assert bool((never.unthrown_miss_m > 2.0).all())  # the targets are metres away, the ball at the hand
    result = summarize_episodes(never, domain_randomization=True, seed=1, sample_actions=False, actuator_model="")
    assert result.thrown_rate == 0.0 and math.isnan(result.mean_throw_error_m)
    assert result.mean_target_error_m == pytest.approx(float(never.unthrown_miss_m.double().mean()))
    nan = math.nan
    rec = _records(
        torch.tensor([[0.5, 0.0, 4.0]] * 3),
        throw_error_m=[0.2, nan, 0.4],
        release_speed_mps=[6.0, nan, 6.0],
        miss_m=[[0.0, 0.0, 0.0]] * 3,
        target_r_range_m=(4.0, 4.0),
    )
    rec = dataclasses.replace(
        rec, unthrown_miss_m=torch.tensor([nan, 3.0, nan]), release_command_s=torch.full((3,), 0.5)
    )
    result = summarize_episodes(rec, domain_randomization=True, seed=0, sample_actions=False, actuator_model="")
    assert result.mean_throw_error_m == pytest.approx(0.3) and result.mean_target_error_m == pytest.approx(1.2)
    assert result.thrown_rate == pytest.approx(2 / 3)
    assert "E over every target, a target not thrown a miss: 1.200 m" in result.report()
    assert "| E over every target, a target not thrown a miss (m): mean ± std | 1.200 ± " in summary_markdown(
        "p", {"mean": result}, "cmd"
    )


def test_the_general_benchmarks_bar_counts_every_target_and_wants_them_thrown():
    """stop.every_target (``throwlab bench train --task general``): the bar reads E over every
    target and the share thrown; without it, E over the throws alone."""
    from throwlab.bench_train import MIN_THROWN
    from throwlab.train import StopCfg, TrainCfg
    from throwlab.train.records import EvalRecord
    from throwlab.train.trainer import Trainer

    class _Bar:
        _eval_met, _threshold = Trainer._eval_met, Trainer._threshold

        def __init__(self, stop):
            self.cfg = TrainCfg(stop=stop, eval_every=1)

    def ev(e_throws, e_every, thrown):
        return EvalRecord(0, 0.0, 0, e_throws, 0.1, 0.95, True, target_error_m=e_every, thrown_rate=thrown)

    assert MIN_THROWN == 0.99
    every = _Bar(StopCfg(throw_error_m=0.55, every_target=True))
    throws = _Bar(StopCfg(throw_error_m=0.55))
    # 80 % thrown, those well: met over the throws, not over every target nor with so few thrown.
    assert throws._eval_met(ev(0.4, 1.5, 0.8)) and not every._eval_met(ev(0.4, 1.5, 0.8))
    assert not every._eval_met(ev(0.4, 0.5, 0.98)) and every._eval_met(ev(0.4, 0.5, 0.99))
    with pytest.raises(ValueError, match="needs eval_every"):
        TrainCfg(stop=StopCfg(every_target=True))


def test_a_fall_past_the_joint_range_limit_has_its_own_reason():
    from types import SimpleNamespace

    from throwlab.evaluate import FAILURE_REASONS, _failure_reason

    def flags(*values):
        return torch.tensor(values)

    out = SimpleNamespace(
        fell=flags(True, True, True, False),
        released=flags(True, False, True, True),
        max_joint_overshoot_rad=flags(0.15, 0.2, 0.05, 0.3),
        release_commanded=flags(True, True, True, True),
        thrown=flags(True, False, True, True),
    )
    reasons = [[FAILURE_REASONS[k] for k in _failure_reason(out, limit).tolist()] for limit in (0.1, None)]
    # With the limit, the falls whose joint went past it by more are the limit's (the env ended
    # them for it); a joint past its range in an episode that did not fall is no failure of it.
    assert reasons[0] == ["joint_range", "joint_range", "fell_after_release", "time_limit"]
    assert reasons[1] == ["fell_after_release", "fell_before_release", "fell_after_release", "time_limit"]


def test_env_tracks_the_simulated_flight_in_predicted_mode_as_simulated_mode_scores_it():
    """The same episode in both modes: the predicted-mode env's simulated E equals the simulated-mode score."""
    actions = torch.zeros(150, 1, 19)
    actions[:20, 0, 12:18] = torch.linspace(-1.5, 1.5, 20)[:, None] * torch.tensor([0.0, 1.0, 0.5, 0.0, 1.0, 0.0])
    actions[8, 0, -1] = 2.0
    errors = {}
    for mode in ("predicted", "simulated"):
        cfg = ThrowEnvCfg(
            num_envs=1,
            throw_eval=mode,
            domain_randomization=DomainRandomizationCfg(enabled=False),
            stability_wait_s=1.5,
            body_action_scale=0.0,
        )
        env = ThrowEnv(cfg)
        for k in range(150):
            out = env.step(actions[k])[3]["outcomes"]
            if bool(out.ended[0]):
                errors[mode] = (float(out.throw_error_m[0]), float(out.simulated_error_m[0]))
                assert bool(out.thrown[0]) and not bool(out.flight_truncated[0])
                break
    assert set(errors) == {"predicted", "simulated"}
    assert errors["predicted"][1] == pytest.approx(errors["simulated"][0], abs=1e-6)
    assert errors["simulated"][1] == pytest.approx(errors["simulated"][0], abs=1e-6)
    assert abs(errors["predicted"][0] - errors["predicted"][1]) < 0.05


def test_eval_with_another_release_delay_runs_the_hand_with_it(quad, tmp_path, capsys):
    own = evaluate_episodes(quad, num_episodes=4, seed=3)
    late = evaluate_episodes(quad, num_episodes=4, seed=3, release_delay_s=0.12)
    assert own.release_delay_s == 0.1 and late.release_delay_s == 0.12
    # The same targets and the same commands; the ball leaves one step later, so the throws differ.
    assert torch.equal(own.command, late.command) and torch.equal(own.release_command_s, late.release_command_s)
    assert not torch.equal(own.throw_error_m, late.throw_error_m)
    # Exactly that delay: a policy trained with the delay's jitter is evaluated without it.
    timing = dataclasses.replace(quad.env_cfg.timing, release_delay_jitter_s=0.04)
    jittered = dataclasses.replace(quad, env_cfg=dataclasses.replace(quad.env_cfg, timing=timing))
    # (The displacement observation's noise comes from the policy's own recorded distribution, which
    # a policy trained with the jitter records under it: the same samples here, to compare the throws.)
    jittered.displacement_samples = quad.displacement_samples
    fixed = evaluate_episodes(jittered, num_episodes=4, seed=3, release_delay_s=0.12)
    assert torch.equal(fixed.throw_error_m, late.throw_error_m) and fixed.release_delay_jitter_s == 0.0
    # Its own evaluation runs with the jitter, and says so.
    own_jitter = evaluate_episodes(jittered, num_episodes=4, seed=3)
    assert own_jitter.release_delay_jitter_s == 0.04 and own.release_delay_jitter_s == 0.0
    summary = summarize_episodes(
        own_jitter, domain_randomization=True, seed=3, sample_actions=False, actuator_model="paper"
    )
    assert "hand opens 0.1 ± 0.04 s after the command" in summary.report()
    out = tmp_path / "ev"
    assert main(["eval", "--episodes", "4", "--actions", "mean", "--release-delay", "0.12", "--out", str(out)]) == 0
    assert "hand opens 0.12 s after the command" in capsys.readouterr().out
    data = json.loads((out / "metrics.json").read_text())
    assert data["mean"]["release_delay_s"] == 0.12 and "--release-delay-s 0.12" in data["command"]
    assert main(["eval", "--episodes", "4", "--release-delay-s", "0.11"]) == 2
    assert "multiple of the control step" in capsys.readouterr().err


def test_cli_eval_writes_json_and_markdown(tmp_path, capsys):
    out = tmp_path / "ev"
    assert main(["eval", "--episodes", "8", "--seed", "3", "--out", str(out)]) == 0
    data = json.loads((out / "metrics.json").read_text())
    assert set(data) >= {"policy", "command", "mean", "sampled"}
    assert data["mean"]["episodes"] == 8 and data["sampled"]["sample_actions"] is True
    md = (out / "summary.md").read_text()
    assert "E along the simulated flight" in md and "--actions both" in md
    assert main(["eval", "--episodes", "0"]) == 2
    assert "episodes must be >= 1" in capsys.readouterr().err


def test_a_shipped_policy_is_evaluated_on_the_range_its_name_promises(tmp_path, capsys):
    """``throwlab eval --policy humanoid-general-1to5m`` draws its targets on 1–5 m (the name's
    range; its curriculum ended on a wider one) and says so; --r-range overrides; a policy file keeps
    its final training range."""
    from throwlab.policies import promised_r_range_m, shipped_path

    assert promised_r_range_m("quadruped_arm-general-3to8m") == (3.0, 8.0)
    assert promised_r_range_m("humanoid-distance-4m") == (4.0, 4.0)
    assert load_policy("quadruped_arm-general-3to8m").difficulty.target_r_range_m[0] < 3.0  # the curriculum's
    out = tmp_path / "ev"
    args = ["eval", "--policy", "humanoid-general-1to5m", "--episodes", "4", "--actions", "mean", "--out", str(out)]
    assert main(args) == 0
    data = json.loads((out / "metrics.json").read_text())
    assert data["mean"]["target_r_range_m"] == [1.0, 5.0] and "--r-range-m 1 5" in data["command"]
    assert "the range humanoid-general-1to5m is shipped for" in capsys.readouterr().out
    assert main([*args, "--r-range-m", "2", "3"]) == 0
    assert json.loads((out / "metrics.json").read_text())["mean"]["target_r_range_m"] == [2.0, 3.0]
    path = str(shipped_path("humanoid-general-1to5m"))
    assert promised_r_range_m(path) is None
    assert main(["eval", "--policy", path, "--episodes", "4", "--actions", "mean", "--out", str(out)]) == 0
    trained = list(load_policy(path).difficulty.target_r_range_m)
    assert json.loads((out / "metrics.json").read_text())["mean"]["target_r_range_m"] == trained


def test_summary_markdown_table_has_one_column_per_mode(quad):
    r = evaluate_policy(quad, num_episodes=4, seed=1)
    md = summary_markdown("p", {"mean": r, "x": dataclasses.replace(r, failures={"no_release": 2})}, "cmd")
    header = [line for line in md.splitlines() if line.startswith("| |")][0]
    assert header.count("|") == 4 and "no_release 2" in md
    assert r.by_distance == () and "By target distance" not in md  # the 4 m policy: one distance
    wide = evaluate_policy(quad, num_episodes=4, seed=1, target_r_range_m=(3.0, 5.0))
    md = summary_markdown("p", {"mean": wide}, "cmd")
    assert len(wide.by_distance) == 5 and "| 4.6–5 |" in md
    assert wide.by_direction == () and "By target direction" not in md  # the distance task: straight ahead


def _records(command, *, throw_error_m, release_speed_mps, miss_m, target_r_range_m):
    """Hand-made EpisodeRecords: every episode stable, the simulated E 0."""
    from throwlab.evaluate import EpisodeRecords

    n = command.shape[0]
    return EpisodeRecords(
        command=command,
        throw_error_m=torch.tensor(throw_error_m),
        release_speed_mps=torch.tensor(release_speed_mps),
        stable=torch.ones(n, dtype=torch.bool),
        fell=torch.zeros(n, dtype=torch.bool),
        target_r_range_m=target_r_range_m,
        stability_wait_s=1.0,
        simulated_error_m=torch.zeros(n),
        flight_truncated=torch.zeros(n, dtype=torch.bool),
        failure=[""] * n,
        miss_m=torch.tensor(miss_m),
    )


def test_joint_overshoot_counts_the_episodes_past_the_deploy_runtimes_margin():
    from throwlab.deploy import SafetyCfg

    assert SafetyCfg().joint_limit_margin_rad == 0.1
    n = 4
    rec = _records(
        torch.stack([torch.full((n,), 0.5), torch.zeros(n), torch.full((n,), 4.0)], dim=1),
        throw_error_m=[0.1] * n,
        release_speed_mps=[6.0] * n,
        miss_m=[[0.0, 0.0, 0.0]] * n,
        target_r_range_m=(4.0, 4.0),
    )
    rec = dataclasses.replace(
        rec, release_command_s=torch.full((n,), 0.5), max_joint_overshoot_rad=torch.tensor([0.0, 0.05, 0.12, 0.3])
    )
    result = summarize_episodes(rec, domain_randomization=True, seed=0, sample_actions=False, actuator_model="")
    assert result.max_joint_overshoot_rad == pytest.approx(0.3) and result.joint_overshoot_rate == 0.5
    assert "50.0 % of episodes past the deploy runtime's 0.1 rad" in result.report()


def test_error_by_distance_bins_the_range_equally_and_closes_the_last_bin():
    from throwlab.evaluate_stats import _by_distance

    n = 5
    r = torch.tensor([1.0, 2.9, 3.0, 5.0, 5.0])
    nan = math.nan
    rec = _records(
        torch.stack([torch.full((n,), 0.5), torch.zeros(n), r], dim=1),
        throw_error_m=[0.1, 0.2, 0.4, nan, 1.0],
        release_speed_mps=[5.0, 6.0, 7.0, nan, 9.0],
        miss_m=[[-0.1, 0, 0], [0.2, 0, 0], [0.0, 0, 0], [nan, nan, nan], [-1.0, 0, 0]],
        target_r_range_m=(1.0, 5.0),
    )
    bins = _by_distance(rec)
    assert [b["episodes"] for b in bins] == [1, 0, 2, 0, 2]
    assert [b["r_low_m"] for b in bins] + [bins[-1]["r_high_m"]] == pytest.approx([1.0, 1.8, 2.6, 3.4, 4.2, 5.0])
    assert bins[2]["mean_throw_error_m"] == pytest.approx(0.3) and bins[2]["mean_miss_long_m"] == pytest.approx(0.1)
    assert bins[4]["mean_throw_error_m"] == pytest.approx(1.0) and bins[4]["mean_release_speed_mps"] == 9.0
    assert math.isnan(bins[1]["mean_throw_error_m"])
    assert _by_distance(dataclasses.replace(rec, target_r_range_m=(4.0, 4.0))) == ()


def test_error_by_direction_bins_the_azimuth_and_reports_the_side_bias():
    from throwlab.evaluate_stats import _by_direction

    # φ (rad): 0.1 and 0.7 in bin 0 (0–45°), 2π − 0.1 in the last bin (315–360°), 3.2 in 180–225°;
    # one throw never happened (NaN), its target still counted as an episode.
    phi = torch.tensor([0.1, 0.7, 2 * math.pi - 0.1, 3.2, 3.3])
    n = 5
    nan = math.nan
    rec = _records(
        torch.stack([torch.full((n,), 0.5), phi, torch.full((n,), 5.0)], dim=1),
        throw_error_m=[0.2, 0.4, 0.3, 1.0, nan],
        release_speed_mps=[8.0, 8.0, 9.0, 7.0, nan],
        miss_m=[[0.0, 0.1, 0], [0.2, 0.3, 0], [0.0, -0.3, 0], [-1.0, 0.0, 0], [nan, nan, nan]],
        target_r_range_m=(5.0, 5.0),
    )
    bins = _by_direction(rec)
    assert len(bins) == 8 and [b["episodes"] for b in bins] == [2, 0, 0, 0, 2, 0, 0, 1]
    assert bins[0]["phi_low_deg"] == 0 and bins[0]["phi_high_deg"] == pytest.approx(45.0)
    assert bins[0]["mean_throw_error_m"] == pytest.approx(0.3) and bins[0]["mean_miss_left_m"] == pytest.approx(0.2)
    assert bins[7]["mean_miss_left_m"] == pytest.approx(-0.3) and bins[7]["phi_high_deg"] == pytest.approx(360.0)
    assert bins[4]["mean_throw_error_m"] == pytest.approx(1.0) and bins[4]["mean_miss_long_m"] == pytest.approx(-1.0)
    assert math.isnan(bins[1]["mean_throw_error_m"])
    # One azimuth for every target (the distance task): no table.
    assert _by_direction(dataclasses.replace(rec, command=rec.command[:, :] * torch.tensor([1.0, 0.0, 1.0]))) == ()


def test_general_policy_eval_reports_error_by_direction():
    general = load_policy("humanoid-general-1to5m")
    r = evaluate_policy(general, num_episodes=16, seed=2)
    assert sum(b["episodes"] for b in r.by_direction) == 16 and len(r.by_direction) == 8
    thrown = [b for b in r.by_direction if b["episodes"] and b["mean_throw_error_m"] == b["mean_throw_error_m"]]
    assert thrown and all(math.isfinite(b["mean_miss_left_m"]) for b in thrown)
    md = summary_markdown("humanoid-general-1to5m", {"mean": r}, "cmd")
    assert "By target direction" in md and "| 0–45 |" in md and "| 315–360 |" in md


def test_play_target_parsing():
    assert parse_target("0.2,1.0,5") == (0.2, 1.0, 5.0)
    assert parse_target("0 0 4") == (0.0, 0.0, 4.0)
    for bad in ("1,2", "2,0,1", "0,0,-1", "a,b,c"):
        with pytest.raises(ValueError, match="target"):
            parse_target(bad)


def test_reproduce_cpu_plan_covers_every_configuration_once_per_method_throwlabs_first_short_tables_first():
    jobs = train_jobs(SCALES["cpu"])
    names = [j.name for j in jobs]
    # Per method: 2 robots × 4 distances × 2 modes × 3 seeds + 2 robots × general × 2 modes × 3 seeds
    # + 2 ablations × 3 seeds.
    assert len(names) == len(set(names)) == 2 * (48 + 12 + 6)
    for method, pre in (("throwlab", "throwlab-"), ("paper", "")):
        for robot, distances in (("quadruped_arm", (3, 14, 25, 35)), ("humanoid", (4, 8, 12, 16))):
            for mode in ("full", "arm"):
                for seed in (0, 1, 2):
                    assert f"{pre}{robot}-general-{mode}-s{seed}" in names
                    for d in distances:
                        assert f"{pre}{robot}-distance{d}-{mode}-s{seed}" in names
        assert all(j.method == method for j in jobs if j.name.startswith(pre) == (method == "throwlab"))
    # throwlab's method runs first, every job of it.
    assert [j.method for j in jobs] == ["throwlab"] * 66 + ["paper"] * 66
    for method_jobs in (names[:66], names[66:]):
        # Everything the general, stability, heat-map and payload tables need runs before the
        # ablations and the long distances of the sweep; those get a first seed each before any
        # gets its second.
        first_long = next(i for i, n in enumerate(method_jobs) if "simulated_flight" in n)
        assert all("general" in n or "distance3-" in n or "distance4-" in n for n in method_jobs[:first_long])
        later = method_jobs[first_long:]
        assert len(later) == 3 * (2 + 2 * 3 * 2)
        for k, seed in enumerate((0, 1, 2)):
            assert all(n.endswith(f"-s{seed}") for n in later[k * 14 : (k + 1) * 14])


def test_the_two_methods_train_the_papers_table_iii_and_throwlabs_presets():
    from throwlab import presets
    from throwlab.reproduce.plan import job_cfg, method_prefix

    scale = SCALES["cpu"]
    by_name = {j.name: j for j in train_jobs(scale)}
    paper = job_cfg(by_name["quadruped_arm-distance3-full-s1"], scale)
    # The paper's Table III and §III-E: std 0.5, desired KL 0.02, value-loss coefficient 0.98, its
    # observations (no ballistic guidance) and discount 0.99.
    assert (paper.ppo.init_noise_std, paper.ppo.desired_kl, paper.ppo.value_loss_coef) == (0.5, 0.02, 0.98)
    assert paper.ppo.final_noise_std is None and paper.ppo.gamma == 0.99
    assert not paper.env.observe_release_guidance and paper.env.seed == 1
    # throwlab's: exactly what `throwlab train --preset P --distance-m D --seed S` builds.
    ours = job_cfg(by_name["throwlab-humanoid-general-full-s2"], scale)
    assert ours.to_dict() == presets.make_preset("humanoid-general-full", seed=2).to_dict()
    assert ours.env.observe_release_guidance and ours.ppo.value_loss_coef == 1.0
    assert ours.curriculum.start_range_m == (1.0, 5.0)
    quad = job_cfg(by_name["throwlab-quadruped_arm-distance14-arm-s0"], scale)
    assert quad.to_dict() == presets.make_preset("quadruped_arm-distance-arm", distance_m=14.0).to_dict()
    # At the paper's scale throwlab's method keeps its presets at the paper's envs and iterations.
    big = job_cfg(by_name["throwlab-humanoid-general-full-s2"], SCALES["paper"])
    assert (big.env.num_envs, big.max_iterations) == (presets.PAPER_NUM_ENVS, presets.PAPER_ITERATIONS)
    assert big.env.observe_release_guidance
    with pytest.raises(ValueError, match="unknown method 'mine'"):
        method_prefix("mine")


def test_a_seeds_95_percent_interval_is_students_t():
    from throwlab.reproduce.stats import fmt_seeds, interval95

    # 3 seeds 1, 2, 3: mean 2, std 1, t(0.975, 2) = 4.303: 2 ± 4.303 / √3 = 2 ± 2.484.
    lo, hi = interval95([1.0, 2.0, 3.0])
    assert lo == pytest.approx(2 - 4.303 / math.sqrt(3)) and hi == pytest.approx(2 + 4.303 / math.sqrt(3))
    assert fmt_seeds([1.0, 2.0, 3.0], bounds=(-math.inf, math.inf)) == "2.000 ± 1.000 [-0.484, 4.484]"
    # 2 seeds 0.2, 0.4: std 0.1414, t(0.975, 1) = 12.706: 0.3 ± 1.2706.
    assert interval95([0.2, 0.4]) == pytest.approx((0.3 - 1.2706, 0.3 + 1.2706), abs=1e-4)
    assert fmt_seeds([0.25]) == "0.250 (1 seed)" and fmt_seeds([]) == "–"
    assert fmt_seeds([0.2, float("nan")]) == "0.200 (1 seed)"
    # Cut to what the quantity can be: an error ≥ 0, a share ≤ 100 %.
    assert fmt_seeds([0.2, 0.4]) == "0.300 ± 0.141 [0.000, 1.571]"
    assert fmt_seeds([90.0, 100.0], 1, " %", (0.0, 100.0)) == "95.0 ± 7.1 % [31.5, 100.0]"
    assert interval95([90.0, 100.0]) == pytest.approx((95 - 63.53, 95 + 63.53), abs=0.01)


def test_the_reports_headline_holds_throwlabs_method_to_its_targets(tmp_path):
    from throwlab.reproduce.report import _headline

    def ev(e, stable):
        return {"mean": {"mean_throw_error_m": e}, "sampled": {"stability_rate": stable}}

    scale = SCALES["cpu"]
    evals = {
        "throwlab-quadruped_arm-distance35-full-s0": ev(0.9, 1.0),
        "throwlab-quadruped_arm-distance35-full-s1": ev(1.2, 1.0),  # mean 1.05 > 1.0
        "throwlab-quadruped_arm-general-full-s0": ev(0.25, 0.995),
        "throwlab-quadruped_arm-general-full-s1": ev(0.27, 0.99),
        "throwlab-humanoid-general-full-s0": ev(0.15, 0.97),  # accurate, not stable enough
        "quadruped_arm-distance25-full-s0": ev(0.1, 1.0),  # the paper's method: not in the headline
    }
    heat = {
        "throwlab-humanoid-general-full-s0": {"mean_error_m": [[0.1, 0.1], [0.1, 2.0]]},
        "throwlab-humanoid-general-arm-s0": {"mean_error_m": [[1.0, 1.0], [1.0, 1.0]]},
    }
    text = "\n".join(_headline(scale, evals, heat))
    assert "quadruped_arm distance 35 m, full body: E ≤ 1 m: 1.050 m, 100.0 % stable over 2 seed(s), **missed**" in text
    assert "quadruped_arm distance 25 m, full body: E ≤ 0.8 m: – (not finished)" in text
    assert (
        "quadruped_arm general, full body: E ≤ 0.3 m, ≥ 99 % stable: 0.260 m, 99.2 % stable over 2 seed(s), **met**"
        in text
    )
    assert (
        "humanoid general, full body: E ≤ 0.2 m, ≥ 99 % stable: 0.150 m, 97.0 % stable over 1 seed(s), **missed**"
        in text
    )
    assert (
        "humanoid: full body more accurate than the arm in ≥ 90 % of the bins: 75 % (1 seed pair(s)), **missed**"
        in text
    )
    assert "quadruped_arm: full body more accurate than the arm in ≥ 90 % of the bins: – (not finished)" in text


def test_a_runs_evaluation_records_its_training_cost_and_curve(tmp_path):
    from throwlab.reproduce.pipeline import CURVE_POINTS, training_record

    assert training_record(tmp_path) is None
    (tmp_path / "metrics.json").write_text(json.dumps({"iterations": 120, "env_steps": 1597440, "minutes": 7.5}))
    assert training_record(tmp_path) == {"iterations": 120, "env_steps": 1597440, "minutes": 7.5}
    rows = ["iteration,env_steps,throw_error_m,stability"] + [
        f"{i},{13312 * (i + 1)},{'nan' if i == 0 else 4.0 - i / 40},{i / 120}" for i in range(120)
    ]
    (tmp_path / "progress.csv").write_text("\n".join(rows) + "\n")
    curve = training_record(tmp_path)["curve"]
    assert len(curve["env_steps"]) == CURVE_POINTS and curve["env_steps"][0] == 13312.0
    assert curve["env_steps"][-1] == 13312.0 * 120 and curve["throw_error_m"][-1] == pytest.approx(4.0 - 119 / 40)
    assert curve["throw_error_m"][0] is None  # an iteration where no episode ended
    json.dumps(curve, allow_nan=False)


def test_heat_map_difference_averages_seed_pairs_and_counts_bins_the_full_body_wins():
    scale = SCALES["cpu"]

    def heat(e):
        return {"mean_error_m": e}

    maps = {
        "humanoid-general-full-s0": heat([[1.0, 2.0], [3.0, 0.5]]),
        "humanoid-general-arm-s0": heat([[2.0, 1.0], [3.0, 1.0]]),
        "humanoid-general-full-s1": heat([[1.0, 4.0], [1.0, 0.5]]),
        "humanoid-general-arm-s1": heat([[1.0, 1.0], [2.0, 1.0]]),
        # A full-body map without its arm-only partner is no pair.
        "quadruped_arm-general-full-s0": heat([[0.0]]),
    }
    diffs = full_minus_arm(scale, maps)
    assert list(diffs) == ["humanoid"]
    diff, pairs = diffs["humanoid"]
    assert pairs == 2
    # seed 0: [[-1, 1], [0, -0.5]]; seed 1: [[0, 3], [-1, -0.5]]; mean [[-0.5, 2], [-0.5, -0.5]]
    assert np.allclose(diff, [[-0.5, 2.0], [-0.5, -0.5]])
    assert full_wins_share(diff) == 0.75
    assert full_wins_share(np.zeros((2, 2))) == 0.0  # a tie is no win


def test_angle_grid_commands_are_the_bin_centres_repeated_per_throw():
    c = angle_grid_commands(2, 2, 2, 5.0)
    # φ centres π/2, 3π/2; θ̃ centres 0.25, 0.75; φ-major order, each target twice; (θ̃, φ, r) columns.
    expected = [(t, p, 5.0) for p in (math.pi / 2, 3 * math.pi / 2) for t in (0.25, 0.75) for _ in range(2)]
    assert torch.allclose(c, torch.tensor(expected))
    for bad in ((0, 2, 1, 5.0), (2, 2, 0, 5.0), (2, 2, 1, 0.0)):
        with pytest.raises(ValueError, match="angle grid"):
            angle_grid_commands(*bad)


def test_angle_heatmap_counts_a_bin_never_thrown_as_the_whole_distance():
    never = angle_heatmap(_constant_policy(-1.0), r_m=4.0, bins=(2, 1), throws=2, seed=1)
    assert never["mean_error_m"] == [[4.0], [4.0]] and never["bins"] == [2, 1]
    # Dropping the ball at the feet misses a 4 m target by 3–4.5 m, differently per direction.
    drop = np.array(angle_heatmap(_constant_policy(2.0), r_m=4.0, bins=(2, 2), throws=1, seed=1)["mean_error_m"])
    assert drop.shape == (2, 2) and ((drop > 3.0) & (drop < 4.5)).all() and np.ptp(drop) > 0.0


def test_cli_heatmap_draws_full_minus_arm_and_refuses_mismatched_policies(tmp_path, capsys, monkeypatch):
    import throwlab.policies

    policies = {"drop": _constant_policy(2.0), "never-arm": _constant_policy(-1.0, body_mode="arm")}
    monkeypatch.setattr(throwlab.policies, "load_policy", lambda name: policies[name])
    out = tmp_path / "hm"
    args = ["heatmap", "--full", "drop", "--arm", "never-arm", "--r", "4", "--bins", "2", "1", "--throws", "1"]
    assert main([*args, "--out", str(out)]) == 0
    # The arm-only policy never throws: E = r = 4 m in every bin. The full body wins where its dropped
    # ball lands nearer than 4 m to the target.
    full = json.loads((out / "heatmap-full.json").read_text())["mean_error_m"]
    arm = json.loads((out / "heatmap-arm.json").read_text())["mean_error_m"]
    assert arm == [[4.0], [4.0]] and (out / "polar_diff.png").stat().st_size > 0
    wins = 100 * np.mean(np.array(full) < 4.0)
    assert f"full body more accurate at {wins:.0f} % of the 2 bins" in capsys.readouterr().out
    assert main([*args[:7], "--bins", "0", "4", "--out", str(tmp_path / "none")]) == 2
    assert "bins and throws >= 1" in capsys.readouterr().err and not (tmp_path / "none").exists()
    assert main(["heatmap", "--full", "never-arm", "--arm", "never-arm", "--out", str(out)]) == 2
    assert "--full needs a full-body policy" in capsys.readouterr().err
    policies["humanoid"] = load_policy("humanoid-distance-4m")
    assert main(["heatmap", "--full", "humanoid", "--arm", "never-arm", "--out", str(out)]) == 2
    assert "same robot" in capsys.readouterr().err


@pytest.mark.slow
def test_reproduce_smoke_completes_and_resumes(smoke_reproduction, tmp_path, capsys):
    out, first = smoke_reproduction
    out = copy_of(out, tmp_path)
    report = (out / "REPORT.md").read_text()
    for section in ("## Distance task", "## General task", "## Ablations", "## Payload", "figures/distance_error.png"):
        assert section in report
    for method in ("the paper's method", "throwlab's method"):
        assert f"- humanoid, r = 5 m, {method}: the full body is more accurate at **" in report
    assert "## Where throwlab's method stands" in report and "learning_curves.png" in report
    figures = ["distance_error.png", "learning_curves.png"]
    figures += [f"polar_diff_{robot}_{m}.png" for robot in ("humanoid", "quadruped_arm") for m in ("paper", "throwlab")]
    for fig in figures:
        assert (out / "figures" / fig).stat().st_size > 1000
    assert first.count("  training ") == 20
    # A run's heat map and payload evaluation are written right after it, before the next run trains.
    evals = out / "evals"

    def mtime(name: str) -> int:
        return (evals / name).stat().st_mtime_ns

    assert mtime("heatmap-quadruped_arm-general-full-s0.json") < mtime("quadruped_arm-general-arm-s0.json")
    assert mtime("payload-humanoid-distance4-full-s0.json") < mtime("humanoid-distance4-arm-s0.json")
    # The capacity probe (no policy) ran once per robot and joint set; the report quotes its result.
    assert first.count("  probing the throwing capacity") == 4
    cap = json.loads((out / "evals" / "capacity-humanoid-full.json").read_text())
    assert f"{cap['best_distance_m']:.1f} m swinging every joint" in report
    # STATUS.md (written after every run) lists all 20 with the numbers of their evaluation files.
    status = (out / "STATUS.md").read_text()
    assert "20 of 20 training runs finished" in status
    e = json.loads((out / "evals" / "quadruped_arm-distance3-full-s0.json").read_text())["mean"]
    assert (
        f"| quadruped_arm-distance3-full-s0 | {e['mean_throw_error_m']:.3f} ± {e['std_throw_error_m']:.3f} m |"
        in status
    )
    (out / "evals" / "humanoid-general-arm-s0.json").write_text("{broken")
    assert main(["reproduce", "--scale", "smoke", "--out", str(out), "--status"]) == 0
    assert "(unreadable evaluation file humanoid-general-arm-s0.json)" in capsys.readouterr().out
    # A run killed mid-way (checkpoints, no final policy) resumes; finished jobs and evaluations are reused.
    run = out / "runs" / "humanoid-general-arm-s0"
    (run / "policy.pt").unlink()
    (run / "metrics.json").unlink()
    for stale in ("humanoid-general-arm-s0.json", "heatmap-humanoid-general-arm-s0.json"):
        (out / "evals" / stale).unlink()
    assert main(["reproduce", "--scale", "smoke", "--out", str(out)]) == 0
    second = capsys.readouterr().out
    assert "  training " not in second and second.count("  resuming ") == 1 and "probing" not in second
    assert (run / "policy.pt").exists()
    # --report-only trains nothing and writes a partial report from the runs that have finished.
    (run / "policy.pt").unlink()
    (out / "evals" / "humanoid-general-arm-s0.json").unlink()
    assert main(["reproduce", "--scale", "smoke", "--out", str(out), "--report-only"]) == 0
    third = capsys.readouterr().out
    assert "training" not in third and "resuming" not in third
    partial = (out / "REPORT.md").read_text()
    assert "Partial report: 19 of 20 training runs have finished" in partial
    assert "`humanoid-general-arm-s0`" in partial and "## Where and why" in partial
    assert not (out / "evals" / "humanoid-general-arm-s0.json").exists()
    # A clone of results/ has the evaluations but not the runs: the same partial report.
    shutil.rmtree(out / "runs")
    assert main(["reproduce", "--scale", "smoke", "--out", str(out), "--report-only"]) == 0
    capsys.readouterr()

    def tables(text: str) -> list[str]:
        return [line for line in text.splitlines() if not line.startswith("Made by")]

    assert tables((out / "REPORT.md").read_text()) == tables(partial)
    # Continuing the training from that clone retrains only the run whose evaluations are missing.
    assert main(["reproduce", "--scale", "smoke", "--out", str(out)]) == 0
    fourth = capsys.readouterr().out
    assert fourth.count("  training ") == 1 and "  training humanoid-general-arm-s0 " in fourth
    assert fourth.count("not retrained") == 19
    assert "Partial report" not in (out / "REPORT.md").read_text()


@pytest.mark.slow
def test_a_jobs_evaluations_share_one_read_of_its_policy(smoke_reproduction, tmp_path, monkeypatch):
    """The held-out evaluation and the payload one of a job read its policy.pt once, so the
    displacement samples their envs draw from are computed once; the results are those of the sweep."""
    import throwlab.policies as policies
    from throwlab.reproduce.pipeline import run_job
    from throwlab.reproduce.plan import SCALES, train_jobs

    out = copy_of(smoke_reproduction[0], tmp_path)
    job = next(j for j in train_jobs(SCALES["smoke"]) if j.name == "humanoid-distance4-full-s0")
    names = (f"{job.name}.json", f"payload-{job.name}.json")
    before = {name: (out / "evals" / name).read_text() for name in names}
    for name in names:
        (out / "evals" / name).unlink()
    reads = []
    real_load = policies.load_policy
    monkeypatch.setattr(policies, "load_policy", lambda path: reads.append(path) or real_load(path))
    assert set(run_job(job, SCALES["smoke"], out, log=lambda _: None, train=False)) == {"eval", "payload"}
    assert reads == [out / "runs" / job.name / "policy.pt"]
    assert all((out / "evals" / name).read_text() == before[name] for name in names)


def test_a_study_run_that_is_a_job_gives_it_its_evaluation_only_in_the_pipelines_protocol(tmp_path):
    from throwlab.reproduce.plan import job_cfg
    from throwlab.reproduce.reuse import find_reusable, reuse_study_runs

    scale = SCALES["smoke"]
    jobs = {j.name: j for j in train_jobs(scale)}
    job = jobs["throwlab-humanoid-distance4-arm-s0"]
    study = tmp_path / "results" / "a-study"

    def study_run(name, cfg_dict, command, **changes):
        run = study / name
        (run / "eval-8").mkdir(parents=True)
        (run / "config.json").write_text(json.dumps(cfg_dict | {"notes": "prose differs, and does not count"}))
        (run / "metrics.json").write_text(json.dumps({"iterations": 2, "env_steps": 256, "minutes": 0.1}))
        part = {"episodes": 8, "seed": 10000, "domain_randomization": True, "target_r_range_m": [4.0, 4.0]}
        part |= {"mean_throw_error_m": 0.5} | changes
        evaluation = {"command": command, "mean": part | {"sample_actions": False}}
        evaluation["sampled"] = part | {"sample_actions": True}
        (run / "eval-8" / "metrics.json").write_text(json.dumps(evaluation))
        return run

    same = job_cfg(job, scale).to_dict()
    cmd = "throwlab eval --policy runs/x/policy.pt --episodes 8 --seed 10000 --actions both"
    other_seed = job_cfg(jobs["throwlab-humanoid-distance4-arm-s0"], scale).to_dict()
    other_seed["env"] = other_seed["env"] | {"seed": 7}
    study_run("other-seed", other_seed, cmd)  # another config: not the job
    study_run("perturbed", same, cmd + " --perturb kp_scale=0.8")  # not the protocol
    study_run("fewer-targets", same, cmd, episodes=4)  # not the protocol
    good = study_run("good", same, cmd)
    found = find_reusable(list(jobs.values()), scale, [tmp_path / "results"])
    assert set(found) == {job.name} and found[job.name][:2] == (good, good / "eval-8" / "metrics.json")
    evaluation = json.loads((good / "eval-8" / "metrics.json").read_text())
    assert found[job.name][2] == {"mean": evaluation["mean"], "sampled": evaluation["sampled"]}
    # The payload job needs its policy: never taken from a study run, even if its config matched.
    payload_job = jobs["throwlab-humanoid-distance4-full-s0"]
    study_run("payload", job_cfg(payload_job, scale).to_dict(), cmd)
    assert payload_job.name not in find_reusable(list(jobs.values()), scale, [tmp_path / "results"])
    out = tmp_path / "out"
    lines = []
    assert reuse_study_runs(list(jobs.values()), scale, out, [tmp_path / "results"], log=lines.append) == [job.name]
    written = json.loads((out / "evals" / f"{job.name}.json").read_text())
    assert written["mean"]["mean_throw_error_m"] == 0.5 and written["sampled"]["sample_actions"] is True
    # Its training record keeps the study run's config: what tells a later pipeline the presets changed.
    config = json.loads((good / "config.json").read_text())
    assert written["training"] == {"iterations": 2, "env_steps": 256, "minutes": 0.1, "config": config}
    assert written["reused_from"] == str(good) and "its evaluation reused" in lines[0]
    # An evaluation that exists is never replaced ...
    assert reuse_study_runs(list(jobs.values()), scale, out, [tmp_path / "results"]) == []
    # ... unless it is stale (trained for another budget than the job's): then it is retired, and replaced.
    stale = {"training": {"iterations": 1}, "mean": {"mean_throw_error_m": 9.0}}
    (out / "evals" / f"{job.name}.json").write_text(json.dumps(stale))
    assert reuse_study_runs(list(jobs.values()), scale, out, [tmp_path / "results"], log=lines.append) == [job.name]
    retired = stale | {"retired_because": "was trained 1 iterations, the job's budget is 2"}
    assert json.loads((out / "evals" / "stale" / f"{job.name}.json").read_text()) == retired
    assert json.loads((out / "evals" / f"{job.name}.json").read_text())["reused_from"] == str(good)


def test_190_of_200_stable_is_95_percent_and_meets_a_95_percent_bar():
    """Rates are counts over episodes: 190 of 200 stable is 0.95 exactly (a float32 mean gives
    0.9499999881, which failed the robustness benchmark's ≥ 95 % bar), and such a row is survived."""
    from throwlab.robustness import SINGLE_LIMITS, RobustnessRow

    n = 200
    rec = _records(
        torch.tensor([[0.5, 0.0, 4.0]] * n),
        throw_error_m=[0.2] * n,
        release_speed_mps=[6.0] * n,
        miss_m=[[0.0, 0.0, 0.0]] * n,
        target_r_range_m=(4.0, 4.0),
    )
    fell = torch.arange(n) < 10
    rec = dataclasses.replace(rec, stable=~fell, fell=fell, release_command_s=torch.full((n,), 0.5))
    result = summarize_episodes(rec, domain_randomization=True, seed=0, sample_actions=False, actuator_model="")
    assert result.stability_rate == 0.95 and result.fall_rate == 0.05
    assert RobustnessRow("kp_scale=0.8", "gains", result, 1.0, SINGLE_LIMITS).survived is True
    one_more = dataclasses.replace(result, stability_rate=189 / 200)
    assert RobustnessRow("kp_scale=0.8", "gains", one_more, 1.0, SINGLE_LIMITS).survived is False
