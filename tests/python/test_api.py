"""The Python surface: views, ids, stats, and bad input that must leave the world as it was."""

import numpy as np
import pytest

import verletpp as vp
from verletpp import _core


def test_the_compiled_module_is_there_and_built_with_openmp():
    assert _core.World2 is not None and _core.World3 is not None
    assert _core.openmp


def _world():
    world = vp.World(dim=2)
    ids = world.add_particles([[0, 0], [1, 0], [2, 0]], radius=0.25)
    world.add_distance_constraints([[ids[0], ids[1]]])
    world.add_box((0, -1), (3, 0.5))
    return world, ids


def test_positions_are_zero_copy_views_owned_by_the_world():
    world, _ = _world()
    view = world.positions
    assert view.dtype == np.float32 and view.shape == (3, 2) and view.flags.c_contiguous
    view[2, 1] = 5.0
    assert world.positions[2, 1] == 5.0
    assert not world.previous_positions.flags.writeable
    with pytest.raises(ValueError):
        world.previous_positions[0, 0] = 1.0
    del world
    assert view[2, 1] == 5.0  # the view keeps the world's memory alive


def test_velocities_round_trip_and_previous_positions_follow():
    world, ids = _world()
    world.set_velocities([[1.0, 2.0]], ids=[ids[2]])
    np.testing.assert_allclose(world.velocities[2], [1.0, 2.0], rtol=1e-6)
    h = world.settings["substeps"] and (1 / 60) / world.settings["substeps"]
    np.testing.assert_allclose(world.positions[2] - world.previous_positions[2], [h, 2 * h], atol=1e-6)


def test_ids_stay_stable_when_particles_are_removed():
    world, ids = _world()
    world.remove_particles([ids[0]])
    assert list(world.ids) == [1, 2]
    assert len(world) == 2
    assert len(world.distance_constraints["ids"]) == 0  # its constraint went with it
    np.testing.assert_array_equal(world.rows([2, 1]), [1, 0])
    new = world.add_particles([5, 5], radius=0.1)
    assert list(new) == [3]
    with pytest.raises(IndexError, match="ids"):
        world.remove_particles([0])


def test_stats_report_counts_and_stage_times():
    world, _ = _world()
    world.step(1 / 60)
    s = world.stats
    assert (s["particles"], s["constraints"], s["colliders"]) == (3, 1, 1)
    assert s["substeps"] == 8
    for stage in ("integrate", "broadphase", "collide_particles", "solve_constraints", "collide_colliders"):
        assert s["time_ms"][stage] >= 0
    assert s["time_ms"]["total"] >= s["time_ms"]["collide_particles"]


def test_changing_dt_keeps_velocity():
    world = vp.World(dim=2, gravity=(0, 0))
    world.add_particles([0, 0], radius=0.1, velocities=[[3.0, 0.0]])
    world.step(1 / 60, 10)
    world.step(1 / 30, 10)
    np.testing.assert_allclose(world.velocities[0], [3.0, 0.0], rtol=1e-5)
    assert float(world.positions[0, 0]) == pytest.approx(3.0 * (10 / 60 + 10 / 30), rel=1e-5)


NAN = float("nan")
BAD_CALLS = [
    ("positions", lambda w: w.add_particles([[0, NAN]], radius=0.1)),
    ("positions", lambda w: w.add_particles([[0, np.inf]], radius=0.1)),
    ("positions", lambda w: w.add_particles(np.zeros((3, 3)), radius=0.1)),
    ("positions", lambda w: w.add_particles([["a", "b"]], radius=0.1)),
    ("radius", lambda w: w.add_particles(np.zeros((2, 2)), radius=[0.1, -0.1])),
    ("radius", lambda w: w.add_particles(np.zeros((2, 2)), radius=0.0)),
    ("radius", lambda w: w.add_particles(np.zeros((2, 2)), radius=[0.1, 0.1, 0.1])),
    ("mass", lambda w: w.add_particles(np.zeros((2, 2)), radius=0.1, mass=-1.0)),
    ("mass", lambda w: w.add_particles(np.zeros((2, 2)), radius=0.1, mass=[1.0, NAN])),
    ("material", lambda w: w.add_particles(np.zeros((2, 2)), radius=0.1, material=7)),
    ("velocities", lambda w: w.add_particles(np.zeros((2, 2)), radius=0.1, velocities=np.zeros((2, 3)))),
    ("dt", lambda w: w.step(0.0)),
    ("dt", lambda w: w.step(-1 / 60)),
    ("dt", lambda w: w.step(NAN)),
    ("frames", lambda w: w.step(1 / 60, -1)),
    ("substeps", lambda w: w.set_settings(substeps=0)),
    ("gravity", lambda w: w.set_settings(gravity=(0, NAN))),
    ("pairs", lambda w: w.add_distance_constraints([[0, 0]])),
    ("pairs", lambda w: w.add_distance_constraints([[0, 99]])),
    ("pairs", lambda w: w.add_distance_constraints([[0, -1]])),
    ("pairs", lambda w: w.add_distance_constraints([0, 1, 2])),
    ("rest_length", lambda w: w.add_distance_constraints([[0, 1]], rest_length=-1)),
    ("compliance", lambda w: w.add_distance_constraints([[0, 1]], compliance=NAN)),
    ("half_extents", lambda w: w.add_box((0, 0), (1, -1))),
    ("center", lambda w: w.add_box((0, 0, 0), (1, 1))),
    ("radius", lambda w: w.add_sphere((0, 0), 0.0)),
    ("normal", lambda w: w.add_half_plane((0, 0), (0, 0))),
    ("rotation", lambda w: w.add_oriented_box((0, 0), (1, 1), [[1, 1], [0, 1]])),
    ("ids", lambda w: w.set_velocities([[0, 0]], ids=[42])),
    ("friction", lambda w: w.add_material(friction=-0.1)),
    ("restitution", lambda w: w.add_material(restitution=1.5)),
    ("contact_events", lambda w: w.set_settings(contact_events=1)),
    ("parallel_min_items", lambda w: w.set_settings(parallel_min_items=2**40)),
    ("threads", lambda w: w.set_settings(threads=-1)),
    ("triples", lambda w: w.add_angle_constraints([[0, 0, 1]])),
    ("triples", lambda w: w.add_angle_constraints([[0, 1, 99]])),
    ("triples", lambda w: w.add_angle_constraints([[0, 1]])),
    ("path", lambda w: w.add_distance_constraints([[0, 2]], path=[[0, 0]])),                      # not long_range
    ("path", lambda w: w.add_distance_constraints([[0, 2]], long_range=True, path=[[0, 99]])),
    ("path", lambda w: w.add_distance_constraints([[0, 2]], long_range=True, path=[0, 0, 0])),
    ("angle", lambda w: w.add_angle_constraints([[0, 1, 2]], angle=NAN)),
    ("max_angle", lambda w: w.add_angle_constraints([[0, 1, 2]], min_angle=1.0, max_angle=0.5)),
    ("max_angle", lambda w: w.add_angle_constraints([[0, 1, 2]], min_angle=-4.0, max_angle=4.0)),
    ("min_angle", lambda w: w.add_angle_constraints([[0, 1, 2]], min_angle=1.0)),
    ("compliance", lambda w: w.add_angle_constraints([[0, 1, 2]], compliance=-1.0)),
    ("stiffness", lambda w: w.add_shape_group([0, 1], stiffness=1.5)),
    ("ids", lambda w: w.add_shape_group([0, 0])),
    ("ids", lambda w: w.add_shape_group([0, 99])),
    ("ids", lambda w: w.add_shape_group([])),
    ("faces", lambda w: w.add_volume_constraint([[0, 1], [1, 2], [2, 0]])),      # collinear: no area
    ("faces", lambda w: w.add_volume_constraint([[0, 0], [0, 1], [1, 0]])),
    ("faces", lambda w: w.add_volume_constraint([[0, 1, 2]])),
    ("faces", lambda w: w.add_volume_constraint([[0, 1], [1, 99], [99, 0]])),
    ("pressure", lambda w: w.add_volume_constraint([[0, 1], [1, 2], [2, 0]], pressure=0.0)),
    ("faces", lambda w: w.add_volume_constraint([[0, 1], [1, 2], [0, 2]], rest_volume=1.0)),   # not a closed ring
    ("rest_volume", lambda w: w.add_volume_constraint([[0, 1], [1, 2], [2, 0]], rest_volume=0.0)),
    ("rest_offsets", lambda w: w.add_shape_group([0, 1], rest_offsets=[[0, 0], [1, 0]])),     # not centred
    ("rest_offsets", lambda w: w.add_shape_group([0, 1], rest_offsets=[[0, 0]])),
    ("rotation", lambda w: w.add_shape_group([0, 1], rotation=[0.5])),                         # without offsets
    ("triples", lambda w: w.add_angle_constraints([[0, 1, 2], [2, 2, 1]])),
]


@pytest.mark.parametrize("argument,call", BAD_CALLS, ids=[f"{a}-{i}" for i, (a, _) in enumerate(BAD_CALLS)])
def test_bad_input_raises_naming_the_argument_and_changes_nothing(argument, call):
    world, _ = _world()
    world.step(1 / 60, 3)
    def snapshot():
        return (world.state_hash(), len(world), len(world.distance_constraints["ids"]), len(world.colliders),
                len(world.materials), world.settings, len(world.angle_constraints["ids"]),
                len(world.shape_groups["ids"]), len(world.volume_constraints["ids"]), len(world.pins["ids"]),
                world.excluded_pairs.tolist())

    before = snapshot()
    with pytest.raises((ValueError, TypeError, IndexError)) as error:
        call(world)
    assert argument in str(error.value)
    assert snapshot() == before


def test_constructor_rejects_bad_settings():
    for kwargs, name in [({"dim": 4}, "dim"), ({"substeps": 0}, "substeps"), ({"iterations": -1}, "iterations"),
                         ({"threads": -2}, "threads"), ({"damping": -1.0}, "damping"), ({"gravity": (0, 1, 2)}, "gravity"),
                         ({"broadphase": "octree"}, "broadphase"), ({"substeps": 2.5}, "substeps")]:
        with pytest.raises((ValueError, TypeError), match=name):
            vp.World(**kwargs)
