"""A short round of the API fuzzer (verletpp.fuzz): random call sequences with hostile values
on 2D and 3D worlds, each case in a child process, on 1 and 2 threads. The long run:
    python -m verletpp.fuzz --minutes 30"""

import os
import time

from verletpp.fuzz import ChildRunner, fuzz


def test_a_short_fuzz_round_finds_nothing():
    found = fuzz(seconds=40.0, seed=20261215)
    assert found == [], "\n".join(f"{dim}D {failures}: {case!r}" for dim, case, failures in found)


def test_the_runner_reports_a_crash_or_a_hang_and_carries_on():
    runner = ChildRunner()
    try:
        assert runner.call(os.abort) == ["the process died (a crash: segmentation fault, abort)"]
        assert runner.call(time.sleep, 30, timeout=2) == ["the case ran for over 2 s (a hang)"]
        assert runner.check([("add_particles", {"positions": [[0.0, 0.0]], "radius": 0.1, "mass": None}),
                             ("step", {"dt": 1 / 60, "frames": 2})], 2) == []
    finally:
        runner.close()
