"""The ``verletpp`` command line: demo, run, bench, scenes.

Errors (a missing or malformed scene, a bad option, an unwritable output) exit with code 2
and one line on stderr saying what was wrong. A missing optional package (rerun-sdk, pymunk,
matplotlib) costs only the part that needs it, said in one line on stderr.
"""

from __future__ import annotations

import argparse
import importlib
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .metrics import History, volume_error_pct, world_quality

_PIP_NAMES = {"rerun": "rerun-sdk"}


class UsageError(Exception):
    """Bad command-line input: reported as one line, exit code 2."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one line instead of usage + message
        raise UsageError(f"{self.prog}: {message}")


def available(module: str, otherwise: str) -> bool:
    """Whether optional `module` imports; if not, one line on stderr says what happens instead."""
    try:
        importlib.import_module(module)
    except ImportError:
        package = _PIP_NAMES.get(module, module)
        print(f"note: {package} is not installed (pip install {package}): {otherwise}", file=sys.stderr)
        return False
    return True


def _writable(path: str | os.PathLike, what: str) -> Path:
    path = Path(path)
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{what} {path}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise UsageError(f"{what} {path}: not writable")
    return path


def _max_scene_mb(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--max-scene-mb", type=float, default=None, metavar="MB",
                        help="read scene files up to this size (default: 128)")


def _read(scene_name: str, max_scene_mb: float | None = None):
    from .scenes import MAX_SCENE_BYTES, SceneError, read_scene

    if max_scene_mb is not None and not 0 < max_scene_mb < 2**40:
        raise UsageError(f"--max-scene-mb must be a positive size in MB, got {max_scene_mb}")
    try:
        return read_scene(scene_name, MAX_SCENE_BYTES if max_scene_mb is None else int(max_scene_mb * 2**20))
    except SceneError as error:
        raise UsageError(str(error)) from None


# ------------------------------------------------------------------------------ running
def _measure(world) -> dict:
    metrics = world_quality(world)
    metrics["volume_error_pct"] = volume_error_pct(world)
    return metrics


def _simulate(world, frames: int, dt: float, record: str | None) -> dict:
    """Runs `frames` frames, measuring after every one (as the side-by-side runner does)."""
    recorder = None
    if record:
        from .recording import Recorder

        recorder = Recorder(world, record, dt=dt)
        recorder(world)
    links = world.constraint_counts["distance"]
    history, times, broken = History(), [], 0
    # A bar only on a terminal, so logs stay clean; cleared at the end, before the summary.
    for _ in tqdm(range(frames), unit="frame", leave=False, disable=not sys.stderr.isatty()):
        start = time.perf_counter()
        world.step(dt)
        times.append(time.perf_counter() - start)
        broken += len(world.broken_constraints[0])
        if recorder is not None:
            recorder(world)
        history.add(_measure(world))
    if not frames:
        history.add(_measure(world))
    if recorder is not None:
        recorder.close()
    return {"history": history, "links": links, "broken": broken, "dim": world.dim,
            "median_ms": 1e3 * float(np.median(times)) if times else 0.0, "total_s": float(sum(times))}


# ------------------------------------------------------------------------------ printing
_FORMATS = {
    "max_overlap": lambda v: f"{100 * v:.2f}%",
    "max_penetration": lambda v: f"{100 * v:.2f}%",
    "max_strain_pct": lambda v: f"{v:.3f}%",
    "volume_error_pct": lambda v: f"{v:.3f}%",
    "escaped": str,
    "kinetic_energy": lambda v: f"{v:.4f} J",
    "max_speed": lambda v: f"{v:.3f} m/s",
}


def _final_peak(history: History, name: str) -> str:
    show = _FORMATS[name]
    return f"{show(history.final[name])} / {show(history.peak(name))}"


def _summary(title: str, world, result: dict) -> str:
    """The run's numbers, only those that apply to the scene."""
    h = result["history"]
    final = h.final
    rows = [("particles / constraints / colliders",
             f"{len(world)} / {sum(world.constraint_counts.values())} / {len(world.colliders)}"),
            ("median frame time", f"{result['median_ms']:.3f} ms"),
            ("simulated in", f"{result['total_s']:.2f} s"),
            ("max overlap (final / peak)", f"{_final_peak(h, 'max_overlap')} of radius")]
    if world.colliders:
        rows.append(("max collider penetration (final / peak)", f"{_final_peak(h, 'max_penetration')} of radius"))
    if result["links"]:
        rows.append(("max joint strain (final / peak)", _final_peak(h, "max_strain_pct")))
        rows.append(("links broken", f"{result['broken']} of {result['links']}"))
    if final["volume_error_pct"] is not None:
        rows.append((f"{'area' if result['dim'] == 2 else 'volume'} error (final / worst)",
                     _final_peak(h, "volume_error_pct")))
    if final["escaped"] is not None:
        rows.append(("escaped the container", _FORMATS["escaped"](final["escaped"])))
    rows.append(("kinetic energy / max speed",
                 f"{_FORMATS['kinetic_energy'](final['kinetic_energy'])} / {_FORMATS['max_speed'](final['max_speed'])}"))
    width = max(len(k) for k, _ in rows)
    return "\n".join([title] + [f"  {k:<{width}}  {v}" for k, v in rows])


def _side_by_side_table(side: dict) -> str:
    """Both engines' numbers, in the same formats as the summary."""
    v, p = side["verletpp"], side["pymunk"]
    rows = [("median frame", f"{v['median_ms']:.3f} ms", f"{p['median_ms']:.3f} ms")]
    rows += [(f"peak {label}", _FORMATS[name](v["peak"][name]), _FORMATS[name](p["peak"][name]))
             for label, name in (("overlap (of radius)", "max_overlap"), ("penetration (of radius)", "max_penetration"),
                                 ("joint strain", "max_strain_pct"))]
    rows.append(("links broken", str(v["broken_constraints"]), str(p["broken_constraints"])))
    rows += [(f"final {label}", _FORMATS[name](v["final"][name]), _FORMATS[name](p["final"][name]))
             for label, name in (("escaped", "escaped"), ("kinetic energy", "kinetic_energy"), ("max speed", "max_speed"))]
    width = max(len(k) for k, _, _ in rows)
    lines = [f"  {'':<{width}}  {'verletpp':>12}  {'pymunk':>12}"]
    lines += [f"  {k:<{width}}  {a:>12}  {b:>12}" for k, a, b in rows]
    return "\n".join(lines)


# ------------------------------------------------------------------------------ commands
def _cmd_run(args) -> int:
    scene = _read(args.scene, args.max_scene_mb)
    if args.frames is not None and args.frames < 0:
        raise UsageError(f"--frames must be >= 0, got {args.frames}")
    if args.threads < 0:
        raise UsageError(f"--threads must be >= 0, got {args.threads}")
    record = None
    if args.record:
        if Path(args.record).suffix.lower() != ".rrd":
            raise UsageError(f"--record {args.record}: a recording's name must end in .rrd")
        record = str(_writable(args.record, "--record"))
        if not available("rerun", "running without a recording"):
            record = None
    from .scenes import SceneError

    try:
        world = scene.build(threads=args.threads)
    except SceneError as error:
        raise UsageError(str(error)) from None
    frames = scene.frames if args.frames is None else args.frames
    result = _simulate(world, frames, scene.frame_dt, record)
    print(_summary(f"{scene.name}: {frames} frames at {1 / scene.frame_dt:.0f} Hz", world, result))
    if record:
        print(f"recording: {record}  (open it with: rerun {record})")
    return 0


def _cmd_demo(args) -> int:
    if args.realtime:
        return _realtime(args)
    out = Path(args.out)
    if not out.is_dir():
        raise UsageError(f"--out {out}: folder does not exist")
    record = str(_writable(out / "reference.rrd", "recording"))
    if not available("rerun", "running the demo without a recording"):
        record = None
    scene = _read("reference")
    world = scene.build()
    result = _simulate(world, scene.frames, scene.frame_dt, record)
    s = world.settings
    print(_summary(f"verletpp, reference scene: {scene.frames} frames at {1 / scene.frame_dt:.0f} Hz "
                   f"({s['substeps']} substeps, {s['iterations']} iterations)", world, result))
    if available("pymunk", "skipping the side-by-side comparison"):
        from .compare import run_side_by_side

        side = run_side_by_side(scene, frames=scene.frames, pymunk_substeps=1, pymunk_iterations=10, warmup=30)
        print(f"\nSide by side with pymunk at its defaults (one step a frame, 10 iterations), {side['frames']} frames:")
        print(_side_by_side_table(side))
        faster, ratio = ("verletpp", side["ratio"]) if side["ratio"] >= 1 else ("pymunk", 1 / side["ratio"])
        # The median frame hangs on when the pile falls asleep, which one run draws by chance
        # (frames 310-550): the mean weighs the whole run.
        by_mean = side["pymunk"]["mean_ms"] / side["verletpp"]["mean_ms"]
        print(f"  {faster} is {ratio:.1f}x faster per frame (median, same run); the mean frame, pymunk's over "
              f"verletpp's: {by_mean:.1f}x")
    if record:
        print(f"\nrecording: {record}\nopen it with: rerun {record}")
    return 0


def _realtime(args) -> int:
    if not available("matplotlib", "no realtime window"):
        return 2
    if not (args.seconds > 0 and np.isfinite(args.seconds)):
        raise UsageError(f"--seconds must be > 0, got {args.seconds}")
    from .realtime import run

    try:
        result = run(args.scene, args.seconds)
    except (OSError, ValueError) as error:
        raise UsageError(str(error)) from None
    alphas = result["alphas"]
    where = "in a window" if result["interactive"] else "offscreen (no display)"
    print(f"{args.scene}: drew {result['drawings']} times in {result['elapsed']:.1f} s "
          f"({result['drawings'] / result['elapsed']:.0f} per second) {where}; ran {result['frames']} physics "
          f"frames ({result['frames'] / result['elapsed']:.1f} per second, fixed dt); each drawing blended "
          f"alpha {_floor2(alphas.min())}-{_floor2(alphas.max())} of a frame past the last one" if len(alphas) else
          f"{args.scene}: nothing drawn")
    return 0


def _floor2(alpha: float) -> str:
    """alpha < 1 to two places, rounded down (0.996 is not a whole frame)."""
    return f"{math.floor(alpha * 100) / 100:.2f}"


def _cmd_bench(args) -> int:
    from .bench import run, soak

    if args.soak:
        result = soak(args.soak_scene, args.frames)
        healthy = result["non_finite"] == 0 and result["escaped"] == 0 and result["rss_growth_pct"] <= 1.0
        print("soak: healthy" if healthy else "soak: FAILED (non-finite positions, escapes or memory growth)")
        return 0 if healthy else 1

    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise UsageError(f"--out {out}: {error.strerror}") from None
    _writable(out / "report.md", "--out")
    run(args.quick, out)
    return 0


def _parameter(text: str) -> tuple[str, list]:
    """NAME=LOW:HIGH:COUNT (evenly spaced) or NAME=V1,V2,... (numbers)."""
    name, sep, values = text.partition("=")
    if not sep or not name or not values:
        raise UsageError(f"--param {text!r}: expected NAME=LOW:HIGH:COUNT or NAME=V1,V2,...")
    try:
        if ":" in values:
            low, high, count = values.split(":")
            numbers = [float(v) for v in np.linspace(float(low), float(high), int(count))]
        else:
            numbers = [int(v) if v.strip().lstrip("-").isdigit() else float(v) for v in values.split(",")]
    except ValueError:
        raise UsageError(f"--param {text!r}: expected NAME=LOW:HIGH:COUNT or NAME=V1,V2,... of numbers") from None
    if name in ("substeps", "iterations"):
        numbers = [int(round(v)) for v in numbers]
    return name, numbers


def _cmd_sweep(args) -> int:
    from .sweep import sweep, write_csv

    scene = _read(args.scene, args.max_scene_mb)
    params = dict(_parameter(p) for p in args.param)
    if not params:
        raise UsageError("sweep: give at least one --param NAME=...")
    out = _writable(args.out, "--out")
    try:
        rows = sweep(scene, params, frames=args.frames, metrics=args.metric or ("kinetic_energy", "max_speed", "max_overlap"),
                     backend=args.backend, chunk_size=args.chunk, address=args.address, progress=True)
    except ImportError as error:
        raise UsageError(str(error)) from None
    except ValueError as error:
        raise UsageError(f"sweep: {error}") from None
    write_csv(rows, out)
    print(f"{len(rows)} rows written to {out}")
    return 0


def _cmd_scenes(args) -> int:
    from .scene_library import list_scenes
    from .scenes import read_scene

    for name in list_scenes():
        s = read_scene(name)
        print(f"{name:<12} {s.dim}D  {s.particle_count:>6} particles {s.constraint_count:>5} constraints "
              f"{len(s.colliders):>3} colliders  {s.about}")
    return 0


def _parser() -> _Parser:
    from . import __version__

    parser = _Parser(prog="verletpp", description="verletpp: a fast, stable Verlet particle engine")
    parser.add_argument("--version", action="version", version=f"verletpp {__version__}")
    commands = parser.add_subparsers(dest="command", parser_class=_Parser, metavar="command")
    demo = commands.add_parser("demo", help="run the reference scene, record it, compare with pymunk")
    demo.add_argument("--out", default=".", help="folder for reference.rrd (default: here)")
    demo.add_argument("--realtime", action="store_true",
                      help="draw a scene live instead (World.advance + interpolated_positions; offscreen without a display)")
    demo.add_argument("--scene", default="reference", help="with --realtime: the scene (default: reference)")
    demo.add_argument("--seconds", type=float, default=10.0, help="with --realtime: how long (default: 10)")
    demo.set_defaults(run=_cmd_demo)
    run = commands.add_parser("run", help="run a scene file or a packaged scene")
    run.add_argument("scene", help="a scene file or a packaged name (see: verletpp scenes)")
    run.add_argument("--frames", type=int, default=None, help="frames to run (default: the scene's)")
    run.add_argument("--record", default=None, metavar="OUT.rrd", help="write a rerun recording")
    run.add_argument("--threads", type=int, default=0, help="OpenMP threads (0 = all)")
    _max_scene_mb(run)
    run.set_defaults(run=_cmd_run)
    bench = commands.add_parser("bench", help="the benchmark report against pymunk")
    bench.add_argument("--quick", action="store_true", help="smoke run of a few seconds")
    bench.add_argument("--out", default="bench/out", help="report folder")
    bench.add_argument("--soak", action="store_true", help="instead: a long run checked for NaN, escapes, energy, memory")
    bench.add_argument("--soak-scene", default="reference", help="the packaged scene to soak (default: reference)")
    bench.add_argument("--frames", type=int, default=100_000, help="frames to soak (default 100,000)")
    bench.set_defaults(run=_cmd_bench)
    sweep = commands.add_parser("sweep", help="run a scene over a grid of parameters, one table row per set")
    sweep.add_argument("scene", help="a scene file or a packaged name")
    sweep.add_argument("--param", action="append", default=[], metavar="NAME=LOW:HIGH:COUNT",
                       help="friction, restitution or a World setting; LOW:HIGH:COUNT or V1,V2,... (repeatable)")
    sweep.add_argument("--frames", type=int, default=None, help="frames per run (default: the scene's)")
    sweep.add_argument("--metric", action="append", default=[], help="a quality metric (repeatable; default: "
                       "kinetic_energy, max_speed, max_overlap)")
    sweep.add_argument("--backend", choices=("local", "ray", "dask"), default="local")
    sweep.add_argument("--address", default=None, help="Ray or Dask cluster address (default: start one here)")
    sweep.add_argument("--chunk", type=int, default=8, help="parameter sets per task")
    sweep.add_argument("--out", default="sweep.csv", help="the table, as CSV")
    _max_scene_mb(sweep)
    sweep.set_defaults(run=_cmd_sweep)
    scenes = commands.add_parser("scenes", help="list the packaged scenes")
    scenes.set_defaults(run=_cmd_scenes)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    try:
        args = parser.parse_args(argv)
        if args.command is None:            # a bare `verletpp`: what it can do
            parser.print_help(sys.stderr)
            return 2
        return args.run(args)
    except UsageError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
