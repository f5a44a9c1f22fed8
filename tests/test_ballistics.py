"""Ballistics against hand-computed throws, and target conversions."""

import math

import pytest
import torch

from throwlab.ballistics import (
    closest_offset,
    ground_time,
    hitting_velocity,
    landing_distance,
    min_distance,
    miss_components,
    trajectory,
)
from throwlab.targets import (
    cartesian_to_spherical,
    sample_distance_targets,
    sample_general_targets,
    spherical_to_cartesian,
)

G = 9.81


def t(*rows):
    return torch.tensor(rows, dtype=torch.float64)


def test_drag_free_parabola_hits_its_landing_point():
    # From the ground at 45 deg with speed v the range is v^2 / g: v = sqrt(4 g) lands at 4 m.
    v = math.sqrt(4 * G)
    pos, vel = t([0.0, 0.0, 1e-9]), t([v / math.sqrt(2), 0.0, v / math.sqrt(2)])
    assert float(min_distance(pos, vel, t([4.0, 0.0, 0.0]))[0]) == pytest.approx(0.0, abs=1e-6)


def test_landing_distance_of_an_upward_and_a_horizontal_throw():
    g = 9.81
    f64 = dict(dtype=torch.float64)
    # 5 m/s up and 5 m/s forward from 1.25 m: lands after t = (5 + sqrt(25 + 2 g 1.25)) / g, 5 t
    # ahead of the release point, which is 1 m in front of the origin.
    r = landing_distance(
        torch.tensor([1.0, 0.0, 1.25], **f64), torch.tensor([5.0, 0.0, 5.0], **f64), torch.zeros(2), g=g
    )
    assert float(r) == pytest.approx(1.0 + 5.0 * (5.0 + math.sqrt(25.0 + 2 * g * 1.25)) / g, rel=1e-9)
    # Horizontal throw at 3 m/s from 1.25 m: t = sqrt(2 h / g), sideways along y.
    r = landing_distance(
        torch.tensor([0.0, 0.0, 1.25], **f64), torch.tensor([0.0, 3.0, 0.0], **f64), torch.zeros(2), g=g
    )
    assert float(r) == pytest.approx(3.0 * math.sqrt(2.5 / g), rel=1e-9)


def test_closest_offset_of_a_short_and_a_wide_throw_in_the_throw_frame():
    # Horizontal release from h = 1.25 m at 4 m/s: lands at x = 4 sqrt(2 h / g) after the distance
    # to a ground target beyond (or beside) the landing point has fallen all the way.
    h, v = 1.25, 4.0
    x_land = v * math.sqrt(2 * h / G)
    pos, vel = t([0.0, 0.0, h], [0.0, 0.0, h]), t([v, 0.0, 0.0], [v, 0.0, 0.0])
    target = t([x_land + 0.5, 0.0, 0.0], [x_land, 0.3, 0.0])
    off = closest_offset(pos, vel, target)
    assert off.tolist()[0] == pytest.approx([-0.5, 0.0, 0.0], abs=1e-9)
    assert off.tolist()[1] == pytest.approx([0.0, -0.3, 0.0], abs=1e-9)
    assert torch.linalg.vector_norm(off, dim=1).tolist() == pytest.approx(min_distance(pos, vel, target).tolist())
    comp = miss_components(off, pos, target)
    d = math.hypot(x_land, 0.3)
    assert comp.tolist()[0] == pytest.approx([-0.5, 0.0, 0.0], abs=1e-9)  # 0.5 m short
    # To the right of the line from the release point to the target, and a little short along it.
    assert comp.tolist()[1] == pytest.approx([-0.09 / d, -0.3 * x_land / d, 0.0], abs=1e-9)


def test_hitting_velocity_for_a_target_straight_ahead_at_a_known_range():
    """From rest, a target R = 5 m ahead at release height: the minimum-speed throw is at 45° with
    speed √(g R) = 7.0036 m/s, i.e. (√(g R / 2), 0, √(g R / 2)); a target straight up 2 m needs
    v_z = √(2 g h) = 6.264 m/s (the apex) as the nearest to rest, since ‖v(t)‖² = (h/t + g t/2)² is
    least at t = √(2h/g)."""
    v = hitting_velocity(t([0.0, 0.0, 1.0]), t([5.0, 0.0, 1.0]), t([0.0, 0.0, 0.0]))[0]
    assert v.tolist() == pytest.approx([math.sqrt(G * 2.5), 0.0, math.sqrt(G * 2.5)], abs=1e-6)
    v = hitting_velocity(t([0.0, 0.0, 1.0]), t([0.0, 0.0, 3.0]), t([0.0, 0.0, 0.0]))[0]
    assert v.tolist() == pytest.approx([0.0, 0.0, math.sqrt(2 * G * 2.0)], abs=1e-6)


def test_hitting_velocity_is_the_current_one_when_that_already_hits():
    """A 60° throw of 8 m/s from 1 m lands at a point the formula gives; from that state the nearest
    hitting velocity is the throw's own, and a 0.5 m/s error along x shows up as −0.5 m/s."""
    v0 = t([8.0 * math.cos(math.pi / 3), 0.0, 8.0 * math.sin(math.pi / 3)])[0]
    tg = (float(v0[2]) + math.sqrt(float(v0[2]) ** 2 + 2 * G * 1.0)) / G
    target, pos = t([float(v0[0]) * tg, 0.0, 0.0])[0], t([0.0, 0.0, 1.0])[0]
    assert hitting_velocity(pos, target, v0).tolist() == pytest.approx(v0.tolist(), abs=1e-6)
    off = v0 + t([0.5, 0.0, 0.0])[0]
    v = hitting_velocity(pos, target, off)
    assert float(min_distance(pos, v, target)) < 1e-5
    assert float((v - v0).norm()) < 0.5  # nearer than the throw it came from


def test_hitting_velocity_is_the_nearest_of_the_family():
    """Against a dense scan of flight times: no velocity of the family is nearer, and every answer hits."""
    gen = torch.Generator().manual_seed(0)
    n = 200
    pos = torch.rand(n, 3, generator=gen, dtype=torch.float64) + t([0.0, 0.0, 0.5])
    target = 4 * torch.randn(n, 3, generator=gen, dtype=torch.float64)
    target[:, 2] = target[:, 2].abs()
    near = 3 * torch.randn(n, 3, generator=gen, dtype=torch.float64)
    v = hitting_velocity(pos, target, near)
    assert float(min_distance(pos, v, target).max()) < 1e-4
    times = torch.logspace(math.log10(0.05), math.log10(4.0), 20000, dtype=torch.float64)
    family = (target - pos)[:, None, :] / times[None, :, None] + t([0.0, 0.0, G / 2]) * times[None, :, None]
    scan = ((family - near[:, None, :]) ** 2).sum(-1).min(1).values
    assert float((((v - near) ** 2).sum(-1) - scan).max()) < 1e-4


def test_drag_free_parabola_misses_by_the_closest_approach():
    # Horizontal throw from 1.25 m at 2 m/s: lands at x = 2 * sqrt(2 * 1.25 / g) = 1.0096 m.
    pos, vel = t([0.0, 0.0, 1.25]), t([2.0, 0.0, 0.0])
    landing = 2.0 * math.sqrt(2 * 1.25 / G)
    # A target 1 m to the side of the landing point: the closest approach is the landing point.
    e = float(min_distance(pos, vel, t([landing, 1.0, 0.0]))[0])
    assert e == pytest.approx(1.0, abs=1e-6)
    # A target on the arc's apex line: at the release point itself E = 0.
    assert float(min_distance(pos, vel, t([0.0, 0.0, 1.25]))[0]) == pytest.approx(0.0, abs=1e-9)
    # A target above the arc: straight up throw from 1 m at 4.43 m/s peaks at 2 m.
    up = float(min_distance(t([0.0, 0.0, 1.0]), t([0.0, 0.0, math.sqrt(2 * G)]), t([0.0, 0.0, 2.5]))[0])
    assert up == pytest.approx(0.5, abs=1e-6)


def test_exact_minimum_is_the_true_minimum_of_the_flight():
    g = torch.Generator().manual_seed(0)
    n = 200
    pos = torch.rand(n, 3, generator=g, dtype=torch.float64) * torch.tensor([1.0, 1.0, 2.0])
    vel = (torch.rand(n, 3, generator=g, dtype=torch.float64) - 0.5) * 20
    target = (torch.rand(n, 3, generator=g, dtype=torch.float64) - 0.5) * torch.tensor([20.0, 20.0, 4.0])
    e = min_distance(pos, vel, target)
    times = torch.linspace(0, 1, 20001, dtype=torch.float64)[None] * ground_time(pos[:, 2], vel[:, 2], G)[:, None]
    points = (
        pos[:, None]
        + vel[:, None] * times[..., None]
        + 0.5 * torch.tensor([0, 0, -G], dtype=torch.float64) * times[..., None] ** 2
    )
    brute = torch.linalg.vector_norm(points - target[:, None], dim=-1).amin(dim=1)
    assert torch.all(e <= brute + 1e-9)
    assert torch.allclose(e, brute, atol=1e-4)


def test_drag_reduces_range_and_integration_is_within_1_mm():
    v = math.sqrt(16 * G)  # 16 m range without drag
    pos, vel = t([0.0, 0.0, 1e-9]), t([v / math.sqrt(2), 0.0, v / math.sqrt(2)])
    free = trajectory(pos, vel)[0, -1, 0]
    dragged = trajectory(pos, vel, drag=0.02)[0, -1, 0]
    assert float(free) == pytest.approx(16.0, abs=1e-6)
    assert float(dragged) < 14.5
    target = t([16.0, 0.0, 0.0])
    assert float(min_distance(pos, vel, target, drag=0.02)[0]) > 1.5
    g = torch.Generator().manual_seed(1)
    pos = torch.rand(50, 3, generator=g, dtype=torch.float64) + torch.tensor([0.0, 0.0, 0.5])
    vel = (torch.rand(50, 3, generator=g, dtype=torch.float64) - 0.3) * 15
    target = (torch.rand(50, 3, generator=g, dtype=torch.float64) - 0.5) * 10
    coarse = min_distance(pos, vel, target, drag=0.02)
    fine = min_distance(pos, vel, target, drag=0.02, dt=1e-4)
    assert torch.max(torch.abs(coarse - fine)) < 1e-3


@pytest.mark.parametrize("dtype", [torch.float32, torch.float64])
def test_degenerate_inputs_are_finite(dtype):
    pos = torch.tensor([[0, 0, 0], [0, 0, -1], [0, 0, 1], [0, 0, 1], [0, 0, 5], [1e-3, 0, 1e3]], dtype=dtype)
    vel = torch.tensor([[0, 0, 0], [3, 0, 3], [0, 0, 0], [0, 0, 10], [0, 0, 0], [50, 0, 0]], dtype=dtype)
    target = torch.tensor([[1.0, 0.0, 0.0]] * 6, dtype=dtype)
    for drag in (0.0, 0.02):
        e = min_distance(pos, vel, target, drag=drag)
        assert e.dtype == dtype and torch.all(torch.isfinite(e))
        # On or below the ground: the current distance.
        assert float(e[0]) == pytest.approx(1.0) and float(e[1]) == pytest.approx(math.sqrt(2.0), rel=1e-6)
        # Dropped from 1 m with no velocity: lands below the start, 1 m from the target.
        assert float(e[2]) == pytest.approx(1.0, abs=1e-3)
    with pytest.raises(ValueError, match="drag"):
        min_distance(pos, vel, target, drag=-1.0)
    with pytest.raises(ValueError, match="drag"):
        trajectory(pos, vel, drag=-1.0)


def test_spherical_round_trip_and_conventions():
    # theta_tilde = 0, phi = 0: on the ground straight ahead.
    p = spherical_to_cartesian(torch.tensor([0.0]), torch.tensor([0.0]), torch.tensor([4.0]))
    assert torch.allclose(p, torch.tensor([[4.0, 0.0, 0.0]]))
    # theta_tilde = 1: straight up; phi = pi/2: to the left (+y).
    assert torch.allclose(
        spherical_to_cartesian(torch.tensor([1.0]), torch.tensor([0.3]), torch.tensor([2.0])),
        torch.tensor([[0.0, 0.0, 2.0]]),
        atol=1e-6,
    )
    assert torch.allclose(
        spherical_to_cartesian(torch.tensor([0.0]), torch.tensor([math.pi / 2]), torch.tensor([3.0])),
        torch.tensor([[0.0, 3.0, 0.0]]),
        atol=1e-6,
    )
    cmd = sample_general_targets(1000, (1.0, 5.0), generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    theta, phi, r = cartesian_to_spherical(spherical_to_cartesian(cmd[:, 0], cmd[:, 1], cmd[:, 2]))
    assert torch.allclose(theta, cmd[:, 0], atol=1e-9)
    assert torch.allclose(r, cmd[:, 2], atol=1e-9)
    # phi is only defined off the vertical axis.
    ok = cmd[:, 0] < 0.999
    assert torch.allclose(phi[ok], cmd[ok, 1], atol=1e-6)


def test_samplers_respect_ranges_and_reject_bad_ones():
    d = sample_distance_targets(500, (3.0, 8.0), generator=torch.Generator().manual_seed(0))
    assert torch.all(d[:, :2] == 0) and d[:, 2].min() >= 3.0 and d[:, 2].max() <= 8.0
    gen = sample_general_targets(500, (1.0, 5.0), generator=torch.Generator().manual_seed(0))
    assert gen[:, 0].min() >= 0 and gen[:, 0].max() <= 1 and gen[:, 1].max() <= 2 * math.pi
    with pytest.raises(ValueError, match="r range"):
        sample_distance_targets(5, (0.0, 3.0))
    with pytest.raises(ValueError, match="theta_tilde range"):
        sample_general_targets(5, (1.0, 3.0), theta_tilde_range=(0.0, 1.5))
