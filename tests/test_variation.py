"""The robot's departures from its model: each injection changes what it names, on real MuJoCo."""

import dataclasses
import math

import mujoco
import numpy as np
import pytest
import torch

from throwlab.sim import PhysicsVariation
from throwlab.sim.mujoco_cpu import MujocoBatchSim
from throwlab.tasks.throw import ThrowEnv, ThrowEnvCfg
from throwlab.tasks.throw.cfg import DomainRandomizationCfg, RobotVariationCfg
from throwlab.tasks.throw.variation import axis_angle_matrix

QUIET = DomainRandomizationCfg(enabled=False)


def _scaled(n: int, **fields) -> PhysicsVariation:
    v = PhysicsVariation.nominal(n)
    return dataclasses.replace(v, **{k: torch.as_tensor(x, dtype=torch.float64) for k, x in fields.items()})


def _actuator_force(model: mujoco.MjModel, joint: str, error_rad: float, qvel: float) -> float:
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, 0)
    a = model.actuator(joint).id
    j = model.joint(joint)
    d.ctrl[a] = d.qpos[j.qposadr[0]] + error_rad
    d.qvel[j.dofadr[0]] = qvel
    mujoco.mj_forward(model, d)
    return float(d.actuator_force[a])


@pytest.mark.parametrize(
    ("robot", "joint"), [("quadruped_arm", "LF_HFE"), ("quadruped_arm", "joint_2"), ("humanoid", "left_knee")]
)
def test_gains_and_torque_limits_scale_the_drives_force(robot, joint):
    """kp × 0.8 → 0.8 kp e; kd × 1.2 → −1.2 kd q̇; torque × 0.8 → saturation at 0.8 τc (a DC motor
    leg, the paper's torque-limited servo arm and the humanoid's motors)."""
    sim = MujocoBatchSim(robot, 3, num_threads=1)
    sim.set_physics(
        torch.arange(3), _scaled(3, kp_scale=[1.0, 0.8, 1.0], kd_scale=[1.0, 1.0, 1.2], torque_scale=[1.0, 1.0, 0.8])
    )
    drive = sim.robot.drives[joint]
    models = [sim.batch.get_model(i) for i in range(3)]
    small = 0.01  # rad: far from any torque limit
    assert _actuator_force(models[1], joint, small, 0.0) == pytest.approx(0.8 * drive.kp_nm_per_rad * small)
    assert _actuator_force(models[2], joint, 0.0, 0.5) == pytest.approx(-1.2 * drive.kd_nms_per_rad * 0.5)
    tau_c = drive.motor.continuous_torque_nm
    assert _actuator_force(models[0], joint, 5.0, 0.0) == pytest.approx(tau_c, rel=1e-4)
    assert _actuator_force(models[2], joint, 5.0, 0.0) == pytest.approx(0.8 * tau_c, rel=1e-4)
    # The model as loaded is untouched: variations are per env and relative to it.
    assert _actuator_force(models[0], joint, small, 0.0) == pytest.approx(drive.kp_nm_per_rad * small)


def test_friction_masses_com_and_ball_are_written_per_env_and_do_not_compound():
    sim = MujocoBatchSim("quadruped_arm", 2, num_threads=1)
    m = sim.model
    v = _scaled(
        2,
        friction_scale=[1.0, 0.5],
        link_mass_scale=[1.0, 1.1],
        base_com_offset_m=[[0, 0, 0], [0.03, -0.03, 0.0]],
        ball_mass_scale=[1.0, 1.3],
        ball_radius_scale=[1.0, 0.9],
    )
    for _ in range(2):  # twice: each write is relative to the model as loaded
        sim.set_physics(torch.arange(2), v)
    nominal, varied = sim.batch.get_model(0), sim.batch.get_model(1)
    floor, foot = m.geom("floor").id, m.geom("LF_foot").id
    assert varied.geom_friction[floor, 0] == pytest.approx(0.5 * m.geom_friction[floor, 0])
    assert varied.geom_friction[foot, 0] == pytest.approx(0.5 * m.geom_friction[foot, 0])
    assert nominal.geom_friction[floor, 0] == m.geom_friction[floor, 0]
    ball = m.body("ball").id
    robot_mass = m.body_subtreemass[1]
    # set_const ran: the subtree masses follow the scaled bodies.
    assert varied.body_subtreemass[1] == pytest.approx(1.1 * robot_mass)
    assert varied.body_mass[ball] == pytest.approx(1.3 * m.body_mass[ball])
    base = m.body(sim.robot.base_body).id
    np.testing.assert_allclose(varied.body_ipos[base] - m.body_ipos[base], [0.03, -0.03, 0.0])
    ball_geom = int(np.flatnonzero(m.geom_bodyid == ball)[0])
    assert varied.geom_size[ball_geom, 0] == pytest.approx(0.9 * m.geom_size[ball_geom, 0])


def test_half_the_friction_makes_a_contact_half_as_grippy():
    """The friction MuJoCo gives the feet's contacts with the floor (the larger of the two geoms')."""
    sim = MujocoBatchSim("quadruped_arm", 2, num_threads=1)
    sim.set_physics(torch.arange(2), _scaled(2, friction_scale=[1.0, 0.5]))
    sim.set_joint_targets(sim.home_joint_pos.expand(2, -1).clone())
    sim.step(4)
    mu = []
    for i in range(2):
        d = sim.batch.get_data(i)
        mu.append(max(float(d.contact.friction[k, 0]) for k in range(d.ncon)))
    assert mu[1] == pytest.approx(0.5 * mu[0])


def _env(variation: RobotVariationCfg, **kw) -> ThrowEnv:
    cfg = ThrowEnvCfg(num_envs=4, num_threads=1, domain_randomization=QUIET, robot_variation=variation, **kw)
    return ThrowEnv(cfg)


def _swing(env: ThrowEnv, steps: int) -> list[torch.Tensor]:
    """The same arm swing in every env (no release): a motion the sensors can lag."""
    actions = []
    for k in range(steps):
        a = torch.zeros(env.num_envs, env.num_actions)
        a[:, :-1] = 0.8 * math.sin(0.4 * k)
        a[:, -1] = -1.0
        actions.append(a)
    return actions


def test_sensor_latency_of_one_control_step_shows_the_previous_steps_readings():
    nominal, late = _env(RobotVariationCfg()), _env(RobotVariationCfg(obs_latency_s=(0.02, 0.02)))
    assert bool((late.variation.obs_latency_steps == 4).all())
    cols = late._measured_cols
    other = torch.tensor([c for c in range(late.layouts["policy"].dim) if c not in set(cols.tolist())])
    previous = nominal.get_observations()["policy"]
    for a in _swing(nominal, 12):
        now = nominal.step(a)[0]["policy"]
        seen = late.step(a)[0]["policy"]
        # The physics is the same; measured terms lag one step, the controller's own do not.
        torch.testing.assert_close(seen[:, cols], previous[:, cols])
        torch.testing.assert_close(seen[:, other], now[:, other])
        previous = now
    assert not torch.equal(previous[:, cols], seen[:, cols])


def test_sensor_latency_below_a_control_step_reads_the_state_between_steps(monkeypatch):
    """5 ms: the joint positions after the third of the four physics steps."""
    env = _env(RobotVariationCfg(obs_latency_s=(0.005, 0.005)))
    recorded = []
    step = env.sim.step

    def recording_step(n):
        out = step(n)
        recorded.append(env.sim.state.joint_pos.clone())
        return out

    monkeypatch.setattr(env.sim, "step", recording_step)
    col = env.layouts["policy"].term("joint_pos_rel")
    for a in _swing(env, 6):
        obs = env.step(a)[0]["policy"]
        expected = (recorded[-2] - env.home_joint_pos).float()
        torch.testing.assert_close(obs[:, col.start : col.stop], expected)


def test_action_latency_of_one_control_step_is_the_same_motion_one_step_later():
    """Targets 20 ms late: the joints move as those of a robot sent home first, then the same actions."""
    late, nominal = _env(RobotVariationCfg(action_latency_s=(0.02, 0.02))), _env(RobotVariationCfg())
    home = torch.zeros(nominal.num_envs, nominal.num_actions)
    home[:, -1] = -1.0
    nominal.step(home)
    moved = False
    for a in _swing(nominal, 10):
        late.step(a)
        torch.testing.assert_close(late.sim.state.joint_pos, nominal.sim.state.joint_pos)
        moved |= not torch.allclose(
            late.sim.state.joint_pos, late.sim.rest_joint_pos.expand_as(late.sim.state.joint_pos), atol=1e-3
        )
        nominal.step(a)
    assert moved


def test_imu_tilt_rotates_the_velocity_reading_and_encoder_offsets_shift_joint_readings():
    nominal = _env(RobotVariationCfg(), observe_body_roll=True)
    tilt = _env(RobotVariationCfg(imu_tilt_rad=(0.035, 0.035), encoder_offset_rad=(0.02, 0.02)), observe_body_roll=True)
    a = _swing(nominal, 3)
    for x in a:
        n_obs, t_obs = nominal.step(x)[0]["policy"], tilt.step(x)[0]["policy"]
    lay = tilt.layouts["policy"]
    v, q, roll = (lay.term(k) for k in ("base_lin_vel_b", "joint_pos_rel", "base_roll"))
    seen, true = t_obs[:, v.start : v.stop], n_obs[:, v.start : v.stop]
    torch.testing.assert_close(seen.norm(dim=1), true.norm(dim=1))  # a rotation
    angle = torch.acos(torch.clamp((seen * true).sum(1) / (seen.norm(dim=1) * true.norm(dim=1)), -1, 1))
    assert bool((angle <= 0.035 + 1e-4).all()) and bool((angle > 0).any())
    offsets = t_obs[:, q.start : q.stop] - n_obs[:, q.start : q.stop]
    torch.testing.assert_close(offsets.abs(), torch.full_like(offsets, 0.02), atol=1e-5, rtol=0)
    err = (t_obs[:, roll.start] - n_obs[:, roll.start]).abs()
    assert bool((err <= 0.035 + 1e-6).all())
    # The critic sees the true state.
    torch.testing.assert_close(tilt.get_observations()["critic"][:, v.start : v.stop], true)


def test_axis_angle_matrix_is_rodrigues():
    r = axis_angle_matrix(
        torch.tensor([[0.0, 0.0, 1.0]], dtype=torch.float64), torch.tensor([math.pi / 2], dtype=torch.float64)
    )
    torch.testing.assert_close(
        r[0] @ torch.tensor([1.0, 0.0, 0.0], dtype=torch.float64), torch.tensor([0.0, 1.0, 0.0], dtype=torch.float64)
    )


def test_a_variation_leaves_the_targets_and_randomisation_draws_as_they_were():
    cfg = ThrowEnvCfg(num_envs=8, num_threads=1)
    a, b = ThrowEnv(cfg), ThrowEnv(dataclasses.replace(cfg, robot_variation=RobotVariationCfg(kp_scale=(0.8, 1.2))))
    torch.testing.assert_close(a.state.command, b.state.command)
    torch.testing.assert_close(a.base_mass_kg, b.base_mass_kg)


def test_link_mass_scale_scales_the_base_and_its_randomised_mass_adds():
    cfg = ThrowEnvCfg(num_envs=4, num_threads=1, robot_variation=RobotVariationCfg(link_mass_scale=(1.1, 1.1)))
    env = ThrowEnv(cfg)
    drawn = ThrowEnv(dataclasses.replace(cfg, robot_variation=RobotVariationCfg())).base_mass_kg
    nominal = env.sim.nominal_base_mass_kg
    torch.testing.assert_close(env.base_mass_kg, drawn + 0.1 * nominal)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("kp_scale", (0.0, 1.0), "kp_scale"),
        ("obs_latency_s", (0.05, 0.01), "low <= high"),
        ("friction_scale", (1.0, float("nan")), "finite"),
        ("obs_latency_s", (0.0, 1.0), "at most 0.2"),
        ("imu_tilt_rad", (0.0, 2.0), "at most 0.5"),
    ],
)
def test_bad_variations_fail_with_one_line(field, value, message):
    with pytest.raises(ValueError, match=message):
        RobotVariationCfg(**{field: value})


def test_variation_round_trips_through_the_config_json():
    cfg = ThrowEnvCfg(robot_variation=RobotVariationCfg(obs_latency_s=(0.0, 0.04), kp_scale=(0.8, 1.2)))
    assert ThrowEnvCfg.from_dict(cfg.to_dict()).robot_variation == cfg.robot_variation
    with pytest.raises(ValueError, match="unknown env.robot_variation keys: latency"):
        ThrowEnvCfg.from_dict({**cfg.to_dict(), "robot_variation": {"latency": [0, 1]}})


def test_a_perturbed_mujoco_robot_reads_late_and_drives_late():
    """The deploy runtime's robot: readings stamped when measured, the latency ago; targets arriving
    after the actuation latency; the tilted IMU and offset encoders in its readings."""
    from throwlab.sim2sim import MujocoRobot

    nominal = MujocoRobot("humanoid")
    late = MujocoRobot("humanoid", variation=RobotVariationCfg(obs_latency_s=(0.02, 0.02)))
    lagging = MujocoRobot("humanoid", variation=RobotVariationCfg(action_latency_s=(0.01, 0.01)))
    swing = nominal.read_state().joint_pos_rad + 0.3
    readings = [nominal.read_state()]
    for robot in (nominal, late, lagging):
        robot.write_joint_targets(swing)
    for _ in range(3):
        for robot in (nominal, late, lagging):
            robot.advance(0.02)
        readings.append(nominal.read_state())
    # 20 ms late: the reading the nominal robot gave one control period before.
    np.testing.assert_allclose(late.read_state().joint_pos_rad, readings[-2].joint_pos_rad)
    assert late.read_state().stamp_s == pytest.approx(late.time_s - 0.02)
    # Targets 10 ms late: the joints lag the nominal robot's.
    moved = np.abs(readings[-1].joint_pos_rad - readings[0].joint_pos_rad).sum()
    lag = np.abs(lagging.read_state().joint_pos_rad - readings[0].joint_pos_rad).sum()
    assert 0 < lag < moved
    sensors = MujocoRobot(
        "humanoid", variation=RobotVariationCfg(imu_tilt_rad=(0.035, 0.035), encoder_offset_rad=(0.02, 0.02))
    )
    true = MujocoRobot("humanoid")
    np.testing.assert_allclose(
        np.abs(sensors.read_state().joint_pos_rad - true.read_state().joint_pos_rad), 0.02, atol=1e-9
    )
    g_seen, g_true = sensors.read_state().projected_gravity_b, true.read_state().projected_gravity_b
    assert math.acos(float(np.clip(g_seen @ g_true, -1, 1))) == pytest.approx(0.035, abs=1e-4)


def test_the_latency_term_observes_each_envs_drawn_latencies():
    """observe_latency: the policy (and the critic) see (sensor, actuation) latency in s, each env's
    draw in whole 5 ms physics steps; the switch off leaves the layouts without it."""
    variation = RobotVariationCfg(obs_latency_s=(0.0, 0.04), action_latency_s=(0.0, 0.02))
    env = _env(variation, observe_latency=True)
    term = env.layouts["policy"].term("latency")
    expected = torch.stack((env.variation.obs_latency_steps, env.variation.action_latency_steps), 1) * 0.005
    for obs in (env.get_observations(), env.step(torch.zeros(env.num_envs, env.num_actions))[0]):
        torch.testing.assert_close(obs["policy"][:, term.start : term.stop], expected.float())
        torch.testing.assert_close(obs["critic"][:, term.start : term.stop], expected.float())
    assert float(expected.std()) > 0
    plain = _env(variation)
    assert "latency" not in [t.name for t in plain.layouts["critic"].terms]


def test_the_spread_moves_each_robot_from_its_model_to_its_draw():
    """spread s: scale 1 + s (drawn − 1), offsets s × drawn, latency round(s × drawn / 5 ms); the
    simulator's model and the latency observation follow; the randomised base mass stays on top."""
    variation = RobotVariationCfg(
        kp_scale=(0.8, 1.2), link_mass_scale=(0.9, 1.1), obs_latency_s=(0.02, 0.04), encoder_offset_rad=(0.02, 0.02)
    )
    env = ThrowEnv(ThrowEnvCfg(num_envs=4, num_threads=1, robot_variation=variation, observe_latency=True))
    full = env.variation
    randomised_kg = env.base_mass_kg - env.sim.nominal_base_mass_kg * full.physics.link_mass_scale
    assert float(randomised_kg.abs().min()) > 0  # the base mass randomisation is on
    m, act = env.sim.model, env.sim.model.actuator("LF_KFE").id
    kp_model = float(m.actuator_gainprm[act, 4] if m.actuator_gainprm[act, 4] else m.actuator_gainprm[act, 0])

    def kp(i: int) -> float:
        g = env.sim.batch.get_model(i).actuator_gainprm[act]
        return float(g[4] if m.actuator_gainprm[act, 4] else g[0])

    env.set_variation_spread(0.5)
    half = env.variation
    torch.testing.assert_close(half.physics.kp_scale, 1 + 0.5 * (full.physics.kp_scale - 1))
    torch.testing.assert_close(half.encoder_offset_rad, 0.5 * full.encoder_offset_rad)
    torch.testing.assert_close(
        half.obs_latency_steps, torch.round(full.obs_latency_steps.double() / 2).long(), atol=1, rtol=0
    )
    assert all(kp(i) == pytest.approx(kp_model * float(half.physics.kp_scale[i])) for i in range(4))
    torch.testing.assert_close(
        env.base_mass_kg, env.sim.nominal_base_mass_kg * half.physics.link_mass_scale + randomised_kg
    )
    term = env.layouts["policy"].term("latency")
    obs = env.step(torch.zeros(env.num_envs, env.num_actions))[0]["policy"]
    torch.testing.assert_close(obs[:, term.start], half.obs_latency_steps.float() * 0.005)

    env.set_variation_spread(0.0)
    assert all(kp(i) == pytest.approx(kp_model) for i in range(4))
    assert (
        bool((env.variation.obs_latency_steps == 0).all()) and float(env.variation.encoder_offset_rad.abs().max()) == 0
    )
    env.set_variation_spread(1.0)
    torch.testing.assert_close(env.variation.physics.kp_scale, full.physics.kp_scale)
    torch.testing.assert_close(env.variation.obs_latency_steps, full.obs_latency_steps)
    with pytest.raises(ValueError, match=r"spread must be in \[0, 1\]"):
        env.set_variation_spread(1.5)


def test_the_teachers_physics_term_observes_each_envs_draw_and_follows_the_spread():
    """observe_robot_physics: (kp, kd, τ, μ, m factors − 1, CoM offset m, ball mass factor − 1) of
    each env's draw in the policy and critic groups; zero on the model; scaled with the spread."""
    variation = RobotVariationCfg(
        kp_scale=(0.8, 1.2), friction_scale=(0.4, 1.5), base_com_offset_m=(0.0, 0.03), ball_mass_scale=(0.7, 1.3)
    )
    env = _env(variation, observe_robot_physics=True)
    term = env.layouts["policy"].term("robot_physics")
    p = env.variation.physics
    # Hand-computed columns of the draw (kd, τ and the link masses are not varied here: 0).
    expected = torch.zeros(env.num_envs, 9)
    expected[:, 0] = (p.kp_scale - 1).float()
    expected[:, 3] = (p.friction_scale - 1).float()
    expected[:, 5:8] = p.base_com_offset_m.float()
    expected[:, 8] = (p.ball_mass_scale - 1).float()
    obs = env.step(torch.zeros(env.num_envs, env.num_actions))[0]
    for group in ("policy", "critic"):
        torch.testing.assert_close(obs[group][:, term.start : term.stop], expected)
    assert float(expected[:, 3].abs().min()) > 0 and float(expected[:, 5:8].abs().max()) <= 0.03
    env.set_variation_spread(0.25)
    obs = env.step(torch.zeros(env.num_envs, env.num_actions))[0]
    torch.testing.assert_close(obs["policy"][:, term.start : term.stop], 0.25 * expected, rtol=1e-5, atol=1e-6)
    env.set_variation_spread(0.0)
    obs = env.step(torch.zeros(env.num_envs, env.num_actions))[0]
    assert float(obs["policy"][:, term.start : term.stop].abs().max()) == 0.0
    assert "robot_physics" not in [t.name for t in _env(variation).layouts["critic"].terms]


def test_a_nominal_share_keeps_that_share_of_robots_at_the_model_and_the_rest_as_drawn():
    """nominal_share p: about p of the envs get the model itself (every factor 1, every offset and
    latency 0, an aligned IMU); every other env's draw is bit for bit the one without it."""
    from throwlab.presets import robust_variation
    from throwlab.tasks.throw import variation

    cfg = dataclasses.replace(robust_variation(), nominal_share=0.0)
    drawn = variation.draw(cfg, 2000, 12, 0.005, seed=3)
    mixed = variation.draw(dataclasses.replace(cfg, nominal_share=0.25), 2000, 12, 0.005, seed=3)
    model = mixed.physics.kp_scale == 1.0
    assert 0.22 < float(model.double().mean()) < 0.28
    rest = ~model
    for name in ("kp_scale", "friction_scale", "base_com_offset_m", "ball_mass_scale"):
        assert torch.equal(getattr(mixed.physics, name)[rest], getattr(drawn.physics, name)[rest])
        nominal = getattr(variation.PhysicsVariation.nominal(2000), name)[model]
        assert torch.equal(getattr(mixed.physics, name)[model], nominal)
    assert torch.equal(mixed.obs_latency_steps[rest], drawn.obs_latency_steps[rest])
    assert int(mixed.obs_latency_steps[model].abs().max()) == 0 == int(mixed.action_latency_steps[model].max())
    assert float(mixed.encoder_offset_rad[model].abs().max()) == 0.0
    torch.testing.assert_close(
        mixed.imu_rotation[model], torch.eye(3, dtype=torch.float64).expand(int(model.sum()), 3, 3)
    )
    with pytest.raises(ValueError, match=r"nominal_share must be in \[0, 1\)"):
        RobotVariationCfg(nominal_share=1.0)
