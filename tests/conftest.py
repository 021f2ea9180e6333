"""Shared test setup.

MuJoCo picks its OpenGL backend when it is first imported, so ``MUJOCO_GL`` is set here, at
conftest import, before any test module imports ``mujoco`` (nor numpy nor pytest imports it).
Headless machines render offscreen through EGL; a value already in the environment (``osmesa``,
``glfw``) is kept.
"""

from __future__ import annotations

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture
def rng() -> np.random.Generator:
    """A fresh random generator seeded 0, so every test draws the same numbers."""
    return np.random.default_rng(0)


@pytest.fixture(scope="module")
def gl() -> str:
    """The offscreen OpenGL backend (EGL or OSMesa) of the tests that render; they are skipped
    where the machine has none."""
    from wbcf.errors import ConfigurationError
    from wbcf.sim import ensure_offscreen_gl

    try:
        return ensure_offscreen_gl()
    except ConfigurationError as error:  # pragma: no cover - depends on the machine
        pytest.skip(f"no offscreen OpenGL backend: {error}")


def pytest_terminal_summary(terminalreporter: pytest.TerminalReporter) -> None:
    """The applications' runs of the session: simulated and wall time, real-time factor."""
    import sys

    helpers = sys.modules.get(f"{__package__}.helpers")  # imported by the tests that ran apps
    runs = getattr(helpers, "RUN_SPEEDS", [])
    if not runs:
        return
    terminalreporter.section("application runs: simulated / wall time (closed loop, no video)")
    simulated, wall = sum(r[1] for r in runs), sum(r[2] for r in runs)
    for label, s, w in [*runs, ("all", simulated, wall)]:
        line = f"{label:<40} {s:7.2f} s in {w:7.2f} s: {s / w:5.2f}× real time"
        terminalreporter.write_line(line)
