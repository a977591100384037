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
