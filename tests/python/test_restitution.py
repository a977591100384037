"""Restitution means what it says: rebound heights against e^2 times the drop height."""

import numpy as np
import pytest

import verletpp as vp
from verletpp import builders

DROP = 4.4   # m, from the lowest point of the body to the floor


def rebound(dim: int, body: str, restitution: float, **settings) -> float:
    """Height (m) the lowest point of a dropped body reaches after its first landing."""
    world = vp.World(dim=dim, **settings)
    material = world.add_material(friction=0.5, restitution=restitution)
    world.add_box((0.0, -0.5, 0.0)[:dim], (10.0, 0.5, 10.0)[:dim], material=material)
    if body == "sphere":
        ids = world.add_particles([(0.0, DROP + 0.1, 0.0)[:dim]], radius=0.1, material=material)
    elif body == "box":
        ids = builders.box_of_spheres(world, (0.0, DROP + 0.3, 0.0)[:dim], (1.0, 0.6, 0.6)[:dim], 0.1,
                                      material=material)["particles"]
    else:
        ids = builders.tank(world, (0.0, DROP + 0.5), material=material)["particles"]
    rows = world.rows(ids)

    def lowest() -> float:
        return float((world.positions[rows, 1] - world.radii[rows]).min())

    start = lowest()
    heights = []
    for _ in range(240):
        world.step(1 / 60)
        heights.append(lowest())
    heights = np.array(heights)
    landed = int(np.argmax(heights < 0.01 * start))
    assert heights[landed] < 0.01 * start, "the body never reached the floor"
    return float(heights[landed:landed + 60].max()) / start


@pytest.mark.parametrize("restitution", [0.5, 0.8])
@pytest.mark.parametrize("dim", [2, 3])
def test_a_sphere_rebounds_to_e_squared_of_its_drop(dim, restitution):
    assert rebound(dim, "sphere", restitution) == pytest.approx(restitution ** 2, rel=0.05)


@pytest.mark.parametrize("case", [(2, "sphere", {}), (2, "box", {}), (3, "box", {}), (2, "tank", {}),
                                  (2, "box", {"substeps": 16}), (2, "box", {"substeps": 16, "iterations": 12})],
                         ids=["sphere", "box", "box3d", "tank", "box-16-substeps", "box-16x12"])
def test_nothing_bounces_at_restitution_zero(case):
    """Under 2% of the drop height. A shape-matched body used to spring back from the squeeze
    its landing left (13% for the box, 9% for the tank) before its members met the colliders
    in every constraint pass."""
    dim, body, settings = case
    assert rebound(dim, body, 0.0, **settings) < 0.02
