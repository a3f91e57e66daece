"""The force study's trend, report and figure, all computed from the per-trial numbers."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vistiff.experiments import verdicts


def _spread(values: list[float]) -> dict[str, float]:
    v = np.asarray(values, dtype=np.float64)
    return {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
            "min": float(v.min()), "max": float(v.max()), "n": int(v.size)}


MEASURES = {"fluctuation_std_N": "force fluctuation (std above 0.5 Hz)",
            "error_std_N": "whole force error's standard deviation"}


def _slopes(cells: list[dict], along: str, across: str, key: str) -> list[float]:
    """Log-log slopes of the trials' ``key`` against ``along`` ("stiffness" or "force"),
    one fit per value of ``across`` and trial index (trials are independent draws)."""
    slopes = []
    for value in sorted({c[across] for c in cells}):
        row = sorted((c for c in cells if c[across] == value), key=lambda c: c[along])
        x = np.log([c[along] for c in row])
        for t in range(min(c["n_trials"] for c in row)):
            y = np.log([c["trials"][t][key] for c in row])
            slopes.append(float(np.polyfit(x, y, 1)[0]))
    return slopes


def _steps(cells: list[dict], f: float, key: str) -> dict:
    """How the cells' mean ``key`` changes from one stiffness to the next at force ``f``."""
    row = sorted((c for c in cells if c["force"] == f), key=lambda c: c["stiffness"])
    m = [c[key]["mean"] for c in row]
    s = [c[key]["std"] for c in row]
    rises = [b > a for a, b in zip(m, m[1:], strict=False)]
    beyond = [abs(b - a) > sa + sb for a, b, sa, sb in zip(m, m[1:], s, s[1:], strict=False)]
    return {"force": f, "low": m[0], "high": m[-1], "ratio": m[-1] / m[0],
            "rises_every_step": all(rises), "falls_every_step": not any(rises),
            "steps_beyond_spread": int(sum(beyond)), "steps": len(beyond)}


def trend(cells: list[dict]) -> dict:
    """The measured trend of each measure (:data:`MEASURES`): log-log slopes against
    stiffness and force with their spread, and the steps from stiffness to stiffness."""
    forces = sorted({c["force"] for c in cells})
    out = {}
    for key in MEASURES:
        out[key] = {"slope_vs_stiffness": _spread(_slopes(cells, "stiffness", "force", key)),
                    "per_force": [_steps(cells, f, key) for f in forces],
                    "slope_vs_force": None}
        if len(forces) > 1:
            out[key]["slope_vs_force"] = _spread(_slopes(cells, "force", "stiffness", key))
    return out


def _direction(s: dict) -> str:
    """Grows / falls if the mean slope is two standard deviations clear of zero."""
    if s["mean"] - 2 * s["std"] > 0:
        return "grows"
    if s["mean"] + 2 * s["std"] < 0:
        return "falls"
    return "shows no clear trend"


def _table(cells: list[dict]) -> list[str]:
    lines = ["| stiffness (N/m) | reference (N) | fluctuation > 0.5 Hz (N) | error std (N) "
             "| bias (N) | RMS error (N) |", "|---|---|---|---|---|---|"]
    for c in cells:
        v, s, b, r = (c[key] for key in ("fluctuation_std_N", "error_std_N", "error_mean_N",
                                         "error_rms_N"))
        lines.append(f"| {c['stiffness']:.0f} | {c['force']:.0f} | {v['mean']:.3f} ± "
                     f"{v['std']:.3f} | {s['mean']:.3f} ± {s['std']:.3f} | {b['mean']:+.3f} ± "
                     f"{b['std']:.3f} | {r['mean']:.3f} ± {r['std']:.3f} |")
    return lines


def _stiffness_sentences(tr: dict, key: str, n: int) -> list[str]:
    s = tr["slope_vs_stiffness"]
    one = ("the measured range includes 1" if s["min"] <= 1.0 <= s["max"]
           else f"every measured slope lies {'below' if s['max'] < 1.0 else 'above'} 1")
    lines = [f"Over {n} independent trials per cell, the {MEASURES[key]} {_direction(s)} "
             f"with stiffness: log-log slope {s['mean']:.2f} ± {s['std']:.2f} (range "
             f"{s['min']:.2f} to {s['max']:.2f}, {s['n']} fits, one per reference force and "
             f"trial). A hand fluctuation independent of stiffness would give slope 1; {one}."]
    for p in tr["per_force"]:
        way = ("rises at every step" if p["rises_every_step"] else "falls at every step"
               if p["falls_every_step"] else "does not change monotonically")
        lines.append(f"At {p['force']:.0f} N it goes from {p['low']:.3f} N to {p['high']:.3f} N "
                     f"(× {p['ratio']:.1f}) from the lowest to the highest stiffness and {way}; "
                     f"{p['steps_beyond_spread']} of {p['steps']} steps exceed the sum of the "
                     "two cells' spreads over trials.")
    sf = tr["slope_vs_force"]
    if sf is None:
        lines.append("Only one reference force was run, so its dependence on force (the "
                     "teacher's signal-dependent noise) is not measured here.")
    else:
        verdict = "confirms" if _direction(sf) == "grows" else "does not confirm"
        lines.append(f"At fixed stiffness it {_direction(sf)} with the reference force: "
                     f"log-log slope {sf['mean']:.2f} ± {sf['std']:.2f} (range {sf['min']:.2f} "
                     f"to {sf['max']:.2f}); signal-dependent motor noise predicts growth, which "
                     f"this {verdict}.")
    return lines


def _claim(m: dict) -> list[str]:
    """The paper's claim, paired trial by trial: each stiffness against 100 N/m."""
    lines = ["## A lower stiffness makes the force easier to hold?", "",
             f"Every stiffness held the same {m['trials']} (force, trial) pairs, the same teacher "
             "noise in each; the reference row `learned` is 100 N/m, the paper's "
             "recommendation.", "", *verdicts.profile_table(m), "",
             *verdicts.verdict_table(m, "N/m"), ""]
    for label, d in m["paper_baseline"].items():
        wins = ", ".join(d["learned_wins"]) or "none"
        loses = ", ".join(d["learned_loses"]) or "none"
        lines.append(f"{label}: 100 N/m is better on {wins}, worse on {loses}, tied on "
                     f"{', '.join(d['ties']) or 'none'}: the claim "
                     + ("holds" if d["learned_wins"] and not d["learned_loses"] else
                        "is refuted" if d["learned_loses"] and not d["learned_wins"] else
                        "is not decided") + " on these axes.")
    return lines


def report(metrics: dict) -> str:
    """``report.md``: the table (mean ± std over trials) and sentences from the numbers."""
    cells, n = metrics["cells"], metrics["trials_per_cell"]
    lines = ["# Force production through the impedance (paper §2.3, Fig. 3)", "",
             f"Each cell: {n} trials, the last {metrics['hold_s']:.1f} s of the hold scored; "
             "mean ± standard deviation over trials.", "", *_table(cells)]
    for key in MEASURES:
        lines += ["", *_stiffness_sentences(metrics["trend"][key], key, n)]
    bias = [c["error_mean_N"]["mean"] for c in cells]
    below = sum(abs(c["error_mean_N"]["mean"]) < c["error_std_N"]["mean"] for c in cells)
    lines += ["", f"The mean error (bias) lies between {min(bias):+.3f} and {max(bias):+.3f} "
              f"N; it is smaller than the error std in {below} of {len(cells)} cells.", "",
              *_claim(metrics), "", "![force](force.png)"]
    return "\n".join(lines)


def figure(path: Path, cells: list[dict], traces: dict) -> None:
    """Left: one hold per stiffness; right: the force fluctuation against stiffness, every
    trial (grey) and mean ± std over trials per reference force."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for k, tr in traces.items():
        a.plot(tr["time"], tr["force"], label=f"{k:.0f} N/m")
    # The contact's impact peaks dwarf the hold: scale to the second half of each trace.
    held = np.concatenate([np.asarray(tr["force"])[len(tr["force"]) // 2:]
                           for tr in traces.values()])
    pad = 0.2 * float(np.ptp(held)) + 0.5
    a.set_ylim(float(held.min()) - pad, float(held.max()) + pad)
    peak = max(float(np.max(tr["force"])) for tr in traces.values())
    title = "one hold per stiffness"
    if peak > held.max() + pad:
        title += f" (contact peaks up to {peak:.0f} N off the scale)"
    a.set(xlabel="time [s]", ylabel="normal force [N]", title=title)
    a.legend()
    for f in sorted({c["force"] for c in cells}):
        row = sorted((c for c in cells if c["force"] == f), key=lambda c: c["stiffness"])
        k = np.array([c["stiffness"] for c in row])
        for c in row:
            b.scatter(np.full(c["n_trials"], c["stiffness"]),
                      [t["fluctuation_std_N"] for t in c["trials"]], s=8, color="0.6",
                      zorder=1)
        b.errorbar(k, [c["fluctuation_std_N"]["mean"] for c in row],
                   yerr=[c["fluctuation_std_N"]["std"] for c in row], marker="o", capsize=3,
                   label=f"{f:.0f} N", zorder=2)
    b.set(xscale="log", yscale="log", xlabel="commanded stiffness [N/m]",
          ylabel="force fluctuation > 0.5 Hz [N]", title="force error vs stiffness (cf. Fig. 3)")
    b.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
