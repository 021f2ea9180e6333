"""Reading task-graph YAML with the file, line and column of every value.

YAML anchors and aliases work as usual, ``<<`` merge keys included, and ``!include file.yaml``
inserts another file (relative to the including one). Every value keeps where it was written,
so that an error can name the file, line, column and field.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from wbcf.errors import WbcfError

Path_ = tuple[str | int, ...]


@dataclass(frozen=True)
class Location:
    """Where a value was written: file, line and column (1-based)."""

    file: str
    line: int
    column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


@dataclass(frozen=True)
class Problem:
    """One thing wrong with a task-graph file."""

    location: Location | None
    field: str
    message: str

    def __str__(self) -> str:
        where = f"{self.location}: " if self.location else ""
        return f"{where}{self.field}: {self.message}"


class TaskGraphError(WbcfError):
    """A task-graph file that cannot be used; ``problems`` lists what is wrong, each located."""

    def __init__(self, problems: list[Problem]) -> None:
        self.problems = problems
        count = f"{len(problems)} problems" if len(problems) > 1 else "1 problem"
        super().__init__(f"{count} in the task graph:\n" + "\n".join(f"  {p}" for p in problems))


def field_name(path: Path_) -> str:
    """'phases.search.stack[1].force' from a path of keys and indices."""
    out = ""
    for part in path:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += ("." if out else "") + str(part)
    return out or "(document)"


@dataclass
class Source:
    """A YAML document as plain Python data, with the location of every value."""

    data: Any
    locations: dict[Path_, Location] = field(default_factory=dict)
    file: str = "<string>"

    def where(self, path: Path_) -> Location | None:
        """The location of a value, or of the nearest enclosing one."""
        while True:
            if path in self.locations:
                return self.locations[path]
            if not path:
                return None
            path = path[:-1]

    def problem(self, path: Path_, message: str) -> Problem:
        return Problem(self.where(path), field_name(path), message)


class _Loader(yaml.SafeLoader):
    """SafeLoader that knows !include (resolved by :func:`load`)."""


def _include(loader: _Loader, node: yaml.Node) -> yaml.Node:
    return node  # kept as a tagged scalar, resolved while converting


_Loader.add_constructor("!include", _include)


def load(path: str | Path) -> Source:
    """Read a task-graph file; raises TaskGraphError naming the file, line and column."""
    path = Path(path)
    if not path.is_file():
        raise TaskGraphError([Problem(None, str(path), "no such file")])
    return _load_text(path.read_text(), str(path), path.parent, ())


def loads(text: str, file: str = "<string>", base: Path | None = None) -> Source:
    """Read a task graph from a string (``file`` names it in messages)."""
    return _load_text(text, file, base or Path.cwd(), ())


def _load_text(text: str, file: str, base: Path, stack: tuple[str, ...]) -> Source:
    try:
        node = yaml.compose(text, Loader=_Loader)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark
        location = Location(file, mark.line + 1, mark.column + 1) if mark else None
        raise TaskGraphError(
            [Problem(location, "(syntax)", f"not valid YAML: {exc.problem}")]
        ) from None
    source = Source(data=None, file=file)
    if node is None:
        raise TaskGraphError([Problem(Location(file, 1, 1), "(document)", "the file is empty")])
    source.data = _convert(node, (), source, file, base, (*stack, file))
    return source


def _convert(
    node: yaml.Node, path: Path_, source: Source, file: str, base: Path, stack: tuple[str, ...]
) -> Any:
    location = Location(file, node.start_mark.line + 1, node.start_mark.column + 1)
    source.locations.setdefault(path, location)
    if node.tag == "!include":
        target = (base / str(node.value)).resolve()
        if str(target) in stack:
            raise TaskGraphError(
                [Problem(location, field_name(path), f"!include loops back to {target}")]
            )
        if not target.is_file():
            raise TaskGraphError(
                [Problem(location, field_name(path), f"!include: no file {target}")]
            )
        inner = yaml.compose(target.read_text(), Loader=_Loader)
        if inner is None:
            raise TaskGraphError(
                [Problem(location, field_name(path), f"!include: {target} is empty")]
            )
        return _convert(inner, path, source, str(target), target.parent, (*stack, str(target)))
    if isinstance(node, yaml.MappingNode):
        out: dict[str, Any] = {}
        merged: list[yaml.Node] = []
        for key_node, value_node in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                if isinstance(value_node, yaml.SequenceNode):
                    merged.extend(value_node.value)
                else:
                    merged.append(value_node)
                continue
            key = _scalar_key(key_node)
            key_path = (*path, key)
            key_location = Location(
                file, key_node.start_mark.line + 1, key_node.start_mark.column + 1
            )
            if key in out:
                raise TaskGraphError(
                    [Problem(key_location, field_name(key_path), "key given twice")]
                )
            out[key] = _convert(value_node, key_path, source, file, base, stack)
            source.locations.setdefault(key_path, key_location)
        for extra in merged:  # << merge keys: explicit keys win, and keep their locations
            side = Source(data=None, file=file)
            values = _convert(extra, path, side, file, base, stack)
            if not isinstance(values, dict):
                raise TaskGraphError(
                    [Problem(location, field_name(path), "a << merge needs a mapping")]
                )
            for key, value in values.items():
                if key not in out:
                    out[key] = value
                    for sub, where in side.locations.items():
                        if sub[: len(path) + 1] == (*path, key):
                            source.locations.setdefault(sub, where)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [
            _convert(item, (*path, i), source, file, base, stack)
            for i, item in enumerate(node.value)
        ]
    return _scalar(node)


def _scalar_key(node: yaml.Node) -> str:
    if not isinstance(node, yaml.ScalarNode):
        raise TaskGraphError([Problem(None, "(key)", "mapping keys must be plain names")])
    return str(node.value)


def _scalar(node: yaml.ScalarNode) -> Any:
    loader = _Loader("")
    try:
        return loader.construct_object(node, deep=True)
    finally:
        loader.dispose()


__all__ = ["Location", "Problem", "Source", "TaskGraphError", "field_name", "load", "loads"]
