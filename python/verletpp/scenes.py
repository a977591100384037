"""Scene files (JSON, versioned) and scene generators.

A scene describes a world fully: settings, materials, particles, distance constraints and
colliders. :func:`read_scene` parses and validates a file (errors name the file and the
field); :meth:`Scene.build` makes a :class:`~verletpp.World`; :func:`save_scene` writes a
world or a scene back. The format is documented in docs/scene-format.md.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from pathlib import Path
from typing import Any, Callable

import numpy as np

from .world import World

FORMAT = "verletpp-scene"
VERSION = 1
_PACKAGE_DIR = Path(__file__).parent / "scenes"
_COLLIDER_FIELDS = {
    "box": ("center", "half_extents"),
    "oriented_box": ("center", "half_extents", "rotation"),
    "sphere": ("center", "radius"),
    "capsule": ("start", "end", "radius"),
    "half_plane": ("point", "normal"),
}
_SETTINGS = ("damping", "cell_size", "restitution_threshold", "max_push_speed")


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
    substeps: int = 8
    iterations: int = 4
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
    pairs: np.ndarray = None             # (M, 2) particle indices in this scene
    rest_length: np.ndarray = None       # NaN = the distance at build time
    compliance: np.ndarray = None
    break_strain: np.ndarray = None      # 0 = never breaks
    damping: np.ndarray = None           # 1/s along the constraint
    rope: np.ndarray = None              # True: resists stretching only
    colliders: list = dataclasses.field(default_factory=list)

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
        self.pairs = np.zeros((0, 2), np.int64) if self.pairs is None else np.asarray(self.pairs, np.int64).reshape(-1, 2)
        m = len(self.pairs)
        self.rest_length = np.full(m, np.nan) if self.rest_length is None else np.broadcast_to(np.asarray(self.rest_length, np.float64), (m,)).copy()
        self.compliance = np.zeros(m) if self.compliance is None else np.broadcast_to(np.asarray(self.compliance, np.float64), (m,)).copy()
        self.break_strain = np.zeros(m) if self.break_strain is None else np.broadcast_to(np.asarray(self.break_strain, np.float64), (m,)).copy()
        self.damping = np.zeros(m) if self.damping is None else np.broadcast_to(np.asarray(self.damping, np.float64), (m,)).copy()
        self.rope = np.zeros(m, bool) if self.rope is None else np.broadcast_to(np.asarray(self.rope, bool), (m,)).copy()

    @property
    def particle_count(self) -> int:
        return len(self.positions)

    def build(self, threads: int = 0, **settings) -> World:
        """A new World holding this scene. ``settings`` override the scene's (e.g. substeps=16)."""
        options = dict(gravity=self.gravity, substeps=self.substeps, iterations=self.iterations, threads=threads)
        options.update(self.settings)
        options.update(settings)
        world = World(dim=self.dim, **options)
        index = {name: world.add_material(*m) for name, m in self.materials.items()}
        n = self.particle_count
        mass = self.mass.copy()
        rule = np.isnan(mass)
        volume = math.pi * self.radius ** 2 if self.dim == 2 else 4 / 3 * math.pi * self.radius ** 3
        mass[rule] = self.density * volume[rule]
        materials = np.array([index[m] for m in self.material], np.int64) if n else np.zeros(0, np.int64)
        ids = world.add_particles(self.positions, radius=self.radius, mass=mass, kinematic=self.kinematic,
                                  material=materials, velocities=self.velocity) if n else np.zeros(0, np.int64)
        if len(self.pairs):
            rest = self.rest_length.copy()
            current = np.linalg.norm(self.positions[self.pairs[:, 0]] - self.positions[self.pairs[:, 1]], axis=1)
            rest[np.isnan(rest)] = current[np.isnan(rest)]
            world.add_distance_constraints(ids[self.pairs], rest_length=rest, compliance=self.compliance,
                                           break_strain=self.break_strain, damping=self.damping, rope=self.rope)
        for c in self.colliders:
            _add_collider(world, c, index[c.get("material", next(iter(self.materials)))])
        world.scene = self
        world.groups = {g: ids[self.group == g] for g in dict.fromkeys(self.group)}
        return world


def _add_collider(world: World, c: dict, material: int) -> int:
    kind = c["type"]
    if kind == "box":
        return world.add_box(c["center"], c["half_extents"], material=material)
    if kind == "oriented_box":
        return world.add_oriented_box(c["center"], c["half_extents"], c["rotation"], material=material)
    if kind == "sphere":
        return world.add_sphere(c["center"], c["radius"], material=material)
    if kind == "capsule":
        return world.add_capsule(c["start"], c["end"], c["radius"], material=material)
    return world.add_half_plane(c["point"], c["normal"], material=material)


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
        if not math.isfinite(value):
            self.fail(field, f"must be finite, got {value!r}")
        if low is not None and (value <= low if strict else value < low):
            self.fail(field, f"must be {'>' if strict else '>='} {low}, got {value!r}")
        return value

    def vector(self, value: Any, field: str, dim: int) -> list:
        if not isinstance(value, list) or len(value) != dim:
            self.fail(field, f"must be a list of {dim} numbers, got {value!r}")
        return [self.number(v, f"{field}[{k}]") for k, v in enumerate(value)]


def _resolve(path_or_name: str | os.PathLike) -> Path:
    text = os.fspath(path_or_name)
    if os.sep not in text and not text.endswith(".json") and (_PACKAGE_DIR / f"{text}.json").exists():
        return _PACKAGE_DIR / f"{text}.json"
    return Path(text)


def read_scene(path_or_name: str | os.PathLike) -> Scene:
    """Reads a scene file, or a packaged scene by name (see :func:`list_scenes`)."""
    name = os.fspath(path_or_name)
    if name in GENERATORS:
        return GENERATORS[name]()
    path = _resolve(name)
    try:
        text = path.read_text()
    except FileNotFoundError:
        raise SceneError(f"{path}: no such scene file (packaged scenes: {', '.join(list_scenes())})") from None
    except OSError as error:
        raise SceneError(f"{path}: cannot read: {error}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise SceneError(f"{path}: not valid JSON: {error}") from None
    return scene_from_dict(data, str(path))


def scene_from_dict(data: dict, source: str = "<scene>") -> Scene:
    """Validates a parsed scene document and returns the Scene."""
    r = _Reader(source)
    if not isinstance(data, dict):
        r.fail("(top level)", "must be a JSON object")
    if r.get(data, "format", "") != FORMAT:
        r.fail("format", f"must be {FORMAT!r}, got {data.get('format')!r}")
    version = r.get(data, "version", "")
    if version != VERSION:
        r.fail("version", f"must be {VERSION}, got {version!r}")
    dim = r.get(data, "dim", "")
    if dim not in (2, 3) or isinstance(dim, bool):
        r.fail("dim", f"must be 2 or 3, got {dim!r}")
    scene_name = r.get(data, "name", "", default=Path(source).stem)
    gravity = r.vector(r.get(data, "gravity", "", [0.0, -9.81, 0.0][:dim]), "gravity", dim)
    frame_dt = r.number(r.get(data, "frame_dt", "", 1 / 60), "frame_dt", 0, strict=True)
    frames = r.number(r.get(data, "frames", "", 600), "frames", 0, integer=True)
    substeps = r.number(r.get(data, "substeps", "", 8), "substeps", 1, integer=True)
    iterations = r.number(r.get(data, "iterations", "", 4), "iterations", 0, integer=True)
    density = r.number(r.get(data, "density", "", 1.0), "density", 0, strict=True)
    settings = {}
    for key in _SETTINGS:
        if key in data:
            settings[key] = r.number(data[key], key, 0)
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

    constraints = r.get(data, "distance_constraints", "", [])
    if not isinstance(constraints, list):
        r.fail("distance_constraints", "must be a list")
    m = len(constraints)
    pairs = np.zeros((m, 2), np.int64)
    rest, compliance, break_strain = np.full(m, np.nan), np.zeros(m), np.zeros(m)
    damping, rope = np.zeros(m), np.zeros(m, bool)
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
        damping[k] = r.number(r.get(c, "damping", where, 0.0), f"{where}.damping", 0)
        flag = r.get(c, "rope", where, False)
        if not isinstance(flag, bool):
            r.fail(f"{where}.rope", f"must be true or false, got {flag!r}")
        rope[k] = flag

    colliders = []
    raw_colliders = r.get(data, "colliders", "", [])
    if not isinstance(raw_colliders, list):
        r.fail("colliders", "must be a list")
    for k, c in enumerate(raw_colliders):
        where = f"colliders[{k}]"
        kind = r.get(c, "type", where)
        if kind not in _COLLIDER_FIELDS:
            r.fail(f"{where}.type", f"must be one of {', '.join(_COLLIDER_FIELDS)}, got {kind!r}")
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
        mat = c.get("material", default_material)
        if mat not in materials:
            r.fail(f"{where}.material", f"must name a material ({', '.join(materials)}), got {mat!r}")
        out["material"] = mat
        if "name" in c:
            out["name"] = str(c["name"])
        colliders.append(out)

    return Scene(name=str(scene_name), about=str(data.get("about", "")), dim=dim, gravity=tuple(gravity),
                 frame_dt=float(frame_dt), frames=int(frames), substeps=int(substeps), iterations=int(iterations),
                 density=float(density), settings=settings, materials=materials, positions=positions, radius=radius,
                 mass=mass, kinematic=kinematic, group=group, material=material,
                 velocity=velocity if np.any(velocity) else None, pairs=pairs, rest_length=rest,
                 compliance=compliance, break_strain=break_strain, damping=damping, rope=rope, colliders=colliders)


def load_scene(path_or_name: str | os.PathLike, threads: int = 0, **settings) -> World:
    """A World built from a scene file or a packaged scene name (``"reference"``, ...)."""
    return read_scene(path_or_name).build(threads=threads, **settings)


# ----------------------------------------------------------------------------- writing
def scene_from_world(world: World, name: str = "saved", frame_dt: float | None = None, frames: int | None = None) -> Scene:
    """The world's current state as a Scene (positions, velocities, masses, constraints, colliders)."""
    base: Scene | None = getattr(world, "scene", None)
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
    pairs = np.array([[row_of[int(a)], row_of[int(b)]] for a, b in c["pairs"]], np.int64).reshape(-1, 2)
    colliders = []
    for d in world.colliders:
        d = dict(d)
        d["material"] = material_names[d["material"]]
        colliders.append(d)
    masses = world.masses
    velocity = world.displacements.astype(np.float64) / world._core.substep_dt()
    return Scene(name=name, dim=world.dim, gravity=tuple(settings["gravity"]),
                 frame_dt=base.frame_dt if frame_dt is None and base else (frame_dt or 1 / 60),
                 frames=base.frames if frames is None and base else (frames or 600),
                 substeps=settings["substeps"], iterations=settings["iterations"],
                 settings={k: settings[k] for k in _SETTINGS}, materials=materials,
                 positions=world.positions.astype(np.float64), radius=world.radii.astype(np.float64),
                 mass=np.where(np.isinf(masses), np.nan, masses), kinematic=world.kinematic, group=group,
                 material=np.array([material_names[int(m)] for m in world.particle_materials], object),
                 velocity=velocity if np.any(velocity) else None, pairs=pairs,
                 rest_length=c["rest_length"].astype(np.float64), compliance=c["compliance"].astype(np.float64),
                 break_strain=c["break_strain"].astype(np.float64), damping=c["damping"].astype(np.float64),
                 rope=c["rope"], colliders=colliders,
                 about=base.about if base else "")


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
        if scene.damping[k]:
            c["damping"] = f(scene.damping[k])
        if scene.rope[k]:
            c["rope"] = True
        constraints.append(c)
    out = {"format": FORMAT, "version": VERSION, "name": scene.name, "about": scene.about, "dim": scene.dim,
           "gravity": [f(g) for g in scene.gravity], "frame_dt": scene.frame_dt, "frames": scene.frames,
           "substeps": scene.substeps, "iterations": scene.iterations, "density": scene.density}
    out.update({k: f(v) for k, v in scene.settings.items()})
    out["materials"] = {name: {"friction": f(m[0]), "restitution": f(m[1])} for name, m in scene.materials.items()}
    out["particles"] = particles
    out["distance_constraints"] = constraints
    out["colliders"] = scene.colliders
    return out


def save_scene(world_or_scene: World | Scene, path: str | os.PathLike) -> Path:
    """Writes a scene file; a World is saved with its current state."""
    scene = world_or_scene if isinstance(world_or_scene, Scene) else scene_from_world(world_or_scene)
    path = Path(path)
    path.write_text(json.dumps(scene_to_dict(scene), indent=1, allow_nan=False))
    return path


# -------------------------------------------------------------------------- generators
def _container(dim: int, half_width: float, height: float, wall: float = 0.5) -> list:
    """A floor at y = 0 and walls around [-half_width, half_width]^(dim-1), `height` tall."""
    def box(center, half):
        return {"type": "box", "center": [float(c) for c in center], "half_extents": [float(h) for h in half],
                "material": "default"}
    if dim == 2:
        return [box((0, -wall), (half_width + 2 * wall, wall)),
                box((-half_width - wall, height / 2), (wall, height / 2)),
                box((half_width + wall, height / 2), (wall, height / 2))]
    span = half_width + 2 * wall
    return [box((0, -wall, 0), (span, wall, span)),
            box((-half_width - wall, height / 2, 0), (wall, height / 2, span)),
            box((half_width + wall, height / 2, 0), (wall, height / 2, span)),
            box((0, height / 2, -half_width - wall), (span, height / 2, wall)),
            box((0, height / 2, half_width + wall), (span, height / 2, wall))]


def pile(n: int, dim: int = 2, radius: float = 0.1, radius_spread: float = 0.0, friction: float = 0.5,
         restitution: float = 0.1, seed: int = 0) -> Scene:
    """`n` spheres poured into an open box: a jittered lattice above the floor that falls and settles.

    ``radius_spread`` > 0 gives radii uniform in radius * [1 - spread/2, 1 + spread/2]. The box is
    as wide as the lattice, so the settled pile is about as deep as it is wide.
    """
    if n < 1:
        raise ValueError(f"n must be >= 1, got {n}")
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    rng = np.random.default_rng(seed)
    r_max = radius * (1 + radius_spread / 2)
    spacing = 2.05 * r_max
    across = max(1, int(math.ceil(n ** (1 / dim))))
    layers = int(math.ceil(n / across ** (dim - 1)))
    index = np.arange(n)
    if dim == 2:
        cells = np.column_stack([index % across, index // across])
    else:
        cells = np.column_stack([index % across, index // (across * across), (index // across) % across])
    positions = (cells + 0.5) * spacing
    positions[:, 0] -= across * spacing / 2
    if dim == 3:
        positions[:, 2] -= across * spacing / 2
    positions[:, 1] += spacing
    positions += rng.uniform(-0.02, 0.02, positions.shape) * spacing
    radii = radius * (1 + radius_spread * (rng.random(n) - 0.5)) if radius_spread else np.full(n, radius)
    half_width = across * spacing / 2 + spacing
    height = (layers + 2) * spacing * 1.2
    return Scene(name=f"pile{n}_{dim}d", about=f"{n} spheres poured into a box ({dim}D)", dim=dim,
                 gravity=(0.0, -9.81, 0.0)[:dim], frames=600, materials={"default": (friction, restitution)},
                 positions=positions, radius=radii, group="pile", colliders=_container(dim, half_width, height))


def reference_3d(seed: int = 0) -> Scene:
    """The reference scene in 3D: same particles, chains and boxes, given depth.

    Free spheres get a random z in [-1.5, 1.5]; chains hang in the z = 0 plane; boxes get a
    half-depth of 2.5 and the container gets front and back walls.
    """
    base = read_scene("reference")
    rng = np.random.default_rng(seed)
    z = np.where(base.group == "free", rng.uniform(-1.5, 1.5, base.particle_count), 0.0)
    colliders = []
    for c in base.colliders:
        colliders.append({**c, "center": c["center"] + [0.0], "half_extents": c["half_extents"] + [2.5]})
    for side in (-1, 1):
        colliders.append({"type": "box", "name": "front" if side < 0 else "back", "center": [0.0, 10.0, side * 3.0],
                          "half_extents": [12.0, 10.0, 0.5], "material": "default"})
    return dataclasses.replace(base, name="reference3d", about="The reference scene extruded to 3D.", dim=3,
                               gravity=(0.0, -9.81, 0.0), positions=np.column_stack([base.positions, z]),
                               velocity=None, colliders=colliders)


GENERATORS: dict[str, Callable[[], Scene]] = {
    "reference3d": reference_3d,
    "pile": lambda: pile(10_000, 2, radius_spread=0.4),
    "pile3d": lambda: pile(10_000, 3, radius_spread=0.4),
}


def list_scenes() -> list[str]:
    """Names accepted by :func:`load_scene` besides paths: packaged files and generators."""
    return sorted({p.stem for p in _PACKAGE_DIR.glob("*.json")} | set(GENERATORS))
