"""A particle that a contact kicks within a frame outruns the skin its list gave it (the skins
predict each particle's motion from its speed at the search); the patch pairs it with what it
meets before the next search, so it stops at a neighbour the list left out, as a world that
searches every substep sees it."""

import numpy as np
import pytest

import verletpp as vp


def kicked_row(dim, substeps=8, threads=1, broadphase="grid", far_speed=0.0):
    """A heavy sphere (20 kg) at 5 m/s about to hit B, 0.1 m in radius, which rests 0.03 m from
    C. Both B and C are at rest at the search, so their skins (0.01 m each) leave the pair
    B-C out; the hit gives B 4.8 m/s, 0.07 m within the frame. 200 resting spheres far away
    keep the mean motion (which the skins are measured against) near zero. No gravity,
    no friction, no bounce. `far_speed`: the far spheres fly at that speed (along -y)
    instead, so the mean motion is theirs."""
    world = vp.World(dim=dim, gravity=np.zeros(dim), sleep=False, substeps=substeps, threads=threads,
                     parallel_min_items=1, broadphase=broadphase)
    row = np.zeros((3, dim))
    row[1, 0], row[2, 0] = 0.205, 0.435
    far = np.zeros((200, dim))
    far[:, 0], far[:, 1] = np.arange(200) * 0.5, 10.0
    mass = np.ones(203)
    mass[0] = 20.0
    velocities = np.zeros((203, dim))
    velocities[0, 0] = 5.0
    velocities[3:, 1] = -far_speed
    world.add_particles(np.vstack([row, far]), radius=0.1, mass=mass, material=world.add_material(0.0, 0.0),
                        velocities=velocities)
    return world


def overlap_b_c(world):
    return 0.2 - np.linalg.norm(world.positions[2] - world.positions[1])


@pytest.mark.parametrize("broadphase", ["grid", "brute_force"])
@pytest.mark.parametrize("dim", [2, 3])
def test_a_kicked_particle_stops_at_a_neighbour_its_list_left_out(dim, broadphase):
    world = kicked_row(dim, broadphase=broadphase)
    # The reference: one substep a step, so every substep searches.
    searched = kicked_row(dim, substeps=1, broadphase=broadphase)
    for frame in range(3):
        world.step(1 / 60)
        for _ in range(8):
            searched.step(1 / 480)
        if frame == 0:
            assert world.stats["list_builds"] == 1  # no search inside the frame...
            assert world.stats["patched_pairs"] >= 1  # ...the patch paired B with C
        # Unpatched, B ends the first frame 0.045 m (0.45 r) inside C; the reference 0.0001 m.
        assert overlap_b_c(world) < 0.002
        # The three spheres where the reference has them, within 2% of the radius (0.0006 m seen).
        np.testing.assert_allclose(world.positions[:3], searched.positions[:3], rtol=0, atol=0.002)


@pytest.mark.parametrize("dim", [2, 3])
def test_a_kicked_particle_stops_at_a_neighbour_only_its_path_parked(dim):
    # The far spheres fly at 2 m/s: measured against their mean motion, B and C move ~2 m/s,
    # so their skins (0.043 m each) list B-C. Their paths (both at rest) keep it 0.03 m
    # apart, more than the paths' margins (0.01 m each), so it is parked, unvisited. The hit
    # moves B off its path, but B meets C before it leaves its skin: only the path check
    # sees it, and hands B-C back to the passes.
    world = kicked_row(dim, far_speed=2.0)
    searched = kicked_row(dim, substeps=1, far_speed=2.0)
    for frame in range(3):
        world.step(1 / 60)
        for _ in range(8):
            searched.step(1 / 480)
        if frame == 0:
            assert world.stats["list_builds"] == 1
            assert world.stats["patched_pairs"] >= 1  # B-C, back among the visited pairs
        # Without the path check, B ends the first frame 0.004 m inside C (its skin check comes
        # too late); with it, 0.0002 m.
        assert overlap_b_c(world) < 0.002
        np.testing.assert_allclose(world.positions[:3], searched.positions[:3], rtol=0, atol=0.002)


@pytest.mark.parametrize("far_speed", [0.0, 2.0])  # patched by the skins' check, by the paths'
@pytest.mark.parametrize("dim", [2, 3])
def test_a_patched_list_gives_the_same_bits_on_two_threads(dim, far_speed):
    one, two = kicked_row(dim, threads=1, far_speed=far_speed), kicked_row(dim, threads=2, far_speed=far_speed)
    patched = []
    for _ in range(3):
        one.step(1 / 60)
        two.step(1 / 60)
        patched.append((one.stats["patched_pairs"], two.stats["patched_pairs"]))
        assert one.state_hash() == two.state_hash()
    assert patched[0][0] >= 1
    assert all(a == b for a, b in patched)
