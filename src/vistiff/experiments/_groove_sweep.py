"""Groove under a displaced base part: randomised trials, a constant-stiffness sweep, dominance.

Each trial plays the learned motion from above the entrance, displaces the base
part by a random 0.5-1.5 cm in a random horizontal direction while the bolt
slides in the groove, and plays on through the hold at the fixation point. The
same trials run for the learned stiffness profile and for every constant
stiffness of the sweep.
"""

from __future__ import annotations

from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np

import vistiff
from vistiff.frames import TOOL_DOWN
from vistiff.skills import PeriodicDMP, PeriodicSkillPlayer
from vistiff.tasks.expert import move_to

START_PHASE = 0.25 * 2 * np.pi  # descending towards the entrance, above the walls
DISPLACE_PHASE = 0.45 * 2 * np.pi  # halfway along the groove
END_PHASE = 0.66 * 2 * np.pi  # after the hold there
DISPLACEMENT_RANGE = (0.005, 0.015)  # m
RAMP = 0.3  # s over which the base moves
FORCE_WINDOW = 0.05  # s: the sustained force is the force averaged over this window


@dataclass(frozen=True)
class Trial:
    """One disturbance: the base part's horizontal shift (3,), m."""

    displacement: np.ndarray


def draw_trials(n: int, rng: np.random.Generator) -> list[Trial]:
    """``n`` displacements, size uniform in ``DISPLACEMENT_RANGE``, direction uniform."""
    size = rng.uniform(*DISPLACEMENT_RANGE, n)
    angle = rng.uniform(0.0, 2 * np.pi, n)
    return [Trial(np.array([s * np.cos(a), s * np.sin(a), 0.0])) for s, a in zip(size, angle,
                                                                                  strict=True)]


def start_state(dmp: PeriodicDMP) -> tuple[np.ndarray, np.ndarray]:
    """The DMP's state (value, velocity per rad) at ``START_PHASE`` of its learned cycle."""
    dmp.reset()
    omega = dmp.omega
    dmp.step((START_PHASE - dmp.phase) / omega, omega)
    return dmp.a.copy(), dmp.b.copy()


def run_trial(dmp: PeriodicDMP, state, seed: int, trial: Trial, stiffness, k_range,
              period: float, film=None) -> dict:
    """Play one displaced-base trial; its outcome.

    ``stiffness`` is None (the learned profile) or ``phase -> (3,)`` N/m; ``film``,
    if given, is ``task -> context manager`` that films the trial.

    Returns
    -------
    dict
        ``success`` (bolt in the groove and within the task's tolerance of the
        displaced fixation point after the displacement), ``fixation_error``
        (closest horizontal approach to that point, m), ``peak_force`` (N, the
        largest force at the F/T sensor averaged over ``FORCE_WINDOW``, from the
        displacement on: the sustained force, as in paper eq. 19),
        ``peak_force_impact`` (N, the largest 1 kHz sample: it includes the impact
        when the moving wall meets the bolt across the clearance), ``lead`` (how
        far the target went along the groove past where the bolt ended, m) and
        ``jammed`` (missed the fixation point with a lead above the task's
        tolerance: stuck, not merely short of a fixation point that moved away).
    """
    task = vistiff.make("groove", seed=seed)
    player = PeriodicSkillPlayer(dmp, TOOL_DOWN, k_range, stiffness=stiffness)
    dmp.reset(state[0], state[1], START_PHASE)
    # The approach from home is stiff for every profile: the comparison starts above
    # the groove, at rest on the path.
    move_to(task, state[0][:3], TOOL_DOWN, np.array([2000.0] * 3 + [200.0] * 3), seconds=1.5)
    dt, omega = task.timestep, 2 * np.pi / period
    log = {"tip": [], "cmd": [], "dist": [], "ok": [], "force": []}
    with nullcontext() if film is None else film(task):
        _play(task, player, trial, dt, omega, log)
    return _outcome(log, task)


def _play(task, player: PeriodicSkillPlayer, trial: Trial, dt: float, omega: float,
          log: dict) -> None:
    """Play to ``END_PHASE``, displacing the base at ``DISPLACE_PHASE``; log every 10 ms."""
    displaced = False
    while player.phase < END_PHASE:
        cmd = player.step(dt, omega)
        task.controller.command(cmd)
        task.step(1)
        if not displaced and player.phase >= DISPLACE_PHASE:
            task.reset_metrics()
            task.perturb("base", displacement=trial.displacement, duration=RAMP)
            displaced = True
        if displaced:
            log["force"].append(np.linalg.norm(task.robot.wrench()[:3]))
        if displaced and int(round(task.time / dt)) % 10 == 0:
            tip = task.data.site_xpos[task.robot.tcp_id]
            log["tip"].append(tip[0])  # along the groove (world x), m
            log["cmd"].append(cmd.position[0])
            log["dist"].append(np.linalg.norm((tip - task.fixation_point())[:2]))
            log["ok"].append(task.success())


def _outcome(log: dict, task) -> dict:
    """Trial metrics from the post-displacement log (world x along the groove, m)."""
    tip, cmd = np.asarray(log["tip"]), np.asarray(log["cmd"])
    success = bool(np.any(log["ok"]))
    # How far the target went on past where the bolt ended (eq. 19's failure: the
    # robot's force no longer overcomes the friction and the bolt stays behind).
    lead = float(cmd.max() - tip[-1])
    n = max(1, int(round(FORCE_WINDOW / task.timestep)))
    sustained = np.convolve(log["force"], np.full(n, 1.0 / n), mode="valid")
    return {"success": success,
            "fixation_error": float(np.min(log["dist"])),
            "peak_force": float(sustained.max()),
            "peak_force_impact": float(task.metrics()["peak_force"]),
            "jammed": bool(not success and lead > task.tolerance),
            "lead": lead}


def summarise(stiffness, outcomes: list[dict]) -> dict:
    """One sweep entry: success rate, error and force with their spread over the trials."""
    def stats(key):
        v = np.array([o[key] for o in outcomes], dtype=float)
        v = v[np.isfinite(v)]
        if v.size == 0:
            return float("nan"), float("nan")
        return float(v.mean()), float(v.std())

    err, err_sd = stats("fixation_error")
    force, force_sd = stats("peak_force")
    impact, impact_sd = stats("peak_force_impact")
    return {"stiffness": stiffness,
            "success": float(np.mean([o["success"] for o in outcomes])),
            "fixation_error": err, "fixation_error_std": err_sd,
            "peak_force": force, "peak_force_std": force_sd,
            "peak_force_max": float(max(o["peak_force"] for o in outcomes)),
            "peak_force_impact": impact, "peak_force_impact_std": impact_sd,
            "jammed": float(np.mean([o["jammed"] for o in outcomes])),
            "trials": len(outcomes)}
