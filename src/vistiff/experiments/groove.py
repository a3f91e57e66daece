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

import vistiff
from vistiff.data import DemoRecorder, load_demos
from vistiff.experiments import _output
from vistiff.experiments._films import Films
from vistiff.frames import TOOL_DOWN
from vistiff.skills import PeriodicDMP, PeriodicSkillPlayer, save_skill, variability_stiffness
from vistiff.tasks.expert import move_to
from vistiff.tasks.groove import ENTRY
from vistiff.teach import StiffnessInterface, TeleopLoop, VirtualTutor, groove_strategy

DEMO_PERIOD = 10.0
K_RANGE = (0.0, 2000.0)  # the paper's positional stiffness range
STOP_PHASE = 6 * np.pi / 5
IN_GROOVE_PHASE = 0.52 * 2 * np.pi  # at the fixation point, in the tutor's cycle


def _teach(out: Path, n_demos: int, cycles: int, seed: int, progress, bar,
           films: Films) -> list:
    path = out / "demos.h5"
    if path.exists():
        path.unlink()
    rec = DemoRecorder(path)
    iface = StiffnessInterface()
    starts = []
    for i in range(n_demos):
        task = vistiff.make("groove", seed=seed)
        # The demonstration that is learned keeps the nominal tempo (its period is the
        # DMP's); the others vary their timing as a human would.
        tutor = VirtualTutor(groove_strategy(task, DEMO_PERIOD), iface,
                             np.random.default_rng(seed * 1000 + i),
                             tempo_noise=0.0 if i == 0 else 0.08)
        duration = cycles * DEMO_PERIOD * (1.0 if i == 0 else 1.3)
        with (films.film(task, "demonstration", "demonstration by the virtual tutor")
              if i == 0 else nullcontext()):
            TeleopLoop(task, tutor, iface, recorder=rec, record_every=10).run(duration)
        starts.append(tutor.cycle_starts)
        progress.advance(bar)
    demos = load_demos(path)
    for demo, s in zip(demos, starts, strict=True):
        demo.attrs["cycle_starts"] = s
    return demos


def _cycle(demo, index: int) -> slice:
    t, starts = demo["time"], demo.attrs["cycle_starts"]
    return slice(int(np.searchsorted(t, starts[index])), int(np.searchsorted(t, starts[index + 1])))


def _learn(demo, cycles: int) -> PeriodicDMP:
    # Skip the first cycle: it starts from the robot's home, not from the cycle's end.
    sel = slice(_cycle(demo, 1).start, _cycle(demo, cycles - 1).stop)
    t = demo["time"][sel] - demo["time"][sel][0]
    y = np.column_stack([demo["cmd_pos"][sel], demo["cmd_stiffness"][sel][:, :3]])
    return PeriodicDMP(6).fit(t, y, omega=2 * np.pi / DEMO_PERIOD)


def _player(dmp: PeriodicDMP, stiffness=None) -> PeriodicSkillPlayer:
    """The learned skill as a player: tool down, stiffness kept in ``K_RANGE``."""
    return PeriodicSkillPlayer(dmp, TOOL_DOWN, K_RANGE, stiffness=stiffness)


def _save_skill(out: Path, dmp: PeriodicDMP, seed: int) -> Path:
    """Write the learned skill (its player, demonstrated stiffness) to ``out/skill.npz``."""
    return save_skill(out / "skill.npz", _player(dmp), task="groove", seed=seed,
                      source="groove experiment: the first demonstration, its first cycle "
                             "(from the robot's home) left out")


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
    phase = 2 * np.pi * (demo["time"][sel] - demo["time"][sel][0]) / DEMO_PERIOD
    dem = np.column_stack([np.interp(grid, phase, demo["tcp_pos"][sel][:, j])
                           for j in range(3)])
    return float(np.sqrt(((rep - dem) ** 2).sum(axis=1).mean()))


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


def _strategies(k_var: np.ndarray, grid: np.ndarray) -> dict:
    """Stiffness laws ``phase -> (3,)`` N/m to compare; None plays the demonstrated one.

    ``k_var`` (len(grid), 3) is the variability-based stiffness on the phase ``grid`` (rad).
    """

    def variability(phase: float) -> np.ndarray:
        p = phase % (2 * np.pi)
        return np.array([np.interp(p, grid, k_var[:, j]) for j in range(3)])

    return {"demonstrated": None,
            "constant_high": lambda phase: np.full(3, K_RANGE[1]),
            "variability": variability}


def _displaced_run(dmp: PeriodicDMP, seed: int, name: str, stiffness,
                   films: Films) -> tuple[dict, tuple]:
    """Displace the base by 1 cm in y once the skill is in the groove; metrics and force trace.

    Returns the peak force (N) and the y stiffness (N/m) at the displacement, and the
    force magnitude (N) against the time since the displacement (s).
    """
    state = {"done": False, "t0": None}

    def on_tick(t, player):
        if not state["done"] and player.phase >= IN_GROOVE_PHASE:
            t.reset_metrics()
            t.perturb("base", displacement=[0.0, 0.01, 0.0], duration=0.3)
            state["done"], state["t0"] = True, t.time

    ptask, log = _reproduce(dmp, seed, [(DEMO_PERIOD, IN_GROOVE_PHASE / (2 * np.pi)
                                         * DEMO_PERIOD + 1.0)],
                            stiffness=stiffness, on_tick=on_tick,
                            film=(films, f"perturbation_{name}",
                                  f"base displaced by 1 cm, {name.replace('_', ' ')} stiffness"))
    if state["t0"] is None:
        raise RuntimeError(f"the {name} run never reached the groove phase "
                           f"{IN_GROOVE_PHASE:.2f} rad: no displacement was applied")
    window = log["time"] >= state["t0"]
    result = {"peak_force_N": ptask.metrics()["peak_force"],
              "stiffness_y_N_per_m": float(log["k"][window][0, 1])}
    return result, (log["time"][window] - state["t0"], log["force"][window])


def run(out: Path | str, quick: bool = False, seed: int = 0, show_progress: bool = True,
        video: bool = False) -> dict:
    """Run the groove experiment; write figures, ``metrics.json`` and ``report.md`` to ``out``.

    Parameters
    ----------
    out : path
        Output folder.
    quick : bool
        4 demonstrations for the variability baseline instead of 15.
    seed : int
        Seed of the scene and of the tutor's noise.
    video : bool
        Also write MP4s of the first demonstration, the reproduction and each
        displaced-base trial, linked from ``report.md``.
    """
    out = _output.prepare(out)
    films = Films(out, video)
    n_demos, cycles = (4, 3) if quick else (15, 3)
    grid = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    with Progress(disable=not show_progress, transient=True) as progress:
        bar = progress.add_task("groove: teaching", total=n_demos + 5)
        demos = _teach(out, n_demos, cycles, seed, progress, bar, films)
        dmp = _learn(demos[0], cycles)
        progress.update(bar, description="groove: reproducing")
        rep, reproduction = _reproduction(dmp, demos[0], seed, films)
        progress.advance(bar)
        # Variability baseline: the measured TCP paths of every demo's second cycle.
        cyc = [np.asarray(d["tcp_pos"][_cycle(d, 1)]) for d in demos]
        k_var = variability_stiffness(cyc, *K_RANGE, n_samples=400)
        perturbation, traces = {}, {}
        for name, stiffness in _strategies(k_var, grid).items():
            progress.update(bar, description=f"groove: displacing the base ({name})")
            perturbation[name], traces[name] = _displaced_run(dmp, seed, name, stiffness, films)
            progress.advance(bar)

    in_groove = (grid > 0.35 * 2 * np.pi) & (grid < 0.55 * 2 * np.pi)
    sel = _cycle(demos[0], 1)
    demo_k = np.interp(grid, 2 * np.pi * (demos[0]["time"][sel] - demos[0]["time"][sel][0])
                       / DEMO_PERIOD, demos[0]["cmd_stiffness"][sel][:, 1])
    metrics = {
        "reproduction": reproduction,
        "perturbation": perturbation,
        "stiffness_in_groove_N_per_m": {
            "demonstrated": float(demo_k[in_groove].mean()),
            "variability": float(k_var[in_groove, 1].mean()),
        },
        "demonstrations": n_demos,
        "seed": seed,
        "quick": quick,
    }
    _figures(out, demos[0], rep, traces, grid, demo_k, k_var)
    if films.write(show_progress):
        metrics["videos"] = films.metrics()
    _output.write_metrics(out, metrics)
    _save_skill(out, dmp, seed)
    _output.write_report(out, _report(metrics, dmp) + films.report())
    return metrics


def _figures(out: Path, demo, rep: dict, traces: dict, grid, demo_k, k_var) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    t = demo["time"]
    ax[0].plot(t, demo["cmd_pos"][:, 1], label="commanded y")
    ax[0].plot(t, demo["tcp_pos"][:, 1], label="actual y")
    ax[1].plot(t, demo["cmd_pos"][:, 2], label="commanded z")
    ax[1].plot(t, demo["tcp_pos"][:, 2], label="actual z")
    ax[2].plot(t, demo["cmd_stiffness"][:, 0], color="tab:red")
    ax[0].set_ylabel("y [m]")
    ax[1].set_ylabel("z [m]")
    ax[2].set_ylabel("stiffness [N/m]")
    ax[2].set_xlabel("time [s]")
    for a in ax[:2]:
        a.legend(fontsize=8)
    fig.suptitle("Demonstration by the virtual tutor (cf. paper Fig. 5)")
    fig.tight_layout()
    fig.savefig(out / "demonstration.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(4, 1, figsize=(9, 8), sharex=True)
    ax[0].plot(rep["time"], rep["omega"] / (2 * np.pi))
    ax[0].set_ylabel("frequency [Hz]")
    ax[1].plot(rep["time"], rep["tcp"][:, 1])
    ax[1].set_ylabel("y [m]")
    ax[2].plot(rep["time"], rep["tcp"][:, 2])
    ax[2].set_ylabel("z [m]")
    ax[3].plot(rep["time"], rep["k"][:, 0], color="tab:red")
    ax[3].set_ylabel("stiffness [N/m]")
    ax[3].set_xlabel("time [s]")
    fig.suptitle("Autonomous reproduction at T = 6, 10 (stop at 6π/5 for 5 s), 18 s (cf. Fig. 6)")
    fig.tight_layout()
    fig.savefig(out / "reproduction.png", dpi=110)
    plt.close(fig)

    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for name, (tt, f) in traces.items():
        a.plot(tt, f, label=name.replace("_", " "))
    a.set_xlabel("time since the 1 cm displacement [s]")
    a.set_ylabel("force at the F/T sensor [N]")
    a.legend()
    a.set_title("Base part displaced with the bolt in the groove (cf. Figs. 7-8)")
    b.plot(grid / (2 * np.pi), demo_k, label="demonstrated")
    b.plot(grid / (2 * np.pi), k_var[:, 1], label="from variability (y)")
    b.axvspan(0.35, 0.55, color="0.9", label="in the groove")
    b.set_xlabel("phase [cycles]")
    b.set_ylabel("stiffness [N/m]")
    b.legend(fontsize=8)
    b.set_title("Stiffness along the cycle")
    fig.tight_layout()
    fig.savefig(out / "perturbation.png", dpi=110)
    plt.close(fig)


def _report(m: dict, dmp: PeriodicDMP) -> str:
    r, p = m["reproduction"], m["perturbation"]
    lines = [
        "# Groove: teaching, DMP learning, autonomous reproduction",
        "",
        f"- Reproduction at T = 6, 10 and 18 s with a 5 s stop at φ = 6π/5: "
        f"**{'success' if r['success'] else 'failure'}** (cycles reaching the fixation point: "
        f"{r['cycles_reaching_fixation']}); path RMSE vs demonstration at worst "
        f"{1000 * r['position_rmse_m']:.1f} mm (per period: "
        + ", ".join(f"{k} {1000 * v:.1f} mm" for k, v in r["position_rmse_by_period_m"].items())
        + f"); TCP drift during the stop "
        f"{1000 * r['stop_drift_m']:.2f} mm.",
        "- Peak force after displacing the base part by 1 cm with the bolt in the groove:",
        "",
        "| stiffness strategy | stiffness across the groove (N/m) | peak force (N) |",
        "|---|---|---|",
    ]
    for name, v in p.items():
        lines.append(f"| {name.replace('_', ' ')} | {v['stiffness_y_N_per_m']:.0f} | "
                     f"{v['peak_force_N']:.1f} |")
    g = m["stiffness_in_groove_N_per_m"]
    lines += ["", f"In the groove the demonstrated stiffness averages {g['demonstrated']:.0f} N/m; "
              f"the variability-based one {g['variability']:.0f} N/m: the demonstrations agree "
              "there because the walls constrain them, so that method makes the robot stiff "
              "exactly where it should be compliant (the paper's finding).", "",
              f"The learned skill is in `skill.npz` (a periodic DMP of {dmp.n_kernels} "
              f"kernels over x, y, z and k_x, k_y, k_z; Ω = {dmp.omega:.3f} rad/s, a "
              f"{2 * np.pi / dmp.omega:.0f} s cycle): `vistiff.skills.load_skill` rebuilds "
              "its player, which emits the same Commands.", "",
              "![demonstration](demonstration.png)", "", "![reproduction](reproduction.png)",
              "", "![perturbation](perturbation.png)"]
    return "\n".join(lines)
