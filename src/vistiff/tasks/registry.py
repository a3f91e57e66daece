"""The task registry behind :func:`vistiff.make`."""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from vistiff.errors import UnknownTaskError

if TYPE_CHECKING:
    from vistiff.tasks.base import Task

_REGISTRY: dict[str, Callable[..., Task]] = {}


def register(name: str) -> Callable[[type[Task]], type[Task]]:
    """Class decorator that registers a :class:`Task` subclass under ``name``."""

    def deco(cls: type[Task]) -> type[Task]:
        if name in _REGISTRY:
            raise ValueError(f"task {name!r} is already registered")
        cls.name = name
        _REGISTRY[name] = cls
        return cls

    return deco


def names() -> list[str]:
    """Names of every registered task, sorted."""
    return sorted(_REGISTRY)


def make(name: str, seed: int | None = None, **options: Any) -> Task:
    """Build the task registered as ``name``.

    Parameters
    ----------
    name : str
        One of :func:`names`.
    seed : int, optional
        Seed of the task's ``numpy.random.Generator`` (randomisation, noise).
    **options
        Passed to the task's constructor (e.g. ``timestep``, ``controller``
        options as a dict).
    """
    try:
        factory = _REGISTRY[name]
    except KeyError:
        raise UnknownTaskError(
            f"unknown task {name!r}; registered tasks: {', '.join(names())}"
        ) from None
    return factory(seed=seed, **options)
