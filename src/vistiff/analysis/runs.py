"""A run folder's logs, read in one place: ``eval.csv``, ``train.csv``, groups of runs.

``vistiff train`` writes in its run folder ``train.csv`` (one row per episode, the
columns of :data:`vistiff.rl.train.TRAIN_COLUMNS`) and ``eval.csv`` (one row per
in-training evaluation of the deterministic policy on 10 seeds from
:data:`vistiff.rl.evaluate.EVAL_SEED`, the columns of
:data:`vistiff.rl.train.EVAL_COLUMNS`), each headed by its column names. The readers take
the names from that header, so reading a run needs no PyTorch.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from vistiff.errors import InvalidArgumentError

#: The 50 fresh seeds a finished run's final policy is evaluated on (the success table's
#: and the reward-only protocol's readout).
FINAL_EPISODES, FINAL_SEED = 50, 50_000

#: A log: column name → its values, one per row (float64; NaN where a row has none).
Log = dict[str, np.ndarray]


def read_log(path: Path, columns: Sequence[str] = ()) -> Log:
    """Read one CSV log of a run.

    Parameters
    ----------
    path : Path
        ``RUN/eval.csv`` or ``RUN/train.csv``.
    columns : sequence of str
        Columns the caller needs; a log without one of them is refused.

    Returns
    -------
    Log
        Every column of the file, as a (rows,) float64 array.

    Raises
    ------
    InvalidArgumentError
        If ``path`` is not a file, has no header, or lacks one of ``columns``.
    """
    if not path.is_file():
        raise InvalidArgumentError(f"no log {path}: a run folder written by `vistiff train` "
                                   "holds eval.csv and train.csv")
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        rows = [[float(v) for v in row] for row in reader if row]
    if not header:
        raise InvalidArgumentError(f"log {path} is empty: it has no header of column names")
    missing = [c for c in columns if c not in header]
    if missing:
        raise InvalidArgumentError(f"log {path} has no column {missing[0]!r}; it has: "
                                   + ", ".join(header))
    table = np.array(rows, dtype=float).reshape(len(rows), len(header))
    return {name: table[:, i] for i, name in enumerate(header)}


def read_eval_csv(run: Path) -> Log:
    """``run/eval.csv``: one row per in-training evaluation (atomic steps, wall-clock in
    s, success rate in [0, 1], ...)."""
    return read_log(run / "eval.csv", ("atomic_steps", "wall_s", "success_rate"))


def read_train_csv(run: Path, demos: bool = True) -> Log:
    """``run/train.csv``: one row per training episode; ``demos=False`` leaves out the
    demonstration episodes (``demo`` = 1; a log without that column has none)."""
    log = read_log(run / "train.csv", ("atomic_steps", "wall_s", "success"))
    if demos or "demo" not in log:
        return log
    keep = log["demo"] != 1.0
    return {name: values[keep] for name, values in log.items()}


def first_at_least(run: Path, level: float = 0.9) -> tuple[float, float] | None:
    """Atomic steps and wall-clock (s) at the run's first in-training evaluation whose
    success rate is at least ``level`` (in [0, 1]); None if none was."""
    log = read_eval_csv(run)
    reached = np.flatnonzero(log["success_rate"] >= level)
    if not reached.size:
        return None
    return float(log["atomic_steps"][reached[0]]), float(log["wall_s"][reached[0]])


def parse_group(spec: str) -> tuple[str, list[Path]]:
    """``"LABEL=RUN,RUN,..."`` → the label and its run folders."""
    label, sep, runs = spec.partition("=")
    paths = [Path(r) for r in runs.split(",") if r]
    if not (sep and label and paths):
        raise InvalidArgumentError(f"--group must be LABEL=RUN[,RUN...], got {spec!r}")
    return label, paths


def collect_groups(runs: Sequence[Path], groups: Sequence[str]) -> list[tuple[str, list[Path]]]:
    """The groups of a command line: ``runs`` outside any group first (as "runs"), then
    each ``--group`` spec (:func:`parse_group`) in order."""
    out = [parse_group(g) for g in groups]
    if runs:
        out.insert(0, ("runs", list(runs)))
    if not out:
        raise InvalidArgumentError("give at least one RUN or --group LABEL=RUN[,RUN...]")
    return out


def finished_config(run: Path, recipe: str, spec: str) -> dict:
    """``run/config.json`` of a finished run (``metrics.json`` written) trained with
    ``recipe``; refused otherwise, the message starting with ``spec`` (the option given).
    """
    from vistiff.rl.recipes import load_recipe

    if not (run / "config.json").is_file():
        raise InvalidArgumentError(f"{spec}: {run} is not a run folder (no config.json of "
                                   "`vistiff train`)")
    if not (run / "metrics.json").is_file():
        raise InvalidArgumentError(f"{spec}: {run} is not a finished run folder: it has not "
                                   "finished (no metrics.json); finish it with `vistiff "
                                   "train TASK --out RUN --resume`")
    config = json.loads((run / "config.json").read_text())
    if not load_recipe(recipe).made(config):
        raise InvalidArgumentError(f"{spec}: its config.json is not recipe {recipe!r}'s "
                                   f"(task {config.get('task')!r}, seed "
                                   f"{config.get('seed')!r})")
    return config


def last_row(path: Path) -> dict[str, float]:
    """The last whole row of a CSV log as column → value ({} for a log without rows): a
    running run may be writing its last line, which is then skipped."""
    lines = path.read_text().splitlines() if path.is_file() else []
    if not lines:
        return {}
    header = lines[0].split(",")
    for line in reversed(lines[1:]):
        cells = line.split(",")
        try:
            if len(cells) == len(header):
                return dict(zip(header, map(float, cells), strict=True))
        except ValueError:
            continue
    return {}


def eval50_path(run: Path) -> Path:
    """Where a run's 50-seed evaluation lives: ``RUN-eval50.json`` beside the folder."""
    return run.parent / f"{run.name}-eval50.json"


def evaluate_final(run: Path) -> dict:
    """Evaluate a finished run's final policy on the protocol's 50 fresh seeds and write
    :func:`eval50_path`; the evaluation (``vistiff eval``'s JSON)."""
    from vistiff.backends.policy import load_policy, policy_env
    from vistiff.rl.evaluate import evaluate

    settings, agent = load_policy(run)
    res = evaluate(policy_env(settings), lambda o: agent.act(o, deterministic=True),
                   FINAL_EPISODES, seed=FINAL_SEED)
    res.pop("episodes", None)
    clean = {k: (None if isinstance(v, float) and not np.isfinite(v) else v)
             for k, v in res.items()}
    eval50_path(run).write_text(json.dumps(clean, indent=2) + "\n")
    return clean


def final_evaluation(run: Path, evaluate: bool = True) -> dict | None:
    """A finished run's evaluation on the 50 fresh seeds: :func:`eval50_path` where it
    exists, else made by :func:`evaluate_final` when ``evaluate`` (else None)."""
    if eval50_path(run).is_file():
        return json.loads(eval50_path(run).read_text())
    return evaluate_final(run) if evaluate else None
