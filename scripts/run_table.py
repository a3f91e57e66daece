"""Markdown tables of training runs: one row per run, then one row per group of runs.

    vistiff eval RUN --episodes 50 --seed 50000 --json > RUN-eval50.json
    python scripts/run_table.py --group impedance RUN RUN RUN --group maple-K200 RUN ...

Each run folder gives its training figures (``metrics.json``, or the checkpoint of a run
stopped before writing it, and ``eval.csv``); the
evaluation JSON beside it (``RUN`` + suffix, as written by ``vistiff eval --json``)
gives the fresh-seed figures. The group table gives success at the end of the episode
as mean ± sd over the group's evaluated runs (sd with ddof 1), the means of the other
figures, and the atomic steps and wall-clock to the first in-training evaluation
≥ 90 %, averaged over the runs that reached it. A run without its evaluation JSON is
listed with its training figures only and left out of its group's row. Every number
printed comes from those files.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from vistiff.experiments.hrl import to_90

RUN_COLUMNS = ("run", "trained", "first eval ≥ 90 %", "fresh seeds: end / any step",
               "mean contact force", "peak object force", "energy")
GROUP_COLUMNS = ("group", "runs", "success, end (mean ± sd)", "per run", "any step",
                 "mean / peak contact force (N)", "peak object force (N)", "energy (J)",
                 "to 90 % (steps, s; runs that got there)")


def _first_at_least(run: Path) -> tuple[float, float] | None:
    steps, wall = to_90(run)
    return None if np.isnan(steps) else (steps, wall)


def _evaluation(run: Path, suffix: str) -> dict | None:
    path = run.with_name(run.name + suffix)
    return json.loads(path.read_text()) if path.exists() else None


def _trained(run: Path) -> str:
    """Atomic steps and wall-clock trained: from ``metrics.json``, or for a run stopped
    before writing it, from its checkpoint (what its evaluation loads)."""
    if (run / "metrics.json").exists():
        m = json.loads((run / "metrics.json").read_text())
        return f"{m['atomic_steps']:,} steps, {m['wall_s']:.0f} s"
    from vistiff.rl.train import load_checkpoint

    c = load_checkpoint(run / "checkpoint.pt")["counters"]
    return f"{c['atomic']:,} steps, {c['wall']:.0f} s (stopped)"


def _run_row(run: Path, ev: dict | None, first: tuple[float, float] | None) -> list[str]:
    cells = [run.name, _trained(run),
             "never" if first is None else f"{first[0]:,.0f} steps, {first[1]:.0f} s"]
    if ev is None:
        return cells + ["(not evaluated)", "", "", ""]
    return cells + [f"{100 * ev['success_rate']:.0f} % / {100 * ev['success_rate_any_step']:.0f} %",
                    f"{ev['mean_force']:.2f} N", f"{ev['peak_object_force']:.0f} N",
                    f"{ev['controller_energy']:.0f} J"]


def _group_row(name: str, evals: list[dict | None],
               firsts: list[tuple[float, float] | None]) -> list[str]:
    done = [e for e in evals if e is not None]
    if not done:
        return [name, "0"] + [""] * (len(GROUP_COLUMNS) - 2)
    s = 100 * np.array([e["success_rate"] for e in done])
    sd = s.std(ddof=1) if len(s) > 1 else 0.0
    mean = {k: np.mean([e[k] for e in done]) for k in
            ("success_rate_any_step", "mean_force", "peak_force", "peak_object_force",
             "controller_energy")}
    reached = [f for f, e in zip(firsts, evals, strict=True) if e is not None and f is not None]
    to90 = (f"{np.mean([f[0] for f in reached]):,.0f}, {np.mean([f[1] for f in reached]):.0f}"
            f" ({len(reached)} of {len(done)})" if reached else f"never (0 of {len(done)})")
    return [name, str(len(done)), f"{s.mean():.0f} ± {sd:.0f} %",
            ", ".join(f"{v:.0f}" for v in s), f"{100 * mean['success_rate_any_step']:.0f} %",
            f"{mean['mean_force']:.1f} / {mean['peak_force']:.0f}",
            f"{mean['peak_object_force']:.0f}", f"{mean['controller_energy']:.0f}", to90]


def _table(columns: tuple[str, ...], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="*", type=Path, help="Runs outside any group.")
    ap.add_argument("--group", nargs="+", action="append", default=[],
                    metavar=("NAME", "RUN"), help="A label, then its run folders.")
    ap.add_argument("--eval-suffix", default="-eval50.json",
                    help="The evaluation JSON is the run folder's name plus this.")
    args = ap.parse_args()
    groups = [(name, [Path(r) for r in runs]) for name, *runs in args.group]
    if args.runs:
        groups.insert(0, ("runs", args.runs))
    run_rows, group_rows = [], []
    for name, runs in groups:
        evals = [_evaluation(r, args.eval_suffix) for r in runs]
        firsts = [_first_at_least(r) for r in runs]
        run_rows += [_run_row(*row) for row in zip(runs, evals, firsts, strict=True)]
        group_rows.append(_group_row(name, evals, firsts))
    print(_table(RUN_COLUMNS, run_rows) + "\n\n" + _table(GROUP_COLUMNS, group_rows))


if __name__ == "__main__":
    main()
