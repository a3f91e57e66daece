"""vistiff.analysis.disturbances: the results section is the one its record gives, and
its verdicts are the paired comparisons of the record's own per-episode outcomes."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from vistiff.analysis import disturbances as ds

ROOT = Path(__file__).resolve().parents[1]
RECORD = ROOT / "docs" / "data" / "hrl_disturbances.json"


def _axis(name: str):
    return next(a for a in ds.AXES if a.name == name)


@pytest.mark.parametrize(("shift", "claim"), [
    (-5.0, "holds"),  # impedance 5 N lower on every episode
    (5.0, "does not hold"),
    (-1.0, "within noise"),  # beyond the interval, but under the 2 N margin
    (0.0, "within noise"),
])
def test_a_force_claim_holds_only_beyond_the_margin(shift, claim):
    rng = np.random.default_rng(0)
    maple = 30.0 + rng.normal(0.0, 0.2, 20)
    c = ds.compare_axis(maple + shift, maple, _axis("impact_force"), np.random.default_rng(1))
    assert c["claim"] == claim and c["n"] == 20
    assert c["advantage"]["mean"] == pytest.approx(-shift)


def test_success_is_compared_over_the_episodes_and_undefined_pairs_are_left_out():
    imp = [1.0] * 18 + [0.0] * 2
    mpl = [1.0] * 10 + [0.0] * 10
    c = ds.compare_axis(imp, mpl, _axis("success"), np.random.default_rng(2))
    assert c["claim"] == "holds" and c["impedance"]["mean"] == 0.9
    assert c["advantage"]["low"] > 0.0
    c = ds.compare_axis([np.nan, 1.0, 2.0], [1.0, np.nan, 2.0], _axis("impact_force"),
                        np.random.default_rng(3))
    assert c is None  # one episode defined in both arms: nothing to compare


@pytest.fixture(scope="module")
def record() -> dict:
    if not RECORD.is_file():
        pytest.skip(f"no record yet: run `vistiff runs disturbances` ({RECORD})")
    return ds.read_record(RECORD)


def test_the_results_section_is_the_one_the_record_gives(record):
    text = (ROOT / "docs" / "results.md").read_text()
    assert ds.section(text) == ds.render(record), (
        f"docs/results.md's disturbances section is stale: run `{ds.RENDER_COMMAND}`")


def test_the_record_holds_every_arm_and_condition_on_the_same_episodes(record):
    n = record["episodes"]
    assert set(record["results"]) == set(ds.TASKS)
    for conditions in record["results"].values():
        assert tuple(conditions) == ds.CONDITIONS
        for arms in conditions.values():
            assert tuple(arms) == ds.METHODS
            for arm in arms.values():
                assert set(ds.OUTCOMES) == set(arm)
                assert all(len(v) == n for v in arm.values())


def test_the_verdicts_are_recomputed_from_the_outcomes(record):
    def clean(x):
        return json.loads(json.dumps(x, allow_nan=True).replace("NaN", "null"))

    assert clean(ds.compare(record)) == clean(record["comparisons"])
