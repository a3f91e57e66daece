"""End to end: the sEMG teacher's demonstrations, the dual-stage GMR, and the learned profile
against a constant-stiffness sweep on randomised bars (quick mode)."""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import capture_figures

from vistiff.data import load_demos
from vistiff.experiments import cut
from vistiff.tasks.cut import BOARD_TOP


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    out = tmp_path_factory.mktemp("cut")
    with capture_figures() as figures:
        cut.run(out, quick=True, show_progress=False)
    metrics = json.loads((out / "metrics.json").read_text())
    return metrics, out, figures


def test_every_row_runs_on_the_same_randomised_bars(result) -> None:
    m, _, _ = result
    rows = [m["learned"], *m["constant_sweep"]]
    bars = [[(o["seed"], o["thickness"], o["toughness"]) for o in r["outcomes"]] for r in rows]
    assert all(b == bars[0] for b in bars)
    assert len(bars[0]) == len(m["trial_seeds"]) >= 3
    assert len({b[1] for b in bars[0]}) == len(bars[0])  # thickness differs per bar
    assert len({b[2] for b in bars[0]}) == len(bars[0])  # and toughness
    demo_bars = {o["seed"] for o in m["demo_outcomes"]}
    assert demo_bars.isdisjoint(m["trial_seeds"])  # the trials are bars it never saw
    for o in rows[0]["outcomes"]:
        assert o["threshold"] == pytest.approx(o["toughness"] * o["thickness"])
    assert cut.COUNTS["full"][1] >= 20


def test_demo_cut_through_is_read_from_the_material(result) -> None:
    """The edge can only go below the board's surface (into the slot) once the bar is
    severed: a demonstration cut through iff its recorded TCP went below the surface."""
    m, out, _ = result
    demos = load_demos(out / "demos.h5")
    below = [bool(d["tcp_pos"][:, 2].min() < BOARD_TOP - 0.002) for d in demos]
    assert m["demo_cut_through"] == below
    assert any(below)


def test_plunge_and_force_recomputed_from_the_plotted_trajectory(result) -> None:
    """The first bar's plunge (depth of the edge under the bar's bottom after it was
    severed) and peak force, from the time series the reproduction figure plots."""
    m, _, figures = result
    force, _, stiffness, height = figures["cut_reproduction.png"].axes
    o = m["learned"]["outcomes"][0]
    t, z = height.lines[0].get_xdata(), height.lines[0].get_ydata() / 100.0
    if o["success"]:
        assert o["plunge_after_breakthrough"] == pytest.approx(-z[t >= o["severed_at"]].min())
        assert z[t < o["severed_at"]].min() > -0.002  # held above the slot until severed
    else:
        assert np.isnan(o["plunge_after_breakthrough"])
    sampled = force.lines[0].get_ydata().max()  # 100 Hz samples of the 1 kHz force
    assert 0.7 * o["peak_force"] <= sampled <= o["peak_force"] + 1e-9
    k = stiffness.lines[0].get_ydata()
    assert k.max() == pytest.approx(o["max_stiffness"])
    assert k.max() > cut.K_MIN + 500  # the sEMG-learned profile stiffens in the material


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


def test_the_sweep_and_its_verdicts_follow_from_the_numbers(result) -> None:
    m, out, figures = result
    sweep, lr = m["constant_sweep"], m["learned"]
    k = np.array([e["stiffness"] for e in sweep])
    assert len(k) >= 6
    np.testing.assert_allclose(np.diff(np.log(k)), np.log(k[1] / k[0]), rtol=1e-9)
    assert (k[0], k[-1]) == (cut.K_MIN, cut.K_MAX)
    for e in [lr, *sweep]:
        peaks = [o["peak_force"] for o in e["outcomes"]]
        assert e["peak_force"] == pytest.approx(np.mean(peaks))
        assert e["peak_force_std"] == pytest.approx(np.std(peaks))
        assert e["success"] == pytest.approx(np.mean([o["success"] for o in e["outcomes"]]))
        for o in e["outcomes"]:
            assert o["success"] == (o["remaining_depth"] < 5e-4)
    full = [e["stiffness"] for e in sweep if all(o["success"] for o in e["outcomes"])]
    assert m["smallest_cutting_constant"] == (min(full) if full else None)
    assert m["dominated_by"] == [e["stiffness"] for e in sweep if e["success"] >= lr["success"]
                                 and e["peak_force"] <= lr["peak_force"]]
    report = (out / "report.md").read_text()
    assert ("the learned profile is dominated" in report) == bool(m["dominated_by"])
    ax = figures["cut_tradeoff.png"].axes[0]
    np.testing.assert_allclose(ax.lines[0].get_xdata(), [e["peak_force"] for e in sweep])
    np.testing.assert_allclose(ax.lines[1].get_xdata(), [lr["peak_force"]])


def test_the_claim_is_recomputed_from_the_bars(result) -> None:
    """Learned vs the smallest constant that cut every bar: same bars, plunge, peak force."""
    m, out, _ = result
    c, report = m["claim"], (out / "report.md").read_text()
    if m["smallest_cutting_constant"] is None:
        assert not c["testable"] and "cannot be tested" in report
        return
    ref = next(e for e in m["constant_sweep"] if e["stiffness"] == m["smallest_cutting_constant"])
    learned = m["learned"]["outcomes"]
    assert c["learned_cuts_same_seeds"] == all(o["success"] for o in learned)
    held = c["learned_cuts_same_seeds"]
    for key in ("plunge_after_breakthrough", "peak_force"):
        a = np.mean([o[key] for o in learned])
        b = np.mean([o[key] for o in ref["outcomes"]])
        if held:
            assert c[key]["learned"][0] == pytest.approx(a)
        assert c[key]["constant"][0] == pytest.approx(b)
        held = held and a < b
    assert c["holds"] == held
    assert ("The claim holds" in report) == held
    assert ("The claim does not hold" in report) == (not held)
