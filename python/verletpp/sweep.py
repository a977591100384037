"""Parameter sweeps: one scene, a grid of parameters, one row of metrics per parameter set.

Each parameter set builds the scene, applies its parameters, steps `frames` frames and
measures. The grid runs in chunks: a chunk is a :class:`~verletpp.Batch` (parallel over its
worlds, the GIL released), on this machine (``backend="local"``), as Ray tasks
(``"ray"``) or on a Dask cluster (``"dask"``). Every world is deterministic and alone in
its thread, so the rows and their state hashes are the same whichever backend runs them.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from typing import Any

from .batch import Batch
from .metrics import world_quality
from .scenes import Scene, read_scene, scene_from_dict, scene_to_dict
from .world import _SETTING_NAMES, World

#: Parameters that set every material of the scene; every other name is a World setting.
MATERIAL_PARAMETERS = ("friction", "restitution")
#: Metrics by name: world_quality's numbers, measured after the last frame.
QUALITY_METRICS = ("kinetic_energy", "max_speed", "max_overlap", "max_penetration", "max_strain_pct",
                   "mean_height_free", "escaped")
BACKENDS = ("local", "ray", "dask")

Metric = str | Callable[[World], float]


def parameter_grid(params: Mapping[str, Iterable[Any]]) -> list[dict[str, Any]]:
    """Every combination of the values, the last parameter changing fastest."""
    if not params:
        raise ValueError("params must name at least one parameter")
    names, values = list(params), [list(v) for v in params.values()]
    for name, vs in zip(names, values):
        if name not in MATERIAL_PARAMETERS and name not in _SETTING_NAMES:
            raise ValueError(f"unknown parameter {name!r}: use {list(MATERIAL_PARAMETERS)} or a World setting "
                             f"{list(_SETTING_NAMES)}")
        if name == "threads":
            raise ValueError("threads is not a parameter: results never depend on it")
        if not vs:
            raise ValueError(f"params[{name!r}] has no values")
    return [dict(zip(names, combination)) for combination in itertools.product(*values)]


def _build(scene: Scene, parameters: Mapping[str, Any]) -> World:
    settings = {k: v for k, v in parameters.items() if k not in MATERIAL_PARAMETERS}
    world = scene.build(threads=1, **settings)
    for name in MATERIAL_PARAMETERS:
        if name in parameters:
            for index in range(len(world.materials)):
                world.set_material(index, **{name: float(parameters[name])})
    return world


def _measure(world: World, metrics: Sequence[Metric]) -> dict[str, Any]:
    quality = world_quality(world) if any(isinstance(m, str) for m in metrics) else {}
    return {m if isinstance(m, str) else m.__name__: quality[m] if isinstance(m, str) else float(m(world))
            for m in metrics}


def run_chunk(document: dict, grid: Sequence[Mapping[str, Any]], frames: int, metrics: Sequence[Metric],
              threads: int = 0) -> list[dict[str, Any]]:
    """The rows of `grid` (parameter sets) for the scene `document` (scene_to_dict): what one
    task of any backend runs."""
    scene = scene_from_dict(document, "<sweep>")
    worlds = [_build(scene, parameters) for parameters in grid]
    Batch(worlds, threads=threads).step(scene.frame_dt, frames)
    return [{**parameters, **_measure(world, metrics), "state_hash": world.state_hash()}
            for parameters, world in zip(grid, worlds)]


def sweep(scene: Scene | str, params: Mapping[str, Iterable[Any]], frames: int | None = None,
          metrics: Sequence[Metric] = ("kinetic_energy", "max_speed", "max_overlap"), backend: str = "local",
          chunk_size: int = 8, address: str | None = None, progress: bool = False) -> list[dict[str, Any]]:
    """Runs `scene` (a Scene or a packaged scene's name) once per parameter set of the grid
    `params` ({name: values}; "friction" and "restitution" set every material, any other name
    is a World setting such as "substeps") for `frames` frames (default: the scene's) and
    returns one row per set, in grid order: its parameters, each metric (a name of
    QUALITY_METRICS or a function of the world, named by its __name__) and its state hash.

    ``backend``: "local" (this process, chunks of `chunk_size` worlds on every core), "ray"
    (chunks as Ray tasks on `address`, or a local ``ray.init()`` when Ray is not started) or
    "dask" (a ``dask.distributed`` client on `address`, or a local one in this process).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend must be one of {list(BACKENDS)}, got {backend!r}")
    if not isinstance(chunk_size, int) or chunk_size < 1:
        raise ValueError(f"chunk_size must be an integer >= 1, got {chunk_size!r}")
    for m in metrics:
        if isinstance(m, str) and m not in QUALITY_METRICS:
            raise ValueError(f"unknown metric {m!r}: use {list(QUALITY_METRICS)} or a function of the world")
        if not isinstance(m, str) and not callable(m):
            raise TypeError(f"a metric must be a name or a function of the world, got {type(m).__name__}")
    scene = read_scene(scene) if isinstance(scene, str) else scene
    frames = scene.frames if frames is None else frames
    if not isinstance(frames, int) or frames < 0:
        raise ValueError(f"frames must be an integer >= 0, got {frames!r}")
    grid = parameter_grid(params)
    document = scene_to_dict(scene)
    chunks = [grid[k:k + chunk_size] for k in range(0, len(grid), chunk_size)]
    bar = _progress(len(chunks), progress, f"sweep {scene.name} ({backend})")
    if backend == "local":
        results = []
        for chunk in chunks:
            results.append(run_chunk(document, chunk, frames, metrics))
            bar.update()
    elif backend == "ray":
        results = _run_ray(document, chunks, frames, metrics, address, bar)
    else:
        results = _run_dask(document, chunks, frames, metrics, address, bar)
    bar.close()
    return [row for chunk in results for row in chunk]


def _progress(total: int, show: bool, label: str):
    from tqdm import tqdm

    return tqdm(total=total, desc=label, unit="chunk", disable=not show)


def _optional(module: str, extra: str):
    try:
        return __import__(module, fromlist=["_"])
    except ImportError:
        raise ImportError(f"backend={extra!r} needs {extra.capitalize()}: pip install 'verletpp[{extra}]'") from None


def _run_ray(document, chunks, frames, metrics, address, bar) -> list:
    ray = _optional("ray", "ray")
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False)
    task = ray.remote(num_cpus=1)(run_chunk)
    scene = ray.put(document)
    pending = [task.remote(scene, chunk, frames, metrics, 1) for chunk in chunks]
    order = {ref: k for k, ref in enumerate(pending)}
    results: list = [None] * len(pending)
    while pending:
        done, pending = ray.wait(pending, num_returns=1)
        for ref in done:
            results[order[ref]] = ray.get(ref)
            bar.update()
    return results


def _run_dask(document, chunks, frames, metrics, address, bar) -> list:
    distributed = _optional("dask.distributed", "dask")
    client = distributed.Client(address) if address else distributed.Client(processes=False, dashboard_address=None)
    try:
        futures = [client.submit(run_chunk, document, chunk, frames, metrics, 1, pure=False) for chunk in chunks]
        index = {f.key: k for k, f in enumerate(futures)}
        results: list = [None] * len(futures)
        for future in distributed.as_completed(futures):
            results[index[future.key]] = future.result()
            bar.update()
        return results
    finally:
        if not address:
            client.close()


def write_csv(rows: Sequence[Mapping[str, Any]], path) -> None:
    """The table as CSV, one column per parameter and metric, then state_hash."""
    import csv

    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["state_hash"])
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (repr(v) if isinstance(v, float) and math.isfinite(v) else v) for k, v in row.items()})
