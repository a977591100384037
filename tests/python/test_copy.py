"""copy.deepcopy and pickle give an independent world whose future is the original's, bit for
bit, with every feature; copy.copy, which would share the engine, refuses."""

import copy
import math
import pickle

import numpy as np
import pytest

import verletpp as vp
from verletpp import builders


def every_feature(dim: int) -> vp.World:
    world = vp.World(dim=dim, damping=0.1)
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


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("how", ["deepcopy", "pickle"])
def test_a_copy_has_the_same_future_and_its_own_engine(dim, how):
    world = every_feature(dim)
    twin = copy.deepcopy(world) if how == "deepcopy" else pickle.loads(pickle.dumps(world))
    assert twin.state_hash() == world.state_hash()
    assert twin.constraint_counts == world.constraint_counts and twin.settings == world.settings
    np.testing.assert_array_equal(twin.collision_groups, world.collision_groups)
    for _ in range(100):
        world.step(1 / 60)
        twin.step(1 / 60)
        assert twin.state_hash() == world.state_hash()
    twin.positions[0] += 1.0
    assert twin.state_hash() != world.state_hash()          # independent


def test_copy_copy_refuses_to_share_the_engine():
    world = every_feature(2)
    with pytest.raises(TypeError, match="deepcopy"):
        copy.copy(world)


def test_a_straight_3d_joint_and_collision_filters_survive_a_saved_scene(tmp_path):
    """Both were lost or refused before: a rope's straight bend is saved as float32 pi, just
    above math.pi; collision groups and masks were not written at all."""
    world = vp.World(dim=3, gravity=(0.0, 0.0, 0.0))
    rope = builders.rope(world, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0), 5, 0.05, bending_compliance=1e-3)
    pair = world.add_particles([[0.0, 2.0, 0.0], [0.1, 2.0, 0.0]], radius=0.1)
    world.set_collision_filter(pair[:1], group=2, mask=2)      # the overlapping pair ignores each other
    path = vp.save_scene(world, tmp_path / "scene.json")
    again = vp.load_scene(path)
    assert again.angle_constraints["max_angle"].max() == np.float32(math.pi)
    assert len(again.angle_constraints["ids"]) == len(rope["bending"])
    world.step(1 / 60, 100)
    again.step(1 / 60, 100)
    assert again.state_hash() == world.state_hash()
    assert abs(world.positions[world.rows(pair)[1], 0] - 0.1) < 1e-6     # not pushed apart
