"""Snapshots: World.snapshot / restore / from_snapshot give back a moment and its future bit
for bit, and bad bytes never change or crash a world."""

import numpy as np
import pytest

import verletpp as vp
from conftest import every_feature
from verletpp import builders


def hashes(world, frames):
    out = []
    for _ in range(frames):
        world.step(1 / 60)
        out.append(world.state_hash())
    return out


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("threads", [1, 2])
def test_a_world_from_a_snapshot_has_the_same_future(dim, threads):
    world = every_feature(dim, contact_events=True, threads=threads)
    twin = vp.World.from_snapshot(world.snapshot(), threads=3 - threads)   # the other thread count
    assert twin.state_hash() == world.state_hash()
    assert twin.settings["threads"] == 3 - threads
    for _ in range(120):
        world.step(1 / 60)
        twin.step(1 / 60)
        assert twin.state_hash() == world.state_hash()
    mine, theirs = twin.contact_events(), world.contact_events()
    for name in ("pairs", "began", "ended", "collider_pairs", "depths"):
        np.testing.assert_array_equal(mine[name], theirs[name])
    np.testing.assert_array_equal(twin.asleep, world.asleep)
    assert twin.constraint_counts == world.constraint_counts


@pytest.mark.parametrize("dim", [2, 3])
def test_a_sleeping_pile_restored_sleeps_and_wakes_the_same(dim):
    world = vp.World(dim=dim)
    z = (0.0,) * (dim - 2)
    rough = world.add_material(friction=0.8)
    world.add_box((0.0, -0.5, *z), (3.0, 0.5, *((3.0,) * (dim - 2))), material=rough)
    builders.fill(world, ((-0.5, 0.1, *z), (0.5, 0.6, *((0.3,) * (dim - 2)))), 0.1, material=rough)
    world.step(1 / 60, 240)
    assert world.asleep.all()
    twin = vp.World.from_snapshot(world.snapshot())
    ball = [w.add_particles((0.0, 1.5, *z), radius=0.1)[0] for w in (world, twin)]   # lands and wakes the pile
    assert ball[0] == ball[1]
    assert hashes(twin, 120) == hashes(world, 120)
    np.testing.assert_array_equal(twin.asleep, world.asleep)


@pytest.mark.parametrize("state_only", [False, True])
def test_restore_returns_a_world_to_its_moment(state_only):
    world = every_feature(2, contact_events=True)
    data = world.snapshot(state_only=state_only)
    moment = world.state_hash()
    future = hashes(world, 60)
    view = world.positions                 # the same layout: views stay valid and see the restore
    world.restore(data)
    assert world.state_hash() == moment
    np.testing.assert_array_equal(view, world.positions)
    assert hashes(world, 60) == future


def test_a_full_snapshot_of_another_layout_replaces_the_world():
    world = every_feature(2)
    other = vp.World(dim=2)
    other.add_particles([[0.0, 0.0]], radius=0.1)
    world_future = hashes(every_feature(2), 30)
    other.restore(world.snapshot())
    assert other.state_hash() == world.state_hash() and len(other) == len(world)
    assert hashes(other, 30) == world_future


def test_another_layout_refuses_with_live_views_or_a_state_only_snapshot():
    world = every_feature(2)
    other = vp.World(dim=2)
    other.add_particles([[0.0, 0.0], [1.0, 0.0]], radius=0.1)
    before = other.state_hash()
    view = other.positions
    with pytest.raises(BufferError, match="view"):
        other.restore(world.snapshot())
    del view
    with pytest.raises(ValueError, match="layout"):
        other.restore(world.snapshot(state_only=True))
    assert other.state_hash() == before and len(other) == 2


def test_a_snapshot_of_a_2d_world_of_spheres_is_compact():
    world = vp.World(dim=2)
    side = 100
    g = np.stack(np.meshgrid(np.arange(side), np.arange(side)), axis=-1).reshape(-1, 2) * 0.3
    world.add_particles(g, radius=0.1)
    world.step(1 / 60)
    n = len(world)
    full, state = len(world.snapshot()) / n, len(world.snapshot(state_only=True)) / n
    assert full < 64, full
    assert state < 32, state


def test_bad_bytes_raise_and_leave_the_world_unchanged():
    world = every_feature(2)
    data = world.snapshot()
    before = world.state_hash(), len(world), world.constraint_counts
    corrupted = bytearray(data)
    corrupted[len(data) // 2] ^= 0x10
    for bad in (b"", b"not a snapshot", data[:20], data[: len(data) // 2], data[:-1], bytes(corrupted), data + b"\0"):
        with pytest.raises(ValueError, match="snapshot"):
            world.restore(bad)
        assert (world.state_hash(), len(world), world.constraint_counts) == before
    with pytest.raises(ValueError, match="3D"):
        world.restore(every_feature(3).snapshot())
    with pytest.raises(TypeError, match="bytes"):
        world.restore("a string")
    assert (world.state_hash(), len(world), world.constraint_counts) == before


def _fnv1a(data: bytes, start: int = 0, state: int = 0xCBF29CE484222325) -> int:
    for byte in data[start:]:
        state = ((state ^ byte) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return state


def test_a_forged_constraint_joining_a_particle_to_itself_is_refused():
    """add_distance_constraints refuses such a row, and so must restore: the solve moves
    four rows of a colour at once and assumes each joins two particles."""
    world = vp.World(dim=2)
    world.add_particles([(0.0, 1.0), (0.5, 1.0)])
    world.add_distance_constraints([(0, 1)])
    body = bytearray(world.snapshot()[:-8])
    count = (1).to_bytes(8, "little")
    pair = count + (0).to_bytes(4, "little") + count + (1).to_bytes(4, "little")  # arrays a and b
    at = bytes(body).find(pair)
    assert at > 0 and bytes(body).find(pair, at + 1) == -1
    body[at + len(pair) - 4] = 0  # b = a
    forged = bytes(body) + _fnv1a(bytes(body)).to_bytes(8, "little")
    target = vp.World(dim=2)
    before = target.state_hash(), len(target)
    with pytest.raises(ValueError, match="itself"):
        target.restore(forged)
    assert (target.state_hash(), len(target)) == before


def test_forged_snapshots_with_a_valid_checksum_never_crash():
    """Random bytes changed and the checksum redone: restore either raises ValueError and
    leaves the world as it was, or gives a world that steps (or refuses to) cleanly."""
    world = vp.World(dim=2, contact_events=True)
    world.add_box((0.0, -0.5), (3.0, 0.5))
    rope = builders.rope(world, (-1.0, 2.0), (0.0, 2.0), 6, 0.05, bending_compliance=1e-3)
    builders.soft_blob(world, (1.0, 1.0), 0.3, 8)
    builders.box_of_spheres(world, (-1.0, 1.0), (0.3, 0.3), 0.08)
    world.add_pins(rope["particles"][:1])
    world.step(1 / 60, 10)
    body = world.snapshot()[:-8]
    prefix = [0xCBF29CE484222325]
    for byte in body:
        prefix.append(((prefix[-1] ^ byte) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF)
    rng = np.random.default_rng(7)
    target = vp.World(dim=2)
    raised = 0
    for position in rng.integers(8, len(body), 300):
        forged = bytearray(body)
        forged[position] ^= int(rng.integers(1, 256))
        checksum = _fnv1a(bytes(forged), int(position), prefix[position])
        data = bytes(forged) + checksum.to_bytes(8, "little")
        before = target.state_hash(), len(target)
        try:
            target.restore(data)
        except ValueError:
            raised += 1
            assert (target.state_hash(), len(target)) == before
            continue
        try:
            target.step(1 / 60, 2)
        except ValueError:
            pass
        target = vp.World(dim=2)
    assert raised > 0
