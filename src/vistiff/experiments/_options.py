"""The options every taught experiment shares, checked by name before anything runs."""

from __future__ import annotations

from collections.abc import Sequence

from vistiff._checks import positive_int
from vistiff.errors import InvalidArgumentError
from vistiff.experiments._parallel import resolve_workers


def check_options(workers: int | None, teacher: str, teachers: Sequence[str],
                  seed: int) -> int:
    """Refuse a bad ``teacher`` (one of ``teachers``), ``seed`` (an int ≥ 0) or ``workers``
    (see :func:`~vistiff.experiments._parallel.resolve_workers`); the resolved workers."""
    workers = resolve_workers(workers)
    if teacher not in teachers:
        raise InvalidArgumentError(f"teacher must be one of {tuple(teachers)}, got {teacher!r}")
    positive_int("seed", seed, zero=True)
    return workers
