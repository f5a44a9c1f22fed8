"""Robot models: actuator counts and groups, masses, joints, names, and the 10 s stand."""

import mujoco
import numpy as np
import pytest

from throwlab.robots.loader import load_model
from throwlab.robots.specs import ROBOTS, get_robot_spec


def test_quadruped_has_19_actuators_in_groups():
    spec = get_robot_spec("quadruped_arm")
    assert (len(spec.body_joints), len(spec.arm_joints), len(spec.hand_joints)) == (12, 6, 1)
    model = load_model(spec)
    assert model.nu == 19
    assert [model.actuator(i).name for i in range(model.nu)] == list(spec.actuated_joints)


def test_humanoid_has_13_actuators_and_no_hip_abduction():
    spec = get_robot_spec("humanoid")
    model = load_model(spec)
    assert model.nu == 13
    assert len(spec.arm_joints) == 3 and len(spec.hand_joints) == 1
    # 12 DoF besides the hand: per leg hip pitch, knee, ankle pitch; per arm shoulder pitch+roll, elbow.
    legs = [j for j in spec.body_joints if "hip" in j or "knee" in j or "ankle" in j]
    assert sorted(legs) == sorted(f"{s}_{j}" for s in ("left", "right") for j in ("hip_pitch", "knee", "ankle_pitch"))
    names = [model.joint(i).name for i in range(model.njnt)]
    assert not [n for n in names if "abd" in n or "hip_roll" in n or "hip_yaw" in n]
    for side in ("left", "right"):
        axis = model.joint(f"{side}_hip_pitch").axis
        np.testing.assert_allclose(axis, [0, 1, 0])


@pytest.mark.parametrize("name", list(ROBOTS))
def test_total_mass_and_ball(name):
    model = load_model(name)
    robot_mass = model.body_subtreemass[model.body(get_robot_spec(name).base_body).id]
    ball = model.body("ball")
    assert ball.mass[0] == pytest.approx(0.058)
    assert model.geom("ball").size[0] == pytest.approx(0.0335)
    if name == "quadruped_arm":
        assert 50.0 <= robot_mass <= 55.0
    else:
        assert 9.0 <= robot_mass <= 14.0


def test_unknown_robot_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown robot 'spot'.*quadruped_arm"):
        get_robot_spec("spot")


def test_every_link_has_collision_geometry():
    for name in ROBOTS:
        model = load_model(name)
        spec = get_robot_spec(name)
        base = model.body(spec.base_body).id
        for b in range(model.nbody):
            in_robot = b == base or model.body_rootid[b] == model.body_rootid[base] and b != 0
            if not in_robot or model.body_mass[b] == 0:
                continue
            colliding = [g for g in range(model.ngeom) if model.geom_bodyid[g] == b and model.geom_contype[g]]
            assert colliding, f"{name}: body {model.body(b).name} has no collision geom"


@pytest.mark.slow
@pytest.mark.parametrize("name", list(ROBOTS))
def test_stands_still_for_10_s_at_home(name):
    spec = get_robot_spec(name)
    model = load_model(spec)
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    total = model.sensor_adr[model.sensor("robot_floor_contacts").id]
    feet = [model.sensor_adr[model.sensor(f"{g}_contacts").id] for g in spec.foot_geoms]
    h0 = data.qpos[2]
    heights, nonfoot = [], 0
    for _ in range(int(10.0 / model.opt.timestep)):
        mujoco.mj_step(model, data)
        heights.append(data.qpos[2])
        nonfoot += (data.sensordata[total] - data.sensordata[feet].sum()) > 0
    assert max(abs(h - h0) for h in heights) < 0.02
    assert nonfoot == 0
    assert np.linalg.norm(data.qpos[:2]) < 0.02  # did not walk away
    assert sum(w.number for w in data.warning) == 0


@pytest.mark.parametrize("name", list(ROBOTS))
def test_home_pose_is_inside_joint_ranges(name):
    from throwlab.robots.loader import joint_ranges

    spec = get_robot_spec(name)
    ranges = joint_ranges(spec)
    assert list(ranges) == list(spec.actuated_joints)
    for joint, (lo, hi) in ranges.items():
        assert lo < hi
        assert lo <= spec.home_joint_pos[joint] <= hi, joint
    assert ranges["joint_2" if name == "quadruped_arm" else "right_elbow"] == pytest.approx(
        (-2.24, 2.24) if name == "quadruped_arm" else (-2.5, 0.0)
    )


def test_a_modified_spec_is_compiled_with_its_own_numbers():
    import dataclasses

    spec = get_robot_spec("humanoid")
    drives = {j: dataclasses.replace(d, kp_nm_per_rad=2 * d.kp_nm_per_rad) for j, d in spec.drives.items()}
    stiff = load_model(dataclasses.replace(spec, drives=drives))
    default = load_model(spec)
    kp = lambda m: m.actuator_gainprm[0, 4]  # noqa: E731  dcmotor controller kp
    assert kp(default) == pytest.approx(40.0) and kp(stiff) == pytest.approx(80.0)


@pytest.mark.parametrize("robot", ["humanoid", "quadruped_arm"])
def test_the_stdlib_joint_ranges_are_mujocos(robot):
    """The deploy contract's limit check reads the MJCF without MuJoCo: the same ranges as compiled."""
    from throwlab.robots import loader, mjcf_ranges

    ours, mujocos = mjcf_ranges.joint_ranges(robot), loader.joint_ranges(robot)
    assert ours.keys() == mujocos.keys()
    for joint, (lo, hi) in mujocos.items():
        assert ours[joint] == pytest.approx((lo, hi), abs=1e-9), joint


def _settle_on_slippery_floor(home_targets: str, friction_scale: float, seconds: float = 3.0):
    """(base height drop (m), largest |tangential| / normal force of a foot contact) after holding
    the home targets with no policy on a floor of ``friction_scale`` × the model's friction."""
    model = load_model(get_robot_spec("quadruped_arm", None, home_targets))
    model.geom_friction[:, 0] *= friction_scale
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key("home").id)
    z0 = data.qpos[2]
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, data)
    ratios = []
    for c in range(data.ncon):
        force = np.zeros(6)
        mujoco.mj_contactForce(model, data, c, force)
        if force[0] > 1.0:
            ratios.append(np.hypot(force[1], force[2]) / force[0])
    return z0 - data.qpos[2], max(ratios)


def test_standing_home_targets_hold_the_quadruped_on_a_slippery_floor_where_its_pose_targets_do_not():
    """``standing`` (the quadruped's default): the body joints' targets are the home pose plus τ/kp,
    τ the torque that balances gravity with vertical foot forces, so the pose stands with no
    friction used, on a floor of 0.3 × the model's friction; the pose's own angles as targets need
    about half the friction cone and the legs splay there (the base sinks by > 0.2 m)."""
    assert get_robot_spec("quadruped_arm").home_targets == "standing"
    drop, ratio = _settle_on_slippery_floor("standing", 0.3)
    assert abs(drop) < 0.005 and ratio < 0.01
    model = load_model(get_robot_spec("quadruped_arm"))
    key = model.key("home")
    spec = get_robot_spec("quadruped_arm")
    for joint in spec.body_joints:  # the legs stand at the home pose itself (within contact compliance)
        assert key.qpos[model.jnt_qposadr[model.joint(joint).id]] == pytest.approx(spec.home_joint_pos[joint], abs=5e-3)
    # The knees carry the most: their targets bend them less than the pose, by τ/kp of tens of N*m.
    assert key.ctrl[spec.actuated_joints.index("LF_KFE")] > spec.home_joint_pos["LF_KFE"] + 0.2
    drop, ratio = _settle_on_slippery_floor("pose", 1.0)
    assert abs(drop) < 0.005 and ratio > 0.4
    drop, _ = _settle_on_slippery_floor("pose", 0.3)
    assert drop > 0.2


def test_standing_home_targets_need_point_feet_and_unknown_ones_are_refused():
    with pytest.raises(ValueError, match="standing home targets need point \\(sphere\\) feet"):
        load_model(get_robot_spec("humanoid", None, "standing"))
    with pytest.raises(ValueError, match="unknown home targets 'crouch'"):
        get_robot_spec("quadruped_arm", None, "crouch")
