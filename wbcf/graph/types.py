"""The entry types of task-graph files: tasks, constraints, paths, conditions, scenes, metrics.

Each type is declared beside the constructor it calls (:func:`wbcf.graph.schema.declare` in
``tasks/*.py``, ``constraints/*.py``, ``wbcf/graph/paths.py`` and ``wbcf/graph/model.py``);
importing those modules fills :data:`wbcf.graph.schema.DECLARED`. The applications add theirs
through the ``wbcf.graph_entries`` entry-point group (pyproject.toml: each names a sequence of
:class:`~wbcf.graph.schema.EntryType`), so that this package imports none of them. ``wbcf list``
shows every type with its parameters; :func:`tables` writes them for docs/task-graphs.md.
"""

from __future__ import annotations

from importlib.metadata import EntryPoint, distributions

import wbcf.constraints
import wbcf.graph.model
import wbcf.graph.paths
import wbcf.graph.vision
import wbcf.tasks  # noqa: F401 - their modules declare the entry types
from wbcf.checks import MAX_PUSH
from wbcf.graph.schema import DECLARED, REQUIRED, EntryType, Param, PathSpec, Registry, resolve
from wbcf.graph.schema import target_pose as target_pose

#: The entry-point group the applications register their entry types in.
GROUP = "wbcf.graph_entries"


def _entry_points() -> list[EntryPoint]:
    """The group's entry points of every installed distribution: each copy of a distribution's
    metadata counted (a stale ``wbcf.egg-info`` in the working folder, found first on
    ``sys.path``, must not hide those of the installed package)."""
    points: dict[str, EntryPoint] = {}
    for distribution in distributions():
        for point in distribution.entry_points:
            if point.group == GROUP:
                points.setdefault(point.value, point)
    return sorted(points.values(), key=lambda p: (p.name, p.value))


def _registry() -> Registry:
    registry = Registry()
    for entry in DECLARED:
        registry.add(entry)
    for point in _entry_points():
        for entry in point.load():
            registry.add(entry)
    return registry


REGISTRY = _registry()

#: The kinds of entry, in the order ``wbcf list`` and the docs show them, with their titles.
KINDS = {
    "task": "tasks",
    "constraint": "constraints",
    "path": "paths",
    "condition": "conditions",
    "scene": "scenes",
    "metrics": "metrics",
}


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _row(param: Param) -> str:
    unit = param.describe().split(": ", 1)[1]
    default = "required" if param.default is REQUIRED else f"`{param.default!r}`"
    unit = unit.split(" = ")[0]
    return f"| `{param.name}` | {_cell(unit)} | {_cell(default)} | {_cell(param.doc)} |"


def tables(registry: Registry = REGISTRY) -> str:
    """The Markdown tables of every entry type and its parameters (docs/task-graphs.md)."""
    lines: list[str] = []
    for kind, title in KINDS.items():
        lines.append(f"### {title.capitalize()}")
        for name in registry.names(kind):
            entry = registry.get(kind, name)
            assert entry is not None
            lines += ["", f"`{name}`: {entry.doc}", ""]
            if not entry.params:
                lines.append("(no parameters)")
                continue
            lines += ["| parameter | type, range | default | |", "|---|---|---|---|"]
            lines += [_row(p) for p in entry.params]
        lines.append("")
    return "\n".join(lines)


__all__ = [
    "GROUP",
    "KINDS",
    "MAX_PUSH",
    "REGISTRY",
    "EntryType",
    "PathSpec",
    "resolve",
    "tables",
    "target_pose",
]
