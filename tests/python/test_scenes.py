"""Scene files: the reference scene, round trips, generators and every error."""

import json

import numpy as np
import pytest

import verletpp as vp
from verletpp import builders
from verletpp import scene_library, scenes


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


@pytest.mark.parametrize("name", ["reference", "reference3d", "bridge", "cloth", "blobs", "tanks"])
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
    assert again.constraint_counts == world.constraint_counts
    np.testing.assert_array_equal(again.excluded_pairs, world.excluded_pairs)
    # and a second round trip is a fixed point of the file itself
    path2 = vp.save_scene(again, tmp_path / "saved2.json")
    assert json.loads(path2.read_text()) == json.loads(path.read_text())
    # The structures (rest shapes, fitted rotations, rest volumes, pins) came back exactly:
    # both worlds go on in step.
    world.step(1 / 60, 30)
    again.step(1 / 60, 30)
    assert again.state_hash() == world.state_hash()


def test_every_structure_type_round_trips(tmp_path):
    world = vp.World(dim=3)
    ids = world.add_particles(np.random.default_rng(2).uniform(-1, 1, (12, 3)) + [0, 2, 0], radius=0.05)
    world.add_angle_constraints([ids[:3]], compliance=1e-3)
    world.add_angle_constraints([ids[3:6]], min_angle=0.5, max_angle=2.5)
    world.add_shape_group(ids[6:10], stiffness=0.8)
    builders.soft_blob(world, (3, 2, 0), 0.5, 12, pressure=1.1)
    world.add_pins(ids[10:11], [[0, 3, 0]], compliance=1e-4)
    world.exclude_collisions([[ids[0], ids[11]]])
    world.step(1 / 60, 20)
    again = vp.load_scene(vp.save_scene(world, tmp_path / "all.json"))
    for key in ("angle_constraints", "pins", "volume_constraints"):
        for field, value in getattr(world, key).items():
            if field != "ids":
                np.testing.assert_array_equal(np.concatenate(value) if isinstance(value, list) else value,
                                              np.concatenate(getattr(again, key)[field])
                                              if isinstance(value, list) else getattr(again, key)[field])
    for field in ("stiffness", "centers", "rotations"):
        np.testing.assert_array_equal(again.shape_groups[field], world.shape_groups[field])
    np.testing.assert_array_equal(again.excluded_pairs, world.excluded_pairs)
    world.step(1 / 60, 20)
    again.step(1 / 60, 20)
    assert again.state_hash() == world.state_hash()


def test_a_hand_written_structure_scene(tmp_path):
    doc = {"format": "verletpp-scene", "version": 1, "dim": 2,
           "particles": [{"position": [x, 1.0], "radius": 0.1} for x in (0.0, 0.2, 0.4, 0.9)],
           "angle_constraints": [{"particles": [0, 1, 2], "angle": 3.0}],
           "shape_groups": [{"particles": [1, 2, 3]}],
           "volume_constraints": [{"faces": [[0, 1], [1, 3], [3, 0]], "pressure": 1.0}],
           "pins": [{"particle": 0}]}
    doc["particles"][3]["position"] = [0.5, 1.5]
    path = tmp_path / "hand.json"
    path.write_text(json.dumps(doc))
    world = vp.load_scene(path)
    assert world.constraint_counts == {"distance": 0, "long_range": 0, "angle": 1, "shape": 1, "volume": 1, "pin": 1}
    assert world.angle_constraints["min_angle"][0] == pytest.approx(3.0)
    np.testing.assert_array_equal(world.pins["targets"], [[0.0, 1.0]])    # pinned where it is
    assert len(world.excluded_pairs) > 0                                   # the group's touching members
    world.step(1 / 60, 10)
    assert np.all(np.isfinite(world.positions))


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
    return json.loads((scene_library.PACKAGE_DIR / "reference.json").read_text())


def _spoiled(spoil) -> bytes:
    """The reference scene's document, changed by `spoil(doc)`, as file bytes."""
    doc = _reference_doc()
    spoil(doc)
    return json.dumps(doc).encode()


BAD_FIELDS = [
    ("format", lambda d: d.update(format="other")),
    ("version", lambda d: d.update(version=3)),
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
    ("angle_constraints[0].particles", lambda d: d.update(angle_constraints=[{"particles": [0, 1]}])),
    ("angle_constraints[0].particles", lambda d: d.update(angle_constraints=[{"particles": [0, 1, 1]}])),
    ("angle_constraints[0]", lambda d: d.update(angle_constraints=[{"particles": [0, 1, 2], "min_angle": 1.0}])),
    ("angle_constraints[0].max_angle", lambda d: d.update(
        angle_constraints=[{"particles": [0, 1, 2], "min_angle": 1.0, "max_angle": 0.0}])),
    ("shape_groups[0].particles", lambda d: d.update(shape_groups=[{"particles": [0, 99999]}])),
    ("shape_groups[0].stiffness", lambda d: d.update(shape_groups=[{"particles": [0, 1], "stiffness": 2}])),
    ("shape_groups[0].rest_offsets", lambda d: d.update(shape_groups=[{"particles": [0, 1], "rest_offsets": [[0, 0]]}])),
    ("volume_constraints[0].faces", lambda d: d.update(volume_constraints=[{"faces": [[0, 1], [1, 2]]}])),
    ("volume_constraints[0].faces[1]", lambda d: d.update(volume_constraints=[{"faces": [[0, 1], [1], [2, 0]]}])),
    ("volume_constraints[0].pressure", lambda d: d.update(
        volume_constraints=[{"faces": [[0, 1], [1, 2], [2, 0]], "pressure": 0}])),
    ("pins[0].target", lambda d: d.update(pins=[{"particle": 0, "target": [1.0]}])),
    ("pins[0].particle", lambda d: d.update(pins=[{"particle": -1}])),
    ("collision_exclusions[0]", lambda d: d.update(collision_exclusions=[[0, 0]])),
    ("collision_exclusions", lambda d: d.update(collision_exclusions={})),
    ("shape_groups[0].rotation", lambda d: d.update(shape_groups=[{"particles": [0, 1], "rotation": [0.5]}])),
    ("angle_constraints[0].max_angle", lambda d: d.update(
        angle_constraints=[{"particles": [0, 1, 2], "min_angle": -4.0, "max_angle": 4.0}])),
    # Long-range attachments are rigid and unbreakable, and their paths name links only.
    ("distance_constraints[1]", lambda d: d["distance_constraints"][1].update(long_range=True, compliance=0.01)),
    ("distance_constraints[1].path", lambda d: (d["distance_constraints"][0].update(long_range=True),
                                                d["distance_constraints"][1].update(long_range=True, path=[0, 0]))),
]


def test_structures_the_reader_cannot_check_fail_at_build_naming_the_entry(tmp_path):
    doc = _reference_doc()
    doc["volume_constraints"] = [{"faces": [[0, 1], [1, 2], [2, 0]]}, {"faces": [[0, 1], [1, 2], [0, 2]]}]
    path = tmp_path / "open.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(vp.SceneError) as error:
        vp.load_scene(path)
    assert "volume_constraints[1]" in str(error.value) and "closed" in str(error.value)
    doc = {"format": "verletpp-scene", "version": 1, "dim": 3,
           "particles": [{"position": [x, 0.0, 0.0], "radius": 0.1} for x in (0.0, 0.3, 0.6)],
           "angle_constraints": [{"particles": [0, 1, 2], "angle": 4.0}]}     # > pi: no 3D angle
    path.write_text(json.dumps(doc))
    with pytest.raises(vp.SceneError) as error:
        vp.load_scene(path)
    assert str(path) in str(error.value) and "angle_constraints[0].angle" in str(error.value)


@pytest.mark.parametrize("field,spoil", BAD_FIELDS, ids=[f for f, _ in BAD_FIELDS])
def test_malformed_scene_names_the_file_and_the_field(tmp_path, field, spoil):
    path = tmp_path / "bad.json"
    path.write_bytes(_spoiled(spoil))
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


def test_the_bridge_scene_holds_the_light_ball_and_breaks_under_the_heavy_one():
    world = vp.load_scene("bridge")
    light, heavy = world.rows(world.groups["load"])
    broken_at = []
    for frame in range(150):
        world.step(1 / 60)
        broken_at += [frame] * len(world.broken_constraints[0])
        if frame == 45:                                    # the 5 kg ball has landed and rests on the deck
            assert not broken_at and world.positions[light, 1] > 4.0
    assert broken_at and broken_at[0] > 45                 # the 400 kg ball lands at about frame 55
    assert world.positions[heavy, 1] < 1.0                 # and falls through to the valley floor


def test_the_tanks_and_crates_come_to_rest_stacked():
    world = vp.load_scene("tanks")
    world.step(1 / 60, 480)                                # the crate stack sways a while before it settles
    assert np.abs(world.velocities).max() < 0.01
    centers = {name: world.positions[world.rows(ids)].mean(axis=0) for name, ids in world.groups.items()}
    assert centers["crate2"][1] > centers["crate1"][1] + 0.9 > centers["crate0"][1] + 1.8
    assert np.all(np.abs(world.shape_groups["rotations"][:5]) < 0.3)   # tanks and stacked crates stay upright


def test_the_blobs_and_cloth_scenes_keep_their_shape():
    blobs = vp.load_scene("blobs")
    target = blobs.volume_constraints["rest_volume"] * blobs.volume_constraints["pressure"]
    blobs.step(1 / 60, 300)
    assert np.all(np.abs(blobs.enclosed_volumes() / target - 1) < 0.05)
    assert np.all(np.abs(blobs.positions[:, 0]) < 4.0) and blobs.positions[:, 1].min() > 0
    cloth = vp.load_scene("cloth")
    cloth.step(1 / 60, 240)
    rest = cloth.distance_constraints["rest_length"]
    structural = rest < 1.01 * rest.min()             # grid neighbours: the shortest links
    assert structural.sum() == 2 * 28 * 27
    assert np.all(np.isfinite(cloth.positions))
    assert np.abs(cloth.constraint_strains()[structural]).max() < 0.05


UNKNOWN_KEYS = [
    ("colour", lambda d: d.update(colour="red")),
    ("particles[3].colour", lambda d: d["particles"][3].update(colour="red")),
    ("materials.default.bounce", lambda d: d["materials"]["default"].update(bounce=0.5)),
    ("distance_constraints[2].stiffness", lambda d: d["distance_constraints"][2].update(stiffness=1.0)),
    ("colliders[0].radius", lambda d: d["colliders"][0].update(radius=1.0)),     # a box has no radius
    ("pins[0].mass", lambda d: d.update(pins=[{"particle": 0, "mass": 1.0}])),
]


@pytest.mark.parametrize("path,spoil", UNKNOWN_KEYS, ids=[p for p, _ in UNKNOWN_KEYS])
def test_an_unknown_key_is_an_error_naming_the_key_and_its_path(tmp_path, path, spoil):
    file = tmp_path / "typo.json"
    file.write_bytes(_spoiled(spoil))
    with pytest.raises(vp.SceneError) as error:
        vp.read_scene(file)
    assert str(error.value) == f"{file}: {path}: unknown key"


def test_the_published_schema_is_valid_and_accepts_every_packaged_scene():
    import jsonschema

    schema = json.loads(scenes.SCHEMA_PATH.read_text())
    jsonschema.Draft202012Validator.check_schema(schema)
    validator = jsonschema.Draft202012Validator(schema)
    for name in vp.list_scenes():
        doc = json.loads(json.dumps(scenes.scene_to_dict(vp.read_scene(name))))
        assert list(validator.iter_errors(doc)) == [], name
    doc = _reference_doc()
    doc["particles"][0]["colour"] = "red"
    assert [e.validator for e in validator.iter_errors(doc)] == ["additionalProperties"]


def test_the_bridge_breaks_by_load_the_same_way_at_any_solver_setting():
    """Breaking by force: at 8 x 4, 16 x 4 and 16 x 12 the 5 kg ball rests on the deck, the
    400 kg one lands at about frame 55, the same member goes first and others follow
    (progressively, over several frames: 3 members at 8 x 4, 5-7 at 16 substeps). By
    strain, 8 x 4 broke under the light ball."""
    firsts = []
    for substeps, iterations in ((8, 4), (16, 4), (16, 12)):
        world = vp.read_scene("bridge").build(substeps=substeps, iterations=iterations)
        breaks = []
        for frame in range(90):
            world.step(1 / 60)
            breaks += [(frame, int(i)) for i in world.broken_constraints[0]]
        assert breaks and breaks[0][0] > 50, (substeps, iterations, breaks[:3])
        assert len({frame for frame, _ in breaks}) >= 3 and len(breaks) >= 3
        firsts.append(breaks[0][1])
    assert len(set(firsts)) == 1, firsts


MALFORMED = {
    "utf16-garbage.json": b"\xff\xfe{\x00\xd8\x00",
    "latin1.json": b'{"name": "caf\xe9"}',
    "deep.json": b"[" * 50_000 + b"]" * 50_000,
    "not-object.json": b"[1, 2]",
    "frames-huge.json": _spoiled(lambda d: d.update(frames=10 ** 400)),
    "gravity-1e39.json": _spoiled(lambda d: d.update(gravity=[0.0, -1e39])),
    "radius-1e39.json": _spoiled(lambda d: d["particles"][0].update(radius=1e39)),
    "density-tiny.json": _spoiled(lambda d: d.update(density=1e-300)),
    "substeps-2-31.json": _spoiled(lambda d: d.update(substeps=2 ** 31)),
    "rotation-skewed.json": _spoiled(lambda d: d["colliders"].append(
        {"type": "oriented_box", "center": [0, 30], "half_extents": [1, 1], "rotation": [[1, 0.5], [0, 1]]})),
    "half-plane-tiny-normal.json": _spoiled(lambda d: d["colliders"].append(
        {"type": "half_plane", "point": [0, -5], "normal": [0, 1e-30]})),
}


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_a_malformed_scene_file_is_one_line_and_exit_2_from_the_cli(tmp_path, name):
    """Untrusted input: every malformed file is a SceneError, so the CLI prints one line and
    exits 2, never a traceback (each of these printed one before)."""
    import subprocess
    import sys

    content = MALFORMED[name]
    path = tmp_path / name
    path.write_bytes(content)
    out = subprocess.run([sys.executable, "-m", "verletpp", "run", str(path), "--frames", "1"],
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert len(out.stderr.strip().splitlines()) == 1 and "Traceback" not in out.stderr, out.stderr
    assert str(path) in out.stderr or "reference" in out.stderr


def test_a_200_mb_scene_file_is_refused_before_it_is_read(tmp_path):
    """A file over the size limit is one line and exit 2 from the CLI, refused by its size
    before any of it is read (the file here is sparse: 200 MB of zeros that take no disk);
    what has no size (a pipe, /dev/zero) is read up to the limit, no further."""
    import subprocess
    import sys

    path = tmp_path / "huge.json"
    with open(path, "wb") as file:
        file.truncate(200 * 2**20)
    out = subprocess.run([sys.executable, "-c", (
        "import sys\n"
        "from verletpp.cli import main\n"
        f"code = main(['run', {str(path)!r}, '--frames', '1'])\n"
        # this process's own peak (ru_maxrss would count the parent's, from before exec)
        "print(next(l for l in open('/proc/self/status') if l.startswith('VmHWM')).split()[1])\n"
        "sys.exit(code)")], capture_output=True, text=True, timeout=120)
    assert out.returncode == 2, (out.stdout, out.stderr)
    assert len(out.stderr.strip().splitlines()) == 1 and "longer than 134,217,728 bytes" in out.stderr
    assert int(out.stdout.split()[-1]) < 150 * 1024        # peak RSS in KiB: nothing of the file read
    with pytest.raises(vp.SceneError, match="longer than 1,000 bytes"):
        vp.read_scene("/dev/zero", max_bytes=1000)


def test_the_scene_size_limit_can_be_raised_and_lowered(tmp_path):
    path = vp.save_scene(vp.pile(50, 2).build(), tmp_path / "small.json")
    size = path.stat().st_size
    assert vp.read_scene(path, max_bytes=size).particle_count == 50
    with pytest.raises(vp.SceneError, match=f"longer than {size - 1:,} bytes"):
        vp.read_scene(path, max_bytes=size - 1)
    with pytest.raises(ValueError, match="max_bytes"):
        vp.read_scene(path, max_bytes=-1)
    from verletpp.cli import main
    assert main(["run", str(path), "--frames", "1", "--max-scene-mb", str(size / 2**20 / 2)]) == 2
    assert main(["run", str(path), "--frames", "1", "--max-scene-mb", "0"]) == 2
    assert main(["run", str(path), "--frames", "1", "--max-scene-mb", "1"]) == 0
