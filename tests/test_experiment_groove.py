"""End to end: the groove experiment (quick). The tests check what the simulation measured
against independent computations, not the paper's conclusion."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import capture_figures

from vistiff.errors import InvalidArgumentError
from vistiff.experiments import _groove_sweep, groove
from vistiff.tasks.groove import Groove


@pytest.fixture(scope="module")
def result(tmp_path_factory) -> tuple[dict, object]:
    out = tmp_path_factory.mktemp("groove")
    with capture_figures() as figures:
        groove.run(out, quick=True, show_progress=False)
    return json.loads((out / "metrics.json").read_text()), out, figures


def test_reproduction_succeeds_at_three_speeds_and_after_the_stop(result) -> None:
    rep = result[0]["reproduction"]
    assert rep["success"] and len(rep["cycles_reaching_fixation"]) >= 3
    assert rep["stop_drift_m"] < 0.001  # Ω = 0: the robot stays put during the stop
    assert rep["position_rmse_m"] < 0.01  # at every speed


def test_the_headline_uses_the_reactive_teacher_and_online_rls(result) -> None:
    m = result[0]
    assert m["teacher"] == "reactive" and m["learning"] == "rls"


def test_the_sweep_has_six_log_spaced_stiffnesses_across_the_range(result) -> None:
    k = np.array([e["stiffness"] for e in result[0]["constant_sweep"]])
    assert len(k) >= 6 and np.all(np.diff(k) > 0)
    np.testing.assert_allclose(np.diff(np.log(k)), np.log(k[1] / k[0]), rtol=1e-9)
    assert k[-1] == Groove.stiffness_range[1] and k[0] <= 0.05 * k[-1]


def test_every_profile_reports_the_same_keys_over_the_same_trials(result) -> None:
    m = result[0]
    n = len(m["trials"])
    for e in [m["learned"], m["variability"], *m["constant_sweep"]]:
        assert {"stiffness", "success", "fixation_error", "peak_force"} <= e.keys()
        assert e["trials"] == n == len(e["outcomes"])
        assert e["success"] == pytest.approx(np.mean([o["success"] for o in e["outcomes"]]))
        assert e["peak_force"] == pytest.approx(np.mean([o["peak_force"]
                                                         for o in e["outcomes"]]))


def test_displacements_are_randomised_in_size_and_direction(result) -> None:
    d = np.array(result[0]["trials"])
    size = np.linalg.norm(d[:, :2], axis=1)
    assert np.all(d[:, 2] == 0.0)
    assert np.all((size >= 0.005) & (size <= 0.015))
    angles = np.arctan2(d[:, 1], d[:, 0])
    assert np.ptp(angles) > 0.5  # not one direction
    assert groove.TRIALS["full"] >= 10


def test_the_sustained_force_is_at_least_the_spring_force_of_the_lateral_offset(result) -> None:
    """A lateral shift d_y beyond half the clearance c leaves the target K(|d_y| − c/2) from
    where the wall holds the bolt: the quasi-static lateral force (independent of the sim)."""
    m = result[0]
    half_clearance = 0.0015
    for e in m["constant_sweep"]:
        for d, o in zip(m["trials"], e["outcomes"], strict=True):
            spring = e["stiffness"] * max(abs(d[1]) - half_clearance, 0.0)
            assert o["peak_force"] >= 0.7 * spring


def test_the_report_verdict_agrees_with_the_numbers(result) -> None:
    m, out, _ = result
    lr = m["learned"]
    dominating = [e["stiffness"] for e in m["constant_sweep"]
                  if e["success"] >= lr["success"] and e["peak_force"] <= lr["peak_force"]]
    assert m["dominated_by"] == dominating
    report = (out / "report.md").read_text()
    if dominating:
        assert "the learned profile is dominated" in report
        for k in dominating:
            assert f"{k:.3g} N/m (success rate" in report
    else:
        assert "the learned profile is not dominated" in report
    assert "paper's finding" not in report


def test_the_report_compares_the_variability_stiffness_as_measured(result) -> None:
    m, out, _ = result
    g = m["stiffness_in_groove_N_per_m"]
    word = "stiffer" if g["variability"] > g["demonstrated"] else "more compliant"
    assert f"the variability method is {word} there" in (out / "report.md").read_text()


def test_a_jammed_trial_is_a_miss_with_the_bolt_left_behind_its_target(result) -> None:
    for e in result[0]["constant_sweep"]:
        for o in e["outcomes"]:
            assert o["jammed"] == (not o["success"] and o["lead"] > Groove.tolerance)


def test_the_figures_plot_the_runs(result) -> None:
    """Against the paper's setup (periods 6/10/18 s and a stop, stiffness 0-2000 N/m) and the
    sweep in metrics.json."""
    m, out, figures = result
    freq, _, _, k_rep = figures["reproduction.png"].axes
    hz = np.unique(np.round(freq.lines[0].get_ydata(), 9))
    np.testing.assert_allclose(hz, [0.0, 1 / 18, 1 / 10, 1 / 6])
    k_demo = figures["demonstration.png"].axes[2].lines[0].get_ydata()
    for k in (k_demo, k_rep.lines[0].get_ydata()):
        assert np.all((k >= 0) & (k <= 2000.0 + 1e-9)) and np.ptp(k) > 100.0
    success = figures["perturbation.png"].axes[0]
    sweep = m["constant_sweep"]
    line = success.lines[0]  # the constant sweep's errorbar line
    np.testing.assert_allclose(np.asarray(line.get_xdata(), float),
                               [e["peak_force"] for e in sweep])
    np.testing.assert_allclose(np.asarray(line.get_ydata(), float),
                               [e["success"] for e in sweep])
    assert (out / "skill.npz").exists()


@pytest.mark.parametrize("kwargs", [{"teacher": "tutor"}, {"learning": "gmm"}])
def test_unknown_options_are_refused(tmp_path, kwargs) -> None:
    with pytest.raises(InvalidArgumentError, match=next(iter(kwargs))):
        groove.run(tmp_path, quick=True, show_progress=False, **kwargs)


def test_trials_draw_the_documented_displacement_range() -> None:
    trials = _groove_sweep.draw_trials(200, np.random.default_rng(0))
    size = np.array([np.linalg.norm(t.displacement) for t in trials])
    assert size.min() >= 0.005 and size.max() <= 0.015 and np.ptp(size) > 0.008


def test_the_calibrated_skill_survives_the_default_plant_mismatch(result) -> None:
    """The learned skill, replayed on a plant with the default mismatch set (heavier links,
    an unmodelled payload, joint friction, latency, F/T errors), reaches the fixation point
    once the load calibration has measured what the model does not know."""
    from vistiff.backends import SimBackend
    from vistiff.backends.play import producer
    from vistiff.backends.safety import SafetyLayer
    from vistiff.skills import load_skill
    from vistiff.tasks.mismatch import DEFAULT

    _, out, _ = result
    backend = SimBackend("groove", seed=0, plant=DEFAULT)
    make = producer(load_skill(out / "skill.npz"), backend.control_period, calibrate=True)
    reached = []

    def watch(state):
        reached.append(backend.task.success())
        return make(state)

    with backend:
        SafetyLayer(backend).run(watch, 11.0)
    assert any(reached)
    # What the probe measured is the plant's extra weight, upwards: links +10 % and the
    # 0.5 kg payload (4.9 N) at this pose.
    assert 0.5 * 9.81 < make.offset.force[2] < 20.0
