"""A success-table row built from finished run folders, rather than transcribed.

``vistiff runs success-table RECORDS --add RUN [--add RUN …] --recipe NAME --arm LABEL
--role ROLE --pass LABEL`` checks that every run's ``config.json`` is the recipe's (one task, one
seed each), evaluates each final policy on the 50 fresh seeds (50000–50049, as ``vistiff
eval RUN --episodes 50 --seed 50000 --json``; ``RUN-eval50.json`` beside the folder is
reused where it exists) and writes the row into RECORDS, replacing the row of the same
task and arm (with ``--extend``, adding the runs' seeds to that row's instead, so a
seed trained in a later session joins the ones before it). Each seed's figures come
from that evaluation, its ``eval.csv`` (the first in-training evaluation at or above
90 %) and its ``train.csv`` (steps and seconds trained).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from vistiff.analysis.runs import (
    eval50_path,
    final_evaluation,
    finished_config,
    last_row,
    read_eval_csv,
)
from vistiff.errors import InvalidArgumentError

ROLES = ("main", "variant", "ablation", "maple", "paper")


def _first90(run: Path) -> tuple[float | None, float | None]:
    log = read_eval_csv(run)
    hit = np.flatnonzero(np.asarray(log["success_rate"]) >= 0.9)
    if not hit.size:
        return None, None
    return float(log["atomic_steps"][hit[0]]), float(log["wall_s"][hit[0]])


def seed_record(run: Path) -> dict:
    """One training seed's entry of a row: its 50-seed evaluation, its first
    in-training evaluation ≥ 90 % and how long it trained."""
    final = final_evaluation(run)
    config = json.loads((run / "config.json").read_text())
    steps90, s90 = _first90(run)
    train = last_row(run / "train.csv")
    return {"seed": int(config["seed"]), "success": final["success_rate"],
            "success_any_step": final["success_rate_any_step"], "best_policy": None,
            "mean_force_N": final["mean_force"], "peak_force_N": final["peak_force"],
            "peak_object_force_N": final["peak_object_force"],
            "energy_J": final["controller_energy"], "first90_steps": steps90,
            "first90_s": s90, "first90_never": steps90 is None,
            "trained_steps": train.get("atomic_steps"), "trained_s": train.get("wall_s"),
            "run": run.name, "source": f"{eval50_path(run).name} (`vistiff eval RUN "
            "--episodes 50 --seed 50000 --json`), eval.csv, train.csv"}


def _checked(runs: Sequence[Path], recipe: str) -> list[dict]:
    """Each run's ``config.json``, refused unless it is finished and ``recipe``'s, one
    task over all and one seed each."""
    configs = [finished_config(run, recipe, f"--add {run}") for run in runs]
    if len({c["task"] for c in configs}) != 1 or len({c["seed"] for c in configs}) != len(runs):
        raise InvalidArgumentError(f"--add {[str(r) for r in runs]}: give runs of one task "
                                   "with one seed each")
    return configs


def build_row(runs: Sequence[Path], recipe: str, arm: str, role: str, pass_: str,
              learner: str = "") -> dict:
    """The success-table row of ``runs`` (run folders trained with ``recipe``);
    ``learner`` is what they add to the task's recipe (the table's pairing key)."""
    if role not in ROLES:
        raise InvalidArgumentError(f"--role {role!r}: one of {', '.join(ROLES)}")
    if not runs:
        raise InvalidArgumentError("--add: give at least one run folder")
    configs = _checked([Path(r) for r in runs], recipe)
    first = configs[0]
    cores = 1 + int(first["workers"])
    seeds = sorted((seed_record(Path(r)) for r in runs), key=lambda s: s["seed"])
    return {"task": first["task"], "arm": arm, "method": first["method"], "role": role,
            "pass": pass_, "budget": f"{first['max_wall_s'] / 60:.0f} min, {cores} core"
            + ("s" if cores > 1 else ""), "seeds": seeds, "recipe": recipe,
            "command": f"vistiff train {first['task']} --out RUN --recipe {recipe} --seed S",
            "command_source": "the row's own runs (`vistiff runs success-table --add`)",
            **({"learner": learner} if learner else {})}


def put_row(rows: list[dict], row: dict) -> list[dict]:
    """``rows`` with ``row`` in place of the one of the same task and arm, else after the
    task's last row."""
    same = [i for i, r in enumerate(rows) if (r["task"], r["arm"]) == (row["task"], row["arm"])]
    if same:
        return [row if i == same[0] else r for i, r in enumerate(rows)]
    last = max((i for i, r in enumerate(rows) if r["task"] == row["task"]), default=len(rows) - 1)
    return [*rows[:last + 1], row, *rows[last + 1:]]


def check_extend(rows: list[dict], task: str, arm: str, recipe: str,
                 seeds: Sequence[int]) -> dict:
    """The row of ``rows`` that ``seeds`` of ``recipe`` on ``task`` would extend under
    ``arm``.

    Refused unless that row exists, was built from the same recipe, and has none of
    the new seeds, so that a row never mixes recipes or counts a seed twice.
    """
    old = next((r for r in rows if (r["task"], r["arm"]) == (task, arm)), None)
    if old is None:
        raise InvalidArgumentError(f"--extend: no row of task {task!r} and arm {arm!r} "
                                   "to add seeds to; build it without --extend")
    if old.get("recipe") != recipe:
        raise InvalidArgumentError(f"--extend --recipe {recipe!r}: the row of {task!r}, "
                                   f"{arm!r} is recipe {old.get('recipe')!r}")
    twice = sorted({s["seed"] for s in old["seeds"]} & set(seeds))
    if twice:
        raise InvalidArgumentError(f"--extend: the row of {task!r}, {arm!r} already has "
                                   f"seed(s) {twice}; leave --extend out to replace it")
    return old


def precheck_extend(rows: list[dict], runs: Sequence[Path], recipe: str, arm: str) -> None:
    """:func:`check_extend` from the run folders' configurations alone, before any of
    them is evaluated."""
    configs = _checked([Path(r) for r in runs], recipe)
    check_extend(rows, configs[0]["task"], arm, recipe, [int(c["seed"]) for c in configs])


def extend_row(rows: list[dict], row: dict) -> dict:
    """``row`` (new seeds of one recipe) merged into the row of ``rows`` with the same
    task and arm (:func:`check_extend`): its seeds and the new ones, sorted; the new
    row's pass and budget are added to the old row's where they differ."""
    old = check_extend(rows, row["task"], row["arm"], row["recipe"],
                       [s["seed"] for s in row["seeds"]])
    merged = {**old, "seeds": sorted([*old["seeds"], *row["seeds"]], key=lambda s: s["seed"])}
    for field in ("pass", "budget"):
        if row[field] not in str(old[field]).split("; "):
            merged[field] = f"{old[field]}; {row[field]}"
    return merged
