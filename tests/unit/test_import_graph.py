"""The import rules of the house, read from the source with ``ast`` (function-local imports
included, since they hide cycles as well as module-level ones do):

* ``dem`` (simulation library) never imports ``analysis`` (post-processing library);
  ``analysis`` may import ``dem``;
* neither library imports the stage layer (the rule entry points);
* no import cycle among the modules of ``dem`` and ``analysis``;
* no private name (``from x import _y``) imported from another module;
* the LAMMPS layer (``dem.engine``) imports nothing of ``dem.boundary`` and names no boundary
  kind: it is handed the boundary as an object (dem.boundary.base.Boundary).
"""
from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = {"dem": ROOT / "workflow" / "dem", "analysis": ROOT / "analysis"}

#: rule entry points (read rule inputs, call the libraries, write outputs): the libraries
#: must not import them
STAGE_LAYER = {"dem.stages", "dem.cli", "analysis.hep_stage"}



def module_files() -> dict[str, Path]:
    """Dotted module name -> source file, for every module of the two libraries."""
    out = {}
    for package, folder in PACKAGES.items():
        for path in sorted(folder.rglob("*.py")):
            parts = path.relative_to(folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join((package, *parts))] = path
    return out


MODULES = module_files()


def _resolve(importer: str, node: ast.ImportFrom) -> str:
    """Absolute module name of a ``from ... import`` (relative imports resolved)."""
    if not node.level:
        return node.module or ""
    is_package = MODULES[importer].name == "__init__.py"
    base = importer.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def imports_of(module: str) -> list[tuple[str, list[str], int]]:
    """(imported module, names taken from it, line) of every import statement of ``module``
    that reaches into dem or analysis, at any depth of the syntax tree.  ``from pkg import sub``
    of a submodule counts as an import of ``pkg.sub``."""
    tree = ast.parse(MODULES[module].read_text(), filename=str(MODULES[module]))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(alias.name, [], node.lineno) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, node)
            names = [alias.name for alias in node.names]
            submodules = [f"{target}.{n}" for n in names if f"{target}.{n}" in MODULES]
            found += [(s, [], node.lineno) for s in submodules]
            found.append((target, [n for n in names if f"{target}.{n}" not in MODULES], node.lineno))
    return [(t, names, line) for t, names, line in found if t.split(".")[0] in PACKAGES]


def parent_packages(module: str) -> list[str]:
    """The packages an import of ``module`` initialises first (``a.b.c``: ``a``, ``a.b``)."""
    parts = module.split(".")
    return [".".join(parts[:k]) for k in range(1, len(parts))]


def import_graph() -> dict[str, set[str]]:
    """Module -> the modules of the two libraries it imports (packages resolved to their
    ``__init__`` module).  An import of ``a.b.c`` also runs the inits of ``a`` and ``a.b``
    (``dem.boundary``'s imports its boundary types), so those count too, except the packages
    the importer itself lives in: they are initialised before any of their modules."""
    graph = {}
    for module in MODULES:
        own = set(parent_packages(module))
        targets = {t for t, _, _ in imports_of(module) if t in MODULES}
        targets |= {p for t in targets for p in parent_packages(t) if p in MODULES and p not in own}
        graph[module] = targets - {module}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_walk_sees_function_local_imports():
    # dem.engine imports dem.state inside write_data_file only: a walk that read only the
    # module level would miss it, and with it every hidden cycle
    assert "dem.state" in import_graph()["dem.engine"]


def test_dem_does_not_import_analysis():
    offending = [f"{m} line {line}: {target}" for m in MODULES if m.startswith("dem")
                 for target, _, line in imports_of(m) if target.split(".")[0] == "analysis"]
    assert not offending, "dem imports analysis: " + "; ".join(offending)


def test_libraries_do_not_import_the_stage_layer():
    offending = [f"{m} line {line}: {target}" for m in MODULES if m not in STAGE_LAYER
                 for target, _, line in imports_of(m) if target in STAGE_LAYER]
    assert not offending, "library module imports a rule entry point: " + "; ".join(offending)


def test_no_import_cycle():
    found = cycles(import_graph())
    assert not found, f"import cycles: {found}"


def test_no_private_name_imported_across_modules():
    offending = [f"{m} line {line}: from {target} import {name}" for m in MODULES
                 for target, names, line in imports_of(m) if target != m
                 for name in names if name.startswith("_")]
    assert not offending, "private names imported from another module: " + "; ".join(offending)


def test_cycle_finder_finds_a_cycle():
    # the finder itself: a three-module ring and a self-contained tail
    ring = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert cycles(ring) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def docstring_nodes(tree: ast.AST) -> set[int]:
    """ids of the docstring constants of a module and of its classes and functions."""
    owners = (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)
    return {id(node.body[0].value) for node in ast.walk(tree) if isinstance(node, owners) and node.body
            and isinstance(node.body[0], ast.Expr) and isinstance(node.body[0].value, ast.Constant)}


def test_the_engine_knows_no_boundary():
    """dem.engine takes the boundary as an object: it imports nothing of dem.boundary (at any
    depth) and none of its strings, docstrings aside, names a boundary kind of the scene schema
    (a branch on the kind, a table of kinds)."""
    from dem.boundary import BOUNDARY_NAMES
    imported = [f"line {line}: {target}" for target, _, line in imports_of("dem.engine")
                if target == "dem.boundary" or target.startswith("dem.boundary.")]
    assert not imported, "dem.engine imports the boundary package: " + "; ".join(imported)
    tree = ast.parse(MODULES["dem.engine"].read_text())
    docs = docstring_nodes(tree)
    kind = re.compile(r"\b(" + "|".join(BOUNDARY_NAMES) + r")\b", re.IGNORECASE)
    named = [f"line {node.lineno}: {node.value!r}" for node in ast.walk(tree)
             if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs
             and kind.search(node.value)]
    assert not named, "dem.engine names a boundary kind: " + "; ".join(named)


def test_the_graph_counts_package_inits():
    # an import of dem.boundary.micro runs dem.boundary's init (which imports every boundary
    # type); a module outside the package that imports a boundary module depends on it
    graph = import_graph()
    assert "dem.boundary" in graph["dem.micro_run"]
    assert "dem.boundary" not in graph["dem.boundary.micro"]  # its own package: initialised first
