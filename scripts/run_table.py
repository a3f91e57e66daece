"""Markdown tables of training runs: one row per run, then mean ± sd over the runs.

    vistiff eval RUN --episodes 50 --seed 50000 --json > RUN-eval50.json
    python scripts/run_table.py RUN RUN RUN [--eval-suffix -eval50.json]

Each run folder gives its training figures (``metrics.json``, ``eval.csv``); the
evaluation JSON beside it (``RUN`` + suffix, as written by ``vistiff eval --json``)
gives the fresh-seed figures. A run without that JSON is listed with its training
figures only, and left out of the mean. Every number printed comes from those files.
"""

from __future__ import annotations

import argparse
import csv
import json
from pathlib import Path

import numpy as np

COLUMNS = ("run", "trained", "first eval ≥ 90 %", "fresh seeds: end / any step",
           "mean contact force", "peak object force", "energy")


def _first_at_least(run: Path, level: float) -> str:
    with open(run / "eval.csv") as f:
        for r in csv.DictReader(f):
            if float(r["success_rate"]) >= level:
                return f"{float(r['atomic_steps']):,.0f} steps, {float(r['wall_s']):.0f} s"
    return "never"


def _row(run: Path, suffix: str) -> tuple[list[str], dict | None]:
    m = json.loads((run / "metrics.json").read_text())
    trained = f"{m['atomic_steps']:,} steps, {m['wall_s']:.0f} s"
    cells = [run.name, trained, _first_at_least(run, 0.9)]
    ev_path = run.with_name(run.name + suffix)
    if not ev_path.exists():
        return cells + ["(not evaluated)", "", "", ""], None
    ev = json.loads(ev_path.read_text())
    cells += [f"{100 * ev['success_rate']:.0f} % / {100 * ev['success_rate_any_step']:.0f} %",
              f"{ev['mean_force']:.2f} N", f"{ev['peak_object_force']:.0f} N",
              f"{ev['controller_energy']:.0f} J"]
    return cells, ev


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--eval-suffix", default="-eval50.json",
                    help="The evaluation JSON is the run folder's name plus this.")
    args = ap.parse_args()
    print("| " + " | ".join(COLUMNS) + " |")
    print("|" + "---|" * len(COLUMNS))
    evals = []
    for run in args.runs:
        cells, ev = _row(run, args.eval_suffix)
        print("| " + " | ".join(cells) + " |")
        if ev is not None:
            evals.append(ev)
    if evals:
        s = 100 * np.array([e["success_rate"] for e in evals])
        print(f"\nSuccess at the end of the episode over {len(evals)} runs: "
              f"{s.mean():.0f} ± {s.std(ddof=1) if len(s) > 1 else 0.0:.0f} % "
              f"(per run: {', '.join(f'{v:.0f}' for v in s)}).")


if __name__ == "__main__":
    main()
