"""The packaged scenes: files in ``verletpp/scenes/`` (the reference scene) and generators
(piles, structures, levels), each a :class:`~verletpp.scenes.Scene`. :func:`list_scenes`
names them all; :func:`verletpp.read_scene` accepts any of the names."""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path
from typing import Callable

import numpy as np

from . import geometry
from .scenes import Scene, add_collider_document, read_scene, scene_from_world
from .world import World

PACKAGE_DIR = Path(__file__).parent / "scenes"


def packaged_path(name: str) -> Path | None:
    """The packaged file a bare name means (``"reference"``), or None."""
    if os.sep in name or name.endswith(".json") or not (PACKAGE_DIR / f"{name}.json").exists():
        return None
    return PACKAGE_DIR / f"{name}.json"


def _container(dim: int, half_width: float, height: float, wall: float = 0.5) -> list:
    """A floor at y = 0 and walls around [-half_width, half_width]^(dim-1), `height` tall."""
    def box(center, half):
        return {"type": "box", "center": [float(c) for c in center], "half_extents": [float(h) for h in half],
                "material": "default"}
    if dim == 2:
        return [box((0, -wall), (half_width + 2 * wall, wall)),
                box((-half_width - wall, height / 2), (wall, height / 2)),
                box((half_width + wall, height / 2), (wall, height / 2))]
    span = half_width + 2 * wall
    return [box((0, -wall, 0), (span, wall, span)),
            box((-half_width - wall, height / 2, 0), (wall, height / 2, span)),
            box((half_width + wall, height / 2, 0), (wall, height / 2, span)),
            box((0, height / 2, -half_width - wall), (span, height / 2, wall)),
            box((0, height / 2, half_width + wall), (span, height / 2, wall))]


def pile(n: int, dim: int = 2, radius: float = 0.1, radius_spread: float = 0.0, friction: float = 0.5,
         restitution: float = 0.1, seed: int = 0) -> Scene:
    """`n` spheres poured into an open box: a jittered lattice above the floor that falls and settles.

    ``radius_spread`` > 0 gives radii uniform in radius * [1 - spread/2, 1 + spread/2]. The box is
    as wide as the lattice, so the settled pile is about as deep as it is wide.
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    rng = np.random.default_rng(seed)
    r_max = radius * (1 + radius_spread / 2)
    spacing = 2.05 * r_max
    across = max(1, int(math.ceil(n ** (1 / dim))))
    layers = int(math.ceil(n / across ** (dim - 1)))
    index = np.arange(n)
    if dim == 2:
        cells = np.column_stack([index % across, index // across])
    else:
        cells = np.column_stack([index % across, index // (across * across), (index // across) % across])
    positions = (cells + 0.5) * spacing
    positions[:, 0] -= across * spacing / 2
    if dim == 3:
        positions[:, 2] -= across * spacing / 2
    positions[:, 1] += spacing
    positions += rng.uniform(-0.02, 0.02, positions.shape) * spacing
    radii = radius * (1 + radius_spread * (rng.random(n) - 0.5)) if radius_spread else np.full(n, radius)
    half_width = across * spacing / 2 + spacing
    height = (layers + 2) * spacing * 1.2
    return Scene(name=f"pile{n}_{dim}d", about=f"{n} spheres poured into a box ({dim}D)", dim=dim,
                 gravity=(0.0, -9.81, 0.0)[:dim], frames=600, materials={"default": (friction, restitution)},
                 positions=positions, radius=radii, group="pile", colliders=_container(dim, half_width, height))


def reference_3d(seed: int = 0) -> Scene:
    """The reference scene in 3D: same particles, chains and boxes, given depth.

    Free spheres get a random z in [-1.5, 1.5]; chains hang in the z = 0 plane; boxes get a
    half-depth of 2.5 and the container gets front and back walls.
    """
    base = read_scene("reference")
    rng = np.random.default_rng(seed)
    z = np.where(base.group == "free", rng.uniform(-1.5, 1.5, base.particle_count), 0.0)
    colliders = []
    for c in base.colliders:
        colliders.append({**c, "center": c["center"] + [0.0], "half_extents": c["half_extents"] + [2.5]})
    for side in (-1, 1):
        colliders.append({"type": "box", "name": "front" if side < 0 else "back", "center": [0.0, 10.0, side * 3.0],
                          "half_extents": [12.0, 10.0, 0.5], "material": "default"})
    return dataclasses.replace(base, name="reference3d", about="The reference scene extruded to 3D.", dim=3,
                               gravity=(0.0, -9.81, 0.0), positions=np.column_stack([base.positions, z]),
                               velocity=None, colliders=colliders)


def _structure_scene(name: str, about: str, dim: int, build: Callable[[World, dict], None], frames: int = 600,
                     **settings) -> Scene:
    """A scene made with the builders: `build(world, materials)` fills a fresh world."""
    world = World(dim=dim, **settings)
    materials = {"default": world.add_material(0.5, 0.0), "bouncy": world.add_material(0.3, 0.5)}
    build(world, materials)
    world.scene = Scene(name=name, dim=dim, gravity=tuple(world.settings["gravity"]), frames=frames,
                        about=about, materials={k: world.materials[v] for k, v in materials.items()})
    return scene_from_world(world, name)        # takes name, timing, materials and about from world.scene


def bridge_scene() -> Scene:
    """A truss over a gap that holds a light ball and breaks under a heavy one."""
    from . import builders

    def build(world: World, m: dict) -> None:
        world.add_box((-7, 2), (2, 2), material=m["default"])          # the two ledges
        world.add_box((7, 2), (2, 2), material=m["default"])
        world.add_box((0, -0.5), (12, 0.5), material=m["default"])     # the valley floor
        builders.bridge(world, (-5, 4.2), (5, 4.2), 24, material=m["default"])
        load = world.add_particles([[-1.5, 5.0], [1.5, 9.0]], radius=[0.35, 0.5], mass=[5.0, 400.0],
                                            material=m["default"])
        world.groups["load"] = load

    return _structure_scene("bridge", "A truss bridge whose members break past 1.8 kN: it holds a 5 kg ball, "
                            "a 400 kg one breaks it.", 2, build)


def cloth_scene() -> Scene:
    """A 3D cloth pinned at two corners, swinging down onto a sphere, with balls dropped in."""
    from . import builders

    def build(world: World, m: dict) -> None:
        world.add_box((0, -0.5, 0), (6, 0.5, 6), material=m["default"])
        world.add_sphere((0.2, 1.2, 1.5), 1.0, material=m["default"])
        builders.cloth(world, (-2, 4, -0.5), (4, 4), (28, 28), pinned=("top_left", "top_right"),
                       bending_compliance=1e-3, material=m["default"])
        world.groups["balls"] = world.add_particles([[-1, 7, 1.5], [1, 8, 2.5]], radius=0.15, mass=0.05,
                                                  material=m["bouncy"])

    return _structure_scene("cloth", "A 28x28 cloth pinned at two corners drapes over a sphere; two balls fall in.",
                            3, build, iterations=8)


def blobs_scene() -> Scene:
    """Soft blobs (area-preserving rings) of several pressures piling up in a box with a ramp."""
    from . import builders

    def build(world: World, m: dict) -> None:
        for c in _container(2, 4.0, 6.0):
            add_collider_document(world, c, m["default"])
        world.add_oriented_box((-1.5, 2.0), (2.0, 0.15), angle=-0.35, material=m["default"])
        rng = np.random.default_rng(4)
        for k in range(6):
            center = (-2.5 + 1.0 * k, 4.0 + 1.3 * k)
            builders.soft_blob(world, center, float(rng.uniform(0.35, 0.6)), 24, pressure=1.0 + 0.1 * (k % 3),
                               material=m["bouncy"], group=f"blob{k}")

    return _structure_scene("blobs", "Six soft blobs (springs + area constraint) slide down a ramp into a box.", 2, build)


def tanks_scene() -> Scene:
    """Sphere-composite rigid bodies (shape matching): two tanks, a stack of crates, a ramp."""
    from . import builders

    def build(world: World, m: dict) -> None:
        world.add_box((0, -0.5), (14, 0.5), material=m["default"])
        world.add_oriented_box((6, 0.6), (3, 0.2), angle=0.25, material=m["default"])
        builders.tank(world, (-6, 0.3), material=m["default"], group="tank_a")
        builders.tank(world, (5, 3.0), material=m["default"], group="tank_b")       # lands on the ramp
        for k in range(3):                                                            # a stack of crates
            builders.box_of_spheres(world, (-1 + 0.1 * k, 0.55 + 1.1 * k), (1.0, 1.0), 0.1,
                                    material=m["default"], group=f"crate{k}")
        builders.box_of_spheres(world, (-3.2, 3), (1.0, 1.0), 0.1, angle=0.9, material=m["default"], group="tipping")

    return _structure_scene("tanks", "Rigid bodies made of spheres: tanks on flat ground and a ramp, a stack of crates, "
                            "a crate landing on its corner.",
                            2, build)


def level_image(width: int = 320, height: int = 200) -> np.ndarray:
    """The `level` scene's picture: rows from the top, True solid. Walls, a bumpy floor, two
    sloping ledges that pass the pour to each other, and a bowl on a pillar."""
    y, x = np.mgrid[height - 1:-1:-1, 0:width].astype(np.float64)   # y up, as the world is
    u = x / width
    solid = (x < 6) | (x >= width - 6)                                          # walls
    solid |= y < 14 + 5 * np.sin(u * 9 * math.pi) + 3 * np.sin(u * 23 * math.pi)   # the floor
    solid |= (np.abs(y - (150 - 0.6 * (x - 6))) < 4) & (x < 0.6 * width)        # upper ledge, down to the right
    solid |= (np.abs(y - (80 + 0.5 * (x - width))) < 4) & (x > 0.45 * width)    # lower ledge, down to the left
    bowl = np.hypot(x - 0.5 * width, y - 112)
    solid |= (bowl < 22) & (bowl > 17) & (y < 112)                              # a bowl ...
    solid |= (np.abs(x - 0.5 * width) < 3) & (y < 95) & (y > 75)                # ... on a pillar
    return solid


def level_scene(n: int = 1500, seed: int = 0) -> Scene:
    """`n` spheres poured into a level drawn as an image (a sampled collider, 2D)."""
    cell = 0.05
    image = level_image()
    height, width = image.shape
    origin = [-width * cell / 2, 0.0]
    rng = np.random.default_rng(seed)
    rows = ["".join("#" if v else "." for v in row) for row in image]
    collider = {"type": "sampled", "name": "level", "origin": origin, "cell_size": cell, "image": rows,
                "material": "default"}
    # A lattice over the left half, from the top down, clear of the level's solid.
    from .metrics import in_engine

    spacing = 0.2
    across = int(0.5 * width * cell / spacing)
    index = np.arange(across * int(height * cell / spacing))
    lattice = np.column_stack([origin[0] + 0.6 + (index % across + 0.5) * spacing,
                               height * cell - 0.4 - (index // across) * spacing])
    lattice += rng.uniform(-0.03, 0.03, lattice.shape)
    engine, at = in_engine(collider)
    positions = lattice[engine.collider_distance(lattice, at) > 0.15][:n]
    radii = rng.uniform(0.06, 0.09, len(positions))
    return Scene(name="level", about=f"{len(positions)} spheres poured into a level drawn as an image (a sampled SDF "
                 "collider).",
                 dim=2, gravity=(0.0, -9.81), frames=600, materials={"default": (0.3, 0.0)}, positions=positions,
                 radius=radii, group="pour", colliders=[collider])


def drum_scene(n: int = 2000, seed: int = 0) -> Scene:
    """A rotating drum of grains (3D): a closed capsule shell turning about its axis (z) at
    0.5 turns a second, with six lifters along its wall, a third full of spheres."""
    radius, half_length, wall = 1.0, 0.35, 0.08
    lifters = []
    for k in range(6):
        a = k * math.pi / 3
        c, s_ = math.cos(a), math.sin(a)
        rotation = [[c, -s_, 0.0], [s_, c, 0.0], [0.0, 0.0, 1.0]]   # the lifter's x axis points inward
        centre = [(radius - 0.1) * c, (radius - 0.1) * s_, 0.0]
        lifters.append({"type": "oriented_box", "center": centre, "half_extents": [0.12, 0.025, half_length + 0.05],
                        "rotation": rotation})
    shell = {"type": "subtraction", "operands": [
        {"type": "capsule", "start": [0.0, 0.0, -half_length], "end": [0.0, 0.0, half_length], "radius": radius + wall},
        {"type": "capsule", "start": [0.0, 0.0, -half_length], "end": [0.0, 0.0, half_length], "radius": radius}]}
    drum = {"type": "union", "name": "drum", "operands": [shell, *lifters], "material": "default",
            "motion": {"angular_velocity": [0.0, 0.0, math.pi]}}
    rng = np.random.default_rng(seed)
    spacing = 0.1
    grid = np.stack(np.meshgrid(*(np.arange(-0.85, 0.86, spacing),) * 2, np.arange(-0.3, 0.31, spacing),
                                indexing="ij"), axis=-1).reshape(-1, 3)
    inside = grid[(np.hypot(grid[:, 0], grid[:, 1]) < 0.8)]
    inside = inside[np.argsort(inside[:, 1], kind="stable")][:n]   # the lowest first: a drum a third full
    positions = inside + rng.uniform(-0.005, 0.005, inside.shape)
    radii = rng.uniform(0.04, 0.048, len(positions))
    return Scene(name="drum", about=f"{len(positions)} grains in a drum turning at 0.5 turns a second (3D).", dim=3,
                 gravity=(0.0, -9.81, 0.0), frames=600, materials={"default": (0.6, 0.0)}, positions=positions,
                 radius=radii, group="grains", colliders=[drum])


def mesh_scene(n: int = 1500, seed: int = 0) -> Scene:
    """Spheres poured onto a torus given as a closed triangle mesh (a sampled collider of its
    signed distances, 3D), lying on a floor."""
    vertices, triangles = geometry.torus_mesh(1.0, 0.35, 48, 24, center=(0.0, 0.35, 0.0))
    torus = {**geometry.to_document(geometry.from_mesh(vertices, triangles, 0.04)), "name": "torus",
             "material": "default"}
    floor = {"type": "box", "name": "floor", "center": [0.0, -0.5, 0.0], "half_extents": [3.0, 0.5, 3.0],
             "material": "default"}
    rng = np.random.default_rng(seed)
    side = int(math.ceil(math.sqrt(n / 6)))
    index = np.arange(n)
    spacing = 0.13
    positions = np.column_stack([(index % side - side / 2) * spacing, 1.2 + (index // (side * side)) * spacing,
                                 ((index // side) % side - side / 2) * spacing])
    positions += rng.uniform(-0.01, 0.01, positions.shape)
    radii = rng.uniform(0.04, 0.055, n)
    return Scene(name="mesh", about=f"{n} spheres poured onto a torus mesh (a sampled SDF collider, 3D).", dim=3,
                 gravity=(0.0, -9.81, 0.0), frames=600, materials={"default": (0.4, 0.0)}, positions=positions,
                 radius=radii, group="pour", colliders=[floor, torus])


GENERATORS: dict[str, Callable[[], Scene]] = {
    "mesh": mesh_scene,
    "drum": drum_scene,
    "level": level_scene,
    "bridge": bridge_scene,
    "cloth": cloth_scene,
    "blobs": blobs_scene,
    "tanks": tanks_scene,
    "reference3d": reference_3d,
    "pile": lambda: pile(10_000, 2, radius_spread=0.4),
    "pile3d": lambda: pile(10_000, 3, radius_spread=0.4),
}


def list_scenes() -> list[str]:
    """Names accepted by :func:`load_scene` besides paths: packaged files and generators."""
    return sorted({p.stem for p in PACKAGE_DIR.glob("*.json")} | set(GENERATORS))
