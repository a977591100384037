"""The benchmark: verletpp against pymunk on the reference scene, and scaling on piles.

``verletpp bench [--quick] [--out DIR]`` (or ``python -m verletpp.bench``) writes
``report.md``, ``results.csv`` and PNG plots into DIR. Everything is measured in one
process run, so the ratios compare engines on the same machine at the same time.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from .scenes import pile, read_scene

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


def scaling(sizes: list[int], dims: list[int], threads: list[int], warmup: int, frames: int) -> list[dict]:
    """ms per frame and ns per particle-substep on pile(n) with mixed radii and friction on."""
    rows = []
    for dim in dims:
        for n in sizes:
            scene = pile(n, dim, radius=0.1, radius_spread=0.4, friction=0.5, restitution=0.1)
            for t in threads:
                world = scene.build(threads=t)
                times, stages = _time_frames(world, scene.frame_dt, warmup, frames)
                median = float(np.median(times))
                substeps = world.settings["substeps"]
                rows.append({"engine": "verletpp", "dim": dim, "n": n, "threads": t, "median_ms": median,
                             "p95_ms": float(np.percentile(times, 95)),
                             "ns_per_particle_substep": median * 1e6 / (n * substeps),
                             "m_particle_substeps_per_s": n * substeps / (median * 1e3),
                             "contacts": world.stats["contacts"], **{f"stage_{k}_ms": v for k, v in stages.items()}})
                print(f"  verletpp {dim}D n={n:>8} threads={t}: {median:9.3f} ms/frame "
                      f"{rows[-1]['ns_per_particle_substep']:6.2f} ns/particle-substep", flush=True)
    return rows


STRUCTURE_SCENES = ("bridge", "cloth", "blobs", "tanks")


def structure_scenes(frames: int) -> list[dict]:
    """The packaged builder scenes: frame time, per-stage time and what the structures did."""
    rows = []
    for name in STRUCTURE_SCENES:
        world = read_scene(name).build()
        rest = world.volume_constraints["rest_volume"] * world.volume_constraints["pressure"]
        times, stages, broken, peak_strain, worst_volume = [], {}, 0, 0.0, 0.0
        for _ in range(frames):
            start = time.perf_counter()
            world.step(1 / 60)
            times.append((time.perf_counter() - start) * 1e3)
            for stage, ms in world.stats["time_ms"].items():
                stages[stage] = stages.get(stage, 0.0) + ms / frames
            broken += len(world.broken_constraints[0])
            visible = ~world.distance_constraints["long_range"]
            strains = world.constraint_strains()[visible]
            peak_strain = max(peak_strain, float(np.abs(strains).max()) if len(strains) else 0.0)
            if len(rest):
                worst_volume = max(worst_volume, float(np.abs(world.enclosed_volumes() / rest - 1).max()))
        rows.append({"scene": name, "particles": len(world), "constraints": sum(world.constraint_counts.values()),
                     "median_ms": float(np.median(times)), "broken": broken, "peak_strain_pct": 100 * peak_strain,
                     "worst_volume_error_pct": 100 * worst_volume, "max_speed_end": float(np.abs(world.velocities).max()),
                     **{f"stage_{k}_ms": v for k, v in stages.items()}})
        print(f"  {name:<7} {rows[-1]['median_ms']:7.3f} ms/frame, {broken} broken, peak strain "
              f"{rows[-1]['peak_strain_pct']:.2f}%", flush=True)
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
    from .compare import build_pymunk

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


# ---------------------------------------------------------------------------- reference


def reference_comparison(frames: int, warmup: int, repetitions: int) -> dict:
    """The reference scene in both engines at pymunk's defaults and at 4 substeps x 10 iterations."""
    from .compare import run_side_by_side

    scene = read_scene("reference")
    runs = {}
    for label, substeps in (("pymunk defaults (1 step x 10 iterations)", 1), ("pymunk 4 substeps x 10 iterations", 4)):
        runs[label] = run_side_by_side(scene, frames=frames, pymunk_substeps=substeps, pymunk_iterations=10,
                                       warmup=warmup, repetitions=repetitions)
    return runs


# ------------------------------------------------------------------------------- report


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


def _plots(out: Path, runs: dict, rows: list[dict], scene) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    fig, axes = plt.subplots(1, len(runs), figsize=(6 * len(runs), 4), squeeze=False)
    for ax, (label, run) in zip(axes[0], runs.items()):
        for engine in ("verletpp", "pymunk"):
            ax.hist(run[engine]["frame_ms"], bins=40, alpha=0.6, label=f"{engine} (median {run[engine]['median_ms']:.3f} ms)")
        ax.set_xscale("log")
        ax.set_xlabel("frame time (ms)")
        ax.set_title(label, fontsize=9)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "frame_times.png", dpi=110)
    plt.close(fig)
    written.append("frame_times.png")

    fig, ax = plt.subplots(figsize=(6, 4.5))
    for (engine, dim, threads) in sorted({(r["engine"], r["dim"], r["threads"]) for r in rows}):
        sel = sorted((r for r in rows if (r["engine"], r["dim"], r["threads"]) == (engine, dim, threads)), key=lambda r: r["n"])
        ax.plot([r["n"] for r in sel], [r["median_ms"] for r in sel], "o-", label=f"{engine} {dim}D {threads} thread(s)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("particles")
    ax.set_ylabel("ms per frame (median)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "scaling.png", dpi=110)
    plt.close(fig)
    written.append("scaling.png")

    run = next(iter(runs.values()))
    fig, axes = plt.subplots(1, 2, figsize=(12, 6))
    for ax, engine in zip(axes, ("verletpp", "pymunk")):
        x = np.asarray(run[engine]["positions"])
        r = scene.radius
        for (cx, cy), rr in zip(x, r):
            ax.add_patch(plt.Circle((cx, cy), rr, color="tab:blue" if engine == "verletpp" else "tab:orange", alpha=0.7))
        for c in scene.colliders:
            if c["type"] == "box":
                (cx, cy), (hx, hy) = c["center"], c["half_extents"]
                ax.add_patch(plt.Rectangle((cx - hx, cy - hy), 2 * hx, 2 * hy, color="0.4"))
        ax.set_xlim(-12.5, 12.5)
        ax.set_ylim(-1.5, 22)
        ax.set_aspect("equal")
        ax.set_title(f"{engine}: final state")
    fig.tight_layout()
    fig.savefig(out / "final_states.png", dpi=100)
    plt.close(fig)
    written.append("final_states.png")
    return written


def _quality_table(runs: dict) -> list[str]:
    lines = ["| run | engine | median ms | p95 ms | speed-up | peak overlap | peak penetration | peak strain % | final strain % | escaped | final KE (J) | final max speed |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for label, run in runs.items():
        for engine in ("verletpp", "pymunk"):
            e = run[engine]
            speed = f"{run['ratio']:.1f}x" if engine == "verletpp" else ""
            lines.append(f"| {label} | {engine} | {e['median_ms']:.3f} | {e['p95_ms']:.3f} | {speed} | "
                         f"{100 * e['peak']['max_overlap']:.1f}% | {100 * e['peak']['max_penetration']:.1f}% | "
                         f"{e['peak']['max_strain_pct']:.1f} | {e['final']['max_strain_pct']:.2f} | {e['final']['escaped']} | "
                         f"{e['final']['kinetic_energy']:.3f} | {e['final']['max_speed']:.3f} |")
    return lines


def write_report(out: Path, runs: dict, rows: list[dict], memory: dict, stages: dict, settings: dict,
                 structures: list[dict] | None = None, bridge: dict | None = None) -> list[str]:
    out.mkdir(parents=True, exist_ok=True)
    files = _plots(out, runs, rows, read_scene("reference"))
    with open(out / "results.csv", "w", newline="") as f:
        fields = sorted({k for r in rows for k in r})
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(rows)
        for label, run in runs.items():
            for engine in ("verletpp", "pymunk"):
                for k, ms in enumerate(run[engine]["frame_ms"]):
                    writer.writerow({"engine": engine, "n": 360, "dim": 2, "threads": 0, "median_ms": ms,
                                     "p95_ms": "", "contacts": f"reference frame {k}: {label}"})
    files.append("results.csv")
    lines = ["# verletpp benchmark report", "", f"Machine: {_machine()}", "",
             f"Settings: {json.dumps(settings)}", "",
             "## Reference scene (360 spheres, 56 joints, 6 boxes, 600 frames at 60 Hz)", "",
             "verletpp at its defaults (8 substeps, 4 iterations) against pymunk at its defaults and at 4 substeps "
             "(its setting closest to verletpp's quality). Frame times exclude warm-up frames; quality metrics are "
             "computed the same way for both engines after every frame (overlap and penetration as a fraction of the "
             "smaller radius; strain in percent of rest length).", ""]
    lines += _quality_table(runs)
    lines += ["", "verletpp time per stage on the reference frame (ms, summed over substeps, mean of the timed frames):", "",
              "| stage | ms |", "|---|---|"]
    lines += [f"| {k} | {v:.4f} |" for k, v in stages.items()]
    lines += ["", "## Scaling: pile(n), mixed radii (±20%), friction 0.5, restitution 0.1", "",
              "| engine | dim | n | threads | median ms/frame | ns per particle-substep | M particle-substeps/s | speed-up vs 1 thread |",
              "|---|---|---|---|---|---|---|---|"]
    one = {(r["engine"], r["dim"], r["n"]): r["median_ms"] for r in rows if r["threads"] == 1}
    for r in rows:
        base = one.get((r["engine"], r["dim"], r["n"]))
        up = f"{base / r['median_ms']:.2f}x" if base and r["engine"] == "verletpp" else ""
        lines.append(f"| {r['engine']} | {r['dim']} | {r['n']} | {r['threads']} | {r['median_ms']:.3f} | "
                     f"{r['ns_per_particle_substep']:.2f} | {r['m_particle_substeps_per_s']:.1f} | {up} |")
    if structures:
        lines += ["", f"## Structure scenes ({settings['structure_frames']} frames each, default settings of each scene)", "",
                  "| scene | particles | constraints | median ms/frame | constraints ms | broken | peak link strain | "
                  "worst area/volume error | max speed at the end |", "|---|---|---|---|---|---|---|---|---|"]
        lines += [f"| {r['scene']} | {r['particles']} | {r['constraints']} | {r['median_ms']:.3f} | "
                  f"{r['stage_solve_constraints_ms']:.3f} | {r['broken']} | {r['peak_strain_pct']:.2f}% | "
                  f"{r['worst_volume_error_pct']:.2f}% | {r['max_speed_end']:.3f} m/s |" for r in structures]
    if bridge:
        lines += ["", "## Bridge scene side by side (a 2%-breakable truss, a 5 kg and a 400 kg ball)", "",
                  "verletpp at the scene's settings (16 substeps, 12 iterations); the same joints break at 2% strain "
                  "in pymunk (checked after every step).", ""]
        lines += _quality_table(bridge)
        lines += ["", "| run | verletpp links broken | pymunk links broken |", "|---|---|---|"]
        lines += [f"| {label} | {r['verletpp']['broken_constraints']} | {r['pymunk']['broken_constraints']} |"
                  for label, r in bridge.items()]
    if memory:
        lines += ["", "## Memory", "", "| scene | bytes per particle, resident (RSS growth) | live (after malloc_trim) |",
                  "|---|---|---|"]
        lines += [f"| {k} | {v[0]:.0f} | {v[1]:.0f} |" for k, v in memory.items()]
    lines += ["", "Plots: " + ", ".join(f"[{f}]({f})" for f in files if f.endswith(".png")), ""]
    (out / "report.md").write_text("\n".join(lines))
    files.insert(0, "report.md")
    return files


def run(quick: bool = False, out: str | os.PathLike = "bench/out") -> Path:
    """Runs the whole benchmark and writes the report into `out`; returns the report path."""
    out = Path(out)
    if quick:
        settings = dict(ref_frames=120, warmup=10, repetitions=1, sizes=[1_000, 10_000], dims=[2, 3], threads=[1, 2],
                        scale_warmup=5, scale_frames=5, pymunk_sizes=[1_000], memory=[], structure_frames=60)
    else:
        settings = dict(ref_frames=600, warmup=30, repetitions=3, sizes=[1_000, 10_000, 100_000, 1_000_000], dims=[2, 3],
                        threads=[1, 2], scale_warmup=20, scale_frames=10, pymunk_sizes=[1_000, 10_000],
                        memory=[(1_000_000, 2)], structure_frames=600)
    print("reference scene, side by side ...", flush=True)
    runs = reference_comparison(settings["ref_frames"], settings["warmup"], settings["repetitions"])
    for label, r in runs.items():
        print(f"  {label}: verletpp {r['verletpp']['median_ms']:.3f} ms, pymunk {r['pymunk']['median_ms']:.3f} ms, "
              f"ratio {r['ratio']:.1f}x", flush=True)
    world = read_scene("reference").build()
    _, stages = _time_frames(world, 1 / 60, 100, 200)
    print("scaling ...", flush=True)
    rows = scaling(settings["sizes"], settings["dims"], settings["threads"], settings["scale_warmup"],
                   settings["scale_frames"])
    rows += pymunk_scaling(settings["pymunk_sizes"], settings["scale_warmup"], settings["scale_frames"])
    print("structure scenes ...", flush=True)
    structures = structure_scenes(settings["structure_frames"])
    print("bridge scene, side by side ...", flush=True)
    bridge = bridge_comparison(settings["structure_frames"], settings["warmup"])
    for label, r in bridge.items():
        print(f"  {label}: verletpp {r['verletpp']['median_ms']:.3f} ms ({r['verletpp']['broken_constraints']} broke), "
              f"pymunk {r['pymunk']['median_ms']:.3f} ms ({r['pymunk']['broken_constraints']} broke)", flush=True)
    memory = {}
    for n, dim in settings["memory"]:
        memory[f"pile({n}, {dim}D)"] = memory_per_particle(n, dim)
        resident, live = memory[f"pile({n}, {dim}D)"]
        print(f"  memory pile({n}, {dim}D): {resident:.0f} bytes/particle resident, {live:.0f} live", flush=True)
    files = write_report(out, runs, rows, memory, stages, settings, structures, bridge)
    print(f"wrote {', '.join(str(out / f) for f in files)}")
    return out / "report.md"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="verletpp bench", description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a smoke run that finishes in under a minute")
    parser.add_argument("--out", default="bench/out", help="folder for report.md, results.csv and plots")
    args = parser.parse_args(argv)
    run(args.quick, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
