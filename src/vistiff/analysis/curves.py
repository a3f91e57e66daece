"""Learning curves of groups of training runs, with a band over each group's seeds.

For every group: the mean of its runs' deterministic in-training evaluations
(``eval.csv``), with the min–max band over the runs, against atomic steps (left) and
wall-clock (right), and each run's training success (the 30-episode running mean of
``train.csv``, demonstrations left out) as a thin line. Each run is cut at the shortest
run of its group, so that the band always spans every seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from vistiff.analysis.runs import read_eval_csv, read_train_csv
from vistiff.errors import InvalidArgumentError

#: Training episodes per point of the thin training-success lines.
WINDOW = 30
#: Points of each group's band.
GRID = 60
#: The x axes a band can use: ``eval.csv`` / ``train.csv`` column → divisor for the plot.
X_AXES = {"atomic_steps": 1e3, "wall_s": 60.0}


@dataclass(frozen=True)
class Band:
    """One group's evaluation curves on a common grid.

    Attributes
    ----------
    x : (GRID,) array
        From 0 to the shortest run's last evaluation, in the x column's unit (atomic
        steps or s).
    mean, low, high : (GRID,) arrays
        Mean, minimum and maximum over the runs of the success rate (%), each run
        interpolated linearly between its evaluations.
    runs : int
        How many runs the band is over.
    """

    x: np.ndarray
    mean: np.ndarray
    low: np.ndarray
    high: np.ndarray
    runs: int


def band(runs: Sequence[Path], x_name: str = "atomic_steps") -> Band:
    """The evaluation band of ``runs`` against ``x_name`` (a key of :data:`X_AXES`)."""
    if x_name not in X_AXES:
        raise InvalidArgumentError(f"x_name must be one of {sorted(X_AXES)}, got {x_name!r}")
    if not runs:
        raise InvalidArgumentError("runs must name at least one run folder, got none")
    logs = [read_eval_csv(r) for r in runs]
    grid = np.linspace(0.0, min(log[x_name].max() for log in logs), GRID)
    ys = 100 * np.array([np.interp(grid, log[x_name], log["success_rate"]) for log in logs])
    return Band(grid, ys.mean(0), ys.min(0), ys.max(0), len(runs))


def training_success(run: Path, x_name: str = "atomic_steps", window: int = WINDOW
                     ) -> tuple[np.ndarray, np.ndarray]:
    """The running mean of training success (%) over ``window`` episodes, demonstrations
    left out: x at each window's last episode (in ``x_name``'s unit) and the mean, both
    (episodes − window + 1,); empty for a run with fewer episodes."""
    log = read_train_csv(run, demos=False)
    x, s = log[x_name], log["success"]
    if len(s) < window:
        return np.empty(0), np.empty(0)
    return x[window - 1:], 100 * np.convolve(s, np.ones(window) / window, mode="valid")


def _draw(ax, runs: Sequence[Path], x_name: str, label: str, color: str) -> None:
    scale, b = X_AXES[x_name], band(runs, x_name)
    ax.plot(b.x / scale, b.mean, color=color, lw=2,
            label=f"{label}: deterministic, mean of {b.runs}")
    ax.fill_between(b.x / scale, b.low, b.high, color=color, alpha=0.15)
    for r in runs:
        x, k = training_success(r, x_name)
        keep = x <= b.x[-1]
        ax.plot(x[keep] / scale, k[keep], color=color, lw=0.7, alpha=0.5)


def plot(groups: Sequence[tuple[str, Sequence[Path]]], out: Path, title: str = "") -> Path:
    """Write the figure of ``groups`` (label, run folders) to ``out`` (PNG, 90 dpi)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for i, (name, runs) in enumerate(groups):
        color = colors[i % len(colors)]
        _draw(axes[0], runs, "atomic_steps", name, color)
        _draw(axes[1], runs, "wall_s", name, color)
    axes[0].set(xlabel="atomic steps (thousands)", ylabel="success, %", title=title)
    axes[1].set(xlabel="wall-clock (min)", ylabel="success, %",
                title=f"thin: training success, {WINDOW}-episode mean")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out, dpi=90)
    plt.close(fig)
    return out
