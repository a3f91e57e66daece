"""End to end: teach the screw, learn the ratchet cycle, drive the screw autonomously."""

from __future__ import annotations

import json

from vistiff.experiments import screw


def test_learned_ratchet_drives_the_screw(tmp_path) -> None:
    metrics = screw.run(tmp_path, quick=True, show_progress=False)
    rep = metrics["reproduction"]
    assert rep["success"] and rep["depth_m"] >= rep["target_depth_m"]
    assert metrics["demonstration"]["depth_m"] > 0.001  # the tutor's own cycles drove it
    assert json.loads((tmp_path / "metrics.json").read_text())["reproduction"]["success"]
    assert (tmp_path / "screw.png").stat().st_size > 10_000
