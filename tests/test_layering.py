"""The import rules of docs/design.md (section 1.5), checked over the source's ``ast``:
``controllers`` imports nothing of the project but itself (it is what a reader of the paper
checks against the equations, on analytic surfaces alone), ``graspsim`` never imports the
commands of ``experiments`` (the library does not reach up into its users), and the module
import graph of the three has no cycle, imports inside functions included (a cycle closed by a
function-level import is still two modules that each need the other: the shared piece belongs
lower down)."""

from __future__ import annotations

import ast
from collections.abc import Iterable
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PROJECT = ("controllers", "graspsim", "experiments")


def _imports(path: Path) -> set[str]:
    """Top-level package names a module imports, anywhere in it (functions included)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names.update(alias.name.split(".")[0] for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module.split(".")[0])
    return names


def _modules(package: str) -> list[Path]:
    return sorted((ROOT / package).rglob("*.py"))


@pytest.mark.parametrize(
    ("package", "forbidden"),
    [
        ("controllers", {"graspsim", "experiments", "mujoco", "pinocchio"}),
        ("graspsim", {"experiments"}),
    ],
)
def test_a_package_imports_nothing_above_it(package, forbidden):
    offending = {
        str(path.relative_to(ROOT)): sorted(_imports(path) & forbidden)
        for path in _modules(package)
        if _imports(path) & forbidden
    }
    assert not offending, offending


def test_the_rule_sees_an_import_inside_a_function(tmp_path):
    module = tmp_path / "m.py"
    module.write_text("def f():\n    from experiments.cli import main\n    import graspsim.scene\n")
    assert _imports(module) == {"experiments", "graspsim"}


# -- the module graph ---------------------------------------------------------------------------


def _module_files(root: Path, packages: Iterable[str]) -> dict[str, Path]:
    """Dotted module name -> file, for every module of ``packages`` under ``root`` (a package is
    its ``__init__.py``)."""
    modules = {}
    for package in packages:
        for path in sorted((root / package).rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            modules[".".join(parts)] = path
    return modules


def _resolve(name: str, modules: dict[str, Path]) -> str | None:
    """The project module an import of ``name`` loads last: ``name`` itself, else the nearest
    package or module above it (``graspsim.trial.TrialConfig`` -> ``graspsim.trial``); None
    outside the project."""
    while name and name not in modules:
        name = name.rpartition(".")[0]
    return name or None


def _module_imports(name: str, path: Path, modules: dict[str, Path]) -> set[str]:
    """The project modules module ``name`` imports, anywhere in it (functions included).
    ``from A import B`` is an import of module ``A.B`` if there is one, else of ``A``; relative
    imports count. That importing ``A.B`` runs package ``A``'s ``__init__`` first is not an
    edge (every submodule would otherwise close a cycle with a package that re-exports it)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    targets = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets.update(_resolve(alias.name, modules) for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parts, base] if base else parts)
            for alias in node.names:
                submodule = f"{base}.{alias.name}"
                targets.add(submodule if submodule in modules else _resolve(base, modules))
    return targets - {None, name}


def import_graph(root: Path, packages: Iterable[str]) -> dict[str, set[str]]:
    """Module -> the project modules it imports, over every module of ``packages``."""
    modules = _module_files(root, packages)
    return {name: _module_imports(name, path, modules) for name, path in modules.items()}


def _components(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of ``graph`` (Tarjan's algorithm), each sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        for target in sorted(graph.get(node, ())):
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                component.append(member)
                if member == node:
                    break
            found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def _a_cycle(graph: dict[str, set[str]], component: list[str]) -> list[str]:
    """One cycle through the first module of ``component`` (shortest, within it), closed."""
    start, members = component[0], set(component)
    paths = {start: [start]}
    frontier = [start]
    while frontier:
        following = []
        for node in frontier:
            for target in sorted(graph[node] & members):
                if target == start:
                    return [*paths[node], start]
                if target not in paths:
                    paths[target] = [*paths[node], target]
                    following.append(target)
        frontier = following
    raise AssertionError(f"{component} is not a cycle")


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """One cycle (a closed list of modules) per strongly connected component of more than one
    module; [] when the graph has none."""
    return [_a_cycle(graph, c) for c in _components(graph) if len(c) > 1]


def test_the_module_graph_has_no_cycle():
    graph = import_graph(ROOT, PROJECT)
    assert {"graspsim.trial.run", "graspsim.cli.flags", "controllers"} <= set(graph)
    cycles = [" -> ".join(cycle) for cycle in import_cycles(graph)]
    assert not cycles, cycles


def test_the_graph_sees_cycles_closed_inside_functions_and_by_relative_imports(tmp_path):
    package = tmp_path / "pkg"
    (package / "sub").mkdir(parents=True)
    (package / "__init__.py").write_text("from pkg.a import A\n")
    (package / "a.py").write_text("import os\nfrom pkg import b\n\nA = 1\n")
    (package / "b.py").write_text("def f():\n    from pkg.sub.c import C\n")
    (package / "sub" / "__init__.py").write_text("")
    (package / "sub" / "c.py").write_text("from .. import a\nfrom ..sub import d\nC = 2\n")
    (package / "sub" / "d.py").write_text("from pkg.a import A\n")
    graph = import_graph(tmp_path, ["pkg"])
    assert graph["pkg"] == {"pkg.a"}  # a name of a module: the module, not pkg itself
    assert graph["pkg.a"] == {"pkg.b"}
    assert graph["pkg.b"] == {"pkg.sub.c"}
    assert graph["pkg.sub.c"] == {"pkg.a", "pkg.sub.d"}
    assert import_cycles(graph) == [["pkg.a", "pkg.b", "pkg.sub.c", "pkg.a"]]
    (package / "b.py").write_text("B = 3\n")
    assert import_cycles(import_graph(tmp_path, ["pkg"])) == []
