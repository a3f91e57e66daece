"""Experiment ``groove``: teach slide-in-the-groove by teleoperation, learn it with periodic
DMPs (motion + stiffness), reproduce it autonomously at three speeds with a stop, and test
the paper's three reasons for its stiffness profile against constant stiffnesses and the
variability-based method (teleoperation paper §3.1, Figs. 5-8).

The trials and their axes are in :mod:`vistiff.experiments._groove_trials`, the verdicts
in :mod:`vistiff.experiments.verdicts`.
"""

from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path

import numpy as np

import vistiff
from vistiff._progress import progress as progress_bar
from vistiff.data import DemoRecorder, load_demos
from vistiff.errors import InvalidArgumentError
from vistiff.experiments import _groove_figures, _groove_report, output, verdicts
from vistiff.experiments import _groove_trials as trials
from vistiff.experiments._films import Films
from vistiff.experiments._options import check_options
from vistiff.frames import TOOL_DOWN
from vistiff.skills import (
    OnlineCycleLearner,
    PeriodicDMP,
    PeriodicSkillPlayer,
    save_skill,
    variability_stiffness,
)
from vistiff.tasks.expert import move_to
from vistiff.tasks.groove import ENTRY
from vistiff.teach import (
    HUMAN,
    InstructedTeacher,
    ReactiveTeacher,
    StiffnessInterface,
    TeleopLoop,
    VirtualTutor,
    groove_instructions,
    groove_strategy,
)

DEMO_PERIOD = 10.0
K_RANGE = (0.0, 2000.0)  # the paper's positional stiffness range
STOP_PHASE = 6 * np.pi / 5
IN_GROOVE = (0.28, 0.55)  # cycles: the path from the entrance to the end of the hold
TRIALS = {"quick": 3, "full": 20}  # trials per stiffness profile (each: air, insert, slide)
SWEEP = tuple(float(k) for k in np.geomspace(50.0, 2000.0, 6))  # constant stiffnesses, N/m
TEACHERS = ("instructed", "reactive", "scripted")
PRESS_DEPTH = -0.002  # m: in the groove the hand presses the bolt onto the floor it feels


def _teacher(task, iface: StiffnessInterface, rng: np.random.Generator, teacher: str):
    """The demonstrator on the paper's cycle (from a waiting point in the air, into the
    entrance, along the groove and back): the instructed human, the reactive one, or the
    scripted schedule."""
    path = groove_strategy(task, DEMO_PERIOD, depth=PRESS_DEPTH)
    if teacher == "instructed":
        return InstructedTeacher(path, iface, rng, groove_instructions(task, rng))
    if teacher == "reactive":
        return ReactiveTeacher(path, iface, rng)
    if teacher == "scripted":
        return VirtualTutor(path, iface, rng, tempo_noise=HUMAN.tempo_cv)
    raise InvalidArgumentError(f"teacher must be one of {TEACHERS}, got {teacher!r}")


def _teach(out: Path, n_demos: int, cycles: int, seed: int, progress, bar, films: Films,
           teacher: str) -> tuple[list, PeriodicDMP]:
    """Record ``n_demos`` demonstrations; the first one's cycles 2.. are learned online
    (RLS, as each cycle ends). Returns the demos and that DMP."""
    path = out / "demos.h5"
    if path.exists():
        path.unlink()
    rec = DemoRecorder(path)
    iface = StiffnessInterface()
    starts, dmp = [], PeriodicDMP(6)
    learner = OnlineCycleLearner(dmp, DEMO_PERIOD)
    for i in range(n_demos):
        task = vistiff.make("groove", seed=seed)
        # Every demonstration has its own generator: independent noise, tremor and tempo.
        tutor = _teacher(task, iface, np.random.default_rng([seed, i]), teacher)
        # The longest the cycles can take (each segment at most 1.3 × nominal); the
        # demonstration ends once its last cycle is complete (plus one recorded sample).
        n_cycles = cycles if i == 0 else 2
        with (films.film(task, "demonstration", "demonstration by the simulated teacher")
              if i == 0 else nullcontext()):
            TeleopLoop(task, tutor, iface, recorder=rec, record_every=10).run(
                n_cycles * DEMO_PERIOD * 1.3,
                on_tick=_online(learner, tutor, cycles) if i == 0 else None,
                until=_cycles_done(tutor, n_cycles))
        starts.append(tutor.cycle_starts)
        progress.advance(bar)
    demos = load_demos(path)
    for demo, s in zip(demos, starts, strict=True):
        demo.attrs["cycle_starts"] = s
    return demos, dmp


def _cycles_done(tutor, n_cycles: int):
    """``until(t)`` for :meth:`TeleopLoop.run`: true once ``n_cycles`` cycles are over."""
    return lambda t: (len(tutor.cycle_starts) > n_cycles
                      and t >= tutor.cycle_starts[n_cycles] + 0.02)


def _online(learner: OnlineCycleLearner, tutor, cycles: int):
    """The teleoperation tick that feeds ``learner`` during the demonstration.

    The first cycle starts from the robot's home, not from the cycle's end: it is
    left out. A cycle is learned when the teacher's next cycle begins.
    """
    state = {"n": 0, "t0": 0.0}

    def on_tick(task) -> None:
        if state["n"] == 0:
            state["t0"] = task.time - task.timestep  # the loop's clock starts before the tick
        state["n"] += 1
        if state["n"] % 10:
            return
        t = task.time - state["t0"]
        starts = tutor.cycle_starts
        done = 1 + learner.cycles_learned  # the cycle being demonstrated, if learned next
        if done < cycles and t >= starts[1]:
            target, _ = task.controller.target
            learner.add(t, np.concatenate((target, np.diag(task.controller.stiffness)[:3])))
            if len(starts) > done + 1 and t >= starts[done + 1]:
                learner.end_cycle(starts[done], starts[done + 1])

    return on_tick


def _cycle(demo, index: int) -> slice:
    t, starts = demo["time"], demo.attrs["cycle_starts"]
    return slice(int(np.searchsorted(t, starts[index])), int(np.searchsorted(t, starts[index + 1])))


def _learn_batch(demo, cycles: int) -> PeriodicDMP:
    """Batch LWR over cycles 2.. of ``demo``, each cycle stretched onto ``DEMO_PERIOD``
    (the option the paper's online RLS replaces)."""
    t, y = [], []
    for c in range(1, cycles):
        sel = _cycle(demo, c)
        tc = demo["time"][sel]
        span = demo.attrs["cycle_starts"][c + 1] - demo.attrs["cycle_starts"][c]
        t.append((c - 1) * DEMO_PERIOD + (tc - tc[0]) * DEMO_PERIOD / span)
        y.append(np.column_stack([demo["cmd_pos"][sel], demo["cmd_stiffness"][sel][:, :3]]))
    return PeriodicDMP(6).fit(np.concatenate(t), np.concatenate(y),
                              omega=2 * np.pi / DEMO_PERIOD)


def _player(dmp: PeriodicDMP, stiffness=None) -> PeriodicSkillPlayer:
    """The learned skill as a player: tool down, stiffness kept in ``K_RANGE``."""
    return PeriodicSkillPlayer(dmp, TOOL_DOWN, K_RANGE, stiffness=stiffness)


def _save_skill(out: Path, dmp: PeriodicDMP, seed: int) -> Path:
    """Write the learned skill (its player, demonstrated stiffness) to ``out/skill.npz``."""
    return save_skill(out / "skill.npz", _player(dmp), task="groove", seed=seed,
                      source="groove experiment: cycles 2 and 3 of the first demonstration "
                             "(the first, from the robot's home, left out)")


def _reproduce(dmp: PeriodicDMP, seed: int, schedule: list[tuple[float, float, float]],
               stiffness=None, on_tick=None, film=None):
    """Play the skill; ``schedule`` = [(period s or 0 for a stop, duration s, …)];
    ``film`` = (Films, name, caption) films the rollout after the approach."""
    task = vistiff.make("groove", seed=seed)
    player = _player(dmp, stiffness)
    move_to(task, player.reset(), TOOL_DOWN, [2000.0, 2000.0, 2000.0, 200.0, 200.0, 200.0])
    log = {k: [] for k in ("time", "phase", "omega", "tcp", "cmd", "k", "dist", "force",
                           "entry")}
    with nullcontext() if film is None else film[0].film(task, *film[1:]):
        _play_schedule(task, player, schedule, on_tick, log)
    return task, {k: np.asarray(v) for k, v in log.items()}


def _play_schedule(task, player: PeriodicSkillPlayer, schedule, on_tick, log: dict) -> None:
    """Run ``schedule`` on ``task``, appending to ``log`` every 10 ms."""
    dt = task.timestep
    for period, duration in schedule:
        omega = 0.0 if period == 0 else 2 * np.pi / period
        for _ in range(int(round(duration / dt))):
            cmd = player.step(dt, omega)
            task.controller.command(cmd)
            task.step(1)
            if on_tick is not None:
                on_tick(task, player)
            if int(round(task.time / dt)) % 10 == 0:
                tip = task.data.site_xpos[task.robot.tcp_id]
                log["time"].append(task.time)
                log["phase"].append(player.phase)
                log["omega"].append(omega)
                log["tcp"].append(tip.copy())
                log["cmd"].append(cmd.position)
                log["k"].append(cmd.stiffness[:3].copy())
                log["dist"].append(np.linalg.norm((tip - task.fixation_point())[:2])
                                   if task.in_groove() else np.inf)
                log["force"].append(np.linalg.norm(task.robot.wrench()[:3]))
                log["entry"].append(task.in_groove() and tip[0] - task.base_pos()[0] < ENTRY)


def _per_cycle_success(log: dict, tolerance: float) -> list[bool]:
    """Per full cycle: the bolt entered at the open end, then reached the fixation point."""
    cycles = np.floor(log["phase"] / (2 * np.pi)).astype(int)
    result = []
    for c in np.unique(cycles):
        sel = cycles == c
        if np.ptp(log["phase"][sel]) <= 0.9 * 2 * np.pi:
            continue  # a partial cycle
        entry, dist = log["entry"][sel], log["dist"][sel]
        first = int(np.argmax(entry)) if entry.any() else len(entry)
        result.append(bool(entry.any() and dist[first:].min() < tolerance))
    return result


def _phase_rmse(log: dict, demo, cycle: int) -> float:
    """RMSE between reproduced and demonstrated TCP paths over one cycle, on a phase grid."""
    grid = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    mask = (log["phase"] >= 2 * np.pi * cycle) & (log["phase"] < 2 * np.pi * (cycle + 1))
    mask &= np.concatenate(([True], np.diff(log["phase"]) > 0))  # skip the stop
    rep = np.column_stack([np.interp(grid, log["phase"][mask] - 2 * np.pi * cycle,
                                     log["tcp"][mask][:, j]) for j in range(3)])
    sel = _cycle(demo, 1)
    phase = _demo_phase(demo, 1)
    dem = np.column_stack([np.interp(grid, phase, demo["tcp_pos"][sel][:, j])
                           for j in range(3)])
    return float(np.sqrt(((rep - dem) ** 2).sum(axis=1).mean()))


def _demo_phase(demo, cycle: int) -> np.ndarray:
    """The phase (rad, 0 to 2π) of the samples of ``demo``'s ``cycle``, from its own span."""
    t, starts = demo["time"][_cycle(demo, cycle)], demo.attrs["cycle_starts"]
    return 2 * np.pi * (t - starts[cycle]) / (starts[cycle + 1] - starts[cycle])


def _reproduction(dmp: PeriodicDMP, demo, seed: int, films: Films) -> tuple[dict, dict]:
    """Play the skill at T = 6, 10 (stopping at ``STOP_PHASE``) and 18 s; its log and metrics."""
    schedule = [(6.0, 6.0), (10.0, 10.0 * STOP_PHASE / (2 * np.pi)), (0.0, 5.0),
                (10.0, 10.0 * (1 - STOP_PHASE / (2 * np.pi))), (18.0, 18.0)]
    task, rep = _reproduce(dmp, seed, schedule, film=(
        films, "reproduction", "autonomous reproduction at T = 6, 10 (with the stop), 18 s"))
    cycles_ok = _per_cycle_success(rep, task.tolerance)
    rmse = {f"T{p:.0f}s": _phase_rmse(rep, demo, cycle=c)
            for c, p in enumerate((6.0, 10.0, 18.0))}
    # With Ω = 0 the skill holds its target; a compliant bolt that friction held behind
    # it then settles towards it, never away.
    stop = rep["omega"] == 0.0
    error = np.linalg.norm(rep["cmd"][stop] - rep["tcp"][stop], axis=1)
    return rep, {
        "success": bool(all(cycles_ok) and len(cycles_ok) >= 3),
        "cycles_reaching_fixation": cycles_ok,
        "periods_s": [6.0, 10.0, 18.0],
        "stop_phase_rad": STOP_PHASE,
        "stop_target_drift_m": float(np.ptp(rep["cmd"][stop], axis=0).max()),
        "stop_tcp_motion_m": float(np.linalg.norm(rep["tcp"][stop][-1] - rep["tcp"][stop][0])),
        "stop_error_m": [float(error[0]), float(error[-1])],
        "position_rmse_m": max(rmse.values()),
        "position_rmse_by_period_m": rmse,
    }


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
        demos, dmp = _teach(out, n_demos, cycles, seed, progress, bar, films, teacher)
        if learning == "lwr":
            dmp = _learn_batch(demos[0], cycles)
        progress.update(bar, description="groove: reproducing")
        rep, reproduction = _reproduction(dmp, demos[0], seed, films)
        progress.advance(bar)
        # Variability baseline: the measured TCP paths of every demo's second cycle.
        cyc = [np.asarray(d["tcp_pos"][_cycle(d, 1)]) for d in demos]
        k_var = variability_stiffness(cyc, *K_RANGE, n_samples=400)
        verdict = _trials(dmp, seed, n_trials, sweep_k, k_var, grid, films, progress, bar,
                          workers)
    metrics = {
        "reproduction": reproduction, **verdict,
        "stiffness_in_groove_N_per_m": _in_groove(demos[0], k_var, grid),
        "demonstrations": n_demos, "teacher": teacher, "learning": learning,
        "seed": seed, "quick": quick,
    }
    _groove_figures.write(out, demos[0], rep, metrics, grid, _demo_k(demos[0], grid), k_var)
    _save_skill(out, dmp, seed)
    return films.publish(metrics, _groove_report.text(metrics, dmp), show_progress)


def _demo_k(demo, grid: np.ndarray) -> np.ndarray:
    """The demonstrated y stiffness of cycle 2 on the phase ``grid``, N/m."""
    return np.interp(grid, _demo_phase(demo, 1), demo["cmd_stiffness"][_cycle(demo, 1)][:, 1])


def _in_groove(demo, k_var, grid) -> dict:
    """Mean y stiffness from the entrance to the end of the hold, demonstrated and from
    variability, N/m."""
    in_groove = (grid >= IN_GROOVE[0] * 2 * np.pi) & (grid < IN_GROOVE[1] * 2 * np.pi)
    return {"demonstrated": float(_demo_k(demo, grid)[in_groove].mean()),
            "variability": float(k_var[in_groove, 1].mean())}


def dominance_sentence(m: dict) -> str:
    """The sweep's verdict, computed from ``m`` (:func:`vistiff.experiments.verdicts.compare`)."""
    return verdicts.dominance_sentence(m, "N/m")
