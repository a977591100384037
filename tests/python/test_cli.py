"""The command line, run as a user runs it (in a subprocess), and in-process through main()
where a test needs to hide an optional package."""

import csv
import os
import re
import select
import subprocess
import sys
from pathlib import Path

import pytest

import verletpp
from verletpp.cli import main


def _env():
    return dict(os.environ, OMP_WAIT_POLICY="passive", OPENBLAS_NUM_THREADS="1",
                PYTHONPATH=str(Path(verletpp.__file__).resolve().parents[1]))


def _run(*args, cwd=None, timeout=300):
    return subprocess.run([sys.executable, "-m", "verletpp", *args], capture_output=True, text=True, cwd=cwd,
                          env=_env(), timeout=timeout)


def _value(text: str, label: str) -> str:
    """The value column of a summary or table line that starts with `label`."""
    line = next(line for line in text.splitlines() if line.strip().startswith(label))
    return line.strip()[len(label):].strip()


def test_bare_command_prints_the_commands_and_exits_2(capsys):
    assert main([]) == 2
    err = capsys.readouterr().err
    assert err.startswith("usage: verletpp") and all(c in err for c in ("demo", "run", "bench", "scenes"))


def test_version(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out == f"verletpp {verletpp.__version__}\n"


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
    assert _value(out.stdout, "links broken") == "0 of 56"
    assert "area error" not in out.stdout            # no volume constraints
    assert "reference: 40 frames" in out.stdout
    assert out.stderr == ""                           # no progress bar: stderr is not a terminal


def test_progress_bar_on_a_terminal():
    pty = pytest.importorskip("pty")
    import fcntl
    import struct
    import termios

    terminal, child = pty.openpty()
    fcntl.ioctl(child, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))   # a terminal has a width
    try:
        done = subprocess.run([sys.executable, "-m", "verletpp", "run", "reference", "--frames", "60"],
                              stdout=subprocess.PIPE, stderr=child, env=_env(), timeout=120)
        shown = b""
        while select.select([terminal], [], [], 0.5)[0]:
            shown += os.read(terminal, 65536)
    finally:
        os.close(child)
        os.close(terminal)
    assert done.returncode == 0
    assert b"\r" in shown and b"frame" in shown and b"reference" not in shown   # the bar on stderr, the summary not


def test_run_a_scene_file(tmp_path):
    path = verletpp.save_scene(verletpp.pile(200, 2), tmp_path / "small.json")
    out = _run("run", str(path), "--frames", "10")
    assert out.returncode == 0, out.stderr
    assert "200 / 0 / 3" in out.stdout
    # no constraints: no strain or links lines; floor and walls: a container
    assert "joint strain" not in out.stdout and "links broken" not in out.stdout
    assert _value(out.stdout, "escaped the container") == "0"
    assert "kinetic energy / max speed" in out.stdout


def test_a_scene_without_a_container_prints_no_escaped_line(tmp_path, capsys):
    scene = verletpp.Scene(name="obstacle", dim=2, gravity=(0.0, -9.81), positions=[[0.0, 2.0], [0.05, 3.0]],
                           radius=0.1, colliders=[{"type": "sphere", "center": [0.0, 0.0], "radius": 0.5,
                                                   "material": "default"}])
    path = verletpp.save_scene(scene, tmp_path / "obstacle.json")
    assert main(["run", str(path), "--frames", "30"]) == 0
    out = capsys.readouterr().out
    assert "escaped" not in out and "joint strain" not in out
    assert "max collider penetration" in out and "kinetic energy / max speed" in out


@pytest.mark.parametrize("args,needle", [
    (("run", "no_such_scene"), "no such scene"),
    (("run", "reference", "--frames", "-3"), "--frames"),
    (("run", "reference", "--frames", "ten"), "invalid int"),
    (("run", "reference", "--record", "/no/such/folder/out.rrd"), "does not exist"),
    (("run", "reference", "--record", "out.txt"), "--record out.txt"),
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


_TEXT_COLUMNS = {"run", "engine", "scene", "stage"}
_TABLES = ("reference.csv", "frame_times.csv", "stages.csv", "scaling.csv", "structures.csv", "bridge.csv",
           "settling.csv", "ensemble.csv")


def _read_table(path: Path) -> list[dict]:
    """A CSV's rows; every row as long as the header, every cell outside the text columns a number
    or empty (a metric that does not apply), every column with at least one value."""
    with open(path, newline="") as f:
        header, *rows = list(csv.reader(f))
    assert rows and len(set(header)) == len(header), path.name
    for row in rows:
        assert len(row) == len(header), (path.name, row)
        for name, cell in zip(header, row):
            if name not in _TEXT_COLUMNS and cell != "":
                float(cell)
    for k, name in enumerate(header):
        assert any(row[k] != "" for row in rows), (path.name, name)
    return [dict(zip(header, row)) for row in rows]


def test_bench_quick_writes_its_report(tmp_path):
    out = _run("bench", "--quick", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    for name in ("report.md", "frame_times.png", "scaling.png", "final_states.png", *_TABLES):
        assert (tmp_path / name).stat().st_size > 100, name
    assert not (tmp_path / "results.csv").exists()
    tables = {name: _read_table(tmp_path / name) for name in _TABLES}
    assert {r["engine"] for r in tables["reference.csv"]} == {"verletpp", "pymunk"}
    structures = {r["scene"]: r for r in tables["structures.csv"]}
    assert structures["tanks"]["peak_strain_pct"] == "" and structures["bridge"]["worst_volume_error_pct"] == ""
    assert float(structures["blobs"]["worst_volume_error_pct"]) >= 0 and int(structures["bridge"]["links_broken"]) > 0
    report = (tmp_path / "report.md").read_text()
    frames = int(tables["reference.csv"][0]["frames"])
    assert f"6 boxes, {frames} frames at 60 Hz" in report and "600 frames" not in report
    assert "| pymunk defaults" in report and "ns per particle-substep" in report and "collide_particles" in report
    ensemble = tables["ensemble.csv"]
    assert [r["run"] for r in ensemble] == ["0", "1"] and float(ensemble[0]["jitter_m"]) == 0.0
    assert all(float(r["median_ratio"]) > 0 and float(r["verletpp_peak_penetration_pct"]) >= 0 for r in ensemble)
    assert "Ensemble at pymunk's defaults: the scene as filed and 1 copy with" in report
    # The thread counts of a size step side by side on one trajectory (bench.scaling): the
    # same contacts in their last frame, a speed-up of exactly 1 for the 1-thread world.
    scaling = [r for r in tables["scaling.csv"] if r["engine"] == "verletpp"]
    for key in {(r["dim"], r["n"], r["busy_core"]) for r in scaling}:
        same = {r["threads"]: r for r in scaling if (r["dim"], r["n"], r["busy_core"]) == key}
        assert set(same) == {"1", "2"} and same["1"]["contacts"] == same["2"]["contacts"], key
        assert float(same["1"]["speedup_vs_1_thread"]) == 1.0 and float(same["2"]["speedup_vs_1_thread"]) > 0, key
    assert all(r["speedup_vs_1_thread"] == "" for r in tables["scaling.csv"] if r["engine"] == "pymunk")
    assert "## Structure scenes" in report and all(f"| {name} |" in report for name in ("bridge", "cloth", "blobs", "tanks"))
    assert "| tanks | 194 | 6 |" in report and "n/a" in report
    assert "## Bridge scene side by side" in report and "| bridge, pymunk defaults | verletpp |" in report
    settle = tables["settling.csv"]
    assert {(r["scene"], r["engine"]) for r in settle} == {(s, e) for s in ("reference", "pile(1000)")
                                                           for e in ("verletpp", "pymunk")}
    assert "## Settling" in report and (tmp_path / "settling.png").stat().st_size > 100
    assert "Sleeping: pile1000_2d after 120 frames:" in report and "% of the awake cost" in report


def test_bench_without_matplotlib_writes_the_tables(tmp_path, monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "matplotlib", None)      # `import matplotlib` now raises ImportError
    assert main(["bench", "--quick", "--out", str(tmp_path)]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "matplotlib" in err[0]
    assert not list(tmp_path.glob("*.png"))
    assert all((tmp_path / name).is_file() for name in _TABLES)
    assert "No plots" in (tmp_path / "report.md").read_text()


@pytest.mark.parametrize("missing", ["rerun", "pymunk"])
def test_demo_without_an_optional_package_says_so_and_goes_on(tmp_path, monkeypatch, capsys, missing):
    monkeypatch.setitem(sys.modules, missing, None)
    assert main(["demo", "--out", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    err = captured.err.strip().splitlines()
    assert len(err) == 1 and missing in err[0]
    assert "verletpp, reference scene: 600 frames" in captured.out
    assert (tmp_path / "reference.rrd").exists() == (missing != "rerun")
    assert ("Side by side" in captured.out) == (missing != "pymunk")


def test_demo_records_and_compares(tmp_path):
    out = _run("demo", "--out", str(tmp_path))
    assert out.returncode == 0, out.stderr
    assert (tmp_path / "reference.rrd").stat().st_size > 10_000
    assert "faster per frame" in out.stdout and "rerun" in out.stdout
    # the summary and the side-by-side table measure verletpp the same way: the same numbers
    summary, table = out.stdout.split("Side by side")
    for summary_label, table_label, part in (("max overlap (final / peak)", "peak overlap (of radius)", 1),
                                             ("max collider penetration (final / peak)", "peak penetration (of radius)", 1),
                                             ("max joint strain (final / peak)", "peak joint strain", 1),
                                             ("kinetic energy / max speed", "final kinetic energy", 0),
                                             ("kinetic energy / max speed", "final max speed", 1)):
        expected = _value(summary, summary_label).replace(" of radius", "").split(" / ")[part]
        assert _value(table, table_label).split("  ")[0] == expected, table_label
    assert _value(summary, "escaped the container") == _value(table, "final escaped").split()[0]
    assert _value(summary, "links broken") == _value(table, "links broken").split()[0] + " of 56"


@pytest.mark.parametrize("scene", ["bridge", "tanks"])
def test_run_a_structure_scene_with_a_recording(tmp_path, scene):
    path = tmp_path / f"{scene}.rrd"
    out = _run("run", scene, "--frames", "90", "--record", str(path))
    assert out.returncode == 0, out.stderr
    from verletpp.recording_reader import read_recording

    data = read_recording(path)
    assert data["frames"] == 91                            # the initial state and 90 frames
    if scene == "bridge":                                  # links that broke, of the ones it had
        broken, links = map(int, re.fullmatch(r"(\d+) of (\d+)", _value(out.stdout, "links broken")).groups())
        assert links == 99 and 0 < broken == sum(data["scalars"]["stats/broken_constraints"].values())
    else:                                                  # rigid bodies: no links, no strain
        assert "joint strain" not in out.stdout and "links broken" not in out.stdout
    if scene == "bridge":                                  # the heavy ball breaks it: marked in the recording
        assert sum(data["scalars"]["stats/broken_constraints"].values()) > 0
        assert any(len(p) for p in data["points"]["world/broken"].values())


def test_a_short_soak_stays_finite_contained_and_flat_in_memory(capsys):
    """`verletpp bench --soak` (100,000 frames by default); here 6,000 of the reference scene."""
    from verletpp.bench import soak

    result = soak("reference", 6000, every=1000, report=lambda line: None)
    assert result["non_finite"] == 0 and result["escaped"] == 0
    assert result["rss_growth_pct"] < 1.0, result
    assert result["energy_last_J"] <= result["energy_first_J"] * (1 + 1e-3), result   # dissipative: it never gains
    assert main(["bench", "--soak", "--frames", "1500"]) == 0
    assert "soak: healthy" in capsys.readouterr().out
