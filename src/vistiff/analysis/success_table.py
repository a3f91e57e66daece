"""Issue 10's success table, and the paper's claim tested on it, from per-seed records.

    vistiff runs success-table docs/data/success_table.json > table.md

The JSON is a list of rows (one per task and arm), each with ``task``, ``arm``,
``method``, ``role`` ("main", "variant", "ablation" or "maple"), ``pass``, ``budget``
and ``seeds``: one record per training seed with its evaluation on the 50 fresh seeds
(``success``, ``best_policy``, ``mean_force_N``, ``peak_force_N``,
``peak_object_force_N``, ``energy_J``, ``first90_steps``, ``first90_s``; null where the
pass did not record it). The records are transcribed from the passes' run folders and
tables (most folders are gone with their machines). ``main`` marks each task's headline
impedance arm, ``variant`` the other recipes of the method. ``recipe`` names the recipe
file the row's runs trained with (:func:`vistiff.rl.recipes.load_recipe`; where seeds
or legs ran different commands, the first leg's, with a ``recipe_note`` on the others),
or is null with a ``recipe_note`` where the journal gives no command; ``command`` is
that command as the journal gives it, its run folder and seed written RUN and S, and
``command_source`` where; the table prints the recipe beside the arm. Every figure and
every sentence printed is computed from them: "a ± b" is the mean and the sample
standard deviation (ddof 1) over the seeds that have the field; success is in bold where
each of at least 3 seeds meets issue 10's target for the task.

The claim (equal or better success with lower mean contact force) is tested for each
impedance arm against the task's MAPLE row trained with the same learner options
(``learner``: what the arm adds to the task's recipe, such as ``--actor-ema 0.01``),
else against the MAPLE row without any, marked as not like for like: it holds when the
impedance arm's mean success is at least MAPLE's and its mean contact force is below
MAPLE's. The force gap is set against the larger seed-to-seed standard deviation of the
two rows. The closing count is over like-for-like pairs of the method's arms only; the
ablations' sentences follow it, uncounted.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vistiff.errors import InvalidArgumentError

#: Issue 10's success targets per seed, at the end of the episode on 50 fresh seeds.
TARGETS = {"lift": 0.95, "door": 0.95, "push": 0.90, "wipe": 0.85}
COLUMNS = ("task", "arm", "recipe", "pass", "seeds", "success, end", "per seed",
           "`best_policy.npz`", "budget", "first ≥ 90 %: steps (k), s",
           "mean contact force (N)", "peak contact force (N)", "peak object force (N)",
           "energy (J)")


def values(row: dict, key: str) -> list[float]:
    """The seeds' figures for ``key``, skipping the seeds without one."""
    return [s[key] for s in row["seeds"] if s.get(key) is not None]


def mean_sd(xs: list[float], scale: float = 1.0, digits: int = 0, unit: str = "") -> str:
    """"m ± sd" over ``xs`` times ``scale`` (sd with ddof 1), "m" for one, "" for none."""
    if not xs:
        return ""
    a = np.asarray(xs, dtype=float) * scale
    if len(a) == 1:
        return f"{a[0]:.{digits}f}{unit}"
    return f"{a.mean():.{digits}f} ± {a.std(ddof=1):.{digits}f}{unit}"


def _span(xs: list[float], scale: float = 1.0) -> str:
    lo, hi = f"{min(xs) * scale:.0f}", f"{max(xs) * scale:.0f}"
    return lo if lo == hi else f"{lo}–{hi}"


def _first90(row: dict) -> str:
    """Steps (thousands) and seconds to the first in-training evaluation ≥ 90 %, as
    ranges over the seeds that give them."""
    got = values(row, "first90_s")
    if not got:
        return "never" if any(s.get("first90_never") for s in row["seeds"]) else ""
    steps = values(row, "first90_steps")
    text = (f"{_span(steps, 1e-3)}, " if steps else "") + _span(got)
    return text + ("" if len(got) == len(row["seeds"]) else f" ({len(got)} of "
                   f"{len(row['seeds'])})")


def _partial(row: dict, key: str) -> str:
    """mean ± sd of ``key``, saying over how many seeds where not all have it."""
    got = values(row, key)
    text = mean_sd(got)
    return text if len(got) in (0, len(row["seeds"])) else f"{text} ({len(got)} of " \
        f"{len(row['seeds'])})"


def recipe_cell(row: dict) -> str:
    """The row's recipe file, "none found" where its record says the journal gives none,
    blank where the record has no ``recipe`` key."""
    if "recipe" not in row:
        return ""
    return "none found" if row["recipe"] is None else f"`{row['recipe']}`"


def table_row(row: dict) -> str:
    """One markdown row of the success table."""
    success = values(row, "success")
    best = values(row, "best_policy")
    cells = (row["task"], row["arm"], recipe_cell(row), row["pass"],
             str(len(row["seeds"])),
             f"**{mean_sd(success, 100, unit=' %')}**"
             if len(success) >= 3 and min(success) >= TARGETS[row["task"]]
             else mean_sd(success, 100, unit=" %"),
             ", ".join(f"{100 * x:.0f}" for x in success),
             mean_sd(best, 100, unit=" %"), row["budget"], _first90(row),
             mean_sd(values(row, "mean_force_N"), digits=2),
             _partial(row, "peak_force_N"),
             _partial(row, "peak_object_force_N"), _partial(row, "energy_J"))
    return "| " + " | ".join(cells) + " |"


def _seeds(row: dict) -> str:
    n = len(row["seeds"])
    return f"{n} seed" + ("" if n == 1 else "s")


def _spread(imp: dict, maple: dict, gap: float) -> str:
    """The force gap set against the larger seed-to-seed sd of the two rows, so that a
    verdict decided by less than the seeds' own scatter reads as such."""
    forces = (values(r, "mean_force_N") for r in (imp, maple))
    sds = [float(np.std(v, ddof=1)) for v in forces if len(v) >= 2]
    if not sds:
        return ""
    where = "inside" if abs(gap) < max(sds) else "outside"
    return f"; a gap of {gap:+.2f} N, {where} the seeds' sd of {max(sds):.2f} N"


def claim(imp: dict, maple: dict) -> tuple[str, bool]:
    """The paper's claim for one impedance arm against MAPLE: a sentence, and whether
    it holds."""
    # rounded so that equal rates from different seed lists compare equal
    s_i, s_m = (round(float(np.mean(values(r, "success"))), 9) for r in (imp, maple))
    f_i, f_m = (float(np.mean(values(r, "mean_force_N"))) for r in (imp, maple))
    success = ("higher" if s_i > s_m else "equal" if s_i == s_m else "lower")
    force = ("lower" if f_i < f_m else "not lower") + _spread(imp, maple, f_i - f_m)
    holds = s_i >= s_m and f_i < f_m
    extras = imp.get("learner", "")
    fair = extras == maple.get("learner", "")
    return (f"- {imp['task']}, {imp['arm']} ({_seeds(imp)}) against "
            f"{maple['arm']} ({_seeds(maple)}): success {100 * s_i:.1f} % against "
            f"{100 * s_m:.1f} % ({success}), mean contact force {f_i:.2f} N against "
            f"{f_m:.2f} N ({force}): the claim {'holds' if holds else 'does not hold'}"
            + ("." if fair else f"; not like for like, MAPLE ran without `{extras}`.")), holds


def _maple_for(imp: dict, rows: list[dict]) -> dict | None:
    """The task's MAPLE row with the impedance arm's learner options, else the one
    without any."""
    maple = [r for r in rows if r["task"] == imp["task"] and r["role"] == "maple"]
    for want in (imp.get("learner", ""), ""):
        match = [r for r in maple if r.get("learner", "") == want]
        if match:
            return match[0]
    return None


def _claims(rows: list[dict]) -> tuple[list[str], dict[str, list[bool]]]:
    """The claim's sentence for each arm of the method that has a MAPLE row, and per
    task whether it holds for each like-for-like pair (tasks in the rows' order)."""
    sentences: list[str] = []
    fair: dict[str, list[bool]] = {}
    for imp in (r for r in rows if r["role"] in ("main", "variant")):
        maple = _maple_for(imp, rows)
        if maple is None:
            continue
        sentence, holds = claim(imp, maple)
        sentences.append(sentence)
        if imp.get("learner", "") == maple.get("learner", ""):
            fair.setdefault(imp["task"], []).append(holds)
    return sentences, fair


def verdict(rows: list[dict]) -> str:
    """The closing count: "Like for like, it holds on N of M tasks (...)."."""
    fair = _claims(rows)[1]
    tasks_held = [t for t, h in fair.items() if any(h)]
    return (f"Like for like, it holds on {len(tasks_held)} of {len(fair)} tasks"
            + (f" ({', '.join(tasks_held)})." if tasks_held else "."))


def render(rows: list[dict]) -> str:
    """The table, then the claim per task and impedance arm."""
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += [table_row(r) for r in rows]
    lines += ["", "The paper's claim, equal or better success with lower mean contact force,"
              " per impedance arm against MAPLE's best constant stiffness:", ""]
    lines += _claims(rows)[0]
    lines += ["", verdict(rows)]
    ablations = [claim(r, m)[0] for r in rows if r["role"] == "ablation"
                 and (m := _maple_for(r, rows)) is not None]
    if ablations:
        lines += ["", "The ablations against the same MAPLE rows (the method without one of "
                  "its parts; not counted above):", "", *ablations]
    return "\n".join(lines)


def read_records(path: Path) -> list[dict]:
    """The per-seed records (``docs/data/success_table.json``): a list of rows."""
    rows = json.loads(path.read_text())
    if not isinstance(rows, list):
        raise InvalidArgumentError(f"records {path} must hold a list of rows, got a "
                                   f"{type(rows).__name__}")
    return rows
