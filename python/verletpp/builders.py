"""Structures built from particles and constraints: packed fills, ropes, chains, bridges,
cloth, soft blobs and rigid bodies made of spheres (tanks).

Each builder adds to an existing :class:`~verletpp.World` through the bulk C++ adds and
returns the ids it made (a dict of id arrays, typed per builder: :class:`RopeParts`, ...).
Joined neighbours do not collide with each other by default (``collide_neighbours=False``),
so links do not fight their own joints.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Sequence, TypedDict, Union

import numpy as np
import numpy.typing as npt

from ._validate import float_array, require
from .rotation import angle_matrix
from .world import IdArray, World

#: A fill region: ``(lo, hi)`` box corners, ``(center, radius)`` of a circle or sphere, or a
#: signed distance ``sdf(points) -> distances``, negative inside (Union: Python 3.9 runs this line).
Region = Union[tuple[npt.ArrayLike, npt.ArrayLike], Callable[[npt.NDArray[np.float64]], npt.ArrayLike]]


class RopeParts(TypedDict):
    """What :func:`rope` and :func:`chain` made (ids)."""
    particles: IdArray
    constraints: IdArray      # the links, from `start` to `end`
    bending: IdArray          # angle constraints (empty without bending_compliance)
    long_range: IdArray       # the attachments from the pinned ends


class TieParts(TypedDict):
    """What :func:`tie` made (ids)."""
    ties: IdArray             # one tether from the rope's free end to each load particle
    long_range: IdArray       # one attachment from the pinned end to each load particle


class BridgeParts(TypedDict):
    """What :func:`bridge` made (ids)."""
    particles: IdArray        # deck, then the row underneath
    deck: IdArray             # anchors included (the first and last)
    constraints: IdArray


class ClothParts(TypedDict):
    """What :func:`cloth` made (ids)."""
    particles: IdArray
    grid: IdArray             # (ny, nx) particle ids
    structural: IdArray
    shear: IdArray
    bending: IdArray


class BlobParts(TypedDict):
    """What :func:`soft_blob` made (ids)."""
    particles: IdArray
    springs: IdArray
    volume: int               # the volume constraint's id


class BodyParts(TypedDict):
    """What :func:`rigid_body`, :func:`box_of_spheres` and :func:`tank` made (ids)."""
    particles: IdArray
    shape: int                # the shape group's id


def _line(start: npt.ArrayLike, end: npt.ArrayLike, count: int) -> npt.NDArray[np.float64]:
    t = np.linspace(0.0, 1.0, count)[:, None]
    return (1 - t) * np.asarray(start, np.float64) + t * np.asarray(end, np.float64)


def _add_group(world: World, name: str | None, ids: IdArray) -> None:
    if name:
        world.groups[name] = np.concatenate([world.groups.get(name, np.zeros(0, np.int64)), ids])


def fill(world: World, region: Region, radius: float, *, bounds: tuple[npt.ArrayLike, npt.ArrayLike] | None = None,
         spacing: float | None = None, lattice: str = "hex", jitter: float = 0.0, seed: int | None = None,
         group: str | None = "fill", **particle_options: Any) -> IdArray:
    """Fills a region with particles of `radius` on a lattice, without overlaps; returns their ids.

    Args:
        region: ``(lo, hi)``, the corners of a box; ``(center, r)``, a circle (2D) or sphere
            (3D); or a callable ``sdf(points)`` giving the signed distance of each of the
            (K, dim) points to the region's boundary, negative inside, with `bounds`.
        bounds: ``(lo, hi)`` of a box around a callable region (only for those).
        spacing: distance between neighbouring centres, >= 2 radius. The default, 2.02
            radius, leaves a 1% gap: at exactly 2 radius float rounding makes some neighbours
            overlap by a hair.
        lattice: ``"hex"`` (hexagonal in 2D, face-centred cubic in 3D: the densest packings,
            neighbours in every direction at `spacing`) or ``"square"`` (square / cubic grid).
        jitter: 0 to 1: moves each particle off its site by up to this fraction of half the
            gap between neighbours (``spacing - 2 radius``), so they still never overlap.
        seed: seeds the jitter.
        group: the name in ``world.groups`` the ids are added to (None for none).
        particle_options: passed on to :meth:`World.add_particles` (``mass``, ``density``,
            ``kinematic``, ``material``, ``velocities``).

    Every particle lies wholly inside the region and at least `radius` away from every
    collider, so a box around a container's walls fills just its inside. Particles already
    in the world are not looked at.
    """
    dim = world.dim
    r = float(radius)
    require(math.isfinite(r) and r > 0, "radius", "be finite and > 0", r)
    step = 2.02 * r if spacing is None else float(spacing)
    require(math.isfinite(step) and step >= 2 * r, "spacing", f"be finite and >= 2 * radius ({2 * r})", step)
    if lattice not in ("hex", "square"):
        raise ValueError(f"lattice must be 'hex' or 'square', got {lattice!r}")
    shift = float(jitter)
    require(0.0 <= shift <= 1.0, "jitter", "be in [0, 1]", shift)
    shift *= 0.5 * (step - 2 * r)             # the longest move: two moved neighbours still do not overlap

    sdf: Callable[[npt.NDArray[np.float64]], npt.ArrayLike]
    if callable(region):
        if bounds is None:
            raise ValueError("a callable region needs bounds=(lo, hi), a box around it")
        sdf = region
        lo, hi = _box_corners(bounds, "bounds", dim)
    else:
        if bounds is not None:
            raise ValueError("bounds is only for a callable region: a box or sphere region is its own bounds")
        try:
            first, second = region
        except (TypeError, ValueError):
            raise ValueError(f"region must be (lo, hi), (center, radius) or a callable, got {region!r}") from None
        if np.ndim(second) == 0:              # (center, radius): a circle or sphere
            center = float_array(first, "region center", (dim,), dtype=np.float64)
            size = float(float_array(second, "region radius", (), dtype=np.float64))
            require(size > 0, "region radius", "be > 0", size)
            lo, hi = center - size, center + size
            sdf = lambda p: np.linalg.norm(p - center, axis=1) - size  # noqa: E731
        else:
            lo, hi = _box_corners((first, second), "region", dim)
            middle, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
            sdf = lambda p: np.max(np.abs(p - middle) - half, axis=1)  # noqa: E731

    # Sites at least `clear` inside the region and away from colliders; `slack` absorbs the
    # float32 rounding of positions and collider distances (a touch of 1e-4 radius at most).
    clear, slack = r + shift, 1e-4 * r
    sites = _lattice_sites(lo + clear, hi - clear, step, lattice, dim)
    inside = float_array(sdf(sites), "region(points)", (len(sites),), finite=False, dtype=np.float64)
    sites = sites[inside <= slack - clear]
    sites = sites[world.collider_distance(sites) >= clear - slack] if len(sites) else sites
    if shift > 0 and len(sites):
        move = np.random.default_rng(seed).uniform(-1.0, 1.0, sites.shape)
        move /= np.maximum(1.0, np.linalg.norm(move, axis=1, keepdims=True))   # into the unit ball
        sites += shift * move
    ids = world.add_particles(sites, radius=r, **particle_options)
    _add_group(world, group, ids)
    return ids


def _box_corners(corners: tuple[npt.ArrayLike, npt.ArrayLike], name: str,
                 dim: int) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    lo = float_array(corners[0], f"{name}[0]", (dim,), dtype=np.float64)
    hi = float_array(corners[1], f"{name}[1]", (dim,), dtype=np.float64)
    require(hi > lo, f"{name}[1]", f"be above {name}[0] on every axis", hi)
    return lo, hi


def _lattice_sites(lo: npt.NDArray[np.float64], hi: npt.NDArray[np.float64], spacing: float, lattice: str,
                   dim: int) -> npt.NDArray[np.float64]:
    """Lattice points from `lo` (one of them) up to `hi`, as repeated cells with a few sites each."""
    if np.any(hi < lo):
        return np.zeros((0, dim))
    if lattice == "square":
        cell, basis = np.full(dim, spacing), np.zeros((1, dim))
    elif dim == 2:      # hexagonal: a spacing x sqrt(3) spacing cell, its corner and its centre
        cell = np.array([spacing, math.sqrt(3.0) * spacing])
        basis = 0.5 * cell * np.array([[0.0, 0.0], [1.0, 1.0]])
    else:               # face-centred cubic: a cube of edge sqrt(2) spacing, a corner and three face centres
        cell = np.full(3, math.sqrt(2.0) * spacing)
        basis = 0.5 * cell * np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
    counts = np.floor((hi - lo) / cell).astype(np.int64) + 1
    corners = np.stack(np.meshgrid(*(np.arange(c) for c in counts), indexing="ij"), axis=-1).reshape(-1, dim)
    sites = ((lo + corners * cell)[:, None, :] + basis[None, :, :]).reshape(-1, dim)
    return sites[np.all(sites <= hi + 1e-9 * spacing, axis=1)]


def rope(world: World, start: npt.ArrayLike, end: npt.ArrayLike, segments: int, radius: float, *,
         mass: float | None = None, pinned: tuple[bool, bool] = (True, False), slack: float = 0.0,
         rigid: bool = False, compliance: float = 0.0, break_strain: float | None = None,
         bending_compliance: float | None = None, long_range: bool = True, material: int | None = None,
         collide_neighbours: bool = False, group: str | None = "rope") -> RopeParts:
    """A rope of `segments` links from `start` to `end`.

    Ropes are tethers: each link resists stretching only (never longer than its length) and
    goes slack when pushed together. ``rigid=True`` makes a chain instead (links keep their
    length both ways). ``slack`` > 0 makes each link that fraction longer than the spacing.
    ``bending_compliance`` (rad/(N m)) adds angle constraints that keep it straight, like a
    cable or a rod.

    ``long_range`` (default on) tethers every particle to each pinned end with the rope's
    length to there (long-range attachments, Kim et al. 2012), so that a heavy load cannot
    stretch the rope however few iterations run: at 4 iterations a 600:1 load stretches the
    links 0.7% instead of 15%. Each attachment knows the links it spans and goes when one of
    them goes (cut, or a particle removed), so a cut rope falls. Ropes that break
    (``break_strain``) or stretch (``compliance`` > 0) get none: the tethers would carry the
    load their links must feel. Returns ``{"particles": ids, "constraints": ids,
    "bending": ids, "long_range": ids}``.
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
    attachments: list[IdArray] = []
    if long_range and break_strain is None and compliance == 0.0 and segments >= 2:
        link = spacing * (1 + slack)
        for anchor, anchored in ((0, pinned[0]), (segments, pinned[1])):
            if not anchored:
                continue
            # Every particle two or more links away, except a pinned far end (both fixed).
            others = np.array([k for k in range(segments + 1)
                               if abs(k - anchor) >= 2 and not kinematic[k]])
            if len(others):
                # Links between the anchor and particle k: k.. below it, ..k-1 above it.
                spans = np.column_stack([np.minimum(others, anchor), np.maximum(others, anchor) - 1])
                attachments.append(world.add_long_range_attachments(
                    np.column_stack([np.full(len(others), ids[anchor]), ids[others]]),
                    rest_length=np.abs(others - anchor) * link, path=links[spans]))
    bending = np.zeros(0, np.int64)
    if bending_compliance is not None and segments >= 2:
        bending = world.add_angle_constraints(np.column_stack([ids[:-2], ids[1:-1], ids[2:]]),
                                              compliance=bending_compliance)
    _add_group(world, group, ids)
    return {"particles": ids, "constraints": links, "bending": bending,
            "long_range": np.concatenate(attachments) if attachments else np.zeros(0, np.int64)}


def cut(world: World, made: RopeParts, link: int) -> None:
    """Cuts link `link` (0 = the one at `start`) of a rope or chain made by :func:`rope`, and
    the bending constraints at its two ends (the engine drops the long-range attachments
    that spanned it)."""
    links = made["constraints"]
    if not 0 <= link < len(links):
        raise IndexError(f"link must be in [0, {len(links)}), got {link}")
    if int(links[link]) not in set(world.distance_constraints["ids"].tolist()):
        raise ValueError(f"link {link} is already cut or broken")
    world.remove_constraints("distance", [int(links[link])])
    angles = set(world.angle_constraints["ids"].tolist())
    bends = [int(b) for k, b in enumerate(made["bending"]) if k in (link - 1, link) and int(b) in angles]
    if bends:
        world.remove_constraints("angle", bends)


def tie(world: World, made: RopeParts, load: npt.ArrayLike) -> TieParts:
    """Ties particles (`load`, ids) to the free end of a rope made by :func:`rope` that is
    pinned at its other end, so that the rope carries them like its own particles.

    Each load particle gets a tether to the free end (rest: their distance now) and a
    long-range attachment from the pinned end (rest: the rope's length plus the tether's), so
    a load of any mass cannot stretch the rope or the tie however few iterations run. A tie
    made with :meth:`World.add_distance_constraints` alone is one more link that the light
    rope must carry through a few Gauss-Seidel passes: a 20 kg ball on a rope of 8 g links
    stretched it 22% (2D) and 580% (3D) at 4 iterations. The attachments span the rope's
    links and the tether, so cutting any of them (:func:`cut`) lets the load fall.
    """
    ends = world.rows(made["particles"][[0, -1]])
    pinned = world.kinematic[ends]
    if pinned[0] == pinned[1]:
        raise ValueError("tie needs a rope pinned at exactly one end (its other end carries the load)")
    free, anchor = (-1, 0) if pinned[0] else (0, -1)
    load = np.atleast_1d(np.asarray(load, np.int64))
    end_id = int(made["particles"][free])
    ties = world.add_distance_constraints(np.column_stack([np.full(len(load), end_id), load]), rope=True)
    c = world.distance_constraints
    rest = dict(zip(c["ids"].tolist(), c["rest_length"].tolist()))
    rope_length = sum(rest[int(k)] for k in made["constraints"])
    # An attachment depends on an id range: the rope's first link up to its tether (so also
    # on any distance constraint made in between).
    attachments = world.add_long_range_attachments(
        np.column_stack([np.full(len(load), int(made["particles"][anchor])), load]),
        rest_length=[rope_length + rest[int(t)] for t in ties],
        path=np.column_stack([np.full(len(load), int(made["constraints"][0])), ties]))
    return {"ties": ties, "long_range": attachments}


def chain(world: World, start: npt.ArrayLike, end: npt.ArrayLike, links: int, radius: float,
          **options: Any) -> RopeParts:
    """A chain: a rope whose links keep their length both ways (see :func:`rope`)."""
    options.setdefault("group", "chain")
    return rope(world, start, end, links, radius, rigid=True, **options)


def bridge(world: World, anchor_a: npt.ArrayLike, anchor_b: npt.ArrayLike, planks: int, *, radius: float = 0.15,
           sag: float = 0.0, break_force: float | None = None, break_strain: float | None = None,
           mass: float | None = None, material: int | None = None, group: str | None = "bridge") -> BridgeParts:
    """A truss bridge: a deck of `planks` particles between two fixed anchors.

    Consecutive deck particles and the anchors are joined by rigid distance constraints; a
    second row of diagonal braces underneath (one particle per plank, half a spacing lower)
    makes it a truss. Its members break by load, past `break_force` newtons (default 1800 N:
    with the default spheres a 24-plank bridge holds a 5 kg ball, whose largest member
    tension peaks at 0.7 / 1.1 / 1.7 kN at 8 x 4 / 16 x 4 / 16 x 12 substeps x iterations,
    and gives way under 400 kg, 2.2-3.0 kN), so it fails at its most loaded member first,
    and the same way at 8 and 16 substeps. ``break_strain`` instead (or as
    well, when both are given) breaks members by stretch, which for rigid members is the
    solver's residual: it depends on the substeps and iterations.
    """
    if break_force is None and break_strain is None:
        break_force = 1800.0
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
    pairs = np.concatenate([np.column_stack([deck_ids[:-1], deck_ids[1:]]),            # deck
                            np.column_stack([deck_ids[:-1], under_ids]),                # braces
                            np.column_stack([deck_ids[1:], under_ids]),
                            np.column_stack([under_ids[:-1], under_ids[1:]])])          # bottom chord
    ids = world.add_distance_constraints(pairs, break_strain=break_strain, break_force=break_force, collide=False)
    _add_group(world, group, np.concatenate([deck_ids, under_ids]))
    return {"particles": np.concatenate([deck_ids, under_ids]), "deck": deck_ids, "constraints": ids}


def cloth(world: World, origin: npt.ArrayLike, size: Sequence[float], resolution: Sequence[int], *,
          radius: float | None = None, mass: float | None = None,
          pinned: Sequence[str] | None = ("top_left", "top_right"), compliance: float = 0.0,
          bending_compliance: float = 1e-3, material: int | None = None, group: str | None = "cloth") -> ClothParts:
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
    i, j = (k.ravel() for k in np.meshgrid(np.arange(nx), np.arange(ny), indexing="xy"))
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
    made: ClothParts = {
        "particles": ids, "grid": grid,
        "structural": world.add_distance_constraints(structural, compliance=compliance, collide=False),
        "shear": world.add_distance_constraints(shear, compliance=compliance, collide=False),
        "bending": world.add_distance_constraints(bending, compliance=bending_compliance, collide=False),
    }
    _add_group(world, group, ids)
    return made


net = cloth


def _icosphere(subdivisions: int) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """Unit-sphere vertices and outward counter-clockwise triangles of a subdivided icosahedron."""
    t = (1 + 5 ** 0.5) / 2
    v = [(-1, t, 0), (1, t, 0), (-1, -t, 0), (1, -t, 0), (0, -1, t), (0, 1, t), (0, -1, -t), (0, 1, -t),
         (t, 0, -1), (t, 0, 1), (-t, 0, -1), (-t, 0, 1)]
    faces = [(0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4), (11, 10, 2),
             (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8), (3, 8, 9), (4, 9, 5),
             (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1)]
    vertices = [np.array(p, np.float64) / np.linalg.norm(p) for p in v]
    for _ in range(subdivisions):
        middle: dict[tuple[int, int], int] = {}

        def split(i: int, j: int) -> int:
            key = (min(i, j), max(i, j))
            if key not in middle:
                m = vertices[i] + vertices[j]
                vertices.append(m / np.linalg.norm(m))
                middle[key] = len(vertices) - 1
            return middle[key]

        finer = []
        for a, b, c in faces:
            ab, bc, ca = split(a, b), split(b, c), split(c, a)
            finer += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = finer
    return np.array(vertices), np.array(faces, np.int64)


def _edges(faces: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    """Unique undirected edges of a triangle mesh."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    return np.unique(np.sort(e, axis=1), axis=0)


def soft_blob(world: World, center: npt.ArrayLike, radius: float, n: int = 24, *,
              particle_radius: float | None = None, mass: float | None = None, compliance: float = 1e-4,
              damping: float = 10.0, pressure: float = 1.0, volume_compliance: float = 0.0,
              material: int | None = None, group: str | None = "blob") -> BlobParts:
    """A soft body: a closed skin of particles with springs along it and an area (2D) or
    volume (3D) constraint inside, so it squashes on impact and keeps its body.

    2D: a ring of `n` particles. 3D: a geodesic sphere with at least `n` vertices (12, 42,
    162, 642, ...). ``compliance`` (m/N) softens the skin springs, ``pressure`` > 1 inflates
    it, ``volume_compliance`` lets the volume give. Returns ``{"particles", "springs",
    "volume"}`` (the volume constraint's id).
    """
    center = np.asarray(center, np.float64)
    if world.dim == 2:
        if n < 3:
            raise ValueError(f"n must be >= 3 for a 2D blob, got {n}")
        angle = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
        points = center + radius * np.column_stack([np.cos(angle), np.sin(angle)])
        local_faces = np.column_stack([np.arange(n), (np.arange(n) + 1) % n])  # counter-clockwise ring
        edges = local_faces
    else:
        if n < 4:
            raise ValueError(f"n must be >= 4 for a 3D blob, got {n}")
        level = 0
        while 10 * 4 ** level + 2 < n:
            level += 1
        unit, local_faces = _icosphere(level)
        points = center + radius * unit
        edges = _edges(local_faces)
    spacing = float(np.min(np.linalg.norm(points[edges[:, 0]] - points[edges[:, 1]], axis=1)))
    ids = world.add_particles(points, radius=particle_radius or 0.5 * spacing, mass=mass, material=material)
    springs = world.add_distance_constraints(ids[edges], compliance=compliance, damping=damping, collide=False)
    volume = world.add_volume_constraint(ids[local_faces], pressure=pressure, compliance=volume_compliance)
    _add_group(world, group, ids)
    return {"particles": ids, "springs": springs, "volume": volume}


def rigid_body(world: World, sphere_centers: npt.ArrayLike, radii: float | npt.ArrayLike, *,
               mass: float | npt.ArrayLike | None = None, stiffness: float = 1.0, material: int | None = None,
               group: str | None = "body") -> BodyParts:
    """A rigid body made of spheres: one shape-matched group (see :meth:`World.add_shape_group`).

    It rotates, tips over and stacks through its spheres' contacts alone. ``mass`` is the
    mass of each sphere (default: from its area/volume at density 1). Spheres of the body
    that touch do not collide with each other. Returns ``{"particles": ids, "shape": id}``.
    """
    ids = world.add_particles(sphere_centers, radius=radii, mass=mass, material=material)
    shape = world.add_shape_group(ids, stiffness)
    _add_group(world, group, ids)
    return {"particles": ids, "shape": shape}


def box_of_spheres(world: World, center: npt.ArrayLike, size: Sequence[float], radius: float, *,
                   angle: float = 0.0, **options: Any) -> BodyParts:
    """A rigid box (2D rectangle, 3D cuboid) packed with spheres of `radius` on a square grid,
    turned by `angle` (radians, counter-clockwise about z). Options go to :func:`rigid_body`."""
    center = np.asarray(center, np.float64)
    counts = [max(1, int(round(float(s) / (2 * radius)))) for s in size]
    axes = [(np.arange(c) - (c - 1) / 2) * 2 * radius for c in counts]
    local = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, world.dim)
    turn = np.eye(world.dim)
    turn[:2, :2] = angle_matrix(angle)
    return rigid_body(world, local @ turn.T + center, radius, **options)


def tank(world: World, position: npt.ArrayLike, *, scale: float = 1.0, mass: float | None = None,
         material: int | None = None, group: str | None = "tank") -> BodyParts:
    """A toy tank: hull, turret and barrel of spheres as one rigid body, resting on `position`
    (the middle of its tracks). 2D in the x-y plane; in 3D it is two spheres deep along z."""
    r = 0.1 * scale
    hull = [(x, y) for x in np.arange(-7, 8) * 2 * r for y in (r, 3 * r)]
    turret = [(x, 5 * r) for x in np.arange(-3, 4) * 2 * r] + [(x, 7 * r) for x in np.arange(-2, 3) * 2 * r]
    barrel = [(6 * r + k * 2 * r, 7 * r) for k in range(1, 6)]
    outline = np.array(hull + turret + barrel)
    if world.dim == 3:
        outline = np.concatenate([np.column_stack([outline, np.full(len(outline), z)]) for z in (-r, r)])
    points = outline + np.asarray(position, np.float64)
    return rigid_body(world, points, r, mass=mass, material=material, group=group)
