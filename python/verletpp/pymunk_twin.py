"""The pymunk (Chipmunk2D) twin of a 2D verletpp scene, for side-by-side runs
(:func:`verletpp.compare.run_side_by_side`).

:func:`build_pymunk` turns a 2D :class:`~verletpp.scenes.Scene` into a ``pymunk.Space`` with the
same particles (masses, radii, pinned ends), distance constraints (``PinJoint``, or
``DampedSpring`` for compliant ones), static colliders and contact materials;
:class:`PymunkScene` steps it and measures it with :mod:`verletpp.metrics`, as the World is.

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
from typing import Any

import numpy as np

from .collider_drawing import field_grid, zero_contour
from .geometry import box_corners
from .metrics import ENGINE_SHAPES, link_strains, quality
from .scenes import scene_masses, scene_rest_lengths

__all__ = ["PymunkScene", "build_pymunk"]

_HALF_PLANE_EXTENT = 1.0e4   # half length and depth (m) of the slab that stands in for a half-plane
_FIELD_EXTENT = 1.0e4        # a field's contour is taken within this distance (m) of the origin


def _corners(center, half_extents, rotation=None) -> list[tuple[float, float]]:
    """A 2D box's corners as pymunk takes a Poly's vertices."""
    return [(float(p[0]), float(p[1])) for p in box_corners(center, half_extents, rotation)]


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
        strain = np.abs(link_strains(self.positions(), self.pairs, self.rest_length))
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
    import pymunk

    _, (xs, ys), _, d = field_grid(collider, _CONTOUR_NODES, _FIELD_EXTENT)
    # A quarter of a cell: enough to close the chain's joints (see build_pymunk).
    radius = 0.25 * min(xs[1] - xs[0], ys[1] - ys[0])
    segments = []
    for line in zero_contour([xs, ys], d):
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
            shape = pymunk.Poly(ground, _corners(c["center"], c["half_extents"]))
        elif kind == "oriented_box":
            shape = pymunk.Poly(ground, _corners(c["center"], c["half_extents"], c["rotation"]))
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
