"""The import rules of docs/design.md (section 1.5), checked over the source's ``ast``:
``controllers`` imports nothing of the project but itself (it is what a reader of the paper
checks against the equations, on analytic surfaces alone), and ``graspsim`` never imports the
commands of ``experiments`` (the library does not reach up into its users)."""

from __future__ import annotations

import ast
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
