"""End to end: sEMG-guided stiffness learned with the dual-stage GMR cuts where 300 N/m fails."""

from __future__ import annotations

from vistiff.experiments import cut


def test_learned_variable_stiffness_cuts_where_constant_fails(tmp_path) -> None:
    m = cut.run(tmp_path, quick=True, show_progress=False)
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
