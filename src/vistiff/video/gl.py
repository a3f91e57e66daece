"""An offscreen OpenGL context for MuJoCo: EGL, else OSMesa, chosen before OpenGL loads.

PyOpenGL binds its platform once per process, when it is first imported, so the
choice is made up front: ``MUJOCO_GL`` (``egl`` or ``osmesa``) if the user set it,
else EGL when ``libEGL`` is found, else OSMesa when ``libOSMesa`` is found.
"""

from __future__ import annotations

import ctypes.util
import importlib
import os
import warnings
from typing import Any

from vistiff.errors import RenderError

#: What to install when no offscreen platform works (Debian/Ubuntu package names).
_HELP = ("offscreen rendering needs EGL (apt-get install libegl1; a GPU driver or Mesa's "
         "software EGL) or OSMesa (apt-get install libosmesa6, then MUJOCO_GL=osmesa)")


def platform() -> str:
    """The offscreen platform to use: ``"egl"`` or ``"osmesa"``.

    Raises
    ------
    RenderError
        When ``MUJOCO_GL`` names something else, or neither library is installed.
    """
    wanted = os.environ.get("MUJOCO_GL", "").strip().lower()
    if wanted in ("egl", "osmesa"):
        return wanted
    if wanted not in ("", "glfw"):
        raise RenderError(f"MUJOCO_GL={wanted!r} cannot render offscreen; use 'egl' or "
                          f"'osmesa' ({_HELP})")
    if ctypes.util.find_library("EGL"):
        return "egl"
    if ctypes.util.find_library("OSMesa"):
        warnings.warn("no libEGL found: rendering with OSMesa (software, slower)",
                      RuntimeWarning, stacklevel=2)
        return "osmesa"
    raise RenderError(f"no libEGL and no libOSMesa found: {_HELP}")


def offscreen_context(width: int, height: int) -> Any:
    """Create and make current a GL context of ``width`` × ``height`` pixels.

    Returns
    -------
    GLContext
        MuJoCo's context object (``mujoco.egl`` or ``mujoco.osmesa``); call ``free()``
        when done.
    """
    name = platform()
    # mujoco.egl / mujoco.osmesa refuse a PYOPENGL_PLATFORM naming the other one.
    os.environ.setdefault("PYOPENGL_PLATFORM", name)
    try:
        module = importlib.import_module(f"mujoco.{name}")
        context = module.GLContext(width, height)
        context.make_current()
    except Exception as exc:  # a missing driver surfaces as many different exceptions
        other = "osmesa" if name == "egl" else "egl"
        raise RenderError(f"could not create an offscreen {name.upper()} context ({exc}); "
                          f"try MUJOCO_GL={other} in a new process; {_HELP}") from exc
    return context
