"""Experiment ``cut``: sEMG-guided stiffness (Xia et al. 2025, §2-3).

A virtual tutor "wearing" two antagonist sEMG sensors teleoperates cutting
demonstrations on ``cut``: its co-contraction rises while the blade meets the
material; the synthetic sEMG goes through the real conditioning chain
(notch, band limits, rectification, MVC, RMS) and the calibrated activation
sets the robot's stiffness (k = 300 + a·(2500 − 300) N/m). The dual-stage
model then learns time → motion (GMR, 5 Gaussians) and normalised remaining
distance → activation (GMR, 10 Gaussians); the robot cuts on its own with the
blended stiffness K_d = αK_c + βK_v (α = 1 in free motion, 0 in contact), and,
for comparison, with a constant 300 N/m.
"""

from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path

import numpy as np
from rich.progress import Progress

import vistiff
from vistiff.command import Command
from vistiff.data import DemoRecorder, load_demos
from vistiff.experiments import _dominance, _output
from vistiff.experiments._films import Films
from vistiff.signals import antagonist_activation, emg_activation, synthetic_emg
from vistiff.skills import DualStageSkill, save_skill
from vistiff.tasks.cut import BOARD_TOP
from vistiff.teach import StiffnessInterface, TeleopLoop, TutorPhase, VirtualTutor

K_MIN, K_MAX = 300.0, 2500.0  # the paper's stiffness range, N/m
K_ROT = 30.0  # constant rotational stiffness, Nm/rad
EMG_FS, WINDOW, SHIFT = 2000.0, 100, 20  # 50 ms RMS every 10 ms
FORCE_CONTACT, DIST_CONTACT = 5.0, 0.05  # the paper's contact thresholds
DURATION = 8.0
OBJECT = {"thickness": 0.03, "threshold": 20.0}
SWEEP = tuple(float(k) for k in np.geomspace(K_MIN, K_MAX, 6))  # constant stiffnesses, N/m


def _interface() -> StiffnessInterface:
    # Channel = calibrated activation in [0, 1]; linear map onto the stiffness range.
    return StiffnessInterface(v_max=1.0, k_min=(K_MIN,) * 3 + (0.0,) * 3,
                              k_max=(K_MAX,) * 3 + (0.0,) * 3,
                              offset=(0, 0, 0, K_ROT, K_ROT, K_ROT), mapping="linear")


class EMGTutor(VirtualTutor):
    """A tutor whose stiffness channel is its conditioned, calibrated sEMG co-contraction."""

    def __init__(self, *args, activation: np.ndarray, activation_dt: float, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.activation, self.activation_dt = activation, activation_dt

    def read(self, t: float, dt: float):
        reading = super().read(t, dt)
        i = min(int(t / self.activation_dt), self.activation.size - 1)
        reading.channel = float(np.clip(self.activation[i], 0.0, 1.0))
        return reading


def _plan(task) -> tuple[list[TutorPhase], np.ndarray]:
    x, y = task.cut_xy
    top = BOARD_TOP + task.thickness
    phases = [TutorPhase(np.array([x, y, top + 0.06]), 2.0, K_MIN),
              TutorPhase(np.array([x, y, top + 0.002]), 1.5, K_MIN),
              TutorPhase(np.array([x, y, BOARD_TOP - 0.015]), 3.0, K_MAX),
              # Through: relax onto the board (the blade rests on it).
              TutorPhase(np.array([x, y, BOARD_TOP + 0.001]), 1.5, K_MIN)]
    return phases, np.array([x, y, BOARD_TOP])


def _co_contraction(t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The tutor's intended co-contraction: relaxed, stiffening while cutting, then relaxing."""
    a = np.where(t < 3.5, 0.05, 0.05 + 0.8 * np.clip((t - 3.5) / 0.8, 0, 1))
    a = np.where(t > 6.5, 0.05 + 0.8 * np.clip(1 - (t - 6.5) / 0.6, 0, 1), a)
    return np.clip(a * (1 + 0.1 * rng.standard_normal()), 0, 1)


def _muscles(co: np.ndarray) -> np.ndarray:
    """Flexor and extensor envelopes (T, 2) over their resting tone, co-contracting by ``co``.

    With both muscles rising by ``co``, ½Σ max(aᵢ − aᵢ(0), 0) recovers ``co``.
    """
    return np.array([0.08, 0.06]) + co[:, None]


def _demonstrate(out: Path, n: int, seed: int, progress, bar,
                films: Films) -> tuple[list, list]:
    path = out / "demos.h5"
    if path.exists():
        path.unlink()
    rec = DemoRecorder(path)
    activations = []
    for i in range(n):
        rng = np.random.default_rng(seed * 100 + i)
        task = vistiff.make("cut", seed=seed, **OBJECT)
        phases, _ = _plan(task)
        t = np.arange(0.0, DURATION + 0.5, 1 / EMG_FS)
        env = _muscles(_co_contraction(t, rng))
        raw = synthetic_emg(env, rng, fs=EMG_FS, mains_amplitude=0.3, artefacts=0.5)
        act = emg_activation(raw, EMG_FS, mvc=1.0, window=WINDOW, shift=SHIFT, causal=True)
        co = antagonist_activation(act, baseline=act[:50].mean(axis=0))
        activations.append(co)
        tutor = EMGTutor(phases, _interface(), rng, activation=co, activation_dt=SHIFT / EMG_FS,
                         position_noise=0.001, channel_noise=0.0, force_feedback=0.02)
        with (films.film(task, "demonstration", "demonstration by the sEMG tutor") if i == 0
              else nullcontext()):
            TeleopLoop(task, tutor, _interface(), recorder=rec, record_every=10).run(DURATION)
        progress.advance(bar)
    return load_demos(path), activations


def _learn(demos, goal: np.ndarray) -> DualStageSkill:
    data = [{"time": d["time"], "cmd_pos": d["cmd_pos"], "tcp_pos": d["tcp_pos"],
             "wrench": d["wrench"],
             "activation": (d["cmd_stiffness"][:, 2] - K_MIN) / (K_MAX - K_MIN)}
            for d in demos]
    return DualStageSkill(goal, DURATION, K_MIN, K_MAX, k_constant=K_MIN, k_rot=K_ROT).fit(data)


def _reproduce(skill: DualStageSkill, seed: int, k_const: float | None,
               films: Films | None) -> dict:
    """Play the skill at 1 kHz; ``k_const`` (N/m) replaces its stiffness throughout, None
    plays the learned one. ``films`` None films nothing."""
    task = vistiff.make("cut", seed=seed, **OBJECT)
    dt = task.timestep
    skill.reset()
    log = {k: [] for k in ("time", "force", "error", "k")}
    variable = k_const is None
    kind = "variable (sEMG-learned)" if variable else f"constant {k_const:.0f} N/m"
    with (nullcontext() if films is None else
          films.film(task, f"reproduction_{kind.split()[0]}", f"reproduction, {kind} stiffness")):
        for i in range(int(DURATION / dt)):
            pos = task.data.site_xpos[task.robot.tcp_id].copy()
            force = task.robot.wrench()[:3]
            cmd = skill.command(i * dt, pos, force)
            if not variable:
                cmd = Command(position=cmd.position, orientation=cmd.orientation,
                              stiffness=[k_const] * 3 + [K_ROT] * 3)
            task.controller.command(cmd)
            task.step(1)
            if i % 10 == 0:
                log["time"].append(task.time)
                log["force"].append(float(np.linalg.norm(force)))
                log["error"].append(float(np.linalg.norm(cmd.position - pos)))
                log["k"].append(float(cmd.stiffness[0]))
    log = {k: np.asarray(v) for k, v in log.items()}
    return {"cut_through": bool(task.success()), "depth_m": task.depth,
            "max_stiffness_N_per_m": float(log["k"].max()),
            "final_stiffness_N_per_m": float(log["k"][-1]),
            "final_error_m": float(log["error"][-1]),
            "peak_force_N": task.metrics()["peak_force"], "log": log}


def _entry(stiffness, r: dict) -> dict:
    """One row of the comparison: cut through, final tracking error (m), peak force (N)."""
    if "log" in r:
        r.pop("log")
    return {"stiffness": stiffness, "success": float(r["cut_through"]),
            "final_error": r["final_error_m"], "depth": r["depth_m"],
            "peak_force": r["peak_force_N"]}


def _sweep_lines(m: dict) -> list[str]:
    """The sweep table and the verdicts, computed from ``m``."""
    rows = [("learned", m["learned"])] + [("constant", e) for e in m["constant_sweep"]]
    smallest = m["smallest_cutting_constant"]
    return [
        "| profile | stiffness (N/m) | cut through | depth (mm) | final error (cm) "
        "| peak force (N) |", "|---|---|---|---|---|---|",
        *(f"| {name} | " + (f"{e['stiffness']:.0f}" if isinstance(e["stiffness"], float)
                            else f"max {e['stiffness']['max']:.0f}, final "
                                 f"{e['stiffness']['final']:.0f}")
          + f" | {e['success']:.0f} | {1000 * e['depth']:.1f} | {100 * e['final_error']:.2f} "
          f"| {e['peak_force']:.1f} |" for name, e in rows), "",
        ("No constant stiffness of the sweep cut through." if smallest is None else
         f"The smallest constant stiffness of the sweep that cut through: {smallest:.0f} N/m."),
        "", _dominance.sentence(m["constant_sweep"], m["learned"], "N/m", "cut through"), ""]


def run(out: Path | str, quick: bool = False, seed: int = 0, show_progress: bool = True,
        video: bool = False) -> dict:
    """Demonstrate, learn the dual-stage model, reproduce with variable and constant stiffness
    (``video``: MP4s of the first demonstration and both reproductions)."""
    out = _output.prepare(out)
    films = Films(out, video)
    n = 3 if quick else 6
    with Progress(disable=not show_progress, transient=True) as progress:
        bar = progress.add_task("cut: demonstrations", total=n + 2 + len(SWEEP))
        demos, _ = _demonstrate(out, n, seed, progress, bar, films)
        _, goal = _plan(vistiff.make("cut", seed=seed, **OBJECT))
        skill = _learn(demos, goal)
        progress.update(bar, description="cut: reproducing")
        variable = _reproduce(skill, seed, None, films)
        progress.advance(bar)
        constant = _reproduce(skill, seed, K_MIN, films)
        progress.advance(bar)
        sweep = []
        for k in SWEEP:
            progress.update(bar, description=f"cut: constant {k:.0f} N/m")
            sweep.append(_entry(k, _reproduce(skill, seed, k, None)))
            progress.advance(bar)
    logs = {"variable": variable.pop("log"), "constant": constant.pop("log")}
    learned = _entry({"max": variable["max_stiffness_N_per_m"],
                      "final": variable["final_stiffness_N_per_m"]}, variable)
    cutting = [e["stiffness"] for e in sweep if e["success"]]
    metrics = {"variable": variable, "constant": constant, "learned": learned,
               "constant_sweep": sweep,
               "dominated_by": [e["stiffness"] for e in _dominance.dominating(sweep, learned)],
               "smallest_cutting_constant": min(cutting) if cutting else None,
               "demonstrations": n,
               "demo_cut_through": [bool(d["cmd_stiffness"][:, 2].max() > 1500) for d in demos],
               "seed": seed, "quick": quick, "object": OBJECT}
    _figures(out, demos, skill, logs)
    _dominance.tradeoff_figure(out / "cut_tradeoff.png", sweep, learned, "depth",
                               "depth cut [mm]", 1000.0, "N/m",
                               "Cut: learned vs constant stiffness")
    save_skill(out / "skill.npz", skill, task="cut", seed=seed, task_options=OBJECT)
    v, c = variable, constant
    return films.publish(metrics, "\n".join([
        "# Cutting with sEMG-guided stiffness (dual-stage GMM/GMR)", "",
        "| | cut through | max stiffness (N/m) | final stiffness (N/m) | final error (cm) "
        "| peak force (N) |", "|---|---|---|---|---|---|",
        *(f"| {name} | {r['cut_through']} | {r['max_stiffness_N_per_m']:.0f} | "
          f"{r['final_stiffness_N_per_m']:.0f} | {100 * r['final_error_m']:.2f} | "
          f"{r['peak_force_N']:.1f} |" for name, r in (("variable", v), ("constant", c))),
        "", "Constant-stiffness sweep (the same learned motion, 6 log-spaced stiffnesses over "
        "the paper's range):", "", *_sweep_lines(metrics),
        f"The learned dual-stage skill ({skill.motion.priors_.size} Gaussians for time → "
        f"motion, {skill.activation.priors_.size} for distance → activation) is in "
        "`skill.npz` (`vistiff.skills.load_skill` rebuilds it).",
        "", "![motion](cut_motion.png)", "", "![activation](cut_activation.png)", "",
        "![reproduction](cut_reproduction.png)", "", "![trade-off](cut_tradeoff.png)"]),
        show_progress)


def _figures(out: Path, demos, skill: DualStageSkill, logs: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    s = np.linspace(0, 1, 200)
    mean, cov = skill.motion.predict(s[:, None])
    fig, ax = plt.subplots(1, 1, figsize=(7, 4))
    for d in demos:
        ax.plot(d["time"] / d["time"][-1], d["cmd_pos"][:, 2], color="0.7", lw=0.8)
    sd = np.sqrt(cov[:, 2, 2])
    ax.plot(s, mean[:, 2], color="tab:blue", label="GMR mean")
    ax.fill_between(s, mean[:, 2] - 2 * sd, mean[:, 2] + 2 * sd, alpha=0.3, label="±2σ")
    ax.set_xlabel("normalised time s")
    ax.set_ylabel("z [m]")
    ax.legend()
    ax.set_title("Stage 1: time → motion (5 Gaussians; cf. Fig. 4)")
    fig.tight_layout()
    fig.savefig(out / "cut_motion.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(1, 1, figsize=(7, 4))
    q = np.linspace(0, 1, 200)
    m2, c2 = skill.activation.predict(q[:, None])
    for d in demos:
        contact = skill.contact_mask(d["tcp_pos"], d["wrench"][:, :3])
        if contact.any():
            dist = np.linalg.norm(d["tcp_pos"][contact] - skill.goal, axis=1)
            ax.plot(dist / dist[0], (d["cmd_stiffness"][contact][:, 2] - K_MIN) / (K_MAX - K_MIN),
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

    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for name, log in logs.items():
        ax[0].plot(log["time"], log["force"], label=name)
        ax[1].plot(log["time"], 100 * log["error"], label=name)
        ax[2].plot(log["time"], log["k"], label=name)
    ax[0].set_ylabel("force [N]")
    ax[1].set_ylabel("tracking error [cm]")
    ax[2].set_ylabel("stiffness [N/m]")
    ax[2].set_xlabel("time [s]")
    ax[0].legend()
    fig.suptitle("Autonomous cutting: learned variable vs constant 300 N/m (cf. Figs. 6-7)")
    fig.tight_layout()
    fig.savefig(out / "cut_reproduction.png", dpi=110)
    plt.close(fig)
