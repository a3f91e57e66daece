"""Learning curves of groups of training runs, with a band over each group's seeds.

    python scripts/plot_runs.py OUT.png --group "lift X" RUN RUN RUN --group "lift W" RUN ...

For every group: the mean of its runs' deterministic evaluations (``eval.csv``), with
the min–max band over the runs, against atomic steps (left) and wall-clock (right), and
each run's training success (30-episode mean of ``train.csv``, demonstrations left out)
as a thin line. Each run is cut at the shortest run of its group, so that the band
always spans every seed.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

WINDOW = 30


def _columns(path: Path, names: tuple[str, ...], skip_demos: bool = False) -> list[np.ndarray]:
    with open(path) as f:
        rows = [r for r in csv.DictReader(f) if not (skip_demos and r.get("demo") == "1.0")]
    return [np.array([float(r[n]) for r in rows]) for n in names]


def _band(ax: plt.Axes, runs: list[Path], x_name: str, scale: float, label: str,
          color: str) -> None:
    curves = [_columns(r / "eval.csv", (x_name, "success_rate")) for r in runs]
    grid = np.linspace(0.0, min(x.max() for x, _ in curves), 60)
    ys = 100 * np.array([np.interp(grid, x, y) for x, y in curves])
    ax.plot(grid / scale, ys.mean(0), color=color, lw=2,
            label=f"{label}: deterministic, mean of {len(runs)}")
    ax.fill_between(grid / scale, ys.min(0), ys.max(0), color=color, alpha=0.15)
    for r in runs:
        x, s = _columns(r / "train.csv", (x_name, "success"), skip_demos=True)
        if len(s) >= WINDOW:
            k = np.convolve(s, np.ones(WINDOW) / WINDOW, mode="valid") * 100
            keep = x[WINDOW - 1:] <= grid[-1]
            ax.plot(x[WINDOW - 1:][keep] / scale, k[keep], color=color, lw=0.7, alpha=0.5)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path)
    ap.add_argument("--group", nargs="+", action="append", required=True,
                    metavar=("NAME", "RUN"), help="A label, then its run folders.")
    ap.add_argument("--title", default="")
    args = ap.parse_args()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for (name, *runs), color in zip(args.group, colors, strict=False):
        paths = [Path(r) for r in runs]
        _band(axes[0], paths, "atomic_steps", 1e3, name, color)
        _band(axes[1], paths, "wall_s", 60.0, name, color)
    axes[0].set(xlabel="atomic steps (thousands)", ylabel="success, %", title=args.title)
    axes[1].set(xlabel="wall-clock (min)", ylabel="success, %",
                title="thin: training success, 30-episode mean")
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(args.out, dpi=90)
    print("wrote", args.out)


if __name__ == "__main__":
    main()
