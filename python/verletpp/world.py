"""The World: particles, constraints and colliders advanced by the C++ engine."""

from __future__ import annotations

import math
import warnings
from typing import Any, Callable, TypeVar

import numpy as np
import numpy.typing as npt

from . import _core
from ._validate import float_array, int_array, require
from . import geometry
from .game_loop import GameLoop
from .rotation import angle_matrix

IdArray = npt.NDArray[np.int64]
FloatArray = npt.NDArray[np.float32]
#: What :meth:`World.on_events` callbacks get: event name -> array.
Events = dict[str, npt.NDArray[Any]]
Returned = TypeVar("Returned")   # what a callback returns: on_frame / on_events hand it back typed as given


def mass_from_density(radius: npt.ArrayLike, density: float, dim: int) -> npt.NDArray[np.float64]:
    """The mass a particle gets without one: `density` times its disc's area (2D) or its
    ball's volume (3D). In float64, so that float32 radii give the same masses everywhere."""
    r = np.asarray(radius).astype(np.float64)
    volume = math.pi * r ** 2 if dim == 2 else 4.0 / 3.0 * math.pi * r ** 3
    return density * volume


def _shown(value: Any) -> Any:
    """A float32 setting as the decimal it was written as (0.05, not 0.0500000007)."""
    return float(str(np.float32(value))) if isinstance(value, float) else value


_CORE_DEFAULTS = {d: _core.default_settings(d) for d in (2, 3)}
#: The engine's default settings (cpp/include/verletpp/settings.h), gravity left out.
DEFAULTS: dict[str, Any] = {k: _shown(v) for k, v in _CORE_DEFAULTS[2].items() if k != "gravity"}
_DEFAULT_GRAVITY = {d: tuple(_shown(g) for g in _CORE_DEFAULTS[d]["gravity"]) for d in (2, 3)}
_SETTING_NAMES = tuple(_CORE_DEFAULTS[2])     # the core's settings, in its order


class OverlapWarning(UserWarning):
    """Particles were added overlapping others by more than half the smaller radius.

    The solver pushes such pairs apart within a few substeps, at up to ``max_push_speed``,
    which looks like an explosion. :func:`verletpp.builders.fill` spawns without overlap.
    """



def _same_description(a: Any, b: Any) -> bool:
    """a == b for colliders() descriptions, whose sampled fields are arrays (== on those is
    elementwise, which a plain comparison of the lists cannot take)."""
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.shape == b.shape and bool(np.array_equal(a, b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same_description(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same_description(u, v) for u, v in zip(a, b))
    return type(a) is type(b) and a == b

class World(GameLoop):
    """A 2D or 3D Verlet particle world.

    One frame of ``step`` runs ``substeps`` substeps of: Verlet integration with gravity,
    particle-particle collisions (uniform grid, or brute force as a reference), constraint
    solving (``iterations`` passes), and collisions with static SDF colliders.

    Args:
        dim: 2 or 3.
        gravity: acceleration, ``dim`` components (default ``-9.81`` along y).
        substeps: substeps per frame (>= 1).
        iterations: constraint passes per substep (>= 0).
        threads: OpenMP threads, 0 for all. Results are bit-identical for any value.
        damping: linear damping rate in 1/s (>= 0).
        cell_size: broadphase cell edge, 0 for automatic (largest diameter).
        restitution_threshold: normal speed (m/s) below which contacts do not bounce.
        max_push_speed: fastest separating speed (m/s) that removing an overlap may cause, so
            spawned or squeezed overlaps do not launch particles.
        contact_hertz: stiffness of particle-particle contacts (Hz), capped at a quarter of
            the substep rate. A resting contact gives way by about g / (2 pi hertz)^2 per layer
            of particles it carries (11 um at 150 Hz).
        contact_damping_ratio: damping ratio of that contact spring (> 1: no overshoot).
        sleep: let islands at rest (particles joined by touching contacts and constraints) fall
            asleep: every particle slower than ``sleep_speed`` (m/s) for ``sleep_time`` (s).
            A sleeping particle does not move and costs next to nothing; a moving particle
            that touches its island, writing its position, or any edit through the API but
            adding particles wakes it (see :attr:`asleep`, :meth:`wake`).
        broadphase: ``"grid"`` or ``"brute_force"`` (the O(n^2) reference).
        contact_events: record :meth:`contact_events` after every frame (in C++; off costs nothing).
        collider_grid: find each particle's colliders through a grid of their bounds (from 16
            colliders on); False tests every collider. The same contacts either way.
        continuous: sweep particles that move further than their radius in a substep against
            the colliders, so that they stop at a thin wall instead of passing it (True).
        parallel_min_items: loops of at least this many items may use several threads; 0
            (default) decides by each loop's cost and OMP_WAIT_POLICY. Results never change.

    Particle ids are stable: they never change when other particles are removed. Arrays such
    as :attr:`positions` list particles by row; :attr:`ids` gives the id of each row.
    """

    def __init__(self, dim: int = 2, gravity: npt.ArrayLike | None = None, substeps: int = DEFAULTS["substeps"],
                 iterations: int = DEFAULTS["iterations"], threads: int = DEFAULTS["threads"],
                 damping: float = DEFAULTS["damping"], cell_size: float = DEFAULTS["cell_size"],
                 restitution_threshold: float = DEFAULTS["restitution_threshold"],
                 max_push_speed: float = DEFAULTS["max_push_speed"], contact_hertz: float = DEFAULTS["contact_hertz"],
                 contact_damping_ratio: float = DEFAULTS["contact_damping_ratio"],
                 broadphase: str = DEFAULTS["broadphase"], contact_events: bool = DEFAULTS["contact_events"],
                 parallel_min_items: int = DEFAULTS["parallel_min_items"], sleep: bool = DEFAULTS["sleep"],
                 sleep_speed: float = DEFAULTS["sleep_speed"], sleep_time: float = DEFAULTS["sleep_time"],
                 collider_grid: bool = DEFAULTS["collider_grid"], continuous: bool = DEFAULTS["continuous"]) -> None:
        if dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {dim!r}")
        self._dim = dim
        settings = self._checked_settings(dict(
            gravity=_DEFAULT_GRAVITY[dim] if gravity is None else gravity, substeps=substeps,
            iterations=iterations, threads=threads, parallel_min_items=parallel_min_items, damping=damping,
            cell_size=cell_size,
            restitution_threshold=restitution_threshold, max_push_speed=max_push_speed,
            contact_hertz=contact_hertz, contact_damping_ratio=contact_damping_ratio,
            broadphase=broadphase, contact_events=contact_events, sleep=sleep, sleep_speed=sleep_speed,
            sleep_time=sleep_time, collider_grid=collider_grid, continuous=continuous))
        self._core = (_core.World2 if dim == 2 else _core.World3)(settings)
        # (what was registered, what step calls): on_events wraps its callback.
        self._callbacks: list[tuple[Callable[..., object], Callable[[World], object]]] = []
        self._first_unchecked_id: int | None = None   # particles from this id on are not overlap-checked
        self._overlap_warned = False
        self._container: tuple[list, Any] | None = None   # (colliders, their container_bounds), for stats
        #: The Scene this world was built from (its names, timing, text), or None;
        #: :func:`verletpp.save_scene` writes them back.
        self.scene: Any = None
        #: Named sets of particle ids (scenes and builders fill it; recordings colour by it).
        self.groups: dict[str, IdArray] = {}

    # ----------------------------------------------------------------- settings
    @property
    def dim(self) -> int:
        """2 or 3."""
        return self._dim

    @property
    def settings(self) -> dict[str, Any]:
        """The current settings as a dict (a copy; change them with :meth:`set_settings`)."""
        return self._core.settings()

    @property
    def gravity(self) -> tuple[float, ...]:
        """Acceleration in m/s^2, ``dim`` components; assigning it is ``set_settings(gravity=...)``."""
        return tuple(float(g) for g in self._core.settings()["gravity"])

    @gravity.setter
    def gravity(self, value: npt.ArrayLike) -> None:
        self.set_settings(gravity=value)

    def set_settings(self, **changes: Any) -> None:
        """Changes some settings, e.g. ``world.set_settings(substeps=16)``; validated first."""
        unknown = set(changes) - set(_SETTING_NAMES)
        if unknown:
            raise ValueError(f"unknown setting(s) {sorted(unknown)}; known: {list(_SETTING_NAMES)}")
        merged = self.settings
        merged.update(changes)
        self._core.set_settings(self._checked_settings(merged))

    def _checked_settings(self, s: dict[str, Any]) -> dict[str, Any]:
        """Types and shapes only: the core checks the values (WorldSettings::validate)."""
        s = dict(s)
        s["gravity"] = [float(g) for g in float_array(s["gravity"], "gravity", (self._dim,))]
        for name in ("substeps", "iterations", "threads", "parallel_min_items"):
            value = s[name]
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise TypeError(f"{name} must be an integer, got {value!r}")
            if not -2**31 <= value < 2**31:
                raise ValueError(f"{name} must fit a 32-bit integer, got {value}")
            s[name] = int(value)
        for name in ("damping", "cell_size", "restitution_threshold", "max_push_speed", "contact_hertz",
                     "contact_damping_ratio", "sleep_speed", "sleep_time"):
            s[name] = float(s[name])
        for name in ("sleep", "contact_events", "collider_grid", "continuous"):
            if not isinstance(s[name], (bool, np.bool_)):
                raise TypeError(f"{name} must be a bool, got {s[name]!r}")
            s[name] = bool(s[name])
        return s

    # ---------------------------------------------------------------- materials
    def add_material(self, friction: float = 0.0, restitution: float = 0.0) -> int:
        """Adds a material and returns its index. Material 0 (no friction, no bounce) always exists.

        A contact uses the geometric mean of its two sides' friction and the larger restitution.
        """
        return int(self._core.add_material(float(friction), float(restitution)))

    def set_material(self, index: int, friction: float | None = None, restitution: float | None = None) -> None:
        """Changes material `index` (None keeps a value); contacts use it from the next frame."""
        materials = self._core.materials()
        old = materials[index] if 0 <= index < len(materials) else (0.0, 0.0)   # out of range: the engine says so
        self._core.set_material(int(index), old[0] if friction is None else float(friction),
                                old[1] if restitution is None else float(restitution))

    @property
    def materials(self) -> list[tuple[float, float]]:
        """(friction, restitution) of every material, by index."""
        return self._core.materials()

    def _material_index(self, material: int | npt.ArrayLike | None, name: str = "material",
                        shape: tuple[int | None, ...] = ()) -> npt.NDArray[np.uint32]:
        index = int_array(0 if material is None else material, name, shape, dtype=np.int64)
        count = len(self._core.materials())
        require((index >= 0) & (index < count), name, f"name an existing material (0..{count - 1})", index)
        return index.astype(np.uint32)

    # ---------------------------------------------------------------- particles
    def add_particles(self, positions: npt.ArrayLike, radius: float | npt.ArrayLike = 0.25,
                      mass: float | npt.ArrayLike | None = None, *, density: float = 1.0,
                      kinematic: bool | npt.ArrayLike = False, material: int | npt.ArrayLike | None = None,
                      velocities: npt.ArrayLike | None = None, bullet: bool | npt.ArrayLike = False) -> IdArray:
        """Adds particles and returns their ids (int64, consecutive).

        Args:
            positions: (N, dim) array, or one (dim,) point.
            radius: scalar or (N,) array, > 0.
            mass: scalar or (N,) array, > 0; None gives density * area (2D) or volume (3D).
            density: used when mass is None.
            kinematic: bool or (N,) bools; kinematic particles ignore gravity, contacts and
                constraints and move by their own velocity (set with :meth:`set_velocities`).
            material: material index, scalar or (N,).
            velocities: (N, dim) initial velocities in m/s; None for rest.
            bullet: bool or (N,) bools; see :meth:`set_bullet`.

        Nothing is added if any argument is invalid. The next :meth:`step` warns (an
        :class:`OverlapWarning`, once per world) if new particles overlap others by more than
        half the smaller radius; :func:`verletpp.builders.fill` spawns without overlap.
        """
        x = float_array(positions, "positions", (None, self._dim) if np.ndim(positions) != 1 else (self._dim,))
        x = x.reshape(-1, self._dim)
        n = x.shape[0]
        r = float_array(radius, "radius", (n,))
        require(r > 0, "radius", "be > 0", r)
        kin = np.asarray(kinematic)
        if kin.dtype != bool:
            raise TypeError(f"kinematic must be a bool or an array of bools, got dtype {kin.dtype}")
        kin = np.broadcast_to(kin, (n,)) if kin.shape != (n,) else kin
        fast = _bools(bullet, "bullet", n)
        if mass is None:
            density = float(density)
            require(math.isfinite(density) and density > 0, "density", "be finite and > 0", density)
            m = mass_from_density(r, density, self._dim)
        else:
            m = float_array(mass, "mass", (n,), dtype=np.float64)  # float64: a saved 1 / w gives w back
            require(m > 0, "mass", "be > 0 (use kinematic=True for immovable particles)", m)
        with np.errstate(over="ignore", divide="ignore"):
            inverse_mass = np.where(kin, 0.0, 1.0 / m).astype(np.float32)
        # The engine keeps 1 / mass in float32: 1e300 kg would round to 0 (kinematic), 1e-300 to inf.
        held = kin | (np.isfinite(inverse_mass) & (inverse_mass > 0))
        require(held, "mass", "lie within float32's range (about 3e-39 to 3e38 kg)", np.broadcast_to(m, held.shape))
        mat = self._material_index(material, "material", (n,))
        v = None if velocities is None else float_array(velocities, "velocities", (n, self._dim), dtype=np.float64)
        first = self._core.add_particles(x, r, inverse_mass, mat, v)
        ids = np.arange(first, first + n, dtype=np.int64)
        if fast.any():
            self._core.set_bullets(ids, fast.astype(np.uint8))
        if n and not self._overlap_warned and self._first_unchecked_id is None:
            self._first_unchecked_id = int(first)
        return ids

    def remove_particles(self, ids: npt.ArrayLike) -> None:
        """Removes particles (and their constraints). Other ids stay valid; rows shift up."""
        self._core.remove_particles(int_array(ids, "ids", (None,) if np.ndim(ids) else ()).reshape(-1))

    def __len__(self) -> int:
        return int(self._core.count())

    @property
    def count(self) -> int:
        """Number of particles."""
        return len(self)

    @property
    def ids(self) -> IdArray:
        """Id of each row (int64 copy)."""
        return self._core.ids()

    def rows(self, ids: npt.ArrayLike, argument: str = "ids") -> IdArray:
        """Rows of the given ids; IndexError naming `argument` for an unknown id."""
        return self._core.rows(int_array(ids, argument, (None,) if np.ndim(ids) else ()).reshape(-1), argument)

    @property
    def positions(self) -> FloatArray:
        """(N, dim) float32 view of the positions, writable (writing teleports, keeping velocity).

        The view is engine memory and never dangles: while it, or any array made from it
        (a slice, ``reshape``), is alive, adding or removing particles raises ``BufferError``
        (growth would move the memory, removal would shift the rows), as a ``bytearray``
        does. ``del`` the view, or keep a copy (``np.array(world.positions)``). The same holds
        for every particle-array view (radii, displacements, ...).
        """
        return self._core.positions()

    @property
    def previous_positions(self) -> FloatArray:
        """(N, dim) read-only float32 view: position one substep ago (position - displacement).

        Computed on every access (the engine does not keep it between reads): take it again
        after stepping.
        """
        return self._core.previous_positions()

    @property
    def displacements(self) -> FloatArray:
        """(N, dim) read-only view of the per-substep displacement, the engine's velocity state."""
        return self._core.displacements()

    @property
    def substep_dt(self) -> float:
        """The substep h of the last frame (dt / substeps): displacements / h are the velocities."""
        return float(self._core.substep_dt())

    @property
    def radii(self) -> FloatArray:
        """(N,) read-only float32 view of the radii."""
        return self._core.radii()

    @property
    def inverse_masses(self) -> FloatArray:
        """(N,) read-only float32 view; 0 marks kinematic particles."""
        return self._core.inverse_masses()

    @property
    def masses(self) -> npt.NDArray[np.float64]:
        """(N,) float64 copy; inf for kinematic particles."""
        w = self.inverse_masses.astype(np.float64)
        with np.errstate(divide="ignore"):
            return np.where(w > 0, 1.0 / w, np.inf)

    @property
    def kinematic(self) -> npt.NDArray[np.bool_]:
        """(N,) bool copy."""
        return self.inverse_masses == 0

    @property
    def particle_materials(self) -> npt.NDArray[np.uint32]:
        """(N,) read-only uint32 view of each particle's material index."""
        return self._core.particle_materials()

    @property
    def velocities(self) -> FloatArray:
        """(N, dim) float32 copy of the velocities in m/s."""
        return self._core.velocities()

    def set_velocities(self, velocities: npt.ArrayLike, ids: npt.ArrayLike | None = None) -> None:
        """Sets velocities (m/s) of the given ids (all particles when ids is None)."""
        ids = self.ids if ids is None else int_array(ids, "ids", (None,) if np.ndim(ids) else ()).reshape(-1)
        v = float_array(velocities, "velocities", (len(ids), self._dim), dtype=np.float64)
        self._core.set_velocities(ids, v)

    def set_collision_filter(self, ids: npt.ArrayLike, group: int | npt.ArrayLike = 1,
                             mask: int | npt.ArrayLike = 0xFFFFFFFF) -> None:
        """Sets collision bits: particles a, b collide when (group_a & mask_b) and (group_b & mask_a)."""
        ids = int_array(ids, "ids", (None,) if np.ndim(ids) else ()).reshape(-1)
        g = int_array(group, "group", (len(ids),), dtype=np.uint32)
        m = int_array(mask, "mask", (len(ids),), dtype=np.uint32)
        self._core.set_collision_filter(ids, g, m)

    def set_bullet(self, ids: npt.ArrayLike, bullet: bool | npt.ArrayLike = True) -> None:
        """Marks particles as bullets (or not): a bullet that moves further than its radius in a
        substep is swept along its path against particles and colliders even with the world's
        ``continuous`` setting off (with it on, every particle is)."""
        ids = int_array(ids, "ids", (None,) if np.ndim(ids) else ()).reshape(-1)
        self._core.set_bullets(ids, _bools(bullet, "bullet", len(ids)).astype(np.uint8))

    @property
    def bullets(self) -> npt.NDArray[np.bool_]:
        """(N,) read-only bool view: True where the particle is a bullet (see :meth:`set_bullet`)."""
        return self._core.bullets().view(np.bool_)

    @property
    def asleep(self) -> npt.NDArray[np.bool_]:
        """(N,) read-only bool view: True where the particle's island sleeps."""
        return self._core.asleep().view(np.bool_)

    @property
    def slow_times(self) -> npt.NDArray[np.float32]:
        """(N,) read-only view of the seconds each particle has been slower than sleep_speed."""
        return self._core.slow_times()

    def wake(self) -> None:
        """Wakes every sleeping particle."""
        self._core.wake_all()

    def set_sleep_state(self, asleep: npt.ArrayLike, slow_times: npt.ArrayLike, ids: npt.ArrayLike | None = None) -> None:
        """Restores saved sleep state (as :attr:`asleep` and :attr:`slow_times` give it) for the
        given ids (all when None). Every other edit wakes all, so scenes restore it last."""
        ids = self.ids if ids is None else int_array(ids, "ids", (None,) if np.ndim(ids) else ()).reshape(-1)
        flags = np.ascontiguousarray(np.broadcast_to(np.asarray(asleep, bool), (len(ids),)), np.uint8)
        t = float_array(slow_times, "slow_times", (len(ids),))
        self._core.set_sleep_state(ids, flags, t)

    @property
    def collision_groups(self) -> npt.NDArray[np.uint32]:
        """(N,) read-only uint32 view of each particle's collision group bits (default 1)."""
        return self._core.collision_groups()

    @property
    def collision_masks(self) -> npt.NDArray[np.uint32]:
        """(N,) read-only uint32 view of each particle's collision mask bits (default all)."""
        return self._core.collision_masks()

    # -------------------------------------------------------------- constraints
    def add_distance_constraints(self, pairs: npt.ArrayLike, rest_length: float | npt.ArrayLike | None = None,
                                 compliance: float | npt.ArrayLike = 0.0,
                                 break_strain: float | npt.ArrayLike | None = None, *,
                                 damping: float | npt.ArrayLike = 0.0, rope: bool | npt.ArrayLike = False,
                                 collide: bool = True, break_force: float | npt.ArrayLike | None = None) -> IdArray:
        """Joins particle ids pairwise with XPBD distance constraints; returns constraint ids.

        Args:
            pairs: (M, 2) particle ids.
            rest_length: scalar or (M,), >= 0; None keeps the current distances.
            compliance: inverse stiffness in m/N, scalar or (M,); 0 is rigid.
            break_strain: |length - rest| / rest at which a constraint breaks (removed and
                reported in :attr:`broken_constraints`); None never breaks.
            damping: rate (1/s) at which relative speed along the constraint dies out.
            rope: True for ropes/tethers: they resist stretching only (slack when shorter).
                (Long-range attachments: :meth:`add_long_range_attachments`.)
            collide: False stops the two joined particles colliding with each other.
            break_force: tension (N) at which a constraint breaks, scalar or (M,); None never
                breaks. The tension (:meth:`constraint_tensions`) is the load the link carries,
                averaged over the last 1/60 s, so a rigid link breaks at its load, at any
                substep count (its strain is only the solver's residual).
        """
        p = int_array(pairs, "pairs", (None, 2))
        m = p.shape[0]
        if m:
            self.rows(p[:, 0], "pairs[:, 0]")
            self.rows(p[:, 1], "pairs[:, 1]")
            same = p[:, 0] == p[:, 1]
            require(~same, "pairs", "join two different particles (a constraint joins a particle to itself)", p[:, 0])
        rest = None
        if rest_length is not None:
            rest = float_array(rest_length, "rest_length", (m,))
        c = float_array(compliance, "compliance", (m,))
        b = np.zeros(m, np.float32) if break_strain is None else float_array(break_strain, "break_strain", (m,))
        d = float_array(damping, "damping", (m,))
        tether = _bools(rope, "rope", m).astype(np.uint8)
        force = None if break_force is None else float_array(break_force, "break_force", (m,))
        first = self._core.add_distance_constraints(p[:, 0].copy(), p[:, 1].copy(), rest, c, b, d, tether, force)
        if not collide and m:
            self._core.exclude_collisions(p[:, 0].copy(), p[:, 1].copy())
        return np.arange(first, first + m, dtype=np.int64)

    def add_springs(self, pairs: npt.ArrayLike, stiffness: float | npt.ArrayLike, damping: float | npt.ArrayLike = 0.0,
                    rest_length: float | npt.ArrayLike | None = None, *, collide: bool = True) -> IdArray:
        """Damped springs: distance constraints with compliance 1 / stiffness (N/m)."""
        k = float_array(stiffness, "stiffness", (len(np.asarray(pairs).reshape(-1, 2)),)).astype(np.float64)
        require(k > 0, "stiffness", "be > 0", k)
        return self.add_distance_constraints(pairs, rest_length, compliance=1.0 / k, damping=damping, collide=collide)

    def add_long_range_attachments(self, pairs: npt.ArrayLike, rest_length: float | npt.ArrayLike | None = None, *,
                                   path: npt.ArrayLike | None = None) -> IdArray:
        """Long-range attachments (Kim et al. 2012); returns their ids.

        Each is a rigid tether from an anchor to a particle further down a rope, slack while
        the two are closer than ``rest_length`` (the rope's length to there): a heavy load
        cannot stretch the rope however few iterations run. They are not links: never drawn,
        no tension, never broken. :func:`verletpp.builders.rope` makes them.

        Args:
            pairs: (M, 2) particle ids, (anchor, particle).
            rest_length: scalar or (M,), >= 0; None keeps the current distances.
            path: (M, 2) distance constraint ids: the first and last link between anchor and
                particle. When any constraint in that id range goes (cut, broken, a particle
                removed) the attachment goes too. -1 rows (or None) have none.
        """
        p = int_array(pairs, "pairs", (None, 2))
        m = p.shape[0]
        if m:
            self.rows(p[:, 0], "pairs[:, 0]")
            self.rows(p[:, 1], "pairs[:, 1]")
        rest = None if rest_length is None else float_array(rest_length, "rest_length", (m,))
        links = None if path is None else int_array(path, "path", (m, 2))
        first = self._core.add_long_range_attachments(p[:, 0].copy(), p[:, 1].copy(), rest, links)
        return np.arange(first, first + m, dtype=np.int64)

    @property
    def long_range_attachments(self) -> dict[str, npt.NDArray[Any]]:
        """Copies: ``ids``, ``pairs`` (M, 2) particle ids (anchor, particle), ``rest_length``,
        ``path`` (M, 2) the distance constraint ids of each one's links (-1: none)."""
        ids, anchors, particles, rest, path = self._core.long_range_attachments()
        return {"ids": ids, "pairs": np.stack([anchors, particles], axis=1), "rest_length": rest, "path": path}

    def _particle_pairs(self, pairs: npt.ArrayLike) -> tuple[IdArray, IdArray]:
        """(M, 2) particle ids checked to exist, as two contiguous id columns."""
        p = int_array(pairs, "pairs", (None, 2))
        if len(p):
            self.rows(p[:, 0], "pairs[:, 0]")
            self.rows(p[:, 1], "pairs[:, 1]")
        return p[:, 0].copy(), p[:, 1].copy()

    def exclude_collisions(self, pairs: npt.ArrayLike) -> None:
        """Particle id pairs that never collide with each other (e.g. neighbours in a structure)."""
        self._core.exclude_collisions(*self._particle_pairs(pairs))

    def add_angle_constraints(self, triples: npt.ArrayLike, angle: float | npt.ArrayLike | None = None, *,
                              min_angle: float | npt.ArrayLike | None = None,
                              max_angle: float | npt.ArrayLike | None = None,
                              compliance: float | npt.ArrayLike = 0.0) -> IdArray:
        """Angle (2D) or bending (3D) constraints; returns constraint ids.

        The angle is measured at the middle particle b of each (a, b, c) triple, between the
        arms b->a and b->c. In 2D it is signed, counter-clockwise from arm a to arm c, in
        (-pi, pi]; in 3D it is unsigned in [0, pi] (pi = straight).

        Args:
            triples: (M, 3) particle ids.
            angle: the angle to hold (radians), scalar or (M,); None (and no limits) holds
                the current angles.
            min_angle, max_angle: a range instead of one angle (given together): the joint is
                free inside it and held at its ends. In 2D the range runs counter-clockwise
                from min to max (max - min <= 2 pi) and may pass through pi.
            compliance: inverse angular stiffness in rad/(N m), scalar or (M,); 0 is rigid.
        """
        t = int_array(triples, "triples", (None, 3))
        m = t.shape[0]
        for k in range(3):
            self.rows(t[:, k], f"triples[:, {k}]")
        repeated = np.flatnonzero((t[:, 0] == t[:, 1]) | (t[:, 1] == t[:, 2]) | (t[:, 0] == t[:, 2]))
        if len(repeated):
            k = int(repeated[0])
            raise ValueError(f"triples must name three different particles, got {t[k].tolist()} at index {k}")
        if angle is not None and (min_angle is not None or max_angle is not None):
            raise ValueError("give either angle or min_angle/max_angle, not both")
        if (min_angle is None) != (max_angle is None):
            raise ValueError("min_angle and max_angle must be given together")
        low = high = None
        if angle is not None:
            low = high = float_array(angle, "angle", (m,))
        elif min_angle is not None and max_angle is not None:
            low, high = float_array(min_angle, "min_angle", (m,)), float_array(max_angle, "max_angle", (m,))
        c = float_array(compliance, "compliance", (m,))
        first = self._core.add_angle_constraints(t[:, 0].copy(), t[:, 1].copy(), t[:, 2].copy(), low, high, c)
        return np.arange(first, first + m, dtype=np.int64)

    @property
    def angle_constraints(self) -> dict[str, npt.NDArray[Any]]:
        """Copies: ``ids``, ``triples`` (M, 3) particle ids, ``min_angle``, ``max_angle``, ``compliance``."""
        ids, a, b, c, low, high, compliance = self._core.angle_constraints()
        return {"ids": ids, "triples": np.stack([a, b, c], axis=1), "min_angle": low, "max_angle": high,
                "compliance": compliance}

    def add_shape_group(self, ids: npt.ArrayLike, stiffness: float = 1.0, *, collide_within: bool = False,
                        rest_offsets: npt.ArrayLike | None = None, rotation: float | npt.ArrayLike | None = None) -> int:
        """Shape matching: the particles keep their current arrangement as a rest shape.

        Each substep pulls them ``stiffness`` (0..1) of the way to the rest shape moved by the
        best-fit rotation and translation of where they are (Mueller et al. 2005). With 1 the
        group is a rigid body made of spheres that tips, rolls and stacks; below 1 it is soft.
        Kinematic members stay put and do not weigh in the fit. ``collide_within=False`` stops
        members that touch at rest from colliding with each other. ``rest_offsets`` ((N, dim),
        about the centre of mass) and ``rotation`` (2D angle, 3D quaternion x, y, z, w) restore
        a saved group instead. Returns the group id.
        """
        ids = int_array(ids, "ids", (None,))
        require(len(ids) >= 1, "ids", "name at least one particle", len(ids))
        s = float(stiffness)
        offsets = None
        if rest_offsets is not None:
            if np.shape(rest_offsets) != (len(ids), self._dim):   # one offset per member, never broadcast
                raise ValueError(f"rest_offsets must have shape ({len(ids)}, {self._dim}), got {np.shape(rest_offsets)}")
            offsets = float_array(rest_offsets, "rest_offsets", (len(ids), self._dim))
        turn = None if rotation is None else float_array(rotation, "rotation", (1 if self._dim == 2 else 4,))
        return int(self._core.add_shape_groups(np.array([len(ids)], np.int64), ids, np.array([s], np.float32),
                                               offsets, turn, np.array([collide_within], np.uint8)))

    @property
    def shape_groups(self) -> dict[str, Any]:
        """Copies: ``ids``, ``members`` (list of id arrays), ``stiffness``, ``centers`` (G, dim),
        ``rotations`` (2D: (G,) angles; 3D: (G, 4) quaternions x, y, z, w), ``rest_offsets`` (list),
        ``collide_within`` (G,) bools: False where the group keeps its touching members apart."""
        ids, sizes, members, stiffness, offsets, centers, rotations, excluded = self._core.shape_groups()
        split = np.cumsum(sizes)[:-1]
        return {"ids": ids, "members": np.split(members, split), "stiffness": stiffness, "centers": centers,
                "rotations": rotations.reshape(-1) if self._dim == 2 else rotations,
                "rest_offsets": np.split(offsets, split), "collide_within": excluded == 0}

    def add_volume_constraint(self, faces: npt.ArrayLike, pressure: float = 1.0, compliance: float = 0.0, *,
                              rest_volume: float | None = None) -> int:
        """Keeps the area (2D) or volume (3D) inside a closed boundary; returns its id.

        Args:
            faces: the boundary as particle ids: 2D (F, 2) edges of a ring, counter-clockwise;
                3D (F, 3) triangles of a closed mesh, counter-clockwise seen from outside.
            pressure: target / rest measure (the rest is the current one); > 1 inflates.
            compliance: inverse stiffness, 1/(N m) in 2D, 1/N per m^2 in 3D; 0 is incompressible.
            rest_volume: the rest measure (signed as the faces are oriented); None = the current one.
        """
        f = int_array(faces, "faces", (None, self._dim))
        for k in range(self._dim):
            self.rows(f[:, k], f"faces[:, {k}]")
        rest = None if rest_volume is None else float(rest_volume)
        return int(self._core.add_volume_constraint(f, float(pressure), float(compliance), rest))

    @property
    def volume_constraints(self) -> dict[str, Any]:
        """Copies: ``ids``, ``faces`` (list of (F, dim) id arrays), ``rest_volume``, ``pressure``, ``compliance``."""
        ids, counts, faces, rest, pressure, compliance = self._core.volume_constraints()
        return {"ids": ids, "faces": np.split(faces, np.cumsum(counts)[:-1]), "rest_volume": rest,
                "pressure": pressure, "compliance": compliance}

    def enclosed_volumes(self) -> FloatArray:
        """(V,) area (2D) or volume (3D) enclosed by each volume constraint now."""
        return self._core.enclosed_volumes()

    def remove_constraints(self, kind: str, ids: npt.ArrayLike) -> None:
        """Removes constraints of one kind by id: ``"distance"``, ``"long_range"``, ``"angle"``,
        ``"shape"`` or ``"volume"``. Other ids stay valid; an unknown id raises IndexError and
        removes nothing.

        Releasing a shape group lets its touching members collide with each other again (the
        exclusions :meth:`add_shape_group` made go with it; the user's own stay). Removing a
        rope's link also removes the long-range attachments whose path it was on. Pins:
        :meth:`remove_pins`.
        """
        remove = {"distance": self._core.remove_distance_constraints,
                  "long_range": self._core.remove_long_range_attachments, "angle": self._core.remove_angle_constraints,
                  "shape": self._core.remove_shape_groups, "volume": self._core.remove_volume_constraints}
        if kind not in remove:
            raise ValueError(f"kind must be one of {sorted(remove)}, got {kind!r}")
        remove[kind](int_array(ids, "ids", (None,) if np.ndim(ids) else ()).reshape(-1))

    @property
    def excluded_pairs(self) -> IdArray:
        """(K, 2) particle ids that never collide with each other (a copy): the pairs
        :meth:`exclude_collisions` made and the shape groups' touching members."""
        return self._core.excluded_pairs()

    @property
    def user_excluded_pairs(self) -> IdArray:
        """(K, 2) the pairs :meth:`exclude_collisions` made (and :meth:`include_collisions`
        did not undo), without the shape groups' own (a copy)."""
        return self._core.excluded_pairs(user_only=True)

    def include_collisions(self, pairs: npt.ArrayLike) -> None:
        """Lets particle id pairs excluded by :meth:`exclude_collisions` collide again (a shape
        group's touching members stay apart until the group is released)."""
        self._core.include_collisions(*self._particle_pairs(pairs))

    def add_pins(self, ids: npt.ArrayLike, targets: npt.ArrayLike | None = None,
                 compliance: float | npt.ArrayLike = 0.0) -> IdArray:
        """Holds particles at world points (default: where they are now); returns pin ids.

        Move the targets each frame with :meth:`set_pin_targets` to drag particles.
        ``compliance`` > 0 makes the hold springy (m/N).
        """
        ids = int_array(ids, "ids", (None,) if np.ndim(ids) else ()).reshape(-1)
        rows = self.rows(ids)
        t = self.positions[rows].copy() if targets is None else float_array(targets, "targets", (len(ids), self._dim))
        c = float_array(compliance, "compliance", (len(ids),))
        first = self._core.add_pins(ids, t, c)
        return np.arange(first, first + len(ids), dtype=np.int64)

    def set_pin_targets(self, pin_ids: npt.ArrayLike, targets: npt.ArrayLike) -> None:
        """Moves pins to new world-space targets."""
        pin_ids = int_array(pin_ids, "pin_ids", (None,) if np.ndim(pin_ids) else ()).reshape(-1)
        self._core.set_pin_targets(pin_ids, float_array(targets, "targets", (len(pin_ids), self._dim)))

    def remove_pins(self, pin_ids: npt.ArrayLike) -> None:
        """Releases pins."""
        self._core.remove_pins(int_array(pin_ids, "pin_ids", (None,) if np.ndim(pin_ids) else ()).reshape(-1))

    @property
    def pins(self) -> dict[str, npt.NDArray[Any]]:
        """Copies: ``ids``, ``particles`` (particle ids), ``targets`` (P, dim), ``compliance``."""
        ids, particles, targets, compliance = self._core.pins()
        return {"ids": ids, "particles": particles, "targets": targets, "compliance": compliance}

    @property
    def distance_constraints(self) -> dict[str, npt.NDArray[Any]]:
        """Copies: ``ids``, ``pairs`` (M, 2) particle ids, ``rest_length``, ``compliance``, ``break_strain``,
        ``break_force``, ``damping``, ``rope`` flags."""
        ids, a, b, rest, compliance, strain, damping, tether = self._core.distance_constraints()
        return {"ids": ids, "pairs": np.stack([a, b], axis=1), "rest_length": rest,
                "compliance": compliance, "break_strain": strain, "break_force": self._core.distance_break_forces(),
                "damping": damping, "rope": tether > 0}

    @property
    def constraint_counts(self) -> dict[str, int]:
        """How many constraints of each type the world holds."""
        c = self._core
        return {"distance": len(c.distance_constraint_rows()), "long_range": len(c.long_range_attachments()[0]),
                "angle": len(c.angle_constraints()[0]),
                "shape": len(c.shape_groups()[0]), "volume": len(c.volume_constraints()[0]), "pin": len(c.pins()[0])}

    def constraint_tensions(self) -> FloatArray:
        """(M,) tension (N, > 0 pulling) of every distance constraint, by row: the force it
        transmits, averaged over the last 1/60 s (a hanging chain's top link: the weight below it)."""
        return self._core.constraint_tensions()

    def constraint_strains(self) -> FloatArray:
        """(M,) signed strain (length - rest) / rest of every distance constraint, by row."""
        return self._core.constraint_strains()

    @property
    def broken_constraints(self) -> tuple[IdArray, FloatArray]:
        """(ids, strains) of the constraints that broke during the last frame."""
        return self._core.broken_constraints()

    # ---------------------------------------------------------------- colliders
    def add_collider(self, shape: geometry.Shape, material: int | None = None) -> int:
        """Adds a static collider described by a shape dict (see :mod:`verletpp.geometry`: boxes,
        spheres, capsules, half-planes, sampled fields and their compositions); returns its
        index. The engine checks every field and raises ValueError naming the bad one."""
        return int(self._core.add_collider(dict(shape), int(self._material_index(material))))

    def add_box(self, center: npt.ArrayLike, half_extents: npt.ArrayLike, material: int | None = None) -> int:
        """Adds a static axis-aligned box; returns its collider index."""
        return self.add_collider(geometry.box(center, half_extents), material)

    def add_oriented_box(self, center: npt.ArrayLike, half_extents: npt.ArrayLike,
                         rotation: npt.ArrayLike | None = None, *, angle: float | None = None,
                         material: int | None = None) -> int:
        """Adds a static rotated box: ``angle`` (radians, 2D) or a (dim, dim) ``rotation`` matrix."""
        if rotation is None and angle is None:
            raise ValueError("add_oriented_box needs rotation (a matrix) or angle")
        return self.add_collider(geometry.oriented_box(center, half_extents, self._rotation(rotation, angle)), material)

    def add_sphere(self, center: npt.ArrayLike, radius: float, material: int | None = None) -> int:
        """Adds a static sphere (a circle in 2D)."""
        return self.add_collider(geometry.sphere(center, radius), material)

    add_circle = add_sphere

    def add_capsule(self, start: npt.ArrayLike, end: npt.ArrayLike, radius: float, material: int | None = None) -> int:
        """Adds a static capsule: the points within `radius` of the segment start-end."""
        return self.add_collider(geometry.capsule(start, end, radius), material)

    def add_half_plane(self, point: npt.ArrayLike, normal: npt.ArrayLike, material: int | None = None) -> int:
        """Adds a static half-plane (half-space in 3D): solid below `point` along `normal`."""
        return self.add_collider(geometry.half_plane(point, normal), material)

    # A kinematic collider's pose places its pivot (a point of the shape as it was added; by
    # default the centre of its bounds) at `position`, turned by `rotation` about it.
    def _rotation(self, rotation: npt.ArrayLike | None, angle: float | None) -> FloatArray:
        if angle is not None:
            if self._dim != 2:
                raise ValueError("angle is only for 2D worlds; give a 3x3 rotation in 3D")
            rotation = angle_matrix(angle)
        if rotation is None:
            return np.eye(self._dim, dtype=np.float32)
        return float_array(rotation, "rotation", (self._dim, self._dim))

    def set_collider_velocity(self, index: int, velocity: npt.ArrayLike | None = None,
                              angular_velocity: float | npt.ArrayLike = 0.0) -> None:
        """Moves collider `index` every frame from now on: its pivot at `velocity` (m/s) and
        turning about it at `angular_velocity` (rad/s: a number in 2D, a vector in 3D) — a
        conveyor, a rotating drum, a paddle. Contacts feel the surface's motion: friction
        carries what rests on it. Zeros stop it. Wakes the world (it stays awake while a
        collider moves)."""
        v = np.zeros(self._dim, np.float32) if velocity is None else float_array(velocity, "velocity", (self._dim,))
        w = np.asarray(angular_velocity, np.float64)
        spin = np.array([0.0, 0.0, float(w)]) if self._dim == 2 else float_array(w, "angular_velocity", (3,))
        self._core.set_collider_velocity(int(index), v, np.asarray(spin, np.float32))

    def move_collider(self, index: int, position: npt.ArrayLike, rotation: npt.ArrayLike | None = None, *,
                      angle: float | None = None) -> None:
        """Moves collider `index` during the next frame so that it ends with its pivot at
        `position` and turned by `rotation` (a matrix, or `angle` in 2D; default: not turned):
        call it every frame to drive a platform or a paddle from your own code. It then stops
        there, unless it has a velocity (:meth:`set_collider_velocity`) or a new target."""
        self._core.move_collider(int(index), float_array(position, "position", (self._dim,)),
                                 self._rotation(rotation, angle))

    def set_collider_pose(self, index: int, position: npt.ArrayLike, rotation: npt.ArrayLike | None = None, *,
                          angle: float | None = None) -> None:
        """Puts collider `index`'s pivot at `position`, turned by `rotation` / `angle`, at once:
        nothing between is pushed or carried (for setting a scene up; :meth:`move_collider`
        moves it)."""
        self._core.set_collider_pose(int(index), float_array(position, "position", (self._dim,)),
                                     self._rotation(rotation, angle))

    def set_collider_pivot(self, index: int, pivot: npt.ArrayLike) -> None:
        """Makes `pivot` (a point of the shape as it was added) the point that collider `index`'s
        pose places and that it turns about; the collider stays where it is."""
        self._core.set_collider_pivot(int(index), float_array(pivot, "pivot", (self._dim,)))

    def collider_motion(self, index: int) -> dict[str, Any]:
        """Collider `index`'s pose and velocity: ``pivot``, ``position``, ``rotation``,
        ``velocity`` and ``angular_velocity`` (always 3 numbers; 2D turns by the last)."""
        return self._core.collider_motion(int(index))

    def edit_collider_mask(self, index: int, lo: npt.ArrayLike, solid: npt.ArrayLike) -> None:
        """Sets the occupancy of a box of nodes of sampled collider `index` (one built with
        :func:`verletpp.geometry.from_mask`): nodes ``lo`` to ``lo + solid.shape`` take
        ``solid`` (true inside). Only the distances within the field's band of the box are
        re-computed: dig a tunnel or drop a block each frame. Wakes sleeping particles."""
        mask = np.ascontiguousarray(solid, bool)
        if mask.ndim != self._dim:
            raise ValueError(f"solid must be a {self._dim}-dimensional array, got shape {mask.shape}")
        self._core.edit_sampled_collider(int(index), np.asarray(lo, np.int64).reshape(-1), mask.astype(np.uint8))

    @property
    def colliders(self) -> list[dict[str, Any]]:
        """Every collider as a dict (``type`` plus its shape fields and ``material``)."""
        return self._core.colliders()

    def collider_distance(self, points: npt.ArrayLike, index: int | None = None) -> FloatArray:
        """Signed distance of each point to collider `index`, or to the nearest collider (None)."""
        p = float_array(points, "points", (None, self._dim)).reshape(-1, self._dim)
        return self._core.collider_distance(p, -1 if index is None else int(index))

    def collider_bounds(self, index: int) -> tuple[FloatArray, FloatArray]:
        """(lower, upper) corners of collider `index`'s bounding box (what the engine culls by)."""
        return self._core.collider_bounds(int(index))

    def collider_gradient(self, points: npt.ArrayLike, index: int) -> FloatArray:
        """Analytic unit gradient of collider `index`'s SDF at each point."""
        p = float_array(points, "points", (None, self._dim)).reshape(-1, self._dim)
        return self._core.collider_gradient(p, int(index))

    # ------------------------------------------------------------------ queries
    # Batched over numpy arrays and answered from a grid of the particles as they are at the
    # call; `group` / `mask` filter the particles (a particle is seen when its collision group
    # shares a bit with `mask` and its collision mask a bit with `group`; default: all).
    def _points(self, value: npt.ArrayLike, name: str) -> FloatArray:
        return float_array(value, name, (None, self._dim)).reshape(-1, self._dim)

    def query_point(self, points: npt.ArrayLike, *, group: int = 0xFFFFFFFF,
                    mask: int = 0xFFFFFFFF) -> tuple[IdArray, IdArray]:
        """The particles containing each point, as CSR (offsets, ids): point q's ids are
        ``ids[offsets[q]:offsets[q + 1]]``, ascending."""
        return self._core.query_point(self._points(points, "points"), int(group), int(mask))

    def query_radius(self, centres: npt.ArrayLike, radius: float, *, group: int = 0xFFFFFFFF,
                     mask: int = 0xFFFFFFFF) -> tuple[IdArray, IdArray]:
        """The particles overlapping the ball of `radius` round each centre, as CSR (offsets, ids)."""
        return self._core.query_radius(self._points(centres, "centres"), float(radius), int(group), int(mask))

    def query_box(self, lo: npt.ArrayLike, hi: npt.ArrayLike, *, group: int = 0xFFFFFFFF,
                  mask: int = 0xFFFFFFFF) -> tuple[IdArray, IdArray]:
        """The particles overlapping each box [lo, hi], as CSR (offsets, ids)."""
        return self._core.query_box(self._points(lo, "lo"), self._points(hi, "hi"), int(group), int(mask))

    def nearest(self, points: npt.ArrayLike, k: int = 1, *, group: int = 0xFFFFFFFF,
                mask: int = 0xFFFFFFFF) -> tuple[IdArray, FloatArray]:
        """The `k` particles nearest each point by surface distance (|p - x| - r, negative inside),
        as (ids, distances), each (N, k), ascending (ties by id); id -1 and distance inf where
        there are fewer than k particles."""
        return self._core.nearest(self._points(points, "points"), int(k), int(group), int(mask))

    def raycast(self, origins: npt.ArrayLike, directions: npt.ArrayLike, max_distance: float = 1e6, *,
                group: int = 0xFFFFFFFF, mask: int = 0xFFFFFFFF) -> dict[str, npt.NDArray[Any]]:
        """Each ray's first hit within `max_distance` against particles and colliders: a dict of
        arrays ``particle`` (id, -1 for none), ``collider`` (index, -1), ``distance`` (inf for
        no hit), ``point`` and ``normal`` (out of what was hit). Directions need not be unit."""
        return self._core.raycast(self._points(origins, "origins"), self._points(directions, "directions"),
                                  float(max_distance), int(group), int(mask))

    def raycast_all(self, origins: npt.ArrayLike, directions: npt.ArrayLike, max_distance: float = 1e6, *,
                    group: int = 0xFFFFFFFF, mask: int = 0xFFFFFFFF) -> dict[str, npt.NDArray[Any]]:
        """Every particle and collider each ray meets within `max_distance`, nearest first (ties:
        particles by id, then colliders by index; a collider once, where the ray first reaches
        it): the arrays of :meth:`raycast`, one row per hit, and ``offsets``: ray q's hits are
        rows ``offsets[q]:offsets[q + 1]``."""
        return self._core.raycast_all(self._points(origins, "origins"), self._points(directions, "directions"),
                                      float(max_distance), int(group), int(mask))

    # --------------------------------------------------------------- simulation
    def step(self, dt: float = 1.0 / 60.0, frames: int = 1) -> None:
        """Advances `frames` frames of `dt` seconds. Releases the GIL while the engine runs;
        meanwhile any call on this world from another thread (a second step included) raises
        ``RuntimeError`` instead of racing the engine.

        Callbacks registered with :meth:`on_frame` and :meth:`on_events` run after each frame,
        in the order they were registered. The first step after particles were added checks
        them for deep overlaps (see :class:`OverlapWarning`).
        """
        dt = float(dt)
        require(math.isfinite(dt) and dt > 0, "dt", "be finite and > 0", dt)
        if isinstance(frames, bool) or not isinstance(frames, (int, np.integer)):
            raise TypeError(f"frames must be an integer, got {frames!r}")
        require(frames >= 0, "frames", "be >= 0", frames)
        first_new, self._first_unchecked_id = self._first_unchecked_id, None
        if first_new is not None:
            self._warn_about_deep_overlaps(first_new)
        if not self._callbacks:
            self._core.step(dt, int(frames))
            return
        for _ in range(int(frames)):
            self._core.step(dt, 1)
            for _, call in list(self._callbacks):   # a copy: callbacks may remove callbacks
                call(self)

    def on_frame(self, callback: Callable[[World], Returned]) -> Callable[[World], Returned]:
        """Registers ``callback(world)``, called once after every frame of :meth:`step`.

        Returns `callback`, so it also works as a decorator; :meth:`remove_callback` stops it.
        """
        if not callable(callback):
            raise TypeError(f"callback must be callable, got {callback!r}")
        self._callbacks.append((callback, callback))
        return callback

    def on_events(self, callback: Callable[[Events], Returned]) -> Callable[[Events], Returned]:
        """Registers ``callback(events)``, called once after every frame with that frame's
        events as arrays: everything :meth:`contact_events` returns (contacts, collider
        contacts, began / ended pairs) plus ``broken_ids`` and ``broken_strains`` (the
        distance constraints that broke during the frame). Turns the engine's
        ``contact_events`` setting on, so the contacts are gathered in C++ after each frame;
        it stays on after :meth:`remove_callback`. Returns `callback`, like :meth:`on_frame`.
        """
        if not callable(callback):
            raise TypeError(f"callback must be callable, got {callback!r}")
        self.set_settings(contact_events=True)

        def deliver(world: World) -> None:
            events = world.contact_events()
            events["broken_ids"], events["broken_strains"] = world.broken_constraints
            callback(events)

        self._callbacks.append((callback, deliver))
        return callback

    def remove_callback(self, callback: Callable[..., object]) -> None:
        """Stops a callback given to :meth:`on_frame` or :meth:`on_events` (its latest
        registration, if it was registered more than once).

        Raises ValueError if it is not registered.
        """
        for k in range(len(self._callbacks) - 1, -1, -1):
            if self._callbacks[k][0] == callback:   # ==, not is: bound methods are made anew on each access
                del self._callbacks[k]
                return
        raise ValueError(f"callback {callback!r} is not registered with on_frame or on_events")

    def _warn_about_deep_overlaps(self, first_new: int) -> None:
        """Warns, once per world, if particles from id `first_new` on overlap others by more
        than half the smaller radius.

        Checking at the step rather than in every add keeps a loop of small adds linear: it
        costs one engine broadphase pass (about a tenth of a frame) per step that follows adds,
        and nothing once the warning was shown. Pairs that cannot collide (filters,
        exclusions such as a rigid body's touching members) do not count.
        """
        pairs = self._core.find_contacts("grid")           # rows, from the engine's grid
        if not len(pairs):
            return
        ids = self._core.ids()
        pairs = pairs[(ids[pairs] >= first_new).any(axis=1)]   # ids only grow: the new ones are >= first_new
        x, r = self.positions.astype(np.float64), self.radii.astype(np.float64)
        a, b = pairs[:, 0], pairs[:, 1]
        depth = r[a] + r[b] - np.linalg.norm(x[a] - x[b], axis=1)
        deep = np.flatnonzero(depth > 0.5 * np.minimum(r[a], r[b]))
        if not len(deep):
            return
        self._overlap_warned = True
        worst = deep[np.argmax(depth[deep])]
        warnings.warn(
            f"{len(deep)} particle pair(s) overlap by more than half the smaller radius after add_particles "
            f"(deepest {depth[worst]:.3g} m, ids {ids[a[worst]]} and {ids[b[worst]]}); the solver pushes them "
            "apart at up to max_push_speed. verletpp.builders.fill spawns without overlap. "
            "(Shown once per world.)", OverlapWarning, stacklevel=3)

    def contact_events(self) -> Events:
        """Every contact, as arrays (call it from an :meth:`on_frame` callback).

        ``pairs`` (K, 2) particle ids (a < b, sorted), ``points`` (middle of the overlap),
        ``normals`` (from b to a), ``depths``; ``collider_pairs`` (C, 2) as (particle id,
        collider index), ``collider_points`` (on the surface), ``collider_normals``
        (outward), ``collider_depths``; and ``began`` / ``ended`` / ``collider_began`` /
        ``collider_ended``: the pairs that started or stopped touching since the previous
        update. With ``contact_events=True`` the engine updates them after every frame;
        otherwise each call updates them from the current state.
        """
        if not self._core.settings()["contact_events"]:
            self._core.update_contact_events()
        events = self._core.contact_events()
        # The names of verletpp 0.1's first release, kept for its callers.
        events["collider_particles"] = events["collider_pairs"][:, 0]
        events["collider_index"] = events["collider_pairs"][:, 1]
        return events

    @property
    def stats(self) -> dict:
        """Counts and per-stage times (ms, summed over substeps) of the last frame, and ``escaped``:
        particles outside the colliders' container now (None without one; see :mod:`verletpp.metrics`)."""
        from .metrics import container_bounds, outside

        stats = self._core.stats()
        # The container's corners take longer than the frame of a small scene: they are found
        # again only when the colliders change (colliders() gives each as it was added, so a
        # moving one counts where it started, as metrics.escaped always did).
        colliders = self._core.colliders()
        if self._container is None or not _same_description(self._container[0], colliders):
            self._container = (colliders, container_bounds(colliders))
        stats["escaped"] = outside(self.positions, self._container[1])
        return stats

    # ----------------------------------------------------------------- snapshots
    def snapshot(self, state_only: bool = False) -> bytes:
        """The world as bytes (versioned, checksummed): restoring them gives back this moment,
        and the same future bit for bit (every constraint type, sleep, contact events, the
        impulses the contact solver carries). A full snapshot rebuilds the world anywhere
        (:meth:`from_snapshot`); ``state_only=True`` leaves out what does not move (radii,
        masses, constraints, colliders, ...), about 30 bytes per 2D particle, and restores only
        into a world of the same layout (this one, or a copy, until particles or constraints
        are added or removed, or one breaks). Callbacks and ``groups`` are not in it."""
        return bytes(self._core.snapshot(bool(state_only)))

    def restore(self, data: bytes) -> None:
        """Returns the world to a snapshot's moment (see :meth:`snapshot`). Into the same
        layout only the state is copied (views stay valid); a full snapshot of another layout
        replaces the whole world (live numpy views raise BufferError). Truncated, corrupted or
        mismatched data raise ValueError and leave the world unchanged. The thread count stays."""
        self._core.restore(_snapshot_bytes(data))
        self._first_unchecked_id = None

    @classmethod
    def from_snapshot(cls, data: bytes, threads: int = 0) -> World:
        """A new world from a full snapshot (settings included), stepping on ``threads``
        threads (0 = all; results never depend on it)."""
        data = _snapshot_bytes(data)
        world = cls(dim=int(_core.snapshot_dimension(data)), threads=threads)
        world._core.restore(data)
        return world

    def state_hash(self) -> int:
        """64-bit hash of every position and displacement (so of the previous positions too), bit for bit."""
        return int(self._core.state_hash())

    def find_contacts(self, method: str = "grid") -> IdArray:
        """(K, 2) particle ids of overlapping pairs at the current positions, sorted, without solving.

        ``method`` is ``"grid"`` or ``"brute_force"``; the two always agree.
        """
        if method not in ("grid", "brute_force"):
            raise ValueError(f"method must be 'grid' or 'brute_force', got {method!r}")
        rows = self._core.find_contacts(method)
        return self.ids[rows] if len(rows) else rows

    def contact_impulses(self) -> dict[str, np.ndarray]:
        """The impulses the contact solver carries into the next frame (its warm start): ``ids``
        (K, 2) touching pairs, ``normal`` (K,) and ``tangent`` (K, dim) as forces in N (side a's
        share; b gets the opposite). Saved scenes, copies and pickles carry them, so that a
        restored pile goes on resting instead of settling again."""
        out = self._core.contact_impulses()
        return {"ids": out["ids"], "normal": out["normal"], "tangent": out["tangent"]}

    def set_contact_impulses(self, ids: npt.ArrayLike, normal: npt.ArrayLike, tangent: npt.ArrayLike) -> None:
        """Replaces the carried contact impulses (as contact_impulses() gives them)."""
        pairs = int_array(ids, "ids", (None, 2))
        n = float_array(normal, "normal", (len(pairs),), dtype=np.float64)
        t = float_array(tangent, "tangent", (len(pairs), self._dim), dtype=np.float64)
        self._core.set_contact_impulses(np.ascontiguousarray(pairs[:, 0]), np.ascontiguousarray(pairs[:, 1]), n, t)

    def __copy__(self) -> World:
        raise TypeError("copy.copy(world) would give two World objects one engine; copy.deepcopy(world) "
                        "(or pickle) makes an independent world")

    def __reduce__(self) -> tuple[Any, ...]:
        """copy.deepcopy and pickle: a full snapshot (so the copy's future is the original's bit
        for bit), the thread count and the named groups. Callbacks are not copied."""
        return (_world_from_snapshot, (self.snapshot(), self.settings["threads"], self.groups))

    def __repr__(self) -> str:
        return (f"World(dim={self._dim}, particles={len(self)}, constraints={sum(self.constraint_counts.values())}, "
                f"colliders={len(self.colliders)})")


def _world_from_snapshot(data: bytes, threads: int, groups: dict[str, IdArray]) -> World:
    """The other half of World.__reduce__."""
    world = World.from_snapshot(data, threads=threads)
    world.groups = {name: np.array(ids) for name, ids in groups.items()}
    return world


def _snapshot_bytes(data: Any) -> bytes:
    if not isinstance(data, (bytes, bytearray, memoryview)):
        raise TypeError(f"data must be bytes (from World.snapshot), got {type(data).__name__}")
    return bytes(data)


def _bools(value: bool | npt.ArrayLike, name: str, n: int) -> npt.NDArray[np.bool_]:
    """`value` as (n,) bools: one bool for all, or one each."""
    flags = np.asarray(value)
    if flags.dtype != np.bool_:
        raise TypeError(f"{name} must be a bool or an array of bools, got dtype {flags.dtype}")
    try:
        return np.ascontiguousarray(np.broadcast_to(flags, (n,)))
    except ValueError:
        raise ValueError(f"{name} must have shape ({n},), got {flags.shape}") from None
