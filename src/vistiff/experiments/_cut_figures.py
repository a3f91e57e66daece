"""Cut: the stage-1 fit check, the demonstrations' cutting force and the figures (stages,
sEMG, reproduction, every trial axis)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vistiff.experiments._verdict_figures import axis_panel
from vistiff.tasks.cut import BOARD_TOP

PAPER_CUTTING_FORCE = (5.0, 14.0)  # N: the cutting force of the paper's Fig. 7


def _demo_paths(demos, origins, s: np.ndarray) -> np.ndarray:
    """The demonstrated targets in the frame of the cut on the normalised-time grid ``s``,
    (n_demos, len(s), 3), m."""
    out = []
    for d, o in zip(demos, origins, strict=True):
        t = d["time"]
        u = (t - t[0]) / (t[-1] - t[0])
        out.append(np.column_stack([np.interp(s, u, d["cmd_pos"][:, j] - o[j])
                                    for j in range(3)]))
    return np.asarray(out)


def stage1_fit(demos, origins, skill, free_motion: float = 0.05) -> dict:
    """How far the stage-1 GMR mean is from the demonstrations' median target, m.

    ``free_motion``: samples whose median target is more than this (m) above the
    goal count as free motion, the rest as near the material.
    """
    s = np.linspace(0.0, 1.0, 200)
    paths = _demo_paths(demos, origins, s)
    mean = skill.motion.predict(s[:, None])[0]
    median = np.median(paths, axis=0)
    gap = np.linalg.norm(mean - median, axis=1)
    spread = np.linalg.norm(paths.max(axis=0) - paths.min(axis=0), axis=1)
    free = median[:, 2] - skill.goal[2] > free_motion
    return {"max_deviation_free_motion_m": float(gap[free].max()) if free.any() else 0.0,
            "max_deviation_near_material_m": float(gap[~free].max()) if (~free).any() else 0.0,
            "max_demo_spread_m": float(spread.max())}


def cutting_force(demos, outcomes: list[dict]) -> dict:
    """The demonstrations' cutting force, N: per demonstration the median and the peak of
    the 100 Hz force while the edge was in the bar (below its top, before it was severed),
    and how many medians lie in the paper's range :data:`PAPER_CUTTING_FORCE`."""
    medians, peaks = [], []
    for d, o in zip(demos, outcomes, strict=True):
        top = BOARD_TOP + o["thickness"]
        severed = o["severed_at"] if np.isfinite(o["severed_at"]) else np.inf
        inside = (d["tcp_pos"][:, 2] < top) & (d["time"] - d["time"][0] < severed)
        f = np.linalg.norm(d["wrench"][inside, :3], axis=1)
        medians.append(float(np.median(f)) if f.size else float("nan"))
        peaks.append(float(f.max()) if f.size else float("nan"))
    lo, hi = PAPER_CUTTING_FORCE
    return {"median": medians, "peak": peaks, "paper_range": [lo, hi],
            "medians_in_paper_range": int(sum(lo <= f <= hi for f in medians))}


def draw(out: Path, demos, origins, teacher, skill, logs: dict, m: dict, k_min: float,
         k_max: float) -> None:
    """Write every figure of the experiment into ``out``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _stage_one(out, demos, origins, skill, plt)
    _stage_two(out, demos, origins, skill, k_min, k_max, plt)
    if teacher is not None:
        _emg(out, teacher, plt)
    else:
        _emg_recorded(out, demos[0], plt)
    _reproduction(out, {name.replace("_", " ") + ("" if name == "learned" else " N/m"): log
                        for name, log in logs.items()}, plt)
    _trials(out, m, plt)


def _stage_one(out: Path, demos, origins, skill, plt) -> None:
    s = np.linspace(0, 1, 200)
    mean, cov = skill.motion.predict(s[:, None])
    fig, ax = plt.subplots(1, 1, figsize=(7, 4))
    for path in _demo_paths(demos, origins, s):
        ax.plot(s, path[:, 2], color="0.7", lw=0.8)
    sd = np.sqrt(cov[:, 2, 2])
    ax.plot(s, mean[:, 2], color="tab:blue", label="GMR mean")
    ax.fill_between(s, mean[:, 2] - 2 * sd, mean[:, 2] + 2 * sd, alpha=0.3, label="±2σ")
    ax.set_xlabel("normalised time s")
    ax.set_ylabel("target z above the board [m]")
    ax.legend()
    ax.set_title("Stage 1: time → motion (5 Gaussians; cf. Fig. 4)")
    fig.tight_layout()
    fig.savefig(out / "cut_motion.png", dpi=110)
    plt.close(fig)


def _stage_two(out: Path, demos, origins, skill, k_min, k_max, plt) -> None:
    fig, ax = plt.subplots(1, 1, figsize=(7, 4))
    q = np.linspace(0, 1, 200)
    m2, c2 = skill.activation.predict(q[:, None])
    for d, o in zip(demos, origins, strict=True):
        contact = skill.contact_mask(d["tcp_pos"] - o, d["wrench"][:, :3])
        if contact.any():
            dist = np.linalg.norm(d["tcp_pos"][contact] - o - skill.goal, axis=1)
            ax.plot(dist / dist[0], (d["cmd_stiffness"][contact][:, 2] - k_min) / (k_max - k_min),
                    ".", ms=2, color="0.6")
    ax.plot(q, m2[:, 0], color="tab:red", label="GMR mean")
    ax.fill_between(q, m2[:, 0] - 2 * np.sqrt(c2[:, 0, 0]), m2[:, 0] + 2 * np.sqrt(c2[:, 0, 0]),
                    color="tab:red", alpha=0.2)
    ax.set_xlabel("normalised remaining distance Δp")
    ax.set_ylabel("activation")
    ax.legend()
    ax.set_title("Stage 2: distance → activation (10 Gaussians; cf. Fig. 5)")
    fig.tight_layout()
    fig.savefig(out / "cut_activation.png", dpi=110)
    plt.close(fig)


def _emg(out: Path, teacher, plt) -> None:
    """The first demonstration's muscles: raw sEMG, conditioned RMS, co-contraction."""
    log = {k: np.asarray(v) for k, v in teacher.log.items()}
    raw = np.vstack(teacher.raw)
    fig, ax = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    t_raw = np.arange(raw.shape[0]) / teacher.muscles.fs
    for c, name in enumerate(("flexor", "extensor")):
        ax[0].plot(t_raw, raw[:, c], lw=0.3, label=name)
        ax[1].plot(log["time"], log["rms"][:, c], label=f"{name} RMS (MVC)")
        ax[1].plot(log["time"], log["activation_true"][:, c], ls="--", lw=0.8,
                   label=f"{name} activation (model)")
    ax[2].plot(log["time"], log["co_contraction"], label="co-contraction c (model)")
    ax[2].plot(log["time"], log["activation"], label="calibrated sEMG activation a")
    ax[3].plot(log["time"], 1000 * log["sensed_error"], color="tab:red")
    ax[0].set_ylabel("raw sEMG")
    ax[1].set_ylabel("activation")
    ax[2].set_ylabel("co-contraction")
    ax[3].set_ylabel("sensed error [mm]")
    ax[3].set_xlabel("time [s]")
    for a in ax[:3]:
        a.legend(fontsize=7)
    fig.suptitle("Demonstration 1: the teacher's muscles and the sEMG chain")
    fig.tight_layout()
    fig.savefig(out / "cut_emg.png", dpi=110)
    plt.close(fig)


def _emg_recorded(out: Path, demo, plt) -> None:
    """A recorded demonstration's sEMG chain (``emg_raw`` and ``emg`` streams), or its
    commanded stiffness alone when it has none."""
    raw, emg = demo.streams.get("emg_raw"), demo.streams.get("emg")
    fig, ax = plt.subplots(3 if emg is not None else 1, 1, figsize=(9, 7), sharex=True,
                           squeeze=False)
    ax = ax[:, 0]
    if emg is not None and raw is not None:
        for c in range(raw["raw"].shape[1]):
            ax[0].plot(raw["time"], raw["raw"][:, c], lw=0.3, label=f"channel {c}")
            ax[1].plot(emg["time"], emg["rms"][:, c], label=f"channel {c} RMS (MVC)")
        ax[2].plot(emg["time"], emg["stiffness"], label="stiffness from the muscles")
        ax[0].set_ylabel("raw sEMG")
        ax[1].set_ylabel("activation")
        ax[0].legend(fontsize=7)
        ax[1].legend(fontsize=7)
    ax[-1].plot(demo["time"], demo["cmd_stiffness"][:, 2], lw=0.8, label="commanded K_z")
    ax[-1].set_ylabel("stiffness [N/m]")
    ax[-1].set_xlabel("time [s]")
    ax[-1].legend(fontsize=7)
    fig.suptitle(f"Recorded demonstration {demo.name}: the stiffness channel")
    fig.tight_layout()
    fig.savefig(out / "cut_emg.png", dpi=110)
    plt.close(fig)


def _reproduction(out: Path, logs: dict, plt) -> None:
    fig, ax = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    for name, log in logs.items():
        ax[0].plot(log["time"], log["force"], label=name)
        ax[1].plot(log["time"], 100 * log["error"], label=name)
        ax[2].plot(log["time"], log["k"], label=name)
        ax[3].plot(log["time"], 100 * (log["z"] - BOARD_TOP), label=name)
    ax[0].set_ylabel("force [N]")
    ax[1].set_ylabel("tracking error [cm]")
    ax[2].set_ylabel("stiffness [N/m]")
    ax[3].set_ylabel("edge above board [cm]")
    ax[3].set_xlabel("time [s]")
    ax[0].legend(fontsize=7, ncol=2)
    fig.suptitle("Autonomous cutting of the first trial bar (cf. Figs. 6-7)")
    fig.tight_layout()
    fig.savefig(out / "cut_reproduction.png", dpi=110)
    plt.close(fig)


def _trials(out: Path, m: dict, plt) -> None:
    """Every scored axis: the constant sweep against the learned profile (cut_trials.png)."""
    fig, panels = plt.subplots(2, 3, figsize=(13, 7.5))
    for ax, axis in zip(panels.ravel(), m["axes"], strict=True):
        axis_panel(ax, m, axis)
    panels[0, 0].legend(fontsize=8, loc="best")
    fig.suptitle(f"Cut: {m['trials']} bars per profile, the same for every profile "
                 "(mean and 95 % bootstrap interval)")
    fig.tight_layout()
    fig.savefig(out / "cut_trials.png", dpi=100)
    plt.close(fig)
