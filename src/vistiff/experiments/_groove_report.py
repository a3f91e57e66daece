"""The groove experiment's ``report.md``: every sentence computed from ``metrics.json``."""

from __future__ import annotations

import numpy as np

from vistiff.experiments import _groove_trials as trials
from vistiff.experiments import verdicts

# axes_sentence and sweep_sentences lived here; they moved to verdicts and stay
# importable from this module.
from vistiff.experiments.verdicts import axes_sentence, paper_sentences, sweep_sentences

__all__ = ["axes_sentence", "paper_sentences", "segment_table", "sweep_sentences", "text"]


def segment_table(m: dict) -> list[str]:
    """Mean y stiffness per segment of the cycle for the learned and variability profiles."""
    rows = ["| profile | air (N/m) | insertion (N/m) | groove (N/m) |", "|---|---|---|---|"]
    for name in ("learned", "variability"):
        s = m["stiffness_by_segment"][name]
        rows.append(f"| {name} | {s['air']:.0f} | {s['insertion']:.0f} | {s['groove']:.0f} |")
    return rows


def text(m: dict, dmp) -> str:
    """The report as Markdown."""
    r = m["reproduction"]
    g = m["stiffness_in_groove_N_per_m"]
    lines = [
        "# Groove: teaching, DMP learning, autonomous reproduction, the three reasons tested",
        "",
        f"Teacher: {m['teacher']}; learning: {m['learning']}; {m['demonstrations']} "
        f"demonstrations; {m['trials']} trials per profile; seed {m['seed']}.",
        "",
        f"- Reproduction at T = 6, 10 and 18 s with a 5 s stop at φ = 6π/5: "
        f"**{'success' if r['success'] else 'failure'}** (cycles reaching the fixation point: "
        f"{r['cycles_reaching_fixation']}); path RMSE vs demonstration at worst "
        f"{1000 * r['position_rmse_m']:.1f} mm (per period: "
        + ", ".join(f"{k} {1000 * v:.1f} mm" for k, v in r["position_rmse_by_period_m"].items())
        + f"); during the stop the target moved {1000 * r['stop_target_drift_m']:.3f} mm and "
        f"the TCP {1000 * r['stop_tcp_motion_m']:.1f} mm, settling from "
        f"{1000 * r['stop_error_m'][0]:.1f} to {1000 * r['stop_error_m'][1]:.1f} mm off its "
        "held target.",
        "",
        "## Protocol",
        "",
        "Each trial plays the learned motion from phase 0 (the waiting point in the air) "
        "three times with the profile's stiffness: with a "
        f"{trials.PUSH_FORCE:.0f} N, {trials.PUSH_TIME:.1f} s push on the arm in the air; with "
        f"the base shifted by up to {1000 * trials.INSERT_OFFSET[1]:.0f} mm before the "
        f"insertion; with the base displaced by {1000 * trials.SLIDE_DISPLACEMENT[0]:.0f}-"
        f"{1000 * trials.SLIDE_DISPLACEMENT[1]:.0f} mm while sliding. Axes:",
        "",
        *[f"- `{a['name']}` ({a['unit']}, {a['better']} is better): {a['description']}."
          for a in m["axes"]],
        "",
        "## Every profile, every axis (mean [95 % interval])",
        "",
        *verdicts.profile_table(m),
        "",
        "## Each constant against the learned profile",
        "",
        "Advantage of the row over the learned profile on each axis, trial by trial (positive: "
        "the row is better), mean [95 % paired-bootstrap interval]; ▲ the row better beyond "
        "the interval, ▼ the learned profile better, = a tie.",
        "",
        *verdicts.verdict_table(m, "N/m"),
        "",
        verdicts.dominance_sentence(m, "N/m"),
        "",
        *verdicts.sweep_sentences(m, "N/m"),
        "",
        "## The paper's own comparisons",
        "",
        *paper_sentences(m),
        "",
        "## Stiffness along the cycle",
        "",
        *segment_table(m),
        "",
        f"From the entrance to the end of the hold the demonstrated stiffness averages "
        f"{g['demonstrated']:.0f} N/m and the variability-based one {g['variability']:.0f} N/m: "
        f"the variability method is "
        f"{'stiffer' if g['variability'] > g['demonstrated'] else 'more compliant'} there, by "
        f"a factor {max(g.values()) / max(min(g.values()), 1e-9):.2f}.",
        "",
        f"The learned skill is in `skill.npz` (a periodic DMP of {dmp.n_kernels} "
        f"kernels over x, y, z and k_x, k_y, k_z; Ω = {dmp.omega:.3f} rad/s, a "
        f"{2 * np.pi / dmp.omega:.0f} s cycle): `vistiff.skills.load_skill` rebuilds "
        "its player, which emits the same Commands.",
        "",
        "![demonstration](demonstration.png)", "", "![reproduction](reproduction.png)",
        "", "![trials](trials.png)"]
    return "\n".join(lines)
