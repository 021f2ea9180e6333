"""Offscreen OpenGL for MuJoCo: :func:`ensure_offscreen_gl` picks a backend (EGL, else
OSMesa) through ``MUJOCO_GL`` before the first GL context is created, for the plant's video
recorder (:mod:`wbcf.sim`), the render workers (:mod:`wbcf.video`) and the rendered stereo
sensor (:mod:`wbcf.vision.render`)."""

from __future__ import annotations

import importlib
import logging
import os
import subprocess
import sys

from wbcf.errors import ConfigurationError

logger = logging.getLogger(__name__)

_OFFSCREEN_BACKENDS = ("egl", "osmesa")
_GL_PACKAGES = {
    "egl": "libegl1 libegl-mesa0 libopengl0 libgl1 libgl1-mesa-dri",
    "osmesa": "libosmesa6",
}
_PROBE_SCRIPT = """
import os, sys
os.environ["MUJOCO_GL"] = sys.argv[1]
import mujoco
model = mujoco.MjModel.from_xml_string(
    "<mujoco><worldbody><light pos='0 0 1'/><geom size='0.1'/></worldbody></mujoco>")
data = mujoco.MjData(model)
mujoco.mj_forward(model, data)
with mujoco.Renderer(model, 16, 16) as renderer:
    renderer.update_scene(data)
    renderer.render()
"""
_chosen_gl: str | None = None


def _probe_gl(backend: str) -> bool:
    """Whether MuJoCo renders with ``backend``, tried in a fresh interpreter.

    A separate process is needed: a backend that fails can leave PyOpenGL bound to its platform
    (or, for OSMesa without libOSMesa, break ``import mujoco`` altogether).
    """
    env = dict(os.environ, MUJOCO_GL=backend)
    env.pop("PYOPENGL_PLATFORM", None)
    try:
        result = subprocess.run(
            [sys.executable, "-c", _PROBE_SCRIPT, backend],
            env=env,
            capture_output=True,
            timeout=120,
            check=False,
        )
    except (OSError, subprocess.TimeoutExpired):
        return False
    if result.returncode != 0:
        logger.debug("MUJOCO_GL=%s does not work: %s", backend, result.stderr.decode()[-400:])
    return result.returncode == 0


def _bind_gl(backend: str) -> None:
    """Make an already imported ``mujoco`` create its GL contexts with ``backend``.

    MuJoCo binds ``GLContext`` when it is first imported; if that happened before
    ``MUJOCO_GL`` was set (``import wbcf`` imports mujoco), rebind it. This works as long as no
    GL context exists yet and PyOpenGL is not loaded for another platform.
    """
    modules = [
        sys.modules[name]
        for name in ("mujoco.rendering.classic.gl_context", "mujoco.gl_context")
        if name in sys.modules
    ]
    if not modules or getattr(modules[0], "_MUJOCO_GL", backend) == backend:
        return
    if backend not in _OFFSCREEN_BACKENDS:
        return  # glfw, glx, ...: nothing to rebind offscreen
    try:
        context_class = importlib.import_module(f"mujoco.{backend}").GLContext
    except ImportError as error:
        raise ConfigurationError(
            f"cannot switch MuJoCo to MUJOCO_GL={backend!r} after it was imported ({error}); "
            f"set MUJOCO_GL={backend} in the environment before starting Python"
        ) from error
    import mujoco

    for module in (*modules, mujoco):
        module.GLContext = context_class  # type: ignore[attr-defined]


def ensure_offscreen_gl() -> str:
    """Pick an offscreen OpenGL backend for MuJoCo and return its name.

    If ``MUJOCO_GL`` is set, it is respected. Otherwise EGL is tried, then OSMesa (software),
    each in a short-lived subprocess, and the first that renders is written to
    ``os.environ["MUJOCO_GL"]``. The choice must be made before the first GL context is
    created (the first :class:`mujoco.Renderer`): MuJoCo reads ``MUJOCO_GL`` when imported, and
    if it was imported earlier this function rebinds its context class. The result is cached
    for the process.

    Debian 12 packages: EGL needs ``libegl1 libegl-mesa0 libopengl0 libgl1 libgl1-mesa-dri``;
    OSMesa needs ``libosmesa6``.

    Returns:
        The backend in use ("egl", "osmesa", or whatever ``MUJOCO_GL`` was set to).

    Raises:
        ConfigurationError: no backend works, or mujoco cannot be switched to it any more.
    """
    global _chosen_gl
    if _chosen_gl is not None:
        return _chosen_gl
    backend = os.environ.get("MUJOCO_GL", "").strip().lower()
    if not backend:
        for candidate in _OFFSCREEN_BACKENDS:
            if _probe_gl(candidate):
                backend = candidate
                break
        else:
            needed = "; ".join(f"{k}: apt-get install {v}" for k, v in _GL_PACKAGES.items())
            raise ConfigurationError(
                f"no offscreen OpenGL backend works for MuJoCo (tried MUJOCO_GL="
                f"{' and '.join(_OFFSCREEN_BACKENDS)}); install the libraries ({needed})"
            )
        os.environ["MUJOCO_GL"] = backend
        logger.info("offscreen rendering with MUJOCO_GL=%s", backend)
    _bind_gl(backend)
    _chosen_gl = backend
    return backend


def has_display() -> bool:
    """Whether a graphical display is available ($DISPLAY or $WAYLAND_DISPLAY set)."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


__all__ = ["ensure_offscreen_gl", "has_display"]
