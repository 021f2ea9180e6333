"""Import the code of one source tree, for the benches that compare two versions; run a bench
in a fresh process of another tree (:func:`child_row`); time wrapped functions (:class:`Timers`).

An editable install (``pip install -e .``) maps ``wbcf.tasks``, ``wbcf.constraints``,
``wbcf.apps`` and ``wbcf.models`` to its own worktree's folders, whatever ``sys.path`` says:
a baseline run from another tree (``PYTHONPATH``, the current directory) would time its
``wbcf/`` with this worktree's tasks, constraints and apps. :func:`import_from` loads all of
them from the tree given.
"""

from __future__ import annotations

import collections
import json
import os
import subprocess
import sys
import time
from typing import Any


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


def child_row(script: str, root: str, *args: str) -> dict[str, Any]:
    """Run ``script`` with ``args`` and ``--one --root root`` in a fresh process in ``root``
    (headless: MUJOCO_GL defaults to egl); the JSON object its last line prints."""
    env = dict(os.environ, MUJOCO_GL=os.environ.get("MUJOCO_GL", "egl"))
    command = [sys.executable, script, *args, "--one", "--root", root]
    out = subprocess.run(command, env=env, cwd=root, capture_output=True, text=True, check=True)
    row: dict[str, Any] = json.loads(out.stdout.strip().splitlines()[-1])
    return row


class Timers:
    """Thread CPU time and calls of wrapped functions, by label (the benches' breakdowns).

    ``timed(owner, name, label)`` replaces ``owner.name`` by a wrapper that adds its thread
    CPU time [ns] to ``total[label]`` and counts it in ``calls[label]``.
    """

    def __init__(self) -> None:
        self.total: dict[str, int] = collections.defaultdict(int)
        self.calls: dict[str, int] = collections.defaultdict(int)

    def timed(self, owner: Any, name: str, label: str) -> None:
        function = getattr(owner, name)
        clock, total, calls = time.thread_time_ns, self.total, self.calls

        def wrapper(*args: Any, **kwargs: Any) -> Any:
            start = clock()
            try:
                return function(*args, **kwargs)
            finally:
                total[label] += clock() - start
                calls[label] += 1

        setattr(owner, name, wrapper)

    def per_tick(self, label: str = "tick") -> dict[str, Any]:
        """µs of thread CPU time and calls of each label per call of ``label``."""
        ticks = self.calls[label]
        return {
            "ticks": ticks,
            "us": {k: self.total[k] / ticks / 1e3 for k in self.total},
            "per_tick": {k: self.calls[k] / ticks for k in self.calls},
        }


class _Stop(Exception):
    pass


def call_at(owner: Any, name: str, n: int, run: Any) -> tuple[Any, ...] | None:
    """The arguments (self included) of the ``n``-th call (1 = first) of ``owner.name``
    during ``run()``, which is stopped there; None when it makes fewer calls."""
    function = getattr(owner, name)
    calls = 0
    found: tuple[Any, ...] | None = None

    def stop_at(*args: Any) -> Any:
        nonlocal calls, found
        calls += 1
        if calls == n:
            found = args
            raise _Stop
        return function(*args)

    setattr(owner, name, stop_at)
    try:
        run()
    except _Stop:
        pass
    finally:
        setattr(owner, name, function)
    return found
