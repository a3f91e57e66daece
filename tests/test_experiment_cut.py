"""End to end: sEMG-guided stiffness learned with the dual-stage GMR cuts where 300 N/m fails."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import capture_figures

from vistiff.experiments import cut


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("cut")
    with capture_figures() as figures:
        metrics = cut.run(out, quick=True, show_progress=False)
    return metrics, out, figures


def test_learned_variable_stiffness_cuts_where_constant_fails(result) -> None:
    m, _, _ = result
    v, c = m["variable"], m["constant"]
    assert v["cut_through"] and not c["cut_through"]
    assert 1500.0 <= v["max_stiffness_N_per_m"] <= 2500.0  # rises during penetration
    assert v["final_stiffness_N_per_m"] < 0.6 * v["max_stiffness_N_per_m"]  # and falls back
    assert v["final_error_m"] < 0.005 < c["final_error_m"]


def test_the_metrics_are_those_of_the_plotted_reproductions(result) -> None:
    """The summary numbers against the time series the figure plots (an independent log of
    the same runs): the stiffness's maximum and final value, the final tracking error, and
    the sensor's peak force against the sampled force."""
    m, _, figures = result
    force, error, stiffness = figures["cut_reproduction.png"].axes
    for i, name in enumerate(("variable", "constant")):
        r = m[name]
        k = stiffness.lines[i].get_ydata()
        assert k.max() == pytest.approx(r["max_stiffness_N_per_m"])
        assert k[-1] == pytest.approx(r["final_stiffness_N_per_m"])
        assert error.lines[i].get_ydata()[-1] == pytest.approx(100 * r["final_error_m"])
        sampled = np.abs(force.lines[i].get_ydata()).max()
        assert 0.8 * r["peak_force_N"] <= sampled <= r["peak_force_N"] + 1e-9


def test_stage_one_follows_the_demonstrations_near_the_material(result) -> None:
    """Within 5 cm of the lowest point (where contact and the stiffness stage act), the GMR
    mean of the motion lies within 1 cm of the demonstrations' spread. (In free motion five
    Gaussians do not: at the start the mean is ~6 cm above every demonstration.)"""
    _, _, figures = result
    ax = figures["cut_motion.png"].axes[0]
    demos = [ln for ln in ax.lines if ln.get_label() != "GMR mean"]
    mean = next(ln for ln in ax.lines if ln.get_label() == "GMR mean")
    s = mean.get_xdata()
    z = np.array([np.interp(s, d.get_xdata(), d.get_ydata()) for d in demos])
    near = np.median(z, axis=0) <= z.min() + 0.05
    assert near.mean() > 0.3
    lo, hi = z.min(axis=0)[near] - 0.01, z.max(axis=0)[near] + 0.01
    assert np.all((mean.get_ydata()[near] >= lo) & (mean.get_ydata()[near] <= hi))


def test_the_constant_sweep_and_its_verdicts_follow_from_the_numbers(result) -> None:
    _, tmp_path, figures = result
    m = json.loads((tmp_path / "metrics.json").read_text())
    k = np.array([e["stiffness"] for e in m["constant_sweep"]])
    assert len(k) >= 6
    np.testing.assert_allclose(np.diff(np.log(k)), np.log(k[1] / k[0]), rtol=1e-9)
    assert (k[0], k[-1]) == (cut.K_MIN, cut.K_MAX)
    cutting = [e["stiffness"] for e in m["constant_sweep"] if e["success"]]
    assert m["smallest_cutting_constant"] == (min(cutting) if cutting else None)
    lr = m["learned"]
    assert m["dominated_by"] == [e["stiffness"] for e in m["constant_sweep"]
                                 if e["success"] >= lr["success"]
                                 and e["peak_force"] <= lr["peak_force"]]
    report = (tmp_path / "report.md").read_text()
    assert ("the learned profile is dominated" in report) == bool(m["dominated_by"])
    ax = figures["cut_tradeoff.png"].axes[0]
    np.testing.assert_allclose(ax.lines[0].get_xdata(),
                               [e["peak_force"] for e in m["constant_sweep"]])
    np.testing.assert_allclose(ax.lines[1].get_xdata(), [lr["peak_force"]])
