"""Screw under a misaligned slot: randomised trials scored on every stage, a seating ablation.

A *misalignment* turns the screw's cross slot by δ (uniform in ±:data:`MISALIGN`)
from where it was when the skill was taught, so the learned yaw lands the blade
off the slot; the same misalignments serve every profile (the learned rotational
stiffness, the paper's 0/50/0 schedule and every constant of the sweep).

The skill plays the learned ratchet cycle with the paper's phase control: at the
end of the press its phase stops (Ω = 0) until the robot senses the blade seated
(its TCP more than :data:`SEAT_DROP` below where the axial force first rose, from
its own F/T sensor and kinematics) or :data:`SEAT_TIMEOUT` s have passed, as the
teacher waited. Each trial scores (:data:`AXES`, fixed before any run) the first
seating (seated before the turn, time to seat, axial force and torque on the head
while seating), the depth reached (success: the target depth) and the force while
withdrawing. The seating ablation isolates the seating stage: a scripted approach
lands the blade δ off the slot and presses until seated or :data:`SEAT_TIMEOUT` s at
a given rotational stiffness, then turns a quarter stiffly.
"""

from __future__ import annotations

from contextlib import nullcontext

import numpy as np

import vistiff
from vistiff._quat import down_yaw
from vistiff.command import Command
from vistiff.experiments._parallel import run_jobs
from vistiff.experiments.verdicts import Axis
from vistiff.skills import PeriodicDMP
from vistiff.tasks.expert import min_jerk, move_to
from vistiff.tasks.screw import SLOT_DEPTH, ScrewExpert, nearest_arm
from vistiff.teach.instructed import SEAT_TIMEOUT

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
DROVE = np.deg2rad(60.0)  # a seating trial succeeds when the screw turned at least this, rad
# The cycle's segments (fractions of PERIOD): near, press (seat), turn, withdraw, turn back.
SEAT_END, TURN_END, WITHDRAW_END = 0.28, 0.62, 0.74
# The phase stops 12 ms (at 2.5 s a cycle) before the press ends, where the press's
# min-jerk is within 0.1 mm of its end: while it waits, the skill plays what it plays
# while pressing, not what it plays once turning.
GATE = SEAT_END - 0.005
SEAT_DROP = 0.003  # m below the TCP height at contact onset: the robot senses it is seated
SEAT_ONSET = 2.0  # N of axial force: the blade touches the head
PAPER = (0.0, 50.0, 0.0, 50.0)  # the paper's k_rz while seating, turning, withdrawing, back

# Margins: 0.1 s; 0.5 N; 5 mNm (a few % of the 0.3 Nm driving torque); 0.1 mm.
AXES = (
    Axis("seat_seated", "rate", "higher",
         "the blade is down in the slot when the first turn starts"),
    Axis("seat_time", "s", "lower",
         f"first contact to seated in the first cycle ({SEAT_TIMEOUT:.0f} s if never)", 0.1),
    Axis("seat_force", "N", "lower", "mean axial force on the head while seating", 0.5),
    Axis("seat_torque", "Nm", "lower",
         "peak torque about the tool axis at the F/T sensor while seating", 0.005),
    Axis("depth", "mm", "higher", "depth the screw reached", 0.1),
    Axis("success", "rate", "higher", "the screw reached its target depth"),
    Axis("withdraw_force", "N", "lower", "peak force at the F/T sensor while withdrawing",
         0.5),
)


def paper_schedule(fraction: float) -> float:
    """The paper's rotational stiffness at ``fraction`` (0-1) of the cycle, Nm/rad."""
    return PAPER[int(np.searchsorted((SEAT_END, TURN_END, WITHDRAW_END), fraction,
                                     side="right"))]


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


class _SeatGate:
    """The phase control at the end of the press, and the scores of the first seating.

    Per cycle: the TCP height when the axial force first exceeds :data:`SEAT_ONSET`; once
    the phase reaches :data:`GATE`, it holds until the TCP is :data:`SEAT_DROP` below
    that height (what the robot senses) or :data:`SEAT_TIMEOUT` s have passed.
    """

    def __init__(self, task) -> None:
        self.task, self.cycle = task, -1
        self.onset_z = self.onset_t = self.gate_t = None
        self.released = False
        self.first: dict = {"seated": False, "seated_at": None, "onset_t": None,
                            "force": [], "torque": []}
        self.withdraw: list[float] = []

    def hold(self, frac: float, cycle: int) -> bool:
        """Whether the phase stops now (``frac``: fraction of the cycle, 0-1)."""
        t = self.task
        if cycle != self.cycle:
            self.cycle, self.onset_z, self.onset_t = cycle, None, None
            self.gate_t, self.released = None, False
        w = t.robot.wrench()
        z = float(t.data.site_xpos[t.robot.tcp_id][2])
        seating = frac < GATE or not self.released
        if seating and self.onset_z is None and w[2] > SEAT_ONSET:
            self.onset_z, self.onset_t = z, t.time
        if seating and cycle == 0 and self.onset_z is not None:
            f = self.first
            f["onset_t"] = self.onset_t
            f["force"].append(float(w[2]))
            f["torque"].append(float(abs(w[5])))
            if f["seated_at"] is None and t.seated():
                f["seated_at"] = t.time
        if TURN_END <= frac < WITHDRAW_END:
            self.withdraw.append(float(np.linalg.norm(w[:3])))
        if frac < GATE or self.released:
            return False
        if self.gate_t is None:
            self.gate_t = t.time
        sensed = self.onset_z is not None and z < self.onset_z - SEAT_DROP
        if sensed or t.time - self.gate_t >= SEAT_TIMEOUT:
            self.released = True
            if cycle == 0:
                self.first["seated"] = bool(t.seated())
            return False
        return True

    def scores(self) -> dict:
        """The first seating's and the withdrawals' scores (see :data:`AXES`)."""
        f = self.first
        seat_time = (SEAT_TIMEOUT if f["seated_at"] is None or f["onset_t"] is None
                     else min(f["seated_at"] - f["onset_t"], SEAT_TIMEOUT))
        return {"seat_seated": float(f["seated"]), "seat_time": float(seat_time),
                "seat_force": float(np.mean(f["force"])) if f["force"] else 0.0,
                "seat_torque": float(np.max(f["torque"])) if f["torque"] else 0.0,
                "withdraw_force": float(np.max(self.withdraw)) if self.withdraw else 0.0}


def drive(task, dmp: PeriodicDMP, period: float, max_cycles: int, law=None,
          film=None, log: dict | None = None) -> dict:
    """Drive ``task`` with the learned motion for at most ``max_cycles`` cycles of ``period``
    s (plus the seat waits), stopping at success; its metrics restart after the approach.

    ``law`` None plays the learned rotational stiffness (clipped to :data:`K_ROT`); a
    float (Nm/rad) holds it constant; a callable maps the cycle's fraction (0-1) to it.
    ``film`` is ``task -> context manager`` or None; ``log`` (lists by name) receives
    10 ms samples. The task restarts from its seed first.

    Returns
    -------
    dict
        The first seating's scores (``seat_seated``, ``seat_time`` s, ``seat_force`` N,
        ``seat_torque`` Nm) and ``withdraw_force`` (N).
    """
    task.reset(seed=task.seed)
    start = dmp.reset()
    move_to(task, start[:3], down_yaw(start[3]), _stiffness(K_ROT[1]))
    task.reset_metrics()
    dt, omega = task.timestep, dmp.omega
    k = _stiffness(0.0)
    gate = _SeatGate(task)
    steps = int(max_cycles * period / dt)
    with nullcontext() if film is None else film(task):
        i = 0
        while i < steps:
            frac = (dmp.phase % (2 * np.pi)) / (2 * np.pi)
            hold = gate.hold(frac, int(dmp.phase // (2 * np.pi)))
            v = dmp.step(dt, 0.0 if hold else omega)
            k[5] = (np.clip(v[4], *K_ROT) if law is None else
                    law(frac) if callable(law) else law)
            task.controller.command(Command(position=v[:3], orientation=down_yaw(v[3]),
                                            stiffness=k))
            task.step(1)
            if log is not None and round(task.time / dt) % 10 == 0:
                _sample(task, v, k[5], log)
            if task.success():
                break
            i += 0 if hold else 1
    return gate.scores()


def _sample(task, v: np.ndarray, k_rz: float, log: dict) -> None:
    pos, quat = task.robot.tcp_pose()
    w, x, y, z = quat
    for name, value in (("time", task.time), ("cmd_z", v[2]), ("z", pos[2]),
                        ("force_z", task.robot.wrench()[2]), ("cmd_yaw", v[3]),
                        ("yaw", np.arctan2(2 * (x * y + w * z), 1 - 2 * (y * y + z * z))),
                        ("k_rz", k_rz), ("depth", task.depth)):
        log.setdefault(name, []).append(float(value))


def run_trial(seed: int, head_yaw: float, delta: float, dmp: PeriodicDMP, cycles: int,
              law) -> dict:
    """One misaligned trial of one profile; its score on every axis and the misalignment."""
    task = misaligned_scene(seed, head_yaw, delta)
    scores = drive(task, dmp, PERIOD, cycles, law=law)
    return {**scores, "misalignment": float(delta), "depth": 1000.0 * task.depth,
            "success": float(task.success()),
            "peak_force": float(task.metrics()["peak_force"])}


def run_all(seed: int, head_yaw: float, deltas, dmp: PeriodicDMP, cycles: int,
            laws: dict, workers: int = 1, on_done=None) -> dict[str, list[dict]]:
    """Every misalignment for every profile (name → law); outcomes by profile, in trial
    order (``workers``: see :func:`vistiff.experiments._parallel.run_jobs`)."""
    jobs = {(name, i): (seed, head_yaw, float(d), dmp, cycles, law)
            for name, law in laws.items() for i, d in enumerate(deltas)}
    results = run_jobs(run_trial, jobs, workers, on_done)
    return {name: [results[name, i] for i in range(len(deltas))] for name in laws}


def seating_trial(task, k_seat: float, delta: float) -> dict:
    """Land the blade ``delta`` rad off the slot of ``task`` (restarted from its seed), press
    at rotational stiffness ``k_seat`` (Nm/rad) until seated or for :data:`SEAT_TIMEOUT` s,
    then turn :data:`STROKE` in :data:`TURN_TIME` s at 50 Nm/rad from where the tool is.

    Returns
    -------
    dict
        ``seed``, ``misalignment`` (rad), ``seated`` (blade below the chamfers before
        the turn), ``seat_time`` (s pressed), ``turned`` (screw rotation during the
        turn, rad), ``depth`` (m) and ``success`` (turned ≥ :data:`DROVE`).
    """
    task.reset(seed=task.seed)
    top = task.head_top()
    yaw = nearest_arm(task.slot_yaw(), 0.0) + delta
    move_to(task, top + [0.0, 0.0, 0.02], down_yaw(yaw), _stiffness(K_ROT[1]), seconds=1.5)
    move_to(task, top + [0.0, 0.0, 0.002], down_yaw(yaw), _stiffness(k_seat), seconds=0.4)
    press = top - [0.0, 0.0, PRESS]
    # Press until seated, as the teacher waits, or for at most SEAT_TIMEOUT s.
    cmd = Command(position=press, orientation=down_yaw(yaw), stiffness=_stiffness(k_seat))
    seat_time = 0.0
    while seat_time < SEAT_TIMEOUT and not task.seated():
        task.controller.command(cmd)
        task.step(10)
        seat_time += 10 * task.timestep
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
            "seat_time": float(seat_time), "turned": float(turned), "depth": task.depth,
            "success": bool(turned >= DROVE)}


def seating_entry(k_seat: float, records: list[dict]) -> dict:
    """One ablation row from its per-seed ``records``."""
    depth = np.array([r["depth"] for r in records])
    return {"stiffness": float(k_seat),
            "success_rate": float(np.mean([r["success"] for r in records])),
            "seated_rate": float(np.mean([r["seated"] for r in records])),
            "seat_time": float(np.mean([r["seat_time"] for r in records])),
            "depth": float(depth.mean()), "depth_std": float(depth.std()),
            "seeds": len(records), "records": records}
