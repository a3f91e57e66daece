"""Trials in parallel: each trial is its own seeded simulation, so forked workers give the
same outcomes as one process."""

from __future__ import annotations

import os
from collections.abc import Callable, Hashable, Mapping
from typing import Any

import numpy as np

from vistiff.errors import InvalidArgumentError


def resolve_workers(workers: int | None) -> int:
    """``workers`` checked (1-64), or by default the cores this process may use, at most 2."""
    if workers is None:
        return max(1, min(2, len(os.sched_getaffinity(0))))
    if isinstance(workers, bool) or not isinstance(workers, (int, np.integer)) \
            or not 1 <= workers <= 64:
        raise InvalidArgumentError(f"workers must be an integer in 1..64, got {workers!r}")
    return int(workers)


def run_jobs(fn: Callable[..., Any], jobs: Mapping[Hashable, tuple], workers: int = 1,
             on_done: Callable[[], None] | None = None) -> dict:
    """``{key: fn(*args)}`` for every ``key: args`` of ``jobs``; ``on_done()`` after each.

    With ``workers`` > 1 the calls run in that many forked processes: they inherit the
    compiled control loop instead of compiling it again.
    """
    results = {}
    if workers <= 1:
        for key, args in jobs.items():
            results[key] = fn(*args)
            if on_done is not None:
                on_done()
        return results
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("fork")) as ex:
        futures = {ex.submit(fn, *args): key for key, args in jobs.items()}
        for f in as_completed(futures):
            results[futures[f]] = f.result()
            if on_done is not None:
                on_done()
    return results
