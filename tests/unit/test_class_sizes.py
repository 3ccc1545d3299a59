"""No class of the two libraries (``dem``, ``analysis``) over MAX_CLASS_LINES source lines, read
from the source with ``ast`` (end_lineno - lineno + 1: docstring, methods and comments inside
the class; decorators not counted).  A driver of the run loop that grows past it has taken on
a second responsibility (checkpoint books, measures, stepping ...) that wants a class of its
own; the cut is the driver's, this test only says when.
"""
from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FOLDERS = (ROOT / "workflow" / "dem", ROOT / "analysis")

MAX_CLASS_LINES = 200

#: classes left over the limit, each with why; an entry that is no longer over it must go
OVER_THE_LIMIT = {
    # the boundary types (dem.boundary) are being rebuilt around one boundary protocol (issue
    # 13, "Boundaries"); the coupling is cut along that protocol there, not here
    "dem.boundary.micro.BoundaryCoupling": "split with the boundary protocol",
}


def class_sizes() -> dict[str, int]:
    """'module.Class' (nested classes as 'module.Outer.Inner') -> source lines of the class."""
    out = {}
    for folder in FOLDERS:
        package = folder.name
        for path in sorted(folder.rglob("*.py")):
            module = ".".join((package, *path.relative_to(folder).with_suffix("").parts))
            module = module.removesuffix(".__init__")

            def walk(node, prefix):
                for child in ast.iter_child_nodes(node):
                    if isinstance(child, ast.ClassDef):
                        name = f"{prefix}.{child.name}"
                        out[name] = child.end_lineno - child.lineno + 1
                        walk(child, name)
                    elif isinstance(child, (ast.FunctionDef, ast.AsyncFunctionDef)):
                        walk(child, f"{prefix}.{child.name}")

            walk(ast.parse(path.read_text(), filename=str(path)), module)
    return out


def test_classes_found():
    sizes = class_sizes()
    # the walk sees the drivers of the run loop (a broken walk would pass everything)
    for name in ("dem.run.Run", "dem.micro_run.MicroRun", "dem.paths.PeriodicPath", "dem.confine._Confinement",
                 "dem.fragmentation.Fragmentation"):
        assert name in sizes, name
    assert all(n > 0 for n in sizes.values())


def test_no_class_over_the_limit():
    sizes = class_sizes()
    over = {name: n for name, n in sizes.items() if n > MAX_CLASS_LINES and name not in OVER_THE_LIMIT}
    assert not over, (f"classes over {MAX_CLASS_LINES} lines (split them along their responsibilities, "
                      f"or list one in OVER_THE_LIMIT with the reason): {over}")


def test_exemptions_still_needed():
    sizes = class_sizes()
    stale = [name for name in OVER_THE_LIMIT if sizes.get(name, 0) <= MAX_CLASS_LINES]
    assert not stale, f"no longer over {MAX_CLASS_LINES} lines (or gone): remove from OVER_THE_LIMIT: {stale}"
