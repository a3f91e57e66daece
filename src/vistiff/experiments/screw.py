"""Experiment ``screw``: teach a self-tapping screw with modulated rotational stiffness, learn
the ratcheting cycle with a periodic DMP and drive the screw autonomously (teleoperation
paper §3.2, Figs. 10-11); then compare the learned stiffness with constant ones on
misaligned slots and ablate the seating stiffness.

The teacher's stiffness channel sets the rotational stiffness about the tool axis
(0-50 Nm/rad). The headline teacher is :class:`~vistiff.teach.ReactiveTeacher`: it
follows the ratchet path (seat, turn, withdraw, turn back in the air) and chooses the
stiffness from the rotation error it sees, with the one parameter set
:data:`~vistiff.teach.HUMAN`. The paper's scripted schedule (0 Nm/rad to seat, 50 to
turn) stays as ``teacher="scripted"``. A 5-channel periodic DMP learns x, y, z, the
rotation about z and its stiffness.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from rich.progress import Progress

import vistiff
from vistiff.data import DemoRecorder, load_demos
from vistiff.errors import InvalidArgumentError
from vistiff.experiments import _dominance, _output
from vistiff.experiments import _screw_trials as trials
from vistiff.experiments._films import Films
from vistiff.experiments._screw_trials import FIXED, K_ROT, PERIOD, PRESS, STROKE, TURN_TIME
from vistiff.skills import PeriodicDMP, save_skill
from vistiff.tasks._util import down_yaw
from vistiff.tasks.expert import move_to
from vistiff.tasks.screw import nearest_arm
from vistiff.teach import (
    HUMAN,
    ReactiveTeacher,
    StiffnessInterface,
    TeleopLoop,
    TutorPhase,
    VirtualTutor,
)

SWEEP = tuple(float(k) for k in np.geomspace(0.5, K_ROT[1], 6))  # constant k_rz, Nm/rad
SEATING = (0.0, 0.3, 1.0, 3.0, 10.0, 50.0)  # seating-stage k_rz of the ablation, Nm/rad
MODES = {"quick": {"trials": 2, "trial_cycles": 8, "seeds": 3},
         "full": {"trials": 10, "trial_cycles": 10, "seeds": 20}}
REPRODUCTION_CYCLES = 16


def _interface() -> StiffnessInterface:
    return StiffnessInterface(k_min=(0, 0, 0, 0, 0, K_ROT[0]), k_max=(0, 0, 0, 0, 0, K_ROT[1]),
                              offset=(*FIXED, 0.0))


def _cycle(task, k_seat: float = 0.0, k_turn: float = 0.0) -> list[TutorPhase]:
    """One ratchet cycle of :data:`PERIOD` s: near the head, press (seat), turn, withdraw,
    turn back in the air; ``k_seat``/``k_turn`` are the scripted stiffnesses (Nm/rad).

    The yaws are relative to the start, which :func:`_approach` lines up with the slot
    as the teacher sees it then (:func:`_slot_arm`).
    """
    top = task.head_top()
    clear, near, press = top + [0, 0, 0.004], top + [0, 0, 0.002], top - [0, 0, PRESS]
    return [
        TutorPhase(near, 0.12 * PERIOD, k_seat, yaw=0.0),
        TutorPhase(press, 0.16 * PERIOD, k_seat, yaw=0.0),        # seat
        TutorPhase(press, TURN_TIME, k_turn, yaw=-STROKE),        # turn
        TutorPhase(clear, 0.12 * PERIOD, k_turn, yaw=-STROKE),    # withdraw (see docs)
        TutorPhase(clear, 0.26 * PERIOD, k_turn, yaw=0.0),        # turn back in the air
    ]


def _slot_arm(task) -> float:
    """The slot arm nearest to the tool's home yaw (0), rad."""
    return nearest_arm(task.slot_yaw(), 0.0)


def _teacher(task, iface: StiffnessInterface, rng: np.random.Generator, teacher: str):
    """The demonstrator: the reactive human model on the rotation channel, or the scripted
    schedule (0 Nm/rad to seat, 50 to turn; an option, not a finding)."""
    if teacher == "reactive":
        return ReactiveTeacher(_cycle(task), iface, rng, force_feedback=0.05, channel_axis=5)
    return VirtualTutor(_cycle(task, *K_ROT), iface, rng, position_noise=0.0003,
                        channel_noise=0.05, force_feedback=0.05, channel_axis=5,
                        tempo_noise=HUMAN.tempo_cv)


def _approach(task, pos: np.ndarray, yaw: float) -> None:
    move_to(task, pos, down_yaw(yaw), np.concatenate((FIXED, [K_ROT[1]])))


def _yaw(quat: np.ndarray) -> np.ndarray:
    w, x, y, z = quat.T
    return np.unwrap(np.arctan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z)))


def _teach(out: Path, seed: int, demo_cycles: int, films: Films,
           teacher: str) -> tuple[dict, PeriodicDMP]:
    """The demonstration (``out/demos.h5``): what it did (depth m, duration s, the
    commanded k_rz Nm/rad) and the periodic DMP fitted to its cycles 2.. (each cycle
    stretched onto :data:`PERIOD`)."""
    task = vistiff.make("screw", seed=seed)
    phases = _cycle(task)
    _approach(task, phases[-1].pos, _slot_arm(task))
    iface = _interface()
    tutor = _teacher(task, iface, np.random.default_rng([seed, 7]), teacher)
    path = out / "demos.h5"
    if path.exists():
        path.unlink()
    with films.film(task, "demonstration", f"demonstration by the {teacher} teacher"):
        # The longest the cycles can take (each segment at most 1.3 × nominal).
        TeleopLoop(task, tutor, iface, recorder=DemoRecorder(path)).run(
            demo_cycles * PERIOD * 1.3)
    demo = load_demos(path)[0]
    t, starts = demo["time"], tutor.cycle_starts
    ts, ys = [], []
    for c in range(1, demo_cycles):
        sel = (t >= starts[c]) & (t < starts[c + 1])
        ts.append((c - 1) * PERIOD + (t[sel] - starts[c]) * PERIOD / (starts[c + 1] - starts[c]))
        ys.append(np.column_stack([demo["cmd_pos"], _yaw(demo["cmd_quat"]),
                                   demo["cmd_stiffness"][:, 5]])[sel])
    dmp = PeriodicDMP(5).fit(np.concatenate(ts), np.concatenate(ys), omega=2 * np.pi / PERIOD)
    k = demo["cmd_stiffness"][:, 5]
    return {"depth_m": task.depth, "cycles": demo_cycles, "period_s": PERIOD,
            "duration_s": float(t[-1]),
            "k_rz_Nm_per_rad": {"min": float(k.min()), "median": float(np.median(k)),
                                "max": float(k.max())}}, dmp


def run(out: Path | str, quick: bool = False, seed: int = 0, show_progress: bool = True,
        video: bool = False, teacher: str = "reactive") -> dict:
    """Teach, learn and reproduce the screw, compare stiffness profiles under a misaligned
    slot and ablate the seating stiffness; write figures, ``metrics.json``, ``report.md``.

    Parameters
    ----------
    out : path
        Output folder.
    quick : bool
        Fewer misaligned trials, shorter ones and fewer ablation seeds (:data:`MODES`).
    seed : int
        Seed of the scene, of the teacher's noise and of the misalignments.
    video : bool
        Also write MP4s of the demonstration and the reproduction.
    teacher : {"reactive", "scripted"}
        The simulated human (:class:`~vistiff.teach.ReactiveTeacher` on the rotation
        channel) or the scripted 0/50 Nm/rad schedule (not a finding).
    """
    if teacher not in ("reactive", "scripted"):
        raise InvalidArgumentError(f"teacher must be 'reactive' or 'scripted', got {teacher!r}")
    out = _output.prepare(out)
    films = Films(out, video)
    mode = MODES["quick" if quick else "full"]
    demo_cycles = 4
    with Progress(disable=not show_progress, transient=True) as progress:
        bar = progress.add_task("screw: teaching",
                                total=2 + (1 + len(SWEEP)) * mode["trials"]
                                + len(SEATING) * mode["seeds"])
        demo, dmp = _teach(out, seed, demo_cycles, films, teacher)
        progress.advance(bar)
        progress.update(bar, description="screw: reproducing")
        rep, log = vistiff.make("screw", seed=seed), {}
        trials.drive(rep, dmp, PERIOD, REPRODUCTION_CYCLES, log=log, film=lambda task: films.film(
            task, "reproduction", "the learned skill screws alone"))
        log = {n: np.asarray(v) for n, v in log.items()}
        progress.advance(bar)
        comparison = _comparison(dmp, log, seed, rep.head_yaw, mode, progress, bar)
        ablation = _ablation(seed, mode["seeds"], progress, bar)
    metrics = _metrics(demo, rep, log, comparison, ablation, seed, quick, teacher, mode)
    _figure(out / "screw.png", log)
    _dominance.tradeoff_figure(out / "tradeoff.png", comparison["constant_sweep"],
                               comparison["learned"], "depth", "depth reached [mm], mean",
                               1000.0, "Nm/rad", "Screw: learned vs constant rotational "
                               "stiffness, misaligned slot")
    _save_skill(out, dmp, seed)
    return films.publish(metrics, _report(metrics, dmp), show_progress)


def _comparison(dmp: PeriodicDMP, log: dict, seed: int, head_yaw: float, mode: dict,
                progress, bar) -> dict:
    """The learned profile and the constant sweep on the same misaligned slots of scene
    ``seed`` (its slot at ``head_yaw`` rad when taught)."""
    deltas = trials.misalignments(mode["trials"], np.random.default_rng([seed, 11]))
    profiles = [("learned", None), *[(f"{k:.3g}", k) for k in SWEEP]]
    records = {name: [] for name, _ in profiles}
    for i, delta in enumerate(deltas):
        task = trials.misaligned_scene(seed, head_yaw, float(delta))
        for name, k_rot in profiles:  # every profile on this slot, restarting the scene
            progress.update(bar, description=f"screw: misaligned slot {i + 1}, k_rz {name}")
            trials.drive(task, dmp, PERIOD, mode["trial_cycles"], k_rot=k_rot)
            records[name].append(trials.outcome(task, float(delta)))
            progress.advance(bar)
    learned = trials.summarise(_profile(log), records.pop("learned"))
    return {"misalignments": deltas.tolist(), "learned": learned,
            "constant_sweep": [trials.summarise(float(k), records[name])
                               for name, k in profiles[1:]]}


def _ablation(seed: int, n_seeds: int, progress, bar) -> list[dict]:
    """The seating ablation: every stiffness of :data:`SEATING` on the same ``n_seeds``
    scenes and misalignments."""
    deltas = trials.misalignments(n_seeds, np.random.default_rng([seed, 13]))
    records = {k: [] for k in SEATING}
    for i, delta in enumerate(deltas):
        task = vistiff.make("screw", seed=seed + i)
        for k in SEATING:
            progress.update(bar, description=f"screw: seating at {k:.3g} Nm/rad, scene {i + 1}")
            records[k].append(trials.seating_trial(task, k, float(delta)))
            progress.advance(bar)
    return [trials.seating_entry(k, records[k]) for k in SEATING]


def _metrics(demo, rep, log, comparison, ablation, seed, quick, teacher, mode) -> dict:
    dom = _dominance.dominating(comparison["constant_sweep"], comparison["learned"])
    return {
        "demonstration": demo,
        "reproduction": {"success": bool(rep.success()), "depth_m": rep.depth,
                         "target_depth_m": rep.target_depth,
                         "time_s": float(log["time"][-1] - log["time"][0]),
                         "screw_turn_rad": rep.turned,
                         "peak_force_N": rep.metrics()["peak_force"]},
        **comparison,
        "dominated_by": [e["stiffness"] for e in dom],
        "seating_ablation": ablation,
        "thread": {"start_force_N": rep.start_force, "full_force_N": rep.full_force,
                   "jam_angle_rad": rep.jam_angle,
                   "drive_torque_Nm": [rep.torque_start, rep.torque_engaged]},
        "reproduction_cycles": REPRODUCTION_CYCLES, "trial_cycles": mode["trial_cycles"],
        "teacher": teacher, "seed": seed, "quick": quick,
    }


def _profile(log: dict) -> dict:
    """The learned rotational stiffness as played: mean, min, max, Nm/rad."""
    k = log["k_rz"]
    return {"mean": float(k.mean()), "min": float(k.min()), "max": float(k.max())}


def _report(m: dict, dmp: PeriodicDMP) -> str:
    """The report (Markdown) from the metrics and the learned DMP."""
    d, r = m["demonstration"], m["reproduction"]
    n, cycles = len(m["misalignments"]), m["trial_cycles"]
    return "\n".join([
        "# Screw: teaching with modulated rotational stiffness, autonomous driving", "",
        f"- Teacher: {m['teacher']}. It drove the screw {1000 * d['depth_m']:.2f} mm in "
        f"{d['duration_s']:.1f} s of teleoperation (ratchet cycles of about {d['period_s']} s; "
        f"cycles 2-{d['cycles']} learned), commanding {d['k_rz_Nm_per_rad']['min']:.1f}-"
        f"{d['k_rz_Nm_per_rad']['max']:.1f} Nm/rad about the tool axis (median "
        f"{d['k_rz_Nm_per_rad']['median']:.1f}); the learned profile plays "
        f"{_range(m['learned']['stiffness'])} Nm/rad.",
        f"- Reproduced by the periodic DMP: **{'success' if r['success'] else 'failure'}**, "
        f"depth {1000 * r['depth_m']:.2f} mm (target {1000 * r['target_depth_m']:.1f} mm) "
        f"in {r['time_s']:.1f} s.",
        f"- The slot turned by a random misalignment (uniform in ±{trials.MISALIGN} rad), {n} "
        f"trials, the same for every row, at most {cycles} cycles each (mean ± sd over "
        "trials; peak force at the F/T sensor after the approach):", "",
        "| profile | k_rz (Nm/rad) | success rate | depth (mm) | short of target (mm) "
        "| peak force (N) |",
        "|---|---|---|---|---|---|",
        *[_row(name, e) for name, e in [("learned", m["learned"])]
          + [("constant", e) for e in m["constant_sweep"]]], "",
        _dominance.sentence(m["constant_sweep"], m["learned"], "Nm/rad", "success rate"), "",
        f"- Seating ablation: the blade lands off the slot by a random misalignment (±"
        f"{trials.MISALIGN} rad) on {m['seating_ablation'][0]['seeds']} scenes, presses "
        f"{trials.SEAT_TIME} s at the seating stiffness, then turns "
        f"{np.rad2deg(trials.STROKE):.0f}° at 50 Nm/rad; success: the screw turned at least "
        f"{np.rad2deg(trials.DROVE):.0f}°.", "",
        "| seating k_rz (Nm/rad) | success rate | seated before the turn | depth (mm) |",
        "|---|---|---|---|",
        *[f"| {e['stiffness']:.3g} | {e['success_rate']:.2f} | {e['seated_rate']:.2f} | "
          f"{1000 * e['depth']:.3f} ± {1000 * e['depth_std']:.3f} |"
          for e in m["seating_ablation"]], "",
        seating_sentence(m["seating_ablation"]), "",
        f"- The learned skill is in `skill.npz`: a periodic DMP of {dmp.n_kernels} kernels over "
        f"x, y, z, the rotation about z and its stiffness, Ω = {dmp.omega:.3f} rad/s "
        "(`vistiff.skills.load_skill` rebuilds it).", "", "![screw](screw.png)", "",
        "![trade-off](tradeoff.png)"])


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


def _range(k: dict) -> str:
    return f"{k['mean']:.1f} on average (range {k['min']:.1f}-{k['max']:.1f})"


def _row(name: str, e: dict) -> str:
    k = e["stiffness"]
    k = f"{k:.3g}" if isinstance(k, float) else _range(k)
    return (f"| {name} | {k} | {e['success']:.2f} | {1000 * e['depth']:.2f} ± "
            f"{1000 * e['depth_std']:.2f} | {1000 * e['depth_error']:.2f} ± "
            f"{1000 * e['depth_error_std']:.2f} | {e['peak_force']:.1f} ± "
            f"{e['peak_force_std']:.1f} |")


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
