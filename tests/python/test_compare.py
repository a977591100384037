"""verletpp.pymunk_twin and verletpp.compare: the pymunk twin of a scene and side-by-side runs
(the metrics: test_metrics.py)."""

import math

import numpy as np
import pytest

import verletpp as vp
from verletpp import compare, metrics, pymunk_twin, scenes

pymunk = pytest.importorskip("pymunk")


@pytest.fixture(scope="module")
def reference():
    return vp.read_scene("reference")


@pytest.fixture(scope="module")
def reference_pymunk(reference):
    return pymunk_twin.build_pymunk(reference)


# ----------------------------------------------------------------------- the pymunk scene
def test_reference_counts(reference_pymunk):
    shapes = reference_pymunk.space.shapes
    circles = [s for s in shapes if isinstance(s, pymunk.Circle)]
    pins = [c for c in reference_pymunk.space.constraints if isinstance(c, pymunk.PinJoint)]
    boxes = [s for s in shapes if isinstance(s, pymunk.Poly) and s.body.body_type == pymunk.Body.STATIC
             and len(s.get_vertices()) == 4]
    assert len(circles) == 360
    assert len(pins) == 56 and len(reference_pymunk.space.constraints) == 56
    assert len(boxes) == 6 and len(shapes) == 366
    assert len(reference_pymunk.bodies) == 360


def test_reference_boxes_match_scene(reference, reference_pymunk):
    for c, shape in zip(reference.colliders, reference_pymunk.collider_shapes):
        bb = shape.bb
        lo = np.subtract(c["center"], c["half_extents"])
        hi = np.add(c["center"], c["half_extents"])
        np.testing.assert_allclose([bb.left, bb.bottom, bb.right, bb.top], [lo[0], lo[1], hi[0], hi[1]], atol=1e-9)


def test_reference_masses_match_verletpp(reference, reference_pymunk):
    world = vp.load_scene("reference")
    free = ~world.kinematic
    np.testing.assert_array_equal(free, [b.body_type == pymunk.Body.DYNAMIC for b in reference_pymunk.bodies])
    pm_mass = np.array([b.mass for b in reference_pymunk.bodies])
    np.testing.assert_allclose(pm_mass[free], world.masses[free], rtol=1e-6)
    for body, r in zip(reference_pymunk.bodies, reference.radius):
        if body.body_type == pymunk.Body.DYNAMIC:
            assert body.moment == pytest.approx(pymunk.moment_for_circle(body.mass, 0, r))
    # pinned chain ends are static bodies at their scene positions
    pinned = [b for b in reference_pymunk.bodies if b.body_type == pymunk.Body.STATIC]
    assert len(pinned) == int(reference.kinematic.sum()) > 0


def test_reference_pins_at_rest_length(reference, reference_pymunk):
    rest = scenes.scene_rest_lengths(reference)
    for joint, (a, b), length in zip(reference_pymunk.joints, reference.pairs, rest):
        assert joint.distance == pytest.approx(length, abs=1e-12)
        assert joint.a is reference_pymunk.bodies[a] and joint.b is reference_pymunk.bodies[b]
        assert tuple(joint.anchor_a) == (0, 0) and tuple(joint.anchor_b) == (0, 0)
        assert joint.collide_bodies   # chain links collide with each other, as in verletpp


def test_reference_materials_multiply_to_scene_values(reference_pymunk):
    for shape in reference_pymunk.space.shapes:
        assert shape.friction * shape.friction == pytest.approx(0.5)
        assert shape.elasticity * shape.elasticity == pytest.approx(0.1)


def test_reference_space_settings(reference_pymunk):
    assert tuple(reference_pymunk.space.gravity) == (0.0, -9.81)
    assert reference_pymunk.space.iterations == 10
    assert pymunk_twin.build_pymunk(vp.read_scene("reference"), iterations=3).space.iterations == 3


def test_batch_read_is_in_scene_order(reference):
    pm = pymunk_twin.build_pymunk(reference)
    np.testing.assert_array_equal(pm.positions(), reference.positions)
    pm.step(1 / 60, 2)
    x, v = pm.state()
    np.testing.assert_array_equal(x, [tuple(b.position) for b in pm.bodies])
    np.testing.assert_array_equal(v, [tuple(b.velocity) for b in pm.bodies])
    assert np.any(v[~reference.kinematic] != 0)


def test_step_runs_substeps_of_frame_dt_over_substeps(reference):
    a, b = pymunk_twin.build_pymunk(reference), pymunk_twin.build_pymunk(reference)
    a.step(1 / 60, 4)
    for _ in range(4):
        b.space.step(1 / 240)
    np.testing.assert_array_equal(a.positions(), b.positions())
    c = pymunk_twin.build_pymunk(reference)
    c.step(1 / 60, 1)
    assert not np.array_equal(a.positions(), c.positions())
    with pytest.raises(ValueError):
        a.step(1 / 60, 0)


def test_3d_scene_is_refused():
    with pytest.raises(ValueError, match="2D"):
        pymunk_twin.build_pymunk(vp.read_scene("reference3d"))


def _mixed_scene():
    colliders = [
        {"type": "half_plane", "point": [0.0, 0.0], "normal": [0.0, 2.0], "material": "a"},
        {"type": "sphere", "center": [3.0, 1.0], "radius": 0.5, "material": "b"},
        {"type": "capsule", "start": [-3.0, 1.0], "end": [-2.0, 2.0], "radius": 0.25, "material": "a"},
        {"type": "oriented_box", "center": [6.0, 1.0], "half_extents": [1.0, 0.5], "material": "b",
         "rotation": [[math.cos(0.4), -math.sin(0.4)], [math.sin(0.4), math.cos(0.4)]]},
        {"type": "box", "center": [-6.0, 1.0], "half_extents": [0.5, 1.0], "material": "a"},
    ]
    positions = [[0.0, 5.0], [0.0, 4.0], [1.0, 4.0]]
    return vp.Scene(name="mixed", dim=2, gravity=(0.0, -9.81), materials={"a": (0.8, 0.3), "b": (0.2, 0.0)},
                    positions=positions, radius=[0.1, 0.2, 0.3], mass=[np.nan, 2.0, np.nan], density=3.0,
                    kinematic=[True, False, False], material=["a", "b", "a"], velocity=[[0, 0], [1, 0], [0, -1]],
                    pairs=[[0, 1], [1, 2]], rest_length=[np.nan, 0.5], compliance=[0.0, 1e-3], colliders=colliders)


def test_every_collider_type_matches_the_numpy_sdf():
    scene = _mixed_scene()
    pm = pymunk_twin.build_pymunk(scene)
    rng = np.random.default_rng(1)
    for c, shape in zip(scene.colliders, pm.collider_shapes):
        lo, hi = metrics.collider_bounds(c)
        lo, hi = np.where(np.isfinite(lo), lo, -2.0) - 0.5, np.where(np.isfinite(hi), hi, 2.0) + 0.5
        points = rng.uniform(lo, hi, (200, 2))
        expected = metrics.collider_sdf(points, c)
        got = np.array([shape.point_query(tuple(p)).distance for p in points])
        np.testing.assert_allclose(got, expected, atol=1e-9)
        friction, restitution = scene.materials[c["material"]]
        assert shape.friction ** 2 == pytest.approx(friction) and shape.elasticity ** 2 == pytest.approx(restitution)


def test_mixed_scene_particles_and_constraints():
    scene = _mixed_scene()
    pm = pymunk_twin.build_pymunk(scene)
    assert pm.bodies[0].body_type == pymunk.Body.STATIC
    np.testing.assert_allclose([pm.bodies[1].mass, pm.bodies[2].mass], [2.0, 3.0 * math.pi * 0.09])
    np.testing.assert_allclose(pm.velocities()[1:], [[1, 0], [0, -1]])
    pin, spring = pm.joints
    assert isinstance(pin, pymunk.PinJoint) and pin.distance == pytest.approx(1.0)   # NaN rest: scene distance
    assert isinstance(spring, pymunk.DampedSpring)
    assert spring.rest_length == 0.5 and spring.stiffness == pytest.approx(1e3)
    assert pm.shapes[1].friction ** 2 == pytest.approx(0.2) and pm.shapes[2].friction ** 2 == pytest.approx(0.8)


def test_half_plane_holds_a_particle():
    scene = vp.Scene(name="plane", dim=2, gravity=(0.0, -9.81), positions=[[0.0, 1.0]], radius=0.1,
                     colliders=[{"type": "half_plane", "point": [0.0, 0.0], "normal": [0.0, 1.0], "material": "default"}])
    # pymunk's default collision_slop (0.1 length units) lets a 0.1 m circle sink about halfway
    loose = pymunk_twin.build_pymunk(scene)
    tight = pymunk_twin.build_pymunk(scene, collision_slop=0.001)
    assert tight.space.collision_slop == 0.001 and loose.space.collision_slop == pytest.approx(0.1)
    for _ in range(120):
        loose.step(1 / 60, 1)
        tight.step(1 / 60, 1)
    assert tight.positions()[0, 1] == pytest.approx(0.1, abs=0.005)
    assert 0.0 < loose.positions()[0, 1] < 0.1
    with pytest.raises(ValueError, match="no attribute"):
        pymunk_twin.build_pymunk(scene, not_a_setting=1)


def test_breakable_constraint_breaks():
    scene = vp.Scene(name="break", dim=2, gravity=(0.0, -9.81), positions=[[0.0, 1.0], [0.0, 0.5]], radius=0.1,
                     mass=[1.0, 1000.0], kinematic=[True, False], pairs=[[0, 1]], rest_length=[0.5],
                     compliance=[1e-2], break_strain=[0.05])
    pm = pymunk_twin.build_pymunk(scene)
    for _ in range(60):
        pm.step(1 / 60, 2)
    assert pm.broken == 1 and len(pm.joints) == 0 and len(pm.space.constraints) == 0


def test_twin_leaves_the_scenes_excluded_pairs_out_of_the_overlap():
    bridge = vp.read_scene("bridge")                 # joined truss nodes overlap and never collide
    pm = pymunk_twin.build_pymunk(bridge)
    np.testing.assert_array_equal(pm.excluded, bridge.collision_exclusions)
    x, v = pm.state()
    every_pair = metrics.quality(x, v, pm.radii, pm.masses, pm.kinematic, pm.pairs, pm.rest_length, pm.colliders)
    assert pm.quality()["max_overlap"] < every_pair["max_overlap"]


# ------------------------------------------------------------------------ side by side
def test_short_side_by_side(reference):
    result = compare.run_side_by_side(reference, frames=20, warmup=5, pymunk_substeps=2)
    assert result["frames"] == 20 and result["warmup"] == 5
    assert math.isfinite(result["ratio"]) and result["ratio"] > 0
    for engine in ("verletpp", "pymunk"):
        r = result[engine]
        assert len(r["frame_ms"]) == 20 and all(t > 0 for t in r["frame_ms"])
        assert 0 < r["median_ms"] <= r["p95_ms"] and math.isfinite(r["p95_ms"])
        for name, values in r["series"].items():
            assert len(values) == 20 and all(math.isfinite(v) for v in values), name
        for name in ("max_strain_pct", "max_overlap", "max_penetration"):
            assert r["peak"][name] >= r["final"][name] and r["peak"][name] == max(r["series"][name])
        assert r["final"]["escaped"] == 0
        assert r["positions"].shape == (360, 2) and np.all(np.isfinite(r["positions"]))
        # after 20 frames everything has fallen, and both engines agree roughly on how far
        assert r["final"]["mean_height_free"] < metrics.quality(
            reference.positions, np.zeros((360, 2)), reference.radius, scenes.scene_masses(reference),
            reference.kinematic, reference.pairs, scenes.scene_rest_lengths(reference),
            reference.colliders)["mean_height_free"] - 0.3
        assert r["final"]["kinetic_energy"] > 0
    assert result["verletpp"]["final"]["max_strain_pct"] < 5
    assert result["ratio"] == pytest.approx(result["pymunk"]["median_ms"] / result["verletpp"]["median_ms"])
    assert result["verletpp"]["final"]["mean_height_free"] == pytest.approx(
        result["pymunk"]["final"]["mean_height_free"], abs=0.2)
    assert result["pymunk"]["substeps"] == 2


def test_side_by_side_passes_settings(reference):
    result = compare.run_side_by_side(reference, frames=3, warmup=30, verletpp_settings={"substeps": 2},
                                      pymunk_iterations=4, repetitions=2)
    assert result["warmup"] == 2 and result["repetitions"] == 2
    assert result["verletpp"]["settings"]["substeps"] == 2
    assert result["pymunk"]["iterations"] == 4
    with pytest.raises(ValueError):
        compare.run_side_by_side(reference, frames=0)


def test_compare_keeps_the_twins_old_names():
    # The twin and the scene arrays moved out of compare; code that imported them from there still works.
    assert compare.build_pymunk is pymunk_twin.build_pymunk and compare.PymunkScene is pymunk_twin.PymunkScene
    assert compare.scene_masses is scenes.scene_masses and compare.scene_rest_lengths is scenes.scene_rest_lengths
