"""Optional packages: import one, or fail naming the vistiff extra that installs it."""

from __future__ import annotations

import importlib
from types import ModuleType

from vistiff.errors import InvalidArgumentError


def require(module: str, package: str, extra: str, purpose: str) -> ModuleType:
    """``module`` imported, or an :class:`InvalidArgumentError` saying that ``purpose``
    needs ``package``: ``pip install "vistiff[extra]"``."""
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise InvalidArgumentError(f"{purpose} needs the optional package {package}: "
                                   f'pip install "vistiff[{extra}]" ({exc})') from exc
