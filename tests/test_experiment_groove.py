"""End to end: the groove experiment (quick). The tests check what the simulation measured
against independent computations, not the paper's conclusion."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import capture_figures, check_verdicts, overlapping_labels

import vistiff
from vistiff.errors import InvalidArgumentError
from vistiff.experiments import _groove_trials, groove
from vistiff.tasks.groove import Groove

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def result(tmp_path_factory) -> tuple[dict, object]:
    out = tmp_path_factory.mktemp("groove")
    with capture_figures() as figures:
        groove.run(out, quick=True, show_progress=False)
    return json.loads((out / "metrics.json").read_text()), out, figures


def test_reproduction_succeeds_at_three_speeds_and_after_the_stop(result) -> None:
    rep = result[0]["reproduction"]
    assert rep["success"] and len(rep["cycles_reaching_fixation"]) >= 3
    # Ω = 0 freezes the target; the TCP only settles towards it (a spring and friction).
    assert rep["stop_target_drift_m"] < 1e-9
    start, end = rep["stop_error_m"]
    assert end <= start and rep["stop_tcp_motion_m"] <= start - end + 0.001
    assert rep["position_rmse_m"] < 0.015  # at every speed


def test_the_headline_uses_the_instructed_teacher_and_online_rls(result) -> None:
    m = result[0]
    assert m["teacher"] == "instructed" and m["learning"] == "rls"


def test_the_sweep_is_log_spaced_across_the_range_and_keeps_the_paper_preset() -> None:
    for quick in (False, True):
        k = np.array(groove.sweep_for(quick))
        assert np.all(np.diff(k) > 0) and k[-1] == Groove.stiffness_range[1]
        np.testing.assert_allclose(np.diff(np.log(k)), np.log(k[1] / k[0]), rtol=1e-9)
    assert len(groove.sweep_for(False)) == 6 and groove.sweep_for(False)[0] <= 100.0
    assert groove.TRIALS["full"] >= 20


def test_metrics_hold_every_axis_for_every_profile_over_the_same_trials(result) -> None:
    """Each profile's mean is the mean of its per-trial outcomes (recomputed here), and
    every trial of every profile scores every axis."""
    m = result[0]
    names = [a["name"] for a in m["axes"]]
    assert names == [a.name for a in _groove_trials.AXES]
    assert all(a["better"] in ("higher", "lower") and a["unit"] for a in m["axes"])
    sweep = {e["name"] for e in m["constant_sweep"]}
    assert set(m["outcomes"]) == {"learned", "variability"} | sweep == set(m["profiles"])
    assert set(m["dominance"]) == sweep
    for name, rows in m["outcomes"].items():
        assert len(rows) == m["trials"] == len(m["trial_draws"])
        for n in names:
            v = np.array([r[n] for r in rows])
            s = m["profiles"][name][n]
            assert s["mean"] == pytest.approx(v.mean())
            assert v.min() - 1e-9 <= s["low"] <= s["mean"] <= s["high"] <= v.max() + 1e-9
    assert m["learned"] == m["profiles"]["learned"]


def test_every_verdict_follows_from_the_paired_differences(result) -> None:
    """The per-axis advantage is the mean trial-by-trial difference (recomputed here,
    oriented by the axis), its interval lies within the differences' range, and the
    verdict is what the interval and the margin say."""
    m = result[0]
    check_verdicts(m, _groove_trials.AXES)
    assert {p["profile"] for p in m["paper_baseline"].values()} == {"constant_2000",
                                                                     "variability"}


def test_the_report_states_the_computed_verdicts(result) -> None:
    m, out, _ = result
    report = (out / "report.md").read_text()
    for d in m["dominance"].values():
        assert f"Against constant {d['stiffness']:.0f} N/m: " in report
        wins = ", ".join(d["learned_wins"]) if d["learned_wins"] else "none"
        assert f"N/m: the learned profile wins on {wins};" in report
    if any(d["dominates"] for d in m["dominance"].values()):
        assert "dominate the learned profile" in report
    else:
        assert "No constant stiffness dominates the learned profile" in report
    assert "paper's finding" not in report


def test_the_report_compares_the_variability_stiffness_as_measured(result) -> None:
    m, out, _ = result
    g = m["stiffness_in_groove_N_per_m"]
    word = "stiffer" if g["variability"] > g["demonstrated"] else "more compliant"
    assert f"the variability method is {word} there" in (out / "report.md").read_text()


def test_the_instructed_teacher_demonstrated_the_three_segments(result) -> None:
    """Stiff in the air, lower to insert, compliant in the groove (paper §3.1): the
    learned profile's mean per segment, against the instructed levels of the range."""
    s = result[0]["stiffness_by_segment"]["learned"]
    assert s["air"] > s["insertion"] > s["groove"]
    assert s["groove"] < 0.25 * Groove.stiffness_range[1]
    assert s["air"] > 0.8 * Groove.stiffness_range[1]


def test_trials_are_randomised_within_the_documented_ranges(result) -> None:
    draws = result[0]["trial_draws"]
    many = _groove_trials.draw_trials(200, np.random.default_rng(0))
    for t in [*many, *(_groove_trials.Trial(d["push_phase"], d["push_direction"],
                                            np.array(d["insert_offset"]),
                                            np.array(d["slide_displacement"]))
                       for d in draws)]:
        assert _groove_trials.PUSH_PHASE[0] <= t.push_phase <= _groove_trials.PUSH_PHASE[1]
        assert t.insert_offset[2] == t.slide_displacement[2] == 0.0
        assert np.linalg.norm(t.insert_offset) <= _groove_trials.INSERT_OFFSET[1] + 1e-12
        assert 0.005 <= np.linalg.norm(t.slide_displacement) <= 0.015
    # The push ends inside the air segment at the slowest phase rate.
    assert (_groove_trials.PUSH_PHASE[1] + _groove_trials.PUSH_TIME / groove.DEMO_PERIOD
            < _groove_trials.AIR_END)
    sizes = np.array([np.linalg.norm(t.slide_displacement) for t in many])
    assert np.ptp(sizes) > 0.008
    angles = np.array([t.push_direction for t in many])
    assert np.ptp(angles) > 5.0


def test_the_sustained_slide_force_is_at_least_the_spring_force_of_the_offset(result) -> None:
    """A lateral shift d_y beyond half the clearance c leaves the target K(|d_y| − c/2) from
    where the wall holds the bolt: the quasi-static lateral force (independent of the sim)."""
    m = result[0]
    half_clearance = 0.0015
    for e in m["constant_sweep"]:
        for d, o in zip(m["trial_draws"], m["outcomes"][e["name"]], strict=True):
            spring = e["stiffness"] * max(abs(d["slide_displacement"][1]) - half_clearance, 0.0)
            assert o["slide_force"] >= 0.7 * spring


def test_the_insertion_impact_follows_the_speed_at_contact(result) -> None:
    """The explanation the docs give for the impact axis: the peak force at insertion grows
    with the TCP's speed at contact onset (an inertial impact), across every trial of every
    profile; a stiffer arm follows the path's deceleration and arrives slower."""
    from scipy.stats import spearmanr

    rows = [r for rows in result[0]["outcomes"].values() for r in rows]
    rho = spearmanr([r["insert_contact_speed"] for r in rows],
                    [r["insert_impact"] for r in rows]).statistic
    assert rho > 0.5


def test_a_jammed_trial_is_a_miss_with_the_bolt_left_behind_its_target(result) -> None:
    for rows in result[0]["outcomes"].values():
        for o in rows:
            assert o["slide_jammed"] == float(not o["slide_success"]
                                              and o["slide_lead"] > Groove.tolerance)


def test_the_figures_plot_the_runs(result) -> None:
    """Against the paper's setup (periods 6/10/18 s and a stop, stiffness 0-2000 N/m) and the
    axes in metrics.json."""
    m, out, figures = result
    freq, _, _, k_rep = figures["reproduction.png"].axes
    hz = np.unique(np.round(freq.lines[0].get_ydata(), 9))
    np.testing.assert_allclose(hz, [0.0, 1 / 18, 1 / 10, 1 / 6])
    k_demo = figures["demonstration.png"].axes[2].lines[0].get_ydata()
    for k in (k_demo, k_rep.lines[0].get_ydata()):
        assert np.all((k >= 0) & (k <= 2000.0 + 1e-9)) and np.ptp(k) > 100.0
    panels = figures["trials.png"].axes
    for ax, axis in zip(panels, m["axes"], strict=False):
        line = ax.lines[0]  # the constant sweep's errorbar line
        np.testing.assert_allclose(np.asarray(line.get_xdata(), float),
                                   [e["stiffness"] for e in m["constant_sweep"]])
        np.testing.assert_allclose(np.asarray(line.get_ydata(), float),
                                   [e[axis["name"]]["mean"] for e in m["constant_sweep"]])
    assert (out / "skill.npz").exists()


@pytest.mark.parametrize("kwargs", [{"teacher": "tutor"}, {"learning": "gmm"},
                                    {"workers": 0}, {"seed": -1}])
def test_unknown_options_are_refused_before_anything_runs(tmp_path, kwargs) -> None:
    out = tmp_path / "never"
    with pytest.raises(InvalidArgumentError, match=next(iter(kwargs))):
        groove.run(out, quick=True, show_progress=False, **kwargs)
    assert not out.exists()


def _replay_shortfall(out, plant) -> tuple[float, object]:
    """Replay the skill file through the safety layer on ``plant`` with the load
    calibration; the closest the bolt came to the fixation point (m) and the producer."""
    from vistiff.backends import SimBackend
    from vistiff.backends.play import producer
    from vistiff.backends.safety import SafetyLayer
    from vistiff.skills import load_skill

    backend = SimBackend("groove", seed=0, plant=plant)
    make = producer(load_skill(out / "skill.npz"), backend.control_period, calibrate=True)
    closest = []

    def watch(state):
        closest.append(backend.task.task_metrics()["distance_to_fixation"])
        return make(state)

    with backend:
        SafetyLayer(backend).run(watch, 11.0)
    return min(closest), make


def _friction_force_along_groove(plant) -> float:
    """The TCP force (N) the joints' added dry friction resists when the bolt slides along
    the groove (world x): Σ φ_i |q̇_i| per unit TCP speed, q̇ = J⁺ ẋ (virtual power)."""
    import mujoco

    from vistiff.frames import TOOL_DOWN
    from vistiff.tasks.expert import move_to

    task = vistiff.make("groove", seed=0)
    move_to(task, task.fixation_point() + [-0.02, 0.0, 0.0], TOOL_DOWN,
            np.array([2000.0] * 3 + [200.0] * 3))
    jacp, jacr = np.zeros((3, task.model.nv)), np.zeros((3, task.model.nv))
    mujoco.mj_jacSite(task.model, task.data, jacp, jacr, task.robot.tcp_id)
    qd = np.linalg.pinv(np.vstack((jacp, jacr))[:, :7]) @ np.array([1.0, 0, 0, 0, 0, 0])
    return float(plant.joint_friction_nm * np.abs(qd).sum())


def test_on_the_mismatched_plant_joint_friction_stops_the_compliant_bolt_short(result) -> None:
    """The skill file replayed on the default plant mismatch (heavier links, a payload,
    0.3 Nm joint friction, latency, F/T errors). The load calibration measures the extra
    weight; in the groove the learned stiffness is low, so the bolt stops where the spring
    force K·e no longer beats friction. The joints' friction alone adds a shortfall of
    about F_friction / K (within a factor 2), F_friction from the kinematics."""
    import dataclasses

    from vistiff.tasks.mismatch import DEFAULT

    m, out, _ = result
    with_friction, make = _replay_shortfall(out, DEFAULT)
    # What the probe measured is the plant's extra weight, upwards: links +10 % and the
    # 0.5 kg payload (4.9 N) at this pose.
    assert 0.5 * 9.81 < make.offset.force[2] < 20.0
    without, _ = _replay_shortfall(out, dataclasses.replace(DEFAULT, joint_friction_nm=0.0))
    predicted = _friction_force_along_groove(DEFAULT) / m["stiffness_by_segment"]["learned"][
        "groove"]
    assert 0.5 * predicted < with_friction - without < 2.0 * predicted


def _path_motion(end: float = 0.32) -> _groove_trials.Motion:
    """The teacher's intended cycle (min-jerk between the paper's waypoints), as the
    trials' motion: independent of any learning."""
    from vistiff.teach import StiffnessInterface, VirtualTutor, groove_strategy

    phases = groove_strategy(vistiff.make("groove", seed=0), groove.DEMO_PERIOD,
                             depth=groove.PRESS_DEPTH)
    tutor = VirtualTutor(phases, StiffnessInterface(), np.random.default_rng(0))
    tutor.reset(phases[-1].pos)
    t = np.arange(1, int(end * groove.DEMO_PERIOD / 0.001) + 1) * 0.001
    pos = np.array([tutor.intended(x)[0] for x in t])
    return _groove_trials.Motion(pos, np.zeros((t.size, 3)), t / groove.DEMO_PERIOD)


@pytest.fixture(scope="module")
def path_motion() -> _groove_trials.Motion:
    return _path_motion()


@pytest.mark.parametrize("k", [219.0, 2000.0])
def test_the_air_push_adds_at_most_its_static_deflection(path_motion, monkeypatch, k) -> None:
    """Under a force F a spring K yields F/K; the controller's damping (ζ = 1 for unit mass,
    ≈ 0.6 for the arm's few kg) overshoots that by at most ~15 %. So with the push the
    deviation exceeds the unpushed one, by no more than 1.3 F/K (triangle inequality)."""
    stiffness = np.full((path_motion.phase.size, 3), k)
    trial = _groove_trials.Trial(0.03, 1.0, np.zeros(3), np.zeros(3))
    pushed = _groove_trials._air(path_motion, stiffness, 0, trial)["air_deviation"]
    monkeypatch.setattr(_groove_trials, "PUSH_FORCE", 0.0)
    calm = _groove_trials._air(path_motion, stiffness, 0, trial)["air_deviation"]
    static = 1000.0 * 10.0 / k
    assert calm < pushed <= calm + 1.3 * static


def test_a_stiff_bolt_lands_on_the_wall_beyond_half_the_clearance(path_motion) -> None:
    """Geometry: the bolt (radius 8 mm) fits the groove with 1.5 mm to spare each side. At
    2000 N/m the tip tracks within a millimetre, so a 3 mm sideways shift of the base puts
    it on a wall and a shift along the groove does not."""
    stiffness = np.full((path_motion.phase.size, 3), 2000.0)
    for offset, inserted in (([0.0, 0.003, 0.0], 0.0), ([0.0, -0.003, 0.0], 0.0),
                             ([0.003, 0.0, 0.0], 1.0), ([0.0, 0.0, 0.0], 1.0)):
        trial = _groove_trials.Trial(0.03, 0.0, np.array(offset), np.zeros(3))
        out = _groove_trials._insert(path_motion, stiffness, 0, trial)
        assert out["insert_success"] == inserted
        assert out["insert_impact"] > _groove_trials.IMPACT_ONSET  # it touched something


def test_the_command_line_summary_prints_every_profile_and_the_paper_comparisons(
        result, monkeypatch) -> None:
    from vistiff.cli import experiment as cli

    m, out, _ = result
    monkeypatch.setattr(groove, "run", lambda *args, **kwargs: m)
    with cli.console.capture() as captured:
        cli._experiment_groove(out, True, 0, False)
    text = " ".join(captured.get().split())
    assert "air_deviation [mm]" in text  # units survive rich's markup
    assert all(name in text for name in m["profiles"])
    assert all(" ".join(label.split()) in text for label in m["paper_baseline"])


def test_no_figure_overlaps_its_labels(result) -> None:
    figures = result[2]
    assert figures
    overlaps = {name: overlapping_labels(fig) for name, fig in figures.items()}
    assert overlaps == dict.fromkeys(figures, [])
