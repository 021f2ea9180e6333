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
