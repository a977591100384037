import math

import numpy as np
import pytest

import verletpp as vp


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
