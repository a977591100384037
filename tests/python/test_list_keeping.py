"""A frame keeps the last frame's contact list while no particle has left its skin
(stats["list_builds"] == 0), and searches again after anything that could make a pair the
list left out touch: a particle moved by hand, an edit, a new substep length."""

import numpy as np
import pytest

import verletpp as vp
from verletpp import builders


def still_lattice(dim, threads=1):
    """Particles at rest on a lattice, 0.5 m apart and 0.1 m in radius, without gravity."""
    world = vp.World(dim=dim, gravity=np.zeros(dim), sleep=False, threads=threads)
    x = np.stack(np.meshgrid(*[np.arange(8) * 0.5] * dim), -1).reshape(-1, dim)
    world.add_particles(x, radius=0.1, material=world.add_material(0.5, 0.0))
    return world


def resting_pile(threads=1):
    """A 2D pile of about 400 particles settled on a floor between two walls."""
    world = vp.World(dim=2, sleep=False, threads=threads, parallel_min_items=1)
    builders.fill(world, ((-1.0, 0.0), (1.0, 2.0)), radius=0.05, material=world.add_material(0.5, 0.1))
    world.add_half_plane((0.0, 0.0), (0.0, 1.0))
    world.add_half_plane((-1.1, 0.0), (1.0, 0.0))
    world.add_half_plane((1.1, 0.0), (-1.0, 0.0))
    return world


def builds(world, frames, dt=1 / 60):
    out = []
    for _ in range(frames):
        world.step(dt)
        out.append(world.stats["list_builds"])
    return out


@pytest.mark.parametrize("dim", [2, 3])
def test_a_still_world_keeps_its_list_and_searches_again_after_a_particle_is_moved(dim):
    world = still_lattice(dim)
    assert builds(world, 3) == [1, 0, 0]
    # Put particle 1 half a radius into particle 0: the kept list has no such pair.
    x = world.positions
    x0 = x[0].copy()
    x[1] = x0 + np.eye(dim)[0] * 0.15
    del x
    world.step(1 / 60)
    assert world.stats["list_builds"] == 1
    # Pushed apart as the same pair alone in a new world is (it stays 0.05 deep if the list missed it).
    alone = vp.World(dim=dim, gravity=np.zeros(dim), sleep=False)
    alone.add_particles([x0, x0 + np.eye(dim)[0] * 0.15], radius=0.1, material=alone.add_material(0.5, 0.0))
    alone.step(1 / 60)
    overlaps = [0.2 - np.linalg.norm(w.positions[1] - w.positions[0]) for w in (world, alone)]
    assert 0.0 < overlaps[1] < 0.04
    assert overlaps[0] == pytest.approx(overlaps[1], rel=1e-4)


@pytest.mark.parametrize("edit", ["material", "filter", "exclusion", "constraint", "add", "velocity", "substep"])
def test_an_edit_makes_the_next_frame_search_again(edit):
    world = still_lattice(2)
    ids = world.ids
    dt = 1 / 60
    assert builds(world, 2) == [1, 0]
    if edit == "material":
        world.set_material(0, friction=0.2)
    elif edit == "filter":
        world.set_collision_filter(ids[:2], group=2, mask=1)
    elif edit == "exclusion":
        world.exclude_collisions([[ids[0], ids[1]]])
    elif edit == "constraint":
        world.add_distance_constraints([[ids[0], ids[1]]])
    elif edit == "add":
        world.add_particles([[10.0, 10.0]], radius=0.1)
    elif edit == "velocity":
        world.set_velocities([[0.0, 0.0]], ids[:1])
    else:
        dt = 1 / 30
    world.step(dt)
    assert world.stats["list_builds"] == 1
    assert builds(world, 1, dt) == [0]


def test_a_kept_list_still_sees_a_pair_close_in():
    # Two particles drift towards each other so slowly that each frame keeps the list, until
    # they touch: they must collide (the pair was in the list, within the room to drift).
    world = vp.World(dim=2, gravity=(0.0, 0.0), sleep=False)
    world.add_particles([[0.0, 0.0], [0.205, 0.0]], radius=0.1, material=world.add_material(0.0, 0.0),
                        velocities=[[0.0005, 0.0], [-0.0005, 0.0]])
    kept = builds(world, 600)
    assert kept.count(0) > 500
    assert np.linalg.norm(world.positions[1] - world.positions[0]) > 0.2 - 0.002
    assert world.velocities[0, 0] <= 0.0 <= world.velocities[1, 0]  # stopped or bounced, not passed through


def test_a_resting_pile_keeps_its_list_and_the_same_bits_at_any_thread_count():
    traces, hashes = [], []
    for threads in (1, 2):
        world = resting_pile(threads)
        traces.append(builds(world, 150))
        hashes.append(world.state_hash())
    assert traces[0] == traces[1]
    assert hashes[0] == hashes[1]
    assert traces[0][-50:] == [0] * 50  # settled: the last 50 frames search nothing


def test_a_pile_that_keeps_its_list_rests_as_one_that_searches_every_frame():
    # Two copies of a settled pile; one gets a no-op edit every frame, which makes it search
    # again. The solve order differs (bits do not match), the physics must not.
    worlds = [resting_pile(), resting_pile()]
    for world in worlds:
        world.step(1 / 60, 100)
    for _ in range(100):
        worlds[1].set_material(0, friction=0.5)
        for world in worlds:
            world.step(1 / 60)
    assert worlds[0].stats["list_builds"] == 0 and worlds[1].stats["list_builds"] == 1
    heights = [w.positions[:, 1].mean() for w in worlds]
    assert heights[0] == pytest.approx(heights[1], abs=0.05 * 0.05)  # within 5% of r
    speeds = [np.linalg.norm(w.velocities, axis=1).max() for w in worlds]
    assert max(speeds) < 0.01


@pytest.mark.parametrize("how", ["snapshot", "deepcopy", "state_only"])
def test_a_copy_of_a_world_that_keeps_its_list_goes_on_with_the_same_bits(how):
    import copy

    world = resting_pile()
    world.step(1 / 60, 150)
    assert world.stats["list_builds"] == 0
    if how == "snapshot":
        twin = vp.World.from_snapshot(world.snapshot())
    elif how == "deepcopy":
        twin = copy.deepcopy(world)
    else:
        twin = resting_pile()
        twin.restore(world.snapshot(state_only=True))
    for _ in range(60):
        world.step(1 / 60)
        twin.step(1 / 60)
        assert twin.state_hash() == world.state_hash()
    assert world.stats["list_builds"] == 0  # and both keep their lists again


def test_turning_on_events_or_threads_mid_run_leaves_the_bits_as_they_were():
    worlds = [resting_pile(), resting_pile()]
    for world in worlds:
        world.step(1 / 60, 120)
    worlds[1].set_settings(threads=2, contact_events=True)
    for world in worlds:
        world.step(1 / 60, 20)
    assert worlds[1].stats["list_builds"] == 0
    assert worlds[0].state_hash() == worlds[1].state_hash()


def test_a_world_with_sleepers_keeps_its_list_and_a_sleeper_it_reaches_still_wakes():
    # A pile falls asleep while one frictionless particle slides towards it at 0.3 m/s: the
    # slider alone moves, a few millimetres a frame, so most frames keep the list.
    world = vp.World(dim=2, threads=1)
    grip = world.add_material(0.5, 0.0)
    world.add_half_plane((0.0, 0.0), (0.0, 1.0), material=grip)
    pile = builders.fill(world, ((-0.6, 0.0), (0.0, 0.3)), radius=0.05, material=grip)
    r = 0.05
    slider = world.add_particles([[1.2, r]], radius=r, material=world.add_material(0.0, 0.0),
                                 velocities=[[-0.3, 0.0]])[0]
    world.step(1 / 60, 150)
    asleep = world.asleep
    assert asleep[: len(pile)].all() and not asleep[slider]
    kept = builds(world, 60)
    assert sum(kept) <= 40, kept  # searching every frame would be 60 (its skin lasts about two)
    # The kept list must still see the slider reach the pile: it wakes the pile and is stopped
    # at its surface, not inside it.
    deepest, woke = 0.0, False
    for _ in range(240):
        world.step(1 / 60)
        woke = woke or not world.asleep[: len(pile)].all()
        x = world.positions
        gap = np.linalg.norm(x[: len(pile)] - x[slider], axis=1).min() - 2 * r
        deepest = max(deepest, -gap)
    assert deepest < 0.02 * r
    assert world.positions[slider][0] > 0.0  # held outside the pile (its right edge is near x = 0)
    assert woke


@pytest.mark.parametrize("dim", [2, 3])
def test_stats_count_the_pairs_in_the_list(dim):
    world = still_lattice(dim)  # 0.5 m apart, 0.1 m in radius: no pair within reach
    world.step(1 / 60)
    assert world.stats["list_pairs"] == 0
    world.add_particles([np.eye(dim)[0] * 0.18], radius=0.1)  # overlaps particle 0 only
    world.step(1 / 60)
    assert world.stats["list_pairs"] == 1 and world.stats["contacts"] == 1
