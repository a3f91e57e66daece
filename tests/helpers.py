"""Helpers for physical tests: a test-friendly task and the library's disturbance tools."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import vistiff
from vistiff.experiments.stiffness_id import measure_deflection
from vistiff.tasks import Task
from vistiff.tasks.perturb import push_tcp

#: Controller options for identification tests: no filtering, so the commanded
#: stiffness acts from the first tick.
UNFILTERED = {"stiffness_filter": 1.0, "target_filter": 1.0}


def make_empty(tool: str = "gripper", **controller: object) -> Task:
    """The empty task with ``tool`` and an unfiltered controller plus ``controller`` options."""
    return vistiff.make("empty", seed=0, tool=tool, controller={**UNFILTERED, **controller})


__all__ = ["UNFILTERED", "make_empty", "measure_deflection", "push_tcp"]


@contextmanager
def capture_figures() -> Iterator[dict]:
    """Record every matplotlib figure saved inside the block, by file name, artists intact,
    so a test can check what a figure plots instead of the size of its PNG."""
    from matplotlib.figure import Figure

    saved: dict = {}
    original = Figure.savefig

    def savefig(self, fname, *args, **kwargs):
        saved[Path(fname).name] = self
        return original(self, fname, *args, **kwargs)

    Figure.savefig = savefig
    try:
        yield saved
    finally:
        Figure.savefig = original
