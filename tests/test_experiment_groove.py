"""End to end: the groove experiment (quick) shows the paper's findings."""

from __future__ import annotations

import json

import pytest

from vistiff.experiments import groove


@pytest.fixture(scope="module")
def result(tmp_path_factory) -> tuple[dict, object]:
    out = tmp_path_factory.mktemp("groove")
    return groove.run(out, quick=True, show_progress=False), out


def test_reproduction_succeeds_at_three_speeds_and_after_the_stop(result) -> None:
    metrics, _ = result
    rep = metrics["reproduction"]
    assert rep["success"] and len(rep["cycles_reaching_fixation"]) >= 3
    assert rep["stop_drift_m"] < 0.001  # Ω = 0: the robot stays put during the stop
    assert rep["position_rmse_m"] < 0.01  # at every speed


def test_demonstrated_stiffness_halves_the_displacement_force(result) -> None:
    p = result[0]["perturbation"]
    assert p["demonstrated"]["peak_force_N"] <= 0.5 * p["constant_high"]["peak_force_N"]


def test_variability_stiffness_is_high_in_the_groove(result) -> None:
    g = result[0]["stiffness_in_groove_N_per_m"]
    assert g["variability"] > 2 * g["demonstrated"]


def test_outputs_are_written(result) -> None:
    metrics, out = result
    assert json.loads((out / "metrics.json").read_text())["reproduction"]["success"]
    for png in ("demonstration.png", "reproduction.png", "perturbation.png"):
        assert (out / png).stat().st_size > 10_000
    assert "Groove" in (out / "report.md").read_text()


def test_the_calibrated_skill_survives_the_default_plant_mismatch(result) -> None:
    """The learned skill, replayed on a plant with the default mismatch set (heavier links,
    an unmodelled payload, joint friction, latency, F/T errors), reaches the fixation point
    once the load calibration has measured what the model does not know."""
    from vistiff.backends import SimBackend
    from vistiff.backends.play import producer
    from vistiff.backends.safety import SafetyLayer
    from vistiff.skills import load_skill
    from vistiff.tasks.mismatch import DEFAULT

    _, out = result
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
