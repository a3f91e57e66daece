"""End to end: the instructed sEMG teacher's demonstrations, the dual-stage GMR, and the
learned profile against a constant-stiffness sweep on randomised bars, every axis of the
paper's claim scored (quick mode)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import capture_figures, check_verdicts, overlapping_labels

from vistiff.data import load_demos
from vistiff.errors import InvalidArgumentError
from vistiff.experiments import _cut_trials as trials
from vistiff.experiments import cut
from vistiff.skills import load_skill
from vistiff.tasks.cut import BOARD_TOP, THRESHOLD

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("cut")
    with capture_figures() as figures:
        cut.run(out, quick=True, show_progress=False)
    metrics = json.loads((out / "metrics.json").read_text())
    return metrics, out, figures


def test_every_profile_runs_on_the_same_randomised_bars(result) -> None:
    m, _, _ = result
    rows = list(m["outcomes"].values())
    bars = [[(o["seed"], o["thickness"], o["toughness"]) for o in r] for r in rows]
    assert all(b == bars[0] for b in bars)
    assert len(bars[0]) == len(m["trial_seeds"]) == m["trials"] >= 3
    assert len({b[1] for b in bars[0]}) == len(bars[0])  # thickness differs per bar
    demo_bars = {o["seed"] for o in m["demo_outcomes"]}
    assert demo_bars.isdisjoint(m["trial_seeds"])  # the trials are bars it never saw
    for o in rows[0]:
        assert o["threshold"] == pytest.approx(o["toughness"] * o["thickness"])
        assert THRESHOLD[0] <= o["threshold"] <= THRESHOLD[1]
    assert cut.COUNTS["full"][1] >= 20
    assert [e["stiffness"] for e in m["constant_sweep"]] == list(cut.QUICK_SWEEP)
    assert cut.QUICK_SWEEP[0] == cut.K_MIN == 300.0 and cut.QUICK_SWEEP[-1] == cut.K_MAX


def test_the_verdicts_follow_from_the_trials(result) -> None:
    m, out, _ = result
    check_verdicts(m, trials.AXES)
    assert {a["name"]: a["better"] for a in m["axes"]} == {a.name: a.better for a in trials.AXES}
    (label, paper), = m["paper_baseline"].items()
    assert paper["profile"] == "constant_300" and "300 N/m" in label
    report = (out / "report.md").read_text()
    for d in m["dominance"].values():
        for key in ("learned_wins", "ties", "learned_loses"):
            assert set(d[key]) <= {a.name for a in trials.AXES}
    assert ("dominate the learned profile" in report) == any(
        d["dominates"] for d in m["dominance"].values())


def test_success_is_the_materials_depth_and_the_blade_then_rests_on_the_board(result) -> None:
    """A bar counts as cut through when less than 0.5 mm is left; on the solid board the
    first bar's plotted edge height stays within 2 mm of the surface after severing, and
    above what is left of the bar otherwise."""
    m, _, figures = result
    for rows in m["outcomes"].values():
        for o in rows:
            assert o["cut_success"] == float(o["remaining_depth"] < 0.5)
    height = figures["cut_reproduction.png"].axes[3]
    for line in height.lines:
        name = line.get_label().replace(" N/m", "").replace(" ", "_")
        o = m["outcomes"][name][0]
        t, z = line.get_xdata(), line.get_ydata() / 100.0
        if o["cut_success"]:
            assert np.all(np.abs(z[t >= o["severed_at"] + 0.2]) < 0.002)
        else:
            assert z.min() > o["remaining_depth"] / 1000.0 - 0.002


def test_the_forces_recomputed_from_the_plotted_trajectory(result) -> None:
    """The first bar: the 100 Hz force samples plotted against the 1 kHz axes (terminal
    mean over the last 0.5 s, the peaks bound the samples); the learned stiffness rises
    in the material and falls at the end."""
    m, _, figures = result
    force, _, stiffness, _ = figures["cut_reproduction.png"].axes
    for line, k_line in zip(force.lines, stiffness.lines, strict=True):
        name = line.get_label().replace(" N/m", "").replace(" ", "_")
        o = m["outcomes"][name][0]
        t, f = line.get_xdata(), line.get_ydata()
        assert f[t > t[-1] - trials.TERMINAL_WINDOW].mean() == pytest.approx(
            o["terminal_force"], rel=0.05, abs=0.2)
        severed = o["severed_at"] if o["severed_at"] is not None else np.inf
        assert f[t <= severed].max() <= o["cut_force"] + 1e-9
        after = (t > severed) & (t <= severed + trials.PLUNGE_WINDOW)
        assert f[after].max(initial=0.0) <= o["plunge_force"] + 1e-9
        if name == "learned":
            k = k_line.get_ydata()
            assert k.max() == pytest.approx(o["max_stiffness"])
            assert k.max() > cut.K_MIN + 500  # the sEMG-learned profile stiffens in the bar
            assert k[-1] < k.max() - 500  # and lets go at the end, as the teacher did


def test_the_obstacle_stands_on_the_learned_path_and_every_profile_meets_it(result) -> None:
    """The saved skill (moved onto the first bar) puts the learned target at the obstacle's
    centre at the drawn time; the box is touched in every trial of every profile."""
    m, out, _ = result
    skill = load_skill(out / "skill.npz")
    o = m["outcomes"]["learned"][0]
    s = o["obstacle_time"] / skill.duration
    np.testing.assert_allclose(skill.motion.predict(np.array([[s]]))[0][0],
                               o["obstacle_centre"], atol=1e-9)
    for rows in m["outcomes"].values():
        assert [r["obstacle_time"] for r in rows] == m["obstacle_times"]
        assert all(r["obstacle_touched"] for r in rows)
        assert all(trials.OBSTACLE_TIME[0] <= r["obstacle_time"] <= trials.OBSTACLE_TIME[1]
                   for r in rows)


def test_demonstrations_cut_at_the_papers_force_and_end_on_the_board(result) -> None:
    """From ``demos.h5``: the median force while the edge was in the bar, per demonstration,
    recomputed; a demonstration that cut through brought the edge within 2 mm of the board,
    one that did not stayed above what was left."""
    m, out, _ = result
    demos = load_demos(out / "demos.h5")
    f = m["demo_cutting_force"]
    for d, o, med in zip(demos, m["demo_outcomes"], f["median"], strict=True):
        top = BOARD_TOP + o["thickness"]
        end = o["severed_at"] if o["cut_through"] else np.inf
        inside = (d["tcp_pos"][:, 2] < top) & (d["time"] - d["time"][0] < end)
        assert med == pytest.approx(np.median(np.linalg.norm(d["wrench"][inside, :3], axis=1)))
        assert (d["tcp_pos"][:, 2].min() - BOARD_TOP < 0.002) == o["cut_through"]
    assert f["medians_in_paper_range"] == sum(5.0 <= x <= 14.0 for x in f["median"])
    assert any(o["cut_through"] for o in m["demo_outcomes"])


def test_stage_one_follows_the_demonstrations_near_the_material(result) -> None:
    """Within 5 cm of the lowest point (where contact and the stiffness stage act), the GMR
    mean of the motion lies within 1 cm of the demonstrations' spread."""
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


@pytest.mark.parametrize(("option", "value"), [("teacher", "scripted"), ("workers", 0),
                                               ("seed", -1)])
def test_bad_options_are_refused_by_name_before_anything_runs(tmp_path, option, value) -> None:
    out = tmp_path / "never"
    with pytest.raises(InvalidArgumentError, match=option):
        cut.run(out, quick=True, show_progress=False, **{option: value})
    assert not out.exists()


def test_no_figure_overlaps_its_labels(result) -> None:
    figures = result[2]
    assert figures
    overlaps = {name: overlapping_labels(fig) for name, fig in figures.items()}
    assert overlaps == dict.fromkeys(figures, [])
