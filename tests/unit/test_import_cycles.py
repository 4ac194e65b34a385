"""No circular imports inside the project's packages (issue 11), from their source alone.

The import graph is read with :mod:`ast` (nothing is imported): every ``.py`` of a package is a
node; every ``import`` / ``from ... import`` anywhere in a module (top level, inside functions,
under ``if TYPE_CHECKING:``) that names a module of the same package is an edge. Resolution:

* ``import pkg.a.b`` and ``from pkg.a import b`` (absolute) and ``from .a import b`` /
  ``from ..a import b`` (relative, against the module's own package) name module ``pkg.a.b``
  when ``b`` is a module, else ``pkg.a``;
* ``from . import b`` names ``pkg.b`` when it is a module, else the package's ``__init__``;
* importing a submodule also runs its parent packages' ``__init__``, for every import alike;
  that implicit edge is not counted (it would make every re-exporting ``__init__`` a cycle).
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def module_names(package: Path) -> dict[str, Path]:
    """Dotted name of every module of the package folder ``package`` -> its file."""
    out = {}
    for path in sorted(package.rglob("*.py")):
        parts = (package.name, *path.relative_to(package).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _imported(node: ast.AST, name: str, is_package: bool, modules: dict) -> list[str]:
    """Modules of ``modules`` that one import statement ``node`` in module ``name`` names."""
    def target(dotted: str, attr: str | None = None) -> str | None:
        if attr is not None and f"{dotted}.{attr}" in modules:
            return f"{dotted}.{attr}"
        return dotted if dotted in modules else None

    if isinstance(node, ast.Import):
        return [t for a in node.names if (t := target(a.name))]
    if node.level:
        base = name.split(".") if is_package else name.split(".")[:-1]
        base = base[:len(base) - (node.level - 1)]
        dotted = ".".join(base + ([node.module] if node.module else []))
    else:
        dotted = node.module or ""
    return [t for a in node.names if (t := target(dotted, a.name))]


def import_graph(package: Path) -> dict[str, set[str]]:
    """Edges ``module -> modules it imports`` within the package folder ``package``."""
    modules = module_names(package)
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in modules.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
        is_package = path.name == "__init__.py"
        for node in ast.walk(tree):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                graph[name].update(_imported(node, name, is_package, modules))
        graph[name].discard(name)
    return graph


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (``[a, b, ..., a]``) per strongly connected component with more than one node."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    sccs: list[list[str]] = []

    def visit(v: str) -> None:  # Tarjan; the packages are small, recursion is fine
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            scc = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                scc.append(w)
                if w == v:
                    break
            if len(scc) > 1:
                sccs.append(sorted(scc))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return [_cycle_in(graph, set(scc)) for scc in sccs]


def _cycle_in(graph: dict[str, set[str]], scc: set[str]) -> list[str]:
    """A shortest cycle through the first node of a strongly connected component (BFS)."""
    start = min(scc)
    parent = {start: None}
    queue = [start]
    for v in queue:
        for w in sorted(graph[v] & scc):
            if w == start:
                path = [v]
                while parent[path[-1]] is not None:
                    path.append(parent[path[-1]])
                return [*reversed(path), start]
            if w not in parent:
                parent[w] = v
                queue.append(w)
    raise AssertionError(f"no cycle through {start} in {sorted(scc)}")  # pragma: no cover


def _assert_acyclic(package: Path) -> None:
    cycles = find_cycles(import_graph(package))
    assert not cycles, f"circular imports in {package.name}:\n  " + "\n  ".join(
        " -> ".join(c) for c in cycles)


PACKAGES = [
    pytest.param("fmu_plant/scv_plant", id="scv_plant"),
    pytest.param("fmu_controller/scv_qmm", id="scv_qmm"),
    pytest.param("orchestrator", id="orchestrator"),
]


@pytest.mark.parametrize("folder", PACKAGES)
def test_no_import_cycles(folder):
    _assert_acyclic(ROOT / folder)


# ---------------------------------------------------------------------- the detector itself
def _write(root: Path, files: dict[str, str]) -> Path:
    for rel, text in files.items():
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
    return root / next(iter(files)).split("/")[0]


def test_detector_finds_a_cycle_through_a_function_and_type_checking(tmp_path):
    pkg = _write(tmp_path, {
        "pkg/__init__.py": "from .a import f\n",
        "pkg/a.py": "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .b import g\n"
                    "def f():\n    return 1\n",
        "pkg/b.py": "def g():\n    from . import c\n    return c\n",
        "pkg/c.py": "import os\nimport pkg.a\n",
        "pkg/d.py": "from pkg import a\n",
    })
    assert import_graph(pkg) == {"pkg": {"pkg.a"}, "pkg.a": {"pkg.b"}, "pkg.b": {"pkg.c"},
                                 "pkg.c": {"pkg.a"}, "pkg.d": {"pkg.a"}}
    assert find_cycles(import_graph(pkg)) == [["pkg.a", "pkg.b", "pkg.c", "pkg.a"]]
    with pytest.raises(AssertionError, match=r"pkg\.a -> pkg\.b -> pkg\.c -> pkg\.a"):
        _assert_acyclic(pkg)


def test_detector_resolves_subpackages_and_names_that_are_not_modules(tmp_path):
    pkg = _write(tmp_path, {
        "top/__init__.py": "from .sub import helper\nfrom .sub.leaf import X\n",
        "top/base.py": "X = 1\n",
        "top/sub/__init__.py": "from .leaf import X as helper\n",
        "top/sub/leaf.py": "from ..base import X\nfrom .. import base\nfrom . import helper\n",
    })
    graph = import_graph(pkg)
    # ``from . import helper`` in leaf: not a module, so it names top.sub's __init__
    assert graph["top.sub.leaf"] == {"top.base", "top.sub"}
    assert graph["top"] == {"top.sub", "top.sub.leaf"}
    assert find_cycles(graph) == [["top.sub", "top.sub.leaf", "top.sub"]]
    pkg_ok = _write(tmp_path / "ok", {"ok/__init__.py": "from .m import y\n",
                                      "ok/m.py": "from . import n\ny = n.x\n",
                                      "ok/n.py": "x = 1\n"})
    assert find_cycles(import_graph(pkg_ok)) == []
