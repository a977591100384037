"""Recording a World with Rerun: a ``.rrd`` file to replay, or a live viewer.

Only this module, the collider drawing it uses (:mod:`verletpp.collider_drawing`) and the
reader (:mod:`verletpp.recording_reader`, whose :func:`read_recording` is importable from here
too) use rerun (``pip install rerun-sdk``), and they import it lazily, when a :class:`Recorder`
is made or :func:`read_recording` is called: ``import verletpp`` and ``import
verletpp.recording`` never import it.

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

from .collider_drawing import COLLIDER_COLOR, collider_archetype
from .metrics import judged_particles, motion, penetration, volume_error
from .recording_reader import read_recording
from .rotation import rotation_matrix

if TYPE_CHECKING:  # pragma: no cover
    from .world import World

__all__ = ["Recorder", "read_recording"]

_MAX_BUFFER_BYTES = 32 << 20          # flush earlier than flush_every when frames are big
_PARTICLE_COLOR = (225, 180, 95, 255)
_UNGROUPED_COLOR = (170, 170, 170, 255)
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


# ---------------------------------------------------------------------- colour maps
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
                          np.array(COLLIDER_COLOR, np.uint8)).astype(np.uint8)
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
            self._rec.log(f"world/colliders/{index}", collider_archetype(self._rr, c, self._dim, self._plane_extent),
                          static=True)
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
        points = {"positions": x}
        if self.color_by == "speed":
            speed2 = np.einsum("ij,ij->i", v, v, dtype=np.float64)
            points["colors"] = _speed_colors(np.sqrt(speed2) / self.speed_scale)
        buf.add("world/particles", self._points, frame, n, **points)

        # constraints, coloured by strain
        table = world.distance_constraints                 # links only: attachments are not drawn
        rows = world.rows(table["pairs"].reshape(-1)).reshape(-1, 2)
        max_strain = 0.0
        if len(rows) or self._constraints_seen:
            self._constraints_seen = True
            strains = world.constraint_strains()
            scale = np.where(table["break_strain"] > 0, table["break_strain"], self.strain_scale)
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
        deepest = 0.0
        if n and stats["colliders"]:
            # The engine's distances, to the colliders where they are now (metrics.quality's
            # numpy ones are to where they were added); judged as metrics judges them.
            judged = judged_particles(x, world.kinematic)
            deepest = penetration(world.radii[judged], world.collider_distance(x[judged]))
        kinetic, _ = motion(v, world.masses, world.kinematic)
        buf.add_scalar("stats/contacts", frame, stats["contacts"])
        buf.add_scalar("stats/max_penetration", frame, deepest)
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
            axes = np.stack([rotation_matrix(r, self._dim) for r in rotations]) if len(ids) else \
                np.zeros((0, self._dim, self._dim))
            # Columns of each rotation are the body's axes in world space.
            vectors = (np.swapaxes(axes, 1, 2) * extent[:, :, None]).reshape(-1, self._dim).astype(np.float32)
            origins = np.repeat(centers, self._dim, axis=0).astype(np.float32)
            colors = np.tile(np.array(_AXIS_COLORS[:self._dim], np.uint8), (len(ids), 1))
            buf.add("world/bodies", self._arrows, frame, len(vectors), origins=origins, vectors=vectors, colors=colors)
        if len(world.volume_constraints["rest_volume"]) or self._volumes_seen:
            self._volumes_seen = True
            error = volume_error(world) or 0.0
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
