"""Industrial applications: YAML task graphs (and the little Python they need).

``available()`` lists them by name; ``path(name)`` gives a graph's file, so that the command
line takes ``wbcf run peg_in_hole`` as well as ``wbcf run apps/peg_in_hole.yaml``.
"""

from __future__ import annotations

from pathlib import Path

from wbcf.errors import ModelNotFound

_HERE = Path(__file__).resolve().parent


def available() -> list[str]:
    """The names of the application graphs."""
    return sorted(p.stem for p in _HERE.glob("*.yaml"))


def path(name: str) -> Path:
    """The task-graph file of an application."""
    file = _HERE / f"{name}.yaml"
    if not file.is_file():
        raise ModelNotFound(name, available(), where="applications")
    return file


__all__ = ["available", "path"]
