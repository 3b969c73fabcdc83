"""The import graph of sosbox and its two plugins, parsed with :mod:`ast`.

Every ``import`` counts: module level, inside functions and inside
``if TYPE_CHECKING:``.  A lazy import still runs when its function is called,
so it can close a cycle at run time; a type-only import never runs, but it is
still a dependency of the design (mypy follows it, and a lower layer naming a
higher layer's types knows about that layer), so it counts for the cycles and
the layers alike.  Only the import-time check of sympy and the solvers follows
the imports that actually run when a module is imported.

Edges go to the module named (``from a import b`` to ``a.b`` when that is a
module); the parent packages Python runs on the way are left out of the graph,
since every submodule would otherwise depend on its package's re-exports.
"""

from __future__ import annotations

import ast
import textwrap
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = {
    "sosbox": ROOT / "src" / "sosbox",
    "sosbox_range": ROOT / "plugins" / "sosbox-range" / "src" / "sosbox_range",
    "sosbox_paper": ROOT / "plugins" / "sosbox-paper" / "src" / "sosbox_paper",
}

#: The layer of every sosbox module, by the longest matching prefix
#: (the layers of docs/architecture.md).
LAYER_OF = {
    "sosbox.errors": "foundation",
    "sosbox.jsonio": "foundation",
    "sosbox.lazy": "foundation",
    "sosbox.core": "core",
    "sosbox.symbolic": "symbolic",
    "sosbox.backends": "backends",
    "sosbox.splitting": "splitting",
    "sosbox.engine": "engine",
    "sosbox.plugins": "plugins",
    "sosbox.api": "api",
    "sosbox": "package",
    "sosbox.cli": "cli",
    "sosbox.__main__": "cli",  # ``python -m sosbox``: the command line
    "sosbox.plugin_api": "plugin_api",
}

#: Layer -> the lower layers it may import (its own layer is always allowed).
#: The engine may not import ``symbolic`` (sympy); ``package`` is
#: ``sosbox/__init__.py`` (``__version__`` and lazy re-exports of every layer
#: below the command line, which imports the version from it).
ALLOWED: dict[str, set[str]] = {
    "foundation": set(),
    "core": {"foundation"},
    "symbolic": {"core", "foundation"},
    "backends": {"core", "foundation"},
    "splitting": {"core", "foundation"},
    "engine": {"backends", "splitting", "core", "foundation"},
}
ALLOWED["plugins"] = {"engine", "symbolic", *ALLOWED["engine"]}
ALLOWED["api"] = {"plugins", *ALLOWED["plugins"]}
ALLOWED["package"] = {"api", *ALLOWED["api"]}
ALLOWED["cli"] = {"package", *ALLOWED["package"]}
ALLOWED["plugin_api"] = {"cli", *ALLOWED["cli"]}

#: ``(layer, lower layer)`` -> the only modules of the lower layer it may import:
#: the engine sees the ``Backend`` protocol, never a solver's backend.
ONLY: dict[tuple[str, str], set[str]] = {("engine", "backends"): {"sosbox.backends.base"}}

#: Third-party packages the engine and core must not import: sympy and the solvers.
HEAVY = frozenset({"sympy", "clarabel", "scs", "cvxpy"})
NUMERIC_PREFIXES = ("sosbox.engine", "sosbox.core")

#: The only sosbox modules a plugin may import.
PLUGIN_SURFACE = frozenset({"sosbox", "sosbox.plugin_api"})


@dataclass(frozen=True)
class Edge:
    """One imported name: ``source`` imports module ``target`` at ``line``."""

    source: str
    target: str
    line: int
    lazy: bool = False
    typing: bool = False

    def __str__(self) -> str:
        kind = ", function-level" if self.lazy else ", TYPE_CHECKING" if self.typing else ""
        return f"{self.source} -> {self.target} (line {self.line}{kind})"


@dataclass(frozen=True)
class Graph:
    """Modules (name -> whether it is a package) and their import edges."""

    modules: Mapping[str, bool]
    edges: tuple[Edge, ...]

    def resolve(self, dotted: str) -> str:
        """The longest known module that ``dotted`` starts with (itself if external)."""
        parts = dotted.split(".")
        for end in range(len(parts), 0, -1):
            if ".".join(parts[:end]) in self.modules:
                return ".".join(parts[:end])
        return dotted


def module_files(packages: Mapping[str, Path]) -> Iterator[tuple[str, Path]]:
    """``(module name, path)`` for every ``.py`` file of the packages."""
    for name, root in packages.items():
        for path in sorted(root.rglob("*.py")):
            parts = [name, *path.relative_to(root).with_suffix("").parts]
            yield ".".join(parts[:-1] if parts[-1] == "__init__" else parts), path


def _is_type_checking(test: ast.expr) -> bool:
    name = test.attr if isinstance(test, ast.Attribute) else getattr(test, "id", None)
    return name == "TYPE_CHECKING"


class _Imports(ast.NodeVisitor):
    """Collects ``(dotted names, line, lazy, typing)`` of one module's imports."""

    def __init__(self, package: str) -> None:
        self.package = package
        self.found: list[tuple[list[str], int, bool, bool]] = []
        self.depth = 0
        self.typing = False

    def _function(self, node: ast.AST) -> None:
        self.depth += 1
        self.generic_visit(node)
        self.depth -= 1

    def visit_FunctionDef(self, node: ast.FunctionDef) -> None:
        self._function(node)

    def visit_AsyncFunctionDef(self, node: ast.AsyncFunctionDef) -> None:
        self._function(node)

    def visit_If(self, node: ast.If) -> None:
        if not _is_type_checking(node.test):
            self.generic_visit(node)
            return
        outer, self.typing = self.typing, True
        for child in node.body:
            self.visit(child)
        self.typing = outer
        for child in node.orelse:
            self.visit(child)

    def _add(self, names: list[str], node: ast.stmt) -> None:
        self.found.append((names, node.lineno, self.depth > 0, self.typing))

    def visit_Import(self, node: ast.Import) -> None:
        self._add([alias.name for alias in node.names], node)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        base = node.module or ""
        if node.level:
            package = self.package.split(".")[: len(self.package.split(".")) - node.level + 1]
            base = ".".join([*package, *([base] if base else [])])
        self._add([f"{base}.{alias.name}" for alias in node.names] + [f"{base}."], node)


def build_graph(packages: Mapping[str, Path]) -> Graph:
    """Parse every module of ``packages`` into a :class:`Graph`."""
    files = dict(module_files(packages))
    modules = {name: path.name == "__init__.py" for name, path in files.items()}
    graph = Graph(modules, ())
    edges: list[Edge] = []
    for name, path in files.items():
        visitor = _Imports(name if modules[name] else name.rpartition(".")[0])
        visitor.visit(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
        for names, line, lazy, typing in visitor.found:
            targets = _targets(graph, names)
            edges.extend(Edge(name, t, line, lazy, typing) for t in sorted(targets))
    return Graph(modules, tuple(edges))


def _targets(graph: Graph, names: list[str]) -> set[str]:
    """The modules of one import statement; ``from a import b, c`` ends with ``a.``."""
    if not names[-1].endswith("."):
        return {graph.resolve(n) for n in names}
    base = names[-1][:-1]
    found = {graph.resolve(n) for n in names[:-1] if n in graph.modules}
    if len(found) < len(names) - 1:
        found.add(graph.resolve(base))
    return found


def internal_edges(graph: Graph) -> list[Edge]:
    """Edges between two parsed modules, self-imports left out."""
    return [e for e in graph.edges if e.target in graph.modules and e.target != e.source]


def find_cycles(graph: Graph) -> list[list[Edge]]:
    """One cycle of edges per strongly connected component (Tarjan)."""
    out: dict[str, list[Edge]] = {}
    for edge in internal_edges(graph):
        out.setdefault(edge.source, []).append(edge)
    return [_cycle_in(component, out) for component in _components(out) if len(component) > 1]


def _components(out: Mapping[str, list[Edge]]) -> list[set[str]]:
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[set[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for edge in out.get(node, []):
            if edge.target not in index:
                visit(edge.target)
                low[node] = min(low[node], low[edge.target])
            elif edge.target in stack:
                low[node] = min(low[node], index[edge.target])
        if low[node] == index[node]:
            component = {stack.pop()}
            while node not in component:
                component.add(stack.pop())
            found.append(component)

    for node in sorted(out):
        if node not in index:
            visit(node)
    return found


def _cycle_in(component: set[str], out: Mapping[str, list[Edge]]) -> list[Edge]:
    """A shortest cycle through the component's first module (breadth first)."""
    start = min(component)
    paths: dict[str, list[Edge]] = {start: []}
    queue = [start]
    for node in queue:
        for edge in out.get(node, []):
            if edge.target == start:
                return [*paths[node], edge]
            if edge.target in component and edge.target not in paths:
                paths[edge.target] = [*paths[node], edge]
                queue.append(edge.target)
    raise AssertionError(f"no cycle through {start}")  # a component always has one


def layer_of(module: str, table: Mapping[str, str] = LAYER_OF) -> str | None:
    """The layer of the longest prefix of ``module`` in ``table``."""
    parts = module.split(".")
    for end in range(len(parts), 0, -1):
        layer = table.get(".".join(parts[:end]))
        if layer is not None:
            return layer
    return None


def layer_violations(
    graph: Graph,
    table: Mapping[str, str] = LAYER_OF,
    allowed: Mapping[str, set[str]] = ALLOWED,
    only: Mapping[tuple[str, str], set[str]] = ONLY,
    package: str = "sosbox",
) -> list[str]:
    """Imports between modules of ``package`` that do not point down (or beyond ``only``)."""
    found = []
    for edge in internal_edges(graph):
        if _top(edge.source) != package or _top(edge.target) != package:
            continue
        source, target = layer_of(edge.source, table), layer_of(edge.target, table)
        if source is None or target is None or (source != target and target not in allowed[source]):
            found.append(f"{edge}: layer {source} may not import layer {target}")
        elif edge.target not in only.get((source, target), {edge.target}):
            found.append(f"{edge}: layer {source} imports only {only[source, target]} of {target}")
    return found


def heavy_imports(
    graph: Graph, prefixes: tuple[str, ...] = NUMERIC_PREFIXES, heavy: frozenset[str] = HEAVY
) -> list[str]:
    """Imports of ``heavy`` packages by modules under ``prefixes``, direct or at import time."""
    found = [
        f"{e}" for e in graph.edges if e.source.startswith(prefixes) and _top(e.target) in heavy
    ]
    for module in sorted(m for m in graph.modules if m.startswith(prefixes)):
        for loaded, via in _loaded_by(graph, module).items():
            if _top(loaded) in heavy:
                found.append(f"importing {module} loads {loaded} via {' -> '.join(via)}")
    return found


def _loaded_by(graph: Graph, module: str) -> dict[str, list[str]]:
    """What importing ``module`` runs (parent packages included), with a path to each."""
    runtime: dict[str, list[str]] = {}
    for e in graph.edges:
        if not (e.lazy or e.typing):
            runtime.setdefault(e.source, []).append(e.target)
    via: dict[str, list[str]] = {module: [module]}
    queue = [module]
    for node in queue:
        parents = [".".join(node.split(".")[:end]) for end in range(1, node.count(".") + 1)]
        for target in parents + runtime.get(node, []):
            if target not in via:
                via[target] = [*via[node], target]
                queue.append(target)
    return via


def _top(module: str) -> str:
    return module.split(".")[0]


def plugin_violations(
    graph: Graph,
    plugins: tuple[str, ...] = ("sosbox_range", "sosbox_paper"),
    surface: frozenset[str] = PLUGIN_SURFACE,
) -> list[str]:
    """Plugin imports of a sosbox module other than ``sosbox`` and ``sosbox.plugin_api``."""
    return [
        f"{e}: plugins import sosbox only through {' or '.join(sorted(surface))}"
        for e in graph.edges
        if _top(e.source) in plugins and _top(e.target) == "sosbox" and e.target not in surface
    ]


def forbidden_edges(graph: Graph, source: str, target: str) -> list[str]:
    """Imports of package ``target`` by modules of package ``source``."""
    return [f"{e}" for e in graph.edges if _top(e.source) == source and _top(e.target) == target]


def _report(problems: list[str]) -> str:
    return "\n".join(["", *problems])


@pytest.fixture(scope="module")
def graph() -> Graph:
    return build_graph(PACKAGES)


# --- the rules, on the real tree ---------------------------------------------


def test_every_package_is_parsed(graph: Graph) -> None:
    assert {"sosbox.engine.search", "sosbox_range.mapping.batch", "sosbox_paper.runs"} <= set(
        graph.modules
    )
    assert any(e.lazy for e in graph.edges) and any(e.typing for e in graph.edges)


def test_no_import_cycles(graph: Graph) -> None:
    """No cycle at all, lazy and type-only imports included (none is allowed)."""
    cycles = find_cycles(graph)
    assert not cycles, _report([" => ".join(map(str, cycle)) for cycle in cycles])


def test_every_sosbox_module_has_a_layer(graph: Graph) -> None:
    for module in graph.modules:
        if module.startswith("sosbox.") or module == "sosbox":
            assert layer_of(module) in ALLOWED, module


def test_layers_import_downward_only(graph: Graph) -> None:
    assert not (problems := layer_violations(graph)), _report(problems)


def test_engine_and_core_import_no_sympy_and_no_solver(graph: Graph) -> None:
    assert not (problems := heavy_imports(graph)), _report(problems)


def test_plugins_import_sosbox_only_through_the_plugin_api(graph: Graph) -> None:
    assert not (problems := plugin_violations(graph)), _report(problems)


def test_the_range_plugin_never_imports_the_paper(graph: Graph) -> None:
    assert not (problems := forbidden_edges(graph, "sosbox_range", "sosbox_paper")), _report(
        problems
    )


# --- the checker catches violations (a synthetic tree) -----------------------

SYNTHETIC = {
    "sosbox/__init__.py": "from sosbox.errors import SosboxError\n",
    "sosbox/errors.py": "class SosboxError(Exception): ...\n",
    "sosbox/core/__init__.py": "",
    "sosbox/core/box.py": "from sosbox.errors import SosboxError\n",
    "sosbox/engine/__init__.py": "",
    "sosbox/engine/search.py": "from ..core import box\nimport numpy\n",
    "sosbox/plugin_api.py": "from sosbox.core.box import *\n",
    "sosbox_range/__init__.py": "",
    "sosbox_range/models.py": "from sosbox.plugin_api import Box\nfrom . import data\n",
    "sosbox_range/data.py": "import sosbox\n",
    "sosbox_paper/__init__.py": "",
    "sosbox_paper/runs.py": "from sosbox_range import models\n",
}


def _synthetic(tmp_path: Path, changes: Mapping[str, str] | None = None) -> Graph:
    """The synthetic tree, each of ``changes`` (file: code) appended to its file."""
    files = dict(SYNTHETIC)
    for path, code in (changes or {}).items():
        files[path] = files.get(path, "") + textwrap.dedent(code)
    for path, code in files.items():
        (tmp_path / path).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / path).write_text(code, encoding="utf-8")
    return build_graph({name: tmp_path / name for name in PACKAGES})


def _all_problems(graph: Graph) -> list[str]:
    cycles = [" => ".join(map(str, c)) for c in find_cycles(graph)]
    return (
        cycles
        + layer_violations(graph)
        + heavy_imports(graph)
        + plugin_violations(graph)
        + forbidden_edges(graph, "sosbox_range", "sosbox_paper")
    )


def test_the_synthetic_tree_is_clean(tmp_path: Path) -> None:
    graph = _synthetic(tmp_path)
    assert not _all_problems(graph)
    assert Edge("sosbox.engine.search", "sosbox.core.box", 1) in graph.edges  # relative import


def test_a_lazy_import_closing_a_cycle_is_caught(tmp_path: Path) -> None:
    code = "def f():\n    from sosbox.engine.search import g\n"
    graph = _synthetic(tmp_path, {"sosbox/core/box.py": code})
    (cycle,) = find_cycles(graph)
    assert [str(e) for e in cycle] == [
        "sosbox.core.box -> sosbox.engine.search (line 3, function-level)",
        "sosbox.engine.search -> sosbox.core.box (line 1)",
    ]


def test_an_upward_type_only_import_is_caught(tmp_path: Path) -> None:
    code = "import typing\nif typing.TYPE_CHECKING:\n    from sosbox.engine import search\n"
    graph = _synthetic(tmp_path, {"sosbox/core/box.py": code})
    (problem,) = layer_violations(graph)
    assert problem.startswith("sosbox.core.box -> sosbox.engine.search (line 4, TYPE_CHECKING)")
    assert "layer core may not import layer engine" in problem


def test_the_engine_importing_a_solver_backend_is_caught(tmp_path: Path) -> None:
    changes = {
        "sosbox/backends/__init__.py": "",
        "sosbox/backends/base.py": "",
        "sosbox/backends/clarabel_backend.py": "",
        "sosbox/engine/search.py": "from sosbox.backends import base, clarabel_backend\n",
    }
    graph = _synthetic(tmp_path, changes)
    (problem,) = layer_violations(graph)
    assert problem.startswith("sosbox.engine.search -> sosbox.backends.clarabel_backend (line 3)")


def test_a_solver_imported_by_the_engine_is_caught(tmp_path: Path) -> None:
    graph = _synthetic(tmp_path, {"sosbox/engine/search.py": "def f():\n    import clarabel\n"})
    assert heavy_imports(graph) == ["sosbox.engine.search -> clarabel (line 4, function-level)"]


def test_sympy_loaded_by_importing_core_is_caught(tmp_path: Path) -> None:
    graph = _synthetic(tmp_path, {"sosbox/errors.py": "import sympy.core\n"})
    problems = heavy_imports(graph)
    box = "importing sosbox.core.box loads sympy.core via sosbox.core.box -> sosbox.errors"
    assert f"{box} -> sympy.core" in problems
    assert any(p.startswith("importing sosbox.engine.search loads sympy") for p in problems)


def test_a_plugin_reaching_past_the_plugin_api_is_caught(tmp_path: Path) -> None:
    graph = _synthetic(tmp_path, {"sosbox_range/data.py": "from sosbox import core\n"})
    (problem,) = plugin_violations(graph)
    assert problem.startswith("sosbox_range.data -> sosbox.core (line 2)")


def test_the_range_plugin_importing_the_paper_is_caught(tmp_path: Path) -> None:
    graph = _synthetic(
        tmp_path, {"sosbox_range/data.py": "def f():\n    import sosbox_paper.runs\n"}
    )
    assert forbidden_edges(graph, "sosbox_range", "sosbox_paper") == [
        "sosbox_range.data -> sosbox_paper.runs (line 3, function-level)"
    ]
    (cycle,) = find_cycles(graph)  # runs -> models -> data -> runs
    assert {e.source for e in cycle} == {"sosbox_paper.runs", "sosbox_range.models"} | {
        "sosbox_range.data"
    }
