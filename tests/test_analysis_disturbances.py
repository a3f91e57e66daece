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

    from vistiff.analysis.disturbance_arms import compare_arms

    assert clean(ds.compare(record)) == clean(record["comparisons"])
    assert clean(compare_arms(record)) == clean(record.get("arm_comparisons", {}))


def _finished_run(tmp_path: Path, recipe: str, seed: int = 0, **change) -> Path:
    from vistiff.rl.recipes import load_recipe

    loaded = load_recipe(recipe)
    config = {**loaded.config(loaded.task, seed=seed).to_dict(), **change}
    run = tmp_path / f"{recipe}-s{seed}"
    run.mkdir()
    (run / "config.json").write_text(json.dumps(config))
    (run / "checkpoint.pt").write_bytes(b"")
    (run / "metrics.json").write_text("{}")
    return run


def test_an_arm_is_a_finished_run_of_its_recipe(tmp_path):
    from vistiff.analysis import disturbance_arms as da
    from vistiff.errors import InvalidArgumentError

    recipe = "door-maple150-oracle-bootstrapped-bc"
    arm = da.read_arm(recipe, _finished_run(tmp_path, recipe, seed=2))
    assert (arm["kind"], arm["task"], arm["method"], arm["seed"]) == ("maple150", "door",
                                                                      "maple", 2)
    other = _finished_run(tmp_path, "door-oracle-bootstrapped-nonadaptive", adaptive=True)
    with pytest.raises(InvalidArgumentError, match="not recipe"):
        da.read_arm("door-oracle-bootstrapped-nonadaptive", other)
    (other / "metrics.json").unlink()
    with pytest.raises(InvalidArgumentError, match="not finished"):
        da.read_arm("door-oracle-bootstrapped-nonadaptive", other)
    with pytest.raises(InvalidArgumentError, match="maple150"):
        da.read_arm("door-oracle-bootstrapped-bc", other)  # the shipped arm, not an extra one
    with pytest.raises(InvalidArgumentError, match="not a run folder"):
        da.read_arm(recipe, tmp_path / "nowhere")


def test_each_arm_is_compared_with_the_shipped_impedance_policy_on_the_same_episodes():
    """A hand-made record: the arm's impact force 5 N above impedance's on every episode
    and its success the same, so impedance's lower impact holds and success is a tie."""
    from vistiff.analysis import disturbance_arms as da

    rng = np.random.default_rng(4)
    n = 12

    def outcomes(impact: np.ndarray) -> dict:
        return {"success": [1.0] * n, "impact_force": list(impact),
                "peak_unintended_force": [0.0] * n, "mean_excess_force": [np.nan] * n,
                "disturbed_peak_force": list(impact), "disturbed": [1.0] * n}

    impact = 20.0 + rng.normal(0.0, 0.3, n)
    shipped = {c: {"impedance": outcomes(impact), "maple": outcomes(impact)}
               for c in ds.CONDITIONS}
    arm = {"recipe": "door-maple150-oracle-bootstrapped-bc", "kind": "maple150",
           "task": "door", "method": "maple", "seed": 0, "run": "r",
           "results": {c: outcomes(impact + 5.0) for c in ds.CONDITIONS}}
    record = {"seed": 0, "results": {"door": shipped}, "arms": {arm["recipe"]: arm}}
    comps = da.compare_arms(record)[arm["recipe"]]
    assert set(comps) == set(ds.CONDITIONS)
    for condition, axes in comps.items():
        assert axes["impact_force"]["claim"] == "holds"
        assert axes["impact_force"]["advantage"]["mean"] == pytest.approx(5.0)
        assert axes["success"]["claim"] == "within noise"
        assert axes["mean_excess_force"] is None  # undefined on every episode
        assert ("disturbed_peak_force" in axes) == (condition != "none")
    record["arm_comparisons"] = da.compare_arms(record)
    rows = [line for line in da.render(record) if line.startswith("| door |")]
    assert len(rows) == len(ds.CONDITIONS) and "25.0" in rows[0]
    assert "the paper's baseline" in rows[0]
    assert da.render(record)[-1] == (
        "- `door-maple150-oracle-bootstrapped-bc`: of 15 cells, holds 7, does not hold 0, "
        "within noise 8; success: undisturbed within noise, object-shift within noise, "
        "arm-push within noise, obstacle within noise.")
    assert da.missing(record)[0] == "the paper's baseline, MAPLE at 150 N/m on lift, push, wipe"


def test_the_record_s_arms_play_its_episodes(record):
    for name, arm in record.get("arms", {}).items():
        assert name == arm["recipe"] and arm["task"] in record["results"]
        assert tuple(arm["results"]) == ds.CONDITIONS
        for outcomes in arm["results"].values():
            assert set(ds.OUTCOMES) == set(outcomes)
            assert all(len(v) == record["episodes"] for v in outcomes.values())


@pytest.mark.parametrize("args", [["--add"], ["--render", "--arm", "a=b"],
                                  ["--add", "--arm", "door-oracle-bootstrapped-bc=nowhere"],
                                  ["--add", "--arm", "no-equals-sign"]])
def test_bad_arm_options_are_refused_before_the_record_changes(tmp_path, args):
    from typer.testing import CliRunner

    from vistiff.cli import app

    out = tmp_path / "record.json"
    out.write_text("{}")
    res = CliRunner().invoke(app, ["runs", "disturbances", "--out", str(out), *args])
    assert res.exit_code == 2 and "--a" in res.output
    assert out.read_text() == "{}"
