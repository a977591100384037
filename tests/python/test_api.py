"""The Python surface: views, ids, stats, and bad input that must leave the world as it was."""

import warnings

import numpy as np
import pytest

import verletpp as vp
from verletpp import _core, builders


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
    assert s["substeps"] == 10   # the default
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
    ("path", lambda w: w.add_long_range_attachments([[0, 2]], path=[[0, 99]])),                   # no such link
    ("path", lambda w: w.add_long_range_attachments([[0, 2]], path=[0, 0, 0])),
    ("particles", lambda w: w.add_long_range_attachments([[1, 1]])),                             # its own anchor
    ("rest_length", lambda w: w.add_long_range_attachments([[0, 2]], rest_length=-1.0)),
    ("pairs", lambda w: w.add_long_range_attachments([[0, 99]])),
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
    ("gravity", lambda w: setattr(w, "gravity", (0, NAN))),
    ("gravity", lambda w: setattr(w, "gravity", (0, 1, 2))),
    ("callback", lambda w: w.on_frame(42)),
    ("callback", lambda w: w.on_events(None)),
    ("callback", lambda w: w.remove_callback(print)),
    ("spacing", lambda w: builders.fill(w, ((0, 5), (1, 6)), 0.1, spacing=0.15)),
    ("lattice", lambda w: builders.fill(w, ((0, 5), (1, 6)), 0.1, lattice="bcc")),
    ("jitter", lambda w: builders.fill(w, ((0, 5), (1, 6)), 0.1, jitter=1.5)),
    ("radius", lambda w: builders.fill(w, ((0, 5), (1, 6)), -0.1)),
    ("region", lambda w: builders.fill(w, ((1, 5), (0, 6)), 0.1)),                 # lo above hi
    ("region", lambda w: builders.fill(w, ((0, 5, 0), (1, 6, 1)), 0.1)),           # 3D corners in 2D
    ("region", lambda w: builders.fill(w, ((0, 5), -1.0), 0.1)),
    ("region", lambda w: builders.fill(w, (0, 5, 1), 0.1)),
    ("bounds", lambda w: builders.fill(w, lambda p: p[:, 0], 0.1)),
    ("bounds", lambda w: builders.fill(w, ((0, 5), (1, 6)), 0.1, bounds=((0, 5), (1, 6)))),
    ("mass", lambda w: builders.fill(w, ((0, 5), (1, 6)), 0.1, mass=-1.0)),
]


@pytest.mark.parametrize("argument,call", BAD_CALLS, ids=[f"{a}-{i}" for i, (a, _) in enumerate(BAD_CALLS)])
def test_bad_input_raises_naming_the_argument_and_changes_nothing(argument, call):
    world, _ = _world()
    world.step(1 / 60, 3)
    def snapshot():
        return (world.state_hash(), len(world), len(world.distance_constraints["ids"]), len(world.colliders),
                len(world.materials), world.settings, len(world.angle_constraints["ids"]),
                len(world.shape_groups["ids"]), len(world.volume_constraints["ids"]), len(world.pins["ids"]),
                len(world.long_range_attachments["ids"]),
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


def test_gravity_is_a_setting_to_read_and_assign():
    world = vp.World(dim=3)
    assert world.gravity == pytest.approx((0.0, -9.81, 0.0))
    world.gravity = np.array([1.0, 0.0, 0.0])
    assert world.settings["gravity"] == pytest.approx([1.0, 0.0, 0.0])
    world.add_particles([0, 0, 0], radius=0.1)
    world.step(1 / 60, 60)
    np.testing.assert_allclose(world.velocities[0], [1.0, 0.0, 0.0], atol=1e-4)


def test_removed_callbacks_stop_and_the_rest_keep_their_order():
    world = vp.World(dim=2)
    world.add_particles([0, 0], radius=0.1)
    calls = []
    first = world.on_frame(lambda w: calls.append("frame"))
    events = world.on_events(lambda e: calls.append("events" if "broken_ids" in e else "no events"))
    last = world.on_frame(lambda w: calls.append("last"))
    world.step(1 / 60, 2)
    assert calls == ["frame", "events", "last"] * 2
    world.remove_callback(first)
    world.remove_callback(events)
    calls.clear()
    world.step(1 / 60, 2)
    assert calls == ["last", "last"]
    with pytest.raises(ValueError, match="not registered"):
        world.remove_callback(first)
    world.remove_callback(last)
    world.step(1 / 60, 1)                       # no callbacks left: the engine runs all frames at once
    assert calls == ["last", "last"]


def test_on_frame_decorates_and_a_bound_method_can_remove_itself():
    world = vp.World(dim=2)

    @world.on_frame
    def count(w):
        count.frames += 1
    count.frames = 0

    class Once:
        calls = 0

        def tick(self, w):
            self.calls += 1
            w.remove_callback(self.tick)        # a new bound method each time: found by ==, not is

    once = Once()
    world.on_frame(once.tick)
    world.step(1 / 60, 3)
    assert (count.frames, once.calls) == (3, 1)


def test_deep_overlaps_warn_once_per_world_at_the_next_step():
    world = vp.World(dim=2)
    world.add_particles([[0, 0], [0.16, 0]], radius=0.1)      # 0.04 deep: less than half a radius
    with warnings.catch_warnings():
        warnings.simplefilter("error", vp.OverlapWarning)
        world.step()
    world.add_particles([[5, 0], [5.05, 0]], radius=0.1)      # these two, 0.15 deep
    for k in range(10):                                        # many small adds, one check at the step
        world.add_particles([10 + k, 0], radius=0.1)
    with pytest.warns(vp.OverlapWarning, match="ids 2 and 3") as caught:
        world.step()
    assert len(caught) == 1
    world.add_particles([[0, 5], [0, 5]], radius=0.1)
    with warnings.catch_warnings():
        warnings.simplefilter("error", vp.OverlapWarning)       # shown once per world
        world.step()


def test_a_new_particle_deep_in_an_old_one_warns_but_pairs_that_cannot_collide_do_not():
    world = vp.World(dim=2)
    world.add_particles([0, 0], radius=0.2)
    world.step()
    world.add_particles([0.05, 0], radius=0.1)
    with pytest.warns(vp.OverlapWarning, match="ids 0 and 1"):
        world.step()

    quiet = vp.World(dim=2)
    quiet.add_particles([[0, 0], [0, 0.01]], radius=0.1, kinematic=True)     # two kinematic: never collide
    builders.rigid_body(quiet, [[3, 0], [3.1, 0], [3.2, 0]], 0.1)           # a clump: its members are excluded
    ids = quiet.add_particles([[6, 0], [6, 0.01]], radius=0.1)
    quiet.set_collision_filter(ids, group=1, mask=0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", vp.OverlapWarning)
        quiet.step()


def test_the_version_has_one_home_pyproject_toml():
    import re
    from pathlib import Path

    pyproject = (Path(__file__).resolve().parents[2] / "pyproject.toml").read_text()
    assert vp.__version__ == re.search(r'^version = "([0-9.]+)"', pyproject, re.M).group(1)
