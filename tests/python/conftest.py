import math

import numpy as np
import pytest

import verletpp as vp
from verletpp import builders


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


def random_world(dim, n, extent, radius, seed, **settings):
    """n particles with radii in [radius/2, radius] in [-extent, extent]^dim; every fifth one
    sits exactly on a cell border (a multiple of the largest diameter)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-extent, extent, (n, dim))
    x[::5] = np.round(x[::5] / (2 * radius)) * (2 * radius)
    world = vp.World(dim=dim, **settings)
    world.add_particles(x, radius=rng.uniform(0.5 * radius, radius, n))
    return world


def soft_overlap_after(depth: float, h: float, substeps: int) -> float:
    """The overlap an isolated pair at rest keeps after `substeps` substeps of length h at the
    default contact settings: the soft step pushes it out by mass_scale * min(bias_rate * depth,
    max_push_speed * h) each substep and the relax leaves no speed behind. Box2D's soft
    constraint coefficients, with omega = 2 pi (0.25 / h) and damping ratio 10."""
    omega = 2 * math.pi * 0.25 / h
    a1 = 2 * 10 + h * omega
    a2 = h * omega * a1
    rate, mass_scale = h * omega / a1, a2 / (1 + a2)
    for _ in range(substeps):
        depth -= mass_scale * min(rate * depth, 3.0 * h)
    return depth


def every_feature(dim: int, **settings) -> vp.World:
    """A world with every kind of particle, constraint, collider and filter, 20 frames in."""
    world = vp.World(dim=dim, damping=0.1, **settings)
    bouncy = world.add_material(friction=0.4, restitution=0.3)
    z = (0.0,) * (dim - 2)
    world.add_box((0.0, -0.5, *z), (8.0, 0.5, *((8.0,) * (dim - 2))), material=bouncy)
    world.add_sphere((3.0, 1.0, *z), 0.5)
    world.add_capsule((-3.0, 1.0, *z), (-2.0, 1.5, *z), 0.2)
    world.add_half_plane((0.0, -2.0, *z), (0.0, 1.0, *z))
    if dim == 2:
        world.add_oriented_box((5.0, 2.0), (0.5, 0.2), angle=0.3)
    rope = builders.rope(world, (-4.0, 6.0, *z), (-1.0, 6.0, *z), 8, 0.05, bending_compliance=1e-3)   # straight: angle pi
    ball = world.add_particles((-0.7, 6.0, *z), radius=0.2, mass=5.0)
    builders.tie(world, rope, ball)
    links = world.add_distance_constraints([[rope["particles"][2], ball[0]]], compliance=1e-4, break_force=500.0,
                                           damping=0.5)
    builders.soft_blob(world, (1.0, 3.0, *z), 0.5, 16)
    builders.box_of_spheres(world, (4.0, 4.0, *z), (0.6,) * dim, 0.1)
    pile = builders.fill(world, ((-1.0, 0.1, *z), (1.0, 1.0, *((0.5,) * (dim - 2)))), 0.1)
    world.set_collision_filter(pile[:5], group=2, mask=2)
    world.add_pins(pile[5:6])
    world.exclude_collisions([[pile[6], pile[7]]])
    assert len(links) == 1
    world.step(1 / 60, 20)
    return world
