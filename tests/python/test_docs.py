"""Every ```python block of README.md and docs/*.md runs as written, each on its own: a fresh
namespace in an empty working directory (blocks that write files write them there), and
without spawning overlaps (an OverlapWarning fails it)."""

import re
import warnings
from pathlib import Path

import pytest

import verletpp as vp

ROOT = Path(__file__).resolve().parents[2]
DOC_FILES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def python_blocks(path: Path) -> list[str]:
    """The code of each ```python fence (not the shell ones, fenced or indented)."""
    return re.findall(r"^```python\n(.*?)^```", path.read_text(encoding="utf-8"), re.S | re.M)


#: (file, index in that file, code) of every python block.
DOC_BLOCKS = [(path, k, code) for path in DOC_FILES for k, code in enumerate(python_blocks(path))]


def test_the_readme_and_the_structures_page_have_python_blocks():
    # Guards the extraction: a changed fence or path would otherwise run no block at all.
    counts = {path.name: sum(1 for p, _, _ in DOC_BLOCKS if p == path) for path in DOC_FILES}
    assert counts["README.md"] >= 2 and counts["structures.md"] >= 4, counts


@pytest.mark.parametrize("path,index,code", DOC_BLOCKS, ids=[f"{p.name}:{k}" for p, k, _ in DOC_BLOCKS])
def test_doc_block_runs_on_its_own(path, index, code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with warnings.catch_warnings():
        warnings.simplefilter("error", vp.OverlapWarning)
        exec(compile(code, f"{path.name} python block {index}", "exec"), {"__name__": "__main__"})
