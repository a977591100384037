"""Side-by-side runs of a scene in verletpp and in pymunk (Chipmunk2D).

:func:`build_pymunk` turns a 2D :class:`~verletpp.scenes.Scene` into a ``pymunk.Space`` with the
same particles (masses, radii, pinned ends), distance constraints (``PinJoint``, or
``DampedSpring`` for compliant ones), static colliders and contact materials.
:func:`run_side_by_side` steps both, times every frame and measures both after every frame
with :mod:`verletpp.metrics`, so both engines are judged by the same code.

pymunk is imported inside the functions that need it, so ``import verletpp`` stays light.
The twin itself (:func:`build_pymunk`, :class:`PymunkScene`, and how its model differs from
verletpp's) lives in :mod:`verletpp.pymunk_twin`.
"""

from __future__ import annotations

import time

import numpy as np

# The metrics lived here before verletpp.metrics, and the twin before verletpp.pymunk_twin:
# their old names stay importable from here.
from .metrics import (ENGINE_SHAPES, History, close_pairs, collider_bounds, collider_sdf, in_engine, quality,
                      world_quality)
from .pymunk_twin import PymunkScene, build_pymunk
from .scenes import scene_masses, scene_rest_lengths

__all__ = ["run_side_by_side",
           # the re-exported old names (listing them here also tells linters they are used)
           "PymunkScene", "build_pymunk", "scene_masses", "scene_rest_lengths", "ENGINE_SHAPES", "History",
           "close_pairs", "collider_bounds", "collider_sdf", "in_engine", "quality", "world_quality"]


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
