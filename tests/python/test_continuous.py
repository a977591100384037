"""Continuous collision: fast particles stop at thin walls and at other particles.

Closed form: a 0.05 m sphere at 300 m/s moves 0.625 m a substep (60 Hz, 8 substeps), six
times a 0.1 m wall's thickness; swept, it must end on the near side at any angle, and a
restitution-0 wall leaves it at rest against the wall's face (within 1% of its radius).
Against particles: a wall of fixed spheres stops it touching the first one it meets
(centre distance = the two radii, within 1%); a free sphere it hits shares its momentum.
"""

import numpy as np
import pytest

import verletpp as vp
from verletpp import geometry


def shoot(dim, angle, continuous=True, speed=300.0, wall=None):
    world = vp.World(dim=dim, gravity=[0.0] * dim, continuous=continuous)
    normal = np.zeros(dim)
    normal[0] = -1.0
    thick = 0.05
    world.add_collider(wall or geometry.box([1.0] + [0.0] * (dim - 1), [thick] + [50.0] * (dim - 1)))
    direction = np.zeros(dim)
    direction[0], direction[1] = np.cos(angle), np.sin(angle)
    ids = world.add_particles([[-1.2] + [0.0] * (dim - 1)], radius=0.05)   # not a whole number of steps away
    world.set_velocities([direction * speed], ids)
    world.step(1 / 60, 10)
    return world


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("angle", [0.0, 0.3, 0.9, 1.3])
def test_a_fast_sphere_never_ends_behind_a_thin_wall(dim, angle):
    world = shoot(dim, angle)
    x = world.positions[0]
    assert x[0] <= 0.95 - 0.05 * 0.99          # the near face, less the radius
    assert x[0] >= 0.95 - 0.05 * 1.01 or angle > 1.2     # against it (a grazing shot may slide off)


@pytest.mark.parametrize("dim", [2, 3])
def test_fast_shots_at_a_thin_shell_from_inside_never_leave_it(dim):
    """Seeded shots from inside a hollow sphere (wall 0.1 m, the particles' diameter) at
    50-600 m/s in any direction: swept, none ends outside; not swept, some do (so the check
    can fail)."""
    shell = geometry.subtraction(geometry.sphere([0.0] * dim, 2.0), geometry.sphere([0.0] * dim, 1.9))
    escaped = {}
    for continuous in (True, False):
        rng = np.random.default_rng(dim)
        count = 0
        for _ in range(150):
            world = vp.World(dim=dim, gravity=[0.0] * dim, continuous=continuous)
            world.add_collider(shell)
            ids = world.add_particles([rng.uniform(-1.0, 1.0, dim)], radius=0.05)
            direction = rng.normal(size=dim)
            world.set_velocities([direction / np.linalg.norm(direction) * rng.uniform(50, 600)], ids)
            world.step(1 / 60, 3)
            count += np.linalg.norm(world.positions[0]) > 1.95
        escaped[continuous] = count
    assert escaped[True] == 0 and escaped[False] > 0, escaped


def test_slow_particles_are_not_swept_so_the_reference_scene_is_unchanged():
    a = vp.load_scene("reference")
    b = vp.load_scene("reference", continuous=False)
    a.step(1 / 60, 120), b.step(1 / 60, 120)
    assert a.state_hash() == b.state_hash()


def sphere_wall(dim, continuous=True):
    """Fixed spheres of 0.05 m, touching, on the plane x = 0 (a line in 2D)."""
    world = vp.World(dim=dim, gravity=[0.0] * dim, continuous=continuous)
    ys = np.arange(-1.0, 1.0001, 0.1)
    grid = np.meshgrid(*[ys] * (dim - 1), indexing="ij")
    wall = np.stack([np.zeros(grid[0].size)] + [g.ravel() for g in grid], axis=1)
    world.add_particles(wall, radius=0.05, kinematic=True)
    return world


def fire(world, speed, angle, bullet=False, start=-0.5):
    dim = world.dim
    direction = np.zeros(dim)
    direction[0], direction[1] = np.cos(angle), np.sin(angle)
    return world.add_particles([[start] + [0.0] * (dim - 1)], radius=0.05, velocities=[direction * speed],
                               bullet=bullet)[0]


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("angle", [0.0, 0.3, -0.6, 1.0])
def test_a_fast_sphere_never_passes_a_wall_of_spheres(dim, angle):
    world = sphere_wall(dim)
    shot = fire(world, 300.0, angle)
    row = world.rows([shot])[0]
    world.step(1 / 60, 1)
    x = world.positions[row]
    assert x[0] < 0.0                         # on the near side
    gaps = np.linalg.norm(world.positions[:row] - x, axis=1) - 0.1
    assert gaps.min() > -0.001                # not inside any of them
    if angle == 0.0:
        assert gaps.min() < 0.001             # head on: stopped touching the one it met
    world.step(1 / 60, 30)
    assert world.positions[row][0] < 0.0


@pytest.mark.parametrize("dim", [2, 3])
def test_without_sweeping_the_same_shot_passes_through(dim):
    world = sphere_wall(dim, continuous=False)
    shot = fire(world, 300.0, 0.3)
    world.step(1 / 60, 1)
    assert world.positions[world.rows([shot])[0]][0] > 1.0


@pytest.mark.parametrize("dim", [2, 3])
def test_a_bullet_is_swept_with_the_world_setting_off(dim):
    world = sphere_wall(dim, continuous=False)
    shot = fire(world, 300.0, 0.3, bullet=True)
    assert world.bullets[world.rows([shot])[0]] and world.bullets.sum() == 1
    world.step(1 / 60, 10)
    assert world.positions[world.rows([shot])[0]][0] < 0.0


@pytest.mark.parametrize("dim", [2, 3])
def test_a_fast_hit_on_a_free_sphere_conserves_momentum(dim):
    """Head on into a free sphere of three times its mass: it stops there, touching; both then
    move on at the common speed (an inelastic impact: m v / (m + M)), total momentum kept."""
    world = vp.World(dim=dim, gravity=[0.0] * dim)
    target = world.add_particles([[0.0] * dim], radius=0.05, mass=3.0)[0]
    shot = fire(world, 300.0, 0.0)
    mass = world.masses[world.rows([shot])[0]]
    before = mass * 300.0
    world.step(1 / 60, 1)
    v = world.velocities
    momentum = world.masses @ v
    np.testing.assert_allclose(momentum[0], before, rtol=1e-4)
    np.testing.assert_allclose(momentum[1:], 0.0, atol=1e-3)
    common = before / (mass + 3.0)
    np.testing.assert_allclose(v[:, 0], common, rtol=0.02)
    x = world.positions
    assert x[world.rows([shot])[0]][0] < x[world.rows([target])[0]][0]


@pytest.mark.parametrize("dim", [2, 3])
def test_a_fast_sphere_into_a_pile_stops_at_its_surface(dim):
    """Fired straight down at 300 m/s onto the top sphere of a settled pile of its own kind
    (radius 0.1): at the end of the frame it hits, it rests on that sphere, its centre one
    diameter above the other's (within a quarter radius), not inside or under the pile. Not
    swept, its first substep (0.625 m) ends it among the layer under the top: the contact
    list's patch finds the spheres it lands among, whose pushes put it back above the top
    (its centre 0.39 m and 0.20 m above the top sphere's in 2D and 3D; 0.2 m is resting on
    it), not through the pile (before the patch it ended over 0.5 m below). (Head-on: a glancing hit at that speed rightly
    deflects the sphere sideways and up, by however much the pile's top leans.)"""
    ends = {}
    for continuous in (True, False):
        world = vp.pile(800 if dim == 2 else 1000, dim).build(continuous=continuous)
        world.step(1 / 60, 240)
        x = np.array(world.positions)
        centre = np.median(x, axis=0)
        column = np.flatnonzero(np.linalg.norm(np.delete(x - centre, 1, axis=1), axis=1) < 0.25)
        highest = column[np.argmax(x[column, 1])]
        top = x[highest, 1]
        start = x[highest].copy()
        start[1] = top + 0.4
        velocity = np.zeros(dim)
        velocity[1] = -300.0
        shot = world.add_particles([start], radius=0.1, velocities=[velocity])[0]
        world.step(1 / 60, 1)
        ends[continuous] = world.positions[world.rows([shot])[0]][1] - top
    assert abs(ends[True] - 0.2) <= 0.025, ends
    assert ends[False] > 0.1, ends


def test_bullet_flags_survive_removal_snapshots_and_scene_files(tmp_path):
    world = sphere_wall(2, continuous=False)
    ids = world.ids
    world.set_bullet(ids[[3, 5, 8]])
    world.set_bullet(ids[5], False)
    world.remove_particles(ids[[0, 1]])
    expected = set(ids[[3, 8]].tolist())
    assert set(world.ids[world.bullets].tolist()) == expected
    copy = vp.World.from_snapshot(world.snapshot())
    assert set(copy.ids[copy.bullets].tolist()) == expected
    path = tmp_path / "bullets.json"
    vp.save_scene(world, path)
    loaded = vp.load_scene(path)
    assert loaded.bullets.sum() == 2 and np.array_equal(loaded.bullets, world.bullets)


def test_bad_bullet_arguments_raise_and_change_nothing():
    world = sphere_wall(2)
    before = world.snapshot()
    with pytest.raises(TypeError, match="bullet"):
        world.set_bullet(world.ids[:2], [1, 0])
    with pytest.raises(ValueError, match="bullet"):
        world.set_bullet(world.ids[:2], [True, False, True])
    with pytest.raises(IndexError, match="ids"):
        world.set_bullet([10**6])
    with pytest.raises(TypeError, match="bullet"):
        world.add_particles([[5.0, 5.0]], radius=0.1, bullet="yes")
    assert world.snapshot() == before
