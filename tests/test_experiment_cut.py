"""End to end: sEMG-guided stiffness learned with the dual-stage GMR cuts where 300 N/m fails."""

from __future__ import annotations

import json

import numpy as np
import pytest

from vistiff.experiments import cut


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("cut")
    return cut.run(out, quick=True, show_progress=False), out


def test_learned_variable_stiffness_cuts_where_constant_fails(result) -> None:
    m, tmp_path = result
    v, c = m["variable"], m["constant"]
    assert v["cut_through"] and not c["cut_through"]
    assert 1500.0 <= v["max_stiffness_N_per_m"] <= 2500.0  # rises during penetration
    assert v["final_stiffness_N_per_m"] < 0.6 * v["max_stiffness_N_per_m"]  # and falls back
    assert v["final_error_m"] < 0.005 < c["final_error_m"]
    for key in ("cut_through", "max_stiffness_N_per_m", "final_stiffness_N_per_m",
                "final_error_m", "peak_force_N"):
        assert key in v
    for png in ("cut_motion.png", "cut_activation.png", "cut_reproduction.png"):
        assert (tmp_path / png).stat().st_size > 10_000


def test_the_constant_sweep_and_its_verdicts_follow_from_the_numbers(result) -> None:
    _, tmp_path = result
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
    assert (tmp_path / "cut_tradeoff.png").exists()
