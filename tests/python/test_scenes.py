"""Scene files: the reference scene, round trips, generators and every error."""

import copy
import json

import numpy as np
import pytest

import verletpp as vp
from verletpp import scenes


def test_reference_scene_builds_with_exact_counts():
    world = vp.load_scene("reference")
    assert (len(world), len(world.distance_constraints["ids"]), len(world.colliders)) == (360, 56, 6)
    assert world.kinematic.sum() == 4
    scene = vp.read_scene("reference")
    assert scene.frames == 600 and scene.frame_dt == pytest.approx(1 / 60)
    assert scene.materials == {"default": (0.5, 0.1)}
    # mass = density * pi r^2 (2D disc)
    free = world.rows(world.groups["free"])
    np.testing.assert_allclose(world.masses[free], np.pi * world.radii[free].astype(np.float64) ** 2, rtol=1e-6)


def test_packaged_scene_is_the_shared_reference():
    # The package carries its own copy of the seed article's scene. Where the shared data is
    # laid beside the checkout (sessions and CI), it must match it field by field; the
    # structure the seed describes is checked either way.
    import pathlib
    scene = vp.read_scene("reference")
    chains = [np.flatnonzero(scene.group == f"chain{k}") for k in range(4)]
    assert [len(c) for c in chains] == [15] * 4
    assert all(scene.kinematic[c[0]] and not scene.kinematic[c[1:]].any() for c in chains)
    assert (scene.group == "free").sum() == 300 and not scene.kinematic[scene.group == "free"].any()
    here = pathlib.Path(__file__).resolve()
    found = [p / "shared" / "scenes" / "reference.json" for p in here.parents if (p / "shared" / "scenes" / "reference.json").exists()]
    if found:
        seed = json.loads(found[0].read_text())
        np.testing.assert_array_equal(scene.positions, [p["position"] for p in seed["particles"]])
        np.testing.assert_array_equal(scene.radius, [p["radius"] for p in seed["particles"]])
        np.testing.assert_array_equal(scene.pairs, [[j["a"], j["b"]] for j in seed["distance_joints"]])
        assert [c["center"] for c in scene.colliders] == [b["center"] for b in seed["boxes"]]


@pytest.mark.parametrize("name", ["reference", "reference3d"])
def test_round_trip_gives_the_same_world(tmp_path, name):
    world = vp.load_scene(name)
    world.step(1 / 60, 30)  # moving, with velocities
    path = vp.save_scene(world, tmp_path / "saved.json")
    again = vp.load_scene(path)
    assert again.state_hash() == world.state_hash()
    assert len(again) == len(world) and len(again.colliders) == len(world.colliders)
    np.testing.assert_array_equal(again.masses, world.masses)
    np.testing.assert_array_equal(again.distance_constraints["rest_length"], world.distance_constraints["rest_length"])
    assert again.colliders == world.colliders
    assert {g: list(v) for g, v in again.groups.items()} == {g: list(v) for g, v in world.groups.items()}
    # and a second round trip is a fixed point of the file itself
    path2 = vp.save_scene(again, tmp_path / "saved2.json")
    assert json.loads(path2.read_text()) == json.loads(path.read_text())


def test_every_collider_type_round_trips(tmp_path):
    world = vp.World(dim=2)
    m = world.add_material(0.3, 0.2)
    world.add_particles([[0, 1], [1, 1]], radius=0.1, material=m)
    world.add_distance_constraints([[0, 1]], compliance=1e-3, break_strain=0.05)
    world.add_distance_constraints([[0, 1]], damping=2.0, rope=True)
    world.add_box((0, -1), (2, 0.5), material=m)
    world.add_oriented_box((3, 0), (1, 0.2), angle=0.3)
    world.add_sphere((5, 0), 1.0)
    world.add_capsule((-3, 0), (-2, 1), 0.2)
    world.add_half_plane((0, -2), (0, 1))
    again = vp.load_scene(vp.save_scene(world, tmp_path / "all.json"))
    assert [c["type"] for c in again.colliders] == ["box", "oriented_box", "sphere", "capsule", "half_plane"]
    for a, b in zip(again.colliders, world.colliders):
        assert a.keys() == b.keys()
        for key in a:
            if key in ("material", "type"):
                continue
            np.testing.assert_allclose(a[key], b[key], rtol=1e-6)
    c = again.distance_constraints
    assert c["compliance"][0] == pytest.approx(1e-3) and c["break_strain"][0] == pytest.approx(0.05)
    assert c["damping"].tolist() == [0.0, 2.0] and c["rope"].tolist() == [False, True]
    assert again.state_hash() == world.state_hash()


def _reference_doc():
    return json.loads((scenes._PACKAGE_DIR / "reference.json").read_text())


BAD_FIELDS = [
    ("format", lambda d: d.update(format="other")),
    ("version", lambda d: d.update(version=2)),
    ("dim", lambda d: d.update(dim=4)),
    ("gravity", lambda d: d.update(gravity=[0, "down"])),
    ("frame_dt", lambda d: d.update(frame_dt=0)),
    ("frames", lambda d: d.update(frames=1.5)),
    ("substeps", lambda d: d.update(substeps=0)),
    ("materials.default.friction", lambda d: d["materials"]["default"].update(friction=-1)),
    ("materials.default.restitution", lambda d: d["materials"]["default"].update(restitution=2)),
    ("particles", lambda d: d.update(particles={})),
    ("particles[3].position", lambda d: d["particles"][3].update(position=[1.0])),
    ("particles[3].radius", lambda d: d["particles"][3].update(radius=-0.1)),
    ("particles[3].radius", lambda d: d["particles"][3].pop("radius")),
    ("particles[3].mass", lambda d: d["particles"][3].update(mass=0)),
    ("particles[3].kinematic", lambda d: d["particles"][3].update(kinematic="yes")),
    ("particles[3].material", lambda d: d["particles"][3].update(material="steel")),
    ("distance_constraints[2].b", lambda d: d["distance_constraints"][2].update(b=10_000)),
    ("distance_constraints[2]", lambda d: d["distance_constraints"][2].update(b=d["distance_constraints"][2]["a"])),
    ("distance_constraints[2].rest_length", lambda d: d["distance_constraints"][2].update(rest_length=-1)),
    ("distance_constraints[2].damping", lambda d: d["distance_constraints"][2].update(damping=-1)),
    ("distance_constraints[2].rope", lambda d: d["distance_constraints"][2].update(rope="yes")),
    ("colliders[1].type", lambda d: d["colliders"][1].update(type="cone")),
    ("colliders[1].half_extents", lambda d: d["colliders"][1].update(half_extents=[1, 0])),
    ("colliders[1].center", lambda d: d["colliders"][1].pop("center")),
]


@pytest.mark.parametrize("field,spoil", BAD_FIELDS, ids=[f for f, _ in BAD_FIELDS])
def test_malformed_scene_names_the_file_and_the_field(tmp_path, field, spoil):
    doc = _reference_doc()
    spoil(doc)
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(vp.SceneError) as error:
        vp.load_scene(path)
    message = str(error.value)
    assert str(path) in message and field in message


def test_unreadable_and_missing_scenes(tmp_path):
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(vp.SceneError, match="not valid JSON"):
        vp.read_scene(tmp_path / "broken.json")
    with pytest.raises(vp.SceneError, match="no such scene"):
        vp.read_scene(tmp_path / "nowhere.json")


@pytest.mark.parametrize("dim", [2, 3])
def test_pile_generator(dim):
    scene = vp.pile(1000, dim, radius=0.1, radius_spread=0.4)
    assert scene.particle_count == 1000 and scene.dim == dim
    assert scene.radius.min() >= 0.08 - 1e-12 and scene.radius.max() <= 0.12 + 1e-12
    world = scene.build()
    assert world.find_contacts("grid").shape == (0, 2)  # poured from a lattice: no initial overlap
    world.step(1 / 60, 120)
    x = world.positions
    assert np.isfinite(x).all() and x[:, 1].min() > 0.0  # nothing fell through the floor


def test_reference_3d_keeps_the_counts():
    world = vp.load_scene("reference3d")
    assert world.dim == 3 and len(world) == 360 and len(world.distance_constraints["ids"]) == 56
    assert len(world.colliders) == 8


def test_list_scenes_names_everything_load_scene_accepts():
    names = vp.list_scenes()
    assert {"reference", "reference3d", "pile"} <= set(names)
    for name in names:
        assert isinstance(vp.read_scene(name), vp.Scene)


def test_reference_run_is_stable_and_settles():
    # 600 frames at the defaults: the bounds the benchmark issue sets for verletpp.
    world = vp.load_scene("reference")
    free = world.rows(world.groups["free"])
    peak_strain, peak_pen, energy = 0.0, 0.0, []
    for _ in range(600):
        world.step(1 / 60)
        peak_strain = max(peak_strain, float(np.abs(world.constraint_strains()).max()))
        r = world.radii
        peak_pen = max(peak_pen, float((np.maximum(0, r - world.collider_distance(world.positions)) / r).max()))
        v = world.velocities[free].astype(np.float64)
        energy.append(0.5 * float((world.masses[free] * (v ** 2).sum(1)).sum()))
    x = world.positions
    assert np.isfinite(x).all()
    assert (np.abs(x[:, 0]) < 11).all() and (x[:, 1] > 0).all()          # nothing escaped the container
    assert np.abs(world.constraint_strains()).max() < 0.01                 # final joint strain < 1%
    assert peak_pen < 0.05                                                  # penetration < 5% of radius
    assert peak_strain < 0.05
    speed = np.linalg.norm(world.velocities[free], axis=1)
    assert np.median(speed) < 0.05 and np.mean(speed < 0.2) > 0.85        # the free spheres have settled
    assert energy[-1] < 0.05 * max(energy)
