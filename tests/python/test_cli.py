"""The command line, run as a user runs it: in a subprocess."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

import verletpp


def _run(*args, cwd=None, timeout=300):
    env = dict(os.environ, OMP_WAIT_POLICY="passive", OPENBLAS_NUM_THREADS="1",
               PYTHONPATH=str(Path(verletpp.__file__).resolve().parents[1]))
    return subprocess.run([sys.executable, "-m", "verletpp", *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=timeout)


def test_scenes_lists_the_packaged_scenes():
    out = _run("scenes")
    assert out.returncode == 0
    names = [line.split()[0] for line in out.stdout.splitlines()]
    assert names == verletpp.list_scenes()
    assert "360 particles" in out.stdout


def test_run_writes_a_recording_and_prints_a_summary(tmp_path):
    out = _run("run", "reference", "--frames", "40", "--record", str(tmp_path / "ref.rrd"), "--threads", "1")
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "ref.rrd").stat().st_size > 1000
    assert "max joint strain" in out.stdout and "escaped the container" in out.stdout
    assert "reference: 40 frames" in out.stdout


def test_run_a_scene_file(tmp_path):
    path = verletpp.save_scene(verletpp.pile(200, 2), tmp_path / "small.json")
    out = _run("run", str(path), "--frames", "10")
    assert out.returncode == 0, out.stderr
    assert "200 / 0 / 3" in out.stdout


@pytest.mark.parametrize("args,needle", [
    (("run", "no_such_scene"), "no such scene"),
    (("run", "reference", "--frames", "-3"), "--frames"),
    (("run", "reference", "--frames", "ten"), "invalid int"),
    (("run", "reference", "--record", "/no/such/folder/out.rrd"), "does not exist"),
    (("run", "reference", "--colour"), "unrecognized arguments"),
    (("bogus",), "invalid choice"),
    (("demo", "--out", "/no/such/folder"), "does not exist"),
])
def test_bad_input_exits_2_with_one_line(args, needle):
    out = _run(*args)
    assert out.returncode == 2
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0]


def test_malformed_scene_file_exits_2_naming_the_field(tmp_path):
    path = tmp_path / "bad.json"
    path.write_text('{"format": "verletpp-scene", "version": 1, "dim": 2, "particles": [{"position": [0, 0]}]}')
    out = _run("run", str(path))
    assert out.returncode == 2
    assert "particles[0].radius" in out.stderr and str(path) in out.stderr


@pytest.mark.parametrize("command", ["demo", "run", "bench", "scenes"])
def test_every_command_has_help(command):
    out = _run(command, "--help")
    assert out.returncode == 0 and "usage:" in out.stdout


def test_bench_quick_writes_its_report(tmp_path):
    out = _run("bench", "--quick", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    for name in ("report.md", "results.csv", "frame_times.png", "scaling.png", "final_states.png"):
        assert (tmp_path / name).stat().st_size > 100, name
    report = (tmp_path / "report.md").read_text()
    assert "| pymunk defaults" in report and "ns per particle-substep" in report and "collide_particles" in report
    assert "## Structure scenes" in report and all(f"| {name} |" in report for name in ("bridge", "cloth", "blobs", "tanks"))
    assert "## Bridge scene side by side" in report and "| bridge, pymunk defaults | verletpp |" in report


def test_demo_records_and_compares(tmp_path):
    out = _run("demo", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "reference.rrd").stat().st_size > 10_000
    assert "faster per frame" in out.stdout and "rerun" in out.stdout


@pytest.mark.parametrize("scene", ["bridge", "tanks"])
def test_run_a_structure_scene_with_a_recording(tmp_path, scene):
    path = tmp_path / f"{scene}.rrd"
    out = _run("run", scene, "--frames", "90", "--record", str(path))
    assert out.returncode == 0, out.stderr
    from verletpp.recording import read_recording

    data = read_recording(path)
    assert data["frames"] == 91                            # the initial state and 90 frames
    if scene == "bridge":                                  # the heavy ball breaks it: marked in the recording
        assert sum(data["scalars"]["stats/broken_constraints"].values()) > 0
        assert any(len(p) for p in data["points"]["world/broken"].values())
