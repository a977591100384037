"""Reading a ``.rrd`` file back: what a :class:`~verletpp.recording.Recorder` wrote, as plain
Python and numpy data, for tests and for analysis without the viewer.

Like the recorder, it imports rerun (and pyarrow, which rerun brings) only when called.

>>> from verletpp.recording_reader import read_recording
>>> read_recording("run.rrd")["frames"]   # doctest: +SKIP
601
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

__all__ = ["read_recording"]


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
    from .recording import _rerun   # here, not at the top: recording imports this module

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
