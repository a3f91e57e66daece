"""End to end: the reactive teacher teaches the screw, a DMP learns the ratchet cycle and
drives the screw alone; the learned rotational stiffness against constant ones on
misaligned slots, and the seating-stiffness ablation."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import capture_figures

from vistiff.data import load_demos
from vistiff.experiments import _screw_trials, screw


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("screw")
    with capture_figures() as figures:
        screw.run(out, quick=True, show_progress=False)
    return json.loads((out / "metrics.json").read_text()), out, figures


def test_learned_ratchet_drives_the_screw(result) -> None:
    metrics, out, figures = result
    rep = metrics["reproduction"]
    assert rep["success"] and rep["depth_m"] >= rep["target_depth_m"]
    assert metrics["demonstration"]["depth_m"] > 0.001  # the teacher's own cycles drove it
    k = figures["screw.png"].axes[3].lines[0].get_ydata()  # rot. stiffness in the paper's range
    assert np.all((k >= 0) & (k <= 50.0 + 1e-9))
    # The reactive teacher started relaxed (lever² · k₀ = 1 Nm/rad) and stiffened.
    demo_k = load_demos(out / "demos.h5")[0]["cmd_stiffness"][:, 5]
    assert demo_k[0] < 2.0 and demo_k.max() > 20.0
    ax = figures["tradeoff.png"].axes[0]
    sweep, learned = metrics["constant_sweep"], metrics["learned"]
    np.testing.assert_allclose(ax.lines[0].get_xdata(), [e["peak_force"] for e in sweep])
    np.testing.assert_allclose(ax.lines[1].get_xdata(), [learned["peak_force"]])


def test_the_sweep_has_six_log_spaced_constants_up_to_the_range(result) -> None:
    k = np.array([e["stiffness"] for e in result[0]["constant_sweep"]])
    assert len(k) >= 6
    np.testing.assert_allclose(np.diff(np.log(k)), np.log(k[1] / k[0]), rtol=1e-9)
    assert k[-1] == screw.K_ROT[1] and k[0] <= 0.05 * k[-1]


def test_every_row_is_recomputed_from_its_trials(result) -> None:
    m = result[0]
    target = m["reproduction"]["target_depth_m"]
    deltas = m["misalignments"]
    assert len(deltas) == screw.MODES["quick"]["trials"]
    assert np.all(np.abs(deltas) <= _screw_trials.MISALIGN)
    for e in [m["learned"], *m["constant_sweep"]]:
        trials = e["outcomes"]
        assert [t["misalignment"] for t in trials] == deltas  # the same slots for every row
        for t in trials:
            assert t["depth_error"] == pytest.approx(max(target - t["depth"], 0.0))
            assert t["success"] == (t["depth"] >= target)
        assert e["success"] == pytest.approx(np.mean([t["success"] for t in trials]))
        for key in ("depth", "depth_error", "peak_force"):
            v = [t[key] for t in trials]
            assert e[key] == pytest.approx(np.mean(v))
            assert e[f"{key}_std"] == pytest.approx(np.std(v))


def test_a_compliant_constant_cannot_turn_the_screw_against_its_driving_torque(result) -> None:
    """At 0.5 Nm/rad the 0.3 Nm driving torque needs a 0.6 rad lag: the stiffest constant
    drives the screw much further."""
    sweep = result[0]["constant_sweep"]
    assert sweep[0]["depth"] < 0.5 * sweep[-1]["depth"]


def test_the_verdict_agrees_with_the_numbers(result) -> None:
    m, out, _ = result
    lr = m["learned"]
    dominating = [e["stiffness"] for e in m["constant_sweep"]
                  if e["success"] >= lr["success"] and e["peak_force"] <= lr["peak_force"]]
    assert m["dominated_by"] == dominating
    report = (out / "report.md").read_text()
    if dominating:
        assert "the learned profile is dominated" in report
    else:
        assert "the learned profile is not dominated" in report


def test_the_seating_ablation_is_recomputed_from_its_seeds(result) -> None:
    m, out, _ = result
    rows = m["seating_ablation"]
    assert [e["stiffness"] for e in rows] == list(screw.SEATING) and len(rows) >= 5
    first = rows[0]["records"]
    assert len(first) == screw.MODES["quick"]["seeds"]
    for e in rows:
        records = e["records"]
        # The same scenes and misalignments for every stiffness.
        assert [(r["seed"], r["misalignment"]) for r in records] == [
            (r["seed"], r["misalignment"]) for r in first]
        assert e["success_rate"] == pytest.approx(
            np.mean([r["turned"] >= _screw_trials.DROVE for r in records]))
        assert e["depth"] == pytest.approx(np.mean([r["depth"] for r in records]))
    lo, hi = rows[0]["success_rate"], rows[-1]["success_rate"]
    se = np.sqrt((lo * (1 - lo) + hi * (1 - hi)) / len(first))
    verdict = ("compliant seating succeeded more often" if lo - hi > 2 * se else
               "stiff seating succeeded more often" if hi - lo > 2 * se else "no effect shown")
    line = next(x for x in (out / "report.md").read_text().splitlines()
                if x.startswith("Seating at"))
    assert verdict in line and f"{lo:.2f}" in line and f"{hi:.2f}" in line


def test_a_bad_teacher_is_refused_by_name(tmp_path) -> None:
    with pytest.raises(ValueError, match="teacher"):
        screw.run(tmp_path, quick=True, show_progress=False, teacher="puppet")
