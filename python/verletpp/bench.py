"""The benchmark: verletpp against pymunk on the reference scene, and scaling on piles.

``verletpp bench [--quick] [--out DIR]`` (or ``python -m verletpp.bench``) writes
``report.md``, one CSV per table (reference, frame_times, stages, scaling, structures,
bridge, settling, memory) and PNG plots into DIR. Everything is measured in one process run, so the
ratios compare engines on the same machine at the same time. Without pymunk the report
covers verletpp alone; without matplotlib it has no plots.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import platform
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from .metrics import History, collider_bounds, escaped, motion, volume_error_pct, world_quality
from .scene_library import pile
from .scenes import read_scene

# ------------------------------------------------------------------------------ scaling


def _time_frames(world, dt: float, warmup: int, frames: int) -> tuple[list[float], dict]:
    world.step(dt, warmup)
    times, stages = [], {}
    for _ in range(frames):
        start = time.perf_counter()
        world.step(dt)
        times.append((time.perf_counter() - start) * 1e3)
        for stage, ms in world.stats["time_ms"].items():
            stages[stage] = stages.get(stage, 0.0) + ms / frames
    return times, stages


def scaling(sizes: list[int], dims: list[int], threads: list[int], warmup: int, frames: int,
            busy_core: bool = False) -> list[dict]:
    """ms per frame and ns per particle-substep on pile(n) with mixed radii and friction on.

    The thread counts of one size step side by side: one world each, built alike, and each
    frame is timed on every world in turn (the order reversed every frame). The bits do not
    depend on the thread count, so every world does the same work in the same frame, and
    each row's ``speedup_vs_1_thread`` is the median over frames of the 1-thread world's time
    over this one's: a machine whose speed drifts (a shared VM) tilts no thread count.

    ``busy_core``: another process spins on one core all the while, as a browser or a build
    does on a user's laptop (the rows say so)."""
    rows = []
    busy = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if busy_core else None
    try:
        for dim in dims:
            for n in sizes:
                scene = pile(n, dim, radius=0.1, radius_spread=0.4, friction=0.5, restitution=0.1)
                worlds = {t: scene.build(threads=t) for t in threads}
                for world in worlds.values():
                    world.step(scene.frame_dt, warmup)
                times = {t: [] for t in threads}
                stages = {t: {} for t in threads}
                for frame in range(frames):
                    for t in (threads if frame % 2 == 0 else threads[::-1]):
                        start = time.perf_counter()
                        worlds[t].step(scene.frame_dt)
                        times[t].append((time.perf_counter() - start) * 1e3)
                        for stage, ms in worlds[t].stats["time_ms"].items():
                            stages[t][stage] = stages[t].get(stage, 0.0) + ms / frames
                for t in threads:
                    world = worlds[t]
                    median = float(np.median(times[t]))
                    substeps = world.settings["substeps"]
                    speedup = float(np.median(np.divide(times[1], times[t]))) if 1 in times else None
                    rows.append({"engine": "verletpp", "dim": dim, "n": n, "threads": t, "busy_core": int(busy_core),
                                 "median_ms": median, "p95_ms": float(np.percentile(times[t], 95)),
                                 "ns_per_particle_substep": median * 1e6 / (n * substeps),
                                 "m_particle_substeps_per_s": n * substeps / (median * 1e3),
                                 "speedup_vs_1_thread": speedup, "contacts": world.stats["contacts"],
                                 **{f"stage_{k}_ms": v for k, v in stages[t].items()}})
                    up = f", {speedup:.2f}x of 1 thread" if speedup is not None and t != 1 else ""
                    print(f"  verletpp {dim}D n={n:>8} threads={t}{' (a core busy)' if busy_core else ''}: "
                          f"{median:9.3f} ms/frame {rows[-1]['ns_per_particle_substep']:6.2f} ns/particle-substep{up}",
                          flush=True)
                del worlds
    finally:
        if busy is not None:
            busy.kill()
            busy.wait()
    return rows


STRUCTURE_SCENES = ("bridge", "cloth", "blobs", "tanks")


def structure_scenes(frames: int) -> list[dict]:
    """The packaged builder scenes: frame time, per-stage time and what the structures did.

    Metrics that do not apply to a scene (strain without links, volume error without volume
    constraints) are None."""
    rows = []
    for name in STRUCTURE_SCENES:
        world = read_scene(name).build()
        links = world.constraint_counts["distance"]
        history, times, stages, broken = History(), [], {}, 0
        for _ in range(frames):
            start = time.perf_counter()
            world.step(1 / 60)
            times.append((time.perf_counter() - start) * 1e3)
            for stage, ms in world.stats["time_ms"].items():
                stages[stage] = stages.get(stage, 0.0) + ms / frames
            broken += len(world.broken_constraints[0])
            history.add({**world_quality(world), "volume_error_pct": volume_error_pct(world)})
        rows.append({"scene": name, "particles": len(world), "constraints": sum(world.constraint_counts.values()),
                     "frames": frames, "median_ms": float(np.median(times)), "links": links, "links_broken": broken,
                     "peak_strain_pct": history.peak("max_strain_pct") if links else None,
                     "worst_volume_error_pct": history.peak("volume_error_pct"),
                     "max_speed_end": history.final["max_speed"], **{f"stage_{k}_ms": v for k, v in stages.items()}})
        strain = "" if rows[-1]["peak_strain_pct"] is None else f", peak strain {rows[-1]['peak_strain_pct']:.2f}%"
        print(f"  {name:<7} {rows[-1]['median_ms']:7.3f} ms/frame, {broken} of {links} links broken{strain}", flush=True)
    return rows


def bridge_comparison(frames: int, warmup: int) -> dict:
    """The bridge scene in both engines: speed, quality and how many links each breaks."""
    from .compare import run_side_by_side

    scene = read_scene("bridge")
    return {label: run_side_by_side(scene, frames=frames, pymunk_substeps=substeps, pymunk_iterations=10,
                                    warmup=min(warmup, frames - 1))
            for label, substeps in (("bridge, pymunk defaults", 1), ("bridge, pymunk 4 substeps", 4))}


def pymunk_scaling(sizes: list[int], warmup: int, frames: int) -> list[dict]:
    """pymunk (defaults: 10 iterations, one step a frame) on the same 2D piles."""
    from .pymunk_twin import build_pymunk

    rows = []
    for n in sizes:
        scene = pile(n, 2, radius=0.1, radius_spread=0.4, friction=0.5, restitution=0.1)
        sim = build_pymunk(scene)
        for _ in range(warmup):
            sim.step(scene.frame_dt, 1)
        times = []
        for _ in range(frames):
            start = time.perf_counter()
            sim.step(scene.frame_dt, 1)
            times.append((time.perf_counter() - start) * 1e3)
        median = float(np.median(times))
        rows.append({"engine": "pymunk", "dim": 2, "n": n, "threads": 1, "median_ms": median,
                     "p95_ms": float(np.percentile(times, 95)), "ns_per_particle_substep": median * 1e6 / n,
                     "m_particle_substeps_per_s": n / (median * 1e3)})
        print(f"  pymunk   2D n={n:>8}: {median:9.3f} ms/frame", flush=True)
    return rows


_MEMORY_PROBE = """
import gc, os
import verletpp as vp

def rss():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")

baseline = rss()
scene = vp.pile({n}, {dim}, radius=0.1, radius_spread=0.4)
world = scene.build(threads=1)
del scene
gc.collect()
world.step(1 / 60, 2)
resident = (rss() - baseline) / {n}
try:  # what is still in use once the C library hands freed heap back
    import ctypes
    ctypes.CDLL("libc.so.6").malloc_trim(0)
except (OSError, AttributeError):
    pass
print(resident, (rss() - baseline) / {n})
"""


def memory_per_particle(n: int, dim: int) -> tuple[float, float]:
    """Memory per particle (bytes) of a stepped pile(n) world, in a fresh process:
    (resident, live).

    Resident: RSS after two frames (the scene's arrays freed) minus RSS before the scene
    existed. Live: the same after ``malloc_trim``, i.e. without the freed heap the C library
    keeps for reuse (the scene's temporaries): the engine's particles, grid and scratch,
    plus the Python-side group ids.
    """
    out = subprocess.run([sys.executable, "-c", _MEMORY_PROBE.format(n=n, dim=dim)], capture_output=True, text=True,
                         check=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    resident, live = (float(v) for v in out.stdout.strip().splitlines()[-1].split())
    return resident, live


def _resident_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def soak(scene_name: str = "reference", frames: int = 100_000, every: int = 1000, report=print) -> dict:
    """Steps a packaged scene `frames` frames and checks it every `every` frames: particles
    whose position is not finite (must stay 0), escaped particles, mechanical energy (kinetic
    + potential, relative to the first check: its drift) and resident memory (its growth
    from the first check, after the scene's own allocations, must stay under 1%)."""
    scene = read_scene(scene_name)
    world = scene.build()
    gravity = np.asarray(world.settings["gravity"], np.float64)[: scene.dim]

    def energy() -> float:
        kinetic, _ = motion(world.velocities, world.masses, world.kinematic)
        free = ~world.kinematic
        return float(kinetic - np.sum(world.masses[free] * (world.positions[free] @ gravity)))

    checks, started = [], time.perf_counter()
    for done in range(0, frames, every):
        world.step(scene.frame_dt, min(every, frames - done))
        x = world.positions
        checks.append({"frame": done + min(every, frames - done), "non_finite": int((~np.isfinite(x).all(axis=1)).sum()),
                       "escaped": int(escaped(x, world.colliders) or 0), "energy": energy(), "rss": _resident_bytes()})
    first, last = checks[0], checks[-1]
    out = {"scene": scene_name, "frames": frames, "seconds": time.perf_counter() - started,
           "non_finite": max(c["non_finite"] for c in checks), "escaped": max(c["escaped"] for c in checks),
           "energy_first_J": first["energy"], "energy_last_J": last["energy"],
           "rss_first_mb": first["rss"] / 2**20, "rss_last_mb": last["rss"] / 2**20,
           "rss_growth_pct": 100.0 * (last["rss"] - first["rss"]) / first["rss"]}
    report(f"soak {scene_name}: {frames} frames in {out['seconds']:.1f} s; non-finite positions {out['non_finite']}, "
           f"escaped {out['escaped']}; energy {out['energy_first_J']:.4g} J at frame {first['frame']} -> "
           f"{out['energy_last_J']:.4g} J; RSS {out['rss_first_mb']:.1f} -> {out['rss_last_mb']:.1f} MB "
           f"({out['rss_growth_pct']:+.2f}%)")
    return out


# ---------------------------------------------------------------------------- reference


def settling(scenes: dict, frames: int, every: int, with_pymunk: bool) -> list[dict]:
    """Does each engine bring a scene to rest? Kinetic energy and the fastest particle's
    speed every `every` frames (and at the last), verletpp and pymunk each at its defaults,
    stepped alternately in one run. `scenes` maps a label to a 2D Scene."""
    from .pymunk_twin import build_pymunk

    rows = []
    for label, scene in scenes.items():
        world = scene.build()
        twin = build_pymunk(scene) if with_pymunk else None
        for frame in range(1, frames + 1):
            world.step(scene.frame_dt)
            if twin is not None:
                twin.step(scene.frame_dt)
            if frame % every and frame != frames:
                continue
            states = {"verletpp": (world.velocities, world.masses, world.kinematic)}
            if twin is not None:
                states["pymunk"] = (twin.velocities(), twin.masses, twin.kinematic)
            for engine, state in states.items():
                energy, speed = motion(*state)
                rows.append({"scene": label, "engine": engine, "frame": frame, "time_s": frame * scene.frame_dt,
                             "kinetic_energy_j": energy, "max_speed_m_s": speed})
    return rows


def sleeping_cost(scene, frames: int, timed: int) -> dict:
    """ms per frame of `scene` after `frames` frames, with sleeping off and on (the issue's
    target: once asleep, under 10% of the awake cost)."""
    out = {"scene": scene.name, "frames": frames}
    for label, sleep in (("awake", False), ("asleep", True)):
        world = scene.build(sleep=sleep)
        world.step(scene.frame_dt, frames)
        times, _ = _time_frames(world, scene.frame_dt, 0, timed)
        out[f"{label}_ms"] = float(np.median(times))
        if sleep:
            out["asleep_fraction"] = float(np.mean(world.asleep)) if len(world) else 0.0
    return out


def batch_comparison(worlds: int, frames: int) -> dict:
    """ms per frame of `worlds` reference-scene worlds: a Python loop over Worlds with 1 thread
    each, against one Batch on 1 and on 2 threads (same run, alternated, best of 2)."""
    from .batch import Batch
    from .world import World

    start = read_scene("reference").build(threads=1)
    start.step(1 / 60, 30)
    data = start.snapshot()
    loop = [World.from_snapshot(data, threads=1) for _ in range(worlds)]
    batches = {t: Batch.copies(start, worlds, threads=t) for t in (1, 2)}
    best = {"loop": np.inf, 1: np.inf, 2: np.inf}
    for _ in range(2):
        began = time.perf_counter()
        for _ in range(frames):
            for world in loop:
                world.step(1 / 60)
        best["loop"] = min(best["loop"], (time.perf_counter() - began) * 1e3 / frames)
        for t, batch in batches.items():
            began = time.perf_counter()
            batch.step(1 / 60, frames)
            best[t] = min(best[t], (time.perf_counter() - began) * 1e3 / frames)
    same = bool((batches[2].state_hashes() == np.array([w.state_hash() for w in loop], np.uint64)).all())
    return {"worlds": worlds, "frames": frames, "loop_ms": best["loop"], "batch_1_ms": best[1], "batch_2_ms": best[2],
            "same_bits": same}


def _pile_on_ground(tiles: int, collider_grid: bool):
    """pile(10k, 2D) poured onto ground 5 m deep: one box, or `tiles` square boxes (100 across)
    tiling the same block, between two walls."""
    from .world import World

    scene = pile(10_000, 2, radius=0.1, radius_spread=0.4, friction=0.5, restitution=0.1)
    world = World(dim=2, collider_grid=collider_grid)
    material = world.add_material(0.5, 0.1)
    width = float(np.ptp(scene.positions[:, 0])) + 1.0
    if tiles <= 1:
        world.add_box([0.0, -2.5], [width / 2, 2.5], material=material)
    else:
        size = width / 100
        for j in range(tiles // 100):
            for i in range(100):
                world.add_box([-width / 2 + (i + 0.5) * size, -(j + 0.5) * size], [size / 2, size / 2],
                              material=material)
    for side in (-1, 1):
        world.add_box([side * (width / 2 + 0.5), 20.0], [0.5, 22.0], material=material)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        world.add_particles(scene.positions, radius=scene.radius, material=material)
    return world


def collider_comparison(tiles: int, warmup: int, frames: int) -> dict:
    """ms per frame of a 10k pile on ground of one box and on ground of `tiles` boxes (same
    block), the latter with the colliders' grid and testing every collider; and whether the
    two ways give the same bits."""
    out: dict = {"tiles": tiles, "warmup": warmup, "frames": frames}
    hashes = {}
    for label, count, grid in (("one_box_ms", 1, True), ("tiles_grid_ms", tiles, True), ("tiles_all_ms", tiles, False)):
        world = _pile_on_ground(count, grid)
        times, _ = _time_frames(world, 1 / 60, warmup, frames)
        out[label] = float(np.median(times))
        out[label.replace("_ms", "_colliders")] = len(world.colliders)
        hashes[label] = world.state_hash()
    out["same_bits"] = hashes["tiles_grid_ms"] == hashes["tiles_all_ms"]
    return out


def query_comparison(n: int, settle: int, repetitions: int) -> dict:
    """Spatial queries against the substep of the pile they query: pile(n, 2D) after `settle`
    frames; n rays from above its top aimed down and sideways (first hit; all hits), n
    radius queries and n nearest(4); medians of `repetitions`, and the median frame / substeps."""
    world = pile(n, 2, radius_spread=0.4).build()
    world.step(1 / 60, settle)
    frames, _ = _time_frames(world, 1 / 60, 0, repetitions)
    substep_ms = float(np.median(frames)) / world.settings["substeps"]
    rng = np.random.default_rng(0)
    x = np.array(world.positions)
    lo, hi = x.min(axis=0), x.max(axis=0)
    origins = np.c_[rng.uniform(lo[0], hi[0], n), np.full(n, hi[1] + 1.0)].astype(np.float32)
    directions = np.c_[rng.uniform(-0.5, 0.5, n), -np.ones(n)].astype(np.float32)
    centres = rng.uniform(lo, hi, (n, 2)).astype(np.float32)
    calls = {"raycast": lambda: world.raycast(origins, directions),
             "raycast_all": lambda: world.raycast_all(origins, directions, 3.0),
             "query_radius": lambda: world.query_radius(centres, 0.3),
             "nearest": lambda: world.nearest(centres, 4)}
    out: dict = {"n": n, "substep_ms": substep_ms}
    for name, call in calls.items():
        times = []
        for _ in range(repetitions):
            start = time.perf_counter()
            call()
            times.append((time.perf_counter() - start) * 1e3)
        out[f"{name}_ms"] = float(np.median(times))
    return out


def reference_comparison(frames: int, warmup: int, repetitions: int) -> dict:
    """The reference scene in both engines at pymunk's defaults and at 4 substeps x 10 iterations,
    and once more at pymunk's defaults with verletpp's sleeping off: pymunk does not sleep by
    default, and resting spheres that sleep cost little (most of the scene rests after frame 360),
    so that run shows what the solver itself costs."""
    from .compare import run_side_by_side

    scene = read_scene("reference")
    runs = {}
    for label, substeps, settings in (("pymunk defaults (1 step x 10 iterations)", 1, {}),
                                      ("pymunk 4 substeps x 10 iterations", 4, {}),
                                      ("pymunk defaults, verletpp sleep=False", 1, {"sleep": False})):
        runs[label] = run_side_by_side(scene, frames=frames, verletpp_settings=settings, pymunk_substeps=substeps,
                                       pymunk_iterations=10, warmup=warmup, repetitions=repetitions)
    return runs


def reference_ensemble(frames: int, warmup: int, runs: int, jitter: float = 1e-4) -> dict:
    """The headline ratio over an ensemble. The reference scene is chaotic (spheres poured onto
    chains), so where each sphere lands, and with it how long the frames take, changes with the
    last bit of a position: one run's ratio is one draw. Runs the scene as filed and `runs - 1`
    copies with every position moved by up to `jitter` m (seeded), each side by side at
    pymunk's defaults, and reports each run's ratios, quality and the spread."""
    from .compare import run_side_by_side

    scene = read_scene("reference")
    rng = np.random.default_rng(2026)
    rows = []
    for k in range(runs):
        moved = scene.positions + rng.uniform(-jitter, jitter, scene.positions.shape) if k else scene.positions
        run = run_side_by_side(dataclasses.replace(scene, positions=moved), frames=frames, warmup=warmup)
        ours, theirs = run["verletpp"], run["pymunk"]
        rows.append({"run": k, "jitter_m": jitter if k else 0.0, "verletpp_median_ms": ours["median_ms"],
                     "pymunk_median_ms": theirs["median_ms"], "median_ratio": run["ratio"],
                     "mean_ratio": theirs["mean_ms"] / ours["mean_ms"],
                     "verletpp_peak_penetration_pct": 100 * ours["peak"]["max_penetration"],
                     "verletpp_final_overlap_pct": 100 * ours["final"]["max_overlap"],
                     "verletpp_final_strain_pct": ours["final"]["max_strain_pct"]})
    summary = {"runs": rows, "frames": frames, "jitter_m": jitter}
    for key in ("median_ratio", "mean_ratio"):
        values = [r[key] for r in rows]
        summary[key] = {"median": float(np.median(values)), "min": float(min(values)), "max": float(max(values))}
    return summary


# --------------------------------------------------------------------------------- tables


def _machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{cpu}, {os.cpu_count()} logical CPUs, Python {platform.python_version()}, {platform.system()} {platform.release()}"


def _comparison_rows(runs: dict) -> list[dict]:
    """One row per run and engine: the numbers of the side-by-side tables."""
    rows = []
    for label, run in runs.items():
        for engine in ("verletpp", "pymunk"):
            e = run[engine]
            rows.append({"run": label, "engine": engine, "frames": run["frames"], "warmup": run["warmup"],
                         "median_ms": e["median_ms"], "p95_ms": e["p95_ms"],
                         "speed_up": run["ratio"] if engine == "verletpp" else None,
                         "peak_overlap_pct": 100 * e["peak"]["max_overlap"],
                         "peak_penetration_pct": 100 * e["peak"]["max_penetration"],
                         "peak_strain_pct": e["peak"]["max_strain_pct"], "final_strain_pct": e["final"]["max_strain_pct"],
                         "links_broken": e["broken_constraints"], "escaped": e["final"]["escaped"],
                         "final_kinetic_energy_j": e["final"]["kinetic_energy"],
                         "final_max_speed_m_s": e["final"]["max_speed"]})
    return rows


def _frame_rows(runs: dict) -> list[dict]:
    """Every frame's time, long format: run, engine, frame, ms (warm-up frames flagged)."""
    return [{"run": label, "engine": engine, "frame": k, "warmup": int(k < run["warmup"]), "ms": ms}
            for label, run in runs.items() for engine in ("verletpp", "pymunk")
            for k, ms in enumerate(run[engine]["frame_ms"])]


def _write_csv(path: Path, rows: list[dict]) -> None:
    """A header of every column any row has (in first-seen order); an empty cell where a value
    does not apply."""
    fields = list(dict.fromkeys(k for r in rows for k in r))
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=fields, restval="")
        writer.writeheader()
        writer.writerows({k: "" if v is None else v for k, v in r.items()} for r in rows)


def _spread(summary: dict) -> str:
    """A ratio's median over runs with its range: "1.4x (1.3-1.5x)"."""
    return f"{summary['median']:.2f}x ({summary['min']:.2f}-{summary['max']:.2f}x)"


def _cell(value, form: str, unit: str = "") -> str:
    """A table cell: "n/a" where the metric does not apply."""
    return "n/a" if value is None else format(value, form) + unit


def _quality_table(runs: dict) -> list[str]:
    lines = ["| run | engine | median ms | p95 ms | speed-up | peak overlap | peak penetration | peak strain % | "
             "final strain % | links broken | escaped | final KE (J) | final max speed (m/s) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in _comparison_rows(runs):
        speed = "" if r["speed_up"] is None else f"{r['speed_up']:.1f}x"
        lines.append(f"| {r['run']} | {r['engine']} | {r['median_ms']:.3f} | {r['p95_ms']:.3f} | {speed} | "
                     f"{r['peak_overlap_pct']:.1f}% | {r['peak_penetration_pct']:.1f}% | {r['peak_strain_pct']:.1f} | "
                     f"{r['final_strain_pct']:.2f} | {r['links_broken']} | {_cell(r['escaped'], 'd')} | "
                     f"{r['final_kinetic_energy_j']:.3f} | {r['final_max_speed_m_s']:.3f} |")
    return lines


# ---------------------------------------------------------------------------------- plots


def _pyplot():
    """matplotlib.pyplot on the file-only backend (no display needed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _settling_table(settle: list[dict]) -> list[str]:
    """Kinetic energy and fastest speed at four moments of each settling run, engines side by side."""
    frames = sorted({r["frame"] for r in settle})
    last = frames[-1]
    moments = sorted({min(frames, key=lambda f: abs(f - last * q)) for q in (0.25, 0.5, 0.75, 1.0)})
    at = {(r["scene"], r["engine"], r["frame"]): r for r in settle}
    engines = sorted({r["engine"] for r in settle}, key=lambda e: e != "verletpp")
    lines = ["", f"## Settling: does the scene come to rest? (each engine at its defaults, {last} frames)", "",
             "Kinetic energy (J) and the fastest particle's speed (m/s) of the free particles; targets for "
             "verletpp: the pile under 1 J and 0.05 m/s at frame 600, every free sphere of the reference scene "
             "under 0.05 m/s by frame 900.", "",
             "| scene | engine | " + " | ".join(f"frame {f}: KE / max speed" for f in moments) + " |",
             "|---|---|" + "---|" * len(moments)]
    for scene in dict.fromkeys(r["scene"] for r in settle):
        for engine in engines:
            cells = [f"{at[(scene, engine, f)]['kinetic_energy_j']:.3g} J / {at[(scene, engine, f)]['max_speed_m_s']:.3g} m/s"
                     for f in moments if (scene, engine, f) in at]
            if cells:
                lines.append(f"| {scene} | {engine} | " + " | ".join(cells) + " |")
    return lines


def _settling_plot(out: Path, settle: list[dict]) -> str:
    plt = _pyplot()

    scenes = list(dict.fromkeys(r["scene"] for r in settle))
    fig, axes = plt.subplots(len(scenes), 2, figsize=(11, 3.6 * len(scenes)), squeeze=False)
    for row, scene in zip(axes, scenes):
        for engine, color in (("verletpp", "tab:blue"), ("pymunk", "tab:orange")):
            sel = [r for r in settle if r["scene"] == scene and r["engine"] == engine]
            if not sel:
                continue
            t = [r["time_s"] for r in sel]
            row[0].plot(t, [max(r["kinetic_energy_j"], 1e-9) for r in sel], color=color, label=engine)
            row[1].plot(t, [max(r["max_speed_m_s"], 1e-9) for r in sel], color=color, label=engine)
        for ax, what in zip(row, ("kinetic energy (J, log scale)", "fastest particle (m/s, log scale)")):
            ax.set_yscale("log")
            ax.set_xlabel("simulated time (s)")
            ax.set_ylabel(what)
            ax.set_title(f"{scene}: {what.split(' (')[0]}", fontsize=10)
            ax.grid(True, which="both", alpha=0.3)
            ax.legend(fontsize=8)
        row[1].axhline(0.05, color="0.5", linestyle="--", linewidth=1)
    fig.suptitle(f"Settling, each engine at its defaults ({max(r['frame'] for r in settle)} frames at 60 Hz)",
                 fontsize=11)
    return _save(plt, fig, out / "settling.png", 100)


def _save(plt, fig, path: Path, dpi: int) -> str:
    """Lays out, writes and closes a figure; returns the file's name for the report."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path.name


def _plots(out: Path, runs: dict, rows: list[dict], scene) -> list[str]:
    plt = _pyplot()
    from matplotlib.ticker import FuncFormatter, LogLocator, MaxNLocator, NullFormatter

    written = []
    if runs:
        first = next(iter(runs.values()))
        fig, axes = plt.subplots(1, len(runs), figsize=(6 * len(runs), 4.3), squeeze=False)
        for ax, (label, run) in zip(axes[0], runs.items()):
            timed = {engine: np.asarray(run[engine]["frame_ms"][run["warmup"]:]) for engine in ("verletpp", "pymunk")}
            every = np.concatenate(list(timed.values()))
            bins = np.geomspace(every.min(), every.max() * 1.0001, 41)   # even widths on the log axis
            for engine, ms in timed.items():
                ax.hist(ms, bins=bins, alpha=0.6, label=f"{engine} (median {np.median(ms):.3f} ms)")
            ax.set_xscale("log")
            ax.xaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
            ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
            ax.xaxis.set_minor_formatter(NullFormatter())
            ax.yaxis.set_major_locator(MaxNLocator(integer=True))
            ax.set_xlabel("frame time (ms, log scale)")
            ax.set_ylabel("frames")
            ax.set_title(label, fontsize=9)
            ax.legend(fontsize=8)
        fig.suptitle(f"{scene.name} scene: frame times of {first['frames'] - first['warmup']} frames "
                     f"(after {first['warmup']} warm-up frames)", fontsize=10)
        written.append(_save(plt, fig, out / "frame_times.png", 110))

    fig, ax = plt.subplots(figsize=(6, 4.5))
    rows = [r for r in rows if not r.get("busy_core")]   # the plot shows the machine at rest
    for (engine, dim, threads) in sorted({(r["engine"], r["dim"], r["threads"]) for r in rows}):
        sel = sorted((r for r in rows if (r["engine"], r["dim"], r["threads"]) == (engine, dim, threads)), key=lambda r: r["n"])
        ax.plot([r["n"] for r in sel], [r["median_ms"] for r in sel], "o-", label=f"{engine} {dim}D {threads} thread(s)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("particles")
    ax.set_ylabel("ms per frame (median)")
    ax.set_title("pile(n): mixed radii, friction 0.5", fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    written.append(_save(plt, fig, out / "scaling.png", 110))

    if runs:
        run = next(iter(runs.values()))
        bounds = [collider_bounds(c) for c in scene.colliders if c["type"] != "half_plane"]
        low = np.min([lo for lo, _ in bounds], axis=0) - 0.5
        high = np.max([hi for _, hi in bounds], axis=0) + 0.5
        top = max(high[1], *(float(np.nanmax(run[e]["positions"][:, 1])) + 1.0 for e in ("verletpp", "pymunk")))
        fig, axes = plt.subplots(1, 2, figsize=(12, 6))
        for ax, engine, color in zip(axes, ("verletpp", "pymunk"), ("tab:blue", "tab:orange")):
            x = np.asarray(run[engine]["positions"])
            for (cx, cy), rr in zip(x, scene.radius):
                ax.add_patch(plt.Circle((cx, cy), rr, color=color, alpha=0.7))
            for c in scene.colliders:
                if c["type"] == "box":
                    (cx, cy), (hx, hy) = c["center"], c["half_extents"]
                    ax.add_patch(plt.Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy, color="0.4"))
            ax.set_xlim(low[0], high[0])
            ax.set_ylim(low[1], top)
            ax.set_aspect("equal")
            ax.set_xlabel("x (m)")
            ax.set_ylabel("y (m)")
            ax.set_title(f"{engine}: {scene.name} scene at frame {run['frames']} "
                         f"(t = {run['frames'] * run['frame_dt']:.2f} s)", fontsize=10)
        written.append(_save(plt, fig, out / "final_states.png", 100))
    return written


# --------------------------------------------------------------------------------- report


def write_report(out: Path, runs: dict, rows: list[dict], memory: dict, stages: dict, settings: dict,
                 structures: list[dict] | None = None, bridge: dict | None = None, plots: bool = True,
                 settle: list[dict] | None = None, sleep_cost: dict | None = None,
                 batches: dict | None = None, many_colliders: dict | None = None,
                 queries: dict | None = None, ensemble: dict | None = None) -> list[str]:
    """Writes report.md, one CSV per table and (with `plots`) the PNGs; returns the file names.

    `runs` and `bridge` are empty where pymunk was not there to compare with."""
    out.mkdir(parents=True, exist_ok=True)
    scene = read_scene("reference")
    files = _plots(out, runs, rows, scene) if plots else []
    if plots and settle:
        files.append(_settling_plot(out, settle))
    tables = {"reference.csv": _comparison_rows(runs), "frame_times.csv": _frame_rows(runs),
              "stages.csv": [{"stage": k, "ms": v} for k, v in stages.items()], "scaling.csv": rows,
              "structures.csv": structures or [], "bridge.csv": _comparison_rows(bridge or {}),
              "settling.csv": settle or [], "ensemble.csv": ensemble["runs"] if ensemble else [],
              "memory.csv": [{"scene": k, "resident_bytes_per_particle": v[0], "live_bytes_per_particle": v[1]}
                             for k, v in memory.items()]}
    for name, table in tables.items():
        if table:
            _write_csv(out / name, table)
            files.append(name)

    lines = ["# verletpp benchmark report", "", f"Machine: {_machine()}", "", f"Settings: {json.dumps(settings)}", ""]
    if runs:
        first = next(iter(runs.values()))
        lines += [f"## Reference scene ({scene.particle_count} spheres, {len(scene.pairs)} joints, "
                  f"{len(scene.colliders)} boxes, {first['frames']} frames at {1 / first['frame_dt']:.0f} Hz)", "",
                  f"verletpp at the scene file's {scene.substeps} substeps x {scene.iterations} iterations "
                  "against pymunk at its defaults and at 4 substeps "
                  f"(its setting closest to verletpp's quality). Frame times exclude the first {first['warmup']} "
                  "(warm-up) frames; quality metrics are computed the same way for both engines after every frame "
                  "(verletpp.metrics: overlap and penetration as a fraction of the smaller radius; strain in percent "
                  "of rest length).", ""]
        lines += _quality_table(runs)
        if ensemble:
            copies = len(ensemble["runs"]) - 1
            lines += ["", f"Ensemble at pymunk's defaults: the scene as filed and {copies} cop{'y' if copies == 1 else 'ies'} with "
                      f"every position moved by up to {ensemble['jitter_m']:g} m (the pour is chaotic, so one run's ratio "
                      f"is one draw), one run each: pymunk's frame over verletpp's {_spread(ensemble['median_ratio'])} "
                      f"(median frame), {_spread(ensemble['mean_ratio'])} (mean frame); verletpp's peak penetration "
                      f"at most {max(r['verletpp_peak_penetration_pct'] for r in ensemble['runs']):.2f}% r, final strain at most "
                      f"{max(r['verletpp_final_strain_pct'] for r in ensemble['runs']):.3f}% "
                      "([ensemble.csv](ensemble.csv)).", ""]
    else:
        lines += ["## Reference scene", "", "Not compared: pymunk is not installed."]
    lines += ["", f"verletpp time per stage on the reference scene (ms per frame, summed over substeps, mean of "
              f"{settings['stage_frames']} frames after {settings['stage_warmup']} warm-up frames):", "",
              "| stage | ms |", "|---|---|"]
    lines += [f"| {k} | {v:.4f} |" for k, v in stages.items()]
    lines += ["", "## Scaling: pile(n), mixed radii (±20%), friction 0.5, restitution 0.1", "",
              f"Median of {settings['scale_frames']} frames after {settings['scale_warmup']} warm-up frames. The thread "
              "counts of a size step side by side, a frame on each in turn; the speed-up is the median over frames "
              "of the 1-thread world's time over this one's, the same frame's work.", "",
              "\"a core busy\": another process spins on one core all the while (`scaling(..., busy_core=True)`).", "",
              "| engine | dim | n | threads | median ms/frame | ns per particle-substep | M particle-substeps/s | speed-up vs 1 thread |",
              "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        up = f"{r['speedup_vs_1_thread']:.2f}x" if r.get("speedup_vs_1_thread") is not None else ""
        threads = f"{r['threads']}, a core busy" if r.get("busy_core") else r["threads"]
        lines.append(f"| {r['engine']} | {r['dim']} | {r['n']} | {threads} | {r['median_ms']:.3f} | "
                     f"{r['ns_per_particle_substep']:.2f} | {r['m_particle_substeps_per_s']:.1f} | {up} |")
    if structures:
        frames = structures[0]["frames"]
        lines += ["", f"## Structure scenes ({frames} frames each, default settings of each scene)", "",
                  "n/a: the scene has no links (strain) or no volume constraints (area/volume error).", "",
                  "| scene | particles | constraints | median ms/frame | constraints ms | links broken | peak link strain | "
                  f"worst area/volume error | max speed at frame {frames} |", "|---|---|---|---|---|---|---|---|---|"]
        lines += [f"| {r['scene']} | {r['particles']} | {r['constraints']} | {r['median_ms']:.3f} | "
                  f"{r['stage_solve_constraints_ms']:.3f} | {r['links_broken']} of {r['links']} | "
                  f"{_cell(r['peak_strain_pct'], '.2f', '%')} | {_cell(r['worst_volume_error_pct'], '.2f', '%')} | "
                  f"{r['max_speed_end']:.3f} m/s |" for r in structures]
    if bridge:
        bridge_scene = read_scene("bridge")
        lines += ["", "## Bridge scene side by side (a truss breaking past 1.8 kN, a 5 kg and a 400 kg ball)", "",
                  f"{next(iter(bridge.values()))['frames']} frames; verletpp at the scene's settings "
                  f"({bridge_scene.substeps} substeps, {bridge_scene.iterations} iterations); in pymunk the same joints break when their impulse over the step passes "
                  "the same force (checked after every step).", ""]
        lines += _quality_table(bridge)
    if settle:
        lines += _settling_table(settle)
    if sleep_cost:
        c = sleep_cost
        lines += ["", f"Sleeping: {c['scene']} after {c['frames']} frames: {c['awake_ms']:.3f} ms/frame with sleep off, "
                  f"{c['asleep_ms']:.3f} ms/frame with it on ({100 * c['asleep_fraction']:.0f}% of the particles asleep; "
                  f"{100 * c['asleep_ms'] / c['awake_ms']:.1f}% of the awake cost).", ""]
    if batches:
        b = batches
        lines += ["", f"Batch: {b['worlds']} reference-scene worlds, {b['frames']} frames: a Python loop over Worlds "
                  f"(1 thread each) {b['loop_ms']:.1f} ms/frame, one Batch {b['batch_1_ms']:.1f} ms on 1 thread and "
                  f"{b['batch_2_ms']:.1f} ms on 2 ({b['loop_ms'] / b['batch_2_ms']:.2f}x the loop; state hashes "
                  f"{'equal' if b['same_bits'] else 'DIFFERENT'} to the loop's).", ""]
    if many_colliders:
        c = many_colliders
        lines += ["", f"Many colliders: pile(10k, 2D) after {c['warmup']} frames, median of {c['frames']}: on one ground "
                  f"box ({c['one_box_colliders']} colliders) {c['one_box_ms']:.2f} ms/frame; on {c['tiles']} tiles "
                  f"({c['tiles_grid_colliders']} colliders) {c['tiles_grid_ms']:.2f} ms with the colliders' grid "
                  f"({c['tiles_grid_ms'] / c['one_box_ms']:.2f}x one box) and {c['tiles_all_ms']:.1f} ms testing every "
                  f"collider ({c['tiles_all_ms'] / c['tiles_grid_ms']:.0f}x the grid; state hashes "
                  f"{'equal' if c['same_bits'] else 'DIFFERENT'}).", ""]
    if queries:
        q = queries
        lines += ["", f"Queries: {q['n']:,} of each into pile({q['n']:,}, 2D), median ms (and in substeps of that pile, "
                  f"{q['substep_ms']:.2f} ms): " + "; ".join(
                      f"{name} {q[name + '_ms']:.1f} ({q[name + '_ms'] / q['substep_ms']:.1f})"
                      for name in ("raycast", "raycast_all", "query_radius", "nearest"))
                  + " (rays start 1 m above the top; raycast_all up to 3 m, query_radius 0.3 m, nearest k = 4).", ""]
    if memory:
        lines += ["", "## Memory", "", "| scene | bytes per particle, resident (RSS growth) | live (after malloc_trim) |",
                  "|---|---|---|"]
        lines += [f"| {k} | {v[0]:.0f} | {v[1]:.0f} |" for k, v in memory.items()]
    pngs = [f for f in files if f.endswith(".png")]
    lines += ["", ("Plots: " + ", ".join(f"[{f}]({f})" for f in pngs)) if pngs else "No plots (matplotlib is not installed).",
              "", "Tables as CSV: " + ", ".join(f"[{f}]({f})" for f in files if f.endswith(".csv")), ""]
    (out / "report.md").write_text("\n".join(lines))
    files.insert(0, "report.md")
    return files


def run(quick: bool = False, out: str | os.PathLike = "bench/out") -> Path:
    """Runs the whole benchmark and writes the report into `out`; returns the report path."""
    from .cli import available

    out = Path(out)
    if quick:
        settings = dict(ref_frames=120, warmup=10, repetitions=1, ensemble_runs=2, stage_warmup=20, stage_frames=60, sizes=[1_000, 10_000],
                        dims=[2, 3], threads=[1, 2], scale_warmup=5, scale_frames=5, busy_sizes=[10_000], pymunk_sizes=[1_000],
                        memory=[],
                        structure_frames=120, settle_frames=120, settle_every=10, settle_pile=1_000,
                        batch_worlds=50, batch_frames=3, tiles=500, tile_warmup=5, tile_frames=3,
                        queries=10_000, query_settle=30, query_repetitions=1)
    else:
        settings = dict(ref_frames=600, warmup=30, repetitions=3, ensemble_runs=6, stage_warmup=100, stage_frames=200,
                        sizes=[1_000, 10_000, 100_000, 1_000_000], dims=[2, 3], threads=[1, 2], scale_warmup=20,
                        scale_frames=10, busy_sizes=[100_000], pymunk_sizes=[1_000, 10_000], memory=[(1_000_000, 2)],
                        structure_frames=600,
                        settle_frames=900, settle_every=10, settle_pile=10_000, batch_worlds=1000, batch_frames=10,
                        tiles=5000, tile_warmup=100, tile_frames=10,
                        queries=100_000, query_settle=150, query_repetitions=3)
    pymunk = available("pymunk", "benchmarking verletpp alone")
    plots = available("matplotlib", "writing the tables without plots")
    runs, bridge, ensemble = {}, {}, None
    if pymunk:
        print("reference scene, side by side ...", flush=True)
        runs = reference_comparison(settings["ref_frames"], settings["warmup"], settings["repetitions"])
        for label, r in runs.items():
            print(f"  {label}: verletpp {r['verletpp']['median_ms']:.3f} ms, pymunk {r['pymunk']['median_ms']:.3f} ms, "
                  f"ratio {r['ratio']:.1f}x", flush=True)
        ensemble = reference_ensemble(settings["ref_frames"], settings["warmup"], settings["ensemble_runs"])
        print(f"  ensemble of {settings['ensemble_runs']} runs at pymunk's defaults: {_spread(ensemble['median_ratio'])} "
              f"(median frame), {_spread(ensemble['mean_ratio'])} (mean frame)", flush=True)
    world = read_scene("reference").build()
    _, stages = _time_frames(world, 1 / 60, settings["stage_warmup"], settings["stage_frames"])
    print("scaling ...", flush=True)
    rows = scaling(settings["sizes"], settings["dims"], settings["threads"], settings["scale_warmup"],
                   settings["scale_frames"])
    rows += scaling(settings["busy_sizes"], [3], settings["threads"], settings["scale_warmup"], settings["scale_frames"],
                    busy_core=True)
    if pymunk:
        rows += pymunk_scaling(settings["pymunk_sizes"], settings["scale_warmup"], settings["scale_frames"])
    print("structure scenes ...", flush=True)
    structures = structure_scenes(settings["structure_frames"])
    if pymunk:
        print("bridge scene, side by side ...", flush=True)
        bridge = bridge_comparison(settings["structure_frames"], settings["warmup"])
        for label, r in bridge.items():
            print(f"  {label}: verletpp {r['verletpp']['median_ms']:.3f} ms ({r['verletpp']['broken_constraints']} broke), "
                  f"pymunk {r['pymunk']['median_ms']:.3f} ms ({r['pymunk']['broken_constraints']} broke)", flush=True)
    print("settling ...", flush=True)
    n = settings["settle_pile"]
    settle = settling({"reference": read_scene("reference"), f"pile({n})": pile(n, 2, radius_spread=0.4)},
                      settings["settle_frames"], settings["settle_every"], pymunk)
    sleep_cost = sleeping_cost(pile(n, 2, radius_spread=0.4), settings["settle_frames"], 30)
    print(f"  sleeping, {sleep_cost['scene']}: {sleep_cost['awake_ms']:.3f} ms/frame awake, "
          f"{sleep_cost['asleep_ms']:.3f} asleep ({100 * sleep_cost['asleep_fraction']:.0f}% asleep)", flush=True)
    batches = batch_comparison(settings["batch_worlds"], settings["batch_frames"])
    print(f"  batch of {batches['worlds']} reference worlds: loop {batches['loop_ms']:.1f} ms/frame, batch "
          f"{batches['batch_1_ms']:.1f} (1 thread) / {batches['batch_2_ms']:.1f} (2 threads)", flush=True)
    many_colliders = collider_comparison(settings["tiles"], settings["tile_warmup"], settings["tile_frames"])
    print(f"  many colliders: one box {many_colliders['one_box_ms']:.2f} ms/frame, {many_colliders['tiles']} tiles "
          f"{many_colliders['tiles_grid_ms']:.2f} (grid) / {many_colliders['tiles_all_ms']:.1f} (every collider)", flush=True)
    queries = query_comparison(settings["queries"], settings["query_settle"], settings["query_repetitions"])
    print(f"  queries into pile({queries['n']}): raycast {queries['raycast_ms']:.1f} ms = "
          f"{queries['raycast_ms'] / queries['substep_ms']:.1f} substeps", flush=True)
    memory = {}
    for n, dim in settings["memory"]:
        memory[f"pile({n}, {dim}D)"] = memory_per_particle(n, dim)
        resident, live = memory[f"pile({n}, {dim}D)"]
        print(f"  memory pile({n}, {dim}D): {resident:.0f} bytes/particle resident, {live:.0f} live", flush=True)
    files = write_report(out, runs, rows, memory, stages, settings, structures, bridge, plots=plots, settle=settle,
                         sleep_cost=sleep_cost, batches=batches, many_colliders=many_colliders, queries=queries,
                         ensemble=ensemble)
    print(f"wrote {', '.join(str(out / f) for f in files)}")
    return out / "report.md"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="verletpp bench", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smoke run of a few seconds")
    parser.add_argument("--out", default="bench/out", help="folder for report.md, the CSV tables and plots")
    args = parser.parse_args(argv)
    run(args.quick, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
