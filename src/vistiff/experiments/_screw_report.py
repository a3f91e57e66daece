"""The screw experiment's ``report.md`` and ``trials.png``: computed from ``metrics.json``."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vistiff.experiments import _screw_trials as trials
from vistiff.experiments import verdicts
from vistiff.experiments.verdicts import axes_sentence


def seating_sentence(ablation: list[dict]) -> str:
    """Whether compliance helped seating, from the ablation's success rates: the most
    compliant against the stiffest setting, with the binomial standard error."""
    lo, hi = ablation[0], ablation[-1]
    n = lo["seeds"]
    se = np.sqrt((lo["success_rate"] * (1 - lo["success_rate"])
                  + hi["success_rate"] * (1 - hi["success_rate"])) / n)
    diff = lo["success_rate"] - hi["success_rate"]
    best = max(ablation, key=lambda e: (e["success_rate"], e["depth"]))
    verdict = ("compliant seating succeeded more often" if diff > 2 * se else
               "stiff seating succeeded more often" if diff < -2 * se else
               "the difference is within two standard errors: no effect shown")
    return (f"Seating at {lo['stiffness']:.3g} Nm/rad: success rate {lo['success_rate']:.2f}; "
            f"at {hi['stiffness']:.3g} Nm/rad: {hi['success_rate']:.2f} (difference "
            f"{diff:+.2f} ± {se:.2f} standard error over {n} seeds): {verdict}. The best "
            f"setting was {best['stiffness']:.3g} Nm/rad ({best['success_rate']:.2f}, depth "
            f"{1000 * best['depth']:.3f} mm).")


def _ablation_rows(m: dict) -> list[str]:
    return ["| seating k_rz (Nm/rad) | success rate | seated before the turn | mean time "
            "pressed (s) | depth (mm) |", "|---|---|---|---|---|",
            *[f"| {e['stiffness']:.3g} | {e['success_rate']:.2f} | {e['seated_rate']:.2f} | "
              f"{e['seat_time']:.2f} | {1000 * e['depth']:.3f} ± {1000 * e['depth_std']:.3f} |"
              for e in m["seating_ablation"]]]


def _claim_sentence(m: dict) -> str:
    """The paper's schedule against the constant 50 Nm/rad, and where the learned profile
    stands at the seat and while withdrawing."""
    c, k = m["paper_schedule_vs_constant"], m["learned_stiffness"]
    names = ("learned_wins", "ties", "learned_loses")
    wins, ties, loses = (", ".join(c[n]) or "none" for n in names)
    return (f"- The paper's schedule itself against the constant 50 Nm/rad: better on {wins}; "
            f"tied on {ties}; worse on {loses}. Where the skill waits for the seat the learned "
            f"profile plays {k['at_seat']:.1f} Nm/rad, and {k['withdrawing']:.1f} Nm/rad on "
            "average while withdrawing.")


def text(m: dict, dmp) -> str:
    """The report (Markdown) from the metrics and the learned DMP."""
    d, r, k = m["demonstration"], m["reproduction"], m["learned_stiffness"]
    waits = d["waits_s"]
    return "\n".join([
        "# Screw: teaching with modulated rotational stiffness, every stage scored", "",
        f"- Teacher: {m['teacher']}. It drove the screw {1000 * d['depth_m']:.2f} mm in "
        f"{d['duration_s']:.1f} s of teleoperation (ratchet cycles of about {d['period_s']} s; "
        f"cycles 2-{d['cycles']} learned), commanding {d['k_rz_Nm_per_rad']['min']:.1f}-"
        f"{d['k_rz_Nm_per_rad']['max']:.1f} Nm/rad about the tool axis (median "
        f"{d['k_rz_Nm_per_rad']['median']:.1f}); it waited for the blade to seat "
        f"{len(waits)} times ({', '.join(f'{w:.2f}' for w in waits) or 'none'} s). The "
        f"learned profile plays {k['mean']:.1f} Nm/rad on average (range {k['min']:.1f}-"
        f"{k['max']:.1f}).",
        f"- Reproduced by the periodic DMP, waiting at each seat until its own sensors say "
        f"seated or {m['seat_timeout_s']:.0f} s: **{'success' if r['success'] else 'failure'}**,"
        f" depth {1000 * r['depth_m']:.2f} mm (target {1000 * r['target_depth_m']:.1f} mm) in "
        f"{r['time_s']:.1f} s.", "",
        "## Protocol", "",
        f"The slot turned by a random misalignment (uniform in ±{trials.MISALIGN} rad), "
        f"{m['trials']} trials, the same for every profile, at most {m['trial_cycles']} "
        "cycles each; the phase waits at the end of every press as above. Axes:", "",
        *[f"- `{a['name']}` ({a['unit']}, {a['better']} is better): {a['description']}."
          for a in m["axes"]], "",
        "## Every profile, every axis (mean [95 % interval])", "",
        *verdicts.profile_table(m), "",
        "## Each constant against the learned profile", "",
        "Advantage of the row over the learned profile, trial by trial (positive: the row is "
        "better), mean [95 % paired-bootstrap interval]; ▲ the row better, ▼ the learned "
        "profile better, = a tie.", "",
        *verdicts.verdict_table(m, "Nm/rad"), "",
        verdicts.dominance_sentence(m, "Nm/rad"), "",
        *[f"- Against constant {c['stiffness']:.3g} Nm/rad: {axes_sentence(c)}."
          for c in m["dominance"].values()], "",
        "## The paper's own comparisons", "",
        *[f"- Against {label}: {axes_sentence(c)}." for label, c in m["paper_baseline"].items()],
        _claim_sentence(m), "",
        "## Seating ablation", "",
        f"The blade lands off the slot by a random misalignment (±{trials.MISALIGN} rad) on "
        f"{m['seating_ablation'][0]['seeds']} scenes and presses at the seating stiffness "
        f"until seated or {m['seat_timeout_s']:.0f} s, then turns "
        f"{np.rad2deg(trials.STROKE):.0f}° at 50 Nm/rad; success: the screw turned at least "
        f"{np.rad2deg(trials.DROVE):.0f}°.", "",
        *_ablation_rows(m), "",
        seating_sentence(m["seating_ablation"]), "",
        f"- The learned skill is in `skill.npz`: a periodic DMP of {dmp.n_kernels} kernels over "
        f"x, y, z, the rotation about z and its stiffness, Ω = {dmp.omega:.3f} rad/s "
        "(`vistiff.skills.load_skill` rebuilds it).", "", "![screw](screw.png)", "",
        "![trials](trials.png)"])


def trials_figure(path: Path, m: dict) -> None:
    """One panel per axis: the constant sweep (mean, 95 % interval) against the learned
    profile's and the paper schedule's bands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    axes = m["axes"]
    fig, panels = plt.subplots(2, 4, figsize=(17, 7.5))
    flat = panels.ravel()
    sweep = m["constant_sweep"]
    k = np.array([e["stiffness"] for e in sweep])
    for ax, axis in zip(flat, axes, strict=False):
        name = axis["name"]
        mean = np.array([e[name]["mean"] for e in sweep])
        err = np.array([[e[name]["mean"] - e[name]["low"], e[name]["high"] - e[name]["mean"]]
                        for e in sweep]).T
        ax.errorbar(k, mean, yerr=err, fmt="o-", color="tab:blue", capsize=3, label="constant")
        for prof, colour, style in (("learned", "tab:red", "-"),
                                    ("paper_schedule", "tab:green", "--")):
            s = m["profiles"][prof][name]
            ax.axhline(s["mean"], color=colour, ls=style, label=prof.replace("_", " "))
            ax.axhspan(s["low"], s["high"], color=colour, alpha=0.15)
        ax.set_xscale("log")
        ax.set_xlabel("constant k_rz [Nm/rad]")
        unit = "" if axis["unit"] == "rate" else f" [{axis['unit']}]"
        ax.set_title(f"{name}{unit}, {axis['better']} is better", fontsize=9)
    flat[0].legend(fontsize=8, loc="best")
    for ax in flat[len(axes):]:
        ax.set_visible(False)
    fig.suptitle(f"{m['trials']} misaligned slots per profile, the same for every profile "
                 "(mean and 95 % bootstrap interval)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
