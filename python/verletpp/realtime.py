"""`verletpp demo --realtime`: a scene drawn live at whatever rate the screen gets, the physics
at its fixed 60 Hz in between (World.advance), each drawing blended between the last two
physics frames (World.interpolated_positions into one preallocated buffer).

Without a display (no DISPLAY, or matplotlib's file-only backend) the same loop draws into an
offscreen canvas, so the figures it prints (drawings per second, physics frames, the spread
of alpha) still say how the loop behaves.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from .scenes import read_scene


def run(scene: str = "reference", seconds: float = 10.0, max_frames: int = 5,
        clock: Callable[[], float] = time.perf_counter, display: bool | None = None) -> dict[str, Any]:
    """Runs `scene` live for `seconds` of wall time; returns what happened: ``drawings``,
    ``frames`` (physics frames run), ``elapsed`` (s), ``alphas`` (one per drawing) and
    ``interactive`` (whether a window showed it)."""
    import matplotlib

    if display is None:
        display = bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))
    if not display:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.collections import EllipseCollection

    description = read_scene(scene)
    world = description.build()
    dt = description.frame_dt
    positions = np.array(world.positions)
    drawn = np.empty_like(positions)                    # the blend lands here, every drawing
    diameters = 2.0 * np.asarray(world.radii, np.float64)
    figure, axes = plt.subplots(figsize=(8, 6))
    axes.set_aspect("equal")
    lo, hi = positions.min(axis=0) - 1.0, positions.max(axis=0) + 1.0
    axes.set_xlim(lo[0], hi[0])
    axes.set_ylim(lo[1], hi[1] + 2.0)
    axes.set_title(f"{description.name}: physics at {1 / dt:.0f} Hz, drawn as fast as it goes")
    spheres = EllipseCollection(diameters, diameters, np.zeros_like(diameters), units="xy",
                                offsets=positions[:, :2], offset_transform=axes.transData,
                                facecolors="tab:blue", edgecolors="none")
    axes.add_collection(spheres)
    interactive = display and matplotlib.get_backend().lower() != "agg"
    if interactive:
        plt.show(block=False)
    frames, alphas = [0], []
    world.on_frame(lambda _: frames.__setitem__(0, frames[0] + 1))
    start = last = clock()
    while clock() - start < seconds and (not interactive or plt.fignum_exists(figure.number)):
        now = clock()
        alpha = world.advance(now - last, dt=dt, max_frames=max_frames)
        last = now
        world.interpolated_positions(alpha, out=drawn)
        spheres.set_offsets(drawn[:, :2])
        alphas.append(alpha)
        if interactive:
            plt.pause(0.001)
        else:
            figure.canvas.draw()
    elapsed = clock() - start
    plt.close(figure)
    return {"drawings": len(alphas), "frames": frames[0], "elapsed": elapsed, "alphas": np.array(alphas),
            "interactive": interactive}
