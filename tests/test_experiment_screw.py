"""End to end: the instructed teacher teaches the screw, a DMP learns the ratchet cycle and
drives the screw alone, waiting at each seat; every stage scored for the learned
rotational stiffness, the paper's schedule and constant ones on misaligned slots, and
the seating-stiffness ablation."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import capture_figures, check_verdicts, overlapping_labels

import vistiff
from vistiff.experiments import _screw_trials, screw

pytestmark = pytest.mark.slow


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
    panels = figures["trials.png"].axes
    for ax, axis in zip(panels, metrics["axes"], strict=False):
        np.testing.assert_allclose(ax.lines[0].get_xdata(),
                                   [e["stiffness"] for e in metrics["constant_sweep"]])
        np.testing.assert_allclose(np.asarray(ax.lines[0].get_ydata(), float),
                                   [e[axis["name"]]["mean"] for e in metrics["constant_sweep"]])


def test_the_instructed_teacher_demonstrated_low_to_seat_and_high_to_turn(result) -> None:
    """The learned rotational stiffness over the cycle (the skill file's DMP rolled out):
    off while seating, high while turning (paper §3.2), against the instructed levels."""
    from vistiff.skills import load_skill
    from vistiff.teach import LEVELS

    _, out, _ = result
    dmp = load_skill(out / "skill.npz")
    t = np.linspace(0.0, screw.PERIOD, 500, endpoint=False)
    k = np.clip(dmp.rollout(t)[:, 4], *screw.K_ROT)
    frac = t / screw.PERIOD
    # Where the skill waits for the seat the finger has long reached the stop (0.25 s lag
    # from the turn back at 45 Nm/rad); the turn's mean is well above half the high level.
    seat = k[np.searchsorted(frac, _screw_trials.GATE)]
    turn = k[(frac > _screw_trials.SEAT_END + 0.1) & (frac < _screw_trials.TURN_END)].mean()
    assert seat < LEVELS["low"] * screw.K_ROT[1] < LEVELS["high"] * screw.K_ROT[1] / 2 < turn


def test_every_profile_scores_every_axis_and_the_verdicts_follow(result) -> None:
    m = result[0]
    check_verdicts(m, _screw_trials.AXES)
    assert len(m["misalignments"]) == m["trials"] == screw.MODES["quick"]["trials"]
    assert np.all(np.abs(m["misalignments"]) <= _screw_trials.MISALIGN)
    names = {"learned", "paper_schedule"} | {e["name"] for e in m["constant_sweep"]}
    assert set(m["outcomes"]) == names
    for rows in m["outcomes"].values():
        assert [r["misalignment"] for r in rows] == m["misalignments"]  # the same slots
        for r in rows:
            assert r["success"] == float(r["depth"] >= 1000 * m["reproduction"][
                "target_depth_m"] - 1e-9)
            assert 0.0 <= r["seat_time"] <= _screw_trials.SEAT_TIMEOUT
    assert {d["profile"] for d in m["paper_baseline"].values()} == {"constant_50",
                                                                     "paper_schedule"}
    # The paper's claim without the teacher: its schedule against the constant 50 Nm/rad.
    claim = m["paper_schedule_vs_constant"]
    for n, p in claim["axes"].items():
        diff = [c[n] - s[n] for c, s in zip(m["outcomes"]["constant_50"],
                                            m["outcomes"]["paper_schedule"], strict=True)]
        better = next(a.better for a in _screw_trials.AXES if a.name == n)
        assert p["mean"] == pytest.approx(np.mean(diff) * (1 if better == "higher" else -1))


def test_the_sweep_has_six_log_spaced_constants_up_to_the_range(result) -> None:
    k = np.array([e["stiffness"] for e in result[0]["constant_sweep"]])
    assert len(k) >= 6
    np.testing.assert_allclose(np.diff(np.log(k)), np.log(k[1] / k[0]), rtol=1e-9)
    assert k[-1] == screw.K_ROT[1] and k[0] <= 0.05 * k[-1]


def test_a_compliant_constant_cannot_turn_the_screw_against_its_driving_torque(result) -> None:
    """At 0.5 Nm/rad the 0.3 Nm driving torque needs a 0.6 rad lag: the stiffest constant
    drives the screw much further."""
    sweep = result[0]["constant_sweep"]
    assert sweep[0]["depth"]["mean"] < 0.5 * sweep[-1]["depth"]["mean"]


def test_the_paper_schedule_is_zero_to_seat_and_withdraw_fifty_to_turn() -> None:
    f = _screw_trials.paper_schedule
    assert [f(x) for x in (0.0, 0.2, 0.3, 0.6, 0.65, 0.8, 0.99)] == [0, 0, 50, 50, 0, 50, 50]


def test_the_waits_are_cut_from_the_demonstration_on_the_plan_clock() -> None:
    """Samples inside a wait are dropped; later ones move back by the waits before them."""
    t = np.arange(0.0, 10.0, 0.5)
    plan, keep = screw.plan_time(t, [[2.0, 3.0], [6.0, 6.5]])
    assert not keep[(t >= 2.0) & (t <= 3.0)].any() and not keep[(t >= 6.0) & (t <= 6.5)].any()
    np.testing.assert_allclose(plan, np.where(t[keep] > 6.5, t[keep] - 1.5,
                                              np.where(t[keep] > 3.0, t[keep] - 1.0, t[keep])))


def test_the_skill_waits_for_the_seat_and_a_stiff_tool_cannot_turn_into_a_far_slot(
        result) -> None:
    """The phase stops at the end of the press. With the slot where it was taught the
    blade drops in at once; turned by 0.3 rad (beyond the blade's ±0.16 rad play) a tool
    held at 50 Nm/rad cannot follow the chamfers (50 × 0.14 rad ≫ their ≈ 0.06 Nm), never
    seats and waits the whole timeout."""
    from vistiff.skills import load_skill

    _, out, _ = result
    dmp = load_skill(out / "skill.npz")
    yaw = vistiff.make("screw", seed=0).head_yaw
    aligned = _screw_trials.run_trial(0, yaw, 0.0, dmp, 1, 50.0)
    assert aligned["seat_seated"] == 1.0 and aligned["seat_time"] < 0.3
    far = _screw_trials.run_trial(0, yaw, 0.3, dmp, 1, 50.0)
    assert far["seat_seated"] == 0.0 and far["seat_time"] == _screw_trials.SEAT_TIMEOUT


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
        assert all(r["seated"] or r["seat_time"] >= _screw_trials.SEAT_TIMEOUT - 0.011
                   for r in records)  # pressed until seated or the timeout
        assert e["depth"] == pytest.approx(np.mean([r["depth"] for r in records]))
    lo, hi = rows[0]["success_rate"], rows[-1]["success_rate"]
    se = np.sqrt((lo * (1 - lo) + hi * (1 - hi)) / len(first))
    verdict = ("compliant seating succeeded more often" if lo - hi > 2 * se else
               "stiff seating succeeded more often" if hi - lo > 2 * se else "no effect shown")
    line = next(x for x in (out / "report.md").read_text().splitlines()
                if x.startswith("Seating at"))
    assert verdict in line and f"{lo:.2f}" in line and f"{hi:.2f}" in line


@pytest.mark.parametrize("kwargs", [{"teacher": "puppet"}, {"workers": 0}, {"seed": -2}])
def test_bad_options_are_refused_by_name_before_anything_runs(tmp_path, kwargs) -> None:
    with pytest.raises(ValueError, match=next(iter(kwargs))):
        screw.run(tmp_path / "never", quick=True, show_progress=False, **kwargs)
    assert not (tmp_path / "never").exists()


def test_the_command_line_summary_prints_every_profile(result, monkeypatch) -> None:
    from vistiff.cli import experiment as cli

    m, out, _ = result
    monkeypatch.setattr(screw, "run", lambda *args, **kwargs: m)
    with cli.console.capture() as captured:
        cli._experiment_screw(out, True, 0, False)
    text = " ".join(captured.get().split())
    assert "seat_time [s]" in text and "Seating at" in text
    assert all(name in text for name in m["profiles"])


def test_dry_wrist_friction_stops_the_chamfers_turning_a_compliant_tool() -> None:
    """The chamfers turn a 0 Nm/rad tool into a slot 0.3 rad away (beyond the blade's play)
    with a torque of about 12 N × tan 45° × 5 mm ≈ 0.06 Nm. Dry friction of 0.57 Nm per
    joint, Gaz et al.'s (2019) identified Coulomb term of the Panda's joint 7 (0.30-0.84 Nm
    on joints 5-7), is ten times that: uncompensated, the tool never seats."""
    from vistiff.tasks.mismatch import PlantMismatch

    free = _screw_trials.seating_trial(vistiff.make("screw", seed=0), 0.0, 0.3)
    stuck = _screw_trials.seating_trial(
        vistiff.make("screw", seed=0, plant=PlantMismatch(joint_friction_nm=0.57)), 0.0, 0.3)
    assert free["seated"] and free["seat_time"] < _screw_trials.SEAT_TIMEOUT
    assert not stuck["seated"] and stuck["seat_time"] >= _screw_trials.SEAT_TIMEOUT - 0.011


def test_no_figure_overlaps_its_labels(result) -> None:
    figures = result[2]
    assert figures
    overlaps = {name: overlapping_labels(fig) for name, fig in figures.items()}
    assert overlaps == dict.fromkeys(figures, [])
