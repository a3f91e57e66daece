"""End to end: holding a force through the impedance (paper §2.3)."""

from __future__ import annotations

from vistiff.experiments import force


def test_force_error_spread_grows_with_commanded_stiffness(tmp_path) -> None:
    metrics = force.run(tmp_path, quick=True, show_progress=False)
    assert metrics["std_grows_with_stiffness"]
    rows = metrics["results"]
    assert {(r["stiffness"], r["force"]) for r in rows} == {
        (k, f) for k in force.STIFFNESS for f in force.FORCES}
    for r in rows:
        assert abs(r["error_mean_N"]) < 1.0  # the tutor does reach the reference on average
    assert (tmp_path / "force.png").stat().st_size > 10_000
    assert "Fig. 3" in (tmp_path / "report.md").read_text()
