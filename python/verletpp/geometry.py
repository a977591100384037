"""Collider geometry as plain dicts, the scene format's own: build a shape, combine shapes, add
with :meth:`World.add_collider` (or put it in a scene file's ``colliders``).

>>> import numpy as np
>>> import verletpp as vp
>>> from verletpp import geometry
>>> floor = geometry.box([0.0, -0.5], [5.0, 0.5])
>>> level = geometry.subtraction(floor, geometry.sphere([0.0, 0.0], 0.3))   # a dent in the floor
>>> world = vp.World(dim=2)
>>> index = world.add_collider(level)

Analytic shapes (``box``, ``oriented_box``, ``sphere``, ``capsule``, ``half_plane``), sampled
signed distance fields (``sampled``, ``from_mask``, ``from_image``, ``from_polygon``) and
compositions of any of them (``union``, ``intersection``, ``subtraction``, ``smooth_union``).
The engine checks every field when the shape is added; nothing here validates twice.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
import numpy.typing as npt

from . import _core
from .rotation import angle_matrix

Shape = dict[str, Any]

__all__ = ["Shape", "box", "box_corners", "oriented_box", "sphere", "capsule", "half_plane", "sampled", "from_mask", "from_image",
           "from_polygon", "from_mesh", "torus_mesh", "MESH_BAND_CELLS", "union", "intersection", "subtraction", "smooth_union", "to_document", "from_document", "DEFAULT_BAND_CELLS",
           "DEFAULT_SMOOTHING"]

#: Distances of a mask-built field are clamped to this many cells (``band``): deeper than
#: any particle should be, and what keeps a run-time edit local (it re-computes the nodes
#: within the band of the edit only).
DEFAULT_BAND_CELLS = 16

#: Smoothing passes over a mask's distances (see :func:`from_mask`): near the surface of a
#: circle 20 cells in radius, 2 passes take the normals' median error from 9 to 3.8 degrees
#: (a sphere's: 9.2 to 2.3) and the mean distance error from 0.21 to 0.17 cells, and round
#: corners off by about a cell.
DEFAULT_SMOOTHING = 2


def _list(v: npt.ArrayLike) -> list[float]:
    return [float(x) for x in np.asarray(v, np.float64).reshape(-1)]


def box(center: npt.ArrayLike, half_extents: npt.ArrayLike) -> Shape:
    """An axis-aligned box."""
    return {"type": "box", "center": _list(center), "half_extents": _list(half_extents)}


def oriented_box(center: npt.ArrayLike, half_extents: npt.ArrayLike, rotation: npt.ArrayLike | None = None, *,
                 angle: float | None = None) -> Shape:
    """A rotated box: ``angle`` (radians, 2D) or a rotation matrix whose columns are the box axes."""
    if angle is not None:
        rotation = angle_matrix(angle)
    if rotation is None:
        raise ValueError("oriented_box needs rotation (a matrix) or angle")
    return {"type": "oriented_box", "center": _list(center), "half_extents": _list(half_extents),
            "rotation": np.asarray(rotation, np.float64).tolist()}


def box_corners(center: npt.ArrayLike, half_extents: npt.ArrayLike,
                rotation: npt.ArrayLike | None = None) -> npt.NDArray[np.float64]:
    """(4, 2) corners of a 2D box, counter-clockwise from the lower left of its own frame;
    `rotation`'s columns are the box axes (an oriented_box's), None for an axis-aligned one."""
    h = np.asarray(half_extents, np.float64)
    local = np.array([[-h[0], -h[1]], [h[0], -h[1]], [h[0], h[1]], [-h[0], h[1]]])
    if rotation is not None:
        local = local @ np.asarray(rotation, np.float64).T
    corners: npt.NDArray[np.float64] = local + np.asarray(center, np.float64)
    return corners


def sphere(center: npt.ArrayLike, radius: float) -> Shape:
    """A sphere (a circle in 2D)."""
    return {"type": "sphere", "center": _list(center), "radius": float(radius)}


def capsule(start: npt.ArrayLike, end: npt.ArrayLike, radius: float) -> Shape:
    """The points within `radius` of the segment start-end."""
    return {"type": "capsule", "start": _list(start), "end": _list(end), "radius": float(radius)}


def half_plane(point: npt.ArrayLike, normal: npt.ArrayLike) -> Shape:
    """Solid below `point` along `normal` (a half-space in 3D)."""
    return {"type": "half_plane", "point": _list(point), "normal": _list(normal)}


def sampled(values: npt.ArrayLike, origin: npt.ArrayLike, cell_size: float) -> Shape:
    """A signed distance field given at the nodes of a grid: ``values[i, j(, k)]`` is the
    distance (negative inside) at ``origin + cell_size * (i, j(, k))``, read back by
    bilinear / trilinear interpolation. Outside the grid it grows with the distance to it:
    leave a border of positive values round anything solid."""
    return {"type": "sampled", "values": np.ascontiguousarray(values, np.float32), "origin": _list(origin),
            "cell_size": float(cell_size)}


def from_mask(solid: npt.ArrayLike, origin: npt.ArrayLike, cell_size: float, band: float | None = None,
              smoothing: int = DEFAULT_SMOOTHING) -> Shape:
    """The signed distance field of an occupancy mask (``solid[i, j(, k)]`` true inside, node
    (i, j(, k)) at ``origin + cell_size * (i, j(, k))``): exact Euclidean distances between
    nodes, the surface half-way between a solid node and an empty one, clamped to +-band
    (default :data:`DEFAULT_BAND_CELLS` cells), then `smoothing` passes of a [1 2 1] / 4
    filter that round off the mask's staircase. The mask stays with the collider, so that
    :meth:`World.edit_collider_mask` can dig or fill a region at run time."""
    mask = np.ascontiguousarray(solid, bool)
    band = DEFAULT_BAND_CELLS * float(cell_size) if band is None else float(band)
    values = _core.signed_distance_from_mask(mask, float(cell_size), band, int(smoothing))
    return {"type": "sampled", "values": values, "origin": _list(origin), "cell_size": float(cell_size),
            "band": band, "smoothing": int(smoothing), "solid": mask}


def from_image(image: npt.ArrayLike, origin: npt.ArrayLike, cell_size: float, band: float | None = None,
               smoothing: int = DEFAULT_SMOOTHING) -> Shape:
    """:func:`from_mask` of a 2D image as it is drawn: rows from the top, a pixel solid where it
    is true (or non-zero); pixel (row, column) of an image h rows high lies at
    ``origin + cell_size * (column, h - 1 - row)``."""
    picture = np.asarray(image)
    if picture.ndim != 2:
        raise ValueError(f"image must be a 2D array, got shape {picture.shape}")
    return from_mask(picture[::-1].T != 0, origin, cell_size, band, smoothing)


def from_polygon(rings: npt.ArrayLike | Sequence[npt.ArrayLike], cell_size: float, margin: float | None = None,
                 band: float | None = None) -> Shape:
    """The signed distance field of a 2D polygon: one ring of (x, y) vertices, or a list of
    rings (inside by the even-odd rule, so a ring inside another is a hole). Exact
    point-segment distances at the nodes of a grid covering the polygon plus `margin`
    (default 4 cells) on every side."""
    as_rings = _rings(rings)
    h = float(cell_size)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"cell_size must be finite and > 0, got {cell_size}")
    margin = 4 * h if margin is None else float(margin)
    xy = np.concatenate(as_rings) if as_rings else np.zeros((0, 2), np.float32)
    if not np.all(np.isfinite(xy)) or len(xy) == 0:
        raise ValueError("rings must hold finite (x, y) vertices")
    lo = xy.min(axis=0) - margin
    shape = np.maximum(np.ceil((xy.max(axis=0) + margin - lo) / h).astype(np.int64) + 1, 2)
    values = _core.signed_distance_from_polygon(xy.reshape(-1), [len(r) for r in as_rings], lo.astype(np.float32), h,
                                                [int(s) for s in shape], math.inf if band is None else float(band))
    return {"type": "sampled", "values": values, "origin": _list(lo), "cell_size": h}


#: Cells within which :func:`from_mesh` computes exact distances (clamped beyond): its cost
#: grows with the cube of the band, and contacts read only the first cells.
MESH_BAND_CELLS = 6


def from_mesh(vertices: npt.ArrayLike, triangles: npt.ArrayLike, cell_size: float, margin: float | None = None,
              band: float | None = None) -> Shape:
    """The signed distance field of a closed 3D triangle mesh: ``vertices`` (V, 3) and
    ``triangles`` (T, 3) vertex indices (every edge shared by exactly two triangles). Exact
    point-triangle distances within `band` (default :data:`MESH_BAND_CELLS` cells) of the
    surface, clamped beyond; inside where a grid line has crossed the surface an odd number
    of times. The grid covers the mesh plus `margin` (default the band) on every side."""
    xyz = np.ascontiguousarray(vertices, np.float32)
    tri = np.ascontiguousarray(triangles, np.int64)
    if xyz.ndim != 2 or xyz.shape[1] != 3 or len(xyz) == 0:
        raise ValueError(f"vertices must be a (V, 3) array, got shape {xyz.shape}")
    if tri.ndim != 2 or tri.shape[1] != 3:
        raise ValueError(f"triangles must be a (T, 3) array of vertex indices, got shape {tri.shape}")
    h = float(cell_size)
    if not (math.isfinite(h) and h > 0):
        raise ValueError(f"cell_size must be finite and > 0, got {cell_size}")
    band = MESH_BAND_CELLS * h if band is None else float(band)
    margin = band if margin is None else float(margin)
    if not np.all(np.isfinite(xyz)):
        raise ValueError("vertices must be finite")
    lo = xyz.min(axis=0) - margin
    shape = np.maximum(np.ceil((xyz.max(axis=0) + margin - lo) / h).astype(np.int64) + 1, 2)
    values = _core.signed_distance_from_mesh(xyz.reshape(-1), tri.reshape(-1), lo.astype(np.float32), h,
                                             [int(s) for s in shape], band)
    return {"type": "sampled", "values": values, "origin": _list(lo), "cell_size": h, "band": band}


def torus_mesh(major: float, minor: float, segments: int = 48, sides: int = 24,
               center: npt.ArrayLike = (0.0, 0.0, 0.0)) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """A closed triangle mesh of a torus lying in the xz plane: (vertices, triangles), outward."""
    u = np.arange(segments) * 2 * math.pi / segments
    v = np.arange(sides) * 2 * math.pi / sides
    uu, vv = np.meshgrid(u, v, indexing="ij")
    ring = major + minor * np.cos(vv)
    vertices = np.stack([ring * np.cos(uu), minor * np.sin(vv), ring * np.sin(uu)], axis=-1).reshape(-1, 3)
    i, j = np.meshgrid(np.arange(segments), np.arange(sides), indexing="ij")
    a, b = i * sides + j, ((i + 1) % segments) * sides + j
    c, d = ((i + 1) % segments) * sides + (j + 1) % sides, i * sides + (j + 1) % sides
    triangles = np.concatenate([np.stack([a, d, c], -1).reshape(-1, 3), np.stack([a, c, b], -1).reshape(-1, 3)])
    return vertices + np.asarray(center, np.float64), triangles


def _rings(rings: npt.ArrayLike | Sequence[npt.ArrayLike]) -> list[npt.NDArray[np.float32]]:
    try:
        same = np.asarray(rings, np.float32)
    except ValueError:  # rings of different lengths
        return [np.asarray(r, np.float32).reshape(-1, 2) for r in rings]  # type: ignore[union-attr]
    if same.ndim == 2:
        return [same]
    if same.ndim == 3:
        return list(same)
    raise ValueError(f"rings must be (n, 2) vertices or a list of such rings, got shape {same.shape}")


def _composite(kind: str, operands: Sequence[Shape], **extra: Any) -> Shape:
    if len(operands) < 2:
        raise ValueError(f"{kind} needs at least 2 operands, got {len(operands)}")
    return {"type": kind, "operands": [dict(o) for o in operands], **extra}


def union(*operands: Shape) -> Shape:
    """Solid where any operand is."""
    return _composite("union", operands)


def intersection(*operands: Shape) -> Shape:
    """Solid where every operand is."""
    return _composite("intersection", operands)


def subtraction(first: Shape, *removed: Shape) -> Shape:
    """`first` with every other operand cut out of it."""
    return _composite("subtraction", (first, *removed))


def smooth_union(*operands: Shape, blend: float) -> Shape:
    """A union whose creases are rounded off over about `blend` metres."""
    return _composite("smooth_union", operands, blend=float(blend))


# ------------------------------------------------------------------ scene documents
_COMPOSITES = ("union", "intersection", "subtraction", "smooth_union")


def to_document(shape: Shape) -> dict[str, Any]:
    """`shape` as JSON-ready data (the scene format's collider): a mask-built field keeps its
    mask (``solid``, 0/1 in node order) and not its distances, which the mask gives back
    exactly; any other field keeps its ``values``."""
    out: dict[str, Any] = {}
    for key, value in shape.items():
        if key == "operands":
            out[key] = [to_document(o) for o in value]
        elif key == "values" and shape.get("solid") is not None:
            continue
        elif isinstance(value, np.ndarray):
            out[key] = value.astype(np.uint8 if value.dtype == bool else value.dtype).tolist()
        else:
            out[key] = value
    return out


def from_document(doc: dict[str, Any]) -> Shape:
    """The shape of a scene file's collider (the inverse of :func:`to_document`; also reads
    a 2D ``image``: rows of text from the top, ``#`` solid)."""
    kind = doc.get("type")
    extra: dict[str, Any] = {k: doc[k] for k in ("name", "material") if k in doc}
    if kind in _COMPOSITES:
        parts = {k: v for k, v in doc.items() if k != "operands"}
        return {**parts, "operands": [from_document(o) for o in doc["operands"]]}
    if kind != "sampled":
        return dict(doc)
    band, smoothing = doc.get("band"), int(doc.get("smoothing", DEFAULT_SMOOTHING))
    if "image" in doc:
        rows = [str(row) for row in doc["image"]]
        if len({len(row) for row in rows}) != 1:
            raise ValueError("image rows must all have the same length")
        picture = np.array([[ch == "#" for ch in row] for row in rows], bool)
        return {**from_image(picture, doc["origin"], doc["cell_size"], band, smoothing), **extra}
    if "solid" in doc:
        solid = np.asarray(doc["solid"], np.float64)
        if not np.isin(solid, (0, 1)).all():
            raise ValueError("solid must hold 0 / 1")
        return {**from_mask(solid != 0, doc["origin"], doc["cell_size"], band, smoothing), **extra}
    return {**doc, "values": np.asarray(doc["values"], np.float32)}
