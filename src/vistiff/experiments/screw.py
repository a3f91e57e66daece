"""Experiment ``screw``: teach a self-tapping screw with modulated rotational stiffness, learn
the ratcheting cycle with a periodic DMP and drive the screw autonomously (teleoperation
paper §3.2, Figs. 10-11); then score every stage of the cycle on misaligned slots for the
learned stiffness, the paper's own schedule and constant ones, and ablate the seating
stiffness.

The teacher's stiffness channel sets the rotational stiffness about the tool axis
(0-50 Nm/rad). The headline teacher is :class:`~vistiff.teach.InstructedTeacher` with
:func:`~vistiff.teach.screw_instructions`: the paper's four segments (low to seat,
high to turn, low to withdraw, and tracking the turn back in the air), waiting at the
end of the press until it sees the blade seated. Its waits are cut from the
demonstration before a 5-channel periodic DMP learns x, y, z, the rotation about z and
its stiffness; the skill then waits the same way by the paper's phase control (Ω = 0
until its own sensors say seated). The reactive teacher (``teacher="reactive"``) and
the scripted 0/50 schedule (``"scripted"``) are options.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

import vistiff
from vistiff._progress import progress as progress_bar
from vistiff._quat import down_yaw
from vistiff.data import DemoRecorder, load_demos
from vistiff.experiments import _screw_report, output, verdicts
from vistiff.experiments import _screw_trials as trials
from vistiff.experiments._films import Films
from vistiff.experiments._options import check_options
from vistiff.experiments._screw_report import seating_sentence as seating_sentence  # public
from vistiff.experiments._screw_trials import FIXED, K_ROT, PERIOD, PRESS, STROKE, TURN_TIME
from vistiff.skills import PeriodicDMP, save_skill
from vistiff.tasks.expert import move_to
from vistiff.tasks.screw import nearest_arm
from vistiff.teach import (
    HUMAN,
    InstructedTeacher,
    ReactiveTeacher,
    StiffnessInterface,
    TeleopLoop,
    TutorPhase,
    VirtualTutor,
    screw_instructions,
)

SWEEP = tuple(float(k) for k in np.geomspace(0.5, K_ROT[1], 6))  # constant k_rz, Nm/rad
SEATING = (0.0, 0.3, 1.0, 3.0, 10.0, 50.0)  # seating-stage k_rz of the ablation, Nm/rad
MODES = {"quick": {"trials": 2, "trial_cycles": 6, "seeds": 3},
         "full": {"trials": 20, "trial_cycles": 10, "seeds": 20}}
REPRODUCTION_CYCLES = 16
TEACHERS = ("instructed", "reactive", "scripted")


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
    """The demonstrator on the rotation channel: the instructed human, the reactive one, or
    the scripted schedule (0 Nm/rad to seat, 50 to turn; an option, not a finding)."""
    if teacher == "instructed":
        return InstructedTeacher(_cycle(task), iface, rng, screw_instructions(task, rng),
                                 force_feedback=0.05, channel_axis=5)
    if teacher == "reactive":
        return ReactiveTeacher(_cycle(task), iface, rng, force_feedback=0.05, channel_axis=5)
    return VirtualTutor(_cycle(task, *K_ROT), iface, rng, position_noise=0.0003,
                        channel_noise=0.05, force_feedback=0.05, channel_axis=5,
                        tempo_noise=HUMAN.tempo_cv)


def plan_time(time: np.ndarray, holds: list) -> tuple[np.ndarray, np.ndarray]:
    """The teacher's plan clock at the samples ``time`` (n,) s outside its waits ``holds``
    ([start, end] s), and the mask (n,) of those samples: the waits cut out."""
    time = np.asarray(time, dtype=float)
    plan, keep = time.copy(), np.ones(time.size, dtype=bool)
    for a, b in holds:
        keep &= ~((time >= a) & (time <= b))
        plan -= np.clip(time - a, 0.0, b - a)
    return plan[keep], keep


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
        # The longest the cycles can take (each segment at most 1.3 × nominal, plus the
        # waits); the demonstration ends when its plan has completed them.
        TeleopLoop(task, tutor, iface, recorder=DemoRecorder(path)).run(
            demo_cycles * (PERIOD * 1.3 + trials.SEAT_TIMEOUT),
            until=lambda t: (len(tutor.cycle_starts) > demo_cycles
                             and tutor.plan_time >= tutor.cycle_starts[demo_cycles]))
    demo = load_demos(path)[0]
    holds = getattr(tutor, "holds", [])
    t, keep = plan_time(demo["time"], holds)
    starts = tutor.cycle_starts
    y = np.column_stack([demo["cmd_pos"], _yaw(demo["cmd_quat"]),
                         demo["cmd_stiffness"][:, 5]])[keep]
    ts, ys = [], []
    for c in range(1, demo_cycles):
        sel = (t >= starts[c]) & (t < starts[c + 1])
        ts.append((c - 1) * PERIOD + (t[sel] - starts[c]) * PERIOD / (starts[c + 1] - starts[c]))
        ys.append(y[sel])
    dmp = PeriodicDMP(5).fit(np.concatenate(ts), np.concatenate(ys), omega=2 * np.pi / PERIOD)
    k = demo["cmd_stiffness"][:, 5]
    return {"depth_m": task.depth, "cycles": demo_cycles, "period_s": PERIOD,
            "duration_s": float(demo["time"][-1]),
            "waits_s": [float(b - a) for a, b in holds],
            "k_rz_Nm_per_rad": {"min": float(k.min()), "median": float(np.median(k)),
                                "max": float(k.max())}}, dmp


@output.staged_output
def run(out: Path | str, quick: bool = False, seed: int = 0, show_progress: bool = True,
        video: bool = False, teacher: str = "instructed", workers: int | None = None) -> dict:
    """Teach, learn and reproduce the screw, score every profile on misaligned slots and
    ablate the seating stiffness; write figures, ``metrics.json``, ``report.md``.

    Parameters
    ----------
    out : path
        Output folder.
    force : bool
        Replace an existing ``out`` (keyword only; the run writes into a staging folder beside it
        and renames it when done).
    quick : bool
        Fewer misaligned trials, shorter ones and fewer ablation seeds (:data:`MODES`).
    seed : int
        Seed of the scene, of the teacher's noise and of the misalignments.
    video : bool
        Also write MP4s of the demonstration and the reproduction.
    teacher : {"instructed", "reactive", "scripted"}
        The instructed human (the paper's four segments, from what it sees), the
        reactive one, or the scripted 0/50 Nm/rad schedule (not a finding).
    workers : int, optional
        Processes for the trials (1-64); default: the cores this process may use, at
        most 2. The outcomes do not depend on it.
    """
    workers = check_options(workers, teacher, TEACHERS, seed)
    films = Films(out, video)
    mode = MODES["quick" if quick else "full"]
    demo_cycles = 4
    with progress_bar(show_progress) as progress:
        bar = progress.add_task("screw: teaching",
                                total=2 + (2 + len(SWEEP)) * mode["trials"]
                                + len(SEATING) * mode["seeds"])
        demo, dmp = _teach(out, seed, demo_cycles, films, teacher)
        progress.advance(bar)
        progress.update(bar, description="screw: reproducing")
        rep, log = vistiff.make("screw", seed=seed), {}
        trials.drive(rep, dmp, PERIOD, REPRODUCTION_CYCLES, log=log, film=lambda task: films.film(
            task, "reproduction", "the learned skill screws alone"))
        log = {n: np.asarray(v) for n, v in log.items()}
        progress.advance(bar)
        comparison = _comparison(dmp, seed, rep.head_yaw, mode, workers, progress, bar)
        ablation = _ablation(seed, mode["seeds"], progress, bar)
    metrics = _metrics(demo, rep, log, dmp, comparison, ablation, seed, quick, teacher, mode)
    _figure(out / "screw.png", log)
    _screw_report.trials_figure(out / "trials.png", metrics)
    _save_skill(out, dmp, seed)
    return films.publish(metrics, _screw_report.text(metrics, dmp), show_progress)


def _comparison(dmp: PeriodicDMP, seed: int, head_yaw: float, mode: dict, workers: int,
                progress, bar) -> dict:
    """Every profile (learned, the paper's schedule, the constant sweep) on the same
    misaligned slots of scene ``seed`` (its slot at ``head_yaw`` rad when taught)."""
    deltas = trials.misalignments(mode["trials"], np.random.default_rng([seed, 11]))
    laws = {"learned": None, "paper_schedule": trials.paper_schedule,
            **{f"constant_{k:.3g}": k for k in SWEEP}}
    progress.update(bar, description="screw: misaligned slots, every profile")
    outcomes = trials.run_all(seed, head_yaw, deltas, dmp, mode["trial_cycles"], laws,
                              workers, on_done=lambda: progress.advance(bar))
    constants = {f"constant_{k:.3g}": float(k) for k in SWEEP}
    paper = {f"constant {K_ROT[1]:.0f} Nm/rad (high rotational stiffness)":
             f"constant_{K_ROT[1]:.3g}",
             "the paper's schedule (0 / 50 / 0 Nm/rad)": "paper_schedule"}
    v = verdicts.compare(outcomes, trials.AXES, constants, paper, seed)
    # The paper's own claim, without the teacher: its schedule against the constant high.
    claim = verdicts.compare({"learned": outcomes["paper_schedule"],
                              "constant_50": outcomes[f"constant_{K_ROT[1]:.3g}"]},
                             trials.AXES, {"constant_50": K_ROT[1]}, {}, seed)
    return {**v, "misalignments": deltas.tolist(), "outcomes": outcomes,
            "paper_schedule_vs_constant": claim["dominance"]["constant_50"]}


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


def _metrics(demo, rep, log, dmp, comparison, ablation, seed, quick, teacher,
             mode) -> dict:
    return {
        "demonstration": demo,
        "reproduction": {"success": bool(rep.success()), "depth_m": rep.depth,
                         "target_depth_m": rep.target_depth,
                         "time_s": float(log["time"][-1] - log["time"][0]),
                         "screw_turn_rad": rep.turned,
                         "peak_force_N": rep.metrics()["peak_force"]},
        "learned_stiffness": _profile(log, dmp),
        **comparison,
        "seating_ablation": ablation,
        "thread": {"start_force_N": rep.start_force, "full_force_N": rep.full_force,
                   "jam_angle_rad": rep.jam_angle,
                   "drive_torque_Nm": [rep.torque_start, rep.torque_engaged]},
        "reproduction_cycles": REPRODUCTION_CYCLES, "trial_cycles": mode["trial_cycles"],
        "seat_timeout_s": trials.SEAT_TIMEOUT,
        "teacher": teacher, "seed": seed, "quick": quick,
    }


def _profile(log: dict, dmp: PeriodicDMP) -> dict:
    """The learned rotational stiffness as played (mean, min, max), and over the learned
    cycle where the skill waits for the seat and its mean while withdrawing, Nm/rad."""
    k = log["k_rz"]
    frac = np.linspace(0.0, 1.0, 1000, endpoint=False)
    cycle = np.clip(dmp.rollout(frac * PERIOD)[:, 4], *K_ROT)
    withdraw = (frac >= trials.TURN_END) & (frac < trials.WITHDRAW_END)
    return {"mean": float(k.mean()), "min": float(k.min()), "max": float(k.max()),
            "at_seat": float(cycle[np.searchsorted(frac, trials.GATE)]),
            "withdrawing": float(cycle[withdraw].mean())}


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
