"""Colliders: closed-form SDFs, analytic gradients against central differences, push-out."""

import math

import numpy as np
import pytest

import verletpp as vp


def _rotation(dim, angle=0.4):
    r = np.eye(dim)
    r[:2, :2] = [[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]]
    return r


def _box_sdf(p, c, h, r=None):
    local = (p - c) if r is None else (p - c) @ r  # rows: R^T (p - c)
    q = np.abs(local) - h
    return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)


def _segment_sdf(p, a, b, radius):
    t = np.clip(((p - a) @ (b - a)) / ((b - a) @ (b - a)), 0, 1)
    return np.linalg.norm(p - (a + t[:, None] * (b - a)), axis=1) - radius


def shapes(dim):
    c = np.full(dim, 0.5)
    h = np.ones(dim)
    h[0] = 2.0
    a, b = np.full(dim, -0.5), np.ones(dim)
    n = np.ones(dim) / math.sqrt(dim)
    return {
        "box": (lambda w: w.add_box(c, h), lambda p: _box_sdf(p, c, h)),
        "oriented_box": (lambda w: w.add_oriented_box(c, h, _rotation(dim)), lambda p: _box_sdf(p, c, h, _rotation(dim))),
        "sphere": (lambda w: w.add_sphere(a, 1.5), lambda p: np.linalg.norm(p - a, axis=1) - 1.5),
        "capsule": (lambda w: w.add_capsule(a, b, 0.5), lambda p: _segment_sdf(p, a, b, 0.5)),
        "half_plane": (lambda w: w.add_half_plane(np.zeros(dim), n), lambda p: p @ n),
    }


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("shape", list(shapes(2)))
def test_sdf_matches_closed_form_and_gradient_matches_central_differences(dim, shape):
    add, closed_form = shapes(dim)[shape]
    world = vp.World(dim=dim)
    index = add(world)
    p = np.random.default_rng(1).uniform(-4, 4, (500, dim))
    np.testing.assert_allclose(world.collider_distance(p, index), closed_form(p), atol=2e-5)
    g = world.collider_gradient(p, index).astype(np.float64)
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-5)
    eps = 1e-4
    numeric = np.stack([(closed_form(p + eps * e) - closed_form(p - eps * e)) / (2 * eps) for e in np.eye(dim)], 1)
    # Away from creases (where the SDF is not differentiable) the two must agree.
    coarse = np.stack([(closed_form(p + 0.02 * e) - closed_form(p - 0.02 * e)) / 0.04 for e in np.eye(dim)], 1)
    smooth = np.linalg.norm(coarse - numeric, axis=1) < 1e-2
    assert smooth.sum() > 400
    np.testing.assert_allclose(g[smooth], numeric[smooth], atol=1e-3)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("shape", list(shapes(2)))
def test_particle_inside_is_pushed_to_touching(dim, shape):
    add, closed_form = shapes(dim)[shape]
    world = vp.World(dim=dim, gravity=np.zeros(dim), substeps=1)
    add(world)
    inside = {"half_plane": -0.1 * np.ones(dim) / math.sqrt(dim), "capsule": np.full(dim, 0.25) + 0.03 * np.eye(dim)[0]}
    p = inside.get(shape, np.full(dim, 0.5) + 0.3 * np.eye(dim)[1] + 0.1 * np.eye(dim)[0])
    if shape == "sphere":
        p = np.full(dim, -0.5) + 0.2 * np.eye(dim)[0]
    assert closed_form(p[None])[0] < 0
    world.add_particles(p, radius=0.2)
    world.step(1 / 60)
    assert closed_form(world.positions.astype(np.float64))[0] == pytest.approx(0.2, abs=2e-5)


def test_zero_gradient_falls_back_to_a_fixed_normal():
    world = vp.World(dim=2, gravity=(0, 0), substeps=1)
    world.add_sphere((1.0, 2.0), 1.0)
    world.add_particles((1.0, 2.0), radius=0.1)  # exactly at the centre: no direction
    world.step(1 / 60)
    np.testing.assert_allclose(world.positions[0], [1.0, 3.1], atol=1e-6)


@pytest.mark.parametrize("shape", ["box", "oriented_box", "half_plane"])
def test_resting_particle_does_not_sink_over_600_frames(shape):
    world = vp.World(dim=2)
    if shape == "box":
        world.add_box((0, -0.5), (5, 0.5))
    elif shape == "oriented_box":
        world.add_oriented_box((0, -0.5), (5, 0.5), angle=0.0)
    else:
        world.add_half_plane((0, 0), (0, 1))
    world.add_particles((0.0, 0.25), radius=0.25)
    lowest = np.inf
    for _ in range(600):
        world.step(1 / 60)
        lowest = min(lowest, float(world.positions[0, 1]))
    assert lowest == pytest.approx(0.25, abs=1e-5)
    assert abs(float(world.positions[0, 0])) < 1e-6


def test_friction_stops_a_sliding_particle_and_frictionless_keeps_sliding():
    speeds, slid = {}, {}
    for friction in (0.0, 0.5):
        world = vp.World(dim=2)
        m = world.add_material(friction=friction)
        world.add_box((0, -0.5), (100, 0.5), material=m)
        world.add_particles((0, 0.1), radius=0.1, material=m, velocities=[[5.0, 0.0]])
        world.step(1 / 60, 90)
        speeds[friction] = float(world.velocities[0, 0])
        slid[friction] = float(world.positions[0, 0])
    assert speeds[0.0] == pytest.approx(5.0, rel=1e-3)
    # Coulomb: decelerates at mu g = 4.9 m/s^2, stops after 1.02 s, having slid v^2 / (2 mu g).
    assert abs(speeds[0.5]) < 1e-3
    assert slid[0.5] == pytest.approx(25 / (2 * 0.5 * 9.81), rel=0.03)


def test_restitution_bounces_to_e_squared_height():
    world = vp.World(dim=2, substeps=16)
    m = world.add_material(restitution=0.5)
    world.add_half_plane((0, 0), (0, 1), material=m)
    world.add_particles((0, 1.1), radius=0.1, material=m)
    peak, seen_floor = 0.0, False
    for _ in range(150):
        world.step(1 / 120)
        y = float(world.positions[0, 1])
        seen_floor |= y < 0.11
        if seen_floor:
            peak = max(peak, y)
    # Dropped from 1.0 m above contact, it returns e^2 = 25% of the height.
    assert peak - 0.1 == pytest.approx(0.25, rel=0.05)
