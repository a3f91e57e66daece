"""Verdicts with margins: the paired bootstrap against independent computations, and the
dominance rule on constructed outcomes whose answer is known."""

from __future__ import annotations

import numpy as np
import pytest

from vistiff.errors import InvalidArgumentError
from vistiff.experiments import verdicts
from vistiff.experiments.verdicts import Axis

FORCE = Axis("force", "N", "lower", "a force", margin=0.5)
RATE = Axis("success", "rate", "higher", "a success")


def test_the_interval_of_a_mean_matches_the_normal_approximation() -> None:
    """For 400 normal samples the percentile bootstrap interval of the mean is the textbook
    mean ± 1.96 s/√n to within a few percent of its width."""
    x = np.random.default_rng(3).normal(2.0, 1.5, 400)
    s = verdicts.mean_interval(x, np.random.default_rng(0))
    half = 1.96 * x.std(ddof=1) / np.sqrt(x.size)
    assert s["mean"] == pytest.approx(x.mean())
    assert s["low"] == pytest.approx(x.mean() - half, abs=0.1 * half)
    assert s["high"] == pytest.approx(x.mean() + half, abs=0.1 * half)


def test_pairing_removes_the_spread_shared_by_both_profiles() -> None:
    """Trials that differ a lot (shared spread 10 N) but the constant is 1 N lower on each:
    unpaired intervals overlap, the paired difference is exactly 1 N."""
    shared = np.random.default_rng(1).normal(20.0, 10.0, 30)
    d = verdicts.paired_advantage(shared - 1.0, shared, FORCE, np.random.default_rng(0))
    assert d["mean"] == pytest.approx(1.0) and d["low"] == pytest.approx(1.0)
    assert d["verdict"] == "constant better"


def test_equal_outcomes_tie_with_a_zero_width_interval() -> None:
    ones = np.ones(10)
    d = verdicts.paired_advantage(ones, ones, RATE, np.random.default_rng(0))
    assert (d["mean"], d["low"], d["high"], d["verdict"]) == (0.0, 0.0, 0.0, "tie")


def test_a_significant_difference_below_the_margin_is_a_tie() -> None:
    shared = np.random.default_rng(2).normal(20.0, 3.0, 30)
    d = verdicts.paired_advantage(shared + 0.2, shared, FORCE, np.random.default_rng(0))
    assert d["high"] < 0 and d["verdict"] == "tie"  # 0.2 N worse, but under 0.5 N
    d = verdicts.paired_advantage(shared + 0.8, shared, FORCE, np.random.default_rng(0))
    assert d["verdict"] == "learned better"


def _outcomes(n: int, **profiles: tuple[float, float]) -> dict:
    rng = np.random.default_rng(5)
    noise = rng.normal(0.0, 0.2, n)
    return {name: [{"force": f + e, "success": float(rng.random() < p)}
                   for e in noise] for name, (f, p) in profiles.items()}


def test_a_constant_dominates_only_if_it_loses_nowhere_and_wins_somewhere() -> None:
    out = _outcomes(40, learned=(10.0, 1.0), softer=(5.0, 1.0), worse=(5.0, 0.0),
                    same=(10.0, 1.0))
    v = verdicts.compare(out, [FORCE, RATE], {"softer": 50.0, "worse": 100.0, "same": 200.0},
                         {"the preset": "same"}, seed=0)
    d = v["dominance"]
    assert d["softer"]["dominates"] and d["softer"]["learned_loses"] == ["force"]
    assert not d["worse"]["dominates"] and d["worse"]["learned_wins"] == ["success"]
    assert not d["same"]["dominates"] and d["same"]["ties"] == ["force", "success"]
    assert v["paper_baseline"]["the preset"]["profile"] == "same"
    assert [e["name"] for e in v["constant_sweep"]] == ["softer", "worse", "same"]
    assert v["axes"][0] == {"name": "force", "unit": "N", "better": "lower",
                            "description": "a force", "margin": 0.5}
    assert "1 constant stiffness(es) dominate" in verdicts.dominance_sentence(v, "N/m")


def test_the_same_seed_gives_the_same_intervals() -> None:
    out = _outcomes(15, learned=(10.0, 0.5), a=(9.0, 0.6))
    one = verdicts.compare(out, [FORCE, RATE], {"a": 1.0}, {}, seed=4)
    two = verdicts.compare(out, [FORCE, RATE], {"a": 1.0}, {}, seed=4)
    assert one == two


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_non_finite_outcomes_are_refused(bad) -> None:
    out = _outcomes(5, learned=(10.0, 1.0), a=(9.0, 1.0))
    out["a"][2]["force"] = bad
    with pytest.raises(InvalidArgumentError, match="force"):
        verdicts.compare(out, [FORCE, RATE], {"a": 1.0}, {}, seed=0)


def test_bad_axes_and_mismatched_trials_are_refused() -> None:
    with pytest.raises(InvalidArgumentError, match="better"):
        Axis("x", "N", "smaller", "")
    with pytest.raises(InvalidArgumentError, match="margin"):
        Axis("x", "N", "lower", "", margin=-1.0)
    with pytest.raises(InvalidArgumentError, match="same trials"):
        verdicts.paired_advantage([1.0, 2.0], [1.0], FORCE, np.random.default_rng(0))
    with pytest.raises(InvalidArgumentError, match="learned"):
        verdicts.compare({"a": []}, [FORCE], {"a": 1.0}, {}, seed=0)
