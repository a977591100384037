"""Physics against closed forms and against the brute-force reference."""

import math

import numpy as np
import pytest

import verletpp as vp
from conftest import random_world, soft_overlap_after


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("origin", [0.0, 1000.0])
def test_free_fall_matches_position_verlet_sum(dim, origin):
    # x_k = x_0 + g h^2 k (k + 1) / 2 for k substeps. At the origin this is exact to float
    # rounding (1e-5 relative); 1 km out the issue asks for 1%.
    world = vp.World(dim=dim, substeps=8)
    world.add_particles(np.full(dim, origin), radius=0.1)
    frames, dt = 60, 1 / 60
    world.step(dt, frames)
    h, k = dt / 8, 8 * frames
    expected = 9.81 * h * h * k * (k + 1) / 2
    drop = origin - float(world.positions[0, 1])
    assert drop == pytest.approx(expected, rel=1e-5 if origin == 0 else 1e-2)
    speed = -float(world.velocities[0, 1])
    assert speed == pytest.approx(9.81 * h * k, rel=1e-4)


def _pair(dim, mass_b, kinematic_b=False):
    world = vp.World(dim=dim, gravity=np.zeros(dim), substeps=1)
    a = np.zeros(dim)
    b = np.zeros(dim)
    b[0], b[1] = 0.3, 0.1
    world.add_particles(a, radius=0.5, mass=1.0)
    world.add_particles(b, radius=0.5, mass=mass_b, kinematic=kinematic_b)
    return world


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("mass_b", [1.0, 4.0])
def test_overlapping_pair_is_pushed_apart_softly_with_centre_of_mass_fixed(dim, mass_b):
    world = _pair(dim, mass_b)
    x0 = world.positions.astype(np.float64).copy()
    com0 = (x0[0] * 1.0 + x0[1] * mass_b) / (1.0 + mass_b)
    world.step(1 / 60, 20)
    x = world.positions.astype(np.float64)
    overlap = 1.0 - np.linalg.norm(x[0] - x[1])
    assert overlap == pytest.approx(soft_overlap_after(1.0 - math.hypot(0.3, 0.1), 1 / 60, 20), abs=1e-5)
    np.testing.assert_allclose((x[0] + x[1] * mass_b) / (1 + mass_b), com0, atol=1e-6)
    # The heavier one moves less, in proportion to the inverse masses.
    moved = np.linalg.norm(x - x0, axis=1)
    assert moved[1] * mass_b == pytest.approx(moved[0], rel=1e-4)


def test_kinematic_particle_is_not_pushed():
    world = _pair(2, 1.0, kinematic_b=True)
    before = world.positions[1].copy()
    world.step(1 / 60, 20)
    np.testing.assert_array_equal(world.positions[1], before)
    overlap = 1.0 - np.linalg.norm(world.positions[0] - world.positions[1])
    assert overlap == pytest.approx(soft_overlap_after(1.0 - math.hypot(0.3, 0.1), 1 / 60, 20), abs=1e-5)


@pytest.mark.parametrize("dim", [2, 3])
def test_coincident_particles_separate_without_nan_and_repeatably(dim):
    hashes = []
    for _ in range(2):
        world = vp.World(dim=dim, gravity=np.zeros(dim), substeps=1)
        world.add_particles(np.ones((2, dim)), radius=0.5)
        world.step(1 / 60)
        x = world.positions
        assert np.all(np.isfinite(x))
        assert 1.0 - np.linalg.norm(x[0] - x[1]) == pytest.approx(soft_overlap_after(1.0, 1 / 60, 1), abs=1e-6)
        hashes.append(world.state_hash())
    assert hashes[0] == hashes[1]


def test_many_coincident_particles_fan_out():
    world = vp.World(dim=2, gravity=(0, 0), substeps=8)
    world.add_particles(np.zeros((20, 2)), radius=0.1)
    world.step(1 / 60, 30)
    x = world.positions
    assert np.all(np.isfinite(x))
    d = np.linalg.norm(x[:, None] - x[None], axis=2) + np.eye(20)
    assert d.min() > 0.2 * 0.95  # all separated to within 5% of touching


def test_chain_converges_to_rest_lengths():
    world = vp.World(dim=2, gravity=(0, -9.81), damping=1.0)
    n = 12
    x = np.column_stack([np.arange(n) * 0.3, np.zeros(n)])
    ids = world.add_particles(x, radius=0.05, kinematic=np.arange(n) == 0)
    world.add_distance_constraints(np.column_stack([ids[:-1], ids[1:]]), rest_length=0.4)
    world.step(1 / 60, 300)
    assert np.abs(world.constraint_strains()).max() < 1e-3


def test_pendulum_period_within_two_percent():
    length, angle, dt = 1.0, 0.1, 1 / 240
    world = vp.World(dim=2, substeps=16)
    ids = world.add_particles([[0, 0], [length * math.sin(angle), -length * math.cos(angle)]], radius=0.01,
                              kinematic=np.array([True, False]))
    world.add_distance_constraints([[ids[0], ids[1]]], rest_length=length)
    xs = []
    for _ in range(240 * 8):
        world.step(dt)
        xs.append(float(world.positions[1, 0]))
    xs = np.array(xs)
    down = np.nonzero((xs[:-1] > 0) & (xs[1:] <= 0))[0]
    times = (down + xs[down] / (xs[down] - xs[down + 1])) * dt
    period = np.diff(times).mean()
    assert period == pytest.approx(2 * math.pi * math.sqrt(length / 9.81), rel=0.02)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("seed", [1, 2, 3])
def test_grid_and_brute_force_find_the_same_contacts(dim, seed):
    world = random_world(dim, 800, 6.0 if dim == 2 else 3.0, 0.25, seed)
    grid = world.find_contacts("grid")
    brute = world.find_contacts("brute_force")
    assert len(grid) > 50
    np.testing.assert_array_equal(grid, brute)


@pytest.mark.parametrize("dim", [2, 3])
def test_grid_and_brute_force_find_the_same_contacts_during_a_run(dim):
    world = random_world(dim, 500, 4.0, 0.25, 9)
    world.add_half_plane(np.full(dim, -4.5) * np.eye(dim)[1], np.eye(dim)[1])
    for _ in range(5):
        world.step(1 / 60, 20)
        np.testing.assert_array_equal(world.find_contacts("grid"), world.find_contacts("brute_force"))


@pytest.mark.parametrize("dim", [2, 3])
def test_grid_and_brute_force_give_the_same_positions_after_100_frames(dim):
    # Isolated overlapping pairs (each particle touches at most one other at a time) at
    # negative coordinates and on cell borders: the order in which pairs are solved cannot
    # matter, so both paths must produce the same bits.
    rng = np.random.default_rng(4)
    centres = np.stack(np.meshgrid(*[np.arange(-5, 5) * 3.0] * dim), -1).reshape(-1, dim)
    offsets = rng.normal(size=centres.shape)
    offsets *= 0.35 / np.linalg.norm(offsets, axis=1, keepdims=True)
    x = np.concatenate([centres, centres + offsets])
    worlds = []
    for method in ("grid", "brute_force"):
        world = vp.World(dim=dim, gravity=np.zeros(dim), broadphase=method)
        world.add_particles(x, radius=0.25, material=world.add_material(0.5, 0.0))
        world.step(1 / 60, 100)
        worlds.append(world)
    np.testing.assert_array_equal(worlds[0].positions, worlds[1].positions)
    assert worlds[0].state_hash() == worlds[1].state_hash()


@pytest.mark.parametrize("dim", [2, 3])
def test_grid_and_brute_force_agree_on_a_pile_statistically(dim):
    # A dense pile is chaotic: solve order changes bits, but not the physics. One pile's mean
    # height moves by up to ~0.03 m (0.2 r) with the order alone (the jammed packing differs),
    # so the test compares the mean over four piles; a grid that missed contacts would sink
    # every pile by far more.
    heights = {"grid": [], "brute_force": []}
    for seed in (5, 6, 7, 8):
        for method in heights:
            world = random_world(dim, 400, 3.0, 0.2, seed, broadphase=method)
            world.add_half_plane(-3.5 * np.eye(dim)[1], np.eye(dim)[1])
            for axis in [0] + ([2] if dim == 3 else []):
                world.add_half_plane(-3.2 * np.eye(dim)[axis], np.eye(dim)[axis])
                world.add_half_plane(3.2 * np.eye(dim)[axis], -np.eye(dim)[axis])
            world.step(1 / 60, 100)
            heights[method].append(world.positions[:, 1].mean())
    assert np.mean(heights["grid"]) == pytest.approx(np.mean(heights["brute_force"]), abs=0.015)


@pytest.mark.parametrize("dim", [2, 3])
def test_thread_count_does_not_change_a_single_bit(dim):
    hashes = []
    for threads in (1, 2, 4):
        # parallel_min_items=1: every loop that can run in parallel does, whatever OMP_WAIT_POLICY says.
        world = random_world(dim, 6000 if dim == 2 else 5000, 25.0 if dim == 2 else 7.0, 0.2, 3, threads=threads,
                             parallel_min_items=1)
        world.add_half_plane(-26 * np.eye(dim)[1], np.eye(dim)[1], material=world.add_material(0.4, 0.2))
        ids = world.ids
        world.add_distance_constraints(np.column_stack([ids[:-1:2], ids[1::2]]), compliance=1e-4)
        world.step(1 / 60, 300 if dim == 2 else 60)
        hashes.append(world.state_hash())
    assert hashes[0] == hashes[1] == hashes[2]
