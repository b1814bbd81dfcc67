"""The shape of the package: no module imports itself back through others.

Every module under ``src/mpsflow`` is parsed (not imported) and each ``import`` and
``from ... import`` statement in it is an edge to the module it names, relative imports
resolved.  Imports inside functions count, and so do those under ``if TYPE_CHECKING:``:
both are dependencies a maintainer has to keep in mind, a function-level import only
delays the cycle to the first call.  ``from pkg import name`` is an edge to ``pkg.name``
when that is a module, else to ``pkg`` itself (``pkg/__init__.py``).  Importing a
submodule is not counted as importing its parent packages: Python runs their
``__init__.py`` first, but that is the layout, not a dependency the code chose.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parents[1] / "src" / "mpsflow"


def modules(package: Path = PACKAGE) -> dict[str, tuple[Path, bool]]:
    """``{dotted name: (file, is a package)}`` of every module under ``package``."""
    out = {}
    for path in sorted(package.rglob("*.py")):
        parts = list(path.relative_to(package.parent).with_suffix("").parts)
        is_package = parts[-1] == "__init__"
        if is_package:
            parts.pop()
        out[".".join(parts)] = (path, is_package)
    return out


def _targets(name: str, is_package: bool, node: ast.Import | ast.ImportFrom,
             known: dict) -> list[str]:
    root = name.split(".")[0]
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == root]
    if node.level:
        base = name.split(".") if is_package else name.split(".")[:-1]
        base = base[: len(base) - (node.level - 1)]
        target = ".".join(base + ([node.module] if node.module else []))
    else:
        target = node.module or ""
        if target.split(".")[0] != root:
            return []
    return [f"{target}.{a.name}" if f"{target}.{a.name}" in known else target
            for a in node.names]


def import_graph(package: Path = PACKAGE) -> dict[str, set[str]]:
    """``{module: modules it imports}``, within the package."""
    known = modules(package)
    graph = {}
    for name, (path, is_package) in known.items():
        deps = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
            if isinstance(node, ast.Import | ast.ImportFrom):
                for target in _targets(name, is_package, node, known):
                    while target not in known and "." in target:  # pkg.module.attribute
                        target = target.rsplit(".", 1)[0]
                    if target in known and target != name:
                        deps.add(target)
        graph[name] = deps
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (``[a, b, ..., a]``) per group of modules that import each other."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    groups = []

    def visit(v: str) -> None:  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            group = []
            while True:
                w = stack.pop()
                group.append(w)
                if w == v:
                    break
            if len(group) > 1:
                groups.append(set(group))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_path_in(graph, group) for group in groups]


def _path_in(graph: dict[str, set[str]], group: set[str]) -> list[str]:
    """A shortest cycle through the first module of ``group`` (breadth-first)."""
    start = min(group)
    previous = {start: None}
    queue = [start]
    while queue:
        v = queue.pop(0)
        for w in sorted(graph[v] & group):
            if w == start:
                path = [v]
                while previous[path[-1]] is not None:
                    path.append(previous[path[-1]])
                return [*reversed(path), start]
            if w not in previous:
                previous[w] = v
                queue.append(w)
    raise AssertionError(f"no cycle in {sorted(group)}")


def describe(found: list[list[str]]) -> str:
    return "import cycles: " + "; ".join(" -> ".join(c) for c in found)


def test_no_import_cycle():
    found = cycles(import_graph())
    assert not found, describe(found)


def test_the_graph_sees_function_level_and_relative_imports():
    graph = import_graph()
    assert "mpsflow.io.output" in graph["mpsflow.simulation"]  # inside a method
    assert "mpsflow.cases.base" in graph["mpsflow.cases.couette"]  # from .base import ...
    assert "mpsflow.cases.jet" in graph["mpsflow.cases"]  # from . import jet (a package)
    assert "mpsflow.state" in graph["mpsflow.probes.recording"]  # under TYPE_CHECKING


def test_a_cycle_is_found_and_named(tmp_path):
    pkg = tmp_path / "mpsflow"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("from .b import f\n")
    (pkg / "a.py").write_text("def g():\n    from .sub import b\n")
    (pkg / "sub" / "b.py").write_text("from ..a import g\n\ndef f():\n    pass\n")
    (pkg / "c.py").write_text("import mpsflow.a\n")
    found = cycles(import_graph(pkg))
    assert found == [["mpsflow.a", "mpsflow.sub.b", "mpsflow.a"]]
    assert describe(found) == "import cycles: mpsflow.a -> mpsflow.sub.b -> mpsflow.a"
