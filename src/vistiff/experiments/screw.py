"""Experiment ``screw``: teach a self-tapping screw with modulated rotational stiffness, learn
the ratcheting cycle with a periodic DMP and drive the screw autonomously (teleoperation
paper §3.2, Figs. 10-11).

The tutor's stiffness channel sets the rotational stiffness about the tool axis:
low (0 Nm/rad) to let the tip seat in the cross slot, high (50 Nm/rad) to turn it
90°, then the tool lifts and turns back: a periodic cycle the DMP learns
together with the motion (x, y, z, rotation about z).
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
from vistiff.skills import PeriodicDMP, save_skill
from vistiff.tasks._util import down_yaw
from vistiff.tasks.expert import move_to
from vistiff.tasks.screw import SLOT_DEPTH, _nearest_arm
from vistiff.teach import StiffnessInterface, TeleopLoop, TutorPhase, VirtualTutor

PERIOD = 2.5
K_ROT = (0.0, 50.0)  # the paper's rotational z range, Nm/rad
SWEEP = tuple(float(k) for k in np.geomspace(0.5, K_ROT[1], 6))  # constant k_rz, Nm/rad
FIXED = np.array([2000.0, 2000.0, 500.0, 200.0, 200.0])  # x, y, z (N/m), rot x, y (Nm/rad)


def _interface() -> StiffnessInterface:
    return StiffnessInterface(k_min=(0, 0, 0, 0, 0, K_ROT[0]), k_max=(0, 0, 0, 0, 0, K_ROT[1]),
                              offset=(*FIXED, 0.0))


def _strategy(task) -> list[TutorPhase]:
    top = task.head_top()
    clear, near = top + [0, 0, 0.004], top + [0, 0, 0.002]
    press = top - [0, 0, SLOT_DEPTH + 0.024]  # 12 N at 500 N/m
    y0 = _nearest_arm(task.slot_yaw(), 0.0)
    # 90° plus the blade's play in the slot (≈ 5°): the head turns a quarter exactly, so
    # after turning back the next seat finds the slot where the last one did.
    stroke = np.pi / 2 + np.deg2rad(5.0)
    lo, hi = K_ROT
    return [
        TutorPhase(near, 0.12 * PERIOD, lo, yaw=y0),
        TutorPhase(press, 0.16 * PERIOD, lo, yaw=y0),           # seat: compliant about z
        TutorPhase(press, 0.34 * PERIOD, hi, yaw=y0 - stroke),  # turn: stiff
        TutorPhase(clear, 0.12 * PERIOD, hi, yaw=y0 - stroke),  # withdraw (see docs)
        TutorPhase(clear, 0.26 * PERIOD, hi, yaw=y0),           # turn back in the air
    ]


def _approach(task, pos: np.ndarray, yaw: float) -> None:
    move_to(task, pos, down_yaw(yaw), np.concatenate((FIXED, [K_ROT[1]])))


def _yaw(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = quat.T
    return np.unwrap(np.arctan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z)))


def _teach(out: Path, seed: int, demo_cycles: int, films: Films) -> tuple[float, PeriodicDMP]:
    """The tutor's demonstration (``out/demos.h5``): the depth it reached (m) and the
    periodic DMP fitted to its cycles 2.. ."""
    task = vistiff.make("screw", seed=seed)
    phases = _strategy(task)
    _approach(task, phases[-1].pos, phases[0].yaw)
    iface = _interface()
    tutor = VirtualTutor(phases, iface, np.random.default_rng(seed), position_noise=0.0003,
                         channel_noise=0.05, force_feedback=0.05, channel_axis=5)
    path = out / "demos.h5"
    if path.exists():
        path.unlink()
    with films.film(task, "demonstration", "demonstration by the virtual tutor"):
        TeleopLoop(task, tutor, iface, recorder=DemoRecorder(path)).run(demo_cycles * PERIOD)
    demo = load_demos(path)[0]
    t = demo["time"]
    sel = (t >= PERIOD) & (t < demo_cycles * PERIOD)
    y = np.column_stack([demo["cmd_pos"], _yaw(demo["cmd_quat"]),
                         demo["cmd_stiffness"][:, 5]])[sel]
    return task.depth, PeriodicDMP(5).fit(t[sel] - t[sel][0], y, omega=2 * np.pi / PERIOD)


def run(out: Path | str, quick: bool = False, seed: int = 0, show_progress: bool = True,
        video: bool = False) -> dict:
    """Teach, learn and reproduce the screw; write figures, ``metrics.json``, ``report.md``
    (``video``: MP4s of the demonstration and the reproduction)."""
    out = _output.prepare(out)
    films = Films(out, video)
    demo_cycles, max_cycles = 4, 16
    with Progress(disable=not show_progress, transient=True) as progress:
        bar = progress.add_task("screw: teaching", total=2 + len(SWEEP))
        demo_depth, dmp = _teach(out, seed, demo_cycles, films)
        progress.advance(bar)
        progress.update(bar, description="screw: reproducing")
        rep, log = _drive(dmp, seed, max_cycles, film=lambda task: films.film(
            task, "reproduction", "the learned skill screws alone"))
        learned = _entry(_profile(log), rep, log)
        progress.advance(bar)
        sweep = []
        for k_rot in SWEEP:
            progress.update(bar, description=f"screw: constant {k_rot:.3g} Nm/rad")
            task, klog = _drive(dmp, seed, max_cycles, k_rot=k_rot)
            sweep.append(_entry(k_rot, task, klog))
            progress.advance(bar)
    metrics = {
        "demonstration": {"depth_m": demo_depth, "cycles": demo_cycles, "period_s": PERIOD},
        "reproduction": {"success": bool(rep.success()), "depth_m": rep.depth,
                         "target_depth_m": rep.target_depth,
                         "time_s": float(log["time"][-1] - log["time"][0]),
                         "screw_turn_rad": rep.turned,
                         "peak_force_N": rep.metrics()["peak_force"]},
        "learned": learned,
        "constant_sweep": sweep,
        "dominated_by": [e["stiffness"] for e in _dominance.dominating(sweep, learned)],
        "max_cycles": max_cycles,
        "seed": seed,
        "quick": quick,
    }
    _figure(out / "screw.png", log)
    _dominance.tradeoff_figure(out / "tradeoff.png", sweep, learned, "depth",
                               "depth reached [mm]", 1000.0, "Nm/rad",
                               "Screw: learned vs constant rotational stiffness")
    _save_skill(out, dmp, seed)
    return films.publish(metrics, _report(metrics, dmp), show_progress)


def _drive(dmp: PeriodicDMP, seed: int, max_cycles: int, k_rot: float | None = None,
           film=None) -> tuple:
    """Drive the screw with the learned motion for at most ``max_cycles`` cycles.

    ``k_rot`` None plays the learned rotational stiffness; a float (Nm/rad) holds it
    constant. ``film`` is ``task -> context manager`` or None. Returns the task (its
    metrics restart after the approach) and the log (10 ms samples).
    """
    rep = vistiff.make("screw", seed=seed)
    start = dmp.reset()
    _approach(rep, start[:3], start[3])
    rep.reset_metrics()
    dt, omega = rep.timestep, dmp.omega
    k = np.concatenate((FIXED, [0.0]))
    log = {n: [] for n in ("time", "cmd_z", "z", "force_z", "cmd_yaw", "yaw", "k_rz",
                           "depth")}
    with nullcontext() if film is None else film(rep):
        for i in range(int(max_cycles * PERIOD / dt)):
            v = dmp.step(dt, omega)
            k[5] = np.clip(v[4], *K_ROT) if k_rot is None else k_rot
            rep.controller.command(Command(position=v[:3], orientation=down_yaw(v[3]),
                                           stiffness=k))
            rep.step(1)
            if i % 10 == 0:
                pos, quat = rep.robot.tcp_pose()
                log["time"].append(rep.time)
                log["cmd_z"].append(v[2])
                log["z"].append(pos[2])
                log["force_z"].append(rep.robot.wrench()[2])
                log["cmd_yaw"].append(v[3])
                log["yaw"].append(float(_yaw(quat[None, :])[0]))
                log["k_rz"].append(k[5])
                log["depth"].append(rep.depth)
            if rep.success():
                break
    return rep, {n: np.asarray(v) for n, v in log.items()}


def _profile(log: dict) -> dict:
    """The learned rotational stiffness as played: mean, min, max, Nm/rad."""
    k = log["k_rz"]
    return {"mean": float(k.mean()), "min": float(k.min()), "max": float(k.max())}


def _entry(stiffness, task, log: dict) -> dict:
    """One row of the comparison: success, depth short of the target (m), peak force (N)."""
    return {"stiffness": stiffness, "success": float(task.success()),
            "depth_error": float(max(task.target_depth - task.depth, 0.0)),
            "depth": float(task.depth), "peak_force": float(task.metrics()["peak_force"]),
            "time_s": float(log["time"][-1] - log["time"][0])}


def _report(metrics: dict, dmp: PeriodicDMP) -> str:
    """The report (Markdown) from the metrics and the learned DMP."""
    d, r = metrics["demonstration"], metrics["reproduction"]
    return "\n".join([
        "# Screw: teaching with modulated rotational stiffness, autonomous driving", "",
        f"- The tutor drove the screw {1000 * d['depth_m']:.2f} mm in {d['cycles']} ratchet "
        f"cycles of {d['period_s']} s, the rotational stiffness at 0 Nm/rad to seat and 50 to "
        "turn.",
        f"- Reproduced by the periodic DMP: **{'success' if r['success'] else 'failure'}**, "
        f"depth {1000 * r['depth_m']:.2f} mm (target {1000 * r['target_depth_m']:.1f} mm) "
        f"in {r['time_s']:.1f} s.",
        "- The learned motion with its learned rotational stiffness and with constant ones "
        f"(at most {metrics['max_cycles']} cycles each; peak force at the F/T sensor after "
        "the approach):", "",
        "| profile | k_rz (Nm/rad) | success | depth (mm) | short of target (mm) "
        "| peak force (N) | time (s) |",
        "|---|---|---|---|---|---|---|",
        *[_row(n, e) for n, e in [("learned", metrics["learned"])]
          + [("constant", e) for e in metrics["constant_sweep"]]], "",
        _dominance.sentence(metrics["constant_sweep"], metrics["learned"], "Nm/rad",
                            "success"), "",
        f"- The learned skill is in `skill.npz`: a periodic DMP of {dmp.n_kernels} kernels over "
        f"x, y, z, the rotation about z and its stiffness, Ω = {dmp.omega:.3f} rad/s "
        "(`vistiff.skills.load_skill` rebuilds it).", "", "![screw](screw.png)", "",
        "![trade-off](tradeoff.png)"])


def _row(name: str, e: dict) -> str:
    k = e["stiffness"]
    k = (f"{k:.3g}" if isinstance(k, float)
         else f"{k['mean']:.1f} (range {k['min']:.1f}-{k['max']:.1f})")
    return (f"| {name} | {k} | {e['success']:.0f} | {1000 * e['depth']:.2f} | "
            f"{1000 * e['depth_error']:.2f} | {e['peak_force']:.1f} | {e['time_s']:.1f} |")


def _save_skill(out: Path, dmp: PeriodicDMP, seed: int) -> Path:
    """Write the learned DMP with what its channels mean to ``out/skill.npz``."""
    return save_skill(
        out / "skill.npz", dmp, task="screw", seed=seed,
        channels=["x", "y", "z", "yaw", "k_rz"], units=["m", "m", "m", "rad", "Nm/rad"],
        stiffness_channels=[4], stiffness_range=list(K_ROT), stiffness_unit="Nm/rad",
        orientation="tool pointing down, turned by the yaw channel about the world z axis",
        fixed_stiffness=FIXED.tolist(),
        fixed_stiffness_axes=["x (N/m)", "y (N/m)", "z (N/m)", "rot x (Nm/rad)",
                              "rot y (Nm/rad)"])


def _figure(path: Path, log: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    t = log["time"]
    ax[0].plot(t, log["cmd_z"], label="commanded")
    ax[0].plot(t, log["z"], label="actual")
    ax[0].set_ylabel("z [m]")
    ax[0].legend(fontsize=8)
    ax[1].plot(t, log["force_z"])
    ax[1].set_ylabel("force z [N]")
    ax[2].plot(t, log["cmd_yaw"], label="commanded")
    ax[2].plot(t, log["yaw"], label="actual")
    ax[2].set_ylabel("rotation z [rad]")
    ax[2].legend(fontsize=8)
    ax[3].plot(t, log["k_rz"], color="tab:red")
    ax[3].set_ylabel("rot. stiffness z [Nm/rad]")
    ax[3].set_xlabel("time [s]")
    fig.suptitle("Autonomous screw driving by the learned periodic DMP (cf. paper Fig. 11)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
