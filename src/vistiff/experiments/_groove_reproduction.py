"""The groove experiment's reproduction: the learned skill plays on its own at T = 6 s,
10 s (with a 5 s stop at :data:`STOP_PHASE`) and 18 s, scored cycle by cycle against the
demonstration.
"""

from __future__ import annotations

from contextlib import nullcontext

import numpy as np

import vistiff
from vistiff.experiments._films import Films
from vistiff.experiments._groove_teaching import cycle_slice, demo_phase
from vistiff.frames import TOOL_DOWN
from vistiff.skills import PeriodicSkillPlayer
from vistiff.tasks.expert import move_to
from vistiff.tasks.groove import ENTRY

STOP_PHASE = 6 * np.pi / 5


def reproduce(player: PeriodicSkillPlayer, demo, seed: int, films: Films) -> tuple[dict, dict]:
    """Play the skill at T = 6, 10 (stopping at ``STOP_PHASE``) and 18 s; its log and metrics."""
    schedule = [(6.0, 6.0), (10.0, 10.0 * STOP_PHASE / (2 * np.pi)), (0.0, 5.0),
                (10.0, 10.0 * (1 - STOP_PHASE / (2 * np.pi))), (18.0, 18.0)]
    task, rep = _rollout(player, seed, schedule, film=(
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


def _rollout(player: PeriodicSkillPlayer, seed: int, schedule: list[tuple[float, float]],
             film=None):
    """Play ``player`` on a fresh scene from its start; ``schedule`` = [(period s or 0 for
    a stop, duration s), …];
    ``film`` = (Films, name, caption) films the rollout after the approach."""
    task = vistiff.make("groove", seed=seed)
    move_to(task, player.reset(), TOOL_DOWN, [2000.0, 2000.0, 2000.0, 200.0, 200.0, 200.0])
    log = {k: [] for k in ("time", "phase", "omega", "tcp", "cmd", "k", "dist", "force",
                           "entry")}
    with nullcontext() if film is None else film[0].film(task, *film[1:]):
        _play_schedule(task, player, schedule, log)
    return task, {k: np.asarray(v) for k, v in log.items()}


def _play_schedule(task, player: PeriodicSkillPlayer, schedule, log: dict) -> None:
    """Run ``schedule`` on ``task``, appending to ``log`` every 10 ms."""
    dt = task.timestep
    for period, duration in schedule:
        omega = 0.0 if period == 0 else 2 * np.pi / period
        for _ in range(int(round(duration / dt))):
            cmd = player.step(dt, omega)
            task.controller.command(cmd)
            task.step(1)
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
    sel = cycle_slice(demo, 1)
    phase = demo_phase(demo, 1)
    dem = np.column_stack([np.interp(grid, phase, demo["tcp_pos"][sel][:, j])
                           for j in range(3)])
    return float(np.sqrt(((rep - dem) ** 2).sum(axis=1).mean()))
