"""Verdicts with margins: every scored axis, paired over seeds, with bootstrap intervals.

An experiment scores each stiffness profile on several *axes* (a force, a success
rate, a deviation), every profile on the same randomised trials. Comparing a
constant stiffness with the learned profile on one axis uses the per-trial
differences, oriented so that a positive difference means "the constant is
better", and a 95 % percentile bootstrap interval of their mean (paired: trials
are resampled, each keeping both profiles' outcomes).

* On an axis, the constant **wins** if that interval lies above 0 and the mean
  advantage is at least the axis' :attr:`Axis.margin` (the smallest difference that
  matters), **loses** if the same holds the other way, and **ties** otherwise.
* A constant **dominates** the learned profile if it loses on no axis and wins on
  at least one.

The intervals are those of :func:`scipy.stats.bootstrap` (percentile method,
which stays defined when every difference is equal, e.g. two profiles that both
succeed on every trial), resampled from a generator seeded by the caller.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.stats import bootstrap

from vistiff.errors import InvalidArgumentError

LEVEL = 0.95
RESAMPLES = 4000

Verdict = Literal["constant better", "tie", "learned better"]


@dataclass(frozen=True)
class Axis:
    """One scored quantity of an experiment.

    Attributes
    ----------
    name : str
        Key of the per-trial outcome (e.g. ``"impact_force"``).
    unit : str
        Its unit (``"N"``, ``"mm"``, ``"rate"`` for a 0/1 outcome).
    better : {"higher", "lower"}
        Which direction is better.
    description : str
        What it measures, in one sentence (for the report).
    margin : float
        The smallest mean difference that counts, in ``unit`` (≥ 0): a difference
        whose interval excludes 0 but whose mean is below it is a tie.
    """

    name: str
    unit: str
    better: Literal["higher", "lower"]
    description: str
    margin: float = 0.0

    def __post_init__(self) -> None:
        if self.better not in ("higher", "lower"):
            raise InvalidArgumentError(f"better must be 'higher' or 'lower', got {self.better!r}")
        if not (np.isfinite(self.margin) and self.margin >= 0):
            raise InvalidArgumentError(f"margin must be finite and ≥ 0, got {self.margin!r}")

    def as_dict(self) -> dict:
        """The axis as ``metrics.json`` stores it."""
        return {"name": self.name, "unit": self.unit, "better": self.better,
                "description": self.description, "margin": self.margin}


def _interval(values: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
    if values.size < 2:
        return float("nan"), float("nan")
    res = bootstrap((values,), np.mean, confidence_level=LEVEL, n_resamples=RESAMPLES,
                    method="percentile", rng=rng, vectorized=True, axis=-1)
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


def _column(outcomes: Sequence[Mapping[str, float]], axis: Axis) -> np.ndarray:
    v = np.array([float(o[axis.name]) for o in outcomes])
    if not np.all(np.isfinite(v)):
        raise InvalidArgumentError(f"axis {axis.name!r} has non-finite outcomes: {v}")
    return v


def mean_interval(values: Sequence[float], rng: np.random.Generator) -> dict:
    """Mean of ``values`` (n,) and its 95 % bootstrap interval: ``{mean, low, high, n}``."""
    v = np.asarray(values, dtype=float)
    low, high = _interval(v, rng)
    return {"mean": float(v.mean()), "low": low, "high": high, "n": int(v.size)}


def paired_advantage(constant: Sequence[float], learned: Sequence[float], axis: Axis,
                     rng: np.random.Generator) -> dict:
    """How much better ``constant`` is than ``learned`` on ``axis``, trial by trial.

    Parameters
    ----------
    constant, learned : (n,) arrays
        The two profiles' outcomes on the same n trials, in ``axis.unit``.

    Returns
    -------
    dict
        ``mean``, ``low``, ``high``: the mean advantage (constant − learned, negated
        where lower is better) and its 95 % paired-bootstrap interval; ``verdict``.
    """
    c, lr = np.asarray(constant, dtype=float), np.asarray(learned, dtype=float)
    if c.shape != lr.shape:
        raise InvalidArgumentError(f"constant and learned need the same trials, got shapes "
                                   f"{c.shape} and {lr.shape}")
    d = (c - lr) if axis.better == "higher" else (lr - c)
    low, high = _interval(d, rng)
    mean = float(d.mean())
    verdict: Verdict = ("constant better" if low > 0 and mean >= axis.margin else
                        "learned better" if high < 0 and -mean >= axis.margin else "tie")
    return {"mean": mean, "low": low, "high": high, "verdict": verdict}


def compare(outcomes: Mapping[str, Sequence[Mapping[str, float]]], axes: Sequence[Axis],
            constants: Mapping[str, float], paper: Mapping[str, str], seed: int,
            learned: str = "learned") -> dict:
    """The verdict keys of an experiment's ``metrics.json``.

    Parameters
    ----------
    outcomes : dict
        Profile name → per-trial outcome dicts (one per trial, the same trials for
        every profile), each holding every axis' name.
    axes : sequence of Axis
        The scored axes, fixed before the run.
    constants : dict
        Name → stiffness of each constant profile of the sweep (N/m or Nm/rad).
    paper : dict
        The paper's own comparison: label → profile name (e.g. ``{"constant 2000
        N/m": "constant_2000"}``).
    seed : int
        Seed of the bootstrap resampling.
    learned : str
        Name of the learned profile.

    Returns
    -------
    dict
        ``axes``; ``learned`` and ``constant_sweep`` (per axis: mean and interval);
        ``profiles`` (the same for every profile); ``dominance`` (per constant, the
        per-axis advantage and verdict, ``dominates``); ``paper_baseline``.
    """
    if learned not in outcomes:
        raise InvalidArgumentError(f"outcomes has no learned profile {learned!r}")
    rng = np.random.default_rng([seed, 7])
    cols = {name: {a.name: _column(rows, a) for a in axes} for name, rows in outcomes.items()}
    summary = {name: {a: mean_interval(v, rng) for a, v in c.items()} for name, c in cols.items()}

    def versus(name: str) -> dict:
        per = {a.name: paired_advantage(cols[name][a.name], cols[learned][a.name], a, rng)
               for a in axes}
        verdicts = [p["verdict"] for p in per.values()]
        return {"axes": per,
                "dominates": ("learned better" not in verdicts
                              and "constant better" in verdicts),
                "learned_wins": [a for a, p in per.items() if p["verdict"] == "learned better"],
                "ties": [a for a, p in per.items() if p["verdict"] == "tie"],
                "learned_loses": [a for a, p in per.items()
                                  if p["verdict"] == "constant better"]}

    return {
        "axes": [a.as_dict() for a in axes],
        "learned": summary[learned],
        "profiles": summary,
        "constant_sweep": [{"name": n, "stiffness": k, **summary[n]}
                           for n, k in constants.items()],
        "dominance": {n: {"stiffness": k, **versus(n)} for n, k in constants.items()},
        "paper_baseline": {label: {"profile": n, **versus(n)} for label, n in paper.items()},
        "trials": len(outcomes[learned]),
        "interval": {"level": LEVEL, "method": "paired percentile bootstrap",
                     "resamples": RESAMPLES},
    }


def dominance_sentence(v: dict, unit: str) -> str:
    """The sweep's verdict as a sentence computed from :func:`compare`'s ``v``."""
    dom = [d for d in v["dominance"].values() if d["dominates"]]
    if not dom:
        return (f"No constant stiffness dominates the learned profile on the "
                f"{len(v['axes'])} axes: each loses beyond the 95 % interval on at least one "
                "axis, or wins on none.")
    names = ", ".join(f"{d['stiffness']:.3g} {unit} (better on "
                      f"{', '.join(d['learned_loses'])})" for d in dom)
    return (f"{len(dom)} constant stiffness(es) dominate the learned profile (no worse beyond "
            f"the 95 % interval on any axis, better on at least one): {names}.")


def verdict_table(v: dict, unit: str) -> list[str]:
    """Markdown rows: for each constant and each paper baseline, the per-axis advantage."""
    names = [a["name"] for a in v["axes"]]
    head = ["| against the learned profile | " + " | ".join(names) + " | dominates |",
            "|---" * (len(names) + 2) + "|"]

    def row(label: str, d: dict) -> str:
        cells = []
        for n in names:
            p = d["axes"][n]
            mark = {"constant better": "▲", "learned better": "▼", "tie": "="}[p["verdict"]]
            cells.append(f"{mark} {p['mean']:+.3g} [{p['low']:+.3g}, {p['high']:+.3g}]")
        return f"| {label} | " + " | ".join(cells) + f" | {'yes' if d['dominates'] else 'no'} |"

    rows = [row(f"constant {d['stiffness']:.0f} {unit}", d) for d in v["dominance"].values()]
    rows += [row(f"paper: {label}", d) for label, d in v["paper_baseline"].items()]
    return head + rows


def profile_table(v: dict) -> list[str]:
    """Markdown rows: every profile's mean and 95 % interval on every axis."""
    axes = v["axes"]
    head = ["| profile | " + " | ".join(f"{a['name']} [{a['unit']}] ({a['better']} is better)"
                                         for a in axes) + " |",
            "|---" * (len(axes) + 1) + "|"]
    rows = []
    for name, s in v["profiles"].items():
        cells = [f"{s[a['name']]['mean']:.3g} [{s[a['name']]['low']:.3g}, "
                 f"{s[a['name']]['high']:.3g}]" for a in axes]
        rows.append(f"| {name} | " + " | ".join(cells) + " |")
    return head + rows


def axes_sentence(d: dict) -> str:
    """Where the learned profile wins, ties and loses against one profile of ``dominance``
    or ``paper_baseline``."""
    def names(key: str) -> str:
        return ", ".join(d[key]) if d[key] else "none"

    return (f"the learned profile wins on {names('learned_wins')}; ties on {names('ties')}; "
            f"loses on {names('learned_loses')}")


def paper_sentences(v: dict) -> list[str]:
    """The paper's own comparisons, one Markdown bullet each."""
    return [f"- Against {label}: {axes_sentence(d)}." for label, d in v["paper_baseline"].items()]


def sweep_sentences(v: dict, unit: str = "N/m") -> list[str]:
    """Per constant of the sweep, one Markdown bullet: where the learned profile wins, ties
    and loses (stiffness in ``unit``)."""
    return [f"- Against constant {d['stiffness']:.0f} {unit}: {axes_sentence(d)}."
            for d in v["dominance"].values()]
