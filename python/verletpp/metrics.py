"""Quality metrics of a particle state, the same code for any engine.

:func:`quality` measures a state given as plain arrays (how the pymunk twin reports itself);
:func:`world_quality` measures a :class:`~verletpp.World`. :class:`History` keeps every
frame's metrics of a run and gives its final and peak values, so the command line, the
side-by-side runner and the benchmark all report the same numbers.

Definitions (y is up, as in every packaged scene):

- overlap: max over particle pairs that collide (not both kinematic, not excluded from colliding,
  as joined neighbours often are) of (r_a + r_b - d) / min(r_a, r_b), >= 0.
- penetration: max over non-kinematic particles of (r - sdf) / r, sdf the signed distance to
  the nearest collider; 0 when none touches, > 1 when the centre is inside.
- strain: max over distance constraints of |d - L| / L, in percent. A rope resists stretching
  only, so only its stretch counts; long-range attachments are solver helpers and are skipped.
- kinetic energy: 0.5 sum m |v|^2, and max speed: max |v|, over non-kinematic particles.
- container: the scene's bounded colliders (all but half-planes) hold the particles when one
  of them is a floor: a box whose bottom lies in the lowest 10% of the bounding box of all
  bounded colliders and that spans at least :data:`FLOOR_SPAN` (90%) of that box's width along
  every horizontal axis. Obstacles alone (a sphere, a ramp, a half-plane) make no container.
- escaped: particles whose centre lies more than :data:`ESCAPE_MARGIN` outside the container's
  bounding box below or to the sides (the top is open: what flies up falls back), or whose
  position is not finite. ``None`` when there is no container.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Mapping, Sequence

import numpy as np
import numpy.typing as npt

if TYPE_CHECKING:
    from .world import World

Floats = npt.NDArray[np.float64]
Ints = npt.NDArray[np.int64]
Collider = Mapping[str, Any]

__all__ = ["ENGINE_SHAPES", "ESCAPE_MARGIN", "FLOOR_SPAN", "PEAK_METRICS", "History", "close_pairs", "collider_bounds",
           "collider_sdf", "engine_sdf", "in_engine", "shape_points",
           "container_bounds", "escaped", "judged_particles", "link_strains", "motion", "outside", "penetration", "quality",
           "volume_error", "volume_error_pct", "world_quality"]

UP = 1                 # the vertical axis
ESCAPE_MARGIN = 1.0    # m outside the container before a particle counts as escaped
FLOOR_SPAN = 0.9       # fraction of the container's width a floor must span
PEAK_METRICS = ("max_overlap", "max_penetration", "max_strain_pct")


# ------------------------------------------------------------------------------ colliders
def collider_sdf(points: npt.ArrayLike, collider: Collider) -> Floats:
    """Signed distance (negative inside) of each point to one collider dict (2D or 3D).

    Accepts scene colliders and ``World.colliders`` entries alike: box, oriented_box
    (rotation: rows of a matrix whose columns are the box axes), sphere, capsule, half_plane
    here in float64; sampled fields and compositions by the engine (:func:`engine_sdf`).
    """
    p = np.asarray(points, np.float64)
    p = p.reshape(-1, p.shape[-1])
    kind = collider["type"]
    if kind in ENGINE_SHAPES:
        return engine_sdf(p, collider)
    if kind in ("box", "oriented_box"):
        local = p - np.asarray(collider["center"], np.float64)
        if kind == "oriented_box":
            local = local @ np.asarray(collider["rotation"], np.float64)   # R^T (p - c), row-wise
        q = np.abs(local) - np.asarray(collider["half_extents"], np.float64)
        outside: Floats = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        inside: Floats = np.minimum(q.max(axis=1), 0.0)
        return outside + inside
    if kind == "sphere":
        centre: Floats = np.linalg.norm(p - np.asarray(collider["center"], np.float64), axis=1)
        return centre - float(collider["radius"])
    if kind == "capsule":
        a = np.asarray(collider["start"], np.float64)
        axis = np.asarray(collider["end"], np.float64) - a
        length2 = float(axis @ axis)
        t = np.clip((p - a) @ axis / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(p))
        segment: Floats = np.linalg.norm(p - a - t[:, None] * axis, axis=1)
        return segment - float(collider["radius"])
    if kind == "half_plane":
        n = np.asarray(collider["normal"], np.float64)
        height: Floats = (p - np.asarray(collider["point"], np.float64)) @ (n / np.linalg.norm(n))
        return height
    raise ValueError(f"unknown collider type {kind!r}")


#: Collider types whose distances only the engine computes (one home for the field code).
ENGINE_SHAPES = ("sampled", "union", "intersection", "subtraction", "smooth_union")


def _dimension(collider: Collider) -> int:
    if "operands" in collider:
        return _dimension(collider["operands"][0])
    return len(next(collider[k] for k in ("center", "point", "start", "origin") if k in collider))


_ENGINE_WORLDS: dict[int, tuple[Collider, World, int]] = {}   # by id(collider), which the entry keeps alive


def in_engine(collider: Collider) -> tuple[World, int]:
    """An empty world holding only `collider` (a dict or a scene file's entry), and its index;
    the last few are kept, as metrics ask for the same collider every frame."""
    from . import geometry
    from .world import World

    cached = _ENGINE_WORLDS.get(id(collider))
    if cached is not None and cached[0] is collider:
        return cached[1], cached[2]
    world = World(dim=_dimension(collider))
    shape = geometry.from_document({k: v for k, v in collider.items() if k not in ("name", "material")})
    index = world.add_collider(shape)
    if len(_ENGINE_WORLDS) >= 8:
        _ENGINE_WORLDS.pop(next(iter(_ENGINE_WORLDS)))
    _ENGINE_WORLDS[id(collider)] = (collider, world, index)
    return world, index


def engine_sdf(points: npt.ArrayLike, collider: Collider) -> Floats:
    """Signed distances to any collider, computed by the engine."""
    p = np.asarray(points, np.float64)
    world, index = in_engine(collider)
    return np.asarray(world.collider_distance(p.reshape(-1, p.shape[-1]), index), np.float64)


def collider_bounds(collider: Collider) -> tuple[Floats, Floats]:
    """(lower, upper) corners of a collider's bounding box; infinite for a half-plane."""
    kind = collider["type"]
    if kind in ENGINE_SHAPES:
        world, index = in_engine(collider)
        lo, hi = world.collider_bounds(index)
        return lo.astype(np.float64), hi.astype(np.float64)
    if kind in ("box", "oriented_box"):
        c = np.asarray(collider["center"], np.float64)
        h = np.asarray(collider["half_extents"], np.float64)
        if kind == "oriented_box":
            h = np.abs(np.asarray(collider["rotation"], np.float64)) @ h
        return c - h, c + h
    if kind == "sphere":
        c = np.asarray(collider["center"], np.float64)
        return c - float(collider["radius"]), c + float(collider["radius"])
    if kind == "capsule":
        a, b = np.asarray(collider["start"], np.float64), np.asarray(collider["end"], np.float64)
        r = float(collider["radius"])
        return np.minimum(a, b) - r, np.maximum(a, b) + r
    if kind == "half_plane":
        d = len(collider["point"])
        return np.full(d, -np.inf), np.full(d, np.inf)
    raise ValueError(f"unknown collider type {kind!r}")


def container_bounds(colliders: Sequence[Collider]) -> tuple[Floats, Floats] | None:
    """(lower, upper) corners of the container the colliders make, or None (see the module docstring)."""
    bounded = [c for c in colliders if c["type"] != "half_plane"]
    if not bounded:
        return None
    bounds = [collider_bounds(c) for c in bounded]
    low = np.min([lo for lo, _ in bounds], axis=0)
    high = np.max([hi for _, hi in bounds], axis=0)
    extent = high - low
    across = np.arange(len(low)) != UP
    for c, (lo, hi) in zip(bounded, bounds):
        at_bottom = lo[UP] <= low[UP] + 0.1 * extent[UP]
        spans = np.all((hi - lo)[across] >= FLOOR_SPAN * extent[across])
        if c["type"] in ("box", "oriented_box") and at_bottom and spans:
            return low, high
    return None


def escaped(positions: npt.ArrayLike, colliders: Sequence[Collider], margin: float = ESCAPE_MARGIN) -> int | None:
    """How many particles left the colliders' container, or None where there is none."""
    return outside(positions, container_bounds(colliders), margin)


def outside(positions: npt.ArrayLike, region: tuple[Floats, Floats] | None, margin: float = ESCAPE_MARGIN) -> int | None:
    """How many positions lie outside `region` (container_bounds' corners, the top open), or None without one."""
    if region is None:
        return None
    x = np.asarray(positions)
    low, high = region[0] - margin, region[1] + margin   # new arrays: the region is not changed
    high[UP] = np.inf                                     # the open top
    if len(x) == 0:
        return 0
    # Everything inside (the usual case) needs no row-wise pass: each column's extremes do
    # (NaN carries through min and max, and fails the comparisons; +inf fails the last).
    def column_inside(k: int) -> bool:
        top = x[:, k].max()
        return bool(low[k] <= x[:, k].min() and top <= high[k] and top < np.inf)

    if all(column_inside(k) for k in range(x.shape[1])):
        return 0
    inside = np.all((x >= low) & (x <= high) & np.isfinite(x), axis=1)
    return int(len(x) - np.count_nonzero(inside))


# ------------------------------------------------------------------------------ particles
def close_pairs(points: npt.ArrayLike, cutoff: float) -> tuple[Ints, Ints]:
    """Index arrays (i, j), i != j, each unordered pair once, of points closer than `cutoff` or nearly so.

    A uniform grid of cells at least `cutoff` wide, sorted with numpy: every pair within
    `cutoff` lies in the same or adjacent cells. Candidates are returned (the caller checks the
    distance); expected cost O(N) for bounded density, any dimension.
    """
    x = np.asarray(points, np.float64)
    n, dim = x.shape
    empty = np.zeros(0, np.int64)
    if n < 2 or not cutoff > 0:
        return empty, empty
    low = x.min(axis=0)
    extent = float((x.max(axis=0) - low).max())
    cell_size = max(float(cutoff), extent / 2.0 ** (60 // dim - 2))   # keep the linear keys in int64
    cell = np.floor((x - low) / cell_size).astype(np.int64) + 1       # 1 .. ; a spare cell on each side
    shape = cell.max(axis=0) + 2
    strides = np.ones(dim, np.int64)
    for k in range(dim - 2, -1, -1):
        strides[k] = strides[k + 1] * shape[k + 1]
    key = cell @ strides
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    rank = np.empty(n, np.int64)
    rank[order] = np.arange(n)
    offsets = np.array(np.meshgrid(*[[-1, 0, 1]] * dim, indexing="ij")).reshape(dim, -1).T @ strides
    ii, jj = [], []
    for offset in offsets[offsets >= 0]:     # the forward half of the neighbourhood, and the own cell
        target = key + offset
        start = np.searchsorted(sorted_key, target, "left")
        stop = np.searchsorted(sorted_key, target, "right")
        if offset == 0:
            start = np.maximum(start, rank + 1)   # later members of the own cell only
        count = np.maximum(stop - start, 0)
        total = int(count.sum())
        if total == 0:
            continue
        first = np.cumsum(count) - count
        slot = np.arange(total) - np.repeat(first, count) + np.repeat(start, count)
        ii.append(np.repeat(np.arange(n), count))
        jj.append(order[slot])
    if not ii:
        return empty, empty
    return np.concatenate(ii), np.concatenate(jj)


def _pair_keys(i: Ints, j: Ints, n: int) -> Ints:
    keys: Ints = np.minimum(i, j) * n + np.maximum(i, j)
    return keys


def _max_overlap(x: Floats, r: Floats, kinematic: npt.NDArray[np.bool_], finite: npt.NDArray[np.bool_],
                 excluded: Ints) -> float:
    ok = np.flatnonzero(finite)
    if len(ok) < 2:
        return 0.0
    i, j = close_pairs(x[ok], 2.0 * float(r[ok].max()))
    i, j = ok[i], ok[j]
    judged = ~(kinematic[i] & kinematic[j])
    if len(excluded):
        judged &= ~np.isin(_pair_keys(i, j, len(x)), _pair_keys(excluded[:, 0], excluded[:, 1], len(x)))
    i, j = i[judged], j[judged]
    if not len(i):
        return 0.0
    d = np.linalg.norm(x[i] - x[j], axis=1)
    return max(0.0, float(((r[i] + r[j] - d) / np.minimum(r[i], r[j])).max()))


def penetration(radii: npt.ArrayLike, distances: npt.ArrayLike) -> float:
    """Deepest penetration, max((r - sdf) / r, 0), of particles of `radii` at signed
    `distances` from the colliders: whoever computes the distances (numpy here, the engine
    for a recorded world) reports it by this one definition."""
    r, sdf = np.asarray(radii), np.asarray(distances)   # in their own precision (float32 from the engine)
    if not len(r):
        return 0.0
    return max(0.0, float(((r - sdf) / r).max()))


def judged_particles(positions: npt.ArrayLike, kinematic: npt.ArrayLike) -> npt.NDArray[np.bool_]:
    """The particles penetration is judged over: not kinematic, at a finite position."""
    judged: npt.NDArray[np.bool_] = ~np.asarray(kinematic, bool) & np.all(np.isfinite(positions), axis=1)
    return judged


def shape_points(points: npt.ArrayLike, pose: Mapping[str, Any] | None) -> Floats:
    """World points in the frame of a collider's shape as it was added, for its pose
    (``World.collider_motion``: the shape's ``pivot`` placed at ``position`` and turned by
    ``rotation``); None: the shape is where it was added."""
    x = np.asarray(points, np.float64)
    if pose is None:
        return x
    rotation = np.asarray(pose["rotation"], np.float64)
    if np.array_equal(rotation, np.eye(len(rotation))) and np.array_equal(pose["position"], pose["pivot"]):
        return x   # where it was added: the points as they are, not rounded through a shift and back
    # x = R (p - pivot) + position, so p = R^T (x - position) + pivot, row-wise.
    moved: Floats = (x - np.asarray(pose["position"], np.float64)) @ rotation + np.asarray(pose["pivot"], np.float64)
    return moved


def _max_penetration(x: Floats, r: Floats, judged: npt.NDArray[np.bool_], colliders: Sequence[Collider],
                     poses: Sequence[Mapping[str, Any] | None] | None) -> float:
    if not colliders or not np.any(judged):
        return 0.0
    posed = poses if poses is not None else [None] * len(colliders)
    sdf = np.min([collider_sdf(shape_points(x[judged], pose), c) for c, pose in zip(colliders, posed, strict=True)], axis=0)
    return penetration(r[judged], sdf)


def link_strains(positions: npt.ArrayLike, pairs: npt.ArrayLike, rest_length: npt.ArrayLike) -> Floats:
    """(M,) signed strain (d - L) / L of each pair of rows at rest length L (inf / NaN where L is 0)."""
    x, p = np.asarray(positions, np.float64), np.asarray(pairs, np.int64).reshape(-1, 2)
    rest = np.asarray(rest_length, np.float64)
    d = np.linalg.norm(x[p[:, 0]] - x[p[:, 1]], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        strain: Floats = (d - rest) / rest
    return strain


def _max_strain_pct(x: Floats, pairs: Ints, rest: Floats, rope: npt.NDArray[np.bool_]) -> float:
    positive = rest > 0
    if not np.any(positive):
        return 0.0
    stretch = link_strains(x, pairs[positive], rest[positive])
    strain = np.where(rope[positive], np.maximum(stretch, 0.0), np.abs(stretch)) * 100.0
    return float(np.nan_to_num(strain, nan=np.inf).max())


# --------------------------------------------------------------------------------- states
def motion(velocities: npt.ArrayLike, masses: npt.ArrayLike, kinematic: npt.ArrayLike) -> tuple[float, float]:
    """(kinetic energy in J, largest speed in m/s) of the non-kinematic particles: how far a
    state is from rest, cheap enough to take every frame of a large pile."""
    free = ~np.asarray(kinematic, bool)
    speed = np.linalg.norm(np.asarray(velocities, np.float64)[free], axis=1)
    energy = 0.5 * np.sum(np.asarray(masses, np.float64)[free] * speed ** 2)
    return float(energy), float(speed.max()) if len(speed) else 0.0


def quality(positions: npt.ArrayLike, velocities: npt.ArrayLike, radii: npt.ArrayLike, masses: npt.ArrayLike,
            kinematic: npt.ArrayLike, pairs: npt.ArrayLike, rest_length: npt.ArrayLike,
            colliders: Sequence[Collider], rope: npt.ArrayLike | None = None,
            excluded: npt.ArrayLike | None = None,
            collider_poses: Sequence[Mapping[str, Any] | None] | None = None) -> dict[str, Any]:
    """Quality metrics of one state, from arrays (see the module docstring for the definitions).

    Args:
        positions, velocities: (N, dim); radii, masses: (N,) (masses of kinematic rows unused);
        kinematic: (N,) bools; pairs: (M, 2) row indices of distance constraints;
        rest_length: (M,); colliders: collider dicts (scene or ``World.colliders`` form);
        rope: (M,) bools, constraints that resist stretching only (default: none);
        excluded: (K, 2) row indices of pairs that never collide (default: none);
        collider_poses: each collider's pose (``World.collider_motion``), or None where it
        is where it was added (default: all are). Penetration is judged at the poses; the
        container that ``escaped`` counts against is the colliders as added.

    Returns ``max_overlap``, ``max_penetration`` (fractions of a radius), ``max_strain_pct``,
    ``escaped`` (int, or None without a container), ``mean_height_free`` (mean y of the
    non-kinematic particles), ``kinetic_energy`` (J) and ``max_speed`` (m/s).
    """
    x = np.asarray(positions, np.float64)
    v = np.asarray(velocities, np.float64)
    r = np.asarray(radii, np.float64)
    m = np.asarray(masses, np.float64)
    kin = np.asarray(kinematic, bool)
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    rest = np.asarray(rest_length, np.float64)
    rope = np.zeros(len(pairs), bool) if rope is None else np.asarray(rope, bool)
    excluded = np.zeros((0, 2), np.int64) if excluded is None else np.asarray(excluded, np.int64).reshape(-1, 2)
    free = ~kin
    finite = np.all(np.isfinite(x), axis=1)
    kinetic_energy, max_speed = motion(v, m, kin)
    return {
        "max_overlap": _max_overlap(x, r, kin, finite, excluded),
        "max_penetration": _max_penetration(x, r, judged_particles(x, kin), colliders, collider_poses),
        "max_strain_pct": _max_strain_pct(x, pairs, rest, rope),
        "escaped": escaped(x, colliders),
        "mean_height_free": float(x[free, UP].mean()) if np.any(free) else float("nan"),
        "kinetic_energy": kinetic_energy,
        "max_speed": max_speed,
    }


def world_quality(world: World) -> dict[str, Any]:
    """:func:`quality` of a verletpp World as it is now (its distance constraints; penetration
    judged where its colliders are now, escapes against them as added; long-range attachments
    are a store of their own)."""
    c = world.distance_constraints
    colliders = world.colliders
    poses = [world.collider_motion(k) for k in range(len(colliders))]
    return quality(world.positions, world.velocities, world.radii, world.masses, world.kinematic,
                   _rows(world, c["pairs"]), c["rest_length"], colliders, rope=c["rope"],
                   excluded=_rows(world, world.excluded_pairs), collider_poses=poses)


def _rows(world: World, id_pairs: Ints) -> Ints:
    rows: Ints = world.rows(id_pairs.reshape(-1)).reshape(-1, 2) if len(id_pairs) else np.zeros((0, 2), np.int64)
    return rows


def volume_error(world: World) -> float | None:
    """Largest |V / V_target - 1| over the volume constraints (V_target: rest volume times
    pressure); None without volume constraints."""
    v = world.volume_constraints
    target = v["rest_volume"] * v["pressure"]
    if not len(target):
        return None
    return float(np.abs(world.enclosed_volumes() / target - 1.0).max())


def volume_error_pct(world: World) -> float | None:
    """:func:`volume_error` in percent."""
    error = volume_error(world)
    return None if error is None else 100.0 * error


class History:
    """Every frame's metrics of one run; its final values, and the peaks of :data:`PEAK_METRICS`."""

    def __init__(self) -> None:
        self.series: dict[str, list[Any]] = {}

    def add(self, metrics: Mapping[str, Any]) -> None:
        for name, value in metrics.items():
            self.series.setdefault(name, []).append(value)

    @property
    def final(self) -> dict[str, Any]:
        return {name: values[-1] for name, values in self.series.items()}

    def peak(self, name: str) -> Any:
        """The largest value of metric `name` over the run; None where it does not apply."""
        values = [v for v in self.series.get(name, []) if v is not None]
        return max(values) if values else None

    @property
    def peaks(self) -> dict[str, Any]:
        return {name: self.peak(name) for name in PEAK_METRICS}
