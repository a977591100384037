"""Spatial queries against brute force on seeded random scenes, 2D and 3D.

Every answer is exact (float32 arithmetic on both sides), so the sets must be equal; ray
distances agree within 1e-4 m on particles and 1e-3 m on colliders (sphere tracing).
"""

import warnings

import numpy as np
import pytest

import verletpp as vp
from verletpp import geometry


def scene(dim, n=600, seed=0):
    rng = np.random.default_rng(seed)
    world = vp.World(dim=dim)
    x = rng.uniform(-3, 3, (n, dim)).astype(np.float32)
    r = rng.uniform(0.03, 0.2, n).astype(np.float32)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ids = world.add_particles(x, radius=r)
    groups = rng.integers(1, 4, n).astype(np.uint32)
    world.set_collision_filter(ids[groups == 2], group=2)
    world.remove_particles(ids[::7])          # ids are not rows
    return world, rng


def csr_sets(offsets, ids):
    return [set(ids[offsets[q]:offsets[q + 1]].tolist()) for q in range(len(offsets) - 1)]


def brute(world):
    return world.positions.astype(np.float32), world.radii.astype(np.float32), world.ids


@pytest.mark.parametrize("dim", [2, 3])
def test_point_radius_and_box_queries_match_brute_force(dim):
    world, rng = scene(dim)
    x, r, ids = brute(world)
    points = rng.uniform(-3.5, 3.5, (300, dim)).astype(np.float32)
    inside = np.linalg.norm(points[:, None] - x[None], axis=2) <= r[None]
    assert csr_sets(*world.query_point(points)) == [set(ids[row].tolist()) for row in inside]
    near = np.linalg.norm(points[:, None] - x[None], axis=2) <= 0.4 + r[None]
    assert csr_sets(*world.query_radius(points, 0.4)) == [set(ids[row].tolist()) for row in near]
    lo = points - rng.uniform(0, 0.5, points.shape).astype(np.float32)
    hi = points + rng.uniform(0, 0.5, points.shape).astype(np.float32)
    closest = np.clip(x[None], lo[:, None], hi[:, None])
    overlap = np.linalg.norm(closest - x[None], axis=2) <= r[None]
    offsets, found = world.query_box(lo, hi)
    assert csr_sets(offsets, found) == [set(ids[row].tolist()) for row in overlap]
    assert all(np.all(np.diff(found[offsets[q]:offsets[q + 1]]) > 0) for q in range(len(points)))   # ascending
    assert overlap.sum() > 50 and near.sum() > 50


@pytest.mark.parametrize("dim", [2, 3])
def test_filters_keep_to_the_particles_a_filter_sees(dim):
    world, rng = scene(dim)
    x, r, ids = brute(world)
    seen = (world.collision_groups & 2) != 0               # mask=2: particles in group 2 only
    points = rng.uniform(-3, 3, (200, dim)).astype(np.float32)
    near = (np.linalg.norm(points[:, None] - x[None], axis=2) <= 0.5 + r[None]) & seen[None]
    assert csr_sets(*world.query_radius(points, 0.5, mask=2)) == [set(ids[row].tolist()) for row in near]
    assert 0 < near.sum() < (np.linalg.norm(points[:, None] - x[None], axis=2) <= 0.5 + r[None]).sum()


@pytest.mark.parametrize("dim", [2, 3])
def test_nearest_matches_brute_force(dim):
    world, rng = scene(dim)
    x, r, ids = brute(world)
    points = rng.uniform(-5, 5, (200, dim)).astype(np.float32)    # some outside the particles' box
    k = 5
    got_ids, got_d = world.nearest(points, k)
    d = (np.linalg.norm(points[:, None] - x[None], axis=2) - r[None]).astype(np.float32)
    order = np.lexsort((np.broadcast_to(ids, d.shape), d), axis=1)[:, :k]
    np.testing.assert_allclose(got_d, np.take_along_axis(d, order, 1), atol=1e-5)
    np.testing.assert_array_equal(got_ids, ids[order])
    few = vp.World(dim=dim)
    few.add_particles([[0.0] * dim, [1.0] * dim], radius=0.1)
    ids2, d2 = few.nearest([[0.0] * dim], 3)
    assert ids2[0, 2] == -1 and np.isinf(d2[0, 2])


@pytest.mark.parametrize("dim", [2, 3])
def test_rays_hit_what_brute_force_hits_first(dim):
    world, rng = scene(dim, n=60 if dim == 2 else 200)
    world.add_sphere([4.0] + [0.0] * (dim - 1), 0.5)
    world.add_collider(geometry.subtraction(geometry.box([0.0] * dim, [6.0] * dim), geometry.box([0.0] * dim, [5.0] * dim)))
    x, r, ids = brute(world)
    origins = rng.uniform(-2, 2, (400, dim)).astype(np.float32)
    directions = rng.normal(size=(400, dim)).astype(np.float32)
    hits = world.raycast(origins, directions, 20.0)
    unit = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    # Spheres, brute force.
    m = origins[:, None] - x[None]
    b = np.einsum("qnd,qd->qn", m, unit)
    c = np.einsum("qnd,qnd->qn", m, m) - r[None] ** 2
    disc = b * b - c
    t = np.where((disc >= 0) & ~((c > 0) & (b > 0)), np.maximum(0, -b - np.sqrt(np.maximum(disc, 0))), np.inf)
    first = np.argmin(t, axis=1)
    t_particle = t[np.arange(len(origins)), first]
    # The colliders: the sphere analytically, the hollow box's inner wall (|x|_inf = 5).
    t_wall = np.min(np.where(unit != 0, (np.sign(unit) * 5.0 - origins) / np.where(unit != 0, unit, 1), np.inf), axis=1)
    oc = origins - np.array([4.0] + [0.0] * (dim - 1), np.float32)
    bs = np.sum(oc * unit, axis=1)
    cs = np.sum(oc * oc, axis=1) - 0.25
    ds = bs * bs - cs
    t_sphere = np.where((ds >= 0) & (-bs - np.sqrt(np.maximum(ds, 0)) > 0), -bs - np.sqrt(np.maximum(ds, 0)), np.inf)
    expected = np.minimum(t_particle, np.minimum(t_wall, t_sphere))
    by_particle = t_particle <= np.minimum(t_wall, t_sphere)
    # Spheres are solved exactly; sphere tracing stops within 1e-5 (1 + t) m of a collider's
    # surface, a little further back along a grazing ray.
    np.testing.assert_allclose(hits["distance"][by_particle], expected[by_particle], atol=1e-4)
    np.testing.assert_allclose(hits["distance"][~by_particle], expected[~by_particle], atol=1e-3)
    np.testing.assert_array_equal(hits["particle"][by_particle], ids[first[by_particle]])
    assert np.all(hits["collider"][by_particle] == -1) and np.all(hits["collider"][~by_particle] >= 0)
    np.testing.assert_allclose(hits["point"], origins + unit * hits["distance"][:, None], atol=1e-3)
    np.testing.assert_allclose(np.linalg.norm(hits["normal"], axis=1), 1.0, atol=1e-4)
    assert by_particle.sum() > 30 and (~by_particle).sum() > 30
    short = world.raycast(origins, directions, 0.05)                  # nothing past max_distance
    assert np.all((short["distance"] <= 0.05) | np.isinf(short["distance"]))
    assert np.array_equal(np.isinf(short["distance"]), expected > 0.05)


@pytest.mark.parametrize("dim", [2, 3])
def test_all_hits_along_a_ray_match_brute_force(dim):
    """raycast_all: every sphere a ray meets within max_distance (the set and entry distances
    by brute force, within 1e-4 (1 + t) m), every collider once where the ray first reaches
    it, nearest first; its first row is raycast's hit."""
    world, rng = scene(dim, n=400 if dim == 2 else 2000, seed=3)
    world.add_collider(geometry.sphere([3.0] + [0.0] * (dim - 1), 1.5))
    x, r, ids = brute(world)
    origins = rng.uniform(-3.5, 3.5, (150, dim)).astype(np.float32)
    directions = rng.normal(size=(150, dim)).astype(np.float32)
    unit = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    limit = 6.0
    hits = world.raycast_all(origins, directions, limit)
    offsets = hits["offsets"]
    assert offsets[0] == 0 and offsets[-1] == len(hits["distance"]) and np.all(np.diff(offsets) >= 0)
    m = origins[:, None] - x[None]
    b = np.einsum("qnd,qd->qn", m, unit)
    c = np.einsum("qnd,qnd->qn", m, m) - r[None] ** 2
    disc = b * b - c
    t = np.where((disc >= 0) & ~((c > 0) & (b > 0)), np.maximum(0, -b - np.sqrt(np.maximum(disc, 0))), np.inf)
    first = world.raycast(origins, directions, limit)
    for q in range(len(origins)):
        rows = slice(offsets[q], offsets[q + 1])
        particle, collider, distance = hits["particle"][rows], hits["collider"][rows], hits["distance"][rows]
        assert np.all(np.diff(distance) >= 0)
        expected = {int(ids[k]): t[q, k] for k in np.nonzero(t[q] <= limit)[0]}
        got = {int(p): d for p, d in zip(particle, distance) if p >= 0}
        assert set(got) == set(expected), q
        for pid, d in got.items():        # float32 on both sides, in different orders
            assert abs(d - expected[pid]) < 1e-4 * (1 + d)
        assert len(set(collider[collider >= 0].tolist())) == int(np.sum(collider >= 0))   # each once
        np.testing.assert_allclose(hits["point"][rows], origins[q] + unit[q] * distance[:, None], atol=1e-3)
        if len(distance):
            assert (particle[0], collider[0]) == (first["particle"][q], first["collider"][q])
            assert abs(distance[0] - first["distance"][q]) < 1e-6
        else:
            assert np.isinf(first["distance"][q])
    assert np.sum(np.diff(offsets) > 1) > 20       # rays that pass several spheres
    assert np.sum(hits["collider"] == 0) > 3       # and some that reach the collider


@pytest.mark.parametrize("call, field", [
    (lambda w: w.query_point([[np.nan, 0.0]]), "points"),
    (lambda w: w.query_radius([[0.0, 0.0]], -1.0), "radius"),
    (lambda w: w.query_box([[1.0, 1.0]], [[0.0, 0.0]]), "lo"),
    (lambda w: w.nearest([[0.0, 0.0]], 0), "k"),
    (lambda w: w.raycast([[0.0, 0.0]], [[0.0, 0.0]]), "directions"),
    (lambda w: w.raycast([[0.0, 0.0]], [[1.0, 0.0]], np.inf), "max_distance"),
    (lambda w: w.raycast_all([[0.0, 0.0]], [[0.0, 0.0]]), "directions"),
    (lambda w: w.raycast_all([[0.0, 0.0]], [[1.0, 0.0]], -1.0), "max_distance"),
    (lambda w: w.query_point(np.zeros((3, 3))), "points"),
])
def test_bad_queries_raise_naming_the_argument(call, field):
    world, _ = scene(2, n=50)
    with pytest.raises(ValueError, match=field):
        call(world)


QUERIES = {
    "query_point": lambda w: w.query_point([[0.0, 0.0]]),
    "query_radius": lambda w: w.query_radius([[0.0, 0.0]], 1.0),
    "query_box": lambda w: w.query_box([[0.0, 0.0]], [[1.0, 1.0]]),
    "nearest": lambda w: w.nearest([[0.0, 0.0]], 2),
    "raycast": lambda w: w.raycast([[0.0, 0.0]], [[1.0, 0.0]]),
    "raycast_all": lambda w: w.raycast_all([[0.0, 0.0]], [[1.0, 0.0]]),
}


@pytest.mark.parametrize("name", sorted(QUERIES))
def test_a_query_refuses_a_non_finite_position_naming_the_particle(name):
    """Found by the fuzzer: a position of inf written through the view made a query's grid
    raise RuntimeError ("stepping stopped there"). Each query now refuses it as a step does,
    naming the particle, and leaves the world as it was."""
    world, _ = scene(2, n=50)
    expected = QUERIES[name](world)
    world.positions[7] = [np.inf, 0.0]
    before = world.state_hash()
    with pytest.raises(ValueError, match=f"position of particle {int(world.ids[7])} is not finite"):
        QUERIES[name](world)
    assert world.state_hash() == before
    world.positions[7] = [-2.5, 2.5]  # where no query above looks
    got = QUERIES[name](world)
    arrays = (lambda r: [r[k] for k in sorted(r)] if isinstance(r, dict) else list(r))
    assert len(arrays(got)) == len(arrays(expected))
    for old, new in zip(arrays(expected), arrays(got)):
        np.testing.assert_array_equal(old, new)


def test_the_recorder_logs_rays_and_their_hits(tmp_path):
    world, rng = scene(2, n=60)
    world.add_box([0.0, -4.0], [5.0, 0.5])
    recorder = vp.Recorder(world, tmp_path / "rays.rrd")
    recorder.record()
    origins = rng.uniform(-2, 2, (20, 2)).astype(np.float32)
    hits = world.raycast(origins, np.tile([[0.0, -1.0]], (20, 1)), 50.0)
    recorder.log_rays(origins, hits)
    recorder.close()
    out = vp.read_recording(tmp_path / "rays.rrd")
    assert out["counts"]["world/ray_hits"][0] == int(np.isfinite(hits["distance"]).sum()) == 20
    np.testing.assert_allclose(out["points"]["world/ray_hits"][0], hits["point"], atol=1e-6)
