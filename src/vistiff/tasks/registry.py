"""The task registry behind :func:`vistiff.make`."""

from __future__ import annotations

import inspect
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from vistiff.errors import InvalidArgumentError, UnknownTaskError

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


def task_class(name: str) -> type[Task]:
    """The class registered as ``name``."""
    try:
        return _REGISTRY[name]  # type: ignore[return-value]
    except KeyError:
        raise UnknownTaskError(
            f"unknown task {name!r}; registered tasks: {', '.join(names())}"
        ) from None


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
    factory = task_class(name)
    allowed = _options(factory)
    unknown = sorted(set(options) - allowed)
    if unknown:
        raise InvalidArgumentError(
            f"task {name!r} has no option {', '.join(map(repr, unknown))}; "
            f"its options: {', '.join(sorted(allowed))}"
        )
    return factory(seed=seed, **options)


def _options(cls: type) -> set[str]:
    """Keyword options accepted by a task class and its bases' constructors."""
    names: set[str] = set()
    for klass in cls.__mro__:
        init = klass.__dict__.get("__init__")
        if init is None:
            continue
        for p in inspect.signature(init).parameters.values():
            if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY) and p.name != "self":
                names.add(p.name)
    names.discard("seed")
    return names
