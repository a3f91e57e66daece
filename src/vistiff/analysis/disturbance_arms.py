"""The issue's arms that ship no policy, under the disturbances: the paper's baseline
(MAPLE at robosuite OSC's fixed 150 N/m) and the two ablations (no adaptive law, the
uncoupled affordance), each trained from its recipe into a run folder.

An arm enters the disturbance record (:mod:`vistiff.analysis.disturbances`) with
``vistiff runs disturbances --arm RECIPE=RUN``: the run's ``config.json`` must be the
recipe's, and the run must have finished. The arm plays the record's own episodes and
disturbance draws, and each axis compares the shipped impedance policy with it, paired
episode by episode (:func:`~vistiff.analysis.disturbances.compare_axis`): for the
paper's baseline the claim is the paper's, and for an ablation "the part the ablation
removes helps".
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from vistiff.analysis import disturbances as ds
from vistiff.analysis.runs import finished_config
from vistiff.errors import InvalidArgumentError

#: What each kind of arm is, and how its recipe's name says it (the shipped recipes'
#: naming: ``maple150``, ``nonadaptive``, ``uncoupled``).
KINDS = {"maple150": "the paper's baseline, MAPLE at 150 N/m",
         "nonadaptive": "impedance without the adaptive law",
         "uncoupled": "impedance with the uncoupled affordance"}
COMMAND = "vistiff runs disturbances --add --arm RECIPE=RUN"


def kind_of(recipe: str) -> str:
    """The :data:`KINDS` key that ``recipe`` names, e.g. ``"maple150"``.

    Raises
    ------
    InvalidArgumentError
        For a recipe that is none of the kinds.
    """
    found = [k for k in KINDS if k in Path(recipe).stem.split("-")]
    if len(found) != 1:
        raise InvalidArgumentError(
            f"--arm recipe {recipe!r} is not one of the arms that ship no policy: its name "
            f"must hold one of {sorted(KINDS)} (e.g. door-maple150-oracle-bootstrapped-bc)")
    return found[0]


def read_arm(recipe: str, run: Path) -> dict:
    """An arm's entry before it plays: its recipe and kind, the run's task, method and
    seed. Refuses a run that is not finished or whose configuration is not the recipe's."""
    from vistiff.rl.recipes import load_recipe

    kind, loaded = kind_of(recipe), load_recipe(recipe)
    spec = f"--arm {recipe}={run}"
    if (run / "config.json").is_file() and not (run / "checkpoint.pt").is_file():
        raise InvalidArgumentError(f"{spec}: {run} is not a run folder (no checkpoint.pt of "
                                   "`vistiff train`, which the arm plays)")
    config = finished_config(run, recipe, spec)
    return {"recipe": loaded.name, "kind": kind, "run": str(run), "task": config["task"],
            "method": config["method"], "seed": int(config["seed"])}


def add_arms(record: dict, specs: Sequence[tuple[str, Path]],
             on_done: Callable[[str], None] | None = None) -> dict:
    """``record`` with each ``(recipe, run)`` arm played on its episodes under every
    condition (all checked before any plays) and the arm comparisons recomputed."""
    arms = [read_arm(recipe, Path(run)) for recipe, run in specs]
    for arm in arms:
        if arm["task"] not in record["results"]:
            raise InvalidArgumentError(f"--arm {arm['recipe']}={arm['run']}: the record has "
                                       f"no shipped {arm['task']} policies to compare with")
    for arm in arms:
        arm["results"] = {}
        for condition in ds.CONDITIONS:
            rows = ds.evaluate_source(Path(arm["run"]), condition, record["episodes"],
                                      record["seed"], record["disturb_seed"])
            arm["results"][condition] = {k: [r[k] for r in rows] for k in ds.OUTCOMES}
            if on_done is not None:
                on_done(f"{arm['recipe']} {condition}")
        record.setdefault("arms", {})[arm["recipe"]] = arm
    record["arm_comparisons"] = compare_arms(record)
    return record


def compare_arms(record: dict) -> dict:
    """Per arm, condition and axis: the shipped impedance policy against the arm (each
    arm's bootstrap seeded by its name, so adding an arm leaves the others' intervals)."""
    out: dict = {}
    for name, arm in sorted(record.get("arms", {}).items()):
        rng = np.random.default_rng([int(record["seed"]), 41, zlib.crc32(name.encode())])
        shipped = record["results"][arm["task"]]
        out[name] = {condition: {
            a.name: ds.compare_axis(shipped[condition]["impedance"][a.name],
                                    arm["results"][condition][a.name], a, rng, other="arm")
            for a in ds._axes(condition)} for condition in ds.CONDITIONS}
    return out


def missing(record: dict) -> list[str]:
    """Per kind of arm, the tasks the record has no arm of that kind for."""
    have = {(a["kind"], a["task"]) for a in record.get("arms", {}).values()}
    out = []
    for kind, what in KINDS.items():
        tasks = [t for t in ds.TASKS if (kind, t) not in have]
        if tasks:
            out.append(f"{what} on {', '.join(tasks)}")
    return out


def render(record: dict) -> list[str]:
    """The arms' lines of the section: one table row per arm and condition."""
    arms, comps = record.get("arms", {}), record.get("arm_comparisons", {})
    names = [a.name for a in ds.AXES]
    lines = [
        "The arms that ship no policy, each trained from its recipe "
        "(`vistiff train TASK --recipe RECIPE --seed S --out RUN`) and added with "
        f"`{COMMAND}` on the same episodes and disturbance draws: each cell is the shipped "
        "impedance policy vs the arm, then whether \"impedance is better\" holds beyond "
        "the same margins (for an ablation: whether the part it removes helps). Not here "
        "yet: " + ("; ".join(missing(record)) or "none") + ".",
    ]
    if not arms:
        return lines
    lines += ["", "Each arm's run: " + "; ".join(
        f"`vistiff train {a['task']} --recipe {a['recipe']} --seed {a['seed']} --out "
        f"{a['run']}`" for _, a in sorted(arms.items())) + "."]
    lines += ["", "| task | arm (recipe, seed) | disturbance | disturbed (impedance, arm) | "
              + " | ".join(names) + " |", "|---|---|---|---|" + "---|" * len(names)]
    for name, arm in sorted(arms.items(), key=lambda kv: (kv[1]["task"], kv[0])):
        for condition, axes in comps[name].items():
            shipped = record["results"][arm["task"]][condition]["impedance"]
            hit = ("–" if condition == "none" else ", ".join(
                f"{int(np.nansum(d))}/{len(d)}"
                for d in (shipped["disturbed"], arm["results"][condition]["disturbed"])))
            cells = [ds.cell(axes.get(n), ds.unit(n), "arm") for n in names]
            lines.append(f"| {arm['task']} | {KINDS[arm['kind']]} (`{name}`, seed "
                         f"{arm['seed']}) | {condition} | {hit} | " + " | ".join(cells) + " |")
    return [*lines, "", *tally(comps)]


def tally(comps: dict) -> list[str]:
    """One line per arm: over its conditions and axes, how often "impedance is better"
    holds, does not hold or is within noise, and on success alone."""
    out = []
    for name, conditions in comps.items():
        found = [(axis, c["claim"]) for axes in conditions.values()
                 for axis, c in axes.items() if c is not None]
        counts = ", ".join(f"{v} {sum(x == v for _, x in found)}"
                           for v in ("holds", "does not hold", "within noise"))
        success = ", ".join(f"{'undisturbed' if cond == 'none' else cond} "
                            f"{axes['success']['claim']}"
                            for cond, axes in conditions.items() if axes.get("success"))
        out.append(f"- `{name}`: of {len(found)} cells, {counts}; success: {success}.")
    return out
