"""Cut: ``report.md``, every sentence computed from ``metrics``."""

from __future__ import annotations

import numpy as np
from scipy.stats import spearmanr

from vistiff.experiments import _cut_trials as trials
from vistiff.experiments import verdicts


def demo_sentence(m: dict) -> str:
    """How many demonstrations cut through (from the material's state), and their force."""
    d = m["demo_outcomes"]
    cut = [o for o in d if o["cut_through"]]
    at = [o["severed_at"] for o in cut if np.isfinite(o["severed_at"])]  # unknown if recorded
    when = (f", severed {np.mean(at):.2f} s into the demonstration on average" if at else "")
    f = m["demo_cutting_force"]
    lo, hi = f["paper_range"]
    med = [x for x in f["median"] if np.isfinite(x)]
    force = (f" While the edge was in the bar the force had a median of "
             f"{min(med):.1f}-{max(med):.1f} N per demonstration (peaks up to "
             f"{np.nanmax(f['peak']):.1f} N); {f['medians_in_paper_range']} of {len(d)} medians "
             f"lie in the paper's measured {lo:.0f}-{hi:.0f} N." if med else "")
    return (f"{len(cut)} of {len(d)} demonstrations cut through their bar (the material was "
            f"severed){when}.{force}")


def stage1_sentence(m: dict) -> str:
    s = m["stage1"]
    return (f"Stage 1 (time → motion) against the demonstrations' median target: at most "
            f"{100 * s['max_deviation_free_motion_m']:.1f} cm off in free motion and "
            f"{100 * s['max_deviation_near_material_m']:.1f} cm near the material (the "
            f"demonstrations themselves spread over up to {100 * s['max_demo_spread_m']:.1f} cm).")


def _rho(x: list[float], y: list[float]) -> float:
    """Spearman's ρ over the finite pairs (NaN with fewer than 3 or a constant side)."""
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    if ok.sum() < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
        return float("nan")
    return float(spearmanr(x[ok], y[ok]).statistic)


def _follows(what: str, on: str, rho: float, n: int) -> str:
    verb = "follows" if rho >= 0.5 else "does not follow"  # NaN: not shown to follow
    return f"{what} {verb} {on} (Spearman ρ = {rho:.2f} over {n} trials)"


def why_sentences(m: dict) -> list[str]:
    """What the forces follow, over every trial of every profile (Spearman ρ), and the
    learned profile's stiffness where it matters."""
    rows = [o for r in m["outcomes"].values() for o in r]
    cut = [o for o in rows if o["cut_success"]]
    learned = [o for o in m["outcomes"]["learned"] if o["cut_success"]]
    k_sever = np.mean([o["severing_stiffness"] for o in learned]) if learned else np.nan
    speed = {name: float(np.nanmean([o["obstacle_speed"] for o in r]))
             for name, r in m["outcomes"].items()}
    rho_p = _rho([o["severing_stiffness"] for o in cut], [o["plunge_force"] for o in cut])
    rho_o = _rho([o["obstacle_speed"] for o in rows], [o["obstacle_force"] for o in rows])
    pairs = [(d["stiffness"], o["obstacle_force"]) for d in m["constant_sweep"]
             for o in m["outcomes"][d["name"]]]
    rho_k = _rho(*zip(*pairs, strict=True))
    return [
        "- " + _follows("The plunge", "the stiffness at the moment of severing", rho_p,
                        len(cut)) + "; the learned profile severed its bars at "
        f"{k_sever:.0f} N/m on average.",
        "- " + _follows("The force on the obstacle", "the speed the tool meets it with",
                        rho_o, len(rows)) + "; at the first touch the tool moved at "
        + ", ".join(f"{v:.2f}" for v in speed.values()) + " m/s (" + ", ".join(speed) + ").",
        "- " + _follows("Among the constants, the force on the obstacle", "the stiffness",
                        rho_k, len(pairs)) + ": "
        + ", ".join(f"{d['obstacle_force']['mean']:.0f} N at {d['stiffness']:.0f} N/m"
                    for d in m["constant_sweep"]) + ".",
    ]


def report(m: dict, skill) -> str:
    """The report as Markdown."""
    k = m["learned_stiffness"]
    return "\n".join([
        "# Cutting with sEMG-guided stiffness (dual-stage GMM/GMR)", "",
        f"Teacher: {m['teacher']}; {m['demonstrations']} demonstrations on randomised bars; "
        f"{m['trials']} trial bars per profile; seed {m['seed']}. " + demo_sentence(m), "",
        stage1_sentence(m), "",
        "## Protocol", "",
        "Each trial bar (thickness, threshold, viscosity and position randomised, never one of "
        "the demonstrations' bars) is played twice by every profile with the learned motion: "
        "the cut on its own, and the free motion into a rigid "
        f"{200 * 0.02:.0f} cm box centred on the learned path at a random time in "
        f"{trials.OBSTACLE_TIME[0]}-{trials.OBSTACLE_TIME[1]} s. Axes:", "",
        *[f"- `{a['name']}` ({a['unit']}, {a['better']} is better): {a['description']}."
          for a in m["axes"]],
        "", f"The learned profile reached {k['max']:.0f} N/m at most and ended at "
        f"{k['final']:.0f} N/m (means over the bars).", "",
        "## Every profile, every axis (mean [95 % interval])", "",
        *verdicts.profile_table(m), "",
        "## Each constant against the learned profile", "",
        "Advantage of the row over the learned profile on each axis, bar by bar (positive: "
        "the row is better), mean [95 % paired-bootstrap interval]; ▲ the row better beyond "
        "the interval and the margin, ▼ the learned profile better, = a tie.", "",
        *verdicts.verdict_table(m, "N/m"), "",
        verdicts.dominance_sentence(m, "N/m"), "",
        *verdicts.sweep_sentences(m, "N/m"), "",
        "## The paper's own comparison", "",
        *verdicts.paper_sentences(m), "",
        "## What the forces follow", "",
        *why_sentences(m), "",
        f"The learned dual-stage skill ({skill.motion.priors_.size} Gaussians for time → "
        f"motion, {skill.activation.priors_.size} for distance → activation), moved onto the "
        "first trial bar, is in `skill.npz` (`vistiff.skills.load_skill` rebuilds it).", "",
        "![sEMG](cut_emg.png)", "", "![motion](cut_motion.png)", "",
        "![activation](cut_activation.png)", "", "![reproduction](cut_reproduction.png)", "",
        "![trials](cut_trials.png)"])
