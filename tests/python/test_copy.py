"""copy.deepcopy and pickle give an independent world whose future is the original's, bit for
bit, with every feature; copy.copy, which would share the engine, refuses."""

import copy
import math
import pickle

import numpy as np
import pytest

import verletpp as vp
from conftest import every_feature
from verletpp import builders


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
