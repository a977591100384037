"""verletpp: a fast, stable position-based (Verlet) particle engine with a C++ core.

>>> import verletpp as vp
>>> world = vp.World(dim=2)
>>> ids = world.add_particles([[0.0, 1.0]], radius=0.1)
>>> world.step(1 / 60, frames=60)
"""

from importlib import metadata as _metadata

from .scene_library import list_scenes, pile, reference_3d
from .scenes import Scene, SceneError, load_scene, read_scene, save_scene
from . import builders
from .recording import Recorder  # rerun itself is imported only when a Recorder starts
from .recording_reader import read_recording
from . import geometry
from .world import OverlapWarning, World
from .batch import Batch, rollout
from .sweep import sweep

__version__ = _metadata.version("verletpp")    # the one place is pyproject.toml
__all__ = ["World", "Batch", "rollout", "sweep", "OverlapWarning", "Scene", "SceneError", "load_scene", "read_scene", "save_scene",
           "list_scenes", "pile", "reference_3d", "builders", "geometry", "Recorder", "read_recording", "__version__"]
