"""End to end: holding a force through the impedance (paper §2.3), over independent trials."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import capture_figures, overlapping_labels

from vistiff.experiments import force

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("force")
    with capture_figures() as figures:
        metrics = force.run(out, quick=True, show_progress=False)
    return metrics, out, figures


def test_every_cell_has_independent_trials_summarised_by_their_mean_and_std(result) -> None:
    metrics, _, _ = result
    cells = metrics["cells"]
    assert {(c["stiffness"], c["force"]) for c in cells} == {
        (k, f) for k in force.STIFFNESS for f in force.QUICK_FORCES}
    for c in cells:
        assert c["n_trials"] == len(c["trials"]) >= 5
        for key in ("error_std_N", "error_mean_N", "error_rms_N", "fluctuation_std_N"):
            v = np.array([t[key] for t in c["trials"]])
            assert c[key]["mean"] == pytest.approx(v.mean())
            assert c[key]["std"] == pytest.approx(v.std(ddof=1))
        for t in c["trials"]:  # RMS² = bias² + std² of the same samples
            assert t["error_rms_N"] ** 2 == pytest.approx(
                t["error_mean_N"] ** 2 + t["error_std_N"] ** 2)
            assert 0 < t["fluctuation_std_N"] <= t["error_std_N"] * 1.01  # a part of it
    stds = [t["error_std_N"] for c in cells for t in c["trials"]]
    assert len(set(stds)) == len(stds)  # no two trials share a noise sequence


@pytest.mark.parametrize(("key", "what"), [
    ("fluctuation_std_N", "force fluctuation (std above 0.5 Hz)"),
    ("error_std_N", "whole force error's standard deviation")])
def test_the_reported_trend_is_the_fit_of_the_trials(result, key: str, what: str) -> None:
    metrics, out, _ = result
    logk = np.log(force.STIFFNESS)
    n = metrics["trials_per_cell"]
    slopes = []
    for f in force.QUICK_FORCES:
        row = {c["stiffness"]: c for c in metrics["cells"] if c["force"] == f}
        for t in range(n):
            y = np.log([row[k]["trials"][t][key] for k in force.STIFFNESS])
            slopes.append(np.polyfit(logk, y, 1)[0])
    mean, sd = np.mean(slopes), np.std(slopes, ddof=1)
    s = metrics["trend"][key]["slope_vs_stiffness"]
    assert (s["mean"], s["std"]) == (pytest.approx(mean), pytest.approx(sd))
    report = (out / "report.md").read_text()
    word = ("grows" if mean > 2 * sd else "falls" if mean < -2 * sd else "shows no clear trend")
    assert f"the {what} {word} with stiffness: log-log slope {mean:.2f} ± {sd:.2f}" in report
    for c in metrics["cells"]:
        e = c[key]
        assert f"{e['mean']:.3f} ± {e['std']:.3f}" in report


def test_the_figure_plots_the_trials_and_their_spread(result) -> None:
    metrics, _, figures = result
    left, right = figures["force.png"].axes
    assert len(left.lines) == len(force.STIFFNESS)
    cells = sorted(metrics["cells"], key=lambda c: c["stiffness"])
    line = right.lines[0]  # the errorbar's data line
    np.testing.assert_allclose(line.get_xdata(), [c["stiffness"] for c in cells])
    np.testing.assert_allclose(np.asarray(line.get_ydata(), dtype=float),
                               [c["fluctuation_std_N"]["mean"] for c in cells])
    from matplotlib.collections import PathCollection

    points = np.vstack([np.asarray(p.get_offsets(), dtype=float) for p in right.collections
                        if isinstance(p, PathCollection)])
    trials = [[c["stiffness"], t["fluctuation_std_N"]] for c in cells for t in c["trials"]]
    for xy in trials:
        assert np.any(np.all(np.isclose(points, xy), axis=1))


def test_on_the_plate_the_force_is_the_impedance_law() -> None:
    """While the plate stops the TCP, the force the sensor reads along z is the spring's
    K·(x_a − x_d): the TCP held above the target by the plate (eq. 17)."""
    k = 1000.0
    trace = force.hold_trial(k, 15.0, np.random.default_rng(7), quick=True)
    hold = trace["hold"]
    law = k * trace["pose_error"][hold, 2]
    measured = trace["force"][hold]
    assert np.corrcoef(law, measured)[0, 1] > 0.9
    assert np.mean(measured) == pytest.approx(np.mean(law), rel=0.05)
    assert np.mean(measured) == pytest.approx(15.0, abs=2.0)


def test_every_stiffness_runs_the_same_trials_and_the_verdicts_follow_from_them(result) -> None:
    """The paired comparison: each stiffness against 100 N/m, trial by trial (the same
    teacher noise), recomputed here from the cells' trials."""
    metrics, out, _ = result
    names = [a["name"] for a in metrics["axes"]]
    assert names == [a.name for a in force.AXES]
    by_k = {c["stiffness"]: c["trials"] for c in metrics["cells"]}
    ref = by_k[force.REFERENCE]
    for d in metrics["dominance"].values():
        rows = by_k[d["stiffness"]]
        for n, p in d["axes"].items():
            diff = np.array([r[n] - c[n] for r, c in zip(ref, rows, strict=True)])
            assert p["mean"] == pytest.approx(diff.mean())  # lower is better on every axis
            assert diff.min() - 1e-9 <= p["low"] <= p["high"] <= diff.max() + 1e-9
    (claim,) = metrics["paper_baseline"].values()
    assert claim["profile"] == f"constant_{force.STIFFNESS[-1]:.0f}"
    assert "A lower stiffness makes the force easier to hold?" in (out / "report.md").read_text()


def test_the_teacher_corrects_a_felt_force_with_its_own_time_constant() -> None:
    """Holding a felt force 2 N above its goal, the hand moves at 2 / (K̂ τ_c) m/s (K̂ the
    stiffness it perceives), so the force error would decay with τ_c at any stiffness; the
    fixed-gain option moves it at gain × 2 whatever K."""
    import vistiff
    from vistiff.teach import HUMAN, ForceSeekingTeacher, StiffnessInterface, TutorPhase

    for k in (100.0, 1000.0):
        iface = StiffnessInterface(k_min=(k, k, k, 0, 0, 0), k_max=(k, k, k, 0, 0, 0),
                                   offset=(0, 0, 0, 200.0, 200.0, 200.0))
        plate = vistiff.make("press", seed=0).data.mocap_pos[0].copy()
        for correction, rate in ((None, None), (0.002, 0.002 * 2.0)):
            teacher = ForceSeekingTeacher([TutorPhase(plate, 1.0, k)], iface,
                                          np.random.default_rng(0), goal_force=10.0,
                                          correction=correction)
            teacher.reset(plate)
            for i in range(400):
                teacher.feedback(np.array([0.0, 0.0, -12.0]))  # pressing 12 N
                teacher.read(i * 0.001, 0.001)
            expected = rate or 2.0 / (teacher.perceived_factor * k * HUMAN.force_correction_time)
            # Contact is felt after the feedback delay; from then on the offset grows linearly.
            moved = teacher.offset / (0.4 - teacher.delay)
            assert moved == pytest.approx(expected, rel=0.02)


def test_the_lag_of_a_soft_arm_in_free_air_is_not_taken_for_contact() -> None:
    """The rendered force K·e of an arm lagging its target is felt in free air too; with
    the surface it looks at, the teacher seeks its goal only once it also sees the tool
    there (after its reaction delay)."""
    from vistiff.teach import HUMAN, ForceSeekingTeacher, StiffnessInterface, TutorPhase

    iface = StiffnessInterface(k_min=(100.0,) * 3 + (0,) * 3, k_max=(100.0,) * 3 + (0,) * 3,
                               offset=(0, 0, 0, 200.0, 200.0, 200.0))
    surface = 0.13
    for height, seeks in ((0.03, False), (0.0, True)):
        tip = np.array([0.45, 0.0, surface + height])
        teacher = ForceSeekingTeacher([TutorPhase(tip, 1.0, 100.0)], iface,
                                      np.random.default_rng(0), goal_force=10.0,
                                      surface=surface)
        teacher.reset(tip)
        for i in range(500):
            teacher.feedback(np.array([0.0, 0.0, -5.0]))  # 5 N felt, as if pressing
            teacher.read(i * 0.001, 0.001)
            teacher.observe(tip, tip)
        assert teacher.in_contact == seeks and (teacher.offset != 0.0) == seeks
    assert HUMAN.visual_noise < 0.005  # the seen surface is off by less than NEAR, typically


def test_the_command_line_summary_prints_the_claim(result, monkeypatch) -> None:
    from vistiff.cli import experiment as cli

    metrics, out, _ = result
    monkeypatch.setattr(force, "run", lambda *args, **kwargs: metrics)
    with cli.console.capture() as captured:
        cli._experiment_force(out, True, 0, False)
    assert "100 N/m better on" in " ".join(captured.get().split())


@pytest.mark.parametrize("seed", [-1, 1.5, True])
def test_a_bad_seed_is_refused_by_name_before_anything_runs(tmp_path, seed) -> None:
    with pytest.raises(ValueError, match="seed"):
        force.run(tmp_path / "never", quick=True, show_progress=False, seed=seed)
    assert not (tmp_path / "never").exists()


def test_no_figure_overlaps_its_labels(result) -> None:
    figures = result[2]
    assert figures
    overlaps = {name: overlapping_labels(fig) for name, fig in figures.items()}
    assert overlaps == dict.fromkeys(figures, [])
