"""Experiment ``groove``: teach slide-in-the-groove by teleoperation, learn it with periodic
DMPs (motion + stiffness), reproduce it autonomously at three speeds with a stop, and test
the paper's three reasons for its stiffness profile against constant stiffnesses and the
variability-based method (teleoperation paper §3.1, Figs. 5-8).

The teaching is in :mod:`vistiff.experiments._groove_teaching`, the
reproduction in :mod:`vistiff.experiments._groove_reproduction`, the trials and their axes
in :mod:`vistiff.experiments._groove_trials`, the verdicts in
:mod:`vistiff.experiments.verdicts`, the figures and the report text in
:mod:`vistiff.experiments._groove_figures` and :mod:`vistiff.experiments._groove_report`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from vistiff._progress import progress as progress_bar
from vistiff.errors import InvalidArgumentError
from vistiff.experiments import _groove_figures, _groove_report, output, verdicts
from vistiff.experiments import _groove_reproduction as reproduction
from vistiff.experiments import _groove_teaching as teaching
from vistiff.experiments import _groove_trials as trials
from vistiff.experiments._films import Films
from vistiff.experiments._options import check_options
from vistiff.frames import TOOL_DOWN
from vistiff.skills import PeriodicDMP, PeriodicSkillPlayer, save_skill, variability_stiffness

DEMO_PERIOD = teaching.DEMO_PERIOD
PRESS_DEPTH = teaching.PRESS_DEPTH
TEACHERS = teaching.TEACHERS
STOP_PHASE = reproduction.STOP_PHASE
K_RANGE = (0.0, 2000.0)  # the paper's positional stiffness range
IN_GROOVE = (0.28, 0.55)  # cycles: the path from the entrance to the end of the hold
TRIALS = {"quick": 3, "full": 20}  # trials per stiffness profile (each: air, insert, slide)
SWEEP = tuple(float(k) for k in np.geomspace(50.0, 2000.0, 6))  # constant stiffnesses, N/m


def _player(dmp: PeriodicDMP) -> PeriodicSkillPlayer:
    """The learned skill as a player: tool down, stiffness kept in ``K_RANGE``."""
    return PeriodicSkillPlayer(dmp, TOOL_DOWN, K_RANGE)


def _save_skill(out: Path, dmp: PeriodicDMP, seed: int) -> Path:
    """Write the learned skill (its player, demonstrated stiffness) to ``out/skill.npz``."""
    return save_skill(out / "skill.npz", _player(dmp), task="groove", seed=seed,
                      source="groove experiment: cycles 2 and 3 of the first demonstration "
                             "(the first, from the robot's home, left out)")


def _variability_law(k_var: np.ndarray, grid: np.ndarray):
    """``phase -> (3,)`` N/m from the variability-based stiffness ``k_var`` (len(grid), 3)
    on the phase ``grid`` (rad)."""

    def law(phase: float) -> np.ndarray:
        p = phase % (2 * np.pi)
        return np.array([np.interp(p, grid, k_var[:, j], period=2 * np.pi) for j in range(3)])

    return law


def _constant_law(k: float):
    return lambda phase: np.full(3, k)


def sweep_for(quick: bool) -> tuple[float, ...]:
    """The constant stiffnesses compared, N/m: six log-spaced (quick: every other one, with
    the paper's preset 2000 N/m kept)."""
    return SWEEP[1::2] if quick else SWEEP


def _trials(dmp: PeriodicDMP, seed: int, n_trials: int, sweep_k, k_var, grid, films: Films,
            progress, bar, workers: int) -> dict:
    """Every profile (learned, variability, the constant sweep) on the same trials."""
    draws = trials.draw_trials(n_trials, np.random.default_rng([seed, 11]))
    motion = trials.learned_motion(dmp, K_RANGE, DEMO_PERIOD)
    laws = {"learned": None, "variability": _variability_law(k_var, grid)}
    laws.update({f"constant_{k:.0f}": _constant_law(k) for k in sweep_k})
    profiles = {name: trials.profile_stiffness(motion, law) for name, law in laws.items()}
    progress.update(bar, description="groove: trials (air push, displaced insertion, slide)")
    outcomes = trials.run_all(motion, profiles, seed, draws, workers,
                              on_done=lambda: progress.advance(bar))
    if films.enabled:  # filmed again, alone: the rollouts are deterministic
        for name in ("learned", f"constant_{sweep_k[-1]:.0f}"):
            caption = f"base displaced while sliding, {name.replace('_', ' ')}"
            trials.run_trial(motion, profiles[name], seed, draws[0],
                             lambda task, n=name, c=caption: films.film(task, f"slide_{n}", c))
    constants = {f"constant_{k:.0f}": float(k) for k in sweep_k}
    v = verdicts.compare(outcomes, trials.AXES, constants,
                         {f"constant {K_RANGE[1]:.0f} N/m (preset)": f"constant_{K_RANGE[1]:.0f}",
                          "variability-based stiffness": "variability"}, seed)
    return {**v, "trial_draws": [t.as_dict() for t in draws], "outcomes": outcomes,
            "stiffness_by_segment": _by_segment(motion, laws)}


def _by_segment(motion, laws: dict) -> dict:
    """Mean y stiffness per segment of the trials' cycle, N/m, for every profile."""
    bounds = {"air": (0.0, trials.AIR_END), "insertion": (trials.AIR_END, trials.INSERT_END),
              "groove": (trials.INSERT_END, trials.HOLD_END)}
    out = {}
    for name, law in laws.items():
        k = trials.profile_stiffness(motion, law)[:, 1]
        out[name] = {seg: float(k[(motion.phase >= lo) & (motion.phase < hi)].mean())
                     for seg, (lo, hi) in bounds.items()}
    return out


@output.staged_output
def run(out: Path | str, quick: bool = False, seed: int = 0, show_progress: bool = True,
        video: bool = False, teacher: str = "instructed", learning: str = "rls",
        workers: int | None = None) -> dict:
    """Run the groove experiment; write figures, ``metrics.json`` and ``report.md`` to ``out``.

    Parameters
    ----------
    out : path
        Output folder.
    force : bool
        Replace an existing ``out`` (keyword only; the run writes into a staging folder beside it
        and renames it when done).
    quick : bool
        3 demonstrations (not 15), 3 trials per profile (not 20) and three constant
        stiffnesses (not six).
    seed : int
        Seed of the scene, of the teacher's noise and of the trials' disturbances.
    video : bool
        Also write MP4s of the first demonstration, the reproduction and the first
        slide trial (learned and stiffest constant), linked from ``report.md``.
    teacher : {"instructed", "reactive", "scripted"}
        The simulated human teaching the paper's instructed strategy from what it sees
        (:class:`~vistiff.teach.InstructedTeacher`), the same human with reactive
        co-contraction only (:class:`~vistiff.teach.ReactiveTeacher`), or the scripted
        stiffness schedule of :func:`~vistiff.teach.groove_strategy` (not a finding).
    learning : {"rls", "lwr"}
        Online RLS during the demonstration (paper eqs. 6-8) or batch LWR after it.
    workers : int, optional
        Processes for the trials (1-64); default: the cores this process may use, at
        most 2. The outcomes do not depend on it.
    """
    workers = check_options(workers, teacher, TEACHERS, seed)
    if learning not in ("rls", "lwr"):
        raise InvalidArgumentError(f"learning must be 'rls' or 'lwr', got {learning!r}")
    films = Films(out, video)
    n_demos, cycles, n_trials = (3, 3, TRIALS["quick"]) if quick else (15, 3, TRIALS["full"])
    sweep_k = sweep_for(quick)
    grid = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    with progress_bar(show_progress) as progress:
        total = n_demos + 1 + n_trials * (2 + len(sweep_k))
        bar = progress.add_task("groove: teaching", total=total)
        demos, dmp = teaching.teach(out, n_demos, cycles, seed, progress, bar, films, teacher)
        if learning == "lwr":
            dmp = teaching.learn_batch(demos[0], cycles)
        progress.update(bar, description="groove: reproducing")
        rep, reproduced = reproduction.reproduce(_player(dmp), demos[0], seed, films)
        progress.advance(bar)
        # Variability baseline: the measured TCP paths of every demo's second cycle.
        cyc = [np.asarray(d["tcp_pos"][teaching.cycle_slice(d, 1)]) for d in demos]
        k_var = variability_stiffness(cyc, *K_RANGE, n_samples=400)
        verdict = _trials(dmp, seed, n_trials, sweep_k, k_var, grid, films, progress, bar,
                          workers)
    metrics = {
        "reproduction": reproduced, **verdict,
        "stiffness_in_groove_N_per_m": _in_groove(demos[0], k_var, grid),
        "demonstrations": n_demos, "teacher": teacher, "learning": learning,
        "seed": seed, "quick": quick,
    }
    _groove_figures.write(out, demos[0], rep, metrics, grid, _demo_k(demos[0], grid), k_var)
    _save_skill(out, dmp, seed)
    return films.publish(metrics, _groove_report.text(metrics, dmp), show_progress)


def _demo_k(demo, grid: np.ndarray) -> np.ndarray:
    """The demonstrated y stiffness of cycle 2 on the phase ``grid``, N/m."""
    return np.interp(grid, teaching.demo_phase(demo, 1),
                     demo["cmd_stiffness"][teaching.cycle_slice(demo, 1)][:, 1])


def _in_groove(demo, k_var, grid) -> dict:
    """Mean y stiffness from the entrance to the end of the hold, demonstrated and from
    variability, N/m."""
    in_groove = (grid >= IN_GROOVE[0] * 2 * np.pi) & (grid < IN_GROOVE[1] * 2 * np.pi)
    return {"demonstrated": float(_demo_k(demo, grid)[in_groove].mean()),
            "variability": float(k_var[in_groove, 1].mean())}


def dominance_sentence(m: dict) -> str:
    """The sweep's verdict, computed from ``m`` (:func:`vistiff.experiments.verdicts.compare`)."""
    return verdicts.dominance_sentence(m, "N/m")
