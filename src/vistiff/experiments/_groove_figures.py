"""The groove experiment's figures: the demonstration, the reproduction, every trial axis."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vistiff.experiments import _groove_trials as trials
from vistiff.experiments._verdict_figures import axis_panel


def write(out: Path, demo, rep: dict, m: dict, grid, demo_k, k_var) -> None:
    """Write ``demonstration.png``, ``reproduction.png`` and ``trials.png`` to ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _demonstration(out, demo, m["teacher"], plt)
    _reproduction(out, rep, plt)
    _trials(out, m, grid, demo_k, k_var, plt)


def _demonstration(out: Path, demo, teacher: str, plt) -> None:
    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    t = demo["time"]
    ax[0].plot(t, demo["cmd_pos"][:, 0], label="commanded x (along the groove)")
    ax[0].plot(t, demo["tcp_pos"][:, 0], label="actual x")
    ax[1].plot(t, demo["cmd_pos"][:, 2], label="commanded z")
    ax[1].plot(t, demo["tcp_pos"][:, 2], label="actual z")
    ax[2].plot(t, demo["cmd_stiffness"][:, 0], color="tab:red")
    ax[0].set_ylabel("x [m]")
    ax[1].set_ylabel("z [m]")
    ax[2].set_ylabel("stiffness [N/m]")
    ax[2].set_xlabel("time [s]")
    for a in ax[:2]:
        a.legend(fontsize=8, loc="upper right")
    fig.suptitle(f"Demonstration by the simulated teacher ({teacher}; cf. paper Fig. 5)")
    fig.tight_layout()
    fig.savefig(out / "demonstration.png", dpi=110)
    plt.close(fig)


def _reproduction(out: Path, rep: dict, plt) -> None:
    fig, ax = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    ax[0].plot(rep["time"], rep["omega"] / (2 * np.pi))
    ax[0].set_ylabel("frequency [Hz]")
    ax[1].plot(rep["time"], rep["tcp"][:, 0])
    ax[1].set_ylabel("x [m]")
    ax[2].plot(rep["time"], rep["tcp"][:, 2])
    ax[2].set_ylabel("z [m]")
    ax[3].plot(rep["time"], rep["k"][:, 0], color="tab:red")
    ax[3].set_ylabel("stiffness [N/m]")
    ax[3].set_xlabel("time [s]")
    fig.suptitle("Autonomous reproduction at T = 6, 10 (stop at 6π/5 for 5 s), 18 s (cf. Fig. 6)")
    fig.tight_layout()
    fig.savefig(out / "reproduction.png", dpi=110)
    plt.close(fig)


def _trials(out: Path, m: dict, grid, demo_k, k_var, plt) -> None:
    axes = m["axes"]
    fig, panels = plt.subplots(2, 4, figsize=(17, 7.5))
    flat = panels.ravel()
    for ax, axis in zip(flat, axes, strict=False):
        axis_panel(ax, m, axis, (("learned", "tab:red", "-"),
                                 ("variability", "tab:green", "--")))
    flat[0].legend(fontsize=8, loc="best")
    c = flat[len(axes)]
    c.plot(grid / (2 * np.pi), demo_k, label="demonstrated (cycle 2)")
    c.plot(grid / (2 * np.pi), k_var[:, 1], label="from variability (y)")
    for lo, hi, colour in ((0.0, trials.AIR_END, "0.92"), (trials.AIR_END, trials.INSERT_END,
                                                          "0.85"),
                           (trials.INSERT_END, trials.HOLD_END, "0.78")):
        c.axvspan(lo, hi, color=colour)
    c.set_xlabel("phase [cycles] (shaded: air, insertion, groove)")
    c.set_ylabel("stiffness [N/m]")
    c.legend(fontsize=8, loc="center")  # between the curves: 200 N/m below, 2000 above
    c.set_title("Stiffness along the cycle", fontsize=9)
    for ax in flat[len(axes) + 1:]:
        ax.set_visible(False)
    fig.suptitle(f"{m['trials']} trials per profile, the same for every profile "
                 "(mean and 95 % bootstrap interval)")
    fig.tight_layout()
    fig.savefig(out / "trials.png", dpi=100)
    plt.close(fig)
