"""The golden determinism record: fixed scenes stepped a fixed number of frames give the state
hashes in golden_hashes.json, on the default portable build (any thread count).

A change that alters results on purpose (a new solver step, another order) updates the record:
    VERLETPP_UPDATE_GOLDEN=1 python -m pytest tests/python/test_golden.py
and says so, with the quality figures before and after, in its commit message."""

import json
import os
from pathlib import Path

import pytest

import verletpp as vp
from conftest import every_feature

RECORD = Path(__file__).with_name("golden_hashes.json")
FRAMES = 120


def golden_worlds():
    for name in vp.list_scenes():
        yield name, lambda name=name: vp.read_scene(name).build(threads=2)
    for dim in (2, 3):
        yield f"every_feature_{dim}d", lambda dim=dim: every_feature(dim, contact_events=True, threads=2)


def hashes_of(make):
    world = make()
    out = {}
    for frame in range(1, FRAMES + 1):
        world.step(1 / 60)
        if frame in (1, 30, FRAMES):
            out[str(frame)] = f"{world.state_hash():016x}"
    return out


@pytest.mark.parametrize("name,make", list(golden_worlds()), ids=[n for n, _ in golden_worlds()])
def test_state_hashes_match_the_golden_record(name, make):
    got = hashes_of(make)
    if os.environ.get("VERLETPP_UPDATE_GOLDEN"):
        record = json.loads(RECORD.read_text()) if RECORD.exists() else {}
        record[name] = got
        RECORD.write_text(json.dumps(record, indent=1, sort_keys=True) + "\n")
    record = json.loads(RECORD.read_text())
    assert name in record, f"{name} has no golden hashes: run with VERLETPP_UPDATE_GOLDEN=1 (see this file's docstring)"
    assert got == record[name], (f"{name}: the state hashes changed (frame: hash). If on purpose, update the record "
                                 "(see this file's docstring)")
