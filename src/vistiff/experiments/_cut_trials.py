"""Cut: the learned profile and the constant sweep on randomised materials (issue 11).

Every trial is one seed of ``cut``: its own bar (thickness, toughness,
viscosity, position). The learned dual-stage skill lives in the frame of the
bar's cut point on the board (:func:`origin`), so one skill plays on every
bar; a constant profile plays the same learned motion with the stiffness
replaced. Commands are issued at 100 Hz (the impedance controller runs at
1 kHz and filters target and stiffness).
"""

from __future__ import annotations

from contextlib import nullcontext

import numpy as np

import vistiff
from vistiff._checks import finite_scalar
from vistiff.command import Command
from vistiff.skills import DualStageSkill
from vistiff.tasks.cut import BOARD_TOP

K_ROT = 30.0  # constant rotational stiffness, Nm/rad (paper)
DURATION = 8.0  # s
EVERY = 10  # physics steps per Command (100 Hz)


def origin(task) -> np.ndarray:
    """The frame of the skill (3,): the cut point on the board's surface, m."""
    return np.array([*task.cut_xy, BOARD_TOP])


def run_trial(skill: DualStageSkill, seed: int, k_const: float | None, film=None) -> dict:
    """Play the skill on the bar of ``seed``; ``k_const`` (N/m) replaces its stiffness
    (None: the learned one). ``film`` is None or ``task -> context manager``.

    Returns
    -------
    dict
        ``seed``, the bar's ``thickness`` (m), ``toughness`` (J/m²) and ``threshold``
        (N); ``success`` (cut through, from the material's depth), ``remaining_depth``
        (m of the bar left uncut), ``peak_force`` (N, largest 1 kHz force at the F/T
        sensor), ``plunge_after_breakthrough`` (m: how far the edge went below the
        bar's bottom after the bar was severed; NaN if it was not), ``severed_at`` (s),
        ``max_stiffness``/``final_stiffness`` (N/m), ``final_error`` (m), and ``log``
        (100 Hz ``time``, ``z`` of the edge, ``force``, ``error``, ``k``).
    """
    if k_const is not None:
        k_const = finite_scalar("k_const", k_const, 0.0, np.inf, low_open=True)
    task = vistiff.make("cut", seed=seed)
    o = origin(task)
    skill.reset()
    dt, tcp = task.timestep, task.robot.tcp_id
    log = {k: [] for k in ("time", "z", "force", "error", "k")}
    with nullcontext() if film is None else film(task):
        for i in range(0, int(round(DURATION / dt)), EVERY):
            pos = task.data.site_xpos[tcp].copy()
            force = task.robot.wrench()[:3]
            cmd = skill.command(i * dt, pos - o, force)
            k = cmd.stiffness if k_const is None else np.array([k_const] * 3 + [K_ROT] * 3)
            task.controller.command(Command(position=cmd.position + o,
                                            orientation=cmd.orientation, stiffness=k))
            task.step(EVERY)
            log["time"].append(task.time)
            log["z"].append(float(task.data.site_xpos[tcp][2]))
            log["force"].append(float(np.linalg.norm(task.robot.wrench()[:3])))
            log["error"].append(float(np.linalg.norm(cmd.position + o - task.data.site_xpos[tcp])))
            log["k"].append(float(k[2]))
    return _outcome(task, {k: np.asarray(v) for k, v in log.items()})


def _outcome(task, log: dict) -> dict:
    """The trial's numbers from the task's state and the 100 Hz log."""
    after = log["time"] >= task.severed_at  # all False while not severed (NaN)
    plunge = float(BOARD_TOP - log["z"][after].min()) if after.any() else float("nan")
    return {"seed": int(task.seed), "thickness": task.thickness, "toughness": task.toughness,
            "threshold": task.threshold, "success": bool(task.success()),
            "remaining_depth": float(max(task.thickness - task.depth, 0.0)),
            "peak_force": float(task.metrics()["peak_force"]),
            "plunge_after_breakthrough": plunge, "severed_at": float(task.severed_at),
            "max_stiffness": float(log["k"].max()), "final_stiffness": float(log["k"][-1]),
            "final_error": float(log["error"][-1]), "log": log}


def _stats(values) -> tuple[float, float]:
    v = np.asarray([x for x in values if np.isfinite(x)], dtype=float)
    return (float(v.mean()), float(v.std())) if v.size else (float("nan"), float("nan"))


def summarise(stiffness, outcomes: list[dict]) -> dict:
    """One row: success rate; remaining depth, peak force and plunge as mean and sd over the
    trials (plunge over the trials that cut through); the trials without their logs."""
    row = {"stiffness": stiffness, "trials": len(outcomes),
           "success": float(np.mean([o["success"] for o in outcomes]))}
    for key in ("remaining_depth", "peak_force", "plunge_after_breakthrough"):
        row[key], row[f"{key}_std"] = _stats(o[key] for o in outcomes)
    row["outcomes"] = [{k: v for k, v in o.items() if k != "log"} for o in outcomes]
    return row


def smallest_cutting_constant(sweep: list[dict]) -> dict | None:
    """The sweep row of the smallest constant stiffness that cut through on every trial."""
    full = [e for e in sweep if e["success"] == 1.0]
    return min(full, key=lambda e: e["stiffness"]) if full else None


def claim(sweep: list[dict], learned: dict) -> dict:
    """The paper's claim against the smallest constant that cuts every bar: the learned
    profile cuts the same bars, with less plunge after breakthrough and a lower peak force
    (means over those bars; the paired per-bar differences are given too)."""
    ref = smallest_cutting_constant(sweep)
    if ref is None:
        return {"constant": None, "testable": False}
    seeds = [o["seed"] for o in ref["outcomes"]]
    learned_by_seed = {o["seed"]: o for o in learned["outcomes"]}
    lo = [learned_by_seed[s] for s in seeds]
    same = all(o["success"] for o in lo)
    out = {"constant": ref["stiffness"], "testable": True, "seeds": seeds,
           "learned_cuts_same_seeds": bool(same)}
    for key in ("plunge_after_breakthrough", "peak_force"):
        a = np.array([o[key] for o in lo])
        b = np.array([o[key] for o in ref["outcomes"]])
        diff = a - b
        ok = np.isfinite(diff)
        out[key] = {"learned": _stats(a), "constant": _stats(b),
                    "paired_difference": _stats(diff[ok]),
                    "learned_lower_on": int(np.sum(diff[ok] < 0)), "compared": int(ok.sum())}
    p, f = out["plunge_after_breakthrough"], out["peak_force"]
    out["less_plunge"] = bool(p["learned"][0] < p["constant"][0])
    out["lower_peak_force"] = bool(f["learned"][0] < f["constant"][0])
    out["holds"] = bool(same and out["less_plunge"] and out["lower_peak_force"])
    return out
