"""Constraint types, builders, filtering and events."""

import math

import numpy as np
import pytest

import verletpp as vp
from verletpp import builders


def test_rope_never_exceeds_its_length_and_goes_slack():
    world = vp.World(dim=2, substeps=8)
    made = builders.rope(world, (0, 5), (3, 5), 12, 0.05)          # swings down from horizontal
    ball = world.add_particles((3.3, 5), radius=0.1)               # a ball, 4x a link, on the free end
    world.add_distance_constraints([[made["particles"][-1], ball[0]]], rope=True)
    peak = 0.0
    for _ in range(240):
        world.step(1 / 60)
        peak = max(peak, float(world.constraint_strains().max()))
    # A whip from horizontal at the default 8 substeps x 4 iterations: the Gauss-Seidel
    # residual keeps it within 2% of its length; a rope shorter than its length is slack.
    assert peak < 0.02
    slack = vp.World(dim=2, gravity=(0, 0))
    ends = slack.add_particles([[0, 0], [0.5, 0]], radius=0.05)
    slack.add_distance_constraints([ends], rest_length=1.0, rope=True)
    slack.step(1 / 60, 30)
    assert np.linalg.norm(slack.positions[1] - slack.positions[0]) == pytest.approx(0.5, abs=1e-6)


def test_spring_oscillates_at_sqrt_k_over_m():
    k, m = 40.0, 0.5
    world = vp.World(dim=2, gravity=(0, 0), substeps=32)
    ids = world.add_particles([[0, 0], [1.1, 0]], radius=0.01, mass=[1.0, m], kinematic=np.array([True, False]))
    world.add_springs([ids], stiffness=k, rest_length=1.0)
    dt, xs = 1 / 240, []
    for _ in range(240 * 5):
        world.step(dt)
        xs.append(float(world.positions[1, 0]) - 1.0)
    xs = np.array(xs)
    up = np.nonzero((xs[:-1] < 0) & (xs[1:] >= 0))[0]
    times = (up + -xs[up] / (xs[up + 1] - xs[up])) * dt
    assert np.diff(times).mean() == pytest.approx(2 * math.pi * math.sqrt(m / k), rel=0.02)


def test_damped_spring_loses_amplitude():
    world = vp.World(dim=2, gravity=(0, 0), substeps=16)
    ids = world.add_particles([[0, 0], [1.2, 0]], radius=0.01, kinematic=np.array([True, False]))
    world.add_springs([ids], stiffness=50.0, damping=2.0, rest_length=1.0)
    world.step(1 / 60, 180)
    assert abs(float(world.positions[1, 0]) - 1.0) < 0.01 * 0.2


def _bridge_world(ball_mass):
    world = vp.World(dim=2, substeps=8, iterations=4)
    made = builders.bridge(world, (-4, 0), (4, 0), 15, radius=0.1, mass=0.1, break_strain=0.02)
    if ball_mass:
        world.add_particles((0, 0.6), radius=0.3, mass=ball_mass)
    return world, made


def test_bridge_holds_its_own_weight_and_breaks_under_a_heavy_load():
    world, _ = _bridge_world(None)
    broken = 0
    for _ in range(300):
        world.step(1 / 60)
        broken += len(world.broken_constraints[0])
    assert broken == 0 and world.constraint_strains().max() < 0.02
    world, made = _bridge_world(200.0)
    events = []
    for _ in range(300):
        strains_before = dict(zip(world.distance_constraints["ids"], world.constraint_strains()))
        world.step(1 / 60)
        ids, strains = world.broken_constraints
        events += [(int(i), float(s), strains_before.get(int(i), 0.0)) for i, s in zip(ids, strains)]
    assert events, "a 200 kg ball must break the 2% bridge"
    first_id, first_strain, _ = events[0]
    assert first_strain > 0.02
    assert first_id in set(made["constraints"].tolist())
    assert len(world.distance_constraints["ids"]) == len(made["constraints"]) - len(events)


def test_cloth_pinned_at_two_corners_hangs_within_five_percent():
    world = vp.World(dim=3, substeps=8, iterations=8, damping=0.5)
    made = builders.cloth(world, (0, 3, 0), (2.0, 2.0), (12, 12))
    world.step(1 / 60, 300)
    strains = world.constraint_strains()[: len(made["structural"])]  # rows follow ids in a fresh world
    assert np.isfinite(world.positions).all()
    assert strains.max() < 0.05
    assert world.positions[:, 1].min() < 3.0 - 1.0   # it hangs down


def test_collision_filter_and_constraint_exclusion():
    world = vp.World(dim=2, gravity=(0, 0), substeps=1)
    ids = world.add_particles([[0, 0], [0.1, 0], [5, 0], [5.1, 0], [9, 0], [9.1, 0]], radius=0.2)
    world.set_collision_filter(ids[:2], group=[1, 2], mask=[1, 1])   # 0 ignores group 2
    world.add_distance_constraints([ids[2:4]], collide=False)         # joined, set not to collide
    assert world.find_contacts("grid").tolist() == [[4, 5]]
    assert world.find_contacts("brute_force").tolist() == [[4, 5]]
    world.step(1 / 60)
    x = world.positions
    assert np.linalg.norm(x[1] - x[0]) == pytest.approx(0.1, abs=1e-6)   # never pushed apart
    assert np.linalg.norm(x[5] - x[4]) == pytest.approx(0.4, abs=1e-6)   # the free pair is


def test_pins_follow_moving_targets():
    world = vp.World(dim=2)
    ids = world.add_particles([[0, 0], [0, -0.5]], radius=0.05)
    world.add_distance_constraints([ids])
    pin = world.add_pins(ids[:1])
    for f in range(60):
        world.set_pin_targets(pin, [[f / 60, 0.0]])
        world.step(1 / 60)
    np.testing.assert_allclose(world.positions[0], [59 / 60, 0.0], atol=1e-4)
    world.remove_pins(pin)
    world.step(1 / 60, 10)
    assert world.positions[0, 1] < -0.01      # released, it falls


def test_contact_events_match_brute_force_and_callbacks_run_once_per_frame():
    world = vp.World(dim=2)
    rng = np.random.default_rng(3)
    world.add_particles(rng.uniform(-2, 2, (150, 2)) + [0, 2.5], radius=0.15)
    world.add_box((0, -0.5), (3, 0.5))
    calls, counts = [], []

    def on_frame(w):
        calls.append(1)
        ev = w.contact_events()
        brute = w.find_contacts("brute_force")
        np.testing.assert_array_equal(ev["pairs"], brute)
        x, r = w.positions.astype(np.float64), w.radii.astype(np.float64)
        a, b = w.rows(brute[:, 0]), w.rows(brute[:, 1])
        np.testing.assert_allclose(ev["depths"], r[a] + r[b] - np.linalg.norm(x[a] - x[b], axis=1), atol=1e-6)
        inside = w.collider_distance(x) < r
        assert len(ev["collider_pairs"]) == int(inside.sum())
        np.testing.assert_array_equal(ev["collider_pairs"][:, 0], w.ids[inside])
        counts.append(len(brute))

    world.on_frame(on_frame)
    world.step(1 / 60, 40)
    assert len(calls) == 40 and max(counts) > 0


def test_thread_count_invariance_with_every_constraint_type():
    hashes = []
    for threads in (1, 2):
        world = vp.World(dim=2, threads=threads)
        rng = np.random.default_rng(1)
        world.add_particles(rng.uniform(-8, 8, (5000, 2)) + [0, 10], radius=0.08, material=world.add_material(0.3, 0.2))
        builders.rope(world, (-6, 20), (-2, 20), 20, 0.05)
        builders.chain(world, (2, 20), (6, 20), 20, 0.05)
        builders.bridge(world, (-6, 5), (6, 5), 30, break_strain=0.02)
        builders.cloth(world, (-3, 25), (3, 2), (10, 5))
        springs = world.add_particles([[0, 30], [0.6, 30]], radius=0.05)
        world.add_springs([springs], stiffness=100.0, damping=1.0)
        world.add_pins(springs[:1])
        world.add_half_plane((0, 0), (0, 1))
        world.step(1 / 60, 200)
        hashes.append(world.state_hash())
    assert hashes[0] == hashes[1]
