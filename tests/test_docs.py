"""Every Python block of README.md and docs/*.md runs as written: in order, the blocks of
one file sharing a namespace, from the repository root (where their relative paths point)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

#: A fenced block opened by ```python (or ```py) on its own line, up to the closing fence.
BLOCK = re.compile(r"^```(?:python|py)[ \t]*\n(.*?)^```[ \t]*$", re.MULTILINE | re.DOTALL)


def python_blocks(path: Path) -> list[tuple[int, str]]:
    """(first line number, source) of each Python block."""
    text = path.read_text(encoding="utf-8")
    return [(text.count("\n", 0, m.start(1)) + 1, m.group(1)) for m in BLOCK.finditer(text)]


def test_the_extractor_sees_the_readme_blocks():
    # A fence the pattern missed would make the next test pass by running nothing.
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(python_blocks(ROOT / "README.md")) == text.count("```python") >= 3


@pytest.mark.parametrize(
    "path", [p for p in DOCS if python_blocks(p)], ids=lambda p: str(p.relative_to(ROOT))
)
def test_python_blocks_run(path, monkeypatch):
    monkeypatch.chdir(ROOT)
    namespace: dict[str, object] = {"__name__": "__docs__"}
    for line, source in python_blocks(path):
        # Pad so that a traceback's line numbers are the Markdown file's.
        code = compile("\n" * (line - 1) + source, str(path), "exec")
        exec(code, namespace)
