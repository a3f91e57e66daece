"""Backends by name, as the command line names them (``--backend sim|franky|panda-py``)."""

from __future__ import annotations

from typing import Any

from vistiff.backends.base import Backend
from vistiff.errors import InvalidArgumentError

#: The names ``--backend`` accepts.
BACKENDS = ("sim", "franky", "panda-py")


def make_backend(name: str, host: str | None = None, **options: Any) -> Backend:
    """A backend, not yet connected.

    Parameters
    ----------
    name : {"sim", "franky", "panda-py"}
    host : str, optional
        The robot's (or its simulator's) address; needed by the real-robot backends.
    **options
        Passed to the backend (``task=...`` for "sim").

    Raises
    ------
    InvalidArgumentError
        An unknown name (the message lists the valid ones), or no ``host`` for a robot.
    ImportError
        A robot backend whose optional extra is not installed (the message names it).
    """
    if name == "sim":
        from vistiff.backends.sim import SimBackend

        return SimBackend(**options)
    if name not in BACKENDS:
        raise InvalidArgumentError(f"backend must be one of {list(BACKENDS)}, got {name!r}")
    if not host:
        raise InvalidArgumentError(f"backend {name!r} needs --host, the robot's address")
    if name == "franky":
        from vistiff.backends.franky import FrankyBackend

        return FrankyBackend(host, **options)
    from vistiff.backends.pandapy import PandaPyBackend

    return PandaPyBackend(host, **options)
