"""Side-by-side runs of a scene in verletpp and in pymunk (Chipmunk2D).

:func:`build_pymunk` turns a 2D :class:`~verletpp.scenes.Scene` into a ``pymunk.Space`` with the
same particles (masses, radii, pinned ends), distance constraints (``PinJoint``, or
``DampedSpring`` for compliant ones), static colliders and contact materials.
:func:`run_side_by_side` steps both, times every frame and measures both after every frame
with :mod:`verletpp.metrics`, so both engines are judged by the same code.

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

# The metrics lived here before verletpp.metrics; their old names stay importable from here.
from .metrics import (ENGINE_SHAPES, History, close_pairs, collider_bounds, collider_sdf, in_engine,  # noqa: F401
                      quality, world_quality)

__all__ = ["PymunkScene", "build_pymunk", "run_side_by_side", "scene_masses", "scene_rest_lengths"]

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
        collider_shapes: the static shapes made from the scene's colliders, in scene order
            (one each, or a list of segments for a sampled field or a composition).
        joints: one constraint per scene distance constraint still in the space.
        pairs: (M, 2) particle indices of :attr:`joints`; rest_length: (M,) their rest lengths.
        excluded: (K, 2) particle indices the scene keeps from colliding (pymunk still collides
            them; the overlap metric leaves them out for both engines).
        masses, radii, kinematic: per-particle arrays in scene order.
    """

    def __init__(self, space, bodies, shapes, collider_shapes, joints, pairs, rest_length, break_strain,
                 masses, radii, kinematic, colliders, excluded=None, break_force=None) -> None:
        import pymunk.batch as batch

        self.space = space
        self.bodies = bodies
        self.shapes = shapes
        self.collider_shapes = collider_shapes
        self.joints = joints
        self.pairs = pairs
        self.rest_length = rest_length
        self.break_strain = break_strain
        self.break_force = np.zeros(len(pairs)) if break_force is None else np.asarray(break_force, np.float64)
        self.masses = masses
        self.radii = radii
        self.kinematic = kinematic
        self.colliders = colliders
        self.broken = 0
        self.excluded = np.zeros((0, 2), np.int64) if excluded is None else np.asarray(excluded, np.int64).reshape(-1, 2)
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
        breakable = bool(np.any(self.break_strain > 0) or np.any(self.break_force > 0))
        for _ in range(substeps):
            space_step(h)
            if breakable:
                self._break(h)

    def _break(self, h: float) -> None:
        """Removes the joints strained past their break_strain or pulled past their break_force
        (the joint's last impulse over the step)."""
        x = self.positions()
        length = np.linalg.norm(x[self.pairs[:, 0]] - x[self.pairs[:, 1]], axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            strain = np.abs(length - self.rest_length) / self.rest_length
        broken = (self.break_strain > 0) & (strain > self.break_strain)
        if np.any(self.break_force > 0):
            force = np.array([j.impulse for j in self.joints]) / h
            broken |= (self.break_force > 0) & (force > self.break_force)
        if not np.any(broken):
            return
        for k in np.flatnonzero(broken):
            self.space.remove(self.joints[k])
        keep = ~broken
        self.joints = [j for j, kept in zip(self.joints, keep) if kept]
        self.pairs, self.rest_length = self.pairs[keep], self.rest_length[keep]
        self.break_strain, self.break_force = self.break_strain[keep], self.break_force[keep]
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
        """:func:`verletpp.metrics.quality` of the current state."""
        x, v = self.state()
        return quality(x, v, self.radii, self.masses, self.kinematic, self.pairs, self.rest_length, self.colliders,
                       excluded=self.excluded)


_CONTOUR_NODES = 400   # per axis, at most, where a collider is contoured for pymunk


def _contour_segments(body, collider: dict) -> list:
    """The zero contour of a sampled field or a composition as pymunk Segments on `body`."""
    import contourpy
    import pymunk

    world, index = in_engine(collider)
    lo, hi = (np.clip(np.asarray(b, np.float64), -1e4, 1e4) for b in world.collider_bounds(index))
    shape = world.colliders[index]
    counts = np.minimum(shape["values"].shape, _CONTOUR_NODES) if shape["type"] == "sampled" else [_CONTOUR_NODES] * 2
    xs, ys = (np.linspace(lo[k], hi[k], int(counts[k])) for k in range(2))
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    d = world.collider_distance(grid, index).reshape(len(xs), len(ys))
    radius = 0.25 * min(xs[1] - xs[0], ys[1] - ys[0])
    segments = []
    for line in contourpy.contour_generator(xs, ys, d.T).lines(0.0):
        for a, b in zip(line[:-1], line[1:]):
            segments.append(pymunk.Segment(body, (float(a[0]), float(a[1])), (float(b[0]), float(b[1])), radius))
    return segments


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
    other side); sampled fields and compositions -> their zero contour (by the engine's
    distances) as a chain of Segments with a radius of a quarter of the contour's cell, which
    closes the chain's joints but leaves it hollow: a particle pushed through stays inside.
    Every shape gets sqrt(friction) and sqrt(restitution) of its material, as Chipmunk
    multiplies the two shapes' values. Scenes with moving colliders are refused.
    """
    import pymunk

    if scene.dim != 2:
        raise ValueError(f"pymunk is 2D only; scene {scene.name!r} has dim {scene.dim}")
    if any(c.get("motion") for c in scene.colliders):
        # pymunk has kinematic bodies, but the quality metrics measure colliders where they
        # were added: a twin of a moving one would report the wrong penetration.
        raise ValueError(f"scene {scene.name!r} has moving colliders, which the pymunk twin does not mirror")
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
        if kind in ENGINE_SHAPES:
            segments = _contour_segments(ground, c)
            for segment in segments:
                segment.friction, segment.elasticity = material(c.get("material", default_material))
            collider_shapes.append(segments)
            space.add(*segments)
            continue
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
        space.add(shape)

    return PymunkScene(space, bodies, shapes, collider_shapes, joints, np.asarray(scene.pairs, np.int64).reshape(-1, 2).copy(),
                       rest, np.asarray(scene.break_strain, np.float64).copy(), masses, radii, kinematic,
                       [dict(c) for c in scene.colliders], excluded=scene.collision_exclusions.copy(),
                       break_force=np.asarray(scene.break_force, np.float64).copy())


# --------------------------------------------------------------------------- side by side
def _summary(frame_ms: list[float], history: History, warmup: int) -> dict:
    timed = np.asarray(frame_ms[warmup:], np.float64)
    return {
        "frame_ms": list(frame_ms),
        "median_ms": float(np.median(timed)),
        "p95_ms": float(np.percentile(timed, 95)),
        "mean_ms": float(timed.mean()),
        "final": history.final,
        "peak": history.peaks,
        "series": history.series,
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
            vp_history, pm_history = History(), History()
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
                vp_history.add(world_quality(world))
                pm_history.add(pm.quality())
        if record:
            vp_positions = world.positions.astype(np.float64)
            pm_positions = pm.positions()
            vp_settings = world.settings
            pm_broken = pm.broken

    out_vp = _summary(best_vp.tolist(), vp_history, warmup)
    out_vp.update(positions=vp_positions, settings=vp_settings, broken_constraints=vp_broken)
    out_pm = _summary(best_pm.tolist(), pm_history, warmup)
    out_pm.update(positions=pm_positions, substeps=int(pymunk_substeps), iterations=int(pymunk_iterations),
                  space_options=space_options, broken_constraints=pm_broken)
    return {"scene": scene.name, "frames": frames, "warmup": warmup, "frame_dt": dt, "repetitions": int(repetitions),
            "verletpp": out_vp, "pymunk": out_pm, "ratio": out_pm["median_ms"] / out_vp["median_ms"]}
