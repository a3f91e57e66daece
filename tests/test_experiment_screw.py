"""End to end: teach the screw, learn the ratchet cycle, drive the screw autonomously, and
compare the learned rotational stiffness with constant ones."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import capture_figures

from vistiff.experiments import screw


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("screw")
    with capture_figures() as figures:
        screw.run(out, quick=True, show_progress=False)
    return json.loads((out / "metrics.json").read_text()), out, figures


def test_learned_ratchet_drives_the_screw(result) -> None:
    metrics, _, figures = result
    rep = metrics["reproduction"]
    assert rep["success"] and rep["depth_m"] >= rep["target_depth_m"]
    assert metrics["demonstration"]["depth_m"] > 0.001  # the tutor's own cycles drove it
    k = figures["screw.png"].axes[3].lines[0].get_ydata()  # rot. stiffness in the paper's range
    assert np.all((k >= 0) & (k <= 50.0 + 1e-9)) and np.ptp(k) > 5.0
    ax = figures["tradeoff.png"].axes[0]
    sweep, learned = metrics["constant_sweep"], metrics["learned"]
    np.testing.assert_allclose(ax.lines[0].get_xdata(), [e["peak_force"] for e in sweep])
    np.testing.assert_allclose(ax.lines[1].get_xdata(), [learned["peak_force"]])


def test_the_sweep_has_six_log_spaced_constants_up_to_the_range(result) -> None:
    k = np.array([e["stiffness"] for e in result[0]["constant_sweep"]])
    assert len(k) >= 6
    np.testing.assert_allclose(np.diff(np.log(k)), np.log(k[1] / k[0]), rtol=1e-9)
    assert k[-1] == screw.K_ROT[1] and k[0] <= 0.05 * k[-1]


def test_every_row_is_consistent_with_its_depth(result) -> None:
    m = result[0]
    target = m["reproduction"]["target_depth_m"]
    for e in [m["learned"], *m["constant_sweep"]]:
        assert {"stiffness", "success", "depth_error", "peak_force"} <= e.keys()
        assert e["depth_error"] == pytest.approx(max(target - e["depth"], 0.0))
        assert e["success"] == float(e["depth"] >= target)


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
