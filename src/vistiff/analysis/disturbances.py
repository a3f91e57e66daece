"""The shipped HRL policies with and without disturbances, impedance against MAPLE, with
margins: ``docs/data/hrl_disturbances.json`` and its section of ``docs/results.md``.

:func:`evaluate_all` plays every shipped policy (:mod:`vistiff.rl.pretrained`: lift, door,
push, wipe; impedance and MAPLE, the best of each task's stiffness sweep) on the same
evaluation seeds, undisturbed and under each disturbance of :mod:`vistiff.rl.disturb`,
and keeps each episode's outcomes on the :data:`AXES`. :func:`compare` pairs the two
methods episode by episode (the same seeds, the same disturbance draws) with
:func:`vistiff.experiments.verdicts.paired_advantage`: the claim "impedance is better
than MAPLE" on an axis **holds** where the 95 % paired-bootstrap interval of the advantage
excludes 0 in impedance's favour and the mean advantage reaches the axis' margin, **does
not hold** where the same holds for MAPLE, and is **within noise** otherwise. Success is a
0/1 outcome per episode, so its interval is over seeds × episodes (one training seed
per shipped policy).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from vistiff.analysis._markers import between, replace_between
from vistiff.errors import InvalidArgumentError
from vistiff.experiments.verdicts import (
    LEVEL,
    RESAMPLES,
    Axis,
    mean_interval,
    paired_advantage,
)
from vistiff.rl.evaluate import FRESH_SEED

START = "<!-- disturbances:start -->"
END = "<!-- disturbances:end -->"
TASKS = ("lift", "door", "push", "wipe")
METHODS = ("impedance", "maple")
CONDITIONS = ("none", "object-shift", "arm-push", "obstacle")
COMMAND = "vistiff runs disturbances --episodes {episodes} --seed {seed} --disturb-seed {disturb_seed} --write docs/results.md"  # noqa: E501
RENDER_COMMAND = "vistiff runs disturbances --render --write docs/results.md"
#: The scored axes and their margins, fixed before the run.
AXES = (
    Axis("success", "rate", "higher", "the task's success at the episode's end", 0.05),
    Axis("impact_force", "N", "lower", "the largest peak F/T force within 50 ms of a "
         "contact onset", 2.0),
    Axis("peak_unintended_force", "N", "lower", "the peak force through robot contacts "
         "other than the tool on the object", 1.0),
    Axis("mean_excess_force", "N", "lower", "the mean object force beyond what the task "
         "needs, while touching it (door: none stated)", 0.5),
    Axis("disturbed_peak_force", "N", "lower", "the peak F/T force in the second after "
         "the disturbance's onset", 2.0),
)
_BY_NAME = {a.name: a for a in AXES}
#: What the record keeps of each episode: the axes' outcomes and whether it was disturbed.
OUTCOMES = (*_BY_NAME, "disturbed")
_CLAIM = {"learned better": "holds", "constant better": "does not hold",
          "tie": "within noise"}


def _outcomes(episode: dict) -> dict[str, float]:
    """The :data:`AXES` outcomes of one episode summary (NaN where undefined) and
    ``disturbed`` (1.0 where a disturbance was applied before the episode ended)."""
    return {"success": float(episode["success"]),
            **{a.name: float(episode.get(a.name, float("nan"))) for a in AXES[1:]},
            "disturbed": float(episode.get("disturbed", False))}


def evaluate_policy(task: str, method: str, condition: str, episodes: int, seed: int,
                    disturb_seed: int) -> list[dict[str, float]]:
    """Per-episode outcomes of the shipped policy of ``task`` and ``method`` under
    ``condition`` ("none" or a disturbance kind), episodes from ``seed``."""
    from vistiff.rl.pretrained import pretrained_policy

    return evaluate_source(pretrained_policy(task, method), condition, episodes, seed,
                           disturb_seed)


def evaluate_source(source: Path, condition: str, episodes: int, seed: int,
                    disturb_seed: int) -> list[dict[str, float]]:
    """Per-episode outcomes of the policy in ``source`` (a run folder or a policy file)
    under ``condition``, episodes from ``seed``, disturbance stream ``disturb_seed``."""
    from vistiff.backends.policy import load_policy, policy_env
    from vistiff.rl.disturb import Disturbance, disturbed_env
    from vistiff.rl.evaluate import evaluate

    settings, agent = load_policy(source)
    disturbance = None if condition == "none" else Disturbance(condition, seed=disturb_seed)
    env = disturbed_env(policy_env(settings), disturbance, **settings["task_options"])
    res = evaluate(env, lambda o: agent.act(o, deterministic=True), episodes, seed=seed,
                   disturbance=disturbance)
    return [_outcomes(e) for e in res["episodes"]]


def evaluate_all(episodes: int = 30, seed: int = FRESH_SEED, disturb_seed: int = 0,
                 tasks: Sequence[str] = TASKS,
                 on_done: Callable[[str], None] | None = None) -> dict:
    """The record: every shipped policy under every condition, per-episode outcomes, the
    comparisons (:func:`compare`) and how long it took."""
    start = time.perf_counter()
    results: dict = {}
    for task in tasks:
        for condition in CONDITIONS:
            for method in METHODS:
                rows = evaluate_policy(task, method, condition, episodes, seed, disturb_seed)
                results.setdefault(task, {}).setdefault(condition, {})[method] = {
                    k: [r[k] for r in rows] for k in OUTCOMES}
                if on_done is not None:
                    on_done(f"{task} {method} {condition}")
    command = COMMAND.format(episodes=episodes, seed=seed, disturb_seed=disturb_seed)
    record = {"command": command, "commit": _commit(), "episodes": episodes, "seed": seed,
              "disturb_seed": disturb_seed, "axes": [a.as_dict() for a in AXES],
              "results": results}
    record["comparisons"] = compare(record)
    record["minutes"] = (time.perf_counter() - start) / 60.0
    return record


def _commit() -> str:
    from vistiff.analysis.ship import head_commit
    from vistiff.errors import VistiffError

    try:
        return head_commit()
    except VistiffError:
        return "unknown"


def _finite_pairs(a: Sequence[float], b: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    return x[ok], y[ok]


def compare_axis(impedance: Sequence[float], maple: Sequence[float], axis: Axis,
                 rng: np.random.Generator, other: str = "maple") -> dict | None:
    """Both arms' means and intervals on ``axis`` over the episodes where both are defined,
    impedance's paired advantage (positive: impedance better; its 95 % interval) and the
    claim's verdict; None where fewer than 2 such episodes. ``other`` keys the second
    arm's summary."""
    imp, mpl = _finite_pairs(impedance, maple)
    if imp.size < 2:
        return None
    # verdicts' "learned" is impedance; its advantage is MAPLE's (the constant's) negated.
    adv = paired_advantage(mpl, imp, axis, rng)
    return {"n": int(imp.size), "impedance": mean_interval(imp, rng),
            other: mean_interval(mpl, rng),
            "advantage": {"mean": -adv["mean"], "low": -adv["high"], "high": -adv["low"]},
            "claim": _CLAIM[adv["verdict"]]}


def _axes(condition: str) -> list[Axis]:
    """The axes scored under ``condition`` (undisturbed: none after a disturbance)."""
    return [a for a in AXES if condition != "none" or a.name != "disturbed_peak_force"]


def compare(record: dict) -> dict:
    """Per task, condition and axis: :func:`compare_axis` of impedance against MAPLE."""
    rng = np.random.default_rng([int(record["seed"]), 37])
    out: dict = {}
    for task, conditions in record["results"].items():
        for condition, arms in conditions.items():
            out.setdefault(task, {})[condition] = {
                a.name: compare_axis(arms["impedance"][a.name], arms["maple"][a.name], a, rng)
                for a in _axes(condition)}
    return {"comparisons": out, "interval": {"level": LEVEL,
                                             "method": "paired percentile bootstrap",
                                             "resamples": RESAMPLES}}


def unit(axis: str) -> str:
    """The unit of the axis named ``axis`` ("rate" or "N")."""
    return _BY_NAME[axis].unit


def cell(c: dict | None, unit: str, other: str = "maple") -> str:
    """One table cell: impedance vs ``other`` (mean [interval]) and the claim's verdict."""
    if c is None:
        return "–"

    def fmt(s: dict) -> str:
        if unit == "rate":
            return f"{100 * s['mean']:.0f} [{100 * s['low']:.0f}, {100 * s['high']:.0f}] %"
        return f"{s['mean']:.1f} [{s['low']:.1f}, {s['high']:.1f}]"
    return f"{fmt(c['impedance'])} vs {fmt(c[other])}: {c['claim']}"


def render(record: dict) -> str:
    """The section of ``docs/results.md`` (between :data:`START` and :data:`END`)."""
    comps = record["comparisons"]["comparisons"]
    names = [a.name for a in AXES]
    lines = [
        f"Generated by `{record['command']}` from `docs/data/hrl_disturbances.json` "
        f"({record['minutes']:.3g} min; re-render without playing: `{RENDER_COMMAND}`); "
        "`tests/test_analysis_disturbances.py` checks that it is current. The shipped "
        f"policies, {record['episodes']} episodes each from seed {record['seed']}, "
        f"disturbance stream seed {record['disturb_seed']}; each cell is impedance vs "
        "MAPLE (the best of its stiffness sweep), mean [95 % bootstrap interval], then "
        "whether \"impedance is better\" holds beyond the margin (paired over the same "
        "episodes) or is within noise. Margins: "
        + ", ".join(f"{a.name} {a.margin:g} {a.unit}" for a in AXES) + ".",
        "",
        "| task | disturbance | disturbed (impedance, MAPLE) | " + " | ".join(names) + " |",
        "|---|---|---|" + "---|" * len(names),
    ]
    for task, conditions in comps.items():
        for condition, axes in conditions.items():
            arms = record["results"][task][condition]
            hit = ("–" if condition == "none" else ", ".join(
                f"{int(np.nansum(arms[m]['disturbed']))}/{len(arms[m]['disturbed'])}"
                for m in METHODS))
            cells = [cell(axes.get(n), unit(n)) for n in names]
            lines.append(f"| {task} | {condition} | {hit} | " + " | ".join(cells) + " |")
    from vistiff.analysis.disturbance_arms import render as render_arms

    return "\n".join([*lines, "", *tally(comps), "", *render_arms(record)])


def claim_counts(comps: dict, axis: str) -> dict[str, int]:
    """On how many task × condition cells of ``comps`` (:func:`compare`'s
    ``comparisons``) the claim on ``axis`` came out as each verdict ("holds", "does not
    hold", "within noise")."""
    found = [axes[axis]["claim"] for conditions in comps.values()
             for axes in conditions.values() if axes.get(axis) is not None]
    return {v: found.count(v) for v in _CLAIM.values()}


def tally(comps: dict) -> list[str]:
    """One line per axis: on how many task × condition cells each verdict came out."""
    out = []
    for a in AXES:
        counts = claim_counts(comps, a.name)
        text = ", ".join(f"{v} {n}" for v, n in counts.items())
        out.append(f"- {a.name}: of {sum(counts.values())} cells, {text}.")
    return out


def write_record(record: dict, path: Path) -> Path:
    """Write ``record`` as JSON (NaN as null) to ``path``."""
    def clean(x: object) -> object:
        if isinstance(x, float) and not np.isfinite(x):
            return None
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, list):
            return [clean(v) for v in x]
        return x
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(clean(record), indent=1) + "\n")
    return path


def read_record(path: Path) -> dict:
    """A record written by :func:`write_record` (null back to NaN)."""
    record = json.loads(Path(path).read_text())
    for key in ("results", "comparisons", "episodes", "seed", "minutes"):
        if key not in record:
            raise InvalidArgumentError(f"record {path} lacks {key!r}: rebuild it with "
                                       "`vistiff runs disturbances`")
    outcomes = [arm for conditions in record["results"].values()
                for arms in conditions.values() for arm in arms.values()]
    outcomes += [o for arm in record.get("arms", {}).values() for o in arm["results"].values()]
    for arm in outcomes:
        for k, v in arm.items():
            arm[k] = [float("nan") if x is None else x for x in v]
    return record


def replace_section(text: str, body: str) -> str:
    """``text`` with what lies between :data:`START` and :data:`END` replaced by ``body``."""
    return replace_between(text, body, START, END)


def section(text: str) -> str:
    """The body between the markers in ``text`` (:func:`replace_section`'s ``body``)."""
    return between(text, START, END)
