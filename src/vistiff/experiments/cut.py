"""Experiment ``cut``: sEMG-guided stiffness (Xia et al. 2025, §2-4).

A teacher wearing two antagonist sEMG electrodes teleoperates cutting
demonstrations on randomised bars lying on a solid board: by default the
instructed teacher (:class:`~vistiff.teach.InstructedEMGTeacher` with
:func:`~vistiff.teach.cut_instructions`: relaxed in free motion, co-contracted
while it sees the blade cutting, relaxed once it sees the bar in two pieces),
or the reactive one (:class:`~vistiff.teach.EMGTeacher`). Its muscles'
activation becomes raw sEMG, and the real conditioning chain turns that into the
robot's stiffness (k = 300 + a·(2500 − 300) N/m). The dual-stage model learns
time → motion (GMR, 5 Gaussians) and normalised remaining distance → activation
(GMR, 10 Gaussians) in the frame of the cut, its goal the board's surface (the
paper's terminal positioning). The robot then cuts on its own, on bars it has
not seen, with the learned stiffness and with a sweep of constant stiffnesses,
scored on every benefit the paper names (:mod:`vistiff.experiments._cut_trials`;
verdicts from :mod:`vistiff.experiments.verdicts`).
"""

from __future__ import annotations

import copy
import shutil
from contextlib import nullcontext
from pathlib import Path

import numpy as np

import vistiff
from vistiff._progress import progress as progress_bar
from vistiff.data import DemoRecorder, load_demos
from vistiff.errors import InvalidArgumentError
from vistiff.experiments import _cut_figures, output, verdicts
from vistiff.experiments import _cut_trials as trials
from vistiff.experiments._cut_report import report
from vistiff.experiments._films import Films
from vistiff.experiments._options import check_options
from vistiff.skills import DualStageSkill, save_skill
from vistiff.tasks.cut import BOARD_TOP
from vistiff.teach import (
    EMGTeacher,
    InstructedEMGTeacher,
    StiffnessInterface,
    TeleopLoop,
    TutorPhase,
    cut_instructions,
)
from vistiff.teach.emg_live import emg_interface

K_MIN, K_MAX = 300.0, 2500.0  # the paper's stiffness range, N/m
K_ROT = trials.K_ROT
DURATION = trials.DURATION
# m: the teacher's hand aims this far under the board's surface it sees, as a knife is
# pressed onto a chopping board; the skill's goal is the surface itself.
PUSH_THROUGH = 0.01
GOAL = np.zeros(3)  # the board's surface at the cut point, frame of the cut
SWEEP = tuple(float(k) for k in np.geomspace(K_MIN, K_MAX, 6))  # constant stiffnesses, N/m
QUICK_SWEEP = (SWEEP[0], SWEEP[3], SWEEP[5])  # the paper's 300 N/m, a middle one, 2500 N/m
COUNTS = {"quick": (3, 3), "full": (6, 20)}  # (demonstrations, trial bars)
TEACHERS = ("instructed", "reactive")
PAPER = "constant 300 N/m (the paper's constant impedance)"


def _interface() -> StiffnessInterface:
    # Channel = calibrated activation in [0, 1]; linear map onto the stiffness range.
    return emg_interface(K_MIN, K_MAX, K_ROT)


def cut_path(task) -> list[TutorPhase]:
    """The teacher's intended path over the bar it sees at the start (stiffness unused).

    Above the cut point, turning the blade into the cut line (the Panda's home holds
    it at 45°), down to 2 mm over the bar, through it towards :data:`PUSH_THROUGH`
    under the board's surface, and a hold there.
    """
    x, y = task.cut_xy
    top = BOARD_TOP + task.thickness
    bottom = np.array([x, y, BOARD_TOP - PUSH_THROUGH])
    return [TutorPhase(np.array([x, y, top + 0.06]), 2.0, 0.0, yaw=np.pi / 4),
            TutorPhase(np.array([x, y, top + 0.002]), 1.5, 0.0),
            TutorPhase(bottom, 3.0, 0.0), TutorPhase(bottom, 1.5, 0.0)]


def demo_seed(seed: int, i: int) -> int:
    """The bar of demonstration ``i``."""
    return 1000 * seed + i


def trial_seed(seed: int, j: int) -> int:
    """The bar of trial ``j`` (never one of the demonstrations')."""
    return 1000 * seed + 500 + j


def _teacher(task, rng: np.random.Generator, teacher: str):
    if teacher == "instructed":
        return InstructedEMGTeacher(cut_path(task), _interface(), rng,
                                    cut_instructions(task, rng))
    return EMGTeacher(cut_path(task), _interface(), rng)


def _demonstrate(out: Path, n: int, seed: int, progress, bar, films: Films,
                 teacher: str) -> tuple:
    """``n`` demonstrations; the demos, their bars' origins, the teachers and the outcomes."""
    path = out / "demos.h5"
    if path.exists():
        path.unlink()
    rec = DemoRecorder(path)
    origins, teachers, outcomes = [], [], []
    for i in range(n):
        task = vistiff.make("cut", seed=demo_seed(seed, i))
        tutor = _teacher(task, np.random.default_rng([seed, i]), teacher)
        with (films.film(task, "demonstration", "demonstration by the sEMG teacher") if i == 0
              else nullcontext()):
            TeleopLoop(task, tutor, _interface(), recorder=rec, record_every=10).run(DURATION)
        origins.append(trials.origin(task))
        teachers.append(tutor)
        # Cut through = the bar was severed (the material's state), whatever was commanded.
        outcomes.append({"seed": demo_seed(seed, i), "cut_through": bool(task.success()),
                         "severed_at": float(task.severed_at), "thickness": task.thickness,
                         "threshold": task.threshold, "viscosity": task.viscosity,
                         "segments": [[float(t), name] for t, name in
                                      getattr(tutor, "segment_log", [])]})
        progress.advance(bar)
    return load_demos(path), origins, teachers, outcomes


def _recorded(out: Path, path: Path, progress, bar) -> tuple:
    """Recorded demonstrations of cut (e.g. taught with live sEMG): the demos, their bars'
    origins (rebuilt from each demo's scene seed), no teacher, and their outcomes."""
    demos = [d for d in load_demos(path) if d.attrs["complete"]]
    if len(demos) < 2:
        raise InvalidArgumentError(f"{path} holds {len(demos)} complete demonstration(s); "
                                   "the dual-stage model needs at least 2")
    origins, outcomes = [], []
    for d in demos:
        where = f"{path}:{d.name}"
        if d.attrs["task"] != "cut" or int(d.attrs["seed"]) < 0:
            raise InvalidArgumentError(f"{where} is a demonstration of {d.attrs['task']!r} "
                                       f"with seed {d.attrs['seed']}; cut with its scene's "
                                       "seed is needed")
        k = d["cmd_stiffness"][:, 2]
        if k.min() < K_MIN - 1e-6 or k.max() > K_MAX + 1e-6:
            raise InvalidArgumentError(f"{where} commands {k.min():.0f}-{k.max():.0f} N/m; the "
                                       f"model maps the paper's {K_MIN:.0f}-{K_MAX:.0f} N/m")
        task = vistiff.make("cut", seed=int(d.attrs["seed"]))
        origins.append(trials.origin(task))
        # The material's state at the end was recorded as the outcome; when it was severed
        # is not, so the demonstrations' cutting force counts the whole time in the bar.
        outcomes.append({"seed": int(d.attrs["seed"]),
                         "cut_through": bool(d.attrs.get("outcome_success", False)),
                         "severed_at": float("nan"), "thickness": task.thickness,
                         "threshold": task.threshold, "viscosity": task.viscosity,
                         "segments": []})
        progress.advance(bar)
    shutil.copyfile(path, out / "demos.h5")
    return demos, origins, [None] * len(demos), outcomes


def _learn(demos, origins) -> DualStageSkill:
    """The dual-stage model in the frame of the cut (demos shifted by their bar's origin)."""
    data = [{"time": d["time"], "cmd_pos": d["cmd_pos"] - o, "tcp_pos": d["tcp_pos"] - o,
             "wrench": d["wrench"],
             "activation": (d["cmd_stiffness"][:, 2] - K_MIN) / (K_MAX - K_MIN)}
            for d, o in zip(demos, origins, strict=True)]
    return DualStageSkill(GOAL, DURATION, K_MIN, K_MAX, k_constant=K_MIN, k_rot=K_ROT).fit(data)


def in_world(skill: DualStageSkill, o: np.ndarray) -> DualStageSkill:
    """A copy of the skill moved from the frame of the cut to the world, origin ``o`` (3,)."""
    moved = copy.deepcopy(skill)
    moved.goal = skill.goal + o
    moved.motion.means_ = skill.motion.means_.copy()
    moved.motion.means_[:, 1:] += o
    return moved


def _evaluate(skill: DualStageSkill, seeds: list[int], sweep: tuple[float, ...], seed: int,
              films: Films, progress, bar, workers: int) -> tuple[dict, dict]:
    """The learned profile and every constant on every trial bar: the verdict keys, the
    trials' outcomes and the first bar's logs per profile."""
    profiles = {"learned": None, **{f"constant_{k:.0f}": k for k in sweep}}
    obstacles = trials.draw_obstacles(len(seeds), np.random.default_rng([seed, 13]))
    progress.update(bar, description="cut: trials (cut, obstacle in free motion)")
    outcomes = trials.run_all(skill, profiles, seeds, obstacles, workers,
                              on_done=lambda: progress.advance(bar))
    logs = {name: rows[0].pop("log") for name, rows in outcomes.items()}
    for rows in outcomes.values():
        for o in rows[1:]:
            o.pop("log")
    if films.enabled:  # filmed again, alone: the rollouts are deterministic
        for name in ("learned", f"constant_{sweep[0]:.0f}"):
            trials.run_trial(skill, seeds[0], profiles[name], obstacles[0],
                             lambda task, n=name: films.film(task, f"reproduction_{n}",
                                                             f"reproduction, {n}"))
    constants = {f"constant_{k:.0f}": k for k in sweep}
    v = verdicts.compare(outcomes, trials.AXES, constants, {PAPER: f"constant_{K_MIN:.0f}"},
                         seed)
    return {**v, "outcomes": outcomes, "obstacle_times": obstacles}, logs


@output.staged_output
def run(out: Path | str, quick: bool = False, seed: int = 0, show_progress: bool = True,
        video: bool = False, teacher: str = "instructed", workers: int | None = None,
        demos: Path | str | None = None) -> dict:
    """Demonstrate, learn the dual-stage model, cut unseen bars with it and with the sweep.

    Parameters
    ----------
    out : path
        Output folder (``metrics.json``, ``report.md``, figures, ``skill.npz``, ``demos.h5``).
    force : bool
        Replace an existing ``out`` (keyword only; the run writes into a staging folder
        beside it and renames it when done).
    quick : bool
        3 demonstrations, 3 trial bars and 3 constants (not 6, 20 and 6); the same keys.
    seed : int
        Seed of the demonstration and trial bars, of the teacher's noise and of the
        obstacles.
    video : bool
        Also film the first demonstration and the first trial (learned, 300 N/m).
    teacher : {"instructed", "reactive"}
        The instructed sEMG teacher (:func:`~vistiff.teach.cut_instructions`) or the
        reactive one (:class:`~vistiff.teach.EMGTeacher`).
    workers : int, optional
        Processes for the trials (1-64); default: the cores this process may use, at
        most 2. The outcomes do not depend on it.
    demos : path, optional
        Learn from these recorded demonstrations of cut (a demo file, e.g. from
        ``vistiff teach cut --stiffness emg``; the complete ones, ≥ 2) instead of the
        simulated teacher; the trials are the same.
    """
    workers = check_options(workers, teacher, TEACHERS, seed)
    films = Films(out, video)
    n_demos, n_trials = COUNTS["quick" if quick else "full"]
    if demos is not None:
        demos = Path(demos)
        n_demos = len([d for d in load_demos(demos) if d.attrs["complete"]])
        teacher = f"recorded ({demos.name})"
    sweep = QUICK_SWEEP if quick else SWEEP
    seeds = [trial_seed(seed, j) for j in range(n_trials)]
    with progress_bar(show_progress) as progress:
        bar = progress.add_task("cut: demonstrations", total=n_demos + n_trials * (1 + len(sweep)))
        if demos is None:
            recorded, origins, teachers, demo_outcomes = _demonstrate(
                out, n_demos, seed, progress, bar, films, teacher)
        else:
            recorded, origins, teachers, demo_outcomes = _recorded(out, demos, progress, bar)
        skill = _learn(recorded, origins)
        verdict, logs = _evaluate(skill, seeds, sweep, seed, films, progress, bar, workers)
    learned = verdict["outcomes"]["learned"]
    metrics = {**verdict,
               "learned_stiffness": {key: float(np.mean([o[f"{key}_stiffness"] for o in learned]))
                                     for key in ("max", "final")},
               "demonstrations": n_demos, "teacher": teacher, "demo_outcomes": demo_outcomes,
               "demo_cut_through": [o["cut_through"] for o in demo_outcomes],
               "demo_cutting_force": _cut_figures.cutting_force(recorded, demo_outcomes),
               "stage1": _cut_figures.stage1_fit(recorded, origins, skill),
               "trial_seeds": seeds, "seed": seed, "quick": quick}
    _cut_figures.draw(out, recorded, origins, teachers[0], skill, logs, metrics, K_MIN, K_MAX)
    world = in_world(skill, trials.origin(vistiff.make("cut", seed=seeds[0])))
    save_skill(out / "skill.npz", world, task="cut", seed=seeds[0],
               source="cut experiment: the dual-stage skill moved onto the first trial bar")
    return films.publish(metrics, report(metrics, skill), show_progress)
