"""verletpp.metrics: the quality metrics every engine is judged by, and the container definition."""

import math

import numpy as np
import pytest

import verletpp as vp
from verletpp import compare, metrics


def _quality(positions, radii, kinematic=None, pairs=(), rest=(), colliders=(), velocities=None, masses=None,
             **options):
    x = np.asarray(positions, float)
    n = len(x)
    return metrics.quality(x, np.zeros_like(x) if velocities is None else velocities, np.asarray(radii, float),
                           np.ones(n) if masses is None else masses,
                           np.zeros(n, bool) if kinematic is None else kinematic,
                           np.asarray(pairs, np.int64).reshape(-1, 2), np.asarray(rest, float), list(colliders),
                           **options)


def _box(center, half_extents):
    return {"type": "box", "center": list(center), "half_extents": list(half_extents)}


FLOOR = _box([0.0, -0.5], [5.0, 0.5])
WALLS = [_box([-4.5, 3.0], [0.5, 3.0]), _box([4.5, 3.0], [0.5, 3.0])]


# ------------------------------------------------------------------------------ particles
def test_overlap_of_two_circles():
    q = _quality([[0.0, 0.0], [0.6, 0.0]], [0.5, 0.25])
    assert q["max_overlap"] == pytest.approx((0.75 - 0.6) / 0.25)
    assert _quality([[0.0, 0.0], [0.8, 0.0]], [0.5, 0.25])["max_overlap"] == 0.0


def test_overlap_between_kinematic_particles_is_ignored():
    x, r = [[0.0, 0.0], [0.1, 0.0]], [0.5, 0.5]
    assert _quality(x, r, kinematic=np.array([True, True]))["max_overlap"] == 0.0
    assert _quality(x, r, kinematic=np.array([True, False]))["max_overlap"] == pytest.approx(0.9 / 0.5)


def test_overlap_found_among_many_particles():
    # a loose lattice with one pair pushed together, far from the first rows
    g = np.stack(np.meshgrid(np.arange(120), np.arange(100)), -1).reshape(-1, 2) * 1.0
    g[7777] = g[7778] - [0.3, 0.0]      # 0.3 apart, radius 0.4 -> overlap (0.8 - 0.3) / 0.4
    q = _quality(g, np.full(len(g), 0.4))
    assert q["max_overlap"] == pytest.approx(0.5 / 0.4)


@pytest.mark.parametrize("dim", [2, 3])
def test_close_pairs_matches_brute_force(dim):
    rng = np.random.default_rng(dim)
    x = rng.uniform(0, 4.0, (1500, dim))
    x[:40] += 1000.0    # a far cluster stretches the grid
    i, j = metrics.close_pairs(x, 0.35)
    assert np.all(i != j)
    found = {(min(a, b), max(a, b)) for a, b in zip(i, j) if np.linalg.norm(x[a] - x[b]) < 0.35}
    assert len(found) == len(i[np.linalg.norm(x[i] - x[j], axis=1) < 0.35])   # no pair twice
    d = np.linalg.norm(x[:, None] - x[None], axis=2)
    a, b = np.nonzero(np.triu(d < 0.35, 1))
    assert found == set(zip(a.tolist(), b.tolist())) and len(found) > 100


def test_penetration_in_a_box():
    floor = {"type": "box", "center": [0.0, -1.0], "half_extents": [5.0, 1.0]}
    assert _quality([[0.0, 0.15]], [0.2], colliders=[floor])["max_penetration"] == pytest.approx(0.25)
    assert _quality([[0.0, -0.1]], [0.2], colliders=[floor])["max_penetration"] == pytest.approx(1.5)
    assert _quality([[0.0, 0.5]], [0.2], colliders=[floor])["max_penetration"] == 0.0
    # kinematic particles are not judged
    assert _quality([[0.0, -0.1]], [0.2], kinematic=np.array([True]), colliders=[floor])["max_penetration"] == 0.0
    # the nearest collider counts: a second box that the particle sits deeper in
    wall = {"type": "box", "center": [0.0, 0.5], "half_extents": [0.05, 1.0]}
    q = _quality([[0.1, 0.5]], [0.2], colliders=[floor, wall])
    assert q["max_penetration"] == pytest.approx((0.2 - 0.05) / 0.2)


def test_sdfs_closed_form():
    p = np.array([[3.0, 0.0], [0.0, 0.0], [2.0, 2.0]])
    box = {"type": "box", "center": [0.0, 0.0], "half_extents": [1.0, 0.5]}
    np.testing.assert_allclose(metrics.collider_sdf(p, box), [2.0, -0.5, math.hypot(1.0, 1.5)])
    c, s = math.cos(math.pi / 2), math.sin(math.pi / 2)
    turned = {"type": "oriented_box", "center": [0.0, 0.0], "half_extents": [1.0, 0.5], "rotation": [[c, -s], [s, c]]}
    np.testing.assert_allclose(metrics.collider_sdf(p, turned), [2.5, -0.5, math.hypot(1.5, 1.0)], atol=1e-12)
    sphere = {"type": "sphere", "center": [0.0, 0.0], "radius": 1.0}
    np.testing.assert_allclose(metrics.collider_sdf(p, sphere), [2.0, -1.0, math.sqrt(8) - 1.0])
    capsule = {"type": "capsule", "start": [0.0, 0.0], "end": [2.0, 0.0], "radius": 0.5}
    np.testing.assert_allclose(metrics.collider_sdf(p, capsule), [0.5, -0.5, 1.5])
    plane = {"type": "half_plane", "point": [0.0, 1.0], "normal": [0.0, 3.0]}
    np.testing.assert_allclose(metrics.collider_sdf(p, plane), [-1.0, -1.0, 1.0])
    box3 = {"type": "box", "center": [0.0, 0.0, 0.0], "half_extents": [1.0, 1.0, 1.0]}
    np.testing.assert_allclose(metrics.collider_sdf([[2.0, 2.0, 2.0]], box3), [math.sqrt(3)])


def test_strain_of_a_stretched_constraint():
    q = _quality([[0.0, 0.0], [1.1, 0.0], [1.1, 0.95]], [0.1, 0.1, 0.1], pairs=[[0, 1], [1, 2]], rest=[1.0, 1.0])
    assert q["max_strain_pct"] == pytest.approx(10.0)
    q = _quality([[0.0, 0.0], [0.9, 0.0]], [0.1, 0.1], pairs=[[0, 1]], rest=[1.0])
    assert q["max_strain_pct"] == pytest.approx(10.0)


def test_escaped_energy_height_speed():
    floor = {"type": "box", "center": [0.0, -0.5], "half_extents": [2.0, 0.5]}
    x = [[0.0, 1.0], [0.0, -1.5], [3.5, 1.0], [2.5, 3.0], [np.nan, 0.0], [9.0, 9.0]]
    v = np.array([[3.0, 4.0], [0, 0], [0, 0], [0, -1.0], [0, 0], [100.0, 0.0]])
    kin = np.array([False, False, False, False, True, True])
    masses = np.array([2.0, 1.0, 1.0, 4.0, 1.0, np.inf])
    q = _quality(x, np.full(6, 0.1), kinematic=kin, colliders=[floor], velocities=v, masses=masses)
    # more than 1 m outside the floor's box (x in [-2, 2], bottom -1) and the NaN row; kinematic rows count too
    assert q["escaped"] == 3
    assert q["mean_height_free"] == pytest.approx((1.0 - 1.5 + 1.0 + 3.0) / 4)
    assert q["kinetic_energy"] == pytest.approx(0.5 * 2.0 * 25.0 + 0.5 * 4.0 * 1.0)
    assert q["max_speed"] == pytest.approx(5.0)


def test_overlap_skips_pairs_excluded_from_colliding():
    x, r = [[0.0, 0.0], [0.1, 0.0], [3.0, 0.0], [3.3, 0.0]], [0.25] * 4
    assert _quality(x, r)["max_overlap"] == pytest.approx(0.4 / 0.25)
    assert _quality(x, r, excluded=[[1, 0]])["max_overlap"] == pytest.approx(0.2 / 0.25)
    assert _quality(x, r, excluded=[[0, 1], [2, 3]])["max_overlap"] == 0.0


def test_a_rope_counts_only_its_stretch():
    x = [[0.0, 0.0], [0.5, 0.0], [1.6, 0.0]]
    q = _quality(x, [0.1] * 3, pairs=[[0, 1], [1, 2]], rest=[1.0, 1.0], rope=[True, True])
    assert q["max_strain_pct"] == pytest.approx(10.0)            # the slack one (50% short) is no strain
    q = _quality(x, [0.1] * 3, pairs=[[0, 1], [1, 2]], rest=[1.0, 1.0])
    assert q["max_strain_pct"] == pytest.approx(50.0)


# ------------------------------------------------------------------------------ container
@pytest.mark.parametrize("colliders,expected", [
    ([FLOOR, *WALLS], ([-5.0, -1.0], [5.0, 6.0])),
    ([FLOOR], ([-5.0, -1.0], [5.0, 0.0])),                                     # falling off the floor escapes
    ([FLOOR, *WALLS, {"type": "sphere", "center": [0.0, 2.0], "radius": 0.5}], ([-5.0, -1.0], [5.0, 6.0])),
    ([{"type": "sphere", "center": [0.0, 0.0], "radius": 1.0}], None),       # an obstacle holds nothing
    ([{"type": "half_plane", "point": [0.0, 0.0], "normal": [0.0, 1.0]}], None),
    ([*WALLS], None),                                                         # walls without a floor
    ([_box([-4.0, -0.5], [1.0, 0.5]), *WALLS], None),                        # a ledge spans too little
    ([], None),
])
def test_container_needs_a_floor_spanning_the_colliders(colliders, expected):
    got = metrics.container_bounds(colliders)
    if expected is None:
        assert got is None
    else:
        np.testing.assert_allclose(got, expected)


def test_escaped_counts_the_sides_and_the_bottom_not_the_open_top():
    colliders = [FLOOR, *WALLS]
    x = np.array([[0.0, 1.0], [0.0, 500.0], [5.9, 1.0], [6.1, 1.0], [-6.5, 1.0], [0.0, -1.9], [0.0, -2.1],
                  [np.inf, 1.0], [0.0, np.nan]])
    assert metrics.escaped(x, colliders) == 5      # 6.1, -6.5, -2.1 and the two non-finite rows
    assert metrics.escaped(x, colliders, margin=0.0) == 7
    assert metrics.escaped(x, [{"type": "sphere", "center": [0.0, 0.0], "radius": 1.0}]) is None
    assert _quality(x[:1], [0.1])["escaped"] is None        # no colliders: no container, no count


def test_escaped_in_3d_bounds_both_horizontal_axes():
    floor = _box([0.0, -0.5, 0.0], [2.0, 0.5, 1.0])
    x = [[0.0, 1.0, 0.0], [0.0, 1.0, 2.5], [2.5, 1.0, 0.0], [0.0, 9.0, 0.0]]
    assert metrics.escaped(x, [floor]) == 1


# --------------------------------------------------------------------------------- worlds
def test_world_quality_is_quality_of_the_worlds_arrays():
    world = vp.load_scene("reference")
    world.step(1 / 60, 30)
    c = world.distance_constraints
    rows = world.rows(c["pairs"].reshape(-1)).reshape(-1, 2)
    expected = metrics.quality(world.positions, world.velocities, world.radii, world.masses, world.kinematic, rows,
                               c["rest_length"], world.colliders)
    assert metrics.world_quality(world) == expected
    assert expected["escaped"] == 0 and expected["max_strain_pct"] > 0 and expected["kinetic_energy"] > 0


def test_world_quality_judges_penetration_where_the_colliders_are_now():
    # A long box turned a quarter about its centre: the sphere at (0, 0.8) is 0.7 m above it
    # as added, and 0.1 m deep in it (3 radii with its own 0.05) as it is now.
    world = vp.World(dim=2, gravity=[0.0, 0.0])
    world.add_particles([[0.0, 0.8]], radius=0.05)
    box = world.add_box([0.0, 0.0], [1.0, 0.1])
    assert metrics.world_quality(world)["max_penetration"] == 0.0
    world.set_collider_pose(box, [0.0, 0.0], angle=math.pi / 2)
    depth = (world.radii - world.collider_distance(world.positions)) / world.radii
    assert metrics.world_quality(world)["max_penetration"] == pytest.approx(3.0, abs=1e-5)
    assert depth[0] == pytest.approx(3.0, abs=1e-5)
    world.set_collider_pose(box, [2.0, 0.8])                 # slid away, not turned
    assert metrics.world_quality(world)["max_penetration"] == 0.0
    world.set_collider_pose(box, [0.5, 0.8])                 # slid onto the sphere: 0.15 m deep
    assert metrics.world_quality(world)["max_penetration"] == pytest.approx(3.0, abs=1e-5)


def test_world_stats_report_escaped_only_with_a_container():
    world = vp.World(dim=2)
    world.add_particles([[0.0, 1.0], [20.0, 1.0], [0.0, 90.0]], radius=0.1)
    assert world.stats["escaped"] is None
    world.add_box([0.0, -0.5], [5.0, 0.5])
    assert world.stats["escaped"] == 1 == metrics.escaped(world.positions, world.colliders)
    world.add_sphere([0.0, 0.0], 0.5)           # an obstacle inside does not change the container
    assert world.stats["escaped"] == 1


def test_world_stats_escaped_follows_new_colliders_and_written_positions():
    # stats keeps the container's corners between reads: a new collider must renew them.
    world = vp.World(dim=2, gravity=[0.0, 0.0])
    world.add_particles([[0.0, 1.0], [3.5, 1.0]], radius=0.1)
    world.add_box([0.0, -0.5], [2.0, 0.5])
    assert world.stats["escaped"] == 1                     # x = 3.5 is 1.5 m past the floor's end
    world.add_box([0.0, -1.5], [4.0, 0.5])                # a wider floor under it
    assert world.stats["escaped"] == 0 == metrics.escaped(world.positions, world.colliders)
    world.positions[0] = [np.nan, 1.0]
    assert world.stats["escaped"] == 1 == metrics.escaped(world.positions, world.colliders)


def test_outside_fast_path_agrees_with_the_row_wise_count():
    region = metrics.container_bounds([FLOOR, *WALLS])
    rng = np.random.default_rng(4)
    for value in (np.nan, np.inf, -np.inf, 1e6, -1e6, 3e38):
        for column in (0, 1):
            x = rng.uniform(-4.0, 4.0, (50, 2))
            x[[3, 7], column] = value
            low, high = region[0] - 1.0, region[1] + 1.0
            high[1] = np.inf
            expected = int(np.count_nonzero(~np.all((x >= low) & (x <= high) & np.isfinite(x), axis=1)))
            assert metrics.outside(x, region) == expected, (value, column)
    assert metrics.outside(np.zeros((0, 2)), region) == 0 and metrics.outside(np.zeros((3, 2)), None) is None


def test_volume_error_only_with_volume_constraints():
    assert metrics.volume_error_pct(vp.load_scene("reference")) is None
    blobs = vp.load_scene("blobs")              # built at rest volume; the target is rest volume x pressure
    assert metrics.volume_error_pct(blobs) == pytest.approx(100 * (1 - 1 / blobs.volume_constraints["pressure"].max()))
    blobs.step(1 / 60, 15)                      # inflated to the target within a few frames
    assert 0 < metrics.volume_error_pct(blobs) < 1


def test_history_gives_final_values_and_peaks():
    history = metrics.History()
    for overlap, escaped in ((0.1, None), (0.5, None), (0.2, None)):
        history.add({"max_overlap": overlap, "max_penetration": 0.0, "max_strain_pct": overlap * 10, "escaped": escaped})
    assert history.final["max_overlap"] == 0.2 and history.series["max_overlap"] == [0.1, 0.5, 0.2]
    assert history.peaks == {"max_overlap": 0.5, "max_penetration": 0.0, "max_strain_pct": 5.0}
    assert history.peak("escaped") is None and history.peak("not_measured") is None


def test_compare_keeps_the_old_names():
    for name in ("quality", "world_quality", "collider_sdf", "collider_bounds", "close_pairs"):
        assert getattr(compare, name) is getattr(metrics, name)


def test_motion_is_the_kinetic_energy_and_fastest_speed_of_the_free_particles():
    v = np.array([[3.0, 4.0], [0.0, 1.0], [100.0, 0.0]])
    energy, speed = metrics.motion(v, [2.0, 4.0, 1.0], [False, False, True])
    assert energy == pytest.approx(0.5 * 2.0 * 25.0 + 0.5 * 4.0 * 1.0) and speed == pytest.approx(5.0)
    assert metrics.motion(v, [1.0, 1.0, 1.0], [True, True, True]) == (0.0, 0.0)


def test_settling_samples_both_engines_and_a_resting_sphere_comes_to_rest():
    from verletpp.bench import settling

    scene = vp.Scene(name="rest", dim=2, gravity=(0.0, -9.81), positions=np.array([[0.0, 0.1]]), radius=np.array([0.1]),
                     colliders=[{"type": "box", "center": [0.0, -0.5], "half_extents": [5.0, 0.5]}])
    rows = settling({"rest": scene}, frames=25, every=10, with_pymunk=True)
    assert [(r["engine"], r["frame"]) for r in rows] == [(e, f) for f in (10, 20, 25) for e in ("verletpp", "pymunk")]
    assert all(r["kinetic_energy_j"] < 1e-6 and r["max_speed_m_s"] < 1e-3 for r in rows if r["engine"] == "verletpp")
