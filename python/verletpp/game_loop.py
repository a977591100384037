"""Fixed steps in a variable-rate game loop, and smooth drawing between them.

A game renders at whatever rate it gets and the physics steps at a fixed one: `advance`
turns the real time since the last call into whole fixed frames (an accumulator, capped so
that a slow frame cannot snowball into ever more physics per frame: the "spiral of death")
and returns the fraction of a frame left over; `interpolated_positions(alpha)` draws the
world that far between its last two frames, so motion looks smooth at any render rate.
The accumulator, the frame start and the blends are the core's (World::advance and its
parts in cpp/src/world_game_loop.cpp); here the frames go through World.step, so that frame
callbacks run for each.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt


class GameLoop:
    """Mixed into World."""

    def advance(self, real_seconds: float, dt: float = 1 / 60, max_frames: int = 5) -> float:
        """Runs as many fixed frames of `dt` as fit into the time accumulated so far (this
        call's `real_seconds` added), at most `max_frames` (the rest of a long stall is
        dropped), and returns alpha in [0, 1): the leftover time in frames, for
        :meth:`interpolated_positions`."""
        core = self._core                                                # type: ignore[attr-defined]
        frames = core.take_frames(_number(real_seconds, "real_seconds"), _number(dt, "dt"),
                                  _integer(max_frames, "max_frames"))
        if frames:
            self.step(dt, frames - 1)                                    # type: ignore[attr-defined]
            core.note_frame_start()
            self.step(dt, 1)                                             # type: ignore[attr-defined]
        return float(core.frame_fraction(float(dt)))

    def interpolated_positions(self, alpha: float, out: npt.NDArray[np.float32] | None = None) -> npt.NDArray[np.float32]:
        """(N, dim) positions `alpha` of the way from the last frame's start to its end:
        x_start + alpha (x_end - x_start), exactly x_start at 0 and x_end at 1. Written into `out` (an (N, dim)
        float32 array) when given, without allocating. Before any frame of :meth:`advance`, or
        when particles were added or removed since, it is the current positions."""
        return self._core.interpolated_positions(_number(alpha, "alpha"), out)  # type: ignore[attr-defined]

    def interpolated_rotations(self, alpha: float) -> npt.NDArray[np.float32]:
        """Shape-group rotations blended the same way: 2D angles along the shorter way round,
        3D quaternions (x, y, z, w) by normalised linear interpolation on the nearer sign."""
        return self._core.interpolated_rotations(_number(alpha, "alpha"), None)  # type: ignore[attr-defined]


def _number(value: float, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ValueError(f"{name} must be a number, got {value!r}")
    return float(value)


def _integer(value: int, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        raise ValueError(f"{name} must be an integer, got {value!r}")
    return int(value)
