"""The ``verletpp`` command line: demo, run, bench, scenes.

Errors (a missing or malformed scene, a bad option, an unwritable output) exit with code 2
and one line on stderr saying what was wrong.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np


class UsageError(Exception):
    """Bad command-line input: reported as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line instead of usage + message
        raise UsageError(f"{self.prog}: {message}")


def _writable(path: str | os.PathLike, what: str) -> Path:
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{what} {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise UsageError(f"{what} {path}: not writable")
    return path


def _read(scene_name: str):
    from .scenes import SceneError, read_scene

    try:
        return read_scene(scene_name)
    except SceneError as error:
        raise UsageError(str(error)) from None


class _Progress:
    """A progress bar on stderr, shown only once a run has lasted a second."""

    def __init__(self, total: int) -> None:
        self.total, self.start, self.shown = total, time.perf_counter(), False

    def update(self, done: int) -> None:
        elapsed = time.perf_counter() - self.start
        if elapsed < 1.0 and not self.shown:
            return
        self.shown = True
        width = 30
        filled = int(width * done / max(self.total, 1))
        rate = done / elapsed if elapsed > 0 else 0.0
        sys.stderr.write(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{self.total} frames {rate:6.0f} fps")
        sys.stderr.flush()

    def close(self) -> None:
        if self.shown:
            sys.stderr.write("\n")


def _simulate(world, frames: int, dt: float, record: str | None) -> dict:
    from .compare import world_quality as _metrics

    recorder = None
    if record:
        from .recording import Recorder

        recorder = Recorder(world, record, dt=dt)
        recorder(world)
    progress = _Progress(frames)
    peak = {"max_overlap": 0.0, "max_penetration": 0.0, "max_strain_pct": 0.0}
    times = []
    for frame in range(frames):
        start = time.perf_counter()
        world.step(dt)
        times.append(time.perf_counter() - start)
        if recorder is not None:
            recorder(world)
        if frame % 10 == 9 or frame == frames - 1:
            m = _metrics(world)
            for key in peak:
                peak[key] = max(peak[key], m[key])
        progress.update(frame + 1)
    progress.close()
    if recorder is not None:
        recorder.close()
    final = _metrics(world)
    return {"final": final, "peak": peak, "median_ms": 1e3 * float(np.median(times)) if times else 0.0,
            "total_s": float(sum(times))}


def _summary(title: str, world, result: dict) -> str:
    f, p = result["final"], result["peak"]
    rows = [("particles / constraints / colliders", f"{len(world)} / {sum(world.constraint_counts.values())} / {len(world.colliders)}"),
            ("median frame time", f"{result['median_ms']:.3f} ms"),
            ("simulated in", f"{result['total_s']:.2f} s"),
            ("max overlap (final / peak)", f"{100 * f['max_overlap']:.2f}% / {100 * p['max_overlap']:.2f}% of radius"),
            ("max collider penetration (final / peak)", f"{100 * f['max_penetration']:.2f}% / {100 * p['max_penetration']:.2f}% of radius"),
            ("max joint strain (final / peak)", f"{f['max_strain_pct']:.3f}% / {p['max_strain_pct']:.3f}%"),
            ("escaped the container", f"{f['escaped']}"),
            ("kinetic energy / max speed", f"{f['kinetic_energy']:.4f} J / {f['max_speed']:.3f} m/s")]
    width = max(len(k) for k, _ in rows)
    return "\n".join([title] + [f"  {k:<{width}}  {v}" for k, v in rows])


def _cmd_run(args) -> int:
    scene = _read(args.scene)
    if args.frames is not None and args.frames < 0:
        raise UsageError(f"--frames must be >= 0, got {args.frames}")
    if args.threads < 0:
        raise UsageError(f"--threads must be >= 0, got {args.threads}")
    record = str(_writable(args.record, "--record")) if args.record else None
    world = scene.build(threads=args.threads)
    frames = scene.frames if args.frames is None else args.frames
    result = _simulate(world, frames, scene.frame_dt, record)
    print(_summary(f"{scene.name}: {frames} frames at {1 / scene.frame_dt:.0f} Hz", world, result))
    if record:
        print(f"recording: {record}  (open it with: rerun {record})")
    return 0


def _cmd_demo(args) -> int:
    out = Path(args.out)
    if not out.is_dir():
        raise UsageError(f"--out {out}: folder does not exist")
    record = str(_writable(out / "reference.rrd", "recording"))
    scene = _read("reference")
    world = scene.build()
    result = _simulate(world, scene.frames, scene.frame_dt, record)
    print(_summary(f"verletpp, reference scene: {scene.frames} frames at 60 Hz (8 substeps, 4 iterations)", world, result))
    from .compare import run_side_by_side

    side = run_side_by_side(scene, frames=scene.frames, pymunk_substeps=1, pymunk_iterations=10, warmup=30)
    v, p = side["verletpp"], side["pymunk"]
    print("\nSide by side with pymunk at its defaults (one step a frame, 10 iterations):")
    print(f"  {'':<22}{'verletpp':>12}{'pymunk':>12}")
    print(f"  {'median frame (ms)':<22}{v['median_ms']:>12.3f}{p['median_ms']:>12.3f}")
    print(f"  {'peak overlap (%r)':<22}{100 * v['peak']['max_overlap']:>12.2f}{100 * p['peak']['max_overlap']:>12.2f}")
    print(f"  {'peak penetration (%r)':<22}{100 * v['peak']['max_penetration']:>12.2f}{100 * p['peak']['max_penetration']:>12.2f}")
    print(f"  {'peak strain (%)':<22}{v['peak']['max_strain_pct']:>12.2f}{p['peak']['max_strain_pct']:>12.2f}")
    print(f"  {'escaped':<22}{v['final']['escaped']:>12}{p['final']['escaped']:>12}")
    print(f"  verletpp is {side['ratio']:.1f}x faster per frame (median, same run)")
    print(f"\nrecording: {record}\nopen it with: rerun {record}")
    return 0


def _cmd_bench(args) -> int:
    from .bench import run

    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UsageError(f"--out {out}: {error.strerror}") from None
    _writable(out / "report.md", "--out")
    run(args.quick, out)
    return 0


def _cmd_scenes(args) -> int:
    from .scenes import list_scenes, read_scene

    for name in list_scenes():
        s = read_scene(name)
        print(f"{name:<12} {s.dim}D  {s.particle_count:>6} particles {s.constraint_count:>5} constraints "
              f"{len(s.colliders):>3} colliders  {s.about}")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = _Parser(prog="verletpp", description="verletpp: a fast, stable Verlet particle engine")
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    demo = commands.add_parser("demo", help="run the reference scene, record it, compare with pymunk")
    demo.add_argument("--out", default=".", help="folder for reference.rrd (default: here)")
    demo.set_defaults(run=_cmd_demo)
    run = commands.add_parser("run", help="run a scene file or a packaged scene")
    run.add_argument("scene", help="a scene file or a packaged name (see: verletpp scenes)")
    run.add_argument("--frames", type=int, default=None, help="frames to run (default: the scene's)")
    run.add_argument("--record", default=None, metavar="OUT.rrd", help="write a rerun recording")
    run.add_argument("--threads", type=int, default=0, help="OpenMP threads (0 = all)")
    run.set_defaults(run=_cmd_run)
    bench = commands.add_parser("bench", help="the benchmark report against pymunk")
    bench.add_argument("--quick", action="store_true", help="smoke run, under a minute")
    bench.add_argument("--out", default="bench/out", help="report folder")
    bench.set_defaults(run=_cmd_bench)
    scenes = commands.add_parser("scenes", help="list the packaged scenes")
    scenes.set_defaults(run=_cmd_scenes)
    try:
        args = parser.parse_args(argv)
        return args.run(args)
    except UsageError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
