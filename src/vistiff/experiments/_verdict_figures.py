"""One panel per scored axis: the constant sweep against the other profiles' bands."""

from __future__ import annotations

import numpy as np

LEARNED = (("learned", "tab:red", "-"),)


def _tick(stiffness: float) -> str:
    """A sweep stiffness as a tick label: whole units from 10 up, two digits below."""
    return f"{stiffness:.0f}" if stiffness >= 10 else f"{stiffness:.2g}"


def axis_panel(ax, m: dict, axis: dict, bands=LEARNED, unit: str = "N/m") -> None:
    """One axis of :func:`vistiff.experiments.verdicts.compare`'s ``m``: the constant sweep
    (mean, 95 % interval, against stiffness in ``unit``) and, for each ``(profile, colour,
    line style)`` of ``bands``, that profile's mean and interval as a band."""
    from matplotlib.ticker import NullFormatter

    name = axis["name"]
    sweep = m["constant_sweep"]
    k = np.array([e["stiffness"] for e in sweep])
    mean = np.array([e[name]["mean"] for e in sweep])
    err = np.array([[e[name]["mean"] - e[name]["low"], e[name]["high"] - e[name]["mean"]]
                    for e in sweep]).T
    ax.errorbar(k, mean, yerr=np.nan_to_num(err), fmt="o-", color="tab:blue", capsize=3,
                label="constant")
    for prof, colour, style in bands:
        s = m["profiles"][prof][name]
        ax.axhline(s["mean"], color=colour, ls=style, label=prof)
        if np.isfinite(s["low"]):
            ax.axhspan(s["low"], s["high"], color=colour, alpha=0.15)
    ax.set_xscale("log")
    # The sweep's own stiffnesses as the ticks: a sweep within one decade would otherwise
    # get matplotlib's minor labels (3×10², 4×10², ...), which print over each other.
    ax.set_xticks(k, [_tick(v) for v in k])
    ax.xaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel(f"constant stiffness [{unit}]")
    shown = "" if axis["unit"] == "rate" else f" [{axis['unit']}]"
    ax.set_title(f"{name}{shown}, {axis['better']} is better", fontsize=9)
