"""Screw under a misaligned slot: randomised trials, a constant sweep, a seating ablation.

A *misalignment* turns the screw's cross slot by δ (uniform in ±:data:`MISALIGN`)
from where it was when the skill was taught, so the learned yaw lands the blade
off the slot; the same misalignments serve the learned rotational stiffness and
every constant of the sweep. The seating ablation isolates the seating stage: a
scripted approach lands the blade δ off the slot, presses for :data:`SEAT_TIME`
with a given rotational stiffness, then turns a quarter stiffly.
"""

from __future__ import annotations

from contextlib import nullcontext

import numpy as np

import vistiff
from vistiff.command import Command
from vistiff.skills import PeriodicDMP
from vistiff.tasks._util import down_yaw
from vistiff.tasks.expert import min_jerk, move_to
from vistiff.tasks.screw import SLOT_DEPTH, ScrewExpert, nearest_arm

MISALIGN = 0.35  # rad: the chamfered head's capture range is about 0.38 rad
K_ROT = (0.0, 50.0)  # the paper's rotational z range, Nm/rad
FIXED = np.array([2000.0, 2000.0, 500.0, 200.0, 200.0])  # x, y, z (N/m), rot x, y (Nm/rad)
PRESS = SLOT_DEPTH + 0.024  # target below the head's top while pressing, m: 12 N at 500 N/m
PERIOD = 2.5  # s, one ratchet cycle
# The turn: 90° plus more than the blade's play in the slot (≈ 9° at 5 mm radius) and the
# wrist's lag at its end, so that every turn ends with a slot wall at the blade, the next
# seat lands behind that arm, and the turn picks it up. A shorter stroke lands the blade
# ahead of the slot, and the screw, held by its driving torque, stays behind.
STROKE = np.pi / 2 + np.deg2rad(25.0)
TURN_TIME = 0.34 * PERIOD  # s, the turn's share of the cycle
SEAT_TIME = 1.0  # s pressing with the seating stiffness before the turn (ablation)
DROVE = np.deg2rad(60.0)  # a seating trial succeeds when the screw turned at least this, rad


def misalignments(n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` slot misalignments δ, uniform in ±:data:`MISALIGN`, rad."""
    return rng.uniform(-MISALIGN, MISALIGN, n)


def misaligned_scene(seed: int, head_yaw: float, delta: float):
    """The screw scene of ``seed`` (whose slot is at ``head_yaw`` rad) with its slot turned
    by ``delta`` rad; the same place and pitch (the cross repeats every π/2, so the yaw is
    wrapped into ±π/4)."""
    yaw = head_yaw + delta
    return vistiff.make("screw", seed=seed,
                        head_yaw=float((yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4))


def _stiffness(k_rz: float) -> np.ndarray:
    return np.concatenate((FIXED, [k_rz]))


def drive(task, dmp: PeriodicDMP, period: float, max_cycles: int, k_rot: float | None = None,
          film=None, log: dict | None = None) -> None:
    """Drive ``task`` with the learned motion for at most ``max_cycles`` cycles of ``period``
    s, stopping at success; its metrics restart after the approach.

    ``k_rot`` None plays the learned rotational stiffness (clipped to :data:`K_ROT`); a
    float (Nm/rad) holds it constant. ``film`` is ``task -> context manager`` or None;
    ``log`` (lists by name) receives 10 ms samples. The task restarts from its seed first.
    """
    task.reset(seed=task.seed)
    start = dmp.reset()
    move_to(task, start[:3], down_yaw(start[3]), _stiffness(K_ROT[1]))
    task.reset_metrics()
    dt, omega = task.timestep, dmp.omega
    k = _stiffness(0.0)
    with nullcontext() if film is None else film(task):
        for i in range(int(max_cycles * period / dt)):
            v = dmp.step(dt, omega)
            k[5] = np.clip(v[4], *K_ROT) if k_rot is None else k_rot
            task.controller.command(Command(position=v[:3], orientation=down_yaw(v[3]),
                                            stiffness=k))
            task.step(1)
            if log is not None and i % 10 == 0:
                _sample(task, v, k[5], log)
            if task.success():
                break


def _sample(task, v: np.ndarray, k_rz: float, log: dict) -> None:
    pos, quat = task.robot.tcp_pose()
    w, x, y, z = quat
    for name, value in (("time", task.time), ("cmd_z", v[2]), ("z", pos[2]),
                        ("force_z", task.robot.wrench()[2]), ("cmd_yaw", v[3]),
                        ("yaw", np.arctan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))),
                        ("k_rz", k_rz), ("depth", task.depth)):
        log.setdefault(name, []).append(float(value))


def outcome(task, delta: float) -> dict:
    """One trial's record: misalignment (rad), success, depth and its shortfall (m), peak
    force at the F/T sensor (N)."""
    return {"misalignment": float(delta), "success": bool(task.success()),
            "depth": task.depth, "depth_error": float(max(task.target_depth - task.depth, 0.0)),
            "peak_force": float(task.metrics()["peak_force"])}


def summarise(stiffness, records: list[dict]) -> dict:
    """One comparison row: success rate, mean ± sd of depth, shortfall and peak force."""
    row = {"stiffness": stiffness,
           "success": float(np.mean([r["success"] for r in records])),
           "trials": len(records)}
    for key in ("depth", "depth_error", "peak_force"):
        v = np.array([r[key] for r in records])
        row[key], row[f"{key}_std"] = float(v.mean()), float(v.std())
    row["outcomes"] = records
    return row


def seating_trial(task, k_seat: float, delta: float) -> dict:
    """Land the blade ``delta`` rad off the slot of ``task`` (restarted from its seed), press for
    :data:`SEAT_TIME` s at rotational stiffness ``k_seat`` (Nm/rad), then turn
    :data:`STROKE` in :data:`TURN_TIME` s at 50 Nm/rad from where the tool is.

    Returns
    -------
    dict
        ``seed``, ``misalignment`` (rad), ``seated`` (blade below the chamfers before
        the turn), ``turned`` (screw rotation during the turn, rad), ``depth`` (m) and
        ``success`` (turned ≥ :data:`DROVE`).
    """
    task.reset(seed=task.seed)
    top = task.head_top()
    yaw = nearest_arm(task.slot_yaw(), 0.0) + delta
    move_to(task, top + [0.0, 0.0, 0.02], down_yaw(yaw), _stiffness(K_ROT[1]), seconds=1.5)
    move_to(task, top + [0.0, 0.0, 0.002], down_yaw(yaw), _stiffness(k_seat), seconds=0.4)
    press = top - [0.0, 0.0, PRESS]
    move_to(task, press, down_yaw(yaw), _stiffness(k_seat), seconds=SEAT_TIME)
    seated = task.seated()
    # The turn starts where the tool is: as the hand feels it, not where it aimed.
    start, turned0 = ScrewExpert.tool_yaw(task), task.turned
    n = int(round(TURN_TIME / task.timestep))
    k = _stiffness(K_ROT[1])
    for i in range(1, n + int(round(0.2 / task.timestep)) + 1):  # the turn, then 0.2 s held
        task.controller.command(Command(position=press,
                                        orientation=down_yaw(start - STROKE
                                                             * min_jerk(min(i / n, 1.0))),
                                        stiffness=k))
        task.step(1)
    turned = task.turned - turned0
    return {"seed": task.seed, "misalignment": float(delta), "seated": bool(seated),
            "turned": float(turned), "depth": task.depth, "success": bool(turned >= DROVE)}


def seating_entry(k_seat: float, records: list[dict]) -> dict:
    """One ablation row from its per-seed ``records``."""
    depth = np.array([r["depth"] for r in records])
    return {"stiffness": float(k_seat),
            "success_rate": float(np.mean([r["success"] for r in records])),
            "seated_rate": float(np.mean([r["seated"] for r in records])),
            "depth": float(depth.mean()), "depth_std": float(depth.std()),
            "seeds": len(records), "records": records}
