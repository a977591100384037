"""verletpp.recording: Recorder writes .rrd files that read_recording (rerun's reader) reads back."""

import math
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

import verletpp as vp
from verletpp.rotation import rotation_matrix

DT = 1.0 / 60.0
FRAMES = 50


@pytest.fixture
def rr():
    import rerun     # a dependency of verletpp: a missing one fails, never skips

    return rerun


def recording_module():
    from verletpp import recording
    return recording


def chains_scene():
    """2D: 4 hanging chains of 15 (top one kinematic), 300 free particles above a floor box and two
    walls, a kinematic pair pulled apart so that its breakable constraint breaks in the first frame,
    and one collider of every other type."""
    world = vp.World(dim=2, threads=1)
    rng = np.random.default_rng(7)
    chains = []
    for c in range(4):
        x = np.stack([np.full(15, -6.0 + 4.0 * c), 12.0 - 0.5 * np.arange(15)], axis=1)
        ids = world.add_particles(x, radius=0.2, kinematic=np.arange(15) == 0)
        world.add_distance_constraints(np.stack([ids[:-1], ids[1:]], axis=1))
        chains.append(ids)
    free = world.add_particles(rng.uniform([-8, 1], [8, 10], (300, 2)), radius=rng.uniform(0.2, 0.35, 300))
    pair = world.add_particles([[-3.0, 14.0], [-2.0, 14.0]], radius=0.2, kinematic=True)
    world.set_velocities([[-5.0, 0.0], [5.0, 0.0]], pair)
    world.add_distance_constraints([pair], break_strain=0.05)
    world.add_box((0, -0.5), (10, 0.5))
    world.add_box((-10.5, 5), (0.5, 6))
    world.add_box((10.5, 5), (0.5, 6))
    world.add_oriented_box((0, 20), (2, 0.3), angle=0.4)
    world.add_circle((5, 20), 1.0)
    world.add_capsule((-5, 20), (-3, 21), 0.4)
    world.add_half_plane((0, -5), (0.2, 1.0))
    return world, {"chains": np.concatenate(chains), "free": free, "pair": pair}


def sphere_capsule_scene():
    """3D: particles falling onto a floor box, a sphere, a capsule, a tilted box and a half-space."""
    world = vp.World(dim=3, threads=1)
    rng = np.random.default_rng(3)
    world.add_particles(rng.uniform([-3, 0.5, -3], [3, 4, 3], (200, 3)), radius=rng.uniform(0.15, 0.3, 200))
    world.add_box((0, -0.5, 0), (5, 0.5, 5))
    world.add_sphere((1.0, 1.0, 0.0), 0.8)
    world.add_capsule((-2.0, 0.5, -1.0), (-1.0, 1.5, 1.0), 0.4)
    angle = math.radians(30)
    rotation = [[math.cos(angle), 0, math.sin(angle)], [0, 1, 0], [-math.sin(angle), 0, math.cos(angle)]]
    world.add_oriented_box((2.0, 0.3, 2.0), (0.5, 0.3, 0.8), rotation)
    world.add_half_plane((0, -2, 0), (0, 1, 0))
    return world, rotation


class Saver:
    """on_frame callback keeping copies of what the recorder should have logged."""

    def __init__(self):
        self.positions, self.kinetic, self.max_strain, self.contacts, self.constraints = [], [], [], [], []

    def __call__(self, world):
        self.positions.append(world.positions.copy())
        w = world.inverse_masses.astype(np.float64)
        v = world.velocities.astype(np.float64)
        free = w > 0
        self.kinetic.append(0.5 * float(np.sum(np.sum(v[free] ** 2, axis=1) / w[free])))
        strains = world.constraint_strains()
        self.max_strain.append(float(np.max(np.abs(strains))) if len(strains) else 0.0)
        self.contacts.append(len(world.find_contacts()))
        self.constraints.append(len(world.distance_constraints["ids"]))


def record(world, path, frames=FRAMES, **options):
    recording = recording_module()
    saver = Saver()
    recorder = recording.Recorder(world, path, dt=DT, **options)
    world.on_frame(recorder)
    world.on_frame(saver)
    world.step(DT, frames)
    recorder.close()
    return recording.read_recording(path), saver, recorder


# --------------------------------------------------------------------------------- 2D
def test_2d_recording_has_every_entity_and_the_exact_positions(rr, tmp_path):
    world, _ = chains_scene()
    stages = set(world.stats["time_ms"])
    data, saver, recorder = record(world, tmp_path / "chains.rrd")

    colliders = {f"world/colliders/{i}" for i in range(len(world.colliders))}
    stats = {"stats/contacts", "stats/max_penetration", "stats/max_strain", "stats/kinetic_energy",
             "stats/broken_constraints"} | {f"stats/time_ms/{s}" for s in stages}
    assert {"world/particles", "world/constraints", "world/broken"} | colliders | stats <= data["entities"]
    assert colliders <= data["static_entities"]
    assert "Points2D:positions" not in data["static"].get("world/particles", {})
    assert {"Points2D:positions", "Points2D:radii", "Points2D:colors"} <= data["components"]["world/particles"]
    assert {"LineStrips2D:strips", "LineStrips2D:colors"} <= data["components"]["world/constraints"]
    assert {"frame", "sim_time"} <= data["timelines"]

    assert data["frames"] == FRAMES == recorder.logged_frames
    assert data["frame_values"] == list(range(FRAMES))
    assert data["sim_time"][25] == pytest.approx(25 * DT, abs=1e-9)
    # every frame holds that frame's positions (rerun must not see later changes of the world)
    assert not np.array_equal(saver.positions[0], saver.positions[-1])
    np.testing.assert_array_equal(data["positions"][25], saver.positions[25])
    for frame in range(FRAMES):
        np.testing.assert_array_equal(data["positions"][frame], saver.positions[frame])

    scalars = data["scalars"]
    assert scalars["stats/kinetic_energy"][25] == pytest.approx(saver.kinetic[25], rel=1e-6)
    assert scalars["stats/max_strain"][25] == pytest.approx(saver.max_strain[25], rel=1e-6, abs=1e-12)
    assert all(v >= 0 for v in scalars["stats/max_penetration"].values())
    assert set(scalars["stats/time_ms/total"]) == set(range(FRAMES))


def test_2d_constraints_and_the_break(rr, tmp_path):
    world, parts = chains_scene()
    data, saver, _ = record(world, tmp_path / "break.rrd")
    assert saver.constraints[0] == 56 and saver.constraints[-1] == 56      # the pair broke in frame 0
    assert data["counts"]["world/constraints"] == {f: n for f, n in enumerate(saver.constraints)}
    broken = data["scalars"]["stats/broken_constraints"]
    assert broken[0] == 1 and sum(broken.values()) == 1
    rows = world.rows(parts["pair"])
    midpoint = 0.5 * (saver.positions[0][rows[0]] + saver.positions[0][rows[1]])
    np.testing.assert_allclose(data["points"]["world/broken"][0], [midpoint], atol=1e-6)
    assert all(len(data["points"]["world/broken"][f]) == 0 for f in range(1, FRAMES))


def test_2d_collider_drawings_lie_on_the_colliders(rr, tmp_path):
    world, _ = chains_scene()
    data, _, _ = record(world, tmp_path / "colliders.rrd", frames=2)
    for index, collider in enumerate(world.colliders):
        shape = data["static"][f"world/colliders/{index}"]
        if collider["type"] == "box":
            np.testing.assert_allclose(shape["Boxes2D:centers"], [collider["center"]])
            np.testing.assert_allclose(shape["Boxes2D:half_sizes"], [collider["half_extents"]])
            continue
        (strip,) = shape["LineStrips2D:strips"]
        assert len(strip) >= 2
        np.testing.assert_allclose(world.collider_distance(strip, index), 0.0, atol=2e-5)
        if collider["type"] != "half_plane":
            np.testing.assert_array_equal(strip[0], strip[-1])                # closed outline


def test_every_skips_frames_but_keeps_their_breaks(rr, tmp_path):
    recording = recording_module()
    world, _ = chains_scene()
    path = tmp_path / "every.rrd"
    with recording.Recorder(world, path, every=5, dt=DT) as recorder:
        assert recorder.record() is True               # frame 0: the initial state
        world.on_frame(recorder)
        world.step(DT, FRAMES)                          # frames 1..50; the pair breaks in frame 1
        assert recorder.frame == FRAMES + 1
    data = recording.read_recording(path)
    assert data["frame_values"] == list(range(0, FRAMES + 1, 5))
    assert recorder.logged_frames == 11
    broken = data["scalars"]["stats/broken_constraints"]
    assert broken[0] == 0 and broken[5] == 1 and sum(broken.values()) == 1
    assert data["sim_time"][50] == pytest.approx(50 * DT, abs=1e-9)


def test_group_and_speed_colours(rr, tmp_path):
    recording = recording_module()
    world, parts = chains_scene()
    world.groups = {"chains": parts["chains"], "free": parts["free"]}
    recorder = recording.Recorder(world, tmp_path / "groups.rrd")
    colors, class_ids = recorder._group_colors(len(world))
    rows = {name: world.rows(ids) for name, ids in parts.items()}
    assert np.all(class_ids[rows["chains"]] == 1) and np.all(class_ids[rows["free"]] == 2)
    assert np.all(class_ids[rows["pair"]] == 0)
    assert len({tuple(colors[rows[name][0]]) for name in ("chains", "free", "pair")}) == 3
    recorder.record()
    recorder.close()
    data = recording.read_recording(tmp_path / "groups.rrd")
    assert "Points2D:class_ids" in data["components"]["world/particles"]
    assert "AnnotationContext:context" in data["components"]["world/particles"]

    world2, _ = chains_scene()
    world2.set_velocities(np.tile([0.0, 0.0], (len(world2), 1)))
    fast = world2.ids[-3]
    world2.set_velocities([[30.0, 0.0]], [fast])
    speed = recording.Recorder(world2, tmp_path / "speed.rrd", color_by="speed", speed_scale=10.0)
    world2_colors = recording._speed_colors(np.linalg.norm(world2.velocities, axis=1) / 10.0)
    assert not np.array_equal(world2_colors[world2.rows([fast])[0]], world2_colors[0])
    speed.record()
    speed.close()
    assert "Points2D:colors" in recording.read_recording(tmp_path / "speed.rrd")["components"]["world/particles"]


def test_particles_removed_while_recording(rr, tmp_path):
    recording = recording_module()
    world, parts = chains_scene()
    saved = []
    with recording.Recorder(world, tmp_path / "removed.rrd") as recorder:
        for frame in range(20):
            if frame == 10:
                world.remove_particles(parts["free"][:100])
            world.step(DT, 1)
            recorder.record()
            saved.append(world.positions.copy())
    data = recording.read_recording(tmp_path / "removed.rrd")
    assert data["positions"][5].shape == (362, 2) and data["positions"][15].shape == (262, 2)
    np.testing.assert_array_equal(data["positions"][15], saved[15])


# --------------------------------------------------------------------------------- 3D
def test_3d_recording_with_speed_colours_and_contacts(rr, tmp_path):
    world, rotation = sphere_capsule_scene()
    data, saver, _ = record(world, tmp_path / "3d.rrd", color_by="speed", contacts=True)
    colliders = {f"world/colliders/{i}" for i in range(5)}
    assert {"world/particles", "world/contacts", "stats/kinetic_energy"} | colliders <= data["entities"]
    assert "world/constraints" not in data["entities"]                      # the world has none
    assert {"Points3D:positions", "Points3D:radii", "Points3D:colors"} <= data["components"]["world/particles"]
    assert data["frames"] == FRAMES
    np.testing.assert_array_equal(data["positions"][25], saver.positions[25])
    assert data["counts"]["world/contacts"] == {f: n for f, n in enumerate(saver.contacts)}
    assert max(saver.contacts) > 0
    assert data["scalars"]["stats/kinetic_energy"][25] == pytest.approx(saver.kinetic[25], rel=1e-6)

    static = data["static"]
    np.testing.assert_allclose(static["world/colliders/0"]["Boxes3D:half_sizes"], [[5, 0.5, 5]])
    np.testing.assert_allclose(static["world/colliders/1"]["Ellipsoids3D:half_sizes"], [[0.8, 0.8, 0.8]])
    np.testing.assert_allclose(static["world/colliders/1"]["Ellipsoids3D:centers"], [[1, 1, 0]])
    capsule = static["world/colliders/2"]
    start, end = np.array([-2.0, 0.5, -1.0]), np.array([-1.0, 1.5, 1.0])
    length = capsule["Capsules3D:lengths"][0]
    assert length == pytest.approx(np.linalg.norm(end - start), rel=1e-6)
    np.testing.assert_allclose(capsule["Capsules3D:translations"][0], start, atol=1e-6)
    tip = capsule["Capsules3D:translations"][0] + rotation_matrix(capsule["Capsules3D:quaternions"][0], 3) @ [0, 0, length]
    np.testing.assert_allclose(tip, end, atol=1e-5)
    box = static["world/colliders/3"]
    np.testing.assert_allclose(rotation_matrix(box["Boxes3D:quaternions"][0], 3), rotation, atol=1e-6)
    assert len(static["world/colliders/4"]["LineStrips3D:strips"]) > 4     # the half-space's grid


# ------------------------------------------------------------------ arguments and sinks
def test_spawn_without_a_display_warns_and_only_writes_the_file(rr, tmp_path, monkeypatch):
    if sys.platform in ("darwin", "win32"):
        pytest.skip("a display is assumed on macOS and Windows")
    recording = recording_module()
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)

    def no_viewer(*args, **kwargs):
        raise AssertionError("a viewer was spawned without a display")

    monkeypatch.setattr(rr.RecordingStream, "spawn", no_viewer)
    world, _ = chains_scene()
    path = tmp_path / "headless.rrd"
    with pytest.warns(UserWarning, match="no display"):
        recorder = recording.Recorder(world, path, spawn=True)
    for _ in range(3):
        world.step(DT, 1)
        recorder.record()
    recorder.close()
    assert recording.read_recording(path)["frames"] == 3


def test_bad_arguments_and_closed_recorder(rr, tmp_path):
    recording = recording_module()
    world, _ = chains_scene()
    with pytest.raises(ValueError, match="path"):
        recording.Recorder(world)
    with pytest.raises(ValueError, match="every"):
        recording.Recorder(world, tmp_path / "a.rrd", every=0)
    with pytest.raises(ValueError, match="color_by"):
        recording.Recorder(world, tmp_path / "a.rrd", color_by="mass")
    with pytest.raises(ValueError, match="dt"):
        recording.Recorder(world, tmp_path / "a.rrd", dt=0.0)
    with pytest.raises(ValueError, match="stream"):
        recording.Recorder(world, tmp_path / "a.rrd", stream=rr.RecordingStream("x"))

    recorder = recording.Recorder(world, tmp_path / "closed.rrd")
    other, _ = chains_scene()
    with pytest.raises(ValueError, match="another world"):
        recorder(other)
    world.on_frame(recorder)
    world.step(DT, 2)
    recorder.close()
    with pytest.raises(RuntimeError, match="closed"):
        recorder.record()
    world.step(DT, 2)                                   # an attached, closed recorder does nothing
    assert recorder.logged_frames == 2
    assert recording.read_recording(tmp_path / "closed.rrd")["frames"] == 2


def test_recording_keeps_read_recording_importable():
    # read_recording moved to verletpp.recording_reader; it stays importable from here.
    from verletpp import recording_reader

    assert recording_module().read_recording is recording_reader.read_recording


def test_recording_into_a_given_stream(rr, tmp_path):
    recording = recording_module()
    world, _ = chains_scene()
    stream = rr.RecordingStream("verletpp_test")
    path = tmp_path / "stream.rrd"
    stream.save(str(path))
    with recording.Recorder(world, stream=stream) as recorder:
        assert recorder.stream is stream
        for _ in range(4):
            world.step(DT, 1)
            recorder.record()
    stream.flush()
    stream.disconnect()
    data = recording.read_recording(path)
    assert data["frame_values"] == [0, 1, 2, 3]


@pytest.mark.skipif(shutil.which("rerun") is None, reason="no rerun command line tool")
def test_rerun_cli_verifies_the_file(rr, tmp_path):
    world, _ = chains_scene()
    record(world, tmp_path / "verify.rrd", frames=10, contacts=True)
    result = subprocess.run(["rerun", "rrd", "verify", str(tmp_path / "verify.rrd")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr


def test_import_verletpp_does_not_import_rerun():
    package_parent = os.path.dirname(os.path.dirname(os.path.abspath(vp.__file__)))
    env = dict(os.environ, PYTHONPATH=package_parent)
    code = ("import sys, verletpp, verletpp.recording; "
            "assert verletpp.__file__.startswith(sys.argv[1]), verletpp.__file__; "
            "assert 'rerun' not in sys.modules; print('clean')")
    result = subprocess.run([sys.executable, "-c", code, package_parent], env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "clean"


@pytest.mark.parametrize("dim", [2, 3])
def test_bodies_show_their_axes_and_blobs_their_volume_error(rr, tmp_path, dim):
    from verletpp import builders

    world = vp.World(dim=dim)
    world.add_box([0, -1, 0][:dim], [10, 1, 10][:dim])
    builders.tank(world, [0, 1, 0][:dim])
    builders.soft_blob(world, [3, 2, 0][:dim], 0.5, 16 if dim == 2 else 42)
    centers = []
    world.on_frame(lambda w: centers.append(w.shape_groups["centers"].copy()))
    data, _, _ = record(world, tmp_path / "bodies.rrd", frames=20)
    assert data["counts"]["world/bodies"] == {f: dim for f in range(20)}        # one arrow per axis
    for frame in (0, 19):
        np.testing.assert_allclose(data["points"]["world/bodies"][frame], np.repeat(centers[frame], dim, axis=0),
                                   atol=1e-6)
    errors = data["scalars"]["stats/max_volume_error"]
    assert len(errors) == 20 and 0 <= max(errors.values()) < 0.05
