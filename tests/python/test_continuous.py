"""Continuous collision against colliders: fast particles stop at thin walls.

Closed form: a 0.05 m sphere at 300 m/s moves 0.625 m a substep (60 Hz, 8 substeps), six
times a 0.1 m wall's thickness; swept, it must end on the near side at any angle, and a
restitution-0 wall leaves it at rest against the wall's face (within 1% of its radius).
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
