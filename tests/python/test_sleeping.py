"""Sleeping: islands at rest stop moving until something touches them or the API edits them."""

import numpy as np
import pytest

import verletpp as vp


def settled_pile(n: int = 600, dim: int = 2, **settings) -> vp.World:
    world = vp.pile(n, dim, radius_spread=0.4).build(**settings)
    world.step(1 / 60, 420)
    return world


@pytest.mark.parametrize("dim", [2, 3])
def test_a_settled_pile_falls_asleep_and_then_does_not_change(dim):
    world = settled_pile(dim=dim)
    assert world.asleep.all()
    assert (world.velocities == 0).all()
    before = world.state_hash()
    world.step(1 / 60, 60)
    assert world.state_hash() == before
    assert world.stats["contacts"] == 0      # a world entirely asleep is not even solved


def test_a_sphere_landing_on_a_sleeping_pile_wakes_it_and_it_sleeps_again():
    # 0.5 kg on spheres of about 0.03 kg. (At 5 kg, 160:1, the pile under the ball kept
    # creeping at about 0.1 m/s for 10 s: the soft contacts' mass-ratio limit.)
    world = settled_pile()
    top = float(world.positions[:, 1].max())
    ball = world.add_particles([[0.0, top + 1.0]], radius=0.2, mass=0.5)
    woke_at = None
    for frame in range(120):
        world.step(1 / 60)
        if woke_at is None and not world.asleep[:-1].all():
            woke_at = frame
    assert woke_at is not None and 10 < woke_at < 40     # it falls about 0.8 m first (~25 frames)
    assert world.positions[world.rows(ball)[0], 1] < top + 0.3   # it landed on the pile, not in it
    world.step(1 / 60, 300)
    assert world.asleep.all()


def test_the_search_that_wakes_an_island_gives_it_its_pairs_without_a_second_search():
    # The search passes over two sleepers' pairs; when it wakes their island it puts them back
    # where a second search would have found them: in that frame every touching pair of the
    # woken carries a solved impulse, and the frame searched once.
    world = settled_pile()
    top = float(world.positions[:, 1].max())
    world.add_particles([[0.0, top + 1.0]], radius=0.2, mass=0.5)
    for _ in range(60):
        world.step(1 / 60)
        if not world.asleep[:-1].all():
            break
    awake = set(world.ids[~world.asleep].tolist())
    touching = {tuple(p) for p in world.find_contacts().tolist() if p[0] in awake and p[1] in awake}
    carried = {tuple(sorted(p)) for p in world.contact_impulses()["ids"].tolist()}
    assert len(awake) > 20 and len(touching) > 20
    assert touching <= carried
    assert world.stats["list_builds"] == 1


def test_sleeping_keeps_thread_counts_bit_identical():
    hashes = []
    for threads in (1, 2):
        world = settled_pile(threads=threads, parallel_min_items=1)
        world.add_particles([[0.0, float(world.positions[:, 1].max()) + 1.0]], radius=0.2, mass=0.5)
        trace = []
        for _ in range(90):
            world.step(1 / 60)
            trace.append((world.state_hash(), int(world.asleep.sum())))
        hashes.append(trace)
    assert hashes[0] == hashes[1]
    assert len({n for _, n in hashes[0]}) > 1        # the pile woke and slept again in the trace


def test_the_search_from_the_awake_slots_lists_what_the_forward_search_lists():
    # Where at most a quarter of the slots per thread are awake, only they search (all their
    # neighbours), and the list must be the forward search's, pair for pair and in order. One
    # thread takes that path where the awake are 1/8 to 1/4 of the slots and two threads do
    # not: 100 drops on 600 sleepers start there, wake islands as they land (a wake then
    # searches forward again) and come back to it as they fall asleep.
    traces = []
    for threads in (1, 2):
        world = settled_pile(threads=threads, parallel_min_items=1)
        top = float(world.positions[:, 1].max())
        rng = np.random.default_rng(1)
        drops = np.column_stack([rng.uniform(-1.0, 1.0, 100), top + 0.5 + rng.uniform(0.0, 1.0, 100)])
        world.add_particles(drops, radius=0.05)
        trace = []
        for _ in range(240):
            world.step(1 / 60)
            trace.append((world.state_hash(), int((~world.asleep).sum())))
        traces.append(trace)
    assert traces[0] == traces[1]
    awake = [a for _, a in traces[0]]
    n = 700
    assert sum(n / 8 < a <= n / 4 for a in awake) >= 10   # frames where the two paths differ
    assert max(awake) > n / 4                             # and frames where the drops woke the pile


def test_writing_a_sleeping_particle_wakes_the_world():
    world = settled_pile()
    k = int(np.argmax(world.positions[:, 1]))
    world.positions[k, 1] += 0.5                     # lifted off the top of the pile
    world.step(1 / 60)
    assert not world.asleep[k]
    assert world.velocities[k, 1] < 0                # and falls back
    assert not world.asleep.all()


@pytest.mark.parametrize("edit", ["velocities", "gravity", "wake"])
def test_api_edits_wake_every_island(edit):
    world = settled_pile()
    if edit == "velocities":
        world.set_velocities([[0.0, 1.0]], world.ids[:1])
    elif edit == "gravity":
        world.gravity = (3.0, -9.81)                  # the pile must slide
    else:
        world.wake()
    assert not world.asleep.any()
    world.step(1 / 60, 5)
    assert np.abs(world.velocities).max() > 0


def test_sleep_off_never_sleeps():
    world = settled_pile(sleep=False)
    assert not world.asleep.any()
    assert np.linalg.norm(world.velocities, axis=1).max() < 0.05   # at rest all the same


def test_a_saved_sleeping_pile_loads_asleep_with_the_same_future(tmp_path):
    world = settled_pile(300)
    assert world.asleep.all()
    again = vp.load_scene(vp.save_scene(world, tmp_path / "asleep.json"))
    assert again.asleep.all() and again.state_hash() == world.state_hash()
    for w in (world, again):
        w.add_particles([[0.0, float(w.positions[:, 1].max()) + 0.6]], radius=0.2, mass=0.5)
        w.step(1 / 60, 60)
    assert again.state_hash() == world.state_hash()


def test_bad_sleep_state_is_refused_and_changes_nothing():
    world = settled_pile(200)
    before = world.state_hash()
    with pytest.raises(ValueError, match="slow_time"):
        world.set_sleep_state(np.zeros(len(world), bool), np.full(len(world), -1.0))
    kinematic = vp.World(dim=2)
    kinematic.add_particles([[0.0, 0.0]], radius=0.1, kinematic=True)
    with pytest.raises(ValueError, match="kinematic particle cannot sleep"):
        kinematic.set_sleep_state([True], [1.0])
    assert world.state_hash() == before


def test_a_sleeping_island_keeps_its_carried_impulses_while_another_moves():
    # The list leaves pairs of two sleepers out of its search and carries their impulses
    # as they were: a pile asleep beside something moving keeps exactly the forces it
    # rested with, and waking it keeps it where it is.
    world = settled_pile()
    resting = world.contact_impulses()
    assert len(resting["normal"]) > 500
    mover = world.add_particles([[100.0, 100.0]], radius=0.1, kinematic=True)
    world.set_velocities([[1.0, 0.0]], mover)   # an API edit: wakes the pile for a frame
    world.step(1 / 60, 60)
    assert world.asleep[:-1].all() and world.stats["contacts"] == 0
    asleep = world.contact_impulses()
    before = world.state_hash()
    world.step(1 / 60, 30)
    assert world.asleep[:-1].all()
    after = world.contact_impulses()
    np.testing.assert_array_equal(after["ids"], asleep["ids"])
    np.testing.assert_array_equal(after["normal"], asleep["normal"])
    np.testing.assert_array_equal(after["tangent"], asleep["tangent"])
    pile = world.positions[:-1].copy()
    world.step(1 / 60, 30)
    assert world.state_hash() != before                      # the mover moved...
    np.testing.assert_array_equal(world.positions[:-1], pile)  # ...the pile did not
    # Woken by an edit, the pile starts from those impulses and holds: within 0.5% of r.
    world.set_velocities(np.zeros((1, 2)), mover)
    world.step(1 / 60)
    assert np.abs(world.positions[:-1] - pile).max() < 0.005 * world.radii.min()
