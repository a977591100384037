"""The ``verletpp`` command line."""

from __future__ import annotations

import argparse
import sys

import numpy as np


def _demo(args: argparse.Namespace) -> int:
    from .world import World

    world = World(dim=2)
    material = world.add_material(friction=0.5, restitution=0.1)
    rng = np.random.default_rng(0)
    n = 2000
    positions = np.column_stack([rng.uniform(-9, 9, n), rng.uniform(2, 40, n)])
    world.add_particles(positions, radius=rng.uniform(0.1, 0.2, n), material=material)
    world.add_box((0, -0.5), (10, 0.5), material=material)
    world.add_box((-10.5, 25), (0.5, 25), material=material)
    world.add_box((10.5, 25), (0.5, 25), material=material)
    world.step(1 / 60, frames=args.frames)
    stats = world.stats
    print(f"{n} particles, {args.frames} frames: {stats['contacts']} contacts in the last substep, "
          f"{stats['time_ms']['total']:.2f} ms for the last frame")
    print(f"mean height {world.positions[:, 1].mean():.3f} m, max speed {np.linalg.norm(world.velocities, axis=1).max():.3f} m/s")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="verletpp", description="verletpp particle engine")
    commands = parser.add_subparsers(dest="command", required=True)
    demo = commands.add_parser("demo", help="run the demo scene")
    demo.add_argument("--frames", type=int, default=300)
    demo.set_defaults(run=_demo)
    args = parser.parse_args(argv)
    return args.run(args)


if __name__ == "__main__":
    sys.exit(main())
