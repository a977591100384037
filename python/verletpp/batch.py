"""Many worlds of one layout stepped by one call: `Batch` and `rollout`.

A batch steps its worlds in parallel over worlds (each world on one thread, with the GIL
released), so every world's bits are exactly those it gets stepped alone. Per-world
parameters come from arrays; stacked state comes back as (N, P, D) arrays.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt

from . import _core
from .world import World


class Batch:
    """N worlds with the same dimension and particle count (N copies of a scene, or N
    scenes whose arrays have the same shapes).

    ``threads`` is how many threads step the batch (0 = all); results never depend on it.
    Each world stays a full :class:`World` (``batch[k]``) for anything the batch does not
    cover; a world may be edited between steps as long as its particle count stays.
    """

    def __init__(self, worlds: Iterable[World], threads: int = 0) -> None:
        self._worlds = list(worlds)
        if not self._worlds:
            raise ValueError("worlds must hold at least one World")
        for k, world in enumerate(self._worlds):
            if not isinstance(world, World):
                raise TypeError(f"worlds[{k}] must be a verletpp.World, got {type(world).__name__}")
            if world.dim != self._worlds[0].dim or len(world) != len(self._worlds[0]):
                raise ValueError(f"worlds[{k}] is {world.dim}D with {len(world)} particles, worlds[0] is "
                                 f"{self._worlds[0].dim}D with {len(self._worlds[0])}: a batch needs one layout")
        if len({id(w) for w in self._worlds}) != len(self._worlds):
            raise ValueError("worlds must be distinct World objects")
        self.threads = int(threads)
        self._step = _core.step_worlds_2d if self.dim == 2 else _core.step_worlds_3d

    @classmethod
    def copies(cls, world: World, n: int, threads: int = 0) -> Batch:
        """n independent copies of `world` (from one snapshot: the same bits in each)."""
        if not isinstance(n, (int, np.integer)) or n < 1:
            raise ValueError(f"n must be an integer >= 1, got {n!r}")
        data = world.snapshot()
        return cls([World.from_snapshot(data, threads=1) for _ in range(int(n))], threads=threads)

    def __len__(self) -> int:
        return len(self._worlds)

    def __getitem__(self, k: int) -> World:
        return self._worlds[k]

    def __iter__(self):
        return iter(self._worlds)

    @property
    def dim(self) -> int:
        return self._worlds[0].dim

    @property
    def particle_count(self) -> int:
        return len(self._worlds[0])

    def step(self, dt: float = 1 / 60, frames: int = 1) -> None:
        """Advances every world `frames` frames of `dt` seconds. Callbacks registered on the
        worlds (on_frame, on_events) do not run inside a batch step."""
        self._run(dt, frames)

    def _run(self, dt: float, frames: int, positions: np.ndarray | None = None,
             velocities: np.ndarray | None = None) -> None:
        if not (isinstance(dt, (int, float, np.floating)) and np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be a finite number > 0, got {dt!r}")
        if not isinstance(frames, (int, np.integer)) or frames < 0:
            raise ValueError(f"frames must be an integer >= 0, got {frames!r}")
        self._step([w._core for w in self._worlds], float(dt), int(frames), self.threads, positions, velocities)

    # ----------------------------------------------------------------- stacked state
    @property
    def positions(self) -> npt.NDArray[np.float32]:
        """(N, P, D) positions, a copy (each world's own array is ``batch[k].positions``)."""
        return np.stack([w.positions for w in self._worlds])

    @property
    def velocities(self) -> npt.NDArray[np.float32]:
        """(N, P, D) velocities in m/s, a copy."""
        return np.stack([w.velocities for w in self._worlds])

    def set_positions(self, positions: npt.ArrayLike, worlds: Sequence[int] | None = None) -> None:
        """Writes (N, P, D) positions (or (len(worlds), P, D) for the chosen worlds); velocities are kept."""
        chosen, values = self._per_world(positions, worlds, (self.particle_count, self.dim), "positions")
        for k, value in zip(chosen, values):
            self._worlds[k].positions[...] = value

    def set_velocities(self, velocities: npt.ArrayLike, worlds: Sequence[int] | None = None) -> None:
        """Writes (N, P, D) velocities in m/s (or the chosen worlds')."""
        chosen, values = self._per_world(velocities, worlds, (self.particle_count, self.dim), "velocities")
        for k, value in zip(chosen, values):
            self._worlds[k].set_velocities(value)

    def state_hashes(self) -> npt.NDArray[np.uint64]:
        """(N,) each world's state_hash()."""
        return np.array([w.state_hash() for w in self._worlds], dtype=np.uint64)

    # ----------------------------------------------------------------- per-world parameters
    def set_gravity(self, gravity: npt.ArrayLike, worlds: Sequence[int] | None = None) -> None:
        """(N, D) gravity per world (or one (D,) vector for all, or rows for the chosen worlds)."""
        chosen, values = self._per_world(gravity, worlds, (self.dim,), "gravity")
        for k, value in zip(chosen, values):
            self._worlds[k].gravity = value

    def set_material(self, index: int, friction: npt.ArrayLike | None = None, restitution: npt.ArrayLike | None = None,
                     worlds: Sequence[int] | None = None) -> None:
        """Material `index` per world: friction and restitution as (N,) arrays (or scalars)."""
        chosen = self._chosen(worlds)
        count = len(chosen)
        f = None if friction is None else np.broadcast_to(np.asarray(friction, np.float64), (count,))
        e = None if restitution is None else np.broadcast_to(np.asarray(restitution, np.float64), (count,))
        for j, k in enumerate(chosen):
            self._worlds[k].set_material(index, friction=None if f is None else float(f[j]),
                                         restitution=None if e is None else float(e[j]))

    def set_pin_targets(self, pin_ids: npt.ArrayLike, targets: npt.ArrayLike, worlds: Sequence[int] | None = None) -> None:
        """Targets (N, K, D) for pins `pin_ids` (K ids) in each world (or the chosen worlds)."""
        ids = np.atleast_1d(np.asarray(pin_ids))
        chosen, values = self._per_world(targets, worlds, (len(ids), self.dim), "targets")
        for k, value in zip(chosen, values):
            self._worlds[k].set_pin_targets(ids, value)

    def restore(self, data: bytes, worlds: Sequence[int] | None = None) -> None:
        """Resets the chosen worlds (all by default) to a snapshot (World.restore)."""
        for k in self._chosen(worlds):
            self._worlds[k].restore(data)

    # ----------------------------------------------------------------- helpers
    def _chosen(self, worlds: Sequence[int] | None) -> list[int]:
        if worlds is None:
            return list(range(len(self)))
        chosen = [int(k) for k in np.atleast_1d(np.asarray(worlds))]
        for k in chosen:
            if not -len(self) <= k < len(self):
                raise IndexError(f"worlds holds {k}, the batch has {len(self)} worlds")
        return chosen

    def _per_world(self, values: npt.ArrayLike, worlds: Sequence[int] | None, shape: tuple[int, ...],
                   name: str) -> tuple[list[int], np.ndarray]:
        chosen = self._chosen(worlds)
        array = np.asarray(values, dtype=np.float64)
        if array.shape == shape:
            array = np.broadcast_to(array, (len(chosen), *shape))
        if array.shape != (len(chosen), *shape):
            raise ValueError(f"{name} must have shape {(len(chosen), *shape)} (or {shape} for every world), "
                             f"got {array.shape}")
        return chosen, array


def rollout(world_or_batch: World | Batch, frames: int, dt: float = 1 / 60,
            record: Sequence[str] = ("positions",)) -> dict[str, npt.NDArray[np.float32]]:
    """Steps `frames` frames and returns what `record` names ("positions", "velocities") after
    each frame, as (N, T, P, D) float32 arrays (N = 1 for a World), written by the engine
    with the GIL released: the one call a sweep or a training set needs."""
    batch = world_or_batch if isinstance(world_or_batch, Batch) else Batch([world_or_batch], threads=1)
    unknown = set(record) - {"positions", "velocities"}
    if unknown:
        raise ValueError(f"record may name 'positions' and 'velocities', got {sorted(unknown)}")
    if not isinstance(frames, (int, np.integer)) or frames < 0:
        raise ValueError(f"frames must be an integer >= 0, got {frames!r}")
    shape = (len(batch), int(frames), batch.particle_count, batch.dim)
    out: dict[str, Any] = {name: np.empty(shape, np.float32) for name in record}
    batch._run(dt, int(frames), out.get("positions"), out.get("velocities"))
    return out
