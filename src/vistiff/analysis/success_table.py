"""Issue 10's success table, and the paper's claim tested on it, from per-seed records.

    vistiff runs success-table docs/data/success_table.json > table.md

The JSON is a list of rows (one per task and arm), each with ``task``, ``arm``,
``method``, ``role`` ("main", "variant", "ablation", "maple" or "paper"), ``pass``, ``budget``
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
else against the MAPLE row without any, marked as not like for like; then again against
the rows of role "paper", MAPLE at the paper's fixed 150 N/m. Both differences
(impedance − MAPLE) get a 95 % percentile-bootstrap interval (:data:`BOOTSTRAP`
resamples, seeded): success over seeds × episodes (seeds resampled, then each seed's
:data:`EPISODES` evaluation episodes, from its success rate), mean contact force over
seeds. A difference is "higher" or "lower" only when its interval excludes 0, else
"within noise"; a row with one seed has no force interval. The claim **holds** when
success is not lower and force is lower, **does not hold** when success is lower or
force higher, and is **within noise** otherwise. The closing count is over like-for-like
pairs of the method's arms only; the ablations' sentences follow it, uncounted.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from vistiff.analysis._markers import between, replace_between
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


EPISODES = 50  # each seed's evaluation: 50 fresh seeds
BOOTSTRAP, LEVEL = 4000, 0.95


def interval(diff: np.ndarray) -> tuple[float, float]:
    """The 95 % percentile interval of resampled values (n,)."""
    lo, hi = np.percentile(diff, [50 * (1 - LEVEL), 50 * (1 + LEVEL)])
    return float(lo), float(hi)


def resampled_success(rates: np.ndarray, rng: np.random.Generator,
                      episodes: int = EPISODES) -> np.ndarray:
    """:data:`BOOTSTRAP` resampled mean success rates (fraction) over seeds × episodes:
    the seeds' ``rates`` (n,) resampled, then each resampled seed's ``episodes``
    evaluation episodes drawn binomially at its rate."""
    pick = rates[rng.integers(0, rates.size, (BOOTSTRAP, rates.size))]
    return (rng.binomial(episodes, pick) / episodes).mean(axis=1)


def success_interval(imp: dict, maple: dict, seed: int = 0) -> tuple[float, float]:
    """95 % interval of the success difference (imp − maple, fraction) over seeds ×
    episodes (:func:`resampled_success`)."""
    rng = np.random.default_rng(seed)
    means = [resampled_success(np.asarray(values(row, "success"), dtype=float), rng)
             for row in (imp, maple)]
    return interval(means[0] - means[1])


def force_interval(imp: dict, maple: dict, seed: int = 0) -> tuple[float, float] | None:
    """95 % interval of the mean-force difference (imp − maple, N) over seeds; None when a
    row has fewer than 2 seeds with a force."""
    rng = np.random.default_rng(seed)
    forces = [np.asarray(values(r, "mean_force_N"), dtype=float) for r in (imp, maple)]
    if min(f.size for f in forces) < 2:
        return None
    means = [f[rng.integers(0, f.size, (BOOTSTRAP, f.size))].mean(axis=1) for f in forces]
    return interval(means[0] - means[1])


def _side(iv: tuple[float, float] | None, up: str, down: str) -> str:
    if iv is None or iv[0] <= 0 <= iv[1]:
        return "within noise"
    return up if iv[0] > 0 else down


def claim(imp: dict, maple: dict) -> tuple[str, bool | None]:
    """The paper's claim for one impedance arm against MAPLE: a sentence, and whether it
    holds (True), does not (False), or is within noise (None)."""
    s_i, s_m = (float(np.mean(values(r, "success"))) for r in (imp, maple))
    f_i, f_m = (float(np.mean(values(r, "mean_force_N"))) for r in (imp, maple))
    s_iv, f_iv = success_interval(imp, maple), force_interval(imp, maple)
    success, force = _side(s_iv, "higher", "lower"), _side(f_iv, "higher", "lower")
    holds = (False if success == "lower" or force == "higher"
             else True if force == "lower" else None)
    f_text = (f"{f_i - f_m:+.2f} [{f_iv[0]:+.2f}, {f_iv[1]:+.2f}] N" if f_iv is not None
              else f"{f_i - f_m:+.2f} N, one seed: no interval")
    word = {True: "holds", False: "does not hold", None: "is within noise"}[holds]
    fair = imp.get("learner", "") == maple.get("learner", "")
    return (f"- {imp['task']}, {imp['arm']} ({_seeds(imp)}) against "
            f"{maple['arm']} ({_seeds(maple)}): success {100 * s_i:.1f} % against "
            f"{100 * s_m:.1f} % ({100 * (s_i - s_m):+.1f} [{100 * s_iv[0]:+.1f}, "
            f"{100 * s_iv[1]:+.1f}] points, {success}), mean contact force {f_i:.2f} N "
            f"against {f_m:.2f} N ({f_text}, {force}): the claim {word}"
            + ("." if fair else f"; not like for like, MAPLE ran without "
               f"`{imp.get('learner', '')}`.")), holds


def _maple_for(imp: dict, rows: list[dict], role: str = "maple") -> dict | None:
    """The task's MAPLE row (``role`` "maple": the sweep's best; "paper": the paper's
    fixed 150 N/m) with the impedance arm's learner options, else the one without any."""
    maple = [r for r in rows if r["task"] == imp["task"] and r["role"] == role]
    for want in (imp.get("learner", ""), ""):
        match = [r for r in maple if r.get("learner", "") == want]
        if match:
            return match[0]
    return None


def _claims(rows: list[dict], role: str = "maple"
            ) -> tuple[list[str], dict[str, list[bool | None]]]:
    """The claim's sentence for each arm of the method that has a MAPLE row of ``role``,
    and per task its outcome for each like-for-like pair (tasks in the rows' order)."""
    sentences: list[str] = []
    fair: dict[str, list[bool | None]] = {}
    for imp in (r for r in rows if r["role"] in ("main", "variant")):
        maple = _maple_for(imp, rows, role)
        if maple is None:
            continue
        sentence, holds = claim(imp, maple)
        sentences.append(sentence)
        if imp.get("learner", "") == maple.get("learner", ""):
            fair.setdefault(imp["task"], []).append(holds)
    return sentences, fair


def verdict(rows: list[dict], role: str = "maple") -> str:
    """The closing count: "Like for like, it holds on N of M tasks (...); within noise on
    K (...); does not hold on J (...)."; a task counts where its best arm lands."""
    fair = _claims(rows, role)[1]
    held = [t for t, h in fair.items() if True in h]
    noise = [t for t, h in fair.items() if True not in h and None in h]
    refuted = [t for t, h in fair.items() if True not in h and None not in h]
    text = (f"Like for like, it holds on {len(held)} of {len(fair)} tasks"
            + (f" ({', '.join(held)})" if held else ""))
    for label, tasks in (("within noise on", noise), ("does not hold on", refuted)):
        if tasks:
            text += f"; {label} {len(tasks)} ({', '.join(tasks)})"
    return text + "."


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
    lines += ["", "The same claim against the paper's baseline, MAPLE at a fixed 150 N/m "
              "(robosuite OSC's default; rows of role \"paper\"):"]
    paper = _claims(rows, "paper")[0]
    if paper:
        v = verdict(rows, "paper")
        lines += ["", *paper, "", f"Against the paper's baseline, {v[0].lower()}{v[1:]}"]
    missing = [t for t in TARGETS
               if not any(r["task"] == t and r["role"] == "paper" for r in rows)]
    if missing:
        lines += ["", f"No row yet for the paper's baseline on {', '.join(missing)} "
                  "(the recipes `TASK-maple150-…` train it)."]
    return "\n".join(lines)


START = "<!-- success-table:start -->"
END = "<!-- success-table:end -->"


def replace_section(text: str, body: str) -> str:
    """``text`` with what lies between :data:`START` and :data:`END` replaced by ``body``."""
    return replace_between(text, body, START, END)


def section(text: str) -> str:
    """The body between the markers in ``text`` (:func:`replace_section`'s ``body``)."""
    return between(text, START, END)


def read_records(path: Path) -> list[dict]:
    """The per-seed records (``docs/data/success_table.json``): a list of rows."""
    rows = json.loads(path.read_text())
    if not isinstance(rows, list):
        raise InvalidArgumentError(f"records {path} must hold a list of rows, got a "
                                   f"{type(rows).__name__}")
    return rows
