"""Side-by-side runs of a scene in verletpp and in pymunk (Chipmunk2D), with shared quality metrics.

:func:`build_pymunk` turns a 2D :class:`~verletpp.scenes.Scene` into a ``pymunk.Space`` with the
same particles (masses, radii, pinned ends), distance constraints (``PinJoint``, or
``DampedSpring`` for compliant ones), static colliders and contact materials.
:func:`quality` measures a state from plain arrays, so both engines are judged by the same code.
:func:`run_side_by_side` steps both, times every frame and records the metrics after every frame.

pymunk is imported inside the functions that need it, so ``import verletpp`` stays light.

Differences that remain between the two models, by construction:

- pymunk circles rotate (friction gives them spin); verletpp particles carry no rotation.
- Chipmunk multiplies the two shapes' friction and elasticity; verletpp takes the geometric
  mean of the frictions and the larger restitution. Every shape gets the square root of its
  material's values, so a contact between two shapes of the same material matches exactly;
  contacts between different materials do not.
- Breakable constraints are checked after every pymunk substep (verletpp: after every substep's
  constraint solve).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

__all__ = ["PymunkScene", "build_pymunk", "quality", "collider_sdf", "collider_bounds", "run_side_by_side"]

_HALF_PLANE_EXTENT = 1.0e4   # half length and depth (m) of the slab that stands in for a half-plane


# ------------------------------------------------------------------------------- helpers
def scene_masses(scene) -> np.ndarray:
    """(N,) float64 masses as verletpp assigns them: ``scene.mass``, NaN -> density * area (or volume)."""
    mass = np.asarray(scene.mass, np.float64).copy()
    rule = np.isnan(mass)
    r = np.asarray(scene.radius, np.float64)
    volume = math.pi * r ** 2 if scene.dim == 2 else 4.0 / 3.0 * math.pi * r ** 3
    mass[rule] = scene.density * volume[rule]
    return mass


def scene_rest_lengths(scene) -> np.ndarray:
    """(M,) rest lengths, NaN entries replaced by the distance in the scene (as Scene.build does)."""
    rest = np.asarray(scene.rest_length, np.float64).copy()
    if len(rest):
        x = np.asarray(scene.positions, np.float64)
        current = np.linalg.norm(x[scene.pairs[:, 0]] - x[scene.pairs[:, 1]], axis=1)
        rest[np.isnan(rest)] = current[np.isnan(rest)]
    return rest


def _box_corners(center, half_extents, rotation=None) -> list[tuple[float, float]]:
    """The 4 corners of a 2D box, counter-clockwise; rotation columns are the box axes."""
    c = np.asarray(center, np.float64)
    h = np.asarray(half_extents, np.float64)
    local = np.array([[-h[0], -h[1]], [h[0], -h[1]], [h[0], h[1]], [-h[0], h[1]]])
    if rotation is not None:
        local = local @ np.asarray(rotation, np.float64).T
    return [(float(p[0]), float(p[1])) for p in local + c]


# -------------------------------------------------------------------------------- pymunk
class PymunkScene:
    """A pymunk Space built from a verletpp scene, with bodies listed in scene particle order.

    Attributes:
        space: the ``pymunk.Space``.
        bodies: one body per scene particle, in scene order (static bodies for kinematic ones).
        shapes: the particles' circles, in scene order.
        collider_shapes: the static shapes made from the scene's colliders, in scene order.
        joints: one constraint per scene distance constraint still in the space.
        pairs: (M, 2) particle indices of :attr:`joints`; rest_length: (M,) their rest lengths.
        masses, radii, kinematic: per-particle arrays in scene order.
    """

    def __init__(self, space, bodies, shapes, collider_shapes, joints, pairs, rest_length, break_strain,
                 masses, radii, kinematic, colliders) -> None:
        import pymunk.batch as batch

        self.space = space
        self.bodies = bodies
        self.shapes = shapes
        self.collider_shapes = collider_shapes
        self.joints = joints
        self.pairs = pairs
        self.rest_length = rest_length
        self.break_strain = break_strain
        self.masses = masses
        self.radii = radii
        self.kinematic = kinematic
        self.colliders = colliders
        self.broken = 0
        self._batch = batch
        self._fields = batch.BodyFields.BODY_ID | batch.BodyFields.POSITION | batch.BodyFields.VELOCITY
        layout = batch.get_body_layout(self._fields)
        self._stride = layout.float_stride
        self._position_at = layout[batch.BodyFields.POSITION][0]
        self._velocity_at = layout[batch.BodyFields.VELOCITY][0]
        self._buffer = batch.Buffer()
        self._ids = np.array([b.id for b in bodies], dtype=np.uintp)
        self._native_ids: np.ndarray | None = None
        self._rows: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.bodies)

    def step(self, frame_dt: float, substeps: int = 1) -> None:
        """One frame: ``substeps`` calls of ``space.step(frame_dt / substeps)``."""
        if substeps < 1:
            raise ValueError(f"substeps must be >= 1, got {substeps}")
        h = frame_dt / substeps
        space_step = self.space.step
        breakable = bool(np.any(self.break_strain > 0))
        for _ in range(substeps):
            space_step(h)
            if breakable:
                self._break_strained()

    def _break_strained(self) -> None:
        x = self.positions()
        length = np.linalg.norm(x[self.pairs[:, 0]] - x[self.pairs[:, 1]], axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            strain = np.abs(length - self.rest_length) / self.rest_length
        broken = (self.break_strain > 0) & (strain > self.break_strain)
        if not np.any(broken):
            return
        for k in np.flatnonzero(broken):
            self.space.remove(self.joints[k])
        keep = ~broken
        self.joints = [j for j, kept in zip(self.joints, keep) if kept]
        self.pairs, self.rest_length, self.break_strain = self.pairs[keep], self.rest_length[keep], self.break_strain[keep]
        self.broken += int(broken.sum())

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """(positions, velocities), each (N, 2) float64 in scene particle order, read in one batch call."""
        buffer = self._buffer
        buffer.clear()
        self._batch.get_space_bodies(self.space, self._fields, buffer)
        native = np.frombuffer(buffer.int_buf(), dtype=np.uintp)
        records = np.frombuffer(buffer.float_buf(), dtype=np.float64).reshape(-1, self._stride)
        if self._rows is None or len(native) != len(self._native_ids) or not np.array_equal(native, self._native_ids):
            # Native iteration order includes the space's own static body and may change when
            # bodies are added or removed: map our bodies' ids to their records once per change.
            sorter = np.argsort(native)
            at = np.searchsorted(native, self._ids, sorter=sorter)
            rows = sorter[np.minimum(at, len(native) - 1)]
            if not np.array_equal(native[rows], self._ids):
                raise RuntimeError("a scene body is missing from the pymunk space")
            self._native_ids, self._rows = native.copy(), rows
        picked = records[self._rows]
        p = self._position_at
        v = self._velocity_at
        return picked[:, p:p + 2].copy(), picked[:, v:v + 2].copy()

    def positions(self) -> np.ndarray:
        """(N, 2) float64 positions in scene particle order (through pymunk.batch)."""
        return self.state()[0]

    def velocities(self) -> np.ndarray:
        """(N, 2) float64 velocities in scene particle order (through pymunk.batch)."""
        return self.state()[1]

    def quality(self) -> dict:
        """:func:`quality` of the current state."""
        x, v = self.state()
        return quality(x, v, self.radii, self.masses, self.kinematic, self.pairs, self.rest_length, self.colliders)


def build_pymunk(scene, iterations: int = 10, **space_options: Any) -> PymunkScene:
    """A pymunk Space holding `scene` (2D only).

    Args:
        scene: a :class:`verletpp.scenes.Scene` (``verletpp.read_scene(...)``).
        iterations: Chipmunk solver iterations (pymunk's default is 10).
        space_options: further ``pymunk.Space`` attributes to set, e.g. ``collision_slop=0.01``;
            none given keeps pymunk's defaults.

    Every particle becomes a body with one Circle: dynamic with verletpp's mass and
    ``moment_for_circle``, or static for kinematic particles (kinematic when they have a
    velocity). Each distance constraint becomes a ``PinJoint`` between the centres at the rest
    length (``DampedSpring`` with stiffness 1 / compliance when compliant); joined particles
    keep colliding, as in verletpp. Colliders become static shapes: box / oriented_box ->
    Poly, sphere -> Circle, capsule -> Segment with radius, half_plane -> a wide Poly slab
    (solid like the half-plane; a bare Segment would let a pushed-through particle out the
    other side). Every shape gets sqrt(friction) and sqrt(restitution) of its material, as
    Chipmunk multiplies the two shapes' values.
    """
    import pymunk

    if scene.dim != 2:
        raise ValueError(f"pymunk is 2D only; scene {scene.name!r} has dim {scene.dim}")
    if isinstance(iterations, bool) or not isinstance(iterations, (int, np.integer)) or iterations < 1:
        raise ValueError(f"iterations must be an integer >= 1, got {iterations!r}")

    space = pymunk.Space()
    space.gravity = tuple(float(g) for g in scene.gravity)
    space.iterations = int(iterations)
    damping_rate = float(scene.settings.get("damping", 0.0))
    if damping_rate:
        space.damping = math.exp(-damping_rate)   # pymunk: fraction of velocity kept per second
    for name, value in space_options.items():
        if not hasattr(space, name):
            raise ValueError(f"pymunk.Space has no attribute {name!r}")
        setattr(space, name, value)

    def material(name: str) -> tuple[float, float]:
        friction, restitution = scene.materials[name]
        return math.sqrt(friction), math.sqrt(restitution)

    masses = scene_masses(scene)
    radii = np.asarray(scene.radius, np.float64).copy()
    kinematic = np.asarray(scene.kinematic, bool).copy()
    positions = np.asarray(scene.positions, np.float64)
    velocity = None if scene.velocity is None else np.asarray(scene.velocity, np.float64)

    bodies, shapes = [], []
    for i in range(scene.particle_count):
        v = (0.0, 0.0) if velocity is None else (float(velocity[i, 0]), float(velocity[i, 1]))
        if kinematic[i]:
            body = pymunk.Body(body_type=pymunk.Body.KINEMATIC if any(v) else pymunk.Body.STATIC)
        else:
            body = pymunk.Body(float(masses[i]), pymunk.moment_for_circle(float(masses[i]), 0.0, float(radii[i])))
        body.position = (float(positions[i, 0]), float(positions[i, 1]))
        if body.body_type != pymunk.Body.STATIC:
            body.velocity = v
        shape = pymunk.Circle(body, float(radii[i]))
        shape.friction, shape.elasticity = material(scene.material[i])
        bodies.append(body)
        shapes.append(shape)
    space.add(*bodies, *shapes)

    rest = scene_rest_lengths(scene)
    joints = []
    for k, (a, b) in enumerate(np.asarray(scene.pairs, np.int64)):
        if scene.compliance[k] > 0:
            joint = pymunk.DampedSpring(bodies[a], bodies[b], (0, 0), (0, 0), float(rest[k]),
                                        1.0 / float(scene.compliance[k]), 0.0)
        else:
            joint = pymunk.PinJoint(bodies[a], bodies[b], (0, 0), (0, 0))
            if joint.distance != rest[k]:
                joint.distance = float(rest[k])
        joints.append(joint)
    if joints:
        space.add(*joints)

    ground = space.static_body
    collider_shapes = []
    default_material = next(iter(scene.materials))
    for c in scene.colliders:
        kind = c["type"]
        if kind == "box":
            shape = pymunk.Poly(ground, _box_corners(c["center"], c["half_extents"]))
        elif kind == "oriented_box":
            shape = pymunk.Poly(ground, _box_corners(c["center"], c["half_extents"], c["rotation"]))
        elif kind == "sphere":
            shape = pymunk.Circle(ground, float(c["radius"]), tuple(float(v) for v in c["center"]))
        elif kind == "capsule":
            shape = pymunk.Segment(ground, tuple(float(v) for v in c["start"]), tuple(float(v) for v in c["end"]),
                                   float(c["radius"]))
        elif kind == "half_plane":
            n = np.asarray(c["normal"], np.float64)
            n = n / np.linalg.norm(n)
            t = np.array([-n[1], n[0]])
            p = np.asarray(c["point"], np.float64)
            e = _HALF_PLANE_EXTENT
            corners = [p - e * t - e * n, p + e * t - e * n, p + e * t, p - e * t]
            shape = pymunk.Poly(ground, [(float(q[0]), float(q[1])) for q in corners])
        else:
            raise ValueError(f"unknown collider type {kind!r}")
        shape.friction, shape.elasticity = material(c.get("material", default_material))
        collider_shapes.append(shape)
    if collider_shapes:
        space.add(*collider_shapes)

    return PymunkScene(space, bodies, shapes, collider_shapes, joints, np.asarray(scene.pairs, np.int64).reshape(-1, 2).copy(),
                       rest, np.asarray(scene.break_strain, np.float64).copy(), masses, radii, kinematic,
                       [dict(c) for c in scene.colliders])


# ------------------------------------------------------------------------------- metrics
def collider_sdf(points, collider: dict) -> np.ndarray:
    """Signed distance (negative inside) of each point to one collider dict (2D or 3D).

    Accepts scene colliders and ``World.colliders`` entries alike: box, oriented_box
    (rotation: rows of a matrix whose columns are the box axes), sphere, capsule, half_plane.
    """
    p = np.asarray(points, np.float64)
    p = p.reshape(-1, p.shape[-1])
    kind = collider["type"]
    if kind in ("box", "oriented_box"):
        local = p - np.asarray(collider["center"], np.float64)
        if kind == "oriented_box":
            local = local @ np.asarray(collider["rotation"], np.float64)   # R^T (p - c), row-wise
        q = np.abs(local) - np.asarray(collider["half_extents"], np.float64)
        return np.linalg.norm(np.maximum(q, 0.0), axis=1) + np.minimum(q.max(axis=1), 0.0)
    if kind == "sphere":
        return np.linalg.norm(p - np.asarray(collider["center"], np.float64), axis=1) - float(collider["radius"])
    if kind == "capsule":
        a = np.asarray(collider["start"], np.float64)
        axis = np.asarray(collider["end"], np.float64) - a
        length2 = float(axis @ axis)
        t = np.clip((p - a) @ axis / length2, 0.0, 1.0) if length2 > 0 else np.zeros(len(p))
        return np.linalg.norm(p - a - t[:, None] * axis, axis=1) - float(collider["radius"])
    if kind == "half_plane":
        n = np.asarray(collider["normal"], np.float64)
        return (p - np.asarray(collider["point"], np.float64)) @ (n / np.linalg.norm(n))
    raise ValueError(f"unknown collider type {kind!r}")


def collider_bounds(collider: dict) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) corners of a collider's bounding box; infinite for a half-plane."""
    kind = collider["type"]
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


def close_pairs(points, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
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


def quality(positions, velocities, radii, masses, kinematic, pairs, rest_length, colliders) -> dict:
    """Quality metrics of one state, from arrays, the same for any engine.

    Args:
        positions, velocities: (N, dim); radii, masses: (N,) (masses of kinematic rows unused);
        kinematic: (N,) bools; pairs: (M, 2) row indices of distance constraints;
        rest_length: (M,); colliders: collider dicts (scene or ``World.colliders`` form).

    Returns a dict of floats:
        max_overlap: max over particle pairs (not both kinematic) of (r_a + r_b - d) / min(r_a, r_b), >= 0.
        max_penetration: max over non-kinematic particles of (r - sdf) / r, sdf the signed distance
            to the nearest collider (0 when none touches; > 1 when the centre is inside).
        max_strain_pct: max over constraints of |d - L| / L * 100.
        escaped: particles below the lowest collider's bottom, more than 1 m outside the x-range of
            all colliders' bounds (half-planes are unbounded and ignored here), or not finite.
        mean_height_free: mean y of the non-kinematic particles.
        kinetic_energy: 0.5 sum m |v|^2 over non-kinematic particles.
        max_speed: largest |v| of a non-kinematic particle.
    """
    x = np.asarray(positions, np.float64)
    v = np.asarray(velocities, np.float64)
    r = np.asarray(radii, np.float64)
    m = np.asarray(masses, np.float64)
    kin = np.asarray(kinematic, bool)
    pairs = np.asarray(pairs, np.int64).reshape(-1, 2)
    rest = np.asarray(rest_length, np.float64)
    n, dim = x.shape
    free = ~kin
    finite = np.all(np.isfinite(x), axis=1)

    max_overlap = 0.0
    ok = np.flatnonzero(finite)
    if len(ok) >= 2:
        i, j = close_pairs(x[ok], 2.0 * float(r[ok].max()))
        i, j = ok[i], ok[j]
        both_kinematic = kin[i] & kin[j]
        i, j = i[~both_kinematic], j[~both_kinematic]
        if len(i):
            d = np.linalg.norm(x[i] - x[j], axis=1)
            overlap = (r[i] + r[j] - d) / np.minimum(r[i], r[j])
            max_overlap = max(0.0, float(overlap.max()))

    max_penetration = 0.0
    check = free & finite
    if colliders and np.any(check):
        sdf = np.min([collider_sdf(x[check], c) for c in colliders], axis=0)
        max_penetration = max(0.0, float(((r[check] - sdf) / r[check]).max()))

    max_strain = 0.0
    if len(pairs):
        d = np.linalg.norm(x[pairs[:, 0]] - x[pairs[:, 1]], axis=1)
        positive = rest > 0
        if np.any(positive):
            strain = np.abs(d[positive] - rest[positive]) / rest[positive] * 100.0
            max_strain = float(np.nan_to_num(strain, nan=np.inf).max())

    escaped = int(np.count_nonzero(~finite))
    bounds = [collider_bounds(c) for c in colliders]
    bounds = [(lo, hi) for lo, hi in bounds if np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))]
    if bounds:
        bottom = min(float(lo[1]) for lo, _ in bounds)
        x_low = min(float(lo[0]) for lo, _ in bounds) - 1.0
        x_high = max(float(hi[0]) for _, hi in bounds) + 1.0
        xf = x[finite]
        escaped += int(np.count_nonzero((xf[:, 1] < bottom) | (xf[:, 0] < x_low) | (xf[:, 0] > x_high)))

    speed = np.linalg.norm(v[free], axis=1)
    return {
        "max_overlap": max_overlap,
        "max_penetration": max_penetration,
        "max_strain_pct": max_strain,
        "escaped": escaped,
        "mean_height_free": float(x[free, 1].mean()) if np.any(free) else float("nan"),
        "kinetic_energy": float(0.5 * np.sum(m[free] * speed ** 2)),
        "max_speed": float(speed.max()) if len(speed) else 0.0,
    }


def world_quality(world) -> dict:
    """quality() of a verletpp World as it is now."""
    c = world.distance_constraints
    pairs = c["pairs"]
    rows = world.rows(pairs.reshape(-1)).reshape(-1, 2) if len(pairs) else np.zeros((0, 2), np.int64)
    return quality(world.positions.astype(np.float64), world.velocities.astype(np.float64),
                   world.radii.astype(np.float64), world.masses, world.kinematic, rows,
                   c["rest_length"].astype(np.float64), world.colliders)


# --------------------------------------------------------------------------- side by side
_PEAK_METRICS = ("max_strain_pct", "max_overlap", "max_penetration")


def _summary(frame_ms: list[float], series: dict, warmup: int) -> dict:
    timed = np.asarray(frame_ms[warmup:], np.float64)
    return {
        "frame_ms": list(frame_ms),
        "median_ms": float(np.median(timed)),
        "p95_ms": float(np.percentile(timed, 95)),
        "mean_ms": float(timed.mean()),
        "final": {name: values[-1] for name, values in series.items()},
        "peak": {name: float(np.max(series[name])) for name in _PEAK_METRICS},
        "series": series,
    }


def run_side_by_side(scene, frames: int | None = None, verletpp_settings: dict | None = None,
                     pymunk_substeps: int = 1, pymunk_iterations: int = 10, warmup: int = 30,
                     repetitions: int = 1, pymunk_space_options: dict | None = None) -> dict:
    """Runs `scene` in verletpp and pymunk, frame by frame, and compares time and quality.

    Args:
        scene: a 2D :class:`verletpp.scenes.Scene`.
        frames: frames to run (default ``scene.frames``), each ``scene.frame_dt`` long.
        verletpp_settings: passed to ``scene.build`` (e.g. ``{"substeps": 16}``).
        pymunk_substeps, pymunk_iterations: pymunk steps per frame and solver iterations.
        warmup: leading frames left out of the time summary (at most frames - 1).
        repetitions: whole runs; each frame's time is the minimum over them (the quality
            series is from the first run; both engines are deterministic).
        pymunk_space_options: extra ``pymunk.Space`` attributes (see :func:`build_pymunk`).

    The engines alternate frame by frame, so load changes on the machine hit both alike; only
    the step call is timed (``time.perf_counter``), not the metrics.

    Returns ``{"frames", "warmup", "frame_dt", "verletpp": {...}, "pymunk": {...}, "ratio"}``,
    where each engine's dict holds ``frame_ms`` (every frame), ``median_ms``, ``p95_ms`` and
    ``mean_ms`` (without warm-up), ``final`` and ``peak`` quality metrics, ``series`` (every
    metric after every frame), ``positions`` (final, float64) and ``broken_constraints`` (how
    many broke); ``ratio`` is the pymunk median over the verletpp median.
    """
    frames = int(scene.frames if frames is None else frames)
    if frames < 1:
        raise ValueError(f"frames must be >= 1, got {frames}")
    if repetitions < 1:
        raise ValueError(f"repetitions must be >= 1, got {repetitions}")
    warmup = max(0, min(int(warmup), frames - 1))
    settings = dict(verletpp_settings or {})
    space_options = dict(pymunk_space_options or {})
    dt = float(scene.frame_dt)
    clock = time.perf_counter

    best_vp = np.full(frames, np.inf)
    best_pm = np.full(frames, np.inf)
    for repetition in range(repetitions):
        world = scene.build(**settings)
        pm = build_pymunk(scene, iterations=pymunk_iterations, **space_options)
        record = repetition == 0
        if record:
            vp_series: dict[str, list] = {}
            pm_series: dict[str, list] = {}
            vp_broken = 0
        for frame in range(frames):
            t0 = clock()
            world.step(dt)
            t1 = clock()
            pm.step(dt, pymunk_substeps)
            t2 = clock()
            best_vp[frame] = min(best_vp[frame], (t1 - t0) * 1e3)
            best_pm[frame] = min(best_pm[frame], (t2 - t1) * 1e3)
            if record:
                vp_broken += len(world.broken_constraints[0])
                for series, q in ((vp_series, world_quality(world)), (pm_series, pm.quality())):
                    for name, value in q.items():
                        series.setdefault(name, []).append(value)
        if record:
            vp_positions = world.positions.astype(np.float64)
            pm_positions = pm.positions()
            vp_settings = world.settings
            pm_broken = pm.broken

    out_vp = _summary(best_vp.tolist(), vp_series, warmup)
    out_vp.update(positions=vp_positions, settings=vp_settings, broken_constraints=vp_broken)
    out_pm = _summary(best_pm.tolist(), pm_series, warmup)
    out_pm.update(positions=pm_positions, substeps=int(pymunk_substeps), iterations=int(pymunk_iterations),
                  space_options=space_options, broken_constraints=pm_broken)
    return {"scene": scene.name, "frames": frames, "warmup": warmup, "frame_dt": dt, "repetitions": int(repetitions),
            "verletpp": out_vp, "pymunk": out_pm, "ratio": out_pm["median_ms"] / out_vp["median_ms"]}
