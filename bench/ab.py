"""Two builds of verletpp side by side on the same cases: the A/B behind issue 10's tables.

    python bench/ab.py OLD_DIR NEW_DIR [--cases reference pile_pkg pile_100000_2d ...]
                       [--threads 1 2] [--repeats 3] [--in-process [--rounds 20] [--chunk 3]]

OLD_DIR and NEW_DIR each hold a `verletpp` package with its built `_core` module, for example
`pip install --no-deps --no-build-isolation --target OLD_DIR .` run in a worktree of the old
commit, or python/verletpp with build/dev's _core*.so copied into it. Each measurement runs
in its own process (`--case`), old and new taking turns, so that a machine whose speed drifts
tilts neither side. An editable install's import hook would shadow the directories, so each
child drops it. Cases:
  reference        the reference scene, sleep off, frames 100-400
  reference_rest   the reference scene as the demo runs it (sleep on), frames 360-600:
                   most of it asleep, a chain still swinging. One trajectory: a change of
                   bits changes how much of it sleeps, so read it for same-bits changes
  pile_pkg         the packaged pile (10k), sleep off, frames 300-360 (at rest)
  pile_pkg_sleep   the packaged pile, sleep on (its default), frames 300-420 (falling asleep)
  pile3d_pkg       the packaged 3D pile, sleep off, frames 300-330 (at rest)
  pour_on_sleep    the packaged pile asleep at frame 450 and 300 spheres (r 0.05) dropped on
                   it from 1-4 m above its top, frames 20-80 after (they land over frames
                   27-54, waking the islands they hit)
  pile_N_2d/_3d    scene_library.pile(N, dim, radius_spread=0.4, friction=0.5), sleep off,
                   frames 20-27 (the pour landing); pile_N_2d_sleep with sleep on, as
                   verletpp.bench.scaling builds it (the sleep bookkeeping runs every frame)
  scene_NAME       the packaged scene NAME (cloth, bridge, blobs, ...) at its defaults,
                   frames 60-180
Prints the median wall and CPU ms a frame of each side, and every wall time.

--in-process loads both builds into one process instead (as packages of their own) and
steps the two worlds in turns of --chunk frames, --rounds times: a machine whose speed swings
between processes (a shared VM) then tilts both sides alike. Prints each side's fastest and
median turn, and the median of the turns' old/new ratios.
"""

import argparse
import importlib
import importlib.util
import os
import statistics
import subprocess
import sys
import time
import warnings

import numpy as np

def make_world(case: str, threads: int, package: str = "verletpp"):
    """The case's world in `package` (a verletpp build), stepped to where it is timed, and
    how many frames to time."""
    pile = importlib.import_module(package + ".scene_library").pile
    read_scene = importlib.import_module(package + ".scenes").read_scene
    if case == "reference":
        world, warm, frames = read_scene("reference").build(threads=threads, sleep=False), 100, 300
    elif case == "reference_rest":
        world, warm, frames = read_scene("reference").build(threads=threads), 360, 240
    elif case == "pile_pkg":
        world, warm, frames = read_scene("pile").build(threads=threads, sleep=False), 300, 60
    elif case == "pile_pkg_sleep":
        world, warm, frames = read_scene("pile").build(threads=threads), 300, 120
    elif case == "pile3d_pkg":
        world, warm, frames = read_scene("pile3d").build(threads=threads, sleep=False), 300, 30
    elif case == "pour_on_sleep":
        world = read_scene("pile").build(threads=threads)
        world.step(1 / 60, 450)
        x = np.array(world.positions)  # a copy: a view would pin the arrays add_particles grows
        rng = np.random.default_rng(0)
        drops = np.column_stack([rng.uniform(x[:, 0].min() + 0.5, x[:, 0].max() - 0.5, 300),
                                 x[:, 1].max() + 1.0 + rng.uniform(0.0, 3.0, 300)])
        world.add_particles(drops, radius=0.05)
        # A few drops spawn overlapping (the solver parts them): the warning is not news here.
        warnings.filterwarnings("ignore", message=".*overlap by more than half")
        warm, frames = 20, 60
    elif case.startswith("pile_"):
        _, n, dim, *sleep = case.split("_")
        scene = pile(int(n), int(dim.rstrip("d")), radius_spread=0.4, friction=0.5)
        world, warm, frames = scene.build(threads=threads, sleep=sleep == ["sleep"]), 20, 8
    elif case.startswith("scene_"):
        world, warm, frames = read_scene(case[len("scene_"):]).build(threads=threads), 60, 120
    else:
        raise SystemExit(f"unknown case {case!r}")
    world.step(1 / 60, warm)
    return world, frames


def measure(case: str, threads: int) -> tuple[float, float]:
    """ms a frame (wall, CPU) of one case in this process's verletpp."""
    world, frames = make_world(case, threads)
    wall, cpu = time.perf_counter(), time.process_time()
    world.step(1 / 60, frames)
    return (time.perf_counter() - wall) * 1e3 / frames, (time.process_time() - cpu) * 1e3 / frames


def load_build(directory: str, package: str) -> None:
    """Imports the verletpp package in `directory` as `package`."""
    root = os.path.join(os.path.abspath(directory), "verletpp")
    spec = importlib.util.spec_from_file_location(package, os.path.join(root, "__init__.py"),
                                                  submodule_search_locations=[root])
    module = importlib.util.module_from_spec(spec)
    sys.modules[package] = module
    spec.loader.exec_module(module)
    core = importlib.import_module(package + "._core").__file__
    if not core.startswith(root):
        raise SystemExit(f"{directory}: loaded {core} instead")


def in_process(args, case: str, threads: int) -> str:
    worlds = {side: make_world(case, threads, package)[0] for side, package in (("old", "ab_old"), ("new", "ab_new"))}
    turns: dict[str, list[float]] = {"old": [], "new": []}
    for k in range(args.rounds):
        for side in ("old", "new") if k % 2 == 0 else ("new", "old"):
            start = time.perf_counter()
            worlds[side].step(1 / 60, args.chunk)
            turns[side].append((time.perf_counter() - start) * 1e3 / args.chunk)
    ratio = statistics.median(a / b for a, b in zip(turns["old"], turns["new"]))
    cells = ["%s fastest %.3f ms, median %.3f" % (side, min(t), statistics.median(t)) for side, t in turns.items()]
    return " | ".join(cells) + " | old/new %.3fx" % ratio


def run_child(directory: str, case: str, threads: int) -> tuple[float, float]:
    env = dict(os.environ, PYTHONPATH=os.path.abspath(directory))
    command = [sys.executable, os.path.abspath(__file__), "--case", case, "--threads", str(threads)]
    out = subprocess.run(command, env=env, check=True, capture_output=True, text=True).stdout
    wall, cpu, module = out.split()[-3:]
    if not module.startswith(os.path.abspath(directory)):
        raise SystemExit(f"{directory}: the child loaded {module} instead")
    return float(wall), float(cpu)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("old", nargs="?")
    parser.add_argument("new", nargs="?")
    parser.add_argument("--cases", nargs="+", default=["reference", "pile_pkg", "pile_10000_2d", "pile_100000_2d"])
    parser.add_argument("--threads", nargs="+", type=int, default=[1, 2])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--in-process", action="store_true", help="both builds in this process, in turns")
    parser.add_argument("--rounds", type=int, default=20, help="turns per side (--in-process)")
    parser.add_argument("--chunk", type=int, default=3, help="frames a turn (--in-process)")
    parser.add_argument("--case", help=argparse.SUPPRESS)  # a child's one measurement
    args = parser.parse_args()
    # An editable install's finder comes before PYTHONPATH and the loaded builds: drop it, so
    # that the directories decide.
    sys.meta_path[:] = [f for f in sys.meta_path if "editable" not in type(f).__module__.lower()]
    if args.case:
        import verletpp._core

        print("%.4f %.4f %s" % (*measure(args.case, args.threads[0]), verletpp._core.__file__))
        return 0
    if not (args.old and args.new):
        parser.error("OLD_DIR and NEW_DIR are required")
    policy = os.environ.get("OMP_WAIT_POLICY", "default")
    if args.in_process:
        load_build(args.old, "ab_old")
        load_build(args.new, "ab_new")
        for case in args.cases:
            for threads in args.threads:
                print(f"{case}, {threads} thread(s), OMP_WAIT_POLICY={policy}: " + in_process(args, case, threads),
                      flush=True)
        return 0
    for case in args.cases:
        for threads in args.threads:
            runs: dict[str, list[tuple[float, float]]] = {"old": [], "new": []}
            for _ in range(args.repeats):
                for side, directory in (("old", args.old), ("new", args.new)):
                    runs[side].append(run_child(directory, case, threads))
            cells = []
            for side, values in runs.items():
                walls = ", ".join("%.3f" % w for w, _ in values)
                cells.append("%s %.3f ms (CPU %.3f; runs %s)" % (side, statistics.median(w for w, _ in values),
                                                                statistics.median(c for _, c in values), walls))
            print(f"{case}, {threads} thread(s), OMP_WAIT_POLICY={policy}: " + " | ".join(cells), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
