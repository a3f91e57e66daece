"""numba's disk cache for the controller, invalidated when *any* of its source files change.

numba stamps a cached function with its own source file only. The tick inlines the
stages of ``_stages.py`` and ``_linalg.py`` and freezes the offsets of ``_arrays.py``
into its machine code, so editing one of those would leave a stale tick in the cache,
computing with the old law or the old layout. The locators below stamp every compiled
function of this package with all of the package's files (and ``vistiff._layout``),
so that any edit recompiles them. The physics loop of ``vistiff/tasks/_loop.py``, which
inlines the tick, is stamped and cached the same way (with that file and the meter's
``tasks/metrics.py`` among the stamped ones). They wrap numba's own locators, keep their
cache folders, and touch no function outside these.

numba keeps its list of locators private (``CacheImpl._locator_classes``). Where that
list is missing or no longer a list of locator classes, :data:`CACHE` is False and the
package compiles without a disk cache (slower first use, never a stale tick): the
compiled modules pass it as ``njit(cache=CACHE)``.
"""

from __future__ import annotations

import os
import warnings
from pathlib import Path
from typing import Any, TypeGuard

from numba.core import caching

_FOLDER = Path(__file__).resolve().parent
#: The physics loop (``tasks/_loop.py``) inlines the tick and calls the meter of
#: ``tasks/metrics.py``: its cache is stamped, and kept, as this package's.
_LOOP = _FOLDER.parent / "tasks" / "_loop.py"
_DEPENDENCIES = (*sorted(_FOLDER.glob("*.py")), _FOLDER.parent / "_layout.py", _LOOP,
                 _FOLDER.parent / "tasks" / "metrics.py")


def dependency_stamp() -> tuple[tuple[str, float, int], ...]:
    """(name, modification time, size) of every file the compiled controller depends on."""
    return tuple((p.name, os.stat(p).st_mtime, os.stat(p).st_size) for p in _DEPENDENCIES)


def _package_aware(base: type) -> type:
    class Locator(base):
        @classmethod
        def from_function(cls, py_func: Any, py_file: str) -> Any:
            path = Path(py_file).resolve()
            if path.parent != _FOLDER and path != _LOOP:
                return None
            return super().from_function(py_func, py_file)

        def get_source_stamp(self) -> Any:
            return super().get_source_stamp(), dependency_stamp()

    Locator.__name__ = Locator.__qualname__ = f"Control{base.__name__}"
    return Locator


def _known_shape(classes: Any) -> TypeGuard[list[type]]:
    """Whether ``classes`` is numba's locator list as this module knows it: a list of
    classes with ``from_function`` and ``get_source_stamp``."""
    return isinstance(classes, list) and all(
        isinstance(k, type) and callable(getattr(k, "from_function", None))
        and callable(getattr(k, "get_source_stamp", None)) for k in classes)


def install() -> bool:
    """Put a package-aware locator before each of numba's own (idempotent).

    Returns
    -------
    bool
        Whether the package's compiled functions may use the disk cache: False (with a
        ``RuntimeWarning``) when numba's private locator list is missing or has changed
        shape; nothing is changed then.
    """
    classes = getattr(getattr(caching, "CacheImpl", None), "_locator_classes", None)
    if not _known_shape(classes):
        warnings.warn("numba's cache locators are not the list vistiff.control knows: the "
                      "controller compiles without a disk cache", RuntimeWarning, stacklevel=2)
        return False
    if not any(k.__name__.startswith("Control") for k in classes):
        for base in list(classes):
            classes.insert(classes.index(base), _package_aware(base))
    return True


#: Whether the compiled functions of :mod:`vistiff.control` use numba's disk cache: the
#: locators are installed on import, before any of those functions is defined.
CACHE = install()
