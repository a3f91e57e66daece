"""The task suite at a glance: each task's scripted expert, success and contact forces."""

from __future__ import annotations

from pathlib import Path

import numpy as np

import vistiff
from vistiff._progress import progress as progress_bar
from vistiff.experiments import output
from vistiff.tasks.expert import evaluate


def run(out: Path | str, episodes: int = 3, seed: int = 0, show_progress: bool = True,
        write_summary: bool = True) -> dict:
    """Run every task's expert for ``episodes`` seeds; write ``suite.png`` (and summary).

    Returns
    -------
    dict
        ``{task: {"success_rate", "peak_force_N", "mean_force_N", "time_to_success_s"}}``
        plus ``"report"`` (Markdown).
    """
    out = output.prepare(out)
    tasks = [n for n in vistiff.tasks.names() if n != "empty"]
    results: dict = {}
    with progress_bar(show_progress) as progress:
        bar = progress.add_task("scripted experts", total=len(tasks) * episodes)
        for name in tasks:
            r = evaluate(name, episodes, seed, on_episode=lambda i, m: progress.advance(bar))
            m = r["metrics"]
            results[name] = {"success_rate": r["success_rate"], "peak_force_N": m["peak_force"],
                             "mean_force_N": m["mean_force"],
                             "time_to_success_s": m["time_to_success"]}
    _plot(out / "suite.png", results, episodes)
    lines = ["# Task suite: scripted experts", "",
             f"{episodes} randomised episode(s) per task from seed {seed}.", "",
             "| task | success | time to success (s) | peak force (N) | mean force (N) |",
             "|---|---|---|---|---|"]
    for name, r in results.items():
        lines.append(f"| {name} | {100 * r['success_rate']:.0f} % | "
                     f"{r['time_to_success_s']:.2f} | {r['peak_force_N']:.1f} | "
                     f"{r['mean_force_N']:.1f} |")
    lines += ["", "![suite](suite.png)"]
    report = "\n".join(lines)
    if write_summary:
        output.write_metrics(out, results)
        output.write_report(out, report)
    return {**results, "report": report}


def _plot(path: Path, results: dict, episodes: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results)
    x = np.arange(len(names))
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    a.bar(x, [100 * results[n]["success_rate"] for n in names], color="tab:green")
    a.set_ylabel("expert success [%]")
    a.set_ylim(0, 105)
    b.bar(x - 0.2, [results[n]["peak_force_N"] for n in names], 0.4, label="peak")
    b.bar(x + 0.2, [results[n]["mean_force_N"] for n in names], 0.4, label="mean")
    b.set_ylabel("force at the F/T sensor [N]")
    b.legend()
    for ax in (a, b):
        ax.set_xticks(x, names, rotation=30)
        ax.grid(True, axis="y", alpha=0.3)
    fig.suptitle("vistiff task suite: scripted experts through the 1 kHz impedance controller "
                 f"({episodes} episode{'s' if episodes > 1 else ''} per task"
                 f"{', means' if episodes > 1 else ''})")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
