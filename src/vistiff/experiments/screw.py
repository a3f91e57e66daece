"""Experiment ``screw``: teach a self-tapping screw with modulated rotational stiffness, learn
the ratcheting cycle with a periodic DMP and drive the screw autonomously (teleoperation
paper §3.2, Figs. 10-11).

The tutor's stiffness channel sets the rotational stiffness about the tool axis:
low (0 Nm/rad) to let the tip seat in the cross slot, high (50 Nm/rad) to turn it
90°, then the tool lifts and turns back: a periodic cycle the DMP learns
together with the motion (x, y, z, rotation about z).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.progress import Progress

import vistiff
from vistiff.command import Command
from vistiff.data import DemoRecorder, load_demos
from vistiff.experiments import _output
from vistiff.experiments._films import Films
from vistiff.skills import PeriodicDMP, save_skill
from vistiff.tasks import Task
from vistiff.tasks._util import down_yaw
from vistiff.tasks.expert import move_to
from vistiff.tasks.screw import SLOT_DEPTH, _nearest_arm
from vistiff.teach import StiffnessInterface, TeleopLoop, TutorPhase, VirtualTutor

PERIOD = 2.5
K_ROT = (0.0, 50.0)  # the paper's rotational z range, Nm/rad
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


DEMO_CYCLES, MAX_CYCLES = 4, 16
_LOG = ("time", "cmd_z", "z", "force_z", "cmd_yaw", "yaw", "k_rz", "depth")


def _teach(out: Path, seed: int, films: Films) -> tuple[dict, float]:
    """The virtual tutor's demonstration (recorded to ``out/demos.h5``) and its depth, m."""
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
        TeleopLoop(task, tutor, iface, recorder=DemoRecorder(path)).run(DEMO_CYCLES * PERIOD)
    return load_demos(path)[0], task.depth


def _learn(demo: dict) -> PeriodicDMP:
    """A periodic DMP of position, yaw and rotational stiffness, from cycles 2..4."""
    t = demo["time"]
    sel = (t >= PERIOD) & (t < DEMO_CYCLES * PERIOD)
    y = np.column_stack([demo["cmd_pos"], _yaw(demo["cmd_quat"]),
                         demo["cmd_stiffness"][:, 5]])[sel]
    return PeriodicDMP(5).fit(t[sel] - t[sel][0], y, omega=2 * np.pi / PERIOD)


def _reproduce(dmp: PeriodicDMP, seed: int, films: Films) -> tuple[Task, dict]:
    """The learned skill drives the screw alone; the task and its log (every 10 ms)."""
    rep = vistiff.make("screw", seed=seed)
    start = dmp.reset()
    _approach(rep, start[:3], start[3])
    dt, omega = rep.timestep, 2 * np.pi / PERIOD
    k = np.concatenate((FIXED, [0.0]))
    log: dict[str, list] = {n: [] for n in _LOG}
    with films.film(rep, "reproduction", "the learned skill screws alone"):
        for i in range(int(MAX_CYCLES * PERIOD / dt)):
            v = dmp.step(dt, omega)
            k[5] = np.clip(v[4], *K_ROT)
            rep.controller.command(Command(position=v[:3], orientation=down_yaw(v[3]),
                                           stiffness=k))
            rep.step(1)
            if i % 10 == 0:
                pos, quat = rep.robot.tcp_pose()
                for name, value in zip(_LOG, (rep.time, v[2], pos[2], rep.robot.wrench()[2],
                                              v[3], float(_yaw(quat[None, :])[0]), k[5],
                                              rep.depth), strict=True):
                    log[name].append(value)
            if rep.success():
                break
    return rep, {n: np.asarray(v) for n, v in log.items()}


def run(out: Path | str, quick: bool = False, seed: int = 0, show_progress: bool = True,
        video: bool = False) -> dict:
    """Teach, learn and reproduce the screw; write figures, ``metrics.json``, ``report.md``
    (``video``: MP4s of the demonstration and the reproduction)."""
    out = _output.prepare(out)
    films = Films(out, video)
    with Progress(disable=not show_progress, transient=True) as progress:
        bar = progress.add_task("screw: teaching", total=2)
        demo, demo_depth = _teach(out, seed, films)
        dmp = _learn(demo)
        progress.advance(bar)
        progress.update(bar, description="screw: reproducing")
        rep, log = _reproduce(dmp, seed, films)
        progress.advance(bar)
    metrics = {
        "demonstration": {"depth_m": demo_depth, "cycles": DEMO_CYCLES, "period_s": PERIOD},
        "reproduction": {"success": bool(rep.success()), "depth_m": rep.depth,
                         "target_depth_m": rep.target_depth,
                         "time_s": float(log["time"][-1] - log["time"][0]),
                         "screw_turn_rad": rep.turned,
                         "peak_force_N": rep.metrics()["peak_force"]},
        "seed": seed,
        "quick": quick,
    }
    _figure(out / "screw.png", log)
    if films.write(show_progress):
        metrics["videos"] = films.metrics()
    _output.write_metrics(out, metrics)
    _save_skill(out, dmp, seed)
    _output.write_report(out, _report(metrics, dmp) + films.report())
    return metrics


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
        f"- The learned skill is in `skill.npz`: a periodic DMP of {dmp.n_kernels} kernels over "
        f"x, y, z, the rotation about z and its stiffness, Ω = {dmp.omega:.3f} rad/s "
        "(`vistiff.skills.load_skill` rebuilds it).", "", "![screw](screw.png)"])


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
