"""Fixed steps in a variable-rate game loop, and smooth drawing between them.

A game renders at whatever rate it gets and the physics steps at a fixed one: `advance`
turns the real time since the last call into whole fixed frames (an accumulator, capped so
that a slow frame cannot snowball into ever more physics per frame: the "spiral of death")
and returns the fraction of a frame left over; `interpolated_positions(alpha)` draws the
world that far between its last two frames, so motion looks smooth at any render rate.
"""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt


class GameLoop:
    """Mixed into World: the accumulator and the last frame's start."""

    _accumulator: float = 0.0
    _frame_start: np.ndarray | None = None            # positions before the last frame
    _frame_start_rotations: np.ndarray | None = None  # shape-group rotations then

    def advance(self, real_seconds: float, dt: float = 1 / 60, max_frames: int = 5) -> float:
        """Runs as many fixed frames of `dt` as fit into the time accumulated so far (this
        call's `real_seconds` added), at most `max_frames` (the rest of a long stall is
        dropped), and returns alpha in [0, 1): the leftover time in frames, for
        :meth:`interpolated_positions`."""
        if not (isinstance(real_seconds, (int, float, np.floating)) and math.isfinite(real_seconds) and real_seconds >= 0):
            raise ValueError(f"real_seconds must be a finite number >= 0, got {real_seconds!r}")
        if not (isinstance(dt, (int, float, np.floating)) and math.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        if not isinstance(max_frames, (int, np.integer)) or max_frames < 1:
            raise ValueError(f"max_frames must be an integer >= 1, got {max_frames!r}")
        accumulated = self._accumulator + float(real_seconds)
        frames = int(accumulated // dt)
        if frames > max_frames:            # a stall: run the cap, keep less than a frame
            frames, accumulated = int(max_frames), max_frames * dt + math.fmod(accumulated, dt)
        if frames:
            self.step(dt, frames - 1)      # type: ignore[attr-defined]
            self._frame_start = np.array(self.positions)                 # type: ignore[attr-defined]
            groups = self.shape_groups                                   # type: ignore[attr-defined]
            self._frame_start_rotations = np.array(groups["rotations"]) if len(groups["ids"]) else None
            self.step(dt, 1)               # type: ignore[attr-defined]
        self._accumulator = accumulated - frames * dt
        return min(max(self._accumulator / dt, 0.0), math.nextafter(1.0, 0.0))

    def interpolated_positions(self, alpha: float, out: npt.NDArray[np.float32] | None = None) -> npt.NDArray[np.float32]:
        """(N, dim) positions `alpha` of the way from the last frame's start to its end:
        x_start + alpha (x_end - x_start), exactly x_start at 0 and x_end at 1. Written into `out` (an (N, dim)
        float32 array) when given, without allocating. Before any frame of :meth:`advance`, or
        when particles were added or removed since, it is the current positions."""
        alpha = _alpha(alpha)
        current = self.positions                                         # type: ignore[attr-defined]
        if out is None:
            out = np.empty(current.shape, np.float32)
        elif not (isinstance(out, np.ndarray) and out.dtype == np.float32 and out.shape == current.shape
                  and out.flags.c_contiguous and out.flags.writeable):
            raise ValueError(f"out must be a writeable C-contiguous float32 array of shape {current.shape}")
        start = self._frame_start
        if start is None or start.shape != current.shape:
            np.copyto(out, current)
            return out
        if alpha == 1.0:
            np.copyto(out, current)
            return out
        np.subtract(current, start, out=out)
        out *= np.float32(alpha)
        out += start
        return out

    def interpolated_rotations(self, alpha: float) -> npt.NDArray[np.float32]:
        """Shape-group rotations blended the same way: 2D angles along the shorter way round,
        3D quaternions (x, y, z, w) by normalised linear interpolation on the nearer sign."""
        alpha = _alpha(alpha)
        current = np.asarray(self.shape_groups["rotations"], np.float32)  # type: ignore[attr-defined]
        start = self._frame_start_rotations
        if start is None or start.shape != current.shape:
            return current.copy()
        if current.ndim == 1:
            turn = np.remainder(current - start + np.pi, 2 * np.pi) - np.pi
            return (start + np.float32(alpha) * turn).astype(np.float32)
        sign = np.where(np.sum(start * current, axis=1, keepdims=True) < 0, -1.0, 1.0)
        blend = (1.0 - alpha) * start + alpha * sign * current
        return (blend / np.linalg.norm(blend, axis=1, keepdims=True)).astype(np.float32)


def _alpha(alpha: float) -> float:
    if not (isinstance(alpha, (int, float, np.floating)) and 0.0 <= alpha <= 1.0):
        raise ValueError(f"alpha must be a number in [0, 1], got {alpha!r}")
    return float(alpha)
