"""No import cycle among the package's modules (issue 11): a static walk of every module's
imports, the folders mapped as they are installed (tasks/ is wbcf.tasks, ...)."""

from __future__ import annotations

import ast
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parents[1]


def _modules() -> dict[str, Path]:
    """Every module of the installed package by name, from pyproject's package-dir."""
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    folders = config["package-dir"]
    modules: dict[str, Path] = {}
    for package in config["packages"]:
        folder = ROOT / folders.get(package, package.replace(".", "/"))
        if package not in folders and package.split(".")[0] in folders:
            top = package.split(".")[0]
            folder = ROOT / folders[top] / "/".join(package.split(".")[1:])
        for file in folder.glob("*.py"):
            name = package if file.stem == "__init__" else f"{package}.{file.stem}"
            modules[name] = file
    return modules


def _type_checking(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _imports(name: str, file: Path, modules: dict[str, Path]) -> set[str]:
    """The package's modules a module imports when it runs: at module level or in a function
    (a deferred import runs too, later), not under ``if TYPE_CHECKING``; importing a module
    imports its parent packages (but a module's own packages have run before it)."""
    tree = ast.parse(file.read_text())
    package = name if file.stem == "__init__" else name.rpartition(".")[0]
    found: set[str] = set()

    def visit(node: ast.AST) -> None:
        if isinstance(node, ast.If) and _type_checking(node):
            for child in node.orelse:
                visit(child)
            return
        if isinstance(node, ast.Import):
            found.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*parts, base] if base else parts)
            found.add(base)
            found.update(f"{base}.{alias.name}" for alias in node.names)
        for child in ast.iter_child_nodes(node):
            visit(child)

    visit(tree)
    targets: set[str] = set()
    for imported in found:
        parts = imported.split(".")
        for i in range(1, len(parts) + 1):
            prefix = ".".join(parts[:i])
            if prefix in modules and prefix != name and not name.startswith(prefix + "."):
                targets.add(prefix)
    return targets


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One cycle of a directed graph, or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def walk(node: str) -> list[str] | None:
        state[node] = 1
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return [*stack[stack.index(nxt) :], nxt]
            if nxt not in state and (found := walk(nxt)) is not None:
                return found
        stack.pop()
        state[node] = 2
        return None

    for node in sorted(graph):
        if node not in state and (found := walk(node)) is not None:
            return found
    return None


def test_the_walk_sees_the_package_as_installed() -> None:
    modules = _modules()
    assert {"wbcf.tasks.plane", "wbcf.constraints.joint_limits", "wbcf.apps.welding"} <= set(
        modules
    )
    assert modules["wbcf.tasks.plane"] == ROOT / "tasks" / "plane.py"
    graph = {name: _imports(name, file, modules) for name, file in modules.items()}
    assert "wbcf.graph.schema" in graph["wbcf.tasks.plane"]
    assert "wbcf.graph" in graph["wbcf.tasks.plane"]  # importing a module runs its package
    # a cycle is found where there is one
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


def test_no_import_cycle_among_the_package_modules() -> None:
    modules = _modules()
    graph = {name: _imports(name, file, modules) for name, file in modules.items()}
    assert _cycle(graph) is None


def test_the_graph_package_imports_no_application() -> None:
    modules = _modules()
    for name, file in modules.items():
        if name.startswith("wbcf.graph"):
            apps = sorted(m for m in _imports(name, file, modules) if m.startswith("wbcf.apps"))
            assert not apps, f"{name} imports {apps}"
