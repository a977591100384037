"""A particle that a contact kicks within a frame outruns the skin its list gave it (the skins
predict each particle's motion from its speed at the search); the patch pairs it with what it
meets before the next search, so it stops at a neighbour the list left out, as a world that
searches every substep sees it."""

import numpy as np
import pytest

import verletpp as vp


def kicked_row(dim, substeps=8, threads=1, broadphase="grid", crowd=False):
    """A heavy sphere (20 kg) at 5 m/s about to hit B, 0.1 m in radius, which rests 0.03 m from
    C. Both B and C are at rest at the search, so their skins (0.01 m each) leave the pair
    B-C out; the hit gives B 4.8 m/s, 0.07 m within the frame. 200 resting spheres far away
    keep the mean motion (which the skins are measured against) near zero. No gravity,
    no friction, no bounce. `crowd`: the far spheres are 70 triangles (sides 0.03 m apart)
    instead, every other one flying at 8 m/s along -y: the mean motion is 4 m/s, and every
    sphere, B and C too, moves 4 m/s relative to it; the heavy sphere comes at 3 m/s."""
    world = vp.World(dim=dim, gravity=np.zeros(dim), sleep=False, substeps=substeps, threads=threads,
                     parallel_min_items=1, broadphase=broadphase)
    row = np.zeros((3, dim))
    row[1, 0], row[2, 0] = 0.205, 0.435
    if crowd:
        corners = np.zeros((3, dim))
        corners[1, 0], corners[2, 0], corners[2, 1] = 0.23, 0.115, 0.23 * np.sqrt(0.75)
        offsets = np.zeros((70, 1, dim))
        offsets[:, 0, 0], offsets[:, 0, 1] = np.arange(70) * 1.0, 10.0
        far = (corners + offsets).reshape(-1, dim)
    else:
        far = np.zeros((200, dim))
        far[:, 0], far[:, 1] = np.arange(200) * 0.5, 10.0
    n = 3 + len(far)
    mass = np.ones(n)
    mass[0] = 20.0
    velocities = np.zeros((n, dim))
    velocities[0, 0] = 3.0 if crowd else 5.0
    if crowd:
        velocities[3:, 1] = np.repeat(np.arange(70) % 2, 3) * -8.0
    world.add_particles(np.vstack([row, far]), radius=0.1, mass=mass, material=world.add_material(0.0, 0.0),
                        velocities=velocities)
    return world


def overlap_b_c(world):
    return 0.2 - np.linalg.norm(world.positions[2] - world.positions[1])


def beside_searched(dim, **scene):
    """Three frames of kicked_row(dim, **scene) beside the reference, one substep a step (so
    every substep searches): yields (frame, world, reference) after each."""
    world, searched = kicked_row(dim, **scene), kicked_row(dim, substeps=1, **scene)
    for frame in range(3):
        world.step(1 / 60)
        for _ in range(8):
            searched.step(1 / 480)
        yield frame, world, searched


@pytest.mark.parametrize("broadphase", ["grid", "brute_force"])
@pytest.mark.parametrize("dim", [2, 3])
def test_a_kicked_particle_stops_at_a_neighbour_its_list_left_out(dim, broadphase):
    for frame, world, searched in beside_searched(dim, broadphase=broadphase):
        if frame == 0:
            assert world.stats["list_builds"] == 1  # no search inside the frame...
            assert world.stats["patched_pairs"] >= 1  # ...the patch paired B with C
        # Unpatched, B ends the first frame 0.045 m (0.45 r) inside C; the reference 0.0001 m.
        assert overlap_b_c(world) < 0.002
        # The three spheres where the reference has them, within 2% of the radius (0.0006 m seen).
        np.testing.assert_allclose(world.positions[:3], searched.positions[:3], rtol=0, atol=0.002)


@pytest.mark.parametrize("dim", [2, 3])
def test_a_kicked_particle_stops_at_a_neighbour_only_its_path_parked(dim):
    # Measured against the crowd's mean motion, B and C move 4 m/s, so their skins (0.077 m
    # each) list B-C. Their paths (both at rest) keep it 0.03 m apart, more than the paths'
    # margins (0.01 m each), so it is parked, unvisited, as are the triangles' sides (the
    # paths park a pair for every slot, so they pay). The hit (2.9 m/s) moves B off its
    # path, but not out of its skin within the frame: only the path check sees it, and hands
    # B-C back.
    for frame, world, searched in beside_searched(dim, crowd=True):
        if frame == 0:
            assert world.stats["list_builds"] == 1
            assert world.stats["patched_pairs"] >= 1  # B-C, back among the visited pairs
        # Without the path check, B ends the first frame 0.0066 m inside C (its skin check
        # comes too late); with it, 0.0002 m.
        assert overlap_b_c(world) < 0.002
        np.testing.assert_allclose(world.positions[:3], searched.positions[:3], rtol=0, atol=0.002)


@pytest.mark.parametrize("crowd", [False, True])  # patched by the skins' check, by the paths'
@pytest.mark.parametrize("dim", [2, 3])
def test_a_patched_list_gives_the_same_bits_on_two_threads(dim, crowd):
    one, two = kicked_row(dim, threads=1, crowd=crowd), kicked_row(dim, threads=2, crowd=crowd)
    patched = []
    for _ in range(3):
        one.step(1 / 60)
        two.step(1 / 60)
        patched.append((one.stats["patched_pairs"], two.stats["patched_pairs"]))
        assert one.state_hash() == two.state_hash()
    assert patched[0][0] >= 1
    assert all(a == b for a, b in patched)
