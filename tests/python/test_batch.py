"""Batch and rollout: N worlds stepped by one call give each world's own bits."""

import numpy as np
import pytest

import verletpp as vp
from conftest import every_feature


def separate_copies(world, n, threads=1):
    data = world.snapshot()
    return [vp.World.from_snapshot(data, threads=threads) for _ in range(n)]


def nudge(worlds):
    """Makes the copies differ: world k's first particle gets k * 0.1 m/s sideways."""
    for k, w in enumerate(worlds):
        v = w.velocities
        v[0, 0] += 0.1 * k
        w.set_velocities(v)


@pytest.mark.parametrize("dim", [2, 3])
def test_a_batch_steps_each_world_as_if_alone(dim):
    base = every_feature(dim, contact_events=True)
    alone, batched = separate_copies(base, 4, threads=2), separate_copies(base, 4)
    nudge(alone), nudge(batched)
    batch = vp.Batch(batched, threads=2)
    batch.step(1 / 60, 60)
    for w in alone:
        w.step(1 / 60, 60)
    np.testing.assert_array_equal(batch.state_hashes(), [w.state_hash() for w in alone])
    assert len(set(batch.state_hashes().tolist())) == 4          # the nudges made them differ
    np.testing.assert_array_equal(batch.positions, np.stack([w.positions for w in alone]))


def test_per_world_parameters_change_only_their_world():
    base = every_feature(2)
    batch = vp.Batch.copies(base, 3)
    untouched = separate_copies(base, 1)[0]
    heavy = separate_copies(base, 1)[0]
    heavy.gravity = (0.0, -20.0)
    batch.set_gravity((0.0, -20.0), worlds=[1])
    batch.set_material(1, restitution=[0.3, 0.3, 0.9])   # material 1 is every_feature's floor (0.3)
    assert batch[2].materials[1][1] == pytest.approx(0.9) and batch[0].materials[1][1] == pytest.approx(0.3)
    batch.step(1 / 60, 30)
    untouched.step(1 / 60, 30)
    heavy.step(1 / 60, 30)
    hashes = batch.state_hashes()
    assert hashes[0] == untouched.state_hash()
    assert hashes[1] == heavy.state_hash() != hashes[0]
    assert hashes[2] != hashes[0]


def test_rollout_records_every_frame():
    base = every_feature(2)
    batch = vp.Batch.copies(base, 2)
    nudge(list(batch))
    reference = separate_copies(base, 2)
    nudge(reference)
    out = vp.rollout(batch, 12, record=("positions", "velocities"))
    assert out["positions"].shape == (2, 12, len(base), 2) and out["positions"].dtype == np.float32
    for t in range(12):
        for k, w in enumerate(reference):
            w.step(1 / 60)
            np.testing.assert_array_equal(out["positions"][k, t], w.positions)
            np.testing.assert_array_equal(out["velocities"][k, t], w.velocities)
    single = vp.rollout(separate_copies(base, 1)[0], 3)
    assert set(single) == {"positions"} and single["positions"].shape == (1, 3, len(base), 2)


def test_restore_resets_chosen_worlds():
    base = every_feature(2)
    start = base.snapshot(state_only=True)
    batch = vp.Batch.copies(base, 3)
    batch.step(1 / 60, 10)
    moved = batch.state_hashes()
    batch.restore(start, worlds=[0, 2])
    hashes = batch.state_hashes()
    assert hashes[0] == hashes[2] == base.state_hash() and hashes[1] == moved[1] != base.state_hash()


def test_bad_batches_and_arguments_raise():
    a = vp.World(dim=2)
    a.add_particles([[0.0, 0.0]], radius=0.1)
    b = vp.World(dim=2)
    b.add_particles([[0.0, 0.0], [1.0, 0.0]], radius=0.1)
    with pytest.raises(ValueError, match="layout"):
        vp.Batch([a, b])
    with pytest.raises(ValueError, match="distinct"):
        vp.Batch([a, a])
    with pytest.raises(ValueError, match="at least one"):
        vp.Batch([])
    batch = vp.Batch.copies(a, 2)
    with pytest.raises(ValueError, match="record"):
        vp.rollout(batch, 2, record=("forces",))
    with pytest.raises(ValueError, match="gravity"):
        batch.set_gravity(np.zeros((3, 2)))
    with pytest.raises(IndexError):
        batch.set_gravity((0.0, 1.0), worlds=[5])
    with pytest.raises(ValueError, match="dt"):
        batch.step(float("nan"))
    batch[1].positions[0, 0] = np.nan                   # one bad world: it raises, the others step
    before = batch[0].state_hash()
    with pytest.raises(ValueError, match="finite"):
        batch.step(1 / 60)
    assert batch[0].state_hash() != before
