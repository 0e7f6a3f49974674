"""The code's structure: no import circle among gcs_planner's modules, and no overlong function.

The graph comes from the source (stdlib ``ast``), so an import hidden in a function or behind a
condition counts; only ``if TYPE_CHECKING:`` blocks are left out (they never run). Importing
``a.b.c`` also runs the ``__init__`` of every package on the way that is not already an ancestor of
the importer, so those count as edges too.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import gcs_planner

ROOT = Path(gcs_planner.__file__).parent
PACKAGE = "gcs_planner"


def _module_names() -> dict[str, Path]:
    out = {}
    for path in ROOT.rglob("*.py"):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


class _Imports(ast.NodeVisitor):
    def __init__(self, module: str, is_package: bool, known: set[str]):
        self.module, self.known = module, known
        self.base = module if is_package else module.rpartition(".")[0]
        self.found: set[str] = set()

    def visit_If(self, node: ast.If) -> None:
        if _is_type_checking(node.test):
            for child in node.orelse:
                self.visit(child)
            return
        self.generic_visit(node)

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(alias.name)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if node.level:
            base = self.base.split(".")
            base = base[: len(base) - (node.level - 1)]
            target = ".".join([*base, node.module] if node.module else base)
        else:
            target = node.module or ""
        for alias in node.names:
            # `from pkg import sub` imports the submodule when there is one
            self._add(f"{target}.{alias.name}" if f"{target}.{alias.name}" in self.known else target)

    def _add(self, name: str) -> None:
        if not (name == PACKAGE or name.startswith(PACKAGE + ".")):
            return
        while name not in self.known:  # `import gcs_planner.x.func` style names: their module
            name = name.rpartition(".")[0]
        parts = name.split(".")
        for i in range(2, len(parts) + 1):
            step = ".".join(parts[:i])
            # a package that encloses the importer is already initialising: no edge
            if not (self.module == step or self.module.startswith(step + ".")):
                self.found.add(step)


def import_graph() -> dict[str, set[str]]:
    modules = _module_names()
    known = set(modules)
    graph = {}
    for name, path in modules.items():
        visitor = _Imports(name, path.name == "__init__.py", known)
        visitor.visit(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
        graph[name] = visitor.found - {name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def test_the_graph_sees_deferred_and_relative_imports_and_skips_type_checking():
    src = (
        "from typing import TYPE_CHECKING\n"
        "if TYPE_CHECKING:\n    from gcs_planner.model import Problem\n"
        "def f():\n    from gcs_planner.errors import InputError\n"
        "from ..margins import exact\n"
        "from . import result\n"
    )
    v = _Imports("gcs_planner.trajectory.check", False, set(_module_names()))
    v.visit(ast.parse(src))
    # the margins package's __init__ runs first; the enclosing trajectory package is already running
    assert v.found == {
        "gcs_planner.errors",
        "gcs_planner.margins",
        "gcs_planner.margins.exact",
        "gcs_planner.trajectory.result",
    }
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_no_import_circle_among_gcs_planner_modules():
    found = cycles(import_graph())
    if found:
        pytest.fail(
            "import circles (each a group of modules that import each other):\n"
            + "\n".join(map(", ".join, found))
        )


# Functions over the line limit (docstrings aside) that their owners are splitting; remove an
# entry when it is short.
_LONG_KNOWN: set[str] = set()
MAX_FUNCTION_LINES = 80


def _code_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines from the ``def`` to the end, less the docstring (documentation is not length)."""
    total = (node.end_lineno or node.lineno) - node.lineno + 1
    first = node.body[0]
    if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant) and isinstance(first.value.value, str):
        total -= (first.end_lineno or first.lineno) - first.lineno + 1
    return total


def test_no_function_is_longer_than_80_lines():
    long = []
    for root in (ROOT, ROOT.parent / "sim"):
        for path in sorted(root.rglob("*.py")):
            rel = path.relative_to(ROOT.parent).as_posix()
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                    lines = _code_lines(node)
                    if lines > MAX_FUNCTION_LINES and f"{rel}:{node.name}" not in _LONG_KNOWN:
                        long.append(f"{rel}:{node.lineno} {node.name} ({lines} lines)")
    assert not long, "split these functions (one job each):\n" + "\n".join(long)
