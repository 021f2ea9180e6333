"""Import the code of one source tree, for the benches that compare two versions.

An editable install (``pip install -e .``) maps ``wbcf.tasks``, ``wbcf.constraints``,
``wbcf.apps`` and ``wbcf.models`` to its own worktree's folders, whatever ``sys.path`` says:
a baseline run from another tree (``PYTHONPATH``, the current directory) would time its
``wbcf/`` with this worktree's tasks, constraints and apps. :func:`import_from` loads all of
them from the tree given.
"""

from __future__ import annotations

import os
import sys


def import_from(root: str) -> None:
    """Import wbcf and its packages kept outside wbcf/ (tasks, constraints, apps, models)
    from ``root``: an editable install maps those to its own worktree, whatever sys.path
    says, so a baseline run from another root would time this worktree's tasks."""
    sys.path.insert(0, root)
    import importlib.util

    import wbcf

    assert wbcf.__file__ is not None and wbcf.__file__.startswith(root), wbcf.__file__
    for package, folder in (
        ("wbcf.models", "models"),
        ("wbcf.tasks", "tasks"),
        ("wbcf.constraints", "constraints"),
        ("wbcf.apps", "apps"),
    ):
        if package in sys.modules:
            continue
        where = os.path.join(root, folder)
        spec = importlib.util.spec_from_file_location(
            package, os.path.join(where, "__init__.py"), submodule_search_locations=[where]
        )
        assert spec is not None and spec.loader is not None
        module = importlib.util.module_from_spec(spec)
        sys.modules[package] = module
        spec.loader.exec_module(module)
        setattr(wbcf, package.split(".")[1], module)  # as the import system does
