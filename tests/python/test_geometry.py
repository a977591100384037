"""Sampled SDF colliders and compositions: against closed forms and brute force.

Tolerances: a mask's distances are exact between node centres and its surface sits half-way
between nodes, so a sphere drawn as a mask is within sqrt(dim) / 2 cells of the true sphere
(every point is that close to a node; measured: 0.48 cells in 2D, 0.58 in 3D). Distances
sampled from the analytic field are interpolated, within half a cell; their gradient is within
2 degrees of the true normal near the surface (4 cells either side, where contacts read it, on
a sphere 20 cells in radius in 2D, 25 in 3D: bilinear interpolation's direction error grows as cell / r
towards the medial axis, 6 degrees at 5 cells from the centre).
"""

import pickle
import warnings

import numpy as np
import pytest

import verletpp as vp
from verletpp import geometry, metrics
from verletpp.scene_library import level_scene
from verletpp.scenes import read_scene, save_scene

H = 0.05  # cell size of the test grids


def grid_points(shape, origin, h=H):
    return np.stack(np.indices(shape), axis=-1) * h + np.asarray(origin, np.float64)


def random_points(rng, dim, n=20_000, lo=-1.9, hi=1.9):
    return rng.uniform(lo, hi, (n, dim)).astype(np.float32)


def angle_to(g, direction):
    unit = direction / np.linalg.norm(direction, axis=1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(g * unit, axis=1), -1.0, 1.0)))


@pytest.mark.parametrize("dim", [2, 3])
def test_a_masked_sphere_is_within_half_a_cell_of_the_analytic_one(dim):
    n = 81 if dim == 2 else 53
    origin = [-2.0] * dim if dim == 2 else [-1.3] * dim
    h = H
    nodes = grid_points((n,) * dim, origin, h)
    radius = 1.0
    shape = geometry.from_mask(np.linalg.norm(nodes, axis=-1) <= radius, origin, h, smoothing=0)
    world = vp.World(dim=dim)
    index = world.add_collider(shape)
    rng = np.random.default_rng(dim)
    points = random_points(rng, dim, lo=origin[0] + h, hi=-origin[0] - h)
    true = np.linalg.norm(points, axis=1) - radius
    within_band = np.abs(true) < shape["band"] - 2 * h
    error = np.abs(world.collider_distance(points, index) - true)[within_band]
    assert error.max() <= np.sqrt(dim) / 2 * h
    # Smoothing rounds the staircase off: closer still near the surface, on average and at
    # worst (deep inside it flattens the medial axis' crease a little).
    smooth = world.add_collider(geometry.from_mask(np.linalg.norm(nodes, axis=-1) <= radius, origin, h))
    near = np.abs(true) < 4 * h
    raw_error = np.abs(world.collider_distance(points, index) - true)[near]
    smooth_error = np.abs(world.collider_distance(points, smooth) - true)[near]
    assert max(smooth_error.max(), raw_error.max()) <= np.sqrt(dim) / 2 * h
    assert smooth_error.mean() < raw_error.mean()


@pytest.mark.parametrize("dim", [2, 3])
def test_sampled_analytic_distances_interpolate_within_half_a_cell_and_two_degrees(dim):
    h = H if dim == 2 else 0.04   # a sphere 20 / 25 cells in radius
    n = 81 if dim == 2 else 66
    origin = [-2.0] * dim if dim == 2 else [-1.3] * dim
    nodes = grid_points((n,) * dim, origin, h)
    radius = 1.0
    world = vp.World(dim=dim)
    index = world.add_collider(geometry.sampled(np.linalg.norm(nodes, axis=-1) - radius, origin, h))
    points = random_points(np.random.default_rng(10 + dim), dim, lo=origin[0], hi=-origin[0] - h)
    true = np.linalg.norm(points, axis=1) - radius
    assert np.abs(world.collider_distance(points, index) - true).max() <= 0.5 * h
    near = np.abs(true) < 4 * h
    assert angle_to(world.collider_gradient(points, index), points)[near].max() < 2.0


@pytest.mark.parametrize("dim", [2, 3])
def test_the_mask_transform_is_exact_against_brute_force(dim):
    rng = np.random.default_rng(dim)
    shape = (23, 17) if dim == 2 else (11, 9, 7)
    solid = rng.random(shape) < 0.15
    values = geometry.from_mask(solid, [0.0] * dim, H, band=1e9, smoothing=0)["values"]
    nodes = np.indices(shape).reshape(dim, -1).T.astype(np.float64)
    flat = solid.reshape(-1)
    gap = np.linalg.norm(nodes[:, None, :] - nodes[None, :, :], axis=2)
    to_solid = np.where(flat[None, :], gap, np.inf).min(axis=1)
    to_empty = np.where(~flat[None, :], gap, np.inf).min(axis=1)
    expected = np.where(flat, -(to_empty - 0.5), to_solid - 0.5) * H
    np.testing.assert_allclose(values.reshape(-1), expected, rtol=0, atol=1e-6)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("band_cells", [4.0, None])
def test_editing_a_region_gives_the_full_transform_bit_for_bit(dim, band_cells):
    rng = np.random.default_rng(7 + dim)
    shape = (90, 70) if dim == 2 else (30, 26, 22)
    solid = rng.random(shape) < 0.05
    band = 1e9 if band_cells is None else band_cells * H
    world = vp.World(dim=dim)
    index = world.add_collider(geometry.from_mask(solid, [0.0] * dim, H, band=band))
    for _ in range(4):
        size = rng.integers(1, 12, dim)
        lo = np.array([rng.integers(0, s - k) for s, k in zip(shape, size)])
        block = rng.random(size) < 0.5
        world.edit_collider_mask(index, lo, block)
        solid[tuple(slice(a, a + k) for a, k in zip(lo, size))] = block
    full = geometry.from_mask(solid, [0.0] * dim, H, band=band)["values"]
    assert np.array_equal(world.colliders[index]["values"], full)
    assert np.array_equal(world.colliders[index]["solid"], solid)


def test_a_polygon_field_is_exact_at_the_nodes_and_its_holes_are_outside():
    square = [[0, 0], [2, 0], [2, 2], [0, 2]]
    hole = [[0.5, 0.5], [1.5, 0.5], [1.5, 1.5], [0.5, 1.5]]
    world = vp.World(dim=2)
    index = world.add_collider(geometry.from_polygon([square, hole], H))
    c = world.colliders[index]
    nodes = grid_points(c["values"].shape, c["origin"]).reshape(-1, 2)

    def box_sdf(p, lo, hi):
        centre, half = (np.add(lo, hi)) / 2, (np.subtract(hi, lo)) / 2
        q = np.abs(p - centre) - half
        return np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)

    expected = np.maximum(box_sdf(nodes, [0, 0], [2, 2]), -box_sdf(nodes, [0.5, 0.5], [1.5, 1.5]))
    np.testing.assert_allclose(c["values"].reshape(-1), expected, atol=1e-5)
    assert world.collider_distance([[1.0, 1.0]], index)[0] > 0   # the hole is empty


def test_composition_identities_and_gradients():
    rng = np.random.default_rng(3)
    world = vp.World(dim=2)
    a = geometry.oriented_box([0.2, -0.1], [0.8, 0.5], angle=0.4)
    b = geometry.sphere([0.6, 0.3], 0.5)
    points = random_points(rng, 2, lo=-1.5, hi=1.5)
    only_a = world.add_collider(a)
    d_a = world.collider_distance(points, only_a)
    for combine in (geometry.union, geometry.intersection):
        same = world.add_collider(combine(a, a))
        assert np.array_equal(world.collider_distance(points, same), d_a)
    d_b = world.collider_distance(points, world.add_collider(b))
    u = world.add_collider(geometry.union(a, b))
    i = world.add_collider(geometry.intersection(a, b))
    s = world.add_collider(geometry.subtraction(a, b))
    smooth = world.add_collider(geometry.smooth_union(a, b, blend=0.3))
    np.testing.assert_array_equal(world.collider_distance(points, u), np.minimum(d_a, d_b))
    np.testing.assert_array_equal(world.collider_distance(points, i), np.maximum(d_a, d_b))
    np.testing.assert_array_equal(world.collider_distance(points, s), np.maximum(d_a, -d_b))
    d_smooth = world.collider_distance(points, smooth)
    assert np.all(d_smooth <= np.minimum(d_a, d_b) + 1e-6)
    assert np.all(d_smooth >= np.minimum(d_a, d_b) - 0.3 / 4 - 1e-6)
    # Gradients against central differences of the engine's own distances, away from creases.
    step = 1e-3
    for index in (u, i, s, smooth):
        g = world.collider_gradient(points, index)
        numeric = np.stack([(world.collider_distance(points + step * e, index)
                             - world.collider_distance(points - step * e, index)) / (2 * step)
                            for e in np.eye(2, dtype=np.float32)], axis=1)
        length = np.linalg.norm(numeric, axis=1)
        smooth_here = np.abs(length - 1) < 0.02 if index != smooth else length > 0.3
        numeric = numeric[smooth_here] / length[smooth_here, None]
        assert smooth_here.mean() > 0.8
        assert np.percentile(np.sum(g[smooth_here] * numeric, axis=1), 1) > np.cos(np.radians(3))


def drop_onto(shape, dim=2, x=0.0):
    world = vp.World(dim=dim)
    world.add_collider(shape)
    world.add_particles([[x, 2.0] + [0.0] * (dim - 2)], radius=0.1)
    world.step(1 / 60, 120)
    return world.positions[0]


def test_a_subtracted_hole_lets_a_particle_fall_through():
    floor = geometry.box([0.0, -0.5], [2.0, 0.5])
    assert drop_onto(floor)[1] == pytest.approx(0.1, abs=2e-3)
    holed = geometry.subtraction(floor, geometry.box([0.0, -0.5], [0.3, 1.0]))
    assert drop_onto(holed)[1] < -1.0
    assert drop_onto(holed, x=1.0)[1] == pytest.approx(0.1, abs=2e-3)


def test_a_pour_into_the_mask_level_never_ends_inside_it():
    scene = level_scene()
    world = scene.build()
    world.step(1 / 60, scene.frames)

    def deepest():
        x, r = world.positions, world.radii
        return ((r - world.collider_distance(x)) / r).max()

    assert deepest() < 0.01
    # And it comes to rest. The pour drains through the level's funnels, which jam and clear
    # again as chaotically as real ones: seeds 0-4 all rest by frame 600 or, one of them, by
    # 740. Allowed: 300 frames more than the scene's 600.
    for _ in range(30):
        if np.linalg.norm(world.velocities, axis=1).max() < 0.05:
            break
        world.step(1 / 60, 10)
        assert deepest() < 0.01
    assert np.linalg.norm(world.velocities, axis=1).max() < 0.05


def test_a_hole_dug_at_run_time_lets_the_particles_fall_through():
    world = vp.World(dim=2)
    solid = np.zeros((80, 60), bool)
    solid[:, :20] = True                                      # a floor 1 m thick, surface at y = 0.975
    index = world.add_collider(geometry.from_mask(solid, [-2.0, 0.0], H))
    ids = world.add_particles([[x, 1.2] for x in np.linspace(-0.2, 0.2, 3)], radius=0.08)
    world.step(1 / 60, 60)
    resting = world.positions[:, 1].copy()
    np.testing.assert_allclose(resting, 0.975 + 0.08, atol=0.01)
    world.edit_collider_mask(index, [30, 0], np.zeros((20, 20), bool))   # dig through, x in [-0.5, 0.45]
    world.step(1 / 60, 60)
    assert len(ids) == 3 and np.all(world.positions[:, 1] < 0)


def test_sampled_and_composed_colliders_round_trip_through_files_and_snapshots(tmp_path):
    scene = level_scene(200)
    world = scene.build()
    rng = np.random.default_rng(0)
    world.add_collider(geometry.smooth_union(geometry.sphere([0, 5], 0.4), geometry.capsule([-1, 5], [1, 6], 0.2),
                                             blend=0.2))
    world.add_collider(geometry.sampled(rng.normal(size=(5, 4)), [3.0, 3.0], 0.2))
    world.step(1 / 60, 30)
    points = random_points(rng, 2, lo=-7, hi=7) + np.float32([0, 3])
    expected = world.collider_distance(points)
    path = save_scene(world, tmp_path / "level.json")
    again = read_scene(path).build()
    np.testing.assert_array_equal(again.collider_distance(points), expected)
    copy = vp.World.from_snapshot(world.snapshot())
    np.testing.assert_array_equal(copy.collider_distance(points), expected)
    assert copy.state_hash() == world.state_hash()
    twin = pickle.loads(pickle.dumps(world))
    world.step(1 / 60, 20), twin.step(1 / 60, 20)
    assert twin.state_hash() == world.state_hash()


def test_the_level_keeps_thread_counts_bit_identical():
    hashes = []
    for threads in (1, 2):
        world = level_scene(600).build(threads=threads, parallel_min_items=1)
        world.step(1 / 60, 90)
        hashes.append(world.state_hash())
    assert hashes[0] == hashes[1]


@pytest.mark.parametrize("bad, field", [
    (geometry.sampled(np.full((4, 4), np.nan), [0, 0], 0.1), "values"),
    (geometry.sampled(np.zeros((4, 1)), [0, 0], 0.1), "values"),
    (geometry.sampled(np.zeros((4, 4)), [0, 0], -0.1), "cell_size"),
    (geometry.sampled(np.zeros((4, 4)), [0, np.inf], 0.1), "origin"),
    ({**geometry.from_mask(np.ones((4, 4), bool), [0, 0], 0.1), "solid": np.ones((3, 4), bool)}, "solid"),
    ({"type": "union", "operands": [geometry.box([0, 0], [1, 1])]}, "operands"),
    (geometry.smooth_union(geometry.box([0, 0], [1, 1]), geometry.sphere([0, 0], 1), blend=-1), "blend"),
    (geometry.union(geometry.box([0, 0], [1, -1]), geometry.sphere([0, 0], 1)), "half_extents"),
    ({"type": "pyramid"}, "type"),
])
def test_bad_shapes_raise_naming_the_field_and_change_nothing(bad, field):
    world = vp.World(dim=2)
    world.add_box([0, 0], [1, 1])
    before = world.snapshot()
    with pytest.raises(ValueError, match=field):
        world.add_collider(bad)
    assert world.snapshot() == before


def test_operands_nested_too_deep_are_refused():
    shape = geometry.box([0, 0], [1, 1])
    for _ in range(70):
        shape = geometry.union(shape, geometry.sphere([0, 0], 0.5))
    with pytest.raises(ValueError, match="nest"):
        vp.World(dim=2).add_collider(shape)


def test_editing_checks_its_arguments():
    world = vp.World(dim=2)
    index = world.add_collider(geometry.from_mask(np.zeros((10, 10), bool), [0, 0], 0.1))
    plain = world.add_collider(geometry.sampled(np.ones((4, 4)), [0, 0], 0.1))
    before = world.snapshot()
    with pytest.raises(ValueError, match="inside"):
        world.edit_collider_mask(index, [8, 0], np.ones((4, 4), bool))
    with pytest.raises(ValueError, match="mask"):
        world.edit_collider_mask(plain, [0, 0], np.ones((2, 2), bool))
    with pytest.raises(IndexError, match="index"):
        world.edit_collider_mask(7, [0, 0], np.ones((2, 2), bool))
    assert world.snapshot() == before


@pytest.mark.parametrize("dim", [2, 3])
def test_the_colliders_grid_gives_the_bits_of_testing_every_collider(dim):
    """Many colliders, some moving, a sampled one and a half-plane (which no grid bins): the
    grid only skips colliders, so the contacts, their order and every bit are the same."""
    hashes = []
    for grid in (True, False):
        rng = np.random.default_rng(dim)   # the same scene both times
        world = vp.World(dim=dim, collider_grid=grid)
        grip = world.add_material(friction=0.5)
        world.add_half_plane([0.0] * dim, [0.0, 1.0] + [0.0] * (dim - 2), material=grip)
        boxes = []
        for _ in range(120):
            centre = np.concatenate([[rng.uniform(-3, 3), rng.uniform(0.2, 3)], rng.uniform(-1, 1, dim - 2)])
            boxes.append(world.add_box(centre, rng.uniform(0.05, 0.3, dim), material=grip))
        world.add_collider(geometry.sampled(rng.normal(0.5, 0.3, (6,) * dim), [-1.0] + [0.5] * (dim - 1), 0.3))
        world.set_collider_velocity(boxes[0], [0.3] + [0.0] * (dim - 1))
        world.set_collider_velocity(boxes[1], angular_velocity=1.0 if dim == 2 else [0.0, 0.0, 1.0])
        positions = np.column_stack([rng.uniform(-3, 3, 400), rng.uniform(0.5, 5, 400)]
                                    + [rng.uniform(-1, 1, 400) for _ in range(dim - 2)])
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", vp.OverlapWarning)
            world.add_particles(positions, radius=0.06, material=grip)
            world.step(1 / 60, 40)
        assert world.stats["collider_contacts"] > 0
        hashes.append(world.state_hash())
    assert hashes[0] == hashes[1]


def torus_distance(p, major, minor, centre=(0.0, 0.0, 0.0)):
    q = np.asarray(p, np.float64) - centre
    return np.hypot(np.hypot(q[:, 0], q[:, 2]) - major, q[:, 1]) - minor


def test_a_torus_mesh_field_matches_the_analytic_torus_within_the_facets_and_half_a_cell():
    vertices, triangles = geometry.torus_mesh(1.0, 0.35, 48, 24)
    world = vp.World(dim=3)
    h = 0.04
    index = world.add_collider(geometry.from_mesh(vertices, triangles, h))
    points = np.random.default_rng(5).uniform(-1.5, 1.5, (20_000, 3)).astype(np.float32)
    points[:, 1] *= 0.4
    true = torus_distance(points, 1.0, 0.35)
    # The mesh's chords lie inside the true torus by at most r (1 - cos(pi / sides)) on the
    # tube and R (1 - cos(pi / segments)) round the ring.
    facets = 0.35 * (1 - np.cos(np.pi / 24)) + 1.35 * (1 - np.cos(np.pi / 48))
    near = np.abs(true) < 4 * h
    assert np.abs(world.collider_distance(points, index) - true)[near].max() < 0.5 * h + facets
    clear = np.abs(true) > h                    # the sign, everywhere away from the surface
    assert np.array_equal(world.collider_distance(points, index)[clear] < 0, true[clear] < 0)


def test_an_open_or_malformed_mesh_is_refused():
    vertices, triangles = geometry.torus_mesh(1.0, 0.35, 12, 8)
    with pytest.raises(ValueError, match="closed"):
        geometry.from_mesh(vertices, triangles[:-1], 0.1)
    with pytest.raises(ValueError, match="triangles"):
        geometry.from_mesh(vertices, triangles + len(vertices), 0.1)
    with pytest.raises(ValueError, match="vertices"):
        geometry.from_mesh(np.full_like(vertices, np.nan), triangles, 0.1)


def test_a_pour_onto_the_mesh_scene_rests_on_the_torus_and_never_inside_it():
    scene = read_scene("mesh")
    world = scene.build()
    world.step(1 / 60, 240)
    x, r = world.positions, world.radii
    d = world.collider_distance(x, 1)
    assert np.count_nonzero(d < 1.2 * r) > 50           # a heap on the torus
    assert ((r - d) / r).max() < 0.01
    assert np.linalg.norm(world.velocities, axis=1).max() < 0.05


def test_stats_read_on_a_world_with_a_sampled_collider_and_follow_its_colliders():
    # colliders() gives a sampled collider's grid as arrays: stats compares descriptions to
    # know when the container must be found again (a plain == raised ValueError there).
    world = level_scene(200).build()
    world.step(1 / 60)
    assert world.stats["escaped"] is None  # the level alone is no box-floored container
    world.add_box([0.0, -0.5], [20.0, 0.5])  # a floor under everything: now a container
    for _ in range(2):  # the second read reuses the corners found by the first
        assert world.stats["escaped"] == metrics.escaped(world.positions, world.colliders)
    assert world.stats["escaped"] is not None
