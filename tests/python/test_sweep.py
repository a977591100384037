"""Sweeps: one row per parameter set, the same rows and hashes on every backend."""

import csv
import sys

import pytest

import verletpp as vp
from verletpp.cli import main
from verletpp.sweep import _build

PARAMS = {"friction": [0.0, 0.8], "restitution": [0.0, 0.5]}
FRAMES = 60


def speed_of_first(world):
    return float(abs(world.velocities[0]).max())


def by_hand():
    """The table's rows computed one world at a time, in grid order."""
    scene = vp.read_scene("reference")
    rows = []
    for friction in PARAMS["friction"]:
        for restitution in PARAMS["restitution"]:
            world = _build(scene, {"friction": friction, "restitution": restitution})
            world.step(scene.frame_dt, FRAMES)
            rows.append((friction, restitution, world.state_hash(), speed_of_first(world)))
    return rows


def test_a_local_sweep_is_the_grid_run_one_world_at_a_time():
    rows = vp.sweep("reference", PARAMS, frames=FRAMES, metrics=["kinetic_energy", speed_of_first], chunk_size=3)
    assert [(r["friction"], r["restitution"], r["state_hash"], r["speed_of_first"]) for r in rows] == by_hand()
    assert len({r["state_hash"] for r in rows}) == 4 and all(r["kinetic_energy"] > 0 for r in rows)
    world = vp.read_scene("reference").build()
    assert rows[0]["state_hash"] != rows[1]["state_hash"]          # restitution reached the materials
    assert world.materials != _build(vp.read_scene("reference"), {"friction": 0.8}).materials


@pytest.mark.parametrize("backend", ["dask", "ray"])
def test_every_backend_gives_the_same_table(backend):
    local = vp.sweep("reference", PARAMS, frames=FRAMES, chunk_size=1)
    if backend == "ray":
        import ray

        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        remote = vp.sweep("reference", PARAMS, frames=FRAMES, backend=backend, chunk_size=1)
    finally:
        if backend == "ray":
            ray.shutdown()
    assert remote == local


def test_a_missing_backend_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    with pytest.raises(ImportError, match=r"pip install 'verletpp\[ray\]'"):
        vp.sweep("reference", PARAMS, frames=1, backend="ray")


@pytest.mark.parametrize("params,metrics,backend,match", [
    ({"stickiness": [1]}, ["kinetic_energy"], "local", "unknown parameter"),
    ({"threads": [1, 2]}, ["kinetic_energy"], "local", "threads"),
    ({"friction": []}, ["kinetic_energy"], "local", "no values"),
    ({}, ["kinetic_energy"], "local", "at least one"),
    ({"friction": [0.1]}, ["joy"], "local", "unknown metric"),
    ({"friction": [0.1]}, ["kinetic_energy"], "spark", "backend"),
])
def test_bad_sweeps_raise(params, metrics, backend, match):
    with pytest.raises(ValueError, match=match):
        vp.sweep("reference", params, frames=1, metrics=metrics, backend=backend)


def test_the_sweep_command_writes_the_table(tmp_path, capsys):
    out = tmp_path / "table.csv"
    assert main(["sweep", "reference", "--param", "friction=0.1:0.5:3", "--param", "substeps=4,8", "--frames", "5",
                 "--out", str(out)]) == 0
    rows = list(csv.DictReader(out.open()))
    assert [(round(float(r["friction"]), 9), int(r["substeps"])) for r in rows] == [(f, s) for f in (0.1, 0.3, 0.5) for s in (4, 8)]
    assert all(int(r["state_hash"]) > 0 and float(r["kinetic_energy"]) >= 0 for r in rows)
    assert main(["sweep", "reference", "--param", "friction"]) == 2
    assert "NAME=LOW:HIGH:COUNT" in capsys.readouterr().err
