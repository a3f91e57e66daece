"""Cut: ``report.md``, every sentence computed from ``metrics``."""

from __future__ import annotations

import numpy as np

from vistiff.experiments import _dominance


def _pm(mean: float, sd: float, scale: float = 1.0, fmt: str = ".1f") -> str:
    return "n/a" if not np.isfinite(mean) else f"{scale * mean:{fmt}} ± {scale * sd:{fmt}}"


def _row(name: str, e: dict) -> str:
    k = e["stiffness"]
    k = f"{k:.0f}" if isinstance(k, float) else f"max {k['max']:.0f}, final {k['final']:.0f}"
    return (f"| {name} | {k} | {e['success']:.2f} | "
            f"{_pm(e['remaining_depth'], e['remaining_depth_std'], 1000)} | "
            f"{_pm(e['peak_force'], e['peak_force_std'])} | "
            f"{_pm(e['plunge_after_breakthrough'], e['plunge_after_breakthrough_std'], 1000)} |")


def demo_sentence(m: dict) -> str:
    """How many demonstrations cut through, from the material's state."""
    d = m["demo_outcomes"]
    cut = [o for o in d if o["cut_through"]]
    when = (f", severed {np.mean([o['severed_at'] for o in cut]):.2f} s into the demonstration "
            "on average" if cut else "")
    return (f"{len(cut)} of {len(d)} demonstrations cut through their bar (the material was "
            f"severed){when}.")


def stage1_sentence(m: dict) -> str:
    s = m["stage1"]
    return (f"Stage 1 (time → motion) against the demonstrations' median target: at most "
            f"{100 * s['max_deviation_free_motion_m']:.1f} cm off in free motion and "
            f"{100 * s['max_deviation_near_material_m']:.1f} cm near the material (the "
            f"demonstrations themselves spread over up to {100 * s['max_demo_spread_m']:.1f} cm).")


def claim_sentence(m: dict) -> str:
    """The paper's claim against the smallest constant that cut every bar."""
    c = m["claim"]
    if not c["testable"]:
        return ("No constant stiffness of the sweep cut every bar, so the claim (the learned "
                "profile cuts the same bars as the smallest constant that cuts, with less plunge "
                "and a lower peak force) cannot be tested here.")
    p, f = c["plunge_after_breakthrough"], c["peak_force"]
    verdict = "holds" if c["holds"] else "does not hold"
    return (f"The claim {verdict}. Against {c['constant']:.0f} N/m, the smallest constant that cut "
            f"all {len(c['seeds'])} bars: the learned profile "
            f"{'cut' if c['learned_cuts_same_seeds'] else 'did not cut'} all of them; plunge after "
            f"breakthrough {_pm(*p['learned'], 1000)} mm vs {_pm(*p['constant'], 1000)} mm "
            f"(learned − constant per bar {_pm(*p['paired_difference'], 1000, '.2f')} mm, lower on "
            f"{p['learned_lower_on']} of {p['compared']}); peak force {_pm(*f['learned'])} N vs "
            f"{_pm(*f['constant'])} N (per bar {_pm(*f['paired_difference'])} N, lower on "
            f"{f['learned_lower_on']} of {f['compared']}).")


def report(m: dict, skill) -> str:
    sweep, learned = m["constant_sweep"], m["learned"]
    smallest = m["smallest_cutting_constant"]
    n = len(m["trial_seeds"])
    return "\n".join([
        "# Cutting with sEMG-guided stiffness (dual-stage GMM/GMR)", "",
        f"Demonstrations: {m['demonstrations']} by the reactive sEMG teacher on randomised bars. "
        + demo_sentence(m), "", stage1_sentence(m), "",
        f"Autonomous cutting of {n} unseen bars (thickness, toughness, viscosity and position "
        "randomised), the same bars for every row (mean ± sd over the bars; plunge over the "
        "bars cut through):", "",
        "| profile | stiffness (N/m) | success rate | remaining depth (mm) | peak force (N) "
        "| plunge after breakthrough (mm) |", "|---|---|---|---|---|---|",
        _row("learned", learned), *(_row("constant", e) for e in sweep), "",
        ("No constant stiffness of the sweep cut every bar." if smallest is None else
         f"The smallest constant stiffness of the sweep that cut every bar: {smallest:.0f} N/m."),
        "", claim_sentence(m), "",
        _dominance.sentence(sweep, learned, "N/m", "success rate"), "",
        f"The learned dual-stage skill ({skill.motion.priors_.size} Gaussians for time → "
        f"motion, {skill.activation.priors_.size} for distance → activation), moved onto the "
        "first trial bar, is in `skill.npz` (`vistiff.skills.load_skill` rebuilds it).", "",
        "![sEMG](cut_emg.png)", "", "![motion](cut_motion.png)", "",
        "![activation](cut_activation.png)", "", "![reproduction](cut_reproduction.png)", "",
        "![trade-off](cut_tradeoff.png)"])
