"""Recording a World with Rerun: a ``.rrd`` file to replay, or a live viewer.

This is the only module of verletpp that uses rerun (``pip install rerun-sdk``), and it
imports rerun lazily, when a :class:`Recorder` is made or :func:`read_recording` is called:
``import verletpp`` and ``import verletpp.recording`` never import it.

>>> from verletpp.recording import Recorder, read_recording
>>> with Recorder(world, "run.rrd", dt=1 / 60) as recorder:   # doctest: +SKIP
...     recorder.record()                 # frame 0: the initial state
...     world.on_frame(recorder)          # frames 1, 2, ... after every step
...     world.step(1 / 60, frames=600)
>>> read_recording("run.rrd")["frames"]   # doctest: +SKIP
601

What is logged (entity paths):

- ``world/particles``: Points2D/Points3D with radii (scene units) and colours, by group
  (``world.groups``, a dict name -> ids, if the world has one) or by speed.
- ``world/constraints``: one line segment per distance constraint, coloured by strain
  (grey at rest, red stretched, blue compressed; full colour at the constraint's
  ``break_strain``, or at ``strain_scale`` for unbreakable ones).
- ``world/broken``: the midpoints of the constraints that broke since the last logged frame.
- ``world/contacts`` (``contacts=True``): the midpoints of the overlapping particle pairs.
- ``world/colliders/<index>``: each collider, once, as static geometry.
- ``stats/...``: scalars per frame (contacts, max_penetration, max_strain, kinetic_energy,
  broken_constraints, time_ms/<stage>).

Every time-varying value is on two timelines: ``frame`` (a sequence) and ``sim_time``
(``frame * dt``, a duration). Frames are buffered and sent with rerun's columnar
``send_columns`` every ``flush_every`` logged frames (and at :meth:`Recorder.close`),
which costs a fraction of logging each frame with ``log``.
"""

from __future__ import annotations

import math
import os
import sys
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .metrics import ENGINE_SHAPES, in_engine

if TYPE_CHECKING:  # pragma: no cover
    from .world import World

__all__ = ["Recorder", "read_recording"]

_MAX_BUFFER_BYTES = 32 << 20          # flush earlier than flush_every when frames are big
_PARTICLE_COLOR = (225, 180, 95, 255)
_UNGROUPED_COLOR = (170, 170, 170, 255)
_COLLIDER_COLOR = (140, 145, 160, 255)
_BROKEN_COLOR = (255, 0, 200, 255)
_CONTACT_COLOR = (255, 235, 60, 255)
_AXIS_COLORS = ((230, 60, 60, 255), (60, 200, 60, 255), (70, 110, 240, 255))  # body x, y, z axes
_GROUP_PALETTE = np.array([
    (230, 120, 50), (70, 150, 230), (110, 200, 90), (215, 80, 150), (240, 205, 60),
    (150, 110, 220), (60, 200, 190), (200, 90, 70), (160, 160, 60), (120, 120, 200)], np.uint8)
# speed colour map: (position in [0, 1], r, g, b)
_SPEED_MAP = np.array([(0.0, 40, 60, 160), (0.35, 40, 170, 205), (0.7, 240, 220, 60), (1.0, 220, 40, 30)])
_STRAIN_REST = np.array([200.0, 200.0, 200.0])
_STRAIN_STRETCHED = np.array([230.0, 40.0, 40.0])
_STRAIN_COMPRESSED = np.array([40.0, 90.0, 230.0])


def _rerun():
    try:
        import rerun
    except ImportError as error:  # pragma: no cover - depends on the environment
        raise ImportError("verletpp.recording needs the rerun SDK: pip install rerun-sdk") from error
    return rerun


def _has_display() -> bool:
    """True where a viewer window can open: macOS and Windows, or DISPLAY / WAYLAND_DISPLAY set."""
    if sys.platform in ("darwin", "win32"):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


# --------------------------------------------------------------------- geometry helpers
def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else v


def _quaternion_from_matrix(r) -> np.ndarray:
    """xyzw unit quaternion of a 3x3 proper rotation matrix."""
    m = np.asarray(r, np.float64)
    trace = m[0, 0] + m[1, 1] + m[2, 2]
    if trace > 0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = [0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = [(m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s]
    q = np.array(q)
    return q / np.linalg.norm(q)


def _quaternion_z_to(direction) -> np.ndarray:
    """xyzw unit quaternion of the shortest rotation taking +z onto `direction`."""
    u = _unit(np.asarray(direction, np.float64))
    if not np.any(u):
        return np.array([0.0, 0.0, 0.0, 1.0])
    if u[2] < -1.0 + 1e-12:                      # opposite: half a turn about x
        return np.array([1.0, 0.0, 0.0, 0.0])
    q = np.array([-u[1], u[0], 0.0, 1.0 + u[2]])  # (z x u, 1 + z.u), normalised
    return q / np.linalg.norm(q)


def _rotation_matrix(rotation, dim: int) -> np.ndarray:
    """A shape group's rotation as a matrix: 2D from its angle, 3D from its xyzw quaternion."""
    r = np.atleast_1d(np.asarray(rotation, np.float64))
    if dim == 2:
        c, s = math.cos(r[0]), math.sin(r[0])
        return np.array([[c, -s], [s, c]])
    x, y, z, w = r
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _circle_2d(center, radius: float, segments: int = 64) -> np.ndarray:
    """Closed polygon (segments + 1, 2) on a circle."""
    a = np.linspace(0.0, 2.0 * math.pi, segments + 1)
    a[-1] = 0.0
    return np.asarray(center, np.float64) + radius * np.stack([np.cos(a), np.sin(a)], axis=1)


_CONTOUR_NODES = 512   # per axis, at most, where a 2D field is contoured
_VOXEL_NODES = 48      # per axis, at most, where a 3D field is drawn as voxels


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


def _oriented_box_outline_2d(center, half_extents, rotation) -> np.ndarray:
    c, h, r = (np.asarray(v, np.float64) for v in (center, half_extents, rotation))
    corners = np.array([(-1, -1), (1, -1), (1, 1), (-1, 1), (-1, -1)], np.float64) * h
    return c + corners @ r.T


def _plane_basis(normal) -> tuple[np.ndarray, np.ndarray]:
    n = _unit(np.asarray(normal, np.float64))
    helper = np.eye(3)[int(np.argmin(np.abs(n)))]
    a = _unit(np.cross(n, helper))
    return a, np.cross(n, a)


def _lookup_table(values: np.ndarray, stops: np.ndarray, colors: np.ndarray) -> np.ndarray:
    """(len(values), 4) uint8 RGBA: `colors` (rows of r, g, b) interpolated at `values` over `stops`."""
    out = np.full((len(values), 4), 255, np.uint8)
    for channel in range(3):
        out[:, channel] = np.rint(np.interp(values, stops, colors[:, channel]))
    return out


_LUT_SIZE = 256
_SPEED_LUT = _lookup_table(np.linspace(0.0, 1.0, _LUT_SIZE), _SPEED_MAP[:, 0], _SPEED_MAP[:, 1:])
_STRAIN_LUT = _lookup_table(np.linspace(-1.0, 1.0, _LUT_SIZE), np.array([-1.0, 0.0, 1.0]),
                            np.stack([_STRAIN_COMPRESSED, _STRAIN_REST, _STRAIN_STRETCHED]))


def _lut_index(t: np.ndarray, low: float) -> np.ndarray:
    """Index into a 256-entry table spanning [low, 1] (NaN counts as the low end)."""
    scaled = np.clip((np.asarray(t, np.float64) - low) * ((_LUT_SIZE - 1) / (1.0 - low)) + 0.5, 0, _LUT_SIZE - 1)
    scaled[np.isnan(scaled)] = 0.0
    return scaled.astype(np.intp)


def _speed_colors(t: np.ndarray) -> np.ndarray:
    """t = speed / speed_scale, clipped to [0, 1]: dark blue, cyan, yellow, red."""
    return _SPEED_LUT[_lut_index(t, 0.0)]


def _strain_colors(t: np.ndarray) -> np.ndarray:
    """t = strain / scale, clipped to [-1, 1]: compression blue, rest grey, stretch red."""
    return _STRAIN_LUT[_lut_index(t, -1.0)]


def _lookup(table: np.ndarray, query: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Index in `table` (unique ids) of each `query` id, and whether it is there at all."""
    if not len(table):
        return np.zeros(len(query), np.intp), np.zeros(len(query), bool)
    order = np.argsort(table, kind="stable")
    at = order[np.minimum(np.searchsorted(table, query, sorter=order), len(table) - 1)]
    return at, table[at] == query


# ------------------------------------------------------------------------ column buffer
class _ColumnBuffer:
    """Frames of component data, sent with one ``send_columns`` call per series.

    A series is one entity with one set of fields (e.g. particle positions every frame, or
    radii only when the particles change); each added frame holds ``length`` instances.
    """

    def __init__(self) -> None:
        self._series: dict[tuple, dict] = {}
        self._scalars: dict[str, tuple[list[int], list[float]]] = {}
        self.nbytes = 0

    def add(self, entity: str, archetype, frame: int, length: int, **fields: np.ndarray) -> None:
        key = (entity, archetype, tuple(sorted(fields)))
        series = self._series.get(key)
        if series is None:
            series = self._series[key] = {"frames": [], "lengths": [], "fields": {k: [] for k in fields}}
        series["frames"].append(frame)
        series["lengths"].append(length)
        for name, value in fields.items():
            series["fields"][name].append(value)
            self.nbytes += value.nbytes

    def add_scalar(self, entity: str, frame: int, value: float) -> None:
        frames, values = self._scalars.setdefault(entity, ([], []))
        frames.append(frame)
        values.append(float(value))

    def send(self, rec, rr, dt: float) -> None:
        def indexes(frames):
            f = np.asarray(frames, np.int64)
            return [rr.TimeColumn("frame", sequence=f), rr.TimeColumn("sim_time", duration=f * dt)]

        for (entity, archetype, _), series in self._series.items():
            data = {name: np.concatenate(parts) for name, parts in series["fields"].items()}
            columns = archetype.columns(**data).partition(series["lengths"])
            rec.send_columns(entity, indexes=indexes(series["frames"]), columns=columns)
        for entity, (frames, values) in self._scalars.items():
            rec.send_columns(entity, indexes=indexes(frames),
                             columns=rr.Scalars.columns(scalars=np.asarray(values, np.float64)))
        self._series.clear()
        self._scalars.clear()
        self.nbytes = 0

    def __len__(self) -> int:
        return sum(len(s["frames"]) for s in self._series.values()) + sum(len(f) for f, _ in self._scalars.values())


# ----------------------------------------------------------------------------- Recorder
class Recorder:
    """Records a :class:`~verletpp.World` frame by frame into a Rerun recording.

    Args:
        world: the world to record.
        path: the ``.rrd`` file to write (overwritten). Required unless ``stream`` is given or a
            viewer is spawned.
        stream: an existing ``rerun.RecordingStream`` to log into instead (its sinks are the
            caller's; :meth:`close` flushes it but does not disconnect it).
        every: log one frame in `every` (frame numbers that are multiples of it).
        app_id: rerun application id of the recording this Recorder creates.
        color_by: ``"group"`` (``world.groups``: dict name -> ids; one colour if absent) or
            ``"speed"`` (dark blue at rest to red at ``speed_scale`` m/s).
        contacts: also log the overlapping particle pairs' midpoints (``world/contacts``).
        spawn: also open a live viewer, if a display exists (DISPLAY / WAYLAND_DISPLAY on
            Linux); without one, warn and only write `path`. Never use it in tests.
        dt: seconds per frame, for the ``sim_time`` timeline (``frame * dt``).
        flush_every: logged frames buffered before they are sent (as columns).
        strain_scale: |strain| drawn in full colour for constraints that cannot break.
        speed_scale: speed (m/s) drawn in full colour with ``color_by="speed"``.
        plane_extent: half size of the drawn half-planes; None sizes them to the scene.

    Frames are numbered by call: each :meth:`record` uses the next number (0 first) unless
    given one. Attach with ``world.on_frame(recorder)``; call ``recorder.record()`` once
    before stepping to log the initial state as frame 0.
    """

    def __init__(self, world: "World", path: str | os.PathLike | None = None, *, stream: Any = None,
                 every: int = 1, app_id: str = "verletpp", color_by: str = "group", contacts: bool = False,
                 spawn: bool = False, dt: float = 1.0 / 60.0, flush_every: int = 120, strain_scale: float = 0.05,
                 speed_scale: float = 10.0, plane_extent: float | None = None) -> None:
        for name, value in (("every", every), ("flush_every", flush_every)):
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name} must be an integer >= 1, got {value!r}")
        if color_by not in ("group", "speed"):
            raise ValueError(f"color_by must be 'group' or 'speed', got {color_by!r}")
        for name, value in (("dt", dt), ("strain_scale", strain_scale), ("speed_scale", speed_scale)):
            if not (isinstance(value, (int, float, np.floating)) and math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be finite and > 0, got {value!r}")
        if plane_extent is not None and not (math.isfinite(plane_extent) and plane_extent > 0):
            raise ValueError(f"plane_extent must be finite and > 0, got {plane_extent!r}")

        rr = _rerun()
        self._rr = rr
        self.world = world
        self.path = None if path is None else Path(path)
        self.every = int(every)
        self.color_by = color_by
        self.contacts = bool(contacts)
        self.dt = float(dt)
        self.flush_every = int(flush_every)
        self.strain_scale = float(strain_scale)
        self.speed_scale = float(speed_scale)
        self._dim = int(world.dim)
        self._points = rr.Points2D if self._dim == 2 else rr.Points3D
        self._lines = rr.LineStrips2D if self._dim == 2 else rr.LineStrips3D
        self._arrows = rr.Arrows2D if self._dim == 2 else rr.Arrows3D

        if stream is not None:
            if path is not None or spawn:
                raise ValueError("with stream=, set up its sinks yourself: path and spawn are for a "
                                 "recording the Recorder creates")
            self._rec, self._owns_stream = stream, False
        else:
            viewer = False
            if spawn:
                viewer = _has_display()
                if not viewer:
                    warnings.warn("Recorder(spawn=True): no display (DISPLAY / WAYLAND_DISPLAY unset), "
                                  "not spawning a viewer" + (f"; writing {path} only" if path else ""),
                                  stacklevel=2)
            if path is None and not viewer:
                raise ValueError("Recorder needs path= (the .rrd file to write), stream=, or spawn=True "
                                 "with a display")
            self._rec, self._owns_stream = rr.RecordingStream(app_id), True
            if viewer:
                self._rec.spawn(connect=False)
                sinks = [rr.GrpcSink()] + ([rr.FileSink(str(path))] if path is not None else [])
                self._rec.set_sinks(*sinks)
            else:
                self._rec.save(str(path))

        self._buffer = _ColumnBuffer()
        self._buffered_frames = 0
        self._next_frame = 0
        self._logged_frames = 0
        self._closed = False
        self._particle_signature: tuple | None = None
        self._constraints_seen = False
        self._bodies_seen = False
        self._volumes_seen = False
        self._pending_broken: list[np.ndarray] = []
        self._reported_broken: set[int] = set()
        self._constraint_ids, self._constraint_pairs = self._constraint_table()
        self._collider_count = 0
        self._moved_colliders: set[int] = set()
        self._plane_extent = plane_extent if plane_extent is not None else self._scene_extent()
        if self._dim == 3:
            self._rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Y_UP, static=True)
        self._log_new_colliders()

    # ----------------------------------------------------------------- public API
    @property
    def stream(self):
        """The ``rerun.RecordingStream`` written to."""
        return self._rec

    @property
    def frame(self) -> int:
        """The frame number the next :meth:`record` call will use."""
        return self._next_frame

    @property
    def logged_frames(self) -> int:
        """How many frames were logged (calls that `every` did not skip)."""
        return self._logged_frames

    @property
    def closed(self) -> bool:
        return self._closed

    def record(self, frame: int | None = None) -> bool:
        """Logs the world's current state as `frame` (the next number when None).

        Returns True when the frame was logged, False when `every` skips it. Breaks of
        skipped frames are still counted and shown on the next logged frame.
        """
        if self._closed:
            raise RuntimeError("this Recorder is closed")
        if frame is None:
            frame = self._next_frame
        elif isinstance(frame, bool) or not isinstance(frame, (int, np.integer)) or frame < 0:
            raise ValueError(f"frame must be an integer >= 0, got {frame!r}")
        frame = int(frame)
        self._next_frame = frame + 1
        self._collect_broken()
        if frame % self.every:
            return False
        self._log_frame(frame)
        self._logged_frames += 1
        self._buffered_frames += 1
        if self._buffered_frames >= self.flush_every or self._buffer.nbytes >= _MAX_BUFFER_BYTES:
            self.flush()
        return True

    def log_rays(self, origins: Any, hits: dict, frame: int | None = None) -> None:
        """Logs rays and what they hit (``world.raycast``'s result) on `frame` (default: the
        last recorded one): ``world/rays`` from each origin to its hit (rays that hit nothing
        are left out) and ``world/ray_hits`` at the hit points, coloured by what was hit
        (particles as contacts, colliders as colliders)."""
        if self._closed:
            raise RuntimeError("this Recorder is closed")
        frame = max(self._next_frame - 1, 0) if frame is None else int(frame)
        o = np.asarray(origins, np.float32).reshape(-1, self._dim)
        hit = np.isfinite(hits["distance"])
        points = np.asarray(hits["point"], np.float32)[hit]
        strips = np.stack([o[hit], points], axis=1)
        colors = np.where((hits["particle"][hit] >= 0)[:, None], np.array(_CONTACT_COLOR, np.uint8),
                          np.array(_COLLIDER_COLOR, np.uint8)).astype(np.uint8)
        self._buffer.add("world/rays", self._lines, frame, len(strips), strips=strips, colors=colors)
        self._buffer.add("world/ray_hits", self._points, frame, len(points), positions=points, colors=colors)

    def __call__(self, world: "World") -> None:
        """``world.on_frame(recorder)`` hook: records a frame; does nothing once closed."""
        if world is not self.world:
            raise ValueError("this Recorder records another world")
        if not self._closed:
            self.record()

    def flush(self) -> None:
        """Sends the buffered frames now (as columns)."""
        if len(self._buffer):
            self._buffer.send(self._rec, self._rr, self.dt)
        self._buffered_frames = 0

    def close(self) -> None:
        """Sends what is buffered and, for a recording this Recorder made, finishes the file."""
        if self._closed:
            return
        self.flush()
        self._rec.flush()
        if self._owns_stream:
            self._rec.disconnect()
        self._closed = True

    def __enter__(self) -> "Recorder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        where = str(self.path) if self.path is not None else "stream"
        return (f"Recorder({where}, every={self.every}, logged_frames={self._logged_frames}, "
                f"{'closed' if self._closed else 'open'})")

    # ------------------------------------------------------------------- internals
    def _constraint_table(self) -> tuple[np.ndarray, np.ndarray]:
        """Constraint ids and their particle id pairs, to place constraints once they broke."""
        table = self.world.distance_constraints
        return table["ids"], table["pairs"]

    def _collect_broken(self) -> None:
        ids, _ = self.world.broken_constraints
        if len(ids):
            fresh = np.array([i for i in ids.tolist() if i not in self._reported_broken], np.int64)
            self._reported_broken.update(fresh.tolist())
            if len(fresh):
                self._pending_broken.append(fresh)

    def _scene_extent(self) -> float:
        points = [np.asarray(self.world.positions, np.float64).reshape(-1, self._dim)]
        for c in self.world.colliders:
            for key in ("center", "start", "end", "point"):
                if key in c:
                    points.append(np.asarray(c[key], np.float64).reshape(1, -1))
        allp = np.concatenate(points)
        span = float(np.max(np.ptp(allp, axis=0))) if len(allp) else 0.0
        return max(10.0, 2.0 * span)

    def _log_new_colliders(self) -> None:
        colliders = self.world.colliders
        for index in range(self._collider_count, len(colliders)):
            c = colliders[index]
            archetype = (self._sampled_archetype(index) if c["type"] in ENGINE_SHAPES else self._collider_archetype(c))
            self._rec.log(f"world/colliders/{index}", archetype, static=True)
        self._collider_count = len(colliders)

    def _log_collider_poses(self, frame: int) -> None:
        """Every collider that has left where it was added: its pose this frame, as the transform
        of its entity (the shape is logged once, in its own frame)."""
        for index in range(self._collider_count):
            m = self.world.collider_motion(index)
            rotation, pivot = np.asarray(m["rotation"], np.float64), np.asarray(m["pivot"], np.float64)
            translation = np.asarray(m["position"], np.float64) - rotation @ pivot
            if index not in self._moved_colliders:
                if np.array_equal(rotation, np.eye(self._dim)) and not np.any(translation):
                    continue
                self._moved_colliders.add(index)
            mat = np.eye(3)
            mat[:self._dim, :self._dim] = rotation
            shift = np.zeros(3)
            shift[:self._dim] = translation
            self._buffer.add(f"world/colliders/{index}", self._rr.Transform3D, frame, 1,
                             translation=shift[None].astype(np.float32), mat3x3=mat[None].astype(np.float32))

    def _sampled_archetype(self, index: int):
        """A sampled field or a composition, drawn from the engine's own distances: its zero
        contour in 2D, the voxels on its surface in 3D, on a grid over its bounds (a sampled
        field's own nodes where they are few enough)."""
        rr, color = self._rr, [_COLLIDER_COLOR]
        c = self.world.colliders[index]
        shape, at = in_engine(c)   # in its own frame: a moving one's pose is its entity's transform
        lo, hi = (np.asarray(b, np.float64) for b in shape.collider_bounds(at))
        extent = self._plane_extent
        lo, hi = np.clip(lo, -extent, extent), np.clip(hi, -extent, extent)
        limit = _CONTOUR_NODES if self._dim == 2 else _VOXEL_NODES
        counts = (np.minimum(np.asarray(c["values"].shape), limit) if c["type"] == "sampled"
                  else np.full(self._dim, limit))
        axes = [np.linspace(lo[k], hi[k], int(counts[k])) for k in range(self._dim)]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        d = shape.collider_distance(grid.reshape(-1, self._dim), at).reshape(grid.shape[:-1])
        if self._dim == 2:
            import contourpy

            lines = contourpy.contour_generator(axes[0], axes[1], d.T).lines(0.0)
            return rr.LineStrips2D([np.asarray(line, np.float32) for line in lines], colors=color)
        inside = d < 0
        padded = np.pad(inside, 1)   # beyond the grid counts as outside
        n0, n1, n2 = inside.shape
        neighbours = [padded[1 + a:1 + a + n0, 1 + b:1 + b + n1, 1 + e:1 + e + n2]
                      for a, b, e in ((-1, 0, 0), (1, 0, 0), (0, -1, 0), (0, 1, 0), (0, 0, -1), (0, 0, 1))]
        surface = inside & ~np.all(neighbours, axis=0)   # inside, with a neighbour outside
        step = np.array([(hi[k] - lo[k]) / max(len(axes[k]) - 1, 1) for k in range(3)])
        return rr.Boxes3D(centers=grid[surface].astype(np.float32), half_sizes=np.tile(step / 2, (int(surface.sum()), 1)),
                          colors=color)

    def _collider_archetype(self, c: dict):
        rr, kind, color = self._rr, c["type"], [_COLLIDER_COLOR]
        if self._dim == 2:
            if kind == "box":
                return rr.Boxes2D(centers=[c["center"]], half_sizes=[c["half_extents"]], colors=color)
            if kind == "oriented_box":
                strip = _oriented_box_outline_2d(c["center"], c["half_extents"], c["rotation"])
            elif kind == "sphere":
                strip = _circle_2d(c["center"], c["radius"])
            elif kind == "capsule":
                strip = _capsule_outline_2d(c["start"], c["end"], c["radius"])
            elif kind == "half_plane":
                n = _unit(np.asarray(c["normal"], np.float64))
                tangent = np.array([-n[1], n[0]])
                p = np.asarray(c["point"], np.float64)
                strip = np.stack([p - self._plane_extent * tangent, p + self._plane_extent * tangent])
            else:
                raise ValueError(f"cannot draw collider type {kind!r}")
            return rr.LineStrips2D([strip.astype(np.float32)], colors=color)
        if kind == "box":
            return rr.Boxes3D(centers=[c["center"]], half_sizes=[c["half_extents"]], colors=color)
        if kind == "oriented_box":
            q = _quaternion_from_matrix(c["rotation"])
            return rr.Boxes3D(centers=[c["center"]], half_sizes=[c["half_extents"]],
                              quaternions=[rr.Quaternion(xyzw=q)], colors=color)
        if kind == "sphere":
            r = float(c["radius"])
            return rr.Ellipsoids3D(centers=[c["center"]], half_sizes=[[r, r, r]], colors=color)
        if kind == "capsule":
            s, e = np.asarray(c["start"], np.float64), np.asarray(c["end"], np.float64)
            return rr.Capsules3D(lengths=[float(np.linalg.norm(e - s))], radii=[float(c["radius"])],
                                 translations=[s], quaternions=[rr.Quaternion(xyzw=_quaternion_z_to(e - s))],
                                 colors=color)
        if kind == "half_plane":
            a, b = _plane_basis(c["normal"])
            p, extent = np.asarray(c["point"], np.float64), self._plane_extent
            ticks = np.linspace(-extent, extent, 21)
            strips = [np.stack([p + t * a - extent * b, p + t * a + extent * b]) for t in ticks]
            strips += [np.stack([p + t * b - extent * a, p + t * b + extent * a]) for t in ticks]
            return rr.LineStrips3D(np.asarray(strips, np.float32), colors=color)
        raise ValueError(f"cannot draw collider type {kind!r}")

    def _group_colors(self, n: int) -> tuple[np.ndarray, np.ndarray | None]:
        groups = getattr(self.world, "groups", None)
        if not groups:
            return np.tile(np.array(_PARTICLE_COLOR, np.uint8), (n, 1)), None
        colors = np.tile(np.array(_UNGROUPED_COLOR, np.uint8), (n, 1))
        class_ids = np.zeros(n, np.uint16)
        ids = self.world.ids
        classes = [(0, "ungrouped", _UNGROUPED_COLOR)]
        for index, (name, members) in enumerate(groups.items()):
            color = tuple(int(v) for v in _GROUP_PALETTE[index % len(_GROUP_PALETTE)]) + (255,)
            classes.append((index + 1, str(name), color))
            rows, found = _lookup(ids, np.asarray(members, np.int64).reshape(-1))
            rows = rows[found]                               # drop ids no longer in the world
            colors[rows] = color
            class_ids[rows] = index + 1
        self._rec.log("world/particles", self._rr.AnnotationContext(classes), static=True)
        return colors, class_ids

    def _particle_properties(self, frame: int, n: int) -> None:
        """Logs radii (and group colours) when the particles or groups changed."""
        ids = self.world.ids
        groups = getattr(self.world, "groups", None)
        group_sig = None
        if self.color_by == "group" and groups:
            group_sig = (id(groups), tuple((name, np.size(members)) for name, members in groups.items()))
        signature = (n, int(ids[-1]) if n else -1, group_sig)
        if signature == self._particle_signature:
            return
        self._particle_signature = signature
        fields = {"radii": np.array(self.world.radii, np.float32, copy=True)}
        if self.color_by == "group":
            colors, class_ids = self._group_colors(n)
            fields["colors"] = colors
            if class_ids is not None:
                fields["class_ids"] = class_ids
        self._buffer.add("world/particles", self._points, frame, n, **fields)

    def _log_frame(self, frame: int) -> None:
        world, buf = self.world, self._buffer
        x = np.array(world.positions, np.float32, copy=True)   # never hand rerun the live view
        n = len(x)
        self._particle_properties(frame, n)
        v = world.velocities
        speed2 = np.einsum("ij,ij->i", v, v, dtype=np.float64)
        points = {"positions": x}
        if self.color_by == "speed":
            points["colors"] = _speed_colors(np.sqrt(speed2) / self.speed_scale)
        buf.add("world/particles", self._points, frame, n, **points)

        # constraints, coloured by strain
        table = world.distance_constraints
        visible = ~table["long_range"]                     # long-range attachments are not links
        rows = world.rows(table["pairs"][visible].reshape(-1)).reshape(-1, 2)
        max_strain = 0.0
        if len(rows) or self._constraints_seen:
            self._constraints_seen = True
            strains = world.constraint_strains()[visible]
            scale = np.where(table["break_strain"][visible] > 0, table["break_strain"][visible], self.strain_scale)
            strips = x[rows.astype(np.intp)] if len(rows) else np.zeros((0, 2, self._dim), np.float32)
            buf.add("world/constraints", self._lines, frame, len(rows),
                    strips=strips, colors=_strain_colors(strains / scale))
            if len(strains):
                max_strain = float(np.max(np.abs(strains)))

        # constraints broken since the last logged frame, at the midpoint of their particles
        broken = np.concatenate(self._pending_broken) if self._pending_broken else np.zeros(0, np.int64)
        self._pending_broken.clear()
        if self._constraints_seen:
            midpoints = self._broken_midpoints(broken, x)
            buf.add("world/broken", self._points, frame, len(midpoints), positions=midpoints,
                    colors=np.tile(np.array(_BROKEN_COLOR, np.uint8), (len(midpoints), 1)))
            buf.add_scalar("stats/broken_constraints", frame, len(broken))
        self._constraint_ids, self._constraint_pairs = table["ids"], table["pairs"]

        self._log_bodies(frame)

        if self.contacts:
            pairs = world.rows(world.find_contacts("grid").reshape(-1)).astype(np.intp).reshape(-1, 2)
            mid = (0.5 * (x[pairs[:, 0]] + x[pairs[:, 1]])).astype(np.float32)
            buf.add("world/contacts", self._points, frame, len(mid), positions=mid,
                    colors=np.tile(np.array(_CONTACT_COLOR, np.uint8), (len(mid), 1)))

        stats = world.stats
        if stats["colliders"] > self._collider_count:
            self._log_new_colliders()
        self._log_collider_poses(frame)
        penetration = 0.0
        if n and stats["colliders"]:
            r = world.radii
            penetration = max(0.0, float(np.max((r - world.collider_distance(x)) / r)))
        inverse_mass = world.inverse_masses
        free = inverse_mass > 0                                  # kinematic particles have none
        kinetic = 0.5 * float(np.sum(speed2[free] / inverse_mass[free]))
        buf.add_scalar("stats/contacts", frame, stats["contacts"])
        buf.add_scalar("stats/max_penetration", frame, penetration)
        buf.add_scalar("stats/max_strain", frame, max_strain)
        buf.add_scalar("stats/kinetic_energy", frame, kinetic)
        for stage, ms in stats["time_ms"].items():
            buf.add_scalar(f"stats/time_ms/{stage}", frame, ms)

    def _log_bodies(self, frame: int) -> None:
        """Shape groups as their body axes (arrows from the centre of mass, as long as the
        body's extent along them), and the largest area/volume error of the volume constraints."""
        world, buf = self.world, self._buffer
        groups = world.shape_groups
        ids, centers, rotations = groups["ids"], groups["centers"], groups["rotations"]
        if len(ids) or self._bodies_seen:
            self._bodies_seen = True
            # Rest offsets are in the body's frame: their largest |coordinate| per axis is the
            # body's half extent along that axis.
            extent = np.array([np.abs(part).max(axis=0) for part in groups["rest_offsets"]]
                              if len(ids) else np.zeros((0, self._dim)), np.float32)
            axes = np.stack([_rotation_matrix(r, self._dim) for r in rotations]) if len(ids) else \
                np.zeros((0, self._dim, self._dim))
            # Columns of each rotation are the body's axes in world space.
            vectors = (np.swapaxes(axes, 1, 2) * extent[:, :, None]).reshape(-1, self._dim).astype(np.float32)
            origins = np.repeat(centers, self._dim, axis=0).astype(np.float32)
            colors = np.tile(np.array(_AXIS_COLORS[:self._dim], np.uint8), (len(ids), 1))
            buf.add("world/bodies", self._arrows, frame, len(vectors), origins=origins, vectors=vectors, colors=colors)
        volumes = world.volume_constraints
        rest, pressure = volumes["rest_volume"], volumes["pressure"]
        if len(rest) or self._volumes_seen:
            self._volumes_seen = True
            target = rest * pressure
            error = float(np.abs(world.enclosed_volumes() / target - 1).max()) if len(rest) else 0.0
            buf.add_scalar("stats/max_volume_error", frame, error)

    def _broken_midpoints(self, broken: np.ndarray, x: np.ndarray) -> np.ndarray:
        """Midpoints of broken constraints whose particles are known and still exist."""
        empty = np.zeros((0, self._dim), np.float32)
        if not len(broken) or not len(self._constraint_ids):
            return empty
        where, known = _lookup(self._constraint_ids, broken)
        pairs = self._constraint_pairs[where[known]]
        rows, alive = _lookup(self.world.ids, pairs.ravel())
        rows = rows.reshape(-1, 2)[np.all(alive.reshape(-1, 2), axis=1)]
        if not len(rows):
            return empty
        return (0.5 * (x[rows[:, 0]] + x[rows[:, 1]])).astype(np.float32)


# --------------------------------------------------------------------------- reading back
def _list_rows(column) -> list[np.ndarray | None]:
    """Each row of an arrow list column as a numpy array (None for a null row)."""
    import pyarrow as pa

    offsets = column.offsets.to_numpy()
    valid = ~column.is_null().to_numpy(zero_copy_only=False)
    inner = column.values
    if pa.types.is_fixed_size_list(inner.type):
        flat = inner.flatten().to_numpy(zero_copy_only=False).reshape(-1, inner.type.list_size)
    elif pa.types.is_list(inner.type) or pa.types.is_large_list(inner.type):
        # one more level (e.g. line strips): rows hold object arrays of per-instance arrays
        flat = np.empty(len(inner), object)
        flat[:] = _list_rows(inner)
    else:
        flat = inner.to_numpy(zero_copy_only=False)
    return [flat[offsets[i]:offsets[i + 1]] if valid[i] else None for i in range(len(column))]


def read_recording(path: str | os.PathLike) -> dict:
    """Reads an ``.rrd`` file back with rerun's own reader (``rerun.chunk.RrdReader``).

    Returns a dict:

    - ``entities``: set of entity paths (``"world/particles"``, ``"stats/contacts"``, ...),
      ``static_entities`` the subset logged as static data.
    - ``components``: entity -> set of component names (``"Points2D:positions"``, ...).
    - ``timelines``: set of timeline names.
    - ``frames``: number of distinct values on the ``frame`` timeline; ``frame_values`` them, sorted.
    - ``static``: entity -> {component: the array of its last static row} (e.g. collider shapes;
      line strips come as an object array of (points, dim) arrays).
    - ``points``: entity -> {frame: (K, dim) float32 array} for every entity with positions
      (``world/particles``, ``world/broken``, ``world/contacts``).
    - ``positions``: frame -> (N, dim) float32 array of ``world/particles`` (``points`` of it).
    - ``counts``: entity -> {frame: number of points or line strips logged}.
    - ``scalars``: entity -> {frame: value} for every ``Scalars`` entity.
    - ``sim_time``: frame -> seconds on the ``sim_time`` timeline.
    """
    rr = _rerun()
    try:
        from rerun.chunk import RrdReader   # the reader of rerun-sdk 0.41 - 0.46
    except ImportError:
        raise ImportError(f"read_recording needs rerun.chunk.RrdReader, which rerun-sdk {rr.__version__} "
                          "does not have: pip install 'rerun-sdk>=0.41,<0.47'") from None

    out: dict[str, Any] = {"entities": set(), "static_entities": set(), "components": {}, "timelines": set(),
                           "static": {}, "points": {}, "counts": {}, "scalars": {}, "sim_time": {}}
    frames: set[int] = set()
    for chunk in RrdReader(str(path)).stream().to_chunks():
        entity = chunk.entity_path.lstrip("/")
        if entity.startswith("__"):                 # recording properties
            continue
        out["entities"].add(entity)
        batch = chunk.to_record_batch()
        data = [f.name for f in batch.schema if (f.metadata or {}).get(b"rerun:kind") == b"data"]
        out["components"].setdefault(entity, set()).update(data)
        if chunk.is_static:
            out["static_entities"].add(entity)
            for name in data:
                rows = [r for r in _list_rows(batch.column(name)) if r is not None]
                if rows:
                    out["static"].setdefault(entity, {})[name] = rows[-1]
            continue
        out["timelines"].update(chunk.timeline_names)
        if "frame" not in batch.schema.names:
            continue
        chunk_frames = batch.column("frame").to_numpy().astype(np.int64).tolist()
        frames.update(chunk_frames)
        if "sim_time" in batch.schema.names:
            ns = batch.column("sim_time").to_numpy().astype("timedelta64[ns]").astype(np.int64)
            out["sim_time"].update(zip(chunk_frames, (ns / 1e9).tolist()))
        for name in data:
            component = name.split(":", 1)[-1]
            if component not in ("positions", "origins", "strips", "scalars"):
                continue
            rows = _list_rows(batch.column(name))
            for frame, value in zip(chunk_frames, rows):
                if value is None:
                    continue
                if component == "scalars":
                    out["scalars"].setdefault(entity, {})[frame] = float(value[0])
                    continue
                out["counts"].setdefault(entity, {})[frame] = len(value)
                if component in ("positions", "origins"):
                    out["points"].setdefault(entity, {})[frame] = np.asarray(value, np.float32)
    out["positions"] = out["points"].get("world/particles", {})
    out["frame_values"] = sorted(frames)
    out["frames"] = len(frames)
    return out
