"""The documented calls type-check as the installed package ships them (py.typed, _core.pyi):
``mypy --strict`` and pyright over every python block of the docs and over the calls below,
and both reject the wrong calls below (so they really saw the package's types, not Any)."""

import importlib.util
import json
import os
import subprocess
import sys

import pytest

from test_docs import DOC_BLOCKS

CALLS = '''\
import numpy as np
import numpy.typing as npt
import verletpp as vp
from verletpp import builders

world = vp.World(dim=2)
ids: npt.NDArray[np.int64] = world.add_particles(np.zeros((3, 2)), radius=np.array([0.1, 0.2, 0.3]),
                                                 mass=[1.0, 2.0, 3.0], kinematic=np.array([True, False, False]))
links: npt.NDArray[np.int64] = world.add_distance_constraints([[ids[0], ids[1]]], compliance=[0.0])
world.add_pins(ids[1:2], compliance=np.zeros(1))
world.gravity = (0.0, -1.0)
world.gravity = np.array([0.0, -2.0])
gravity: tuple[float, ...] = world.gravity


def follow(w: vp.World) -> None:
    pass


same = world.on_frame(follow)
same(world)                                   # on_frame gives back the callback, typed as it was
world.remove_callback(world.on_events(lambda events: events["began"].shape))
rope: builders.RopeParts = builders.rope(world, (0, 5), (2, 5), 4, 0.05)
tethers: npt.NDArray[np.int64] = rope["long_range"]
volume: int = builders.soft_blob(world, (4, 4), 0.5)["volume"]
shape: int = builders.tank(world, (8, 1))["shape"]
grid: npt.NDArray[np.int64] = builders.cloth(world, (0, 10), (1, 1), (4, 4))["grid"]
filled: npt.NDArray[np.int64] = builders.fill(world, ((0, -5), (1, -4)), 0.1, lattice="square")
x: npt.NDArray[np.float32] = world.positions[:3]
'''

WRONG = '''\
import verletpp as vp
from verletpp import builders

world = vp.World(dim=2)
rope = builders.rope(world, (0, 5), (2, 5), 4, 0.05)
print(rope["link"])                           # wrong: RopeParts has no such key
world.step(dt="fast")                         # wrong: dt is a float
count: str = world.count                      # wrong: an int
'''
WRONG_LINES = {k + 1 for k, line in enumerate(WRONG.splitlines()) if "# wrong" in line}


def test_the_calls_run():
    exec(compile(CALLS, "calls", "exec"), {"__name__": "__main__"})


@pytest.fixture(scope="module")
def sources(tmp_path_factory):
    """The files to check, in a folder of their own: the doc blocks, the calls, the wrong calls."""
    folder = tmp_path_factory.mktemp("typing")
    for path, k, code in DOC_BLOCKS:
        (folder / f"{path.stem.replace('-', '_')}_{k}.py").write_text(code)
    (folder / "calls.py").write_text(CALLS)
    (folder / "wrong.py").write_text(WRONG)
    return folder


def _needs(module):
    if importlib.util.find_spec(module) is None:
        pytest.skip(f"{module} is not installed (pip install '.[test]' brings it)")


def test_mypy_strict_accepts_the_docs_and_rejects_the_wrong_calls(sources):
    _needs("mypy")
    files = sorted(p.name for p in sources.glob("*.py"))
    run = subprocess.run([sys.executable, "-m", "mypy", "--strict", "--no-error-summary", "--cache-dir",
                          str(sources / ".mypy_cache"), *files], cwd=sources, capture_output=True, text=True)
    errors = [line for line in run.stdout.splitlines() if ": error:" in line]
    assert run.returncode == 1 and not run.stderr, run.stdout + run.stderr
    assert [e for e in errors if not e.startswith("wrong.py:")] == [], run.stdout
    assert {int(e.split(":")[1]) for e in errors} == WRONG_LINES, run.stdout


def test_pyright_accepts_the_docs_and_rejects_the_wrong_calls(sources):
    _needs("pyright")
    (sources / "pyrightconfig.json").write_text(json.dumps({"typeCheckingMode": "standard"}))
    # pyright[nodejs] ships pyright itself and node; the variable stops it asking PyPI for a newer version.
    run = subprocess.run([sys.executable, "-m", "pyright", "--outputjson", "--pythonpath", sys.executable],
                         cwd=sources, capture_output=True, text=True,
                         env={**os.environ, "PYRIGHT_PYTHON_IGNORE_WARNINGS": "1"})
    report = json.loads(run.stdout)
    errors = [(d["file"], d["range"]["start"]["line"] + 1, d["message"])
              for d in report["generalDiagnostics"] if d["severity"] == "error"]
    assert report["summary"]["filesAnalyzed"] == len(DOC_BLOCKS) + 2, report["summary"]
    assert [e for e in errors if not e[0].endswith("wrong.py")] == [], errors
    assert {line for _, line, _ in errors} == WRONG_LINES, errors
