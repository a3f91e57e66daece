"""MuJoCo's C API as ctypes functions that numba-compiled loops can call directly.

The Python bindings cost a few hundred nanoseconds per call, comparable to a
whole control tick, so the 1 kHz loop in :meth:`vistiff.tasks.Task.step` calls
``mj_step1``/``mj_jacSite``/``mj_step2`` through these pointers instead. The
library is the very ``libmujoco`` the bindings loaded (same file, same
process-wide handle), and pointers are passed as 64-bit integers.

``AVAILABLE`` is False when the library cannot be found or the environment
variable ``VISTIFF_FAST_LOOP=0`` is set; callers then use the bindings.
"""

from __future__ import annotations

import ctypes
import os
from pathlib import Path

import mujoco


def _find_library() -> Path | None:
    folder = Path(mujoco.__file__).parent
    for pattern in ("libmujoco.so*", "libmujoco*.dylib", "mujoco.dll"):
        found = sorted(folder.glob(pattern))
        if found:
            return found[0]
    return None


def _load() -> ctypes.CDLL | None:
    if os.environ.get("VISTIFF_FAST_LOOP", "1") == "0":
        return None
    path = _find_library()
    if path is None:
        return None
    try:
        return ctypes.CDLL(str(path))
    except OSError:
        return None


_lib = _load()
AVAILABLE = _lib is not None and ctypes.sizeof(ctypes.c_void_p) == 8

if AVAILABLE:
    _ptr, _int = ctypes.c_uint64, ctypes.c_int
    mj_step1 = _lib.mj_step1
    mj_step1.argtypes, mj_step1.restype = [_ptr, _ptr], None
    mj_step2 = _lib.mj_step2
    mj_step2.argtypes, mj_step2.restype = [_ptr, _ptr], None
    mj_jacSite = _lib.mj_jacSite
    mj_jacSite.argtypes, mj_jacSite.restype = [_ptr, _ptr, _ptr, _ptr, _int], None
    mj_solveM = _lib.mj_solveM
    mj_solveM.argtypes, mj_solveM.restype = [_ptr, _ptr, _ptr, _ptr, _int], None
    #: The four functions' entry addresses, for loops that take them as arguments (a
    #: loop that calls the ctypes functions above bakes their addresses into its machine
    #: code, so numba cannot cache it on disk).
    ENTRIES = tuple(int(ctypes.cast(f, ctypes.c_void_p).value or 0)
                    for f in (mj_step1, mj_step2, mj_jacSite, mj_solveM))
    #: Entry addresses of ``mju_mat2Quat``, ``mju_axisAngle2Quat``, ``mju_mulQuat`` and
    #: ``mj_objectVelocity``, for the Gymnasium step's compiled action mapping and
    #: observation (:mod:`vistiff.envs._kernel`).
    ENV_ENTRIES = tuple(int(ctypes.cast(getattr(_lib, name), ctypes.c_void_p).value or 0)
                        for name in ("mju_mat2Quat", "mju_axisAngle2Quat", "mju_mulQuat",
                                     "mj_objectVelocity"))


def address(obj: mujoco.MjModel | mujoco.MjData) -> int:
    """The C pointer of an MjModel or MjData, for the compiled loop.

    The bindings expose it only as ``_address`` (dm_control reads it the same way);
    this is the one place vistiff touches it.
    """
    return int(obj._address)
