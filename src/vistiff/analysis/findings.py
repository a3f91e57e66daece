"""The README's "What we found": one row per paper, generated from the results records.

A demonstration experiment's record is ``docs/data/experiments/<name>.json`` (``name`` in
:data:`EXPERIMENTS`): ``command`` (str, the command that made it), ``minutes`` (float,
its wall-clock), ``commit`` (str) and ``metrics`` (the run's ``metrics.json`` without its
per-trial lists; :func:`vistiff.experiments.verdicts.compare` wrote its verdict keys
``axes``, ``dominance``, ``paper_baseline`` and ``interval``). The HRL row comes from
``docs/data/success_table.json`` (:mod:`vistiff.analysis.success_table`) and, where they
exist, ``reward_only.json`` (:mod:`vistiff.analysis.reward_only`) and
``hrl_disturbances.json`` (:mod:`vistiff.analysis.disturbances`).

The verdict against each of the paper's own baselines is read from the axes the record
scored: the claim **holds** where the learned profile (force: the paper's recommended
stiffness) is better beyond the interval on some axis and worse on none, is
**refuted** where it is worse on some and better on none, is **mixed** where it is
both, and is **not decided** where every axis ties. The section sits in the README
between :data:`START` and :data:`END`; :func:`replace_section` rewrites only that part.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from vistiff.analysis import disturbances, reward_only, success_table
from vistiff.analysis._markers import between, replace_between
from vistiff.errors import InvalidArgumentError

START = "<!-- findings:start -->"
END = "<!-- findings:end -->"
#: The record keys of a demonstration experiment and their types.
RECORD_KEYS = {"command": str, "minutes": (int, float), "commit": str, "metrics": dict}
#: The verdict keys its ``metrics`` must hold.
VERDICT_KEYS = ("axes", "dominance", "paper_baseline", "interval")
SUCCESS_COMMAND = "vistiff runs success-table docs/data/success_table.json"
#: What the success table's recipes are, named in the HRL row.
ORACLE_BOOTSTRAPPED = ("With oracle-bootstrapped recipes (both methods imitate the same "
                       "scripted primitive oracle)")


@dataclass(frozen=True)
class Experiment:
    """One demonstration experiment of a paper's row.

    Attributes
    ----------
    name : str
        Its ``vistiff experiment`` name and record file stem.
    claim : str
        What the paper claims that the experiment tests (one sentence, no full stop).
    unit : str
        Unit of its stiffness sweep (N/m or Nm/rad).
    """

    name: str
    claim: str
    unit: str


@dataclass(frozen=True)
class Paper:
    """One row of the section: a paper and the experiments that test it."""

    title: str
    experiments: tuple[Experiment, ...]


EXPERIMENTS = (
    Experiment("groove", "a taught stiffness, compliant in the air and at the insertion and "
               "stiff in the groove, beats a constant stiffness", "N/m"),
    Experiment("screw", "low rotational stiffness to seat and withdraw, high to turn, beats a "
               "constant high one", "Nm/rad"),
    Experiment("force", "a lower stiffness makes a force easier to hold through the robot",
               "N/m"),
    Experiment("cut", "stiffness learned from the tutor's sEMG cuts better than the paper's "
               "constant impedance", "N/m"),
)
_BY_NAME = {e.name: e for e in EXPERIMENTS}
PAPERS = (
    Paper("1. Teleoperated teaching with a stiffness channel, learned as DMPs",
          tuple(_BY_NAME[n] for n in ("groove", "screw", "force"))),
    Paper("2. sEMG-guided stiffness (dual-stage GMM/GMR)", (_BY_NAME["cut"],)),
)
HRL_TITLE = "3. Hierarchical RL over impedance primitives"
HRL_CLAIM = "equal or better success than MAPLE with a lower mean contact force"


def record_path(data: Path, name: str) -> Path:
    """Where experiment ``name``'s record lives under ``data`` (``docs/data``)."""
    return data / "experiments" / f"{name}.json"


def load_record(path: Path) -> dict:
    """A demonstration experiment's record, its keys checked.

    Raises
    ------
    InvalidArgumentError
        If a key of :data:`RECORD_KEYS` or :data:`VERDICT_KEYS` is missing or of the
        wrong type.
    """
    record = json.loads(path.read_text())
    for key, kind in RECORD_KEYS.items():
        if not isinstance(record.get(key), kind):
            raise InvalidArgumentError(f"record {path}: {key!r} must be a "
                                       f"{getattr(kind, '__name__', 'number')}, got "
                                       f"{record.get(key)!r:.60}")
    missing = [k for k in VERDICT_KEYS if k not in record["metrics"]]
    if missing:
        raise InvalidArgumentError(f"record {path}: metrics lacks the verdict keys {missing} "
                                   "(vistiff.experiments.verdicts.compare writes them)")
    return record


def _names(names: Sequence[str]) -> str:
    return ", ".join(names) or "none"


def outcome(d: dict) -> str:
    """holds / refuted / mixed / not decided, from one baseline's wins and losses."""
    wins, loses = bool(d["learned_wins"]), bool(d["learned_loses"])
    return ("mixed" if wins and loses else "holds" if wins else "refuted" if loses
            else "not decided")


def _side(metrics: dict, unit: str) -> str:
    """Who the record's ``learned`` profile is: the learned one, or (force) the paper's
    recommended constant named in ``reference``."""
    ref = metrics.get("reference")
    return "the learned profile" if ref is None else f"{ref.removeprefix('constant_')} {unit}"


def baseline_sentence(label: str, d: dict, side: str) -> str:
    """The verdict against one of the paper's baselines (``label``: its name in the record,
    which for force already says "against")."""
    ties = len(d["ties"])
    return (("" if " against " in label else "against ") + f"{label}: **{outcome(d)}**, "
            f"{side} better on {_names(d['learned_wins'])}, worse on "
            f"{_names(d['learned_loses'])}, tied on {ties} " + ("axis" if ties == 1 else "axes"))


def dominance_sentence(metrics: dict, side: str, unit: str) -> str:
    """How many constants of the sweep dominate the ``learned`` profile."""
    sweep = metrics["dominance"].values()
    dom = [f"{d['stiffness']:.3g} {unit}" for d in sweep if d["dominates"]]
    return (f"{len(dom)} of {len(sweep)} constant stiffnesses dominate {side}"
            + (f" ({', '.join(dom)})" if dom else ""))


def experiment_verdict(e: Experiment, record: dict) -> str:
    """One experiment's verdict: its trials and interval, each paper baseline, the sweep."""
    m = record["metrics"]
    side = _side(m, e.unit)
    trials = f"{m['trials']} trials, " if "trials" in m else ""
    baselines = "; ".join(baseline_sentence(label, d, side)
                          for label, d in m["paper_baseline"].items())
    return (f"{e.name} ({trials}{len(m['axes'])} axes, "
            f"{100 * m['interval']['level']:.0f} % {m['interval']['method']}): {baselines}; "
            f"{dominance_sentence(m, side, e.unit)}")


def _cell(lines: Sequence[str]) -> str:
    return "<br>".join(lines)


def paper_row(paper: Paper, data: Path) -> str:
    """One paper's table row from its experiments' records (a missing one is named)."""
    claims, verdicts, commands = [], [], []
    for e in paper.experiments:
        claims.append(f"{e.name}: {e.claim}")
        path = record_path(data, e.name)
        if not path.is_file():
            verdicts.append(f"{e.name}: no record yet ({path.as_posix()})")
            commands.append(f"`vistiff experiment {e.name}`")
            continue
        record = load_record(path)
        verdicts.append(experiment_verdict(e, record))
        commands.append(f"`{record['command']}` ({record['minutes']:.3g} min, at "
                        f"`{record['commit'][:7]}`)")
    return f"| {paper.title} | {_cell(claims)} | {_cell(verdicts)} | {_cell(commands)} |"


def _lowered(sentence: str) -> str:
    """``sentence`` with its first letter in lower case, to follow a comma."""
    return sentence[0].lower() + sentence[1:]


def hrl_row(data: Path) -> str:
    """The HRL row: the success table's like-for-like count against MAPLE's sweep-best,
    then against the paper's baseline (MAPLE at 150 N/m) where a row has it, then, where
    their records exist, the reward-only runs' verdicts and the disturbance axis's
    counts."""
    rows = success_table.read_records(data / "success_table.json")
    text = [f"{ORACLE_BOOTSTRAPPED}: against MAPLE's sweep-best, "
            f"{_lowered(success_table.verdict(rows))}"]
    commands = [SUCCESS_COMMAND]
    if any(r["role"] == "paper" for r in rows):
        text.append("With them, against the paper's baseline, MAPLE at 150 N/m, "
                    + _lowered(success_table.verdict(rows, "paper")))
    if (data / "reward_only.json").is_file():
        record = reward_only.read_record(data / "reward_only.json")
        lines = [line.removeprefix("- ") for line in
                 reward_only.claims(reward_only.summarise(record), record["episodes"])]
        text.append("From reward alone (no oracle; the paper's recipe against MAPLE at "
                    "150 N/m): " + " ".join(lines))
        commands.append(record["command"])
    if (data / "hrl_disturbances.json").is_file():
        record = disturbances.read_record(data / "hrl_disturbances.json")
        text.append(_disturbance_sentence(record))
        commands.append(record["command"])
    cmds = "<br>".join(f"`{c}`" for c in commands)
    return f"| {HRL_TITLE} | {HRL_CLAIM} | {'<br>'.join(text)} | {cmds} |"


def _disturbance_sentence(record: dict) -> str:
    """The shipped policies under disturbance: per axis, on how many task × condition
    cells "impedance is better" holds, does not hold, or is within noise."""
    comps = record["comparisons"]["comparisons"]
    parts = []
    for axis, label in (("success", "success"),
                        ("disturbed_peak_force", "the peak force while disturbed")):
        counts = disturbances.claim_counts(comps, axis)
        parts.append(f"on {label}, \"impedance better\" holds in {counts['holds']} of "
                     f"{sum(counts.values())} task × condition cells, does not hold in "
                     f"{counts['does not hold']}, within noise in {counts['within noise']}")
    return ("Under disturbance (the shipped, oracle-bootstrapped policies against MAPLE's "
            f"sweep-best, {record['episodes']} episodes per task and condition), "
            + "; ".join(parts) + ".")


def render(data: Path) -> str:
    """The section's body (between the markers), from the records under ``data``."""
    return "\n".join([
        "Generated from the results records under `docs/data/` by `vistiff runs findings "
        "--write README.md`; `tests/test_analysis_findings.py` checks that it is current. "
        "Each verdict is paired over the same trials with 95 % intervals "
        "(`vistiff.experiments.verdicts`); each command rebuilds its record.",
        "",
        "| paper | its claim | what we measured | rebuild it |",
        "|---|---|---|---|",
        *(paper_row(p, data) for p in PAPERS),
        hrl_row(data),
    ])


def replace_section(text: str, body: str) -> str:
    """``text`` with what lies between :data:`START` and :data:`END` replaced by ``body``."""
    return replace_between(text, body, START, END)


def section(text: str) -> str:
    """The body between the markers in ``text`` (:func:`replace_section`'s ``body``)."""
    return between(text, START, END)
