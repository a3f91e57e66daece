"""The force study's trend, report and figure, all computed from the per-trial numbers."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _spread(values: list[float]) -> dict[str, float]:
    v = np.asarray(values, dtype=np.float64)
    return {"mean": float(v.mean()), "std": float(v.std(ddof=1)) if v.size > 1 else 0.0,
            "min": float(v.min()), "max": float(v.max()), "n": int(v.size)}


def _slopes(cells: list[dict], along: str, across: str) -> list[float]:
    """Log-log slopes of the trial error std against ``along`` ("stiffness" or "force"),
    one fit per value of ``across`` and trial index (trials are independent draws)."""
    slopes = []
    for value in sorted({c[across] for c in cells}):
        row = sorted((c for c in cells if c[across] == value), key=lambda c: c[along])
        x = np.log([c[along] for c in row])
        for t in range(min(c["n_trials"] for c in row)):
            y = np.log([c["trials"][t]["error_std_N"] for c in row])
            slopes.append(float(np.polyfit(x, y, 1)[0]))
    return slopes


def _steps(cells: list[dict], f: float) -> dict:
    """How the mean error std changes from one stiffness to the next at force ``f``."""
    row = sorted((c for c in cells if c["force"] == f), key=lambda c: c["stiffness"])
    m = [c["error_std_N"]["mean"] for c in row]
    s = [c["error_std_N"]["std"] for c in row]
    rises = [b > a for a, b in zip(m, m[1:], strict=False)]
    beyond = [abs(b - a) > sa + sb for a, b, sa, sb in zip(m, m[1:], s, s[1:], strict=False)]
    return {"force": f, "low": m[0], "high": m[-1], "ratio": m[-1] / m[0],
            "rises_every_step": all(rises), "falls_every_step": not any(rises),
            "steps_beyond_spread": int(sum(beyond)), "steps": len(beyond)}


def trend(cells: list[dict]) -> dict:
    """The measured trend of the force error: slopes with their spread and per-force steps."""
    forces = sorted({c["force"] for c in cells})
    out = {"slope_vs_stiffness": _spread(_slopes(cells, "stiffness", "force")),
           "per_force": [_steps(cells, f) for f in forces], "slope_vs_force": None}
    if len(forces) > 1:
        out["slope_vs_force"] = _spread(_slopes(cells, "force", "stiffness"))
    return out


def _direction(s: dict) -> str:
    """Grows / falls if the mean slope is two standard deviations clear of zero."""
    if s["mean"] - 2 * s["std"] > 0:
        return "grows"
    if s["mean"] + 2 * s["std"] < 0:
        return "falls"
    return "shows no clear trend"


def _table(cells: list[dict]) -> list[str]:
    lines = ["| stiffness (N/m) | reference (N) | error std (N) | bias (N) | RMS error (N) |",
             "|---|---|---|---|---|"]
    for c in cells:
        s, b, r = (c[key] for key in ("error_std_N", "error_mean_N", "error_rms_N"))
        lines.append(f"| {c['stiffness']:.0f} | {c['force']:.0f} | {s['mean']:.3f} ± "
                     f"{s['std']:.3f} | {b['mean']:+.3f} ± {b['std']:.3f} | {r['mean']:.3f} ± "
                     f"{r['std']:.3f} |")
    return lines


def _stiffness_sentences(tr: dict, n: int) -> list[str]:
    s = tr["slope_vs_stiffness"]
    one = ("the measured range includes 1" if s["min"] <= 1.0 <= s["max"]
           else f"every measured slope lies {'below' if s['max'] < 1.0 else 'above'} 1")
    lines = [f"Over {n} independent trials per cell, the force error's standard deviation "
             f"{_direction(s)} with stiffness: log-log slope {s['mean']:.2f} ± {s['std']:.2f} "
             f"(range {s['min']:.2f} to {s['max']:.2f}, {s['n']} fits, one per reference "
             f"force and trial). A hand fluctuation independent of stiffness would give "
             f"slope 1; {one}."]
    for p in tr["per_force"]:
        way = ("rises at every step" if p["rises_every_step"] else "falls at every step"
               if p["falls_every_step"] else "does not change monotonically")
        lines.append(f"At {p['force']:.0f} N the mean error std goes from {p['low']:.3f} N to "
                     f"{p['high']:.3f} N (× {p['ratio']:.1f}) from the lowest to the highest "
                     f"stiffness and {way}; {p['steps_beyond_spread']} of {p['steps']} steps "
                     "exceed the sum of the two cells' spreads over trials.")
    return lines


def report(metrics: dict) -> str:
    """``report.md``: the table (mean ± std over trials) and sentences from the numbers."""
    cells, tr = metrics["cells"], metrics["trend"]
    lines = ["# Force production through the impedance (paper §2.3, Fig. 3)", "",
             f"Each cell: {metrics['trials_per_cell']} trials, the last {metrics['hold_s']:.1f} s "
             "of the hold scored; mean ± standard deviation over trials.", "",
             *_table(cells), "", *_stiffness_sentences(tr, metrics["trials_per_cell"])]
    sf = tr["slope_vs_force"]
    if sf is None:
        lines.append("Only one reference force was run, so the dependence on force (the "
                     "teacher's signal-dependent noise) is not measured here.")
    else:
        verdict = "confirms" if _direction(sf) == "grows" else "does not confirm"
        lines.append(f"At fixed stiffness the error std {_direction(sf)} with the reference "
                     f"force: log-log slope {sf['mean']:.2f} ± {sf['std']:.2f} (range "
                     f"{sf['min']:.2f} to {sf['max']:.2f}); signal-dependent motor noise "
                     f"predicts growth, which this {verdict}.")
    bias = [c["error_mean_N"]["mean"] for c in cells]
    below = sum(abs(c["error_mean_N"]["mean"]) < c["error_std_N"]["mean"] for c in cells)
    lines += [f"The mean error (bias) lies between {min(bias):+.3f} and {max(bias):+.3f} N; "
              f"it is smaller than the error std in {below} of {len(cells)} cells.", "",
              "![force](force.png)"]
    return "\n".join(lines)


def figure(path: Path, cells: list[dict], traces: dict) -> None:
    """Left: one hold per stiffness; right: error std against stiffness, trials and mean ± std."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for k, tr in traces.items():
        a.plot(tr["time"], tr["force"], label=f"{k:.0f} N/m")
    a.set(xlabel="time [s]", ylabel="normal force [N]", title="one hold per stiffness")
    a.legend()
    for f in sorted({c["force"] for c in cells}):
        row = sorted((c for c in cells if c["force"] == f), key=lambda c: c["stiffness"])
        k = np.array([c["stiffness"] for c in row])
        for c in row:
            b.scatter(np.full(c["n_trials"], c["stiffness"]),
                      [t["error_std_N"] for t in c["trials"]], s=8, color="0.6", zorder=1)
        b.errorbar(k, [c["error_std_N"]["mean"] for c in row],
                   yerr=[c["error_std_N"]["std"] for c in row], marker="o", capsize=3,
                   label=f"{f:.0f} N", zorder=2)
    b.set(xscale="log", yscale="log", xlabel="commanded stiffness [N/m]",
          ylabel="force error std [N]", title="force error vs stiffness (cf. Fig. 3)")
    b.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
