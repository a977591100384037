"""Scene files (JSON, versioned): the Scene model, reading and writing.

A scene describes a world fully: settings, materials, particles, every constraint type
(distance, angle, shape groups, area/volume, pins), collision exclusions and colliders. :func:`read_scene` parses and validates a file (errors name the file and the
field); :meth:`Scene.build` makes a :class:`~verletpp.World`; :func:`save_scene` writes a
world or a scene back. The format is documented in docs/scene-format.md; the packaged scenes
are in :mod:`verletpp.scene_library`.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import math
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import geometry
from .world import DEFAULTS, World, mass_from_density

FORMAT = "verletpp-scene"
VERSION = 2
#: Version 1 is version 2 without the contact and sleep settings, contact_impulses and the
#: particles' sleep state (asleep, slow_time).
READABLE_VERSIONS = (1, 2)
_COLLIDER_FIELDS = {
    "box": ("center", "half_extents"),
    "oriented_box": ("center", "half_extents", "rotation"),
    "sphere": ("center", "radius"),
    "capsule": ("start", "end", "radius"),
    "half_plane": ("point", "normal"),
}
_SHAPE_TYPES = ("sampled", "union", "intersection", "subtraction", "smooth_union")
_SETTINGS = ("damping", "cell_size", "restitution_threshold", "max_push_speed", "contact_hertz", "contact_damping_ratio",
             "sleep_speed", "sleep_time")
ALL_BITS = 0xFFFFFFFF
FLOAT32_MAX = float(np.finfo(np.float32).max)


class SceneError(ValueError):
    """A malformed scene: the message names the file and the field."""


@dataclasses.dataclass
class Scene:
    """A world's description in arrays. ``mass`` NaN entries follow the density rule."""

    name: str
    dim: int
    gravity: tuple
    frame_dt: float = 1 / 60
    frames: int = 600
    substeps: int = DEFAULTS["substeps"]
    iterations: int = DEFAULTS["iterations"]
    density: float = 1.0
    about: str = ""
    settings: dict = dataclasses.field(default_factory=dict)
    materials: dict = dataclasses.field(default_factory=lambda: {"default": (0.0, 0.0)})
    positions: np.ndarray = None
    radius: np.ndarray = None
    mass: np.ndarray = None
    kinematic: np.ndarray = None
    group: np.ndarray = None
    material: np.ndarray = None          # names, one per particle
    velocity: np.ndarray | None = None
    asleep: np.ndarray | None = None      # bool per particle (World.asleep), or None: all awake
    slow_time: np.ndarray | None = None   # s per particle (World.slow_times), or None: all 0
    collision_group: np.ndarray = None   # uint32 bits, default 1 (see World.set_collision_filter)
    collision_mask: np.ndarray = None    # uint32 bits, default all
    bullet: np.ndarray | None = None      # bool per particle (World.bullets), or None: none
    pairs: np.ndarray = None             # (M, 2) particle indices in this scene
    rest_length: np.ndarray = None       # NaN = the distance at build time
    compliance: np.ndarray = None
    break_strain: np.ndarray = None      # 0 = never breaks
    break_force: np.ndarray = None       # N; 0 = never breaks
    damping: np.ndarray = None           # 1/s along the constraint
    rope: np.ndarray = None              # True: resists stretching only
    long_range: np.ndarray = None        # True: a long-range attachment (implies rope)
    path: np.ndarray = None              # (M, 2) constraint indices of an attachment's links; -1 none
    colliders: list = dataclasses.field(default_factory=list)
    #: Structures as JSON-ready dicts with particle indices of this scene (see docs/scene-format.md).
    angle_constraints: list = dataclasses.field(default_factory=list)
    shape_groups: list = dataclasses.field(default_factory=list)
    volume_constraints: list = dataclasses.field(default_factory=list)
    pins: list = dataclasses.field(default_factory=list)
    collision_exclusions: np.ndarray = None   # (K, 2) particle indices
    #: The contact solver's warm start (World.contact_impulses, with particle indices of this
    #: scene): {"pairs": (K, 2), "normal": (K,), "tangent": (K, dim)}, or None.
    contact_impulses: dict | None = None

    def __post_init__(self) -> None:
        d = self.dim
        empty = lambda shape, dtype=np.float64: np.zeros(shape, dtype)  # noqa: E731
        self.positions = empty((0, d)) if self.positions is None else np.asarray(self.positions, np.float64).reshape(-1, d)
        n = len(self.positions)
        self.radius = empty(n) if self.radius is None else np.broadcast_to(np.asarray(self.radius, np.float64), (n,)).copy()
        self.mass = np.full(n, np.nan) if self.mass is None else np.broadcast_to(np.asarray(self.mass, np.float64), (n,)).copy()
        self.kinematic = np.zeros(n, bool) if self.kinematic is None else np.broadcast_to(np.asarray(self.kinematic, bool), (n,)).copy()
        self.group = np.full(n, "default", object) if self.group is None else np.broadcast_to(np.asarray(self.group, object), (n,)).copy()
        self.material = np.full(n, next(iter(self.materials)), object) if self.material is None else np.broadcast_to(np.asarray(self.material, object), (n,)).copy()
        self.collision_group = (np.ones(n, np.int64) if self.collision_group is None
                                else np.broadcast_to(np.asarray(self.collision_group, np.int64), (n,)).copy())
        self.collision_mask = (np.full(n, ALL_BITS, np.int64) if self.collision_mask is None
                               else np.broadcast_to(np.asarray(self.collision_mask, np.int64), (n,)).copy())
        self.pairs = np.zeros((0, 2), np.int64) if self.pairs is None else np.asarray(self.pairs, np.int64).reshape(-1, 2)
        m = len(self.pairs)
        self.rest_length = np.full(m, np.nan) if self.rest_length is None else np.broadcast_to(np.asarray(self.rest_length, np.float64), (m,)).copy()
        self.compliance = np.zeros(m) if self.compliance is None else np.broadcast_to(np.asarray(self.compliance, np.float64), (m,)).copy()
        self.break_strain = np.zeros(m) if self.break_strain is None else np.broadcast_to(np.asarray(self.break_strain, np.float64), (m,)).copy()
        self.break_force = np.zeros(m) if self.break_force is None else np.broadcast_to(np.asarray(self.break_force, np.float64), (m,)).copy()
        self.damping = np.zeros(m) if self.damping is None else np.broadcast_to(np.asarray(self.damping, np.float64), (m,)).copy()
        self.rope = np.zeros(m, bool) if self.rope is None else np.broadcast_to(np.asarray(self.rope, bool), (m,)).copy()
        self.long_range = np.zeros(m, bool) if self.long_range is None else np.broadcast_to(np.asarray(self.long_range, bool), (m,)).copy()
        self.path = np.full((m, 2), -1, np.int64) if self.path is None else np.asarray(self.path, np.int64).reshape(m, 2)
        self.collision_exclusions = (np.zeros((0, 2), np.int64) if self.collision_exclusions is None
                                     else np.asarray(self.collision_exclusions, np.int64).reshape(-1, 2))

    @property
    def particle_count(self) -> int:
        return len(self.positions)

    @property
    def constraint_count(self) -> int:
        """Constraints of every type (distance, angle, shape groups, volumes, pins)."""
        return (len(self.pairs) + len(self.angle_constraints) + len(self.shape_groups) + len(self.volume_constraints)
                + len(self.pins))

    def build(self, threads: int = 0, **settings) -> World:
        """A new World holding this scene. ``settings`` override the scene's (e.g. substeps=16).
        What the engine refuses (a non-orthonormal rotation, a mass that float32 cannot hold,
        ...) raises a SceneError naming the scene."""
        try:
            return self._build(threads, **settings)
        except SceneError:
            raise
        except (ValueError, IndexError, TypeError) as error:
            raise SceneError(f"{self.name}: {error}") from None

    def _build(self, threads: int, **settings) -> World:
        options = dict(gravity=self.gravity, substeps=self.substeps, iterations=self.iterations, threads=threads)
        options.update(self.settings)
        options.update(settings)
        world = World(dim=self.dim, **options)
        index = {name: world.add_material(*m) for name, m in self.materials.items()}
        n = self.particle_count
        mass = scene_masses(self)
        materials = np.array([index[m] for m in self.material], np.int64) if n else np.zeros(0, np.int64)
        ids = world.add_particles(self.positions, radius=self.radius, mass=mass, kinematic=self.kinematic,
                                  material=materials, velocities=self.velocity) if n else np.zeros(0, np.int64)
        filtered = (self.collision_group != 1) | (self.collision_mask != ALL_BITS)
        if np.any(filtered):
            world.set_collision_filter(ids[filtered], self.collision_group[filtered], self.collision_mask[filtered])
        if self.bullet is not None and np.any(self.bullet):
            world.set_bullet(ids[np.asarray(self.bullet, bool)])
        if len(self.pairs):
            rest = scene_rest_lengths(self)
            links, attached = ~self.long_range, self.long_range
            link_ids = world.add_distance_constraints(
                ids[self.pairs[links]], rest_length=rest[links], compliance=self.compliance[links],
                break_strain=self.break_strain[links], break_force=self.break_force[links],
                damping=self.damping[links], rope=self.rope[links])
            if attached.any():
                # A path names links by their index in the file; each got the next id in turn.
                id_of_index = np.full(len(self.pairs), -1, np.int64)
                id_of_index[links] = link_ids
                path = self.path[attached]
                world.add_long_range_attachments(ids[self.pairs[attached]], rest_length=rest[attached],
                                                 path=np.where(path >= 0, id_of_index[np.maximum(path, 0)], -1))
        _add_structures(world, self, ids)
        for c in self.colliders:
            add_collider_document(world, c, index[c.get("material", next(iter(self.materials)))])
        if self.contact_impulses is not None and len(self.contact_impulses["pairs"]):
            c = self.contact_impulses
            world.set_contact_impulses(ids[c["pairs"]], c["normal"], c["tangent"])
        if n and (self.asleep is not None or self.slow_time is not None):   # last: every other edit wakes all
            world.set_sleep_state(np.zeros(n, bool) if self.asleep is None else self.asleep,
                                  np.zeros(n) if self.slow_time is None else self.slow_time, ids)
        # What save_scene needs back (names, timing, text), not a second copy of every array.
        world.scene = Scene(name=self.name, dim=self.dim, gravity=self.gravity, frame_dt=self.frame_dt,
                            frames=self.frames, substeps=self.substeps, iterations=self.iterations,
                            density=self.density, about=self.about, settings=dict(self.settings),
                            materials=dict(self.materials))
        world.groups = {g: ids[self.group == g] for g in dict.fromkeys(self.group)}
        return world


def scene_masses(scene: Scene) -> np.ndarray:
    """(N,) float64 masses as the scene's world gets them: ``scene.mass``, NaN entries by the density rule."""
    mass = np.asarray(scene.mass, np.float64).copy()
    rule = np.isnan(mass)
    mass[rule] = mass_from_density(scene.radius, scene.density, scene.dim)[rule]
    return mass


def scene_rest_lengths(scene: Scene) -> np.ndarray:
    """(M,) rest lengths, NaN entries replaced by the constraint's length in the scene."""
    rest = np.asarray(scene.rest_length, np.float64).copy()
    if len(rest):
        x = np.asarray(scene.positions, np.float64)
        current = np.linalg.norm(x[scene.pairs[:, 0]] - x[scene.pairs[:, 1]], axis=1)
        rest[np.isnan(rest)] = current[np.isnan(rest)]
    return rest


def _add_structures(world: World, scene: Scene, ids: np.ndarray) -> None:
    """Angle constraints, shape groups, volumes, pins and exclusions, in that order.

    What the reader cannot check alone (a ring that encloses nothing, offsets off their
    centre of mass) fails here, as a SceneError naming the scene and the entry."""
    def each(section: str, items: list, add: Callable[[Any], Any]) -> None:
        for k, item in enumerate(items):
            try:
                add(item)
            except (ValueError, IndexError) as error:
                raise SceneError(f"{scene.name}: {section}[{k}]: {error}") from None

    try:
        _add_angles(world, scene, ids)
    except (ValueError, IndexError) as error:
        raise SceneError(f"{scene.name}: angle_constraints: {error}") from None
    each("shape_groups", scene.shape_groups, lambda g: world.add_shape_group(
        ids[g["particles"]], g.get("stiffness", 1.0), collide_within=g.get("collide_within", False),
        rest_offsets=g.get("rest_offsets"), rotation=g.get("rotation")))
    each("volume_constraints", scene.volume_constraints, lambda v: world.add_volume_constraint(
        ids[np.asarray(v["faces"], np.int64)], v.get("pressure", 1.0), v.get("compliance", 0.0),
        rest_volume=v.get("rest_volume")))
    each("pins", scene.pins, lambda p: world.add_pins(
        ids[[p["particle"]]], None if p.get("target") is None else [p["target"]], p.get("compliance", 0.0)))
    if len(scene.collision_exclusions):
        world.exclude_collisions(ids[scene.collision_exclusions])


def _add_angles(world: World, scene: Scene, ids: np.ndarray) -> None:
    if scene.angle_constraints:
        a = scene.angle_constraints
        triples = np.array([c["particles"] for c in a], np.int64)
        limits = {}
        if all("min_angle" in c for c in a):
            limits = dict(min_angle=[c["min_angle"] for c in a], max_angle=[c["max_angle"] for c in a])
        elif any("min_angle" in c for c in a):     # mixed: add the held-current ones apart
            for c in a:
                one = {k: c[k] for k in ("min_angle", "max_angle") if k in c}
                world.add_angle_constraints(ids[[c["particles"]]], compliance=c.get("compliance", 0.0), **one)
            a = []
        if a:
            world.add_angle_constraints(ids[triples], compliance=[c.get("compliance", 0.0) for c in a], **limits)


def add_collider_document(world: World, c: dict, material: int) -> int:
    """Adds a collider given as a scene document (its shape's fields, a motion); its index."""
    shape = geometry.from_document({k: v for k, v in c.items() if k not in ("name", "material", "motion")})
    index = world.add_collider(shape, material=material)
    motion = c.get("motion")
    if motion:
        if "pivot" in motion:
            world.set_collider_pivot(index, motion["pivot"])
        if "position" in motion or "rotation" in motion:
            world.set_collider_pose(index, motion.get("position", world.collider_motion(index)["position"]),
                                    motion.get("rotation"))
        if "velocity" in motion or "angular_velocity" in motion:
            world.set_collider_velocity(index, motion.get("velocity"), motion.get("angular_velocity", 0.0))
    return index


def _collider_motion_document(world: World, index: int) -> dict | None:
    """A collider's motion for its scene entry, or None when it is still where it was added."""
    m = world.collider_motion(index)
    dim = len(m["pivot"])
    home = m["position"] == m["pivot"] and np.array_equal(m["rotation"], np.eye(dim))
    if home and not any(m["velocity"]) and not any(m["angular_velocity"]):
        return None
    spin = m["angular_velocity"][2] if dim == 2 else m["angular_velocity"]
    return {"pivot": m["pivot"], "position": m["position"], "rotation": m["rotation"], "velocity": m["velocity"],
            "angular_velocity": spin}


# ----------------------------------------------------------------------------- reading
class _Reader:
    """Field access that turns every problem into a SceneError naming file and field."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, field: str, problem: str):
        raise SceneError(f"{self.source}: {field}: {problem}")

    def get(self, obj: dict, key: str, where: str, default: Any = ...) -> Any:
        if not isinstance(obj, dict):
            self.fail(where, f"must be an object, got {type(obj).__name__}")
        if key not in obj:
            if default is ...:
                self.fail(f"{where}.{key}" if where else key, "is missing")
            return default
        return obj[key]

    def number(self, value: Any, field: str, low: float | None = None, strict: bool = False, integer: bool = False) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)) or (integer and not isinstance(value, int)):
            self.fail(field, f"must be {'an integer' if integer else 'a number'}, got {value!r}")
        if integer and not -2**31 <= value < 2**31:   # the engine's counts are 32-bit
            self.fail(field, f"must be a 32-bit integer, got {value!r}")
        # The engine computes in float32: a finite float64 past its range would become inf.
        if not integer and not (math.isfinite(value) and abs(value) <= FLOAT32_MAX):
            self.fail(field, f"must be finite in float32 (|x| <= 3.4e38), got {value!r}")
        if low is not None and (value <= low if strict else value < low):
            self.fail(field, f"must be {'>' if strict else '>='} {low}, got {value!r}")
        return value

    def vector(self, value: Any, field: str, dim: int) -> list:
        if not isinstance(value, list) or len(value) != dim:
            self.fail(field, f"must be a list of {dim} numbers, got {value!r}")
        return [self.number(v, f"{field}[{k}]") for k, v in enumerate(value)]


#: The largest scene file :func:`read_scene` reads unless told otherwise (128 MiB: about 600k
#: particles as :func:`save_scene` writes them; parsing holds several times a file's size).
#: Larger worlds travel better as snapshots (:meth:`World.snapshot`).
MAX_SCENE_BYTES = 128 * 2**20


def read_scene(path_or_name: str | os.PathLike, max_bytes: int = MAX_SCENE_BYTES) -> Scene:
    """Reads a scene file, or a packaged scene by name (see :func:`list_scenes`). A file longer
    than ``max_bytes`` is refused before it is parsed (a SceneError)."""
    if isinstance(max_bytes, bool) or not isinstance(max_bytes, int) or max_bytes < 0:
        raise ValueError(f"max_bytes must be an integer >= 0, got {max_bytes!r}")
    from . import scene_library     # (it builds scenes with this module: imported when needed)

    name = os.fspath(path_or_name)
    if name in scene_library.GENERATORS:
        return scene_library.GENERATORS[name]()
    path = scene_library.packaged_path(name) or Path(name)
    try:
        with open(path, "rb") as file:   # a file's size, then what it gives (a pipe has no size)
            size = os.fstat(file.fileno()).st_size
            text = file.read(max_bytes + 1) if size <= max_bytes else b""
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file (packaged scenes: {', '.join(scene_library.list_scenes())})") \
            from None
    except OSError as error:
        raise SceneError(f"{path}: cannot read: {error}") from None
    if len(text) > max_bytes or size > max_bytes:
        raise SceneError(f"{path}: longer than {max_bytes:,} bytes, the most a scene file may be (max_bytes; "
                         "the CLI's --max-scene-mb); a world this large travels better as a snapshot") from None
    # json.loads tells UTF-8, -16 and -32 apart itself
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise SceneError(f"{path}: not valid JSON: {error}") from None
    except UnicodeDecodeError as error:
        raise SceneError(f"{path}: not valid JSON text (UTF-8, -16 or -32): {error.reason}") from None
    except RecursionError:
        raise SceneError(f"{path}: not a scene: nested too deeply") from None
    return scene_from_dict(data, str(path))


SCHEMA_PATH = Path(__file__).parent / "scene.schema.json"


@functools.lru_cache(maxsize=1)
def _schema_validator() -> Any:
    import jsonschema

    schema = json.loads(SCHEMA_PATH.read_text())
    return jsonschema.Draft202012Validator(schema)


def _json_path(parts: Any) -> str:
    """``particles[3].position`` from jsonschema's path deque."""
    text = ""
    for part in parts:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text or "(top level)"


def _check_schema(r: _Reader, data: Any) -> None:
    """The structure of the document (keys, types, ranges) against scene.schema.json; the
    first problem becomes a SceneError naming its path (an unknown key by its own path)."""
    import jsonschema

    error = jsonschema.exceptions.best_match(_schema_validator().iter_errors(data))
    if error is None:
        return
    parts = list(error.absolute_path)
    if error.validator == "additionalProperties":
        key = next(k for k in error.instance if k not in error.schema.get("properties", {}))
        r.fail(_json_path(parts + [key]), "unknown key")
    if "propertyNames" in error.absolute_schema_path:   # a collider field its type does not have
        r.fail(_json_path(parts + [error.instance]), "unknown key")
    if error.validator == "required":
        key = next(k for k in error.validator_value if k not in error.instance)
        r.fail(_json_path(parts + [key]), "is missing")
    r.fail(_json_path(parts), error.message)


def scene_from_dict(data: dict, source: str = "<scene>") -> Scene:
    """Validates a parsed scene document and returns the Scene."""
    r = _Reader(source)
    if not isinstance(data, dict):
        r.fail("(top level)", "must be a JSON object")
    _check_schema(r, data)
    if r.get(data, "format", "") != FORMAT:
        r.fail("format", f"must be {FORMAT!r}, got {data.get('format')!r}")
    version = r.get(data, "version", "")
    if isinstance(version, bool) or version not in READABLE_VERSIONS:
        r.fail("version", f"must be one of {list(READABLE_VERSIONS)}, got {version!r}")
    dim = r.get(data, "dim", "")
    if not isinstance(dim, int) or isinstance(dim, bool) or dim not in (2, 3):   # 2.0 is no dimension
        r.fail("dim", f"must be 2 or 3, got {dim!r}")
    scene_name = r.get(data, "name", "", default=Path(source).stem)
    gravity = r.vector(r.get(data, "gravity", "", [0.0, -9.81, 0.0][:dim]), "gravity", dim)
    frame_dt = r.number(r.get(data, "frame_dt", "", 1 / 60), "frame_dt", 0, strict=True)
    frames = r.number(r.get(data, "frames", "", 600), "frames", 0, integer=True)
    substeps = r.number(r.get(data, "substeps", "", DEFAULTS["substeps"]), "substeps", 1, integer=True)
    iterations = r.number(r.get(data, "iterations", "", DEFAULTS["iterations"]), "iterations", 0, integer=True)
    density = r.number(r.get(data, "density", "", 1.0), "density", 0, strict=True)
    settings = {}
    for key in _SETTINGS:
        if key in data:
            settings[key] = r.number(data[key], key, 0)
    if "sleep" in data:
        if not isinstance(data["sleep"], bool):
            r.fail("sleep", f"must be true or false, got {data['sleep']!r}")
        settings["sleep"] = data["sleep"]
    raw_materials = r.get(data, "materials", "", {"default": {"friction": 0.0, "restitution": 0.0}})
    if not isinstance(raw_materials, dict) or not raw_materials:
        r.fail("materials", "must be a non-empty object of name -> {friction, restitution}")
    materials = {}
    for name, m in raw_materials.items():
        friction = r.number(r.get(m, "friction", f"materials.{name}", 0.0), f"materials.{name}.friction", 0)
        restitution = r.number(r.get(m, "restitution", f"materials.{name}", 0.0), f"materials.{name}.restitution", 0)
        if restitution > 1:
            r.fail(f"materials.{name}.restitution", f"must be <= 1, got {restitution!r}")
        materials[name] = (float(friction), float(restitution))
    default_material = next(iter(materials))

    particles = r.get(data, "particles", "")
    if not isinstance(particles, list):
        r.fail("particles", "must be a list")
    n = len(particles)
    positions = np.zeros((n, dim))
    radius, mass = np.zeros(n), np.full(n, np.nan)
    kinematic = np.zeros(n, bool)
    group, material = np.empty(n, object), np.empty(n, object)
    velocity = np.zeros((n, dim))
    collision_group, collision_mask = np.ones(n, np.int64), np.full(n, ALL_BITS, np.int64)
    asleep, slow_time, bullet = np.zeros(n, bool), np.zeros(n), np.zeros(n, bool)
    for i, p in enumerate(particles):
        where = f"particles[{i}]"
        positions[i] = r.vector(r.get(p, "position", where), f"{where}.position", dim)
        radius[i] = r.number(r.get(p, "radius", where), f"{where}.radius", 0, strict=True)
        if "mass" in p:
            mass[i] = r.number(p["mass"], f"{where}.mass", 0, strict=True)
        k = r.get(p, "kinematic", where, False)
        if not isinstance(k, bool):
            r.fail(f"{where}.kinematic", f"must be true or false, got {k!r}")
        kinematic[i] = k
        g = r.get(p, "group", where, "default")
        if not isinstance(g, str):
            r.fail(f"{where}.group", f"must be a string, got {g!r}")
        group[i] = g
        mat = r.get(p, "material", where, default_material)
        if mat not in materials:
            r.fail(f"{where}.material", f"must name a material ({', '.join(materials)}), got {mat!r}")
        material[i] = mat
        if "velocity" in p:
            velocity[i] = r.vector(p["velocity"], f"{where}.velocity", dim)
        collision_group[i] = p.get("collision_group", 1)
        collision_mask[i] = p.get("collision_mask", ALL_BITS)
        a = r.get(p, "asleep", where, False)
        if not isinstance(a, bool):
            r.fail(f"{where}.asleep", f"must be true or false, got {a!r}")
        asleep[i] = a
        fast = r.get(p, "bullet", where, False)
        if not isinstance(fast, bool):
            r.fail(f"{where}.bullet", f"must be true or false, got {fast!r}")
        bullet[i] = fast
        if "slow_time" in p:
            slow_time[i] = r.number(p["slow_time"], f"{where}.slow_time", 0)

    constraints = r.get(data, "distance_constraints", "", [])
    if not isinstance(constraints, list):
        r.fail("distance_constraints", "must be a list")
    m = len(constraints)
    pairs = np.zeros((m, 2), np.int64)
    rest, compliance, break_strain, break_force = np.full(m, np.nan), np.zeros(m), np.zeros(m), np.zeros(m)
    damping, rope, long_range = np.zeros(m), np.zeros(m, bool), np.zeros(m, bool)
    path = np.full((m, 2), -1, np.int64)
    for k, c in enumerate(constraints):
        where = f"distance_constraints[{k}]"
        for j, end in enumerate(("a", "b")):
            index = r.number(r.get(c, end, where), f"{where}.{end}", 0, integer=True)
            if index >= n:
                r.fail(f"{where}.{end}", f"must be a particle index < {n}, got {index}")
            pairs[k, j] = index
        if pairs[k, 0] == pairs[k, 1]:
            r.fail(where, f"joins particle {pairs[k, 0]} to itself")
        if c.get("rest_length") is not None:
            rest[k] = r.number(c["rest_length"], f"{where}.rest_length", 0)
        compliance[k] = r.number(r.get(c, "compliance", where, 0.0), f"{where}.compliance", 0)
        if c.get("break_strain") is not None:
            break_strain[k] = r.number(c["break_strain"], f"{where}.break_strain", 0)
        if c.get("break_force") is not None:
            break_force[k] = r.number(c["break_force"], f"{where}.break_force", 0)
        damping[k] = r.number(r.get(c, "damping", where, 0.0), f"{where}.damping", 0)
        for key, flags in (("rope", rope), ("long_range", long_range)):
            flag = r.get(c, key, where, False)
            if not isinstance(flag, bool):
                r.fail(f"{where}.{key}", f"must be true or false, got {flag!r}")
            flags[k] = flag
        if c.get("path") is not None:
            span = c["path"]
            if not long_range[k]:
                r.fail(f"{where}.path", "belongs to long-range attachments only")
            if (not isinstance(span, list) or len(span) != 2
                    or not all(isinstance(v, int) and not isinstance(v, bool) for v in span)
                    or not 0 <= span[0] <= span[1] < m):
                r.fail(f"{where}.path", f"must be [first, last] constraint indices of this file, got {span!r}")
            path[k] = span
        if long_range[k] and (compliance[k] or break_strain[k] or break_force[k] or damping[k]):
            r.fail(where, "is a long-range attachment: rigid, undamped and unbreakable (no compliance, "
                          "break_strain, break_force or damping)")
    for k in np.flatnonzero(long_range & (path[:, 0] >= 0)):
        if long_range[path[k]].any():   # the links' ids are a range; attachments have ids of their own
            r.fail(f"distance_constraints[{k}].path", f"must name links, not long-range attachments, got {path[k].tolist()}")

    structures = _read_structures(r, data, n, dim)

    colliders = _read_colliders(r, data, dim, materials, default_material)

    return Scene(name=str(scene_name), about=str(data.get("about", "")), dim=dim, gravity=tuple(gravity),
                 frame_dt=float(frame_dt), frames=int(frames), substeps=int(substeps), iterations=int(iterations),
                 density=float(density), settings=settings, materials=materials, positions=positions, radius=radius,
                 mass=mass, kinematic=kinematic, group=group, material=material,
                 velocity=velocity if np.any(velocity) else None, collision_group=collision_group,
                 collision_mask=collision_mask, asleep=asleep if asleep.any() else None,
                 bullet=bullet if bullet.any() else None,
                 slow_time=slow_time if slow_time.any() else None, pairs=pairs, rest_length=rest,
                 compliance=compliance, break_strain=break_strain, break_force=break_force, damping=damping, rope=rope, long_range=long_range,
                 path=path, colliders=colliders,
                 **structures)


def _read_colliders(r: _Reader, data: dict, dim: int, materials: dict, default_material: str) -> list:
    colliders = []
    raw_colliders = r.get(data, "colliders", "", [])
    if not isinstance(raw_colliders, list):
        r.fail("colliders", "must be a list")
    for k, c in enumerate(raw_colliders):
        where = f"colliders[{k}]"
        kind = r.get(c, "type", where)
        if kind in _SHAPE_TYPES or "motion" in c:   # the engine checks these (one home of the rules)
            out = _read_shape(r, c, where, dim)
        elif kind not in _COLLIDER_FIELDS:
            r.fail(f"{where}.type", f"must be one of {', '.join((*_COLLIDER_FIELDS, *_SHAPE_TYPES))}, got {kind!r}")
        else:
            out = _read_collider(r, c, where, dim, kind)
        mat = c.get("material", default_material)
        if mat not in materials:
            r.fail(f"{where}.material", f"must name a material ({', '.join(materials)}), got {mat!r}")
        out["material"] = mat
        if "name" in c:
            out["name"] = str(c["name"])
        colliders.append(out)
    return colliders


def _read_shape(r: _Reader, c: dict, where: str, dim: int) -> dict:
    """A sampled field, a composition or a moving collider: read by :func:`geometry.from_document`
    and checked by adding it to an empty world of the scene's dimension (the one home of those
    rules)."""
    doc = {k: v for k, v in c.items() if k not in ("name", "material")}
    try:
        add_collider_document(World(dim=dim), doc, 0)
    except (ValueError, TypeError, IndexError, KeyError) as error:
        r.fail(where, str(error))
    return doc


def _read_collider(r: _Reader, c: dict, where: str, dim: int, kind: str) -> dict:
    out = {"type": kind}
    for field in _COLLIDER_FIELDS[kind]:
        value = r.get(c, field, where)
        if field == "radius":
            out[field] = r.number(value, f"{where}.radius", 0, strict=True)
        elif field == "rotation":
            if not isinstance(value, list) or len(value) != dim:
                r.fail(f"{where}.rotation", f"must be a {dim}x{dim} list of rows")
            out[field] = [r.vector(row, f"{where}.rotation[{i}]", dim) for i, row in enumerate(value)]
        else:
            out[field] = r.vector(value, f"{where}.{field}", dim)
    if kind in ("box", "oriented_box") and min(out["half_extents"]) <= 0:
        r.fail(f"{where}.half_extents", f"must be > 0, got {out['half_extents']}")
    if kind == "half_plane" and not any(out["normal"]):
        r.fail(f"{where}.normal", "must be a non-zero vector")
    return out


def _read_structures(r: _Reader, data: dict, n: int, dim: int) -> dict:
    """The optional structure sections, validated (indices, numbers, shapes)."""
    def section(key: str) -> list:
        items = r.get(data, key, "", [])
        if not isinstance(items, list):
            r.fail(key, "must be a list")
        return items

    def indices(value: Any, field: str, count: int | None = None) -> list:
        if not isinstance(value, list) or (count is not None and len(value) != count) or not value:
            r.fail(field, f"must be a list of {count or 'one or more'} particle indices, got {value!r}")
        out = [int(r.number(v, f"{field}[{k}]", 0, integer=True)) for k, v in enumerate(value)]
        if max(out) >= n:
            r.fail(field, f"must hold particle indices < {n}, got {max(out)}")
        if len(set(out)) != len(out):
            r.fail(field, f"repeats a particle: {out}")
        return out

    def optional_number(obj: dict, key: str, where: str, low: float | None = None, strict: bool = False) -> dict:
        return {key: float(r.number(obj[key], f"{where}.{key}", low, strict))} if obj.get(key) is not None else {}

    angles = []
    for k, c in enumerate(section("angle_constraints")):
        where = f"angle_constraints[{k}]"
        entry = {"particles": indices(r.get(c, "particles", where), f"{where}.particles", 3)}
        entry.update(optional_number(c, "compliance", where, 0))
        if "angle" in c:
            entry["min_angle"] = entry["max_angle"] = float(r.number(c["angle"], f"{where}.angle"))
        elif ("min_angle" in c) != ("max_angle" in c):
            r.fail(where, "must give min_angle and max_angle together")
        elif "min_angle" in c:
            entry.update(optional_number(c, "min_angle", where))
            entry.update(optional_number(c, "max_angle", where))
            if entry["max_angle"] < entry["min_angle"]:
                r.fail(f"{where}.max_angle", f"must be >= min_angle, got {entry['max_angle']!r}")
        if "min_angle" in entry:
            key = "angle" if "angle" in c else "min_angle/max_angle"
            # float32 pi (a straight joint saved from a world) is just above math.pi
            if dim == 3 and not 0 <= entry["min_angle"] <= entry["max_angle"] <= float(np.float32(math.pi)):
                r.fail(f"{where}.{key}", f"must lie in [0, pi] in 3D, got {entry['min_angle']!r}..{entry['max_angle']!r}")
            if dim == 2 and entry["max_angle"] - entry["min_angle"] > 2 * math.pi:
                r.fail(f"{where}.max_angle", "must lie within 2 pi above min_angle")
        angles.append(entry)
    shapes = []
    for k, g in enumerate(section("shape_groups")):
        where = f"shape_groups[{k}]"
        members = indices(r.get(g, "particles", where), f"{where}.particles")
        entry = {"particles": members, "stiffness": float(r.number(r.get(g, "stiffness", where, 1.0), f"{where}.stiffness", 0))}
        if entry["stiffness"] > 1:
            r.fail(f"{where}.stiffness", f"must be <= 1, got {entry['stiffness']!r}")
        flag = r.get(g, "collide_within", where, False)
        if not isinstance(flag, bool):
            r.fail(f"{where}.collide_within", f"must be true or false, got {flag!r}")
        entry["collide_within"] = flag
        if g.get("rest_offsets") is not None:
            offsets = g["rest_offsets"]
            if not isinstance(offsets, list) or len(offsets) != len(members):
                r.fail(f"{where}.rest_offsets", f"must list one offset per particle ({len(members)})")
            entry["rest_offsets"] = [r.vector(o, f"{where}.rest_offsets[{i}]", dim) for i, o in enumerate(offsets)]
        if g.get("rotation") is not None:
            if "rest_offsets" not in entry:
                r.fail(f"{where}.rotation", "restores a saved group and needs its rest_offsets")
            entry["rotation"] = r.vector(g["rotation"], f"{where}.rotation", 1 if dim == 2 else 4)
            if dim == 3 and abs(math.hypot(*entry["rotation"]) - 1) > 1e-3:
                r.fail(f"{where}.rotation", f"must be a unit quaternion [x, y, z, w], got {entry['rotation']!r}")
        shapes.append(entry)
    volumes = []
    for k, v in enumerate(section("volume_constraints")):
        where = f"volume_constraints[{k}]"
        faces = r.get(v, "faces", where)
        if not isinstance(faces, list) or len(faces) < (3 if dim == 2 else 4):
            r.fail(f"{where}.faces", f"must list the boundary's {'edges' if dim == 2 else 'triangles'} (at least {3 if dim == 2 else 4})")
        entry = {"faces": [indices(f, f"{where}.faces[{i}]", dim) for i, f in enumerate(faces)]}
        entry.update(optional_number(v, "pressure", where, 0, strict=True))
        entry.update(optional_number(v, "compliance", where, 0))
        entry.update(optional_number(v, "rest_volume", where))
        volumes.append(entry)
    pins = []
    for k, p in enumerate(section("pins")):
        where = f"pins[{k}]"
        entry = {"particle": indices([r.get(p, "particle", where)], f"{where}.particle", 1)[0]}
        if p.get("target") is not None:
            entry["target"] = r.vector(p["target"], f"{where}.target", dim)
        entry.update(optional_number(p, "compliance", where, 0))
        pins.append(entry)
    exclusions = [indices(e, f"collision_exclusions[{k}]", 2) for k, e in enumerate(section("collision_exclusions"))]
    impulses = None
    if data.get("contact_impulses") is not None:
        raw = data["contact_impulses"]
        pairs = r.get(raw, "pairs", "contact_impulses")
        normal = r.get(raw, "normal", "contact_impulses")
        tangent = r.get(raw, "tangent", "contact_impulses")
        if not all(isinstance(v, list) for v in (pairs, normal, tangent)) or not len(pairs) == len(normal) == len(tangent):
            r.fail("contact_impulses", "must hold lists pairs, normal and tangent of one length")
        impulses = {"pairs": np.array([indices(p, f"contact_impulses.pairs[{k}]", 2) for k, p in enumerate(pairs)],
                                      np.int64).reshape(-1, 2),
                    "normal": np.array([r.number(v, f"contact_impulses.normal[{k}]", 0) for k, v in enumerate(normal)],
                                       np.float64),
                    "tangent": np.array([r.vector(v, f"contact_impulses.tangent[{k}]", dim) for k, v in enumerate(tangent)],
                                        np.float64).reshape(-1, dim)}
    return {"angle_constraints": angles, "shape_groups": shapes, "volume_constraints": volumes, "pins": pins,
            "collision_exclusions": np.array(exclusions, np.int64).reshape(-1, 2), "contact_impulses": impulses}


def load_scene(path_or_name: str | os.PathLike, threads: int = 0, max_bytes: int = MAX_SCENE_BYTES,
               **settings) -> World:
    """A World built from a scene file or a packaged scene name (``"reference"``, ...)."""
    return read_scene(path_or_name, max_bytes).build(threads=threads, **settings)


# ----------------------------------------------------------------------------- writing
def scene_from_world(world: World, name: str = "saved", frame_dt: float | None = None, frames: int | None = None) -> Scene:
    """The world's current state as a Scene (positions, velocities, masses, constraints, colliders)."""
    base: Scene | None = world.scene
    settings = world.settings
    # World material 0 is the built-in frictionless one; a built scene's are 1.. in its order.
    names = ["none"] + (list(base.materials) if base is not None else [])
    material_names = {k: names[k] if k < len(names) else f"material{k}" for k in range(len(world.materials))}
    used = set(int(m) for m in np.unique(world.particle_materials)) | {d["material"] for d in world.colliders}
    materials = {material_names[k]: world.materials[k] for k in sorted(used)} or {"none": (0.0, 0.0)}
    ids = world.ids
    row_of = {int(i): r for r, i in enumerate(ids)}
    group = np.full(len(world), "default", object)
    for g, members in getattr(world, "groups", {}).items():
        rows = [row_of[int(i)] for i in members if int(i) in row_of]
        group[rows] = g
    c = world.distance_constraints
    lr = world.long_range_attachments
    # The file's distance constraints: the links, then the attachments (long_range), whose
    # paths name links by their index in the file (the links' rows, which follow their ids).
    pairs = np.array([[row_of[int(a)], row_of[int(b)]] for a, b in np.concatenate([c["pairs"], lr["pairs"]])],
                     np.int64).reshape(-1, 2)
    index_of_id = {int(i): k for k, i in enumerate(c["ids"])}
    path = np.array([[-1, -1]] * len(c["ids"]) +
                    [[index_of_id[int(f)], index_of_id[int(l)]] if f >= 0 else [-1, -1] for f, l in lr["path"]],
                    np.int64).reshape(-1, 2)
    links, attachments = len(c["ids"]), len(lr["ids"])
    link_rows = lambda values, fill: np.concatenate([values.astype(np.float64), np.full(attachments, fill)])  # noqa: E731
    colliders = []
    for index, d in enumerate(world.colliders):
        d = geometry.to_document(d)
        d["material"] = material_names[d["material"]]
        motion = _collider_motion_document(world, index)
        if motion is not None:
            d["motion"] = motion
        colliders.append(d)
    masses = world.masses
    velocity = world.displacements.astype(np.float64) / world.substep_dt
    index = lambda values: [row_of[int(v)] for v in values]  # noqa: E731
    angles = world.angle_constraints
    shapes = world.shape_groups
    volumes = world.volume_constraints
    pins = world.pins
    structures = dict(
        angle_constraints=[{"particles": index(t), "min_angle": float(lo), "max_angle": float(hi), "compliance": float(c)}
                           for t, lo, hi, c in zip(angles["triples"], angles["min_angle"], angles["max_angle"],
                                                   angles["compliance"])],
        # A group that keeps its touching members apart finds the same pairs again from its
        # rest offsets when the scene is loaded; collision_exclusions holds the user's own.
        shape_groups=[{"particles": index(m), "stiffness": float(k), "collide_within": bool(within),
                       "rest_offsets": q.astype(np.float64).tolist(), "rotation": np.atleast_1d(rot).astype(np.float64).tolist()}
                      for m, k, q, rot, within in zip(shapes["members"], shapes["stiffness"], shapes["rest_offsets"],
                                                      shapes["rotations"], shapes["collide_within"])],
        volume_constraints=[{"faces": [index(f) for f in faces], "pressure": float(p), "compliance": float(c),
                             "rest_volume": float(v)}
                            for faces, p, c, v in zip(volumes["faces"], volumes["pressure"], volumes["compliance"],
                                                      volumes["rest_volume"])],
        pins=[{"particle": row_of[int(i)], "target": t.astype(np.float64).tolist(), "compliance": float(c)}
              for i, t, c in zip(pins["particles"], pins["targets"], pins["compliance"])],
        collision_exclusions=np.array([index(e) for e in world.user_excluded_pairs if all(int(v) in row_of for v in e)],
                                      np.int64).reshape(-1, 2))
    impulses = world.contact_impulses()
    if len(impulses["ids"]):
        structures["contact_impulses"] = {"pairs": np.array([index(p) for p in impulses["ids"]], np.int64),
                                          "normal": impulses["normal"], "tangent": impulses["tangent"]}
    return Scene(name=name, dim=world.dim, gravity=tuple(settings["gravity"]),
                 frame_dt=base.frame_dt if frame_dt is None and base else (frame_dt or 1 / 60),
                 frames=base.frames if frames is None and base else (frames or 600),
                 substeps=settings["substeps"], iterations=settings["iterations"],
                 settings={**{k: settings[k] for k in _SETTINGS}, "sleep": settings["sleep"]}, materials=materials,
                 positions=world.positions.astype(np.float64), radius=world.radii.astype(np.float64),
                 mass=np.where(np.isinf(masses), np.nan, masses), kinematic=world.kinematic, group=group,
                 material=np.array([material_names[int(m)] for m in world.particle_materials], object),
                 velocity=velocity if np.any(velocity) else None, pairs=pairs,
                 asleep=world.asleep.copy() if world.asleep.any() else None,
                 bullet=world.bullets.copy() if world.bullets.any() else None,
                 slow_time=world.slow_times.astype(np.float64) if world.slow_times.any() else None,
                 collision_group=world.collision_groups.astype(np.int64),
                 collision_mask=world.collision_masks.astype(np.int64),
                 rest_length=np.concatenate([c["rest_length"], lr["rest_length"]]).astype(np.float64),
                 compliance=link_rows(c["compliance"], 0.0), break_strain=link_rows(c["break_strain"], 0.0),
                 break_force=link_rows(c["break_force"], 0.0), damping=link_rows(c["damping"], 0.0),
                 rope=np.concatenate([c["rope"], np.ones(attachments, bool)]),
                 long_range=np.arange(links + attachments) >= links, path=path, colliders=colliders,
                 about=base.about if base else "", **structures)


def scene_to_dict(scene: Scene) -> dict:
    """The JSON document for a scene (floats written so float32 values round-trip exactly)."""
    f = lambda v: float(v)  # noqa: E731
    particles = []
    for i in range(scene.particle_count):
        p = {"position": [f(v) for v in scene.positions[i]], "radius": f(scene.radius[i])}
        if not np.isnan(scene.mass[i]):
            p["mass"] = f(scene.mass[i])
        p["kinematic"] = bool(scene.kinematic[i])
        p["group"] = str(scene.group[i])
        p["material"] = str(scene.material[i])
        if scene.velocity is not None and np.any(scene.velocity[i]):
            p["velocity"] = [f(v) for v in scene.velocity[i]]
        if scene.collision_group[i] != 1 or scene.collision_mask[i] != ALL_BITS:
            p["collision_group"], p["collision_mask"] = int(scene.collision_group[i]), int(scene.collision_mask[i])
        if scene.asleep is not None and scene.asleep[i]:
            p["asleep"] = True
        if scene.bullet is not None and scene.bullet[i]:
            p["bullet"] = True
        if scene.slow_time is not None and scene.slow_time[i]:
            p["slow_time"] = f(scene.slow_time[i])
        particles.append(p)
    constraints = []
    for k in range(len(scene.pairs)):
        c = {"a": int(scene.pairs[k, 0]), "b": int(scene.pairs[k, 1])}
        if not np.isnan(scene.rest_length[k]):
            c["rest_length"] = f(scene.rest_length[k])
        if scene.compliance[k]:
            c["compliance"] = f(scene.compliance[k])
        if scene.break_strain[k]:
            c["break_strain"] = f(scene.break_strain[k])
        if scene.break_force[k]:
            c["break_force"] = f(scene.break_force[k])
        if scene.damping[k]:
            c["damping"] = f(scene.damping[k])
        if scene.long_range[k]:
            c["long_range"] = True
            if scene.path[k, 0] >= 0:
                c["path"] = [int(scene.path[k, 0]), int(scene.path[k, 1])]
        elif scene.rope[k]:
            c["rope"] = True
        constraints.append(c)
    out = {"format": FORMAT, "version": VERSION, "name": scene.name, "about": scene.about, "dim": scene.dim,
           "gravity": [f(g) for g in scene.gravity], "frame_dt": scene.frame_dt, "frames": scene.frames,
           "substeps": scene.substeps, "iterations": scene.iterations, "density": scene.density}
    out.update({k: v if isinstance(v, bool) else f(v) for k, v in scene.settings.items()})
    out["materials"] = {name: {"friction": f(m[0]), "restitution": f(m[1])} for name, m in scene.materials.items()}
    out["particles"] = particles
    out["distance_constraints"] = constraints
    out["colliders"] = scene.colliders
    for key in ("angle_constraints", "shape_groups", "volume_constraints", "pins"):
        if getattr(scene, key):
            out[key] = getattr(scene, key)
    if len(scene.collision_exclusions):
        out["collision_exclusions"] = scene.collision_exclusions.tolist()
    if scene.contact_impulses is not None and len(scene.contact_impulses["pairs"]):
        c = scene.contact_impulses
        out["contact_impulses"] = {"pairs": np.asarray(c["pairs"]).tolist(), "normal": [f(v) for v in c["normal"]],
                                   "tangent": [[f(v) for v in t] for t in c["tangent"]]}
    return out


def save_scene(world_or_scene: World | Scene, path: str | os.PathLike) -> Path:
    """Writes a scene file; a World is saved with its current state."""
    scene = world_or_scene if isinstance(world_or_scene, Scene) else scene_from_world(world_or_scene)
    path = Path(path)
    path.write_text(json.dumps(scene_to_dict(scene), indent=1, allow_nan=False))
    return path
