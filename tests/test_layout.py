"""The package's layers (issue #22): no module imports one that imports it back — at the
top of a file, or inside a function to hold such a cycle apart (image/batch ↔ cluster and
_model ↔ zoo were held so) — and the old module paths are the new modules."""

from __future__ import annotations

import ast
import importlib
from pathlib import Path

import lensdist as ld

PACKAGE = Path(ld.__file__).resolve().parent
#: Extension modules: imported from their package without running its other modules.
EXTENSIONS = {"lensdist._core"}


def _modules() -> dict[str, Path]:
    out = {}
    for p in PACKAGE.rglob("*.py"):
        parts = p.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = p
    return out


def _imports(mods: dict[str, Path]) -> tuple[dict[str, set[str]], dict[str, set[str]]]:
    """(module → the package modules it imports at its top level, → those it imports
    inside functions). A package's ``__init__`` importing its own modules is the package's
    normal shape, not a cycle: a module's parents are not counted as its imports."""
    top: dict[str, set[str]] = {m: set() for m in mods}
    lazy: dict[str, set[str]] = {m: set() for m in mods}
    for m, p in mods.items():
        is_pkg = p.name == "__init__.py"

        def target(node: ast.ImportFrom, alias: str, m: str = m, is_pkg: bool = is_pkg) -> str:
            if node.level:
                base = m.split(".") if is_pkg else m.split(".")[:-1]
                base = base[: len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            sub = f"{mod}.{alias}"
            return sub if sub in mods or sub in EXTENSIONS else mod

        def visit(node: ast.AST, at_top: bool, m: str = m) -> None:
            for ch in ast.iter_child_nodes(node):
                if isinstance(ch, ast.ImportFrom):
                    names = [target(ch, a.name) for a in ch.names]
                elif isinstance(ch, ast.Import):
                    names = [a.name for a in ch.names]
                elif isinstance(ch, ast.If) and isinstance(ch.test, ast.Name):
                    if ch.test.id != "TYPE_CHECKING" and at_top:
                        visit(ch, at_top)
                    continue
                else:
                    inner = at_top and not isinstance(
                        ch, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda
                    )
                    visit(ch, inner)
                    continue
                for t in names:
                    if t in mods and t != m:
                        (top if at_top else lazy)[m].add(t)

        visit(ast.parse(p.read_text(encoding="utf-8")), True)
    return top, lazy


def _reach(top: dict[str, set[str]], start: str) -> set[str]:
    seen: set[str] = set()
    todo = [start]
    while todo:
        for nxt in top[todo.pop()]:
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


def test_no_module_imports_one_that_imports_it_back() -> None:
    mods = _modules()
    assert len(mods) > 100 and "lensdist.model.base" in mods
    top, lazy = _imports(mods)
    # (Checked on the old tree: _model.py's import of zoo inside Model.rescaled closed
    # model → zoo → _model, and this test named it.)
    cycles = sorted(m for m in mods if m in _reach(top, m) and m != "lensdist")
    assert cycles == []
    held_apart = sorted(
        (m, t) for m in mods for t in lazy[m] if m in _reach(top, t) and t != "lensdist"
    )
    assert held_apart == []


def test_the_model_layers_old_paths_are_its_modules() -> None:
    for old, new in (("_model", "base"), ("zoo", "registry"), ("_arrays", "arrays")):
        assert importlib.import_module(f"lensdist.{old}") is importlib.import_module(
            f"lensdist.model.{new}"
        )
    assert ld.Brown is importlib.import_module("lensdist.model.brown").Brown


#: The old module paths, kept as aliases for one release: nothing in lensdist needs them
#: (``lensdist.fit`` and ``lensdist.convert`` are imported by ``lensdist/__init__`` only to
#: keep ``ld.fit`` and ``ld.convert`` the functions: see the next test).
OLD_PATHS = (
    "_model",
    "brown",
    "zoo",
    "info",
    "_arrays",
    "inverse_fit",
    "series",
    "pointio",
    "plots",
)

_FRESH = """
import sys, numpy as np, lensdist as ld
m = ld.Brown.from_opencv([-0.2, 0.05, 0.001, 0.0005, 0.0])
xy = np.random.default_rng(0).uniform(-0.5, 0.5, (200, 2))
for family, order in (("brown", 2), ("radial", 3), ("division", 2)):
    r = ld.fit(family, xy, m.distort(xy), order=order)
    assert np.isfinite(r.max_error) and r.max_error < 1e-2, family
cam = ld.Camera(size=(640, 480), fx=500.0, fy=500.0, cx=319.5, cy=239.5, model=m)
assert ld.convert(cam, "colmap", max_points=2000).exact
old = [n for n in {old!r} if "lensdist." + n in sys.modules]
print(",".join(old))
"""


def test_lensdist_needs_none_of_its_old_paths() -> None:
    """In a fresh interpreter, fits (a Brown one made through the family table), a
    conversion and the imports they need load no alias module: a fit of "brown" once
    looked its class up as sys.modules["lensdist.brown"], there only when a caller had
    imported the old path, and failed with KeyError in a plain program."""
    import subprocess
    import sys

    from _fixtures import PACKAGE_ROOT

    code = _FRESH.format(old=OLD_PATHS)
    env = {"PYTHONPATH": str(PACKAGE_ROOT), "PATH": "/usr/bin:/bin"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == ""


def test_old_paths_named_like_functions_leave_the_functions() -> None:
    """``import lensdist.fit`` / ``lensdist.convert`` (the old module paths) in a fresh
    interpreter: ``ld.fit`` and ``ld.convert`` are still the functions."""
    import subprocess
    import sys

    from _fixtures import PACKAGE_ROOT

    code = (
        "import importlib, lensdist as ld\n"
        "for n in ('fit', 'convert', 'model.family', 'series', 'inverse_fit'):\n"
        "    importlib.import_module('lensdist.' + n)\n"
        "import lensdist.fit, lensdist.convert\n"
        "print(ld.fit.__module__, ld.convert.__module__, ld.model.__module__)\n"
    )
    env = {"PYTHONPATH": str(PACKAGE_ROOT), "PATH": "/usr/bin:/bin"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split() == [
        "lensdist.fitting.fitter",
        "lensdist.formats._io",
        "lensdist.model.registry",
    ]
