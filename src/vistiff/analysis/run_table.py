"""Markdown tables of training runs: one row per run, then one row per group of runs.

Each run folder gives its training figures (``metrics.json``, or the checkpoint of a run
stopped before writing it, and ``eval.csv``); the evaluation JSON beside it (the run
folder's name plus a suffix, as written by ``vistiff eval RUN --episodes 50 --seed 50000
--json``) gives the fresh-seed figures. The group table gives success at the end of the
episode as mean ± sd over the group's evaluated runs (sd with ddof 1), the means of the
other figures, and the atomic steps and wall-clock to the first in-training evaluation
≥ 90 %, averaged over the runs that reached it. A run without its evaluation JSON is
listed with its training figures only and left out of its group's row. Every number
printed comes from those files.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from vistiff.analysis.runs import first_at_least

RUN_COLUMNS = ("run", "trained", "first eval ≥ 90 %", "fresh seeds: end / any step",
               "mean contact force", "peak object force", "energy")
GROUP_COLUMNS = ("group", "runs", "success, end (mean ± sd)", "per run", "any step",
                 "mean / peak contact force (N)", "peak object force (N)", "energy (J)",
                 "to 90 % (steps, s; runs that got there)")
#: What ``vistiff eval RUN --episodes 50 --seed 50000 --json > RUN-eval50.json`` writes.
EVAL_SUFFIX = "-eval50.json"

#: A first evaluation ≥ 90 %: (atomic steps, wall-clock s), or None for a run that had none.
First = tuple[float, float] | None


def evaluation(run: Path, suffix: str = EVAL_SUFFIX) -> dict | None:
    """The ``vistiff eval --json`` figures saved beside ``run`` (None if there are none)."""
    path = run.with_name(run.name + suffix)
    return json.loads(path.read_text()) if path.exists() else None


def trained(run: Path) -> str:
    """Atomic steps and wall-clock trained: from ``metrics.json``, or for a run stopped
    before writing it, from its checkpoint (what its evaluation loads; needs PyTorch)."""
    if (run / "metrics.json").exists():
        m = json.loads((run / "metrics.json").read_text())
        return f"{m['atomic_steps']:,} steps, {m['wall_s']:.0f} s"
    from vistiff.rl.train import load_checkpoint

    c = load_checkpoint(run / "checkpoint.pt")["counters"]
    return f"{c['atomic']:,} steps, {c['wall']:.0f} s (stopped)"


def run_row(run: Path, ev: dict | None, first: First) -> list[str]:
    """The cells of one run's row of the run table."""
    cells = [run.name, trained(run),
             "never" if first is None else f"{first[0]:,.0f} steps, {first[1]:.0f} s"]
    if ev is None:
        return cells + ["(not evaluated)", "", "", ""]
    return cells + [f"{100 * ev['success_rate']:.0f} % / {100 * ev['success_rate_any_step']:.0f} %",
                    f"{ev['mean_force']:.2f} N", f"{ev['peak_object_force']:.0f} N",
                    f"{ev['controller_energy']:.0f} J"]


def _to_90(evals: Sequence[dict | None], firsts: Sequence[First]) -> str:
    """Mean steps and seconds to 90 % over the evaluated runs that got there."""
    done = sum(e is not None for e in evals)
    reached = [f for f, e in zip(firsts, evals, strict=True) if e is not None and f is not None]
    if not reached:
        return f"never (0 of {done})"
    return (f"{np.mean([f[0] for f in reached]):,.0f}, {np.mean([f[1] for f in reached]):.0f}"
            f" ({len(reached)} of {done})")


def group_row(name: str, evals: Sequence[dict | None], firsts: Sequence[First]) -> list[str]:
    """The cells of one group's row: statistics over its evaluated runs."""
    done = [e for e in evals if e is not None]
    if not done:
        return [name, "0"] + [""] * (len(GROUP_COLUMNS) - 2)
    s = 100 * np.array([e["success_rate"] for e in done])
    sd = s.std(ddof=1) if len(s) > 1 else 0.0
    mean = {k: np.mean([e[k] for e in done]) for k in
            ("success_rate_any_step", "mean_force", "peak_force", "peak_object_force",
             "controller_energy")}
    return [name, str(len(done)), f"{s.mean():.0f} ± {sd:.0f} %",
            ", ".join(f"{v:.0f}" for v in s), f"{100 * mean['success_rate_any_step']:.0f} %",
            f"{mean['mean_force']:.1f} / {mean['peak_force']:.0f}",
            f"{mean['peak_object_force']:.0f}", f"{mean['controller_energy']:.0f}",
            _to_90(evals, firsts)]


def markdown(columns: Sequence[str], rows: Sequence[Sequence[str]]) -> str:
    """A Markdown table."""
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])


def render(groups: Sequence[tuple[str, Sequence[Path]]], suffix: str = EVAL_SUFFIX) -> str:
    """The run table, a blank line, then the group table.

    Parameters
    ----------
    groups : sequence of (label, run folders)
        Each group's runs (:func:`vistiff.analysis.runs.collect_groups`).
    suffix : str
        The evaluation JSON of ``RUN`` is ``RUN`` + ``suffix``.
    """
    run_rows, group_rows = [], []
    for name, runs in groups:
        evals = [evaluation(r, suffix) for r in runs]
        firsts = [first_at_least(r) for r in runs]
        run_rows += [run_row(*row) for row in zip(runs, evals, firsts, strict=True)]
        group_rows.append(group_row(name, evals, firsts))
    return markdown(RUN_COLUMNS, run_rows) + "\n\n" + markdown(GROUP_COLUMNS, group_rows)
