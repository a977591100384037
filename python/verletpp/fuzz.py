"""The API fuzzer: random sequences of public World calls, hostile values included.

A case is a list of (call, arguments) made of plain Python values, so it prints as its own
reproducer. It runs in a child process (a crash is a failure naming its case, not the end
of the run), on 1 and on 2 threads. After every call:
  - a refused call (ValueError, IndexError, TypeError, BufferError, OverflowError) left the
    state hash, the particle count and the constraint counts as they were;
  - any other exception is a failure;
  - a step that succeeded on finite positions left finite positions;
and the two thread counts end with the same state hash.

    python -m verletpp.fuzz --minutes 30 [--seed N]

runs until the time is up and prints each failing case (hypothesis draws and shrinks them);
tests/python/test_fuzz.py runs a short round in the test suite. hypothesis is in the test extra.
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import sys
import time
import warnings
from concurrent.futures import ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from typing import Any

REFUSALS = (ValueError, IndexError, TypeError, BufferError, OverflowError)
HOSTILE = [math.nan, math.inf, -math.inf, 1e30, -1e30, 1e-45, 0.0, -1.0, 1e38]

Case = list[tuple[str, dict[str, Any]]]


# ----------------------------------------------------------------- running a case (child side)
def _ids(world, picks: list[int]) -> list[int]:
    """Ids from picks: an index into the live ids, or (negative / past the end) an id that is not."""
    live = world.ids
    return [int(live[p % len(live)]) if len(live) and p >= 0 else p for p in picks]


def _call(world, name: str, a: dict[str, Any]) -> None:
    import numpy as np

    from . import builders, geometry
    from .world import World

    dim = world.dim
    pad = (0.0,) * (dim - 2)
    if name == "add_particles":
        world.add_particles(a["positions"], radius=a["radius"], mass=a["mass"])
    elif name == "remove_particles":
        world.remove_particles(_ids(world, a["picks"]))
    elif name == "distance":
        ids = _ids(world, a["picks"])
        world.add_distance_constraints([ids[k:k + 2] for k in range(0, len(ids) - 1, 2)],
                                       compliance=a["compliance"], break_strain=a["break_strain"])
    elif name == "angle":
        ids = _ids(world, a["picks"])
        world.add_angle_constraints([ids[k:k + 3] for k in range(0, len(ids) - 2, 3)], angle=a["angle"])
    elif name == "pins":
        world.add_pins(_ids(world, a["picks"]))
    elif name == "pin_targets":
        pins = world.pins["ids"] if len(world.pins["ids"]) else [0]
        world.set_pin_targets([int(pins[0])], [a["target"]])
    elif name == "box":
        world.add_box(a["center"], a["half_extents"])
    elif name == "sphere":
        world.add_sphere(a["center"], a["radius"])
    elif name == "sampled":
        world.add_collider(geometry.sampled(a["values"], a["origin"], a["cell"]))
    elif name == "mask":
        world.add_collider(geometry.from_mask(np.asarray(a["solid"], bool).reshape((a["side"],) * dim), a["origin"],
                                              a["cell"], band=a["band"], smoothing=a["smoothing"]))
    elif name == "composite":
        shape = geometry.sphere(a["origin"], 0.5)
        for _ in range(a["depth"]):
            extra = {"blend": a["blend"]} if a["kind"] == "smooth_union" else {}
            shape = {"type": a["kind"], "operands": [shape, geometry.box(a["origin"], [0.3] * dim)], **extra}
        world.add_collider(shape)
    elif name == "edit_mask":
        world.edit_collider_mask(a["index"], a["lo"][:dim], np.asarray(a["solid"], bool).reshape((2,) * dim))
    elif name == "collider_motion":
        spin = a["angular"] if dim == 2 else [0.0, a["angular"], 0.0]
        world.set_collider_velocity(a["index"], a["velocity"], spin)
        if a["target"]:
            world.move_collider(a["index"], a["velocity"], angle=a["angular"] if dim == 2 else None)
    elif name == "velocities":
        ids = _ids(world, a["picks"])
        world.set_velocities([a["velocity"]] * len(ids), ids)
    elif name == "write_position":
        view = world.positions
        if len(view):
            view[a["row"] % len(view)] = a["value"]
        del view
    elif name == "settings":
        world.set_settings(**{a["name"]: a["value"]})
    elif name == "step":
        world.step(a["dt"], a["frames"])
    elif name == "filter":
        world.set_collision_filter(_ids(world, a["picks"]), group=a["group"], mask=a["mask"])
    elif name == "bullet":
        world.set_bullet(_ids(world, a["picks"]), a["flag"])
    elif name == "rays":
        origins, directions = np.array([a["origin"]] * 3), np.array([a["direction"]] * 3)
        world.raycast(origins, directions, a["reach"])
        world.raycast_all(origins, directions, a["reach"])
        world.query_radius(origins, a["reach"])
        world.nearest(origins, 2)
    elif name == "exclude":
        ids = _ids(world, a["picks"])
        world.exclude_collisions([ids[k:k + 2] for k in range(0, len(ids) - 1, 2)])
    elif name == "rope":
        builders.rope(world, (a["x"], 2.0, *pad), (a["x"] + 1.0, 2.0, *pad), a["segments"], 0.05)
    elif name == "blob":
        builders.soft_blob(world, (a["x"], 1.0, *pad), 0.3, a["segments"])
    elif name == "snapshot":
        data = world.snapshot(state_only=a["state_only"])
        world.restore(data[:a["cut"]] if a["cut"] else data)
    elif name == "shape_group":
        world.add_shape_group(_ids(world, a["picks"]), stiffness=a["stiffness"])
    elif name == "volume":
        ids = _ids(world, a["picks"])
        faces = [[ids[k], ids[(k + 1) % len(ids)]] if dim == 2 else [ids[k], ids[(k + 1) % len(ids)], ids[(k + 2) % len(ids)]]
                 for k in range(len(ids))]
        world.add_volume_constraint(faces, pressure=a["pressure"])
    elif name == "scene":
        from .scenes import scene_from_dict, scene_from_world, scene_to_dict

        # Builds and steps; not bit-compared: a scene keeps velocities, not the displacements of
        # a world stepped at another dt than 1/60 (nor the sign of a zero velocity): snapshots do.
        scene_from_dict(scene_to_dict(scene_from_world(world))).build(threads=world.settings["threads"]).step(1 / 60)
    elif name == "events":
        world.contact_events()
    elif name == "copy":
        World.from_snapshot(world.snapshot()).step(1 / 60)
    else:
        raise AssertionError(f"unknown call {name}")


def _signature(world) -> tuple:
    return world.state_hash(), len(world), tuple(sorted(world.constraint_counts.items()))


def run_case(case: Case, dim: int, threads: int) -> tuple[list[str], int]:
    """Runs a case on a new world; returns (failures, final state hash)."""
    import numpy as np

    from .world import World

    world = World(dim=dim, threads=threads)
    failures = []
    for k, (name, arguments) in enumerate(case):
        before = _signature(world)
        finite_before = bool(np.isfinite(world.positions).all())
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                _call(world, name, arguments)
        except REFUSALS as error:
            if _signature(world) != before:
                failures.append(f"call {k} ({name}) raised {type(error).__name__} ({error}) and changed the world")
            continue
        except Exception as error:  # noqa: BLE001 - anything else is what the fuzzer is for
            failures.append(f"call {k} ({name}) raised {type(error).__name__}: {error}")
            break
        if name == "step" and finite_before and not np.isfinite(world.positions).all():
            failures.append(f"call {k} (step) made finite positions non-finite")
            break
    return failures, world.state_hash()


def check_case(case: Case, dim: int) -> list[str]:
    """Failures of a case on 1 and 2 threads, and between them."""
    one, hash_one = run_case(case, dim, 1)
    two, hash_two = run_case(case, dim, 2)
    failures = [f"1 thread: {f}" for f in one] + [f"2 threads: {f}" for f in two]
    if not failures and hash_one != hash_two:
        failures.append(f"1 and 2 threads end with different state hashes ({hash_one:x}, {hash_two:x})")
    return failures


class ChildRunner:
    """Runs check_case in a child process, restarting it when a case kills it."""

    def __init__(self) -> None:
        self._pool = self._start()
        self.cases = 0

    @staticmethod
    def _start() -> ProcessPoolExecutor:
        # spawn: a forked child would inherit the parent's OpenMP runtime mid-use.
        return ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"))

    def check(self, case: Case, dim: int, timeout: float = 60.0) -> list[str]:
        self.cases += 1
        return self.call(check_case, case, dim, timeout=timeout)

    def call(self, function, *arguments, timeout: float = 60.0):
        """function(*arguments) in the child; a dead or hung child is a failure (and a new child)."""
        try:
            return self._pool.submit(function, *arguments).result(timeout=timeout)
        except BrokenProcessPool:
            self._pool = self._start()
            return ["the process died (a crash: segmentation fault, abort)"]
        except TimeoutError:
            self.close()
            self._pool = self._start()
            return [f"the case ran for over {timeout:.0f} s (a hang)"]

    def close(self) -> None:
        for process in list(getattr(self._pool, "_processes", {}).values()):
            process.kill()   # a hung child never returns by itself
        self._pool.shutdown(wait=False, cancel_futures=True)


# ----------------------------------------------------------------- drawing cases (hypothesis)
def cases(dim: int, max_calls: int = 12):
    """A hypothesis strategy of cases for a `dim`-D world."""
    from hypothesis import strategies as st

    normal = st.floats(-3.0, 3.0, allow_nan=False)
    number = st.one_of(normal, st.sampled_from(HOSTILE))
    positive = st.one_of(st.floats(0.02, 1.0), st.sampled_from(HOSTILE))
    vector = st.lists(number, min_size=dim, max_size=dim)
    picks = st.lists(st.integers(-3, 40), min_size=0, max_size=9)
    points = st.one_of(st.lists(vector, min_size=0, max_size=12),
                       st.lists(st.lists(number, min_size=1, max_size=4), min_size=1, max_size=3))
    setting = st.one_of(
        st.fixed_dictionaries({"name": st.just("substeps"), "value": st.sampled_from([1, 2, 8, 0, -1, 10**9])}),
        st.fixed_dictionaries({"name": st.just("iterations"), "value": st.sampled_from([1, 4, 0, 10**9])}),
        st.fixed_dictionaries({"name": st.just("gravity"), "value": vector}),
        st.fixed_dictionaries({"name": st.sampled_from(["damping", "max_push_speed", "contact_hertz", "sleep_speed"]),
                               "value": number}),
        st.fixed_dictionaries({"name": st.just("sleep"), "value": st.booleans()}))
    call = st.one_of(
        st.tuples(st.just("add_particles"), st.fixed_dictionaries(
            {"positions": points, "radius": positive, "mass": st.one_of(st.none(), positive)})),
        st.tuples(st.just("remove_particles"), st.fixed_dictionaries({"picks": picks})),
        st.tuples(st.just("distance"), st.fixed_dictionaries(
            {"picks": picks, "compliance": st.one_of(st.just(0.0), positive), "break_strain": st.sampled_from([0.0, 0.5, -1.0])})),
        st.tuples(st.just("angle"), st.fixed_dictionaries({"picks": picks, "angle": st.one_of(st.none(), number)})),
        st.tuples(st.just("pins"), st.fixed_dictionaries({"picks": picks})),
        st.tuples(st.just("pin_targets"), st.fixed_dictionaries({"target": vector})),
        st.tuples(st.just("box"), st.fixed_dictionaries({"center": vector, "half_extents": vector})),
        st.tuples(st.just("sphere"), st.fixed_dictionaries({"center": vector, "radius": positive})),
        st.tuples(st.just("sampled"), st.fixed_dictionaries(
            {"values": st.lists(st.lists(number, min_size=1, max_size=4), min_size=1, max_size=4)
             if dim == 2 else st.lists(st.lists(st.lists(number, min_size=2, max_size=2), min_size=2, max_size=2),
                                       min_size=1, max_size=3),
             "origin": vector, "cell": positive})),
        st.tuples(st.just("mask"), st.fixed_dictionaries(
            {"side": st.integers(1, 5), "solid": st.lists(st.booleans(), min_size=125, max_size=125), "origin": vector, "cell": positive,
             "band": st.one_of(st.none(), positive), "smoothing": st.integers(-1, 20)}).map(
            lambda a: {**a, "solid": a["solid"][:a["side"] ** dim]})),
        st.tuples(st.just("composite"), st.fixed_dictionaries(
            {"kind": st.sampled_from(["union", "intersection", "subtraction", "smooth_union"]), "origin": vector,
             "blend": number, "depth": st.sampled_from([1, 2, 5, 70])})),
        st.tuples(st.just("edit_mask"), st.fixed_dictionaries(
            {"index": st.integers(-1, 4), "lo": st.lists(st.integers(-2, 6), min_size=3, max_size=3),
             "solid": st.lists(st.booleans(), min_size=2 ** dim, max_size=2 ** dim)})),
        st.tuples(st.just("collider_motion"), st.fixed_dictionaries(
            {"index": st.integers(-1, 4), "velocity": vector, "angular": number, "target": st.booleans()})),
        st.tuples(st.just("velocities"), st.fixed_dictionaries({"picks": picks, "velocity": vector})),
        st.tuples(st.just("write_position"), st.fixed_dictionaries({"row": st.integers(0, 50), "value": vector})),
        st.tuples(st.just("settings"), setting),
        st.tuples(st.just("step"), st.fixed_dictionaries(
            {"dt": st.one_of(st.just(1 / 60), number), "frames": st.integers(-1, 4)})),
        st.tuples(st.just("filter"), st.fixed_dictionaries(
            {"picks": picks, "group": st.integers(-1, 2**32), "mask": st.integers(0, 7)})),
        st.tuples(st.just("bullet"), st.fixed_dictionaries({"picks": picks, "flag": st.booleans()})),
        st.tuples(st.just("rays"), st.fixed_dictionaries({"origin": vector, "direction": vector, "reach": number})),
        st.tuples(st.just("exclude"), st.fixed_dictionaries({"picks": picks})),
        st.tuples(st.just("rope"), st.fixed_dictionaries({"x": normal, "segments": st.integers(-1, 8)})),
        st.tuples(st.just("blob"), st.fixed_dictionaries({"x": normal, "segments": st.integers(-1, 12)})),
        st.tuples(st.just("snapshot"), st.fixed_dictionaries(
            {"state_only": st.booleans(), "cut": st.one_of(st.just(0), st.integers(1, 400))})),
        st.tuples(st.just("shape_group"), st.fixed_dictionaries({"picks": picks, "stiffness": st.one_of(st.just(1.0), number)})),
        st.tuples(st.just("volume"), st.fixed_dictionaries({"picks": picks, "pressure": st.one_of(st.just(1.0), number)})),
        st.tuples(st.just("scene"), st.just({})),
        st.tuples(st.just("events"), st.just({})),
        st.tuples(st.just("copy"), st.just({})),
    )
    return st.lists(call, min_size=1, max_size=max_calls)


def fuzz(seconds: float, seed: int | None = None, examples_per_round: int = 50,
         report=None) -> list[tuple[int, Case, list[str]]]:
    """Fuzzes 2D and 3D worlds for about `seconds`; returns (dim, shrunk case, failures) found.
    `report(message)` hears of each round (default: nothing)."""
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hypothesis_seed

    runner = ChildRunner()
    found: list[tuple[int, Case, list[str]]] = []
    deadline = time.monotonic() + seconds
    round_number = 0
    try:
        while time.monotonic() < deadline:
            dim = 2 + round_number % 2
            last: dict[str, Any] = {}

            @settings(max_examples=examples_per_round, deadline=None, database=None, suppress_health_check=list(HealthCheck), phases=[Phase.generate, Phase.shrink])
            @given(cases(dim))
            def one(case: Case) -> None:
                failures = runner.check(case, dim)
                if failures:
                    last["case"], last["failures"] = case, failures
                assert not failures, failures

            if seed is not None:
                one = hypothesis_seed(seed + round_number)(one)
            try:
                one()
            except AssertionError:
                found.append((dim, last["case"], last["failures"]))
            round_number += 1
            if report:
                report(f"round {round_number} ({dim}D): {runner.cases} cases run, {len(found)} failing")
    finally:
        runner.close()
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m verletpp.fuzz", description=__doc__.split("\n\n")[0])
    parser.add_argument("--minutes", type=float, default=1.0, help="how long to fuzz (default 1)")
    parser.add_argument("--seed", type=int, default=None, help="for a repeatable run")
    args = parser.parse_args(argv)
    found = fuzz(args.minutes * 60.0, args.seed, report=lambda message: print(message, flush=True))
    for dim, case, failures in found:
        print(f"FAILED ({dim}D): {failures}\n  case: {case!r}")
    print(f"{len(found)} failing case(s)")
    return 1 if found else 0


if __name__ == "__main__":
    sys.exit(main())
