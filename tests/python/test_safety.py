"""Nothing a user does from Python reaches freed memory or races the engine: views of the
particle arrays block growth and removal while alive, and a stepping world refuses other calls."""

import gc
import multiprocessing
import threading

import numpy as np
import pytest

import verletpp as vp


def small_world(n=10):
    world = vp.World(dim=2)
    world.add_particles(np.c_[np.arange(n) * 0.3, np.zeros(n)], radius=0.1)
    return world


@pytest.mark.parametrize("name", ["positions", "previous_positions", "displacements", "radii", "inverse_masses",
                                  "particle_materials"])
def test_a_live_view_blocks_adding_and_removing_particles_and_nothing_changes(name):
    world = small_world()
    before = (world.state_hash(), len(world))
    view = getattr(world, name)
    with pytest.raises(BufferError, match="view"):
        world.add_particles([[5.0, 5.0]], radius=0.1)
    with pytest.raises(BufferError, match="view"):
        world.remove_particles([0])
    assert (world.state_hash(), len(world)) == before
    del view
    world.add_particles([[5.0, 5.0]], radius=0.1)
    world.remove_particles([0])
    assert len(world) == 10


def test_a_slice_of_a_view_keeps_it_alive_and_reads_and_writes_the_engine():
    world = small_world()
    part = world.positions[2:4]
    part[:, 1] = 7.0                                   # writing goes to the engine
    assert world.positions[2, 1] == 7.0 and world.positions[3, 1] == 7.0
    with pytest.raises(BufferError):
        world.add_particles([[5.0, 5.0]], radius=0.1)
    copy = np.array(part)                               # a copy holds nothing
    del part
    gc.collect()
    world.add_particles(np.random.default_rng(0).random((1000, 2)) * 50 + 100, radius=0.1)   # grows, moves memory
    assert copy[0, 1] == 7.0 and len(world) == 1010
    fresh = world.positions
    assert fresh.shape == (1010, 2) and fresh[2, 1] == 7.0


def test_a_view_keeps_its_world_alive():
    view = small_world().positions        # the world has no other reference
    gc.collect()
    assert view.shape == (10, 2) and view[1, 0] == pytest.approx(0.3)


CALLS = {
    "step": lambda w: w.step(1 / 60),
    "add_particles": lambda w: w.add_particles([[0.0, 50.0]], radius=0.1),
    "remove_particles": lambda w: w.remove_particles([0]),
    "positions": lambda w: w.positions,
    "contact_events": lambda w: w.contact_events(),
    "find_contacts": lambda w: w.find_contacts(),
    "state_hash": lambda w: w.state_hash(),
    "add_distance_constraints": lambda w: w.add_distance_constraints([[0, 1]]),
    "set_settings": lambda w: w.set_settings(substeps=4),
}


@pytest.mark.filterwarnings("ignore::verletpp.OverlapWarning")   # a random spawn, on purpose
@pytest.mark.parametrize("call", sorted(CALLS))
def test_calls_from_another_thread_while_stepping_raise_and_change_nothing(call):
    """While a 20k-particle world steps 40 frames in a second thread, twenty tries of each call
    from this thread are refused with RuntimeError; afterwards the world's hash equals that of
    the same world stepped alone, so nothing slipped in."""
    x = np.random.default_rng(1).random((20_000, 2)) * [100, 40]

    def build():
        w = vp.World(dim=2)
        w.add_particles(x, radius=0.1)
        w.step(1 / 60)          # the overlap check of the first step happens here, not in the thread
        return w

    alone = build()
    alone.step(1 / 60, 40)
    for attempt in range(5):        # a busy machine may run the whole step before this thread looks
        world = build()
        runner = threading.Thread(target=world.step, args=(1 / 60, 40))
        runner.start()
        while runner.is_alive():    # wait until the step holds the world
            try:
                world.state_hash()
            except RuntimeError:
                break
        tries = refused = 0
        while runner.is_alive() and tries < 20:
            tries += 1
            try:
                CALLS[call](world)
            except RuntimeError as error:
                assert "stepping in another thread" in str(error)
                refused += 1
        runner.join()
        assert refused == tries
        if tries:
            break
    assert tries > 0
    assert world.state_hash() == alone.state_hash()


def _two_thread_pile_hash(frames=15):
    world = vp.World(dim=2, sleep=False, threads=2, parallel_min_items=1)
    world.add_particles(np.c_[np.arange(64) % 8 * 0.21, np.arange(64) // 8 * 0.21 + 0.2], radius=0.1)
    world.add_half_plane((0.0, 0.0), (0.0, 1.0))
    world.step(1 / 60, frames)
    return world.state_hash()


def _hash_in_child(queue):
    queue.put(_two_thread_pile_hash())


def test_a_forked_child_steps_on_threads_of_its_own():
    # The parent's worker threads do not exist in a forked child: it must make its own
    # instead of waiting on them (a hang) or reusing their state.
    expected = _two_thread_pile_hash()
    context = multiprocessing.get_context("fork")
    queue = context.Queue()
    child = context.Process(target=_hash_in_child, args=(queue,))
    child.start()
    child_hash = queue.get(timeout=120)
    child.join(timeout=60)
    assert child.exitcode == 0
    assert child_hash == expected


HANG_PRONE = r"""
import numpy as np, verletpp as vp
for dim in (2, 3):
    w = vp.World(dim=dim)
    w.add_particles(np.c_[np.arange(2.0), np.zeros((2, dim - 1))], radius=0.1)
    before = w.state_hash()
    for bad in (np.inf, -np.inf, np.nan):
        w.positions[1, 0] = bad
        for call in (lambda: w.step(1 / 60), w.find_contacts):
            try:
                call()
                print("accepted", dim, bad)
            except ValueError as error:
                assert "particle 1" in str(error) and "not finite" in str(error), error
        w.positions[1, 0] = 1.0
    assert w.state_hash() == before
    for dt in (1e20, 1e30, 1001.0, 1e-45, 1e-7):
        huge = vp.World(dim=dim)
        huge.add_particles(np.c_[np.arange(2.0), np.zeros((2, dim - 1))], radius=0.1)
        start = huge.state_hash()
        try:
            huge.step(dt)
            print("accepted dt", dt)
        except ValueError as error:            # refused up front: a frame's motion stays in float range
            assert "dt must be in [1e-06, 1000]" in str(error), error
        assert huge.state_hash() == start
print("done")
"""


def test_non_finite_positions_and_huge_steps_raise_instead_of_hanging():
    """A position of inf or NaN (written through the view) used to make the broadphase loop
    forever; now step and find_contacts refuse it naming the particle, and leave the world
    as it was. Run in a child process so that a regression fails here instead of hanging."""
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", HANG_PRONE], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["done"]


@pytest.mark.parametrize("dim", [2, 3])
def test_values_past_float32_range_are_refused(dim):
    """Found by the fuzzer (and the issue's probe): these were accepted and turned into inf or
    NaN a few frames later, or made a frame never end. Each is refused naming its argument and
    leaves the world as it was."""
    world = vp.World(dim=dim)
    z = (0.0,) * (dim - 2)
    a, b = world.add_particles([[0.0, 0.0, *z], [1.0, 0.0, *z]], radius=0.1)
    pin = world.add_pins([a])[0]
    world.step(1 / 60)
    before = world.state_hash(), len(world), world.constraint_counts, world.settings
    calls = {
        "positions": lambda: world.add_particles([[1e30, 0.0, *z]], radius=0.1),
        "radius": lambda: world.add_particles([[5.0, 0.0, *z]], radius=1e30, mass=1.0),
        "velocities": lambda: world.set_velocities([[1e30, 0.0, *z]], [b]),
        "targets": lambda: world.set_pin_targets([pin], [[0.0, 1e30, *z]]),
        "center": lambda: world.add_box((1e30, 0.0, *z), (1.0,) * dim),
        "half_extents": lambda: world.add_box((0.0, -2.0, *z), (1e30,) * dim),
        "compliance": lambda: world.add_distance_constraints([[a, b]], compliance=1e38),
        "rest_length": lambda: world.add_distance_constraints([[a, b]], rest_length=1e30),
        "substeps": lambda: world.set_settings(substeps=10**9),
        "iterations": lambda: world.set_settings(iterations=10**9),
        "threads": lambda: world.set_settings(threads=100_000),
        "gravity": lambda: world.set_settings(gravity=(0.0, -1e30, *z)),
    }
    for name, call in calls.items():
        with pytest.raises(ValueError, match=name):
            call()
        assert (world.state_hash(), len(world), world.constraint_counts, world.settings) == before, name
    world.positions[1, 0] = 1e30                       # through the view: refused by the next step
    with pytest.raises(ValueError, match="particle 1 is not finite or out of range"):
        world.step(1 / 60)


@pytest.mark.parametrize("dim", [2, 3])
def test_conflicting_angle_constraints_stay_bounded(dim):
    """Two targets on one joint have no solution; their corrections used to lengthen the arms
    every pass (a straight-line step turns an arm and stretches it) and reached 1e20 m in four
    frames. Now the pair flails, chaotically, within tens of metres (a hundred and more once
    continuous collision sweeps its fast arms against each other), never running away."""
    world = vp.World(dim=dim, gravity=(0.0,) * dim)
    z = (0.0,) * (dim - 2)
    a, b, c = world.add_particles([[1.0, 0.0, *z], [0.0, 0.0, *z], [0.0, 1.0, *z]], radius=0.1)
    world.add_angle_constraints([[a, b, c], [a, b, c]], angle=[0.5, 2.5])
    for _ in range(10):
        world.step(1 / 60, 30)
        assert np.isfinite(world.positions).all() and np.abs(world.positions).max() < 1000.0
