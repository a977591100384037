"""Colliders drawn for rerun: each collider dict (``World.colliders`` form) as one archetype.

Analytic shapes become outlines in 2D (line strips) and rerun's own primitives in 3D (boxes,
ellipsoids, capsules, a grid for a half-space). Sampled fields and compositions are drawn
from the engine's own distances, so the picture is the shape particles collide with: the
zero contour in 2D, the voxels on the surface in 3D. The caller hands in the ``rerun``
module, so this module imports rerun no more than :mod:`verletpp.recording` does.
"""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from .geometry import box_corners
from .metrics import ENGINE_SHAPES, in_engine
from .rotation import quaternion_from_matrix, quaternion_z_to

__all__ = ["COLLIDER_COLOR", "collider_archetype", "field_grid", "zero_contour"]

COLLIDER_COLOR = (140, 145, 160, 255)
_CONTOUR_NODES = 512   # per axis, at most, where a 2D field is contoured
_VOXEL_NODES = 48      # per axis, at most, where a 3D field is drawn as voxels

Collider = Mapping[str, Any]


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else v


# ------------------------------------------------------------------------ fields
def field_grid(collider: Collider, nodes: int, extent: float) -> tuple[np.ndarray, list[np.ndarray], np.ndarray, np.ndarray]:
    """The engine's distances to a sampled field or a composition at the nodes of a grid over
    its bounds (clipped to +-`extent`): at most `nodes` per axis, a sampled field's own node
    count where that is fewer. Returns (cell size per axis, axes, grid points (..., dim),
    distances (...))."""
    world, index = in_engine(collider)   # in its own frame: a moving one's pose is applied by the caller
    lo, hi = (np.clip(np.asarray(b, np.float64), -extent, extent) for b in world.collider_bounds(index))
    dim = len(lo)
    shape = world.colliders[index]
    counts = np.minimum(shape["values"].shape, nodes) if shape["type"] == "sampled" else np.full(dim, nodes)
    axes = [np.linspace(lo[k], hi[k], int(counts[k])) for k in range(dim)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    d = world.collider_distance(grid.reshape(-1, dim), index).reshape(grid.shape[:-1])
    cell = np.array([(hi[k] - lo[k]) / max(len(axes[k]) - 1, 1) for k in range(dim)])
    return cell, axes, grid, d


def zero_contour(axes: list[np.ndarray], distances: np.ndarray) -> list[np.ndarray]:
    """The zero contour of 2D distances on a grid (what :func:`field_grid` gives): (K, 2) polylines."""
    import contourpy

    lines: list[np.ndarray] = contourpy.contour_generator(axes[0], axes[1], distances.T).lines(0.0)
    return lines


def _field_archetype(rr: Any, collider: Collider, dim: int, extent: float) -> Any:
    color = [COLLIDER_COLOR]
    if dim == 2:
        _, axes, _, d = field_grid(collider, _CONTOUR_NODES, extent)
        lines = zero_contour(axes, d)
        return rr.LineStrips2D([np.asarray(line, np.float32) for line in lines], colors=color)
    cell, _, grid, d = field_grid(collider, _VOXEL_NODES, extent)
    inside = d < 0
    padded = np.pad(inside, 1)   # beyond the grid counts as outside
    n0, n1, n2 = inside.shape
    neighbours = [padded[1 + a:1 + a + n0, 1 + b:1 + b + n1, 1 + e:1 + e + n2]
                  for a, b, e in ((-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1))]
    surface = inside & ~np.all(neighbours, axis=0)   # inside, with a neighbour outside
    return rr.Boxes3D(centers=grid[surface].astype(np.float32), half_sizes=np.tile(cell / 2, (int(surface.sum()), 1)),
                      colors=color)


# ---------------------------------------------------------------------- outlines
def _circle_2d(center, radius: float, segments: int = 64) -> np.ndarray:
    """Closed polygon (segments + 1, 2) on a circle."""
    a = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    a[-1] = 0.0
    return np.asarray(center, np.float64) + radius * np.stack([np.cos(a), np.sin(a)], axis=1)


def _capsule_outline_2d(start, end, radius: float, segments: int = 32) -> np.ndarray:
    """Closed outline of a 2D capsule: a half circle round each end joined by two sides."""
    s, e = np.asarray(start, np.float64), np.asarray(end, np.float64)
    axis = e - s
    if not np.any(axis):
        return _circle_2d(s, radius, 2 * segments)
    side = math.atan2(axis[0], -axis[1])          # angle of the left normal (-axis_y, axis_x)
    around_end = side - np.linspace(0.0, math.pi, segments + 1)
    around_start = around_end - math.pi
    arc = lambda c, angles: c + radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)  # noqa: E731
    outline = np.concatenate([arc(e, around_end), arc(s, around_start)])
    return np.concatenate([outline, outline[:1]])


def _plane_basis(normal) -> tuple[np.ndarray, np.ndarray]:
    n = _unit(np.asarray(normal, np.float64))
    helper = np.eye(3)[int(np.argmin(np.abs(n)))]
    a = _unit(np.cross(n, helper))
    return a, np.cross(n, a)


def _outline_2d(c: Collider, plane_extent: float) -> np.ndarray:
    kind = c["type"]
    if kind == "oriented_box":
        corners = box_corners(c["center"], c["half_extents"], c["rotation"])
        return np.concatenate([corners, corners[:1]])
    if kind == "sphere":
        return _circle_2d(c["center"], c["radius"])
    if kind == "capsule":
        return _capsule_outline_2d(c["start"], c["end"], c["radius"])
    if kind == "half_plane":
        n = _unit(np.asarray(c["normal"], np.float64))
        tangent = np.array([-n[1], n[0]])
        p = np.asarray(c["point"], np.float64)
        return np.stack([p - plane_extent * tangent, p + plane_extent * tangent])
    raise ValueError(f"cannot draw collider type {kind!r}")


def _analytic_archetype(rr: Any, c: Collider, dim: int, plane_extent: float) -> Any:
    kind, color = c["type"], [COLLIDER_COLOR]
    if dim == 2:
        if kind == "box":
            return rr.Boxes2D(centers=[c["center"]], half_sizes=[c["half_extents"]], colors=color)
        return rr.LineStrips2D([_outline_2d(c, plane_extent).astype(np.float32)], colors=color)
    if kind == "box":
        return rr.Boxes3D(centers=[c["center"]], half_sizes=[c["half_extents"]], colors=color)
    if kind == "oriented_box":
        q = quaternion_from_matrix(c["rotation"])
        return rr.Boxes3D(centers=[c["center"]], half_sizes=[c["half_extents"]],
                          quaternions=[rr.Quaternion(xyzw=q)], colors=color)
    if kind == "sphere":
        r = float(c["radius"])
        return rr.Ellipsoids3D(centers=[c["center"]], half_sizes=[[r, r, r]], colors=color)
    if kind == "capsule":
        s, e = np.asarray(c["start"], np.float64), np.asarray(c["end"], np.float64)
        return rr.Capsules3D(lengths=[float(np.linalg.norm(e - s))], radii=[float(c["radius"])],
                             translations=[s], quaternions=[rr.Quaternion(xyzw=quaternion_z_to(e - s))],
                             colors=color)
    if kind == "half_plane":
        a, b = _plane_basis(c["normal"])
        p, extent = np.asarray(c["point"], np.float64), plane_extent
        ticks = np.linspace(-extent, extent, 21)
        strips = [np.stack([p + t * a - extent * b, p + t * a + extent * b]) for t in ticks]
        strips += [np.stack([p + t * b - extent * a, p + t * b + extent * a]) for t in ticks]
        return rr.LineStrips3D(np.asarray(strips, np.float32), colors=color)
    raise ValueError(f"cannot draw collider type {kind!r}")


def collider_archetype(rr: Any, collider: Collider, dim: int, plane_extent: float) -> Any:
    """The rerun archetype that draws `collider` (in its own frame) in a `dim`-D world; half-planes
    and unbounded fields are drawn out to `plane_extent` from the origin or their point."""
    if collider["type"] in ENGINE_SHAPES:
        return _field_archetype(rr, collider, dim, plane_extent)
    return _analytic_archetype(rr, collider, dim, plane_extent)
