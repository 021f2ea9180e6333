"""Public names of a package imported on first use (PEP 562), for a cheap ``import``."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_attributes(
    namespace: dict[str, Any], origins: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of a package whose names in ``origins`` (name →
    module that defines it) are imported when first looked up, then kept in ``namespace``
    (the package's ``globals()``) so that later look-ups do not come back here."""
    package = namespace["__name__"]

    def get(name: str) -> Any:
        module = origins.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def names() -> list[str]:
        return sorted(set(namespace) | set(origins))

    return get, names


class LazyModule:
    """A module imported when one of its attributes is first read, then put in the place of
    this stand-in (``namespace[name]``), so that later reads go to the module itself.

    For a module that only some functions of another need (MuJoCo in ``wbcf.description``,
    which ``wbcf list`` imports for its declarations but does not call)::

        if TYPE_CHECKING:
            import mujoco
        else:
            mujoco = LazyModule("mujoco", globals())
    """

    def __init__(self, module: str, namespace: dict[str, Any], name: str | None = None) -> None:
        self._module = module
        self._namespace = namespace
        self._name = name or module.rpartition(".")[2]

    def __getattr__(self, attribute: str) -> Any:
        module = importlib.import_module(self._module)
        self._namespace[self._name] = module
        return getattr(module, attribute)

    def __repr__(self) -> str:
        return f"<module {self._module!r}, imported on first use>"


__all__ = ["LazyModule", "lazy_attributes"]
