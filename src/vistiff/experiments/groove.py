"""Experiment ``groove``: teach slide-in-the-groove by teleoperation, learn it with periodic
DMPs (motion + stiffness), reproduce it autonomously at three speeds with a stop, and compare
stiffness strategies under a displacement of the base part (teleoperation paper §3.1,
Figs. 5-8).
"""

from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path

import numpy as np
from rich.progress import Progress
from scipy.stats import spearmanr

import vistiff
from vistiff.data import DemoRecorder, load_demos
from vistiff.errors import InvalidArgumentError
from vistiff.experiments import _dominance, _output
from vistiff.experiments import _groove_sweep as sweep
from vistiff.experiments._films import Films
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
    ReactiveTeacher,
    StiffnessInterface,
    TeleopLoop,
    VirtualTutor,
    groove_path,
    groove_strategy,
)

DEMO_PERIOD = 10.0
K_RANGE = (0.0, 2000.0)  # the paper's positional stiffness range
STOP_PHASE = 6 * np.pi / 5
IN_GROOVE = (0.35, 0.65)  # cycles: the path from the entrance to the end of the hold
TRIALS = {"quick": 3, "full": 12}  # displaced-base trials per stiffness profile
SWEEP = tuple(float(k) for k in np.geomspace(50.0, 2000.0, 6))  # constant stiffnesses, N/m


def _teacher(task, iface: StiffnessInterface, rng: np.random.Generator, teacher: str):
    """The demonstrator: the reactive human model, or the scripted schedule (an option)."""
    if teacher == "reactive":
        return ReactiveTeacher(groove_path(task, DEMO_PERIOD), iface, rng)
    if teacher == "scripted":
        return VirtualTutor(groove_strategy(task, DEMO_PERIOD), iface, rng,
                            tempo_noise=HUMAN.tempo_cv)
    raise InvalidArgumentError(f"teacher must be 'reactive' or 'scripted', got {teacher!r}")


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
        # The longest the cycles can take (each segment at most 1.3 × nominal).
        duration = (cycles if i == 0 else 2) * DEMO_PERIOD * 1.3
        with (films.film(task, "demonstration", "demonstration by the simulated teacher")
              if i == 0 else nullcontext()):
            TeleopLoop(task, tutor, iface, recorder=rec, record_every=10).run(
                duration, on_tick=_online(learner, tutor, cycles) if i == 0 else None)
        starts.append(tutor.cycle_starts)
        progress.advance(bar)
    demos = load_demos(path)
    for demo, s in zip(demos, starts, strict=True):
        demo.attrs["cycle_starts"] = s
    return demos, dmp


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
    # The robot during the stop, after 1 s to settle onto the held target.
    stop = (rep["omega"] == 0.0) & (rep["time"] >= rep["time"][rep["omega"] == 0.0][0] + 1.0)
    return rep, {
        "success": bool(all(cycles_ok) and len(cycles_ok) >= 3),
        "cycles_reaching_fixation": cycles_ok,
        "periods_s": [6.0, 10.0, 18.0],
        "stop_phase_rad": STOP_PHASE,
        "stop_drift_m": float(np.ptp(rep["tcp"][stop], axis=0).max()),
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


def _perturbation(dmp: PeriodicDMP, seed: int, n_trials: int, k_var, grid, films: Films,
                  progress, bar) -> dict:
    """The displaced-base trials for the learned profile, the constant sweep and the
    variability-based profile, all on the same randomised displacements."""
    trials = sweep.draw_trials(n_trials, np.random.default_rng([seed, 11]))
    state = sweep.start_state(dmp)
    laws = {"learned": None, "variability": _variability_law(k_var, grid)}
    laws.update({f"constant_{k:.0f}": _constant_law(k) for k in SWEEP})
    results = {}
    for name, law in laws.items():
        progress.update(bar, description=f"groove: displacing the base ({name})")
        outcomes = []
        for i, trial in enumerate(trials):
            film = (None if i or name not in ("learned", f"constant_{SWEEP[-1]:.0f}") else
                    lambda task, n=name: films.film(task, f"perturbation_{n}",
                                                    f"base displaced, {n.replace('_', ' ')}"))
            outcomes.append(sweep.run_trial(dmp, state, seed, trial, law, K_RANGE,
                                            DEMO_PERIOD, film))
        k = None if law is None or name == "variability" else float(law(0.0)[0])
        results[name] = sweep.summarise(k, outcomes)
        results[name]["outcomes"] = outcomes
        progress.advance(bar)
    learned = results.pop("learned")
    learned["stiffness"] = _profile_summary(dmp)
    return {"trials": [t.displacement.tolist() for t in trials],
            "learned": learned, "variability": results.pop("variability"),
            "constant_sweep": [results[f"constant_{k:.0f}"] for k in SWEEP]}


def _profile_summary(dmp: PeriodicDMP) -> dict:
    """The learned stiffness (y) played from the displacement to the trial's end: mean,
    min and max, N/m."""
    n = 1000
    y = dmp.rollout(np.linspace(0, DEMO_PERIOD, n + 1))[:, 4]
    on = slice(int(n * sweep.DISPLACE_PHASE / (2 * np.pi)), int(n * sweep.END_PHASE / (2 * np.pi)))
    k = np.clip(y[on], *K_RANGE)
    return {"mean": float(k.mean()), "min": float(k.min()), "max": float(k.max())}


def run(out: Path | str, quick: bool = False, seed: int = 0, show_progress: bool = True,
        video: bool = False, teacher: str = "reactive", learning: str = "rls") -> dict:
    """Run the groove experiment; write figures, ``metrics.json`` and ``report.md`` to ``out``.

    Parameters
    ----------
    out : path
        Output folder.
    quick : bool
        3 demonstrations (not 15) and 3 displaced-base trials per stiffness (not 12).
    seed : int
        Seed of the scene, of the teacher's noise and of the displacements.
    video : bool
        Also write MP4s of the first demonstration, the reproduction and the first
        displaced-base trial (learned and stiffest constant), linked from ``report.md``.
    teacher : {"reactive", "scripted"}
        The simulated human (:class:`~vistiff.teach.ReactiveTeacher`) or the scripted
        stiffness schedule of :func:`~vistiff.teach.groove_strategy` (not a finding).
    learning : {"rls", "lwr"}
        Online RLS during the demonstration (paper eqs. 6-8) or batch LWR after it.
    """
    if learning not in ("rls", "lwr"):
        raise InvalidArgumentError(f"learning must be 'rls' or 'lwr', got {learning!r}")
    if teacher not in ("reactive", "scripted"):
        raise InvalidArgumentError(f"teacher must be 'reactive' or 'scripted', got {teacher!r}")
    out = _output.prepare(out)
    films = Films(out, video)
    n_demos, cycles, n_trials = (3, 3, TRIALS["quick"]) if quick else (15, 3, TRIALS["full"])
    grid = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    with Progress(disable=not show_progress, transient=True) as progress:
        bar = progress.add_task("groove: teaching", total=n_demos + 3 + len(SWEEP))
        demos, dmp = _teach(out, n_demos, cycles, seed, progress, bar, films, teacher)
        if learning == "lwr":
            dmp = _learn_batch(demos[0], cycles)
        progress.update(bar, description="groove: reproducing")
        rep, reproduction = _reproduction(dmp, demos[0], seed, films)
        progress.advance(bar)
        # Variability baseline: the measured TCP paths of every demo's second cycle.
        cyc = [np.asarray(d["tcp_pos"][_cycle(d, 1)]) for d in demos]
        k_var = variability_stiffness(cyc, *K_RANGE, n_samples=400)
        perturbation = _perturbation(dmp, seed, n_trials, k_var, grid, films, progress, bar)
    metrics = _metrics(reproduction, perturbation, demos, k_var, grid, n_demos, seed, quick,
                       teacher, learning)
    _figures(out, demos[0], rep, perturbation, grid, _demo_k(demos[0], grid), k_var)
    _save_skill(out, dmp, seed)
    return films.publish(metrics, _report(metrics, dmp), show_progress)


def _demo_k(demo, grid: np.ndarray) -> np.ndarray:
    """The demonstrated y stiffness of cycle 2 on the phase ``grid``, N/m."""
    return np.interp(grid, _demo_phase(demo, 1), demo["cmd_stiffness"][_cycle(demo, 1)][:, 1])


def _metrics(reproduction, perturbation, demos, k_var, grid, n_demos, seed, quick, teacher,
             learning) -> dict:
    in_groove = (grid >= IN_GROOVE[0] * 2 * np.pi) & (grid < IN_GROOVE[1] * 2 * np.pi)
    dom = _dominance.dominating(perturbation["constant_sweep"], perturbation["learned"])
    return {
        "reproduction": reproduction,
        **perturbation,
        "dominated_by": [e["stiffness"] for e in dom],
        "stiffness_in_groove_N_per_m": {
            "demonstrated": float(_demo_k(demos[0], grid)[in_groove].mean()),
            "variability": float(k_var[in_groove, 1].mean()),
        },
        "demonstrations": n_demos, "teacher": teacher, "learning": learning,
        "seed": seed, "quick": quick,
    }


def _figures(out: Path, demo, rep: dict, perturbation: dict, grid, demo_k, k_var) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    t = demo["time"]
    ax[0].plot(t, demo["cmd_pos"][:, 0], label="commanded x (along the groove)")
    ax[0].plot(t, demo["tcp_pos"][:, 0], label="actual x")
    ax[1].plot(t, demo["cmd_pos"][:, 2], label="commanded z")
    ax[1].plot(t, demo["tcp_pos"][:, 2], label="actual z")
    ax[2].plot(t, demo["cmd_stiffness"][:, 0], color="tab:red")
    ax[0].set_ylabel("x [m]")
    ax[1].set_ylabel("z [m]")
    ax[2].set_ylabel("stiffness [N/m]")
    ax[2].set_xlabel("time [s]")
    for a in ax[:2]:
        a.legend(fontsize=8)
    fig.suptitle("Demonstration by the reactive simulated teacher (cf. paper Fig. 5)")
    fig.tight_layout()
    fig.savefig(out / "demonstration.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    ax[0].plot(rep["time"], rep["omega"] / (2 * np.pi))
    ax[0].set_ylabel("frequency [Hz]")
    ax[1].plot(rep["time"], rep["tcp"][:, 0])
    ax[1].set_ylabel("x [m]")
    ax[2].plot(rep["time"], rep["tcp"][:, 2])
    ax[2].set_ylabel("z [m]")
    ax[3].plot(rep["time"], rep["k"][:, 0], color="tab:red")
    ax[3].set_ylabel("stiffness [N/m]")
    ax[3].set_xlabel("time [s]")
    fig.suptitle("Autonomous reproduction at T = 6, 10 (stop at 6π/5 for 5 s), 18 s (cf. Fig. 6)")
    fig.tight_layout()
    fig.savefig(out / "reproduction.png", dpi=110)
    plt.close(fig)
    _tradeoff_figure(out, perturbation, grid, demo_k, k_var, plt)


def _tradeoff_figure(out: Path, p: dict, grid, demo_k, k_var, plt) -> None:
    """Success and fixation error against peak force, constant sweep vs learned profile."""
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(15, 4.2))
    sw = p["constant_sweep"]
    f = [e["peak_force"] for e in sw]
    fsd = [e["peak_force_std"] for e in sw]
    for ax, key in ((a, "success"), (b, "fixation_error")):
        y = np.array([e[key] for e in sw]) * (1000.0 if key == "fixation_error" else 1.0)
        ysd = (None if key == "success" else 1000.0 * np.array([e["fixation_error_std"]
                                                                for e in sw]))
        ax.errorbar(f, y, xerr=fsd, yerr=ysd, fmt="o-", color="tab:blue",
                    label="constant stiffness")
        for e, x, yy in zip(sw, f, y, strict=True):
            ax.annotate(f"{e['stiffness']:.0f}", (x, yy), textcoords="offset points",
                        xytext=(4, 4), fontsize=8)
        for name, mark, col in (("learned", "*", "tab:red"), ("variability", "s", "tab:green")):
            e = p[name]
            scale = 1000.0 if key == "fixation_error" else 1.0
            ax.errorbar(e["peak_force"], scale * e[key], xerr=e["peak_force_std"],
                        yerr=None if key == "success" else scale * e["fixation_error_std"],
                        fmt=mark, ms=12, color=col, label=f"{name} profile")
        ax.set_xlabel("sustained (50 ms) peak force after the displacement [N], mean ± sd")
        ax.legend(fontsize=8)
    a.set_ylabel("success rate (bolt reaches the fixation point)")
    b.set_ylabel("closest approach to the fixation point [mm]")
    a.set_title(f"{len(p['trials'])} displacements of 0.5-1.5 cm, random direction")
    c.plot(grid / (2 * np.pi), demo_k, label="demonstrated (cycle 2)")
    c.plot(grid / (2 * np.pi), k_var[:, 1], label="from variability (y)")
    c.axvspan(sweep.START_PHASE / (2 * np.pi), sweep.END_PHASE / (2 * np.pi), color="0.9",
              label="displaced-base trial")
    c.axvline(sweep.DISPLACE_PHASE / (2 * np.pi), color="0.5", ls="--")
    c.set_xlabel("phase [cycles]")
    c.set_ylabel("stiffness [N/m]")
    c.legend(fontsize=8)
    c.set_title("Stiffness along the cycle")
    fig.tight_layout()
    fig.savefig(out / "perturbation.png", dpi=110)
    plt.close(fig)


def _row(name: str, e: dict) -> str:
    k = e["stiffness"]
    k = (f"{k:.0f}" if isinstance(k, float) else
         f"{k['mean']:.0f} (range {k['min']:.0f}-{k['max']:.0f})" if isinstance(k, dict)
         else "variability profile")
    return (f"| {name} | {k} | {e['success']:.2f} | {1000 * e['fixation_error']:.1f} ± "
            f"{1000 * e['fixation_error_std']:.1f} | {e['peak_force']:.1f} ± "
            f"{e['peak_force_std']:.1f} (max {e['peak_force_max']:.1f}) | "
            f"{e['peak_force_impact']:.1f} ± {e['peak_force_impact_std']:.1f} | "
            f"{e['jammed']:.2f} |")


def sweep_sentence(m: dict) -> str:
    """How success, jamming and force vary across the constant sweep, from the numbers."""
    sw = m["constant_sweep"]
    k = [e["stiffness"] for e in sw]
    rho = spearmanr(k, [e["peak_force"] for e in sw]).statistic
    succ = [e["success"] for e in sw]
    jam = [e["jammed"] for e in sw]
    return (f"Across the constant sweep ({k[0]:.0f}-{k[-1]:.0f} N/m) the success rate ranges "
            f"from {min(succ):.2f} to {max(succ):.2f}, the jammed rate from {min(jam):.2f} to "
            f"{max(jam):.2f}, and the mean sustained peak force from "
            f"{min(e['peak_force'] for e in sw):.1f} to {max(e['peak_force'] for e in sw):.1f} N "
            f"(Spearman ρ between stiffness and that force: {rho:.2f}).")


def trials_sentence(m: dict) -> str:
    """Which trials no profile passed, with their displacement along and across the groove."""
    rows = [m["learned"], m["variability"], *m["constant_sweep"]]
    failed = [i for i in range(len(m["trials"]))
              if not any(e["outcomes"][i]["success"] for e in rows)]
    if not failed:
        return "Every trial succeeded under at least one profile."
    shifts = ", ".join(f"{1000 * m['trials'][i][0]:+.1f}/{1000 * m['trials'][i][1]:+.1f}"
                       for i in failed)
    return (f"{len(failed)} of {len(m['trials'])} trials failed under every profile; their "
            f"displacements along/across the groove (mm): {shifts}.")


def dominance_sentence(m: dict) -> str:
    """The verdict, computed from ``m['constant_sweep']`` and ``m['learned']``."""
    return _dominance.sentence(m["constant_sweep"], m["learned"], "N/m", "success rate")


def _report(m: dict, dmp: PeriodicDMP) -> str:
    r = m["reproduction"]
    g = m["stiffness_in_groove_N_per_m"]
    lines = [
        "# Groove: teaching, DMP learning, autonomous reproduction, displaced base",
        "",
        f"Teacher: {m['teacher']}; learning: {m['learning']}; {m['demonstrations']} "
        "demonstrations.",
        "",
        f"- Reproduction at T = 6, 10 and 18 s with a 5 s stop at φ = 6π/5: "
        f"**{'success' if r['success'] else 'failure'}** (cycles reaching the fixation point: "
        f"{r['cycles_reaching_fixation']}); path RMSE vs demonstration at worst "
        f"{1000 * r['position_rmse_m']:.1f} mm (per period: "
        + ", ".join(f"{k} {1000 * v:.1f} mm" for k, v in r["position_rmse_by_period_m"].items())
        + f"); TCP drift during the stop {1000 * r['stop_drift_m']:.2f} mm.",
        f"- Base part displaced by 0.5-1.5 cm in a random horizontal direction while the bolt "
        f"slides, {len(m['trials'])} trials, the same for every row (mean ± sd over trials; "
        "jammed: missed the fixation point, the bolt stopped more than the tolerance behind "
        "where its target went; sustained force: averaged over "
        f"{1000 * sweep.FORCE_WINDOW:.0f} ms, which leaves out the impact of the moving wall "
        "on the bolt across the clearance):",
        "",
        "| profile | stiffness (N/m) | success rate | closest approach (mm) | peak sustained "
        "force (N) | peak 1 kHz force (N) | jammed |",
        "|---|---|---|---|---|---|---|",
        _row("learned", m["learned"]), _row("variability", m["variability"]),
        *[_row("constant", e) for e in m["constant_sweep"]],
        "", sweep_sentence(m), "", trials_sentence(m), "", dominance_sentence(m), "",
        f"In the groove (phase {IN_GROOVE[0]}-{IN_GROOVE[1]} of the demonstrated cycle) the "
        f"demonstrated stiffness averages {g['demonstrated']:.0f} "
        f"N/m and the variability-based one {g['variability']:.0f} N/m: the variability "
        f"method is {'stiffer' if g['variability'] > g['demonstrated'] else 'more compliant'} "
        f"there, by a factor {max(g.values()) / max(min(g.values()), 1e-9):.2f}.", "",
        f"The learned skill is in `skill.npz` (a periodic DMP of {dmp.n_kernels} "
        f"kernels over x, y, z and k_x, k_y, k_z; Ω = {dmp.omega:.3f} rad/s, a "
        f"{2 * np.pi / dmp.omega:.0f} s cycle): `vistiff.skills.load_skill` rebuilds "
        "its player, which emits the same Commands.", "",
        "![demonstration](demonstration.png)", "", "![reproduction](reproduction.png)",
        "", "![perturbation](perturbation.png)"]
    return "\n".join(lines)
