"""Helpers for physical tests: a test-friendly task and the library's disturbance tools."""

from __future__ import annotations

import importlib.util
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from types import ModuleType
from typing import TYPE_CHECKING

import vistiff
from vistiff.experiments.stiffness_id import measure_deflection
from vistiff.tasks import Task
from vistiff.tasks.perturb import push_tcp

if TYPE_CHECKING:
    from matplotlib.figure import Figure
    from matplotlib.transforms import Bbox

#: The tiny hybrid-SAC settings every training test uses (a few seconds per run);
#: tests derive their variants from it, e.g. ``{**TINY, "bc_weight": 1.0}``.
TINY = {"hidden": 32, "batch_size": 16, "lr": 1e-3}

#: Controller options for identification tests: no filtering, so the commanded
#: stiffness acts from the first tick.
UNFILTERED = {"stiffness_filter": 1.0, "target_filter": 1.0}


def make_empty(tool: str = "gripper", **controller: object) -> Task:
    """The empty task with ``tool`` and an unfiltered controller plus ``controller`` options."""
    return vistiff.make("empty", seed=0, tool=tool, controller={**UNFILTERED, **controller})


__all__ = ["UNFILTERED", "load_bench", "make_empty", "measure_deflection", "push_tcp"]

#: The bench scripts' folder (no package: its scripts run as files).
BENCH = Path(__file__).resolve().parents[1] / "bench"


def load_bench(name: str) -> ModuleType:
    """Import ``bench/NAME.py`` as the module ``NAME``, for tests that keep a bench
    script runnable."""
    spec = importlib.util.spec_from_file_location(name, BENCH / f"{name}.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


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


def drawn_texts(fig: Figure) -> list[tuple[str, Bbox]]:
    """Every non-empty text that drawing ``fig`` puts on the canvas, with its box in pixels.

    Tick labels, axis labels, titles, legend entries, annotations and free texts are
    all :class:`matplotlib.text.Text` artists; recording them as they draw leaves out the
    ones matplotlib keeps but does not draw (ticks beyond the view limits, hidden texts).
    An annotation's box is its text's, without the arrow.
    """
    from matplotlib.text import Text

    drawn: list[tuple[str, Bbox]] = []
    original = Text.draw

    def draw(self, renderer):
        original(self, renderer)
        if self.get_visible() and self.get_text().strip():
            drawn.append((self.get_text(), Text.get_window_extent(self, renderer)))

    Text.draw = draw
    try:
        fig.draw_without_rendering()
    finally:
        Text.draw = original
    return drawn


def overlapping_labels(fig: Figure, tolerance_px: float = 0.5) -> list[tuple[str, str]]:
    """Pairs of texts of ``fig`` whose boxes overlap by more than ``tolerance_px`` both ways,
    within one axes and across axes (boxes that only touch do not count)."""
    texts = drawn_texts(fig)
    pairs = []
    for i, (a, box_a) in enumerate(texts):
        for b, box_b in texts[i + 1:]:
            width = min(box_a.x1, box_b.x1) - max(box_a.x0, box_b.x0)
            height = min(box_a.y1, box_b.y1) - max(box_a.y0, box_b.y0)
            if width > tolerance_px and height > tolerance_px:
                pairs.append((a, b))
    return pairs


def check_verdicts(m: dict, axes, reference: str = "learned") -> None:
    """Every verdict of an experiment's ``metrics.json`` follows from its per-trial
    outcomes: the advantage is the mean paired difference (recomputed here, oriented by
    the axis), its interval lies within the differences' range, the verdict is what the
    interval and the margin say, and dominance is what the verdicts say."""
    import numpy as np
    import pytest

    by_name = {a.name: a for a in axes}
    assert [a["name"] for a in m["axes"]] == list(by_name)
    ref = m["outcomes"][reference]
    rows = [(f"{d['name']}", m["dominance"][d["name"]]) for d in m["constant_sweep"]]
    rows += [(d["profile"], d) for d in m["paper_baseline"].values()]
    for name, d in rows:
        for n, p in d["axes"].items():
            diff = np.array([c[n] - r[n] for c, r in zip(m["outcomes"][name], ref,
                                                         strict=True)])
            diff = diff if by_name[n].better == "higher" else -diff
            assert p["mean"] == pytest.approx(diff.mean())
            assert diff.min() - 1e-9 <= p["low"] <= p["high"] <= diff.max() + 1e-9
            margin = by_name[n].margin
            expected = ("constant better" if p["low"] > 0 and p["mean"] >= margin else
                        "learned better" if p["high"] < 0 and -p["mean"] >= margin else "tie")
            assert p["verdict"] == expected
        verdicts = [p["verdict"] for p in d["axes"].values()]
        assert d["dominates"] == ("learned better" not in verdicts
                                  and "constant better" in verdicts)
    for name, rows_ in m["outcomes"].items():
        for n in by_name:
            v = np.array([r[n] for r in rows_])
            s = m["profiles"][name][n]
            assert s["mean"] == pytest.approx(v.mean())
            assert v.min() - 1e-9 <= s["low"] <= s["mean"] <= s["high"] <= v.max() + 1e-9


#: Observation layout of lift: TCP (3), gripper width (1), wrench force (3), cube (3), ...
LIFT_CUBE = slice(7, 10)


def check_lift_labels(state: dict) -> None:
    """A lift run's checkpoint ``state``: every call after the demonstrations is labelled,
    at its own state, and each grasp label aims 5 mm below the cube the observation
    shows."""
    import numpy as np

    from vistiff._scaling import unit_to_range
    from vistiff.rl.pamdp import make_env

    buf, labels = state["buffer"], state["labels"]
    kept, size = int(buf["kept"]), int(buf["size"])
    assert int(labels["size"]) == size - kept > 0
    np.testing.assert_array_equal(labels["obs"].numpy(), buf["obs"].numpy()[kept:size])
    env = make_env("lift")
    lib, grasp = env.library, env.names.index("grasp")
    k, params, obs = labels["k"].numpy(), labels["params"].numpy(), labels["obs"].numpy()
    grasps = k == grasp
    assert grasps.mean() > 0.5  # random and early calls rarely hold the cube
    target = unit_to_range(params[grasps, :3], lib.low, lib.high)
    np.testing.assert_allclose(target, obs[grasps][:, LIFT_CUBE] + [0.0, 0.0, -0.005],
                               atol=1e-5)


def free_loopback_hosts(network: str = "127.0.0", first: int = 1,
                        count: int = 39) -> list[str]:
    """Loopback addresses ``network.first`` on, whose libfranka port 1337 is free (a
    franky-sim server binds the first of them)."""
    import socket

    hosts = []
    for last in range(first, first + count):
        host = f"{network}.{last}"
        with socket.socket() as sock:
            try:
                sock.bind((host, 1337))
            except OSError:
                continue
        hosts.append(host)
    return hosts
