"""Experiment ``cut``: sEMG-guided stiffness (Xia et al. 2025, §2-3).

A reactive teacher wearing two antagonist sEMG electrodes
(:class:`~vistiff.teach.EMGTeacher`) teleoperates cutting demonstrations on
randomised bars: its co-contraction follows the resistance it senses, its
muscles' activation becomes raw sEMG, and the real conditioning chain turns
that into the robot's stiffness (k = 300 + a·(2500 − 300) N/m). The dual-stage
model learns time → motion (GMR, 5 Gaussians) and normalised remaining
distance → activation (GMR, 10 Gaussians) in the frame of the cut. The robot
then cuts on its own, on bars it has not seen, with the learned stiffness and
with a sweep of constant stiffnesses (:mod:`vistiff.experiments._cut_trials`).
"""

from __future__ import annotations

import copy
from contextlib import nullcontext
from pathlib import Path

import numpy as np
from rich.progress import Progress

import vistiff
from vistiff.data import DemoRecorder, load_demos
from vistiff.experiments import _cut_figures, _dominance, _output
from vistiff.experiments import _cut_trials as trials
from vistiff.experiments._cut_report import report
from vistiff.experiments._films import Films
from vistiff.skills import DualStageSkill, save_skill
from vistiff.tasks.cut import BOARD_TOP
from vistiff.teach import EMGTeacher, StiffnessInterface, TeleopLoop, TutorPhase

K_MIN, K_MAX = 300.0, 2500.0  # the paper's stiffness range, N/m
K_ROT = trials.K_ROT
DURATION = trials.DURATION
PUSH_THROUGH = 0.015  # the teacher aims this far under the board's surface, m
GOAL = np.array([0.0, 0.0, -PUSH_THROUGH])  # end of the cutting stroke, frame of the cut
SWEEP = tuple(float(k) for k in np.geomspace(K_MIN, K_MAX, 6))  # constant stiffnesses, N/m
COUNTS = {"quick": (3, 3), "full": (6, 20)}  # (demonstrations, trial bars)


def _interface() -> StiffnessInterface:
    # Channel = calibrated activation in [0, 1]; linear map onto the stiffness range.
    return StiffnessInterface(v_max=1.0, k_min=(K_MIN,) * 3 + (0.0,) * 3,
                              k_max=(K_MAX,) * 3 + (0.0,) * 3,
                              offset=(0, 0, 0, K_ROT, K_ROT, K_ROT), mapping="linear")


def cut_path(task) -> list[TutorPhase]:
    """The teacher's intended path over the bar it sees at the start (stiffness unused).

    Above the cut point, turning the blade into the cut line (the Panda's home holds
    it at 45°), down to 2 mm over the bar, through it to :data:`PUSH_THROUGH` under
    the board's surface, and a hold there.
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


def _demonstrate(out: Path, n: int, seed: int, progress, bar, films: Films) -> tuple:
    """``n`` demonstrations; the demos, their bars' origins, the teachers and the outcomes."""
    path = out / "demos.h5"
    if path.exists():
        path.unlink()
    rec = DemoRecorder(path)
    origins, teachers, outcomes = [], [], []
    for i in range(n):
        task = vistiff.make("cut", seed=demo_seed(seed, i))
        teacher = EMGTeacher(cut_path(task), _interface(), np.random.default_rng([seed, i]))
        with (films.film(task, "demonstration", "demonstration by the sEMG teacher") if i == 0
              else nullcontext()):
            TeleopLoop(task, teacher, _interface(), recorder=rec, record_every=10).run(DURATION)
        origins.append(trials.origin(task))
        teachers.append(teacher)
        # Cut through = the bar was severed (the material's state), whatever was commanded.
        outcomes.append({"seed": demo_seed(seed, i), "cut_through": bool(task.success()),
                         "severed_at": float(task.severed_at), "thickness": task.thickness,
                         "threshold": task.threshold})
        progress.advance(bar)
    return load_demos(path), origins, teachers, outcomes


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


def _evaluate(skill: DualStageSkill, seeds: list[int], films: Films, progress,
              bar) -> tuple[dict, dict]:
    """The learned profile and every constant on every trial bar; the rows, and the logs
    of the first bar per profile."""
    rows, logs = {}, {}
    for k in (None, *SWEEP):
        name, label = ("learned", "learned") if k is None else (k, f"constant {k:.0f} N/m")
        progress.update(bar, description=f"cut: {label}")
        filmed = (k in (None, SWEEP[0]) and
                  (lambda task, n=label: films.film(task, "reproduction_" + n.split()[0],
                                                    f"reproduction, {n}")))
        outcomes = []
        for j, s in enumerate(seeds):
            outcomes.append(trials.run_trial(skill, s, k, filmed if j == 0 and filmed else None))
            progress.advance(bar)
        logs[name] = outcomes[0]["log"]
        rows[name] = trials.summarise(k, outcomes)
    return rows, logs


def run(out: Path | str, quick: bool = False, seed: int = 0, show_progress: bool = True,
        video: bool = False) -> dict:
    """Demonstrate, learn the dual-stage model, cut unseen bars with it and with the sweep.

    Parameters
    ----------
    out : path
        Output folder (``metrics.json``, ``report.md``, figures, ``skill.npz``, ``demos.h5``).
    quick : bool
        3 demonstrations and 3 trial bars (not 6 and 20); the same keys.
    seed : int
        Seed of the demonstration and trial bars and of the teacher's noise.
    video : bool
        Also film the first demonstration and the first trial (learned, 300 N/m).
    """
    out = _output.prepare(out)
    films = Films(out, video)
    n_demos, n_trials = COUNTS["quick" if quick else "full"]
    seeds = [trial_seed(seed, j) for j in range(n_trials)]
    with Progress(disable=not show_progress, transient=True) as progress:
        bar = progress.add_task("cut: demonstrations", total=n_demos + n_trials * (1 + len(SWEEP)))
        demos, origins, teachers, demo_outcomes = _demonstrate(out, n_demos, seed, progress, bar,
                                                               films)
        skill = _learn(demos, origins)
        rows, logs = _evaluate(skill, seeds, films, progress, bar)
    learned, sweep = rows.pop("learned"), [rows[k] for k in SWEEP]
    learned["stiffness"] = {key: float(np.mean([o[f"{key}_stiffness"]
                                                for o in learned["outcomes"]]))
                            for key in ("max", "final")}
    ref = trials.smallest_cutting_constant(sweep)
    metrics = {"constant_sweep": sweep, "learned": learned,
               "dominated_by": [e["stiffness"] for e in _dominance.dominating(sweep, learned)],
               "smallest_cutting_constant": None if ref is None else ref["stiffness"],
               "claim": trials.claim(sweep, learned),
               "demonstrations": n_demos, "demo_outcomes": demo_outcomes,
               "demo_cut_through": [o["cut_through"] for o in demo_outcomes],
               "stage1": _cut_figures.stage1_fit(demos, origins, skill),
               "trial_seeds": seeds, "seed": seed, "quick": quick}
    _cut_figures.draw(out, demos, origins, teachers[0], skill, logs, metrics, K_MIN, K_MAX)
    world = in_world(skill, trials.origin(vistiff.make("cut", seed=seeds[0])))
    save_skill(out / "skill.npz", world, task="cut", seed=seeds[0],
               source="cut experiment: the dual-stage skill moved onto the first trial bar")
    return films.publish(metrics, report(metrics, skill), show_progress)
