"""Structures built from particles and constraints: ropes, chains, bridges, cloth.

Each builder adds to an existing :class:`~verletpp.World` through the bulk C++ adds and
returns the ids it made. Joined neighbours do not collide with each other by default
(``collide_neighbours=False``), so links do not fight their own joints.
"""

from __future__ import annotations

import numpy as np

from .world import World


def _line(start, end, count: int) -> np.ndarray:
    t = np.linspace(0.0, 1.0, count)[:, None]
    return (1 - t) * np.asarray(start, np.float64) + t * np.asarray(end, np.float64)


def _add_group(world: World, name: str | None, ids: np.ndarray) -> None:
    if name:
        world.groups[name] = np.concatenate([world.groups.get(name, np.zeros(0, np.int64)), ids])


def rope(world: World, start, end, segments: int, radius: float, *, mass: float | None = None,
         pinned: tuple[bool, bool] = (True, False), slack: float = 0.0, rigid: bool = False,
         compliance: float = 0.0, break_strain: float | None = None, material=None,
         collide_neighbours: bool = False, group: str | None = "rope") -> dict:
    """A rope of `segments` links from `start` to `end`.

    Ropes are tethers: each link resists stretching only (never longer than its length) and
    goes slack when pushed together. ``rigid=True`` makes a chain instead (links keep their
    length both ways). ``slack`` > 0 makes each link that fraction longer than the spacing.
    Returns ``{"particles": ids, "constraints": ids}``.
    """
    if segments < 1:
        raise ValueError(f"segments must be >= 1, got {segments}")
    points = _line(start, end, segments + 1)
    kinematic = np.zeros(segments + 1, bool)
    kinematic[0], kinematic[-1] = bool(pinned[0]), bool(pinned[1])
    ids = world.add_particles(points, radius=radius, mass=mass, kinematic=kinematic, material=material)
    spacing = np.linalg.norm(points[1] - points[0])
    links = world.add_distance_constraints(np.column_stack([ids[:-1], ids[1:]]), rest_length=spacing * (1 + slack),
                                           compliance=compliance, break_strain=break_strain, rope=not rigid,
                                           collide=collide_neighbours)
    _add_group(world, group, ids)
    return {"particles": ids, "constraints": links}


def chain(world: World, start, end, links: int, radius: float, **options) -> dict:
    """A chain: a rope whose links keep their length both ways (see :func:`rope`)."""
    options.setdefault("group", "chain")
    return rope(world, start, end, links, radius, rigid=True, **options)


def bridge(world: World, anchor_a, anchor_b, planks: int, *, radius: float = 0.15, sag: float = 0.0,
           break_strain: float = 0.02, mass: float | None = None, material=None, group: str | None = "bridge") -> dict:
    """The seed's bridge: a deck of `planks` particles between two fixed anchors.

    Consecutive deck particles and the anchors are joined by rigid distance constraints that
    break past `break_strain` (2% by default); a second row of diagonal braces underneath
    (one particle per plank, half a spacing lower) makes it a truss.
    """
    if planks < 1:
        raise ValueError(f"planks must be >= 1, got {planks}")
    a, b = np.asarray(anchor_a, np.float64), np.asarray(anchor_b, np.float64)
    deck = _line(a, b, planks + 2)
    spacing = np.linalg.norm(deck[1] - deck[0])
    kinematic = np.zeros(planks + 2, bool)
    kinematic[[0, -1]] = True
    down = np.zeros_like(a)
    down[1] = -0.5 * spacing
    deck[1:-1] += down * sag
    deck_ids = world.add_particles(deck, radius=radius, mass=mass, kinematic=kinematic, material=material)
    under = 0.5 * (deck[:-1] + deck[1:]) + down
    under_ids = world.add_particles(under, radius=radius, mass=mass, material=material)
    pairs = [np.column_stack([deck_ids[:-1], deck_ids[1:]]),            # deck
             np.column_stack([deck_ids[:-1], under_ids]),                # braces
             np.column_stack([deck_ids[1:], under_ids]),
             np.column_stack([under_ids[:-1], under_ids[1:]])]          # bottom chord
    pairs = np.concatenate(pairs)
    ids = world.add_distance_constraints(pairs, break_strain=break_strain, collide=False)
    _add_group(world, group, np.concatenate([deck_ids, under_ids]))
    return {"particles": np.concatenate([deck_ids, under_ids]), "deck": deck_ids, "constraints": ids}


def cloth(world: World, origin, size, resolution, *, radius: float | None = None, mass: float | None = None,
          pinned=("top_left", "top_right"), compliance: float = 0.0, bending_compliance: float = 1e-3,
          material=None, group: str | None = "cloth") -> dict:
    """A cloth sheet (3D) or net (2D world: a vertical sheet in the x-y plane) of resolution (nx, ny).

    Structural constraints join grid neighbours, shear constraints the diagonals, bending
    constraints every second particle (compliant, so it folds). Named corners
    (``top_left``, ``top_right``, ``bottom_left``, ``bottom_right``) are pinned as kinematic.
    The sheet spans +x by size[0] and -y (2D) or +z (3D) by size[1] from `origin`.
    """
    nx, ny = (int(r) for r in resolution)
    if nx < 2 or ny < 2:
        raise ValueError(f"resolution must be at least (2, 2), got {resolution}")
    width, height = (float(s) for s in size)
    origin = np.asarray(origin, np.float64)
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy")
    i, j = i.ravel(), j.ravel()
    points = np.repeat(origin[None], nx * ny, axis=0)
    points[:, 0] += i * width / (nx - 1)
    if world.dim == 2:
        points[:, 1] -= j * height / (ny - 1)
    else:
        points[:, 2] += j * height / (ny - 1)
    spacing = min(width / (nx - 1), height / (ny - 1))
    corners = {"top_left": 0, "top_right": nx - 1, "bottom_left": (ny - 1) * nx, "bottom_right": ny * nx - 1}
    kinematic = np.zeros(nx * ny, bool)
    for name in pinned or ():
        kinematic[corners[name]] = True
    ids = world.add_particles(points, radius=radius or 0.3 * spacing, mass=mass, kinematic=kinematic,
                              material=material)
    grid = ids.reshape(ny, nx)
    structural = np.concatenate([np.column_stack([grid[:, :-1].ravel(), grid[:, 1:].ravel()]),
                                 np.column_stack([grid[:-1, :].ravel(), grid[1:, :].ravel()])])
    shear = np.concatenate([np.column_stack([grid[:-1, :-1].ravel(), grid[1:, 1:].ravel()]),
                            np.column_stack([grid[:-1, 1:].ravel(), grid[1:, :-1].ravel()])])
    bending = np.concatenate([np.column_stack([grid[:, :-2].ravel(), grid[:, 2:].ravel()]),
                              np.column_stack([grid[:-2, :].ravel(), grid[2:, :].ravel()])])
    made = {
        "structural": world.add_distance_constraints(structural, compliance=compliance, collide=False),
        "shear": world.add_distance_constraints(shear, compliance=compliance, collide=False),
        "bending": world.add_distance_constraints(bending, compliance=bending_compliance, collide=False),
    }
    _add_group(world, group, ids)
    return {"particles": ids, "grid": grid, **made}


net = cloth
