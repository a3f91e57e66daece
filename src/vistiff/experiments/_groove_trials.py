"""Groove trials: the paper's three reasons for its stiffness profile, each scored on every trial.

Peternel et al. (§3.1) give three reasons for the designed strategy, one per
segment of the cycle. A trial plays the learned motion from phase 0 (the waiting
point in the air) with one stiffness profile, three times, with one disturbance
each:

* **air** — a push on the arm (:data:`PUSH_FORCE` N for :data:`PUSH_TIME` s, at a
  random phase of the air segment, in a random horizontal direction): the largest
  horizontal tracking deviation until the descent is under way, and whether the
  bolt still arrives at the insertion point within the groove's clearance;
* **insert** — the base part shifted before the trial by up to
  :data:`INSERT_OFFSET` m in a random direction (unknown to the skill): the impact
  peak force (from contact onset to +:data:`IMPACT_WINDOW` s, 1 kHz) and whether
  the bolt goes down into the groove;
* **slide** — the base displaced by 0.5-1.5 cm in a random direction while the
  bolt slides: the sustained force (:data:`FORCE_WINDOW` s mean), jamming (eq. 19)
  and reaching the fixation point.

Every profile runs the same trials; the motion is the learned one in every row,
only the stiffness differs. The axes (:data:`AXES`) are fixed here, before any run.
"""

from __future__ import annotations

from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np

import vistiff
from vistiff.experiments._parallel import run_jobs
from vistiff.experiments.verdicts import Axis
from vistiff.frames import TOOL_DOWN
from vistiff.skills import PeriodicDMP, PeriodicSkillPlayer
from vistiff.tasks.expert import move_to
from vistiff.tasks.groove import FLOOR_TOP, LENGTH, WALL_TOP

CYCLE = 2 * np.pi
# Segment boundaries of the demonstrated cycle (fractions of the cycle; see
# vistiff.teach.groove_strategy): air until 0.12, descent into the entrance until 0.28,
# sliding to the fixation point until 0.50, a hold until 0.55, then back and out.
AIR_END, INSERT_END, SLIDE_END, HOLD_END = 0.12, 0.28, 0.50, 0.55
PUSH_PHASE = (0.01, 0.06)  # cycles: when the push starts (it ends inside the air segment)
PUSH_FORCE, PUSH_TIME = 10.0, 0.3  # N, s
DEVIATION_END = 0.20  # cycles: the deviation is measured from the push until here
ARRIVAL = 0.002  # m above the walls' top: where the bolt's arrival is judged
INSERT_OFFSET = (0.0, 0.003)  # m: the base's shift before the insertion trial
IMPACT_ONSET, IMPACT_WINDOW = 1.0, 0.1  # N, s
INSERT_DEPTH = 0.012  # m above the floor: the bolt counts as inserted below this
DISPLACE_PHASE = 0.39  # cycles: halfway along the groove
SLIDE_DISPLACEMENT = (0.005, 0.015)  # m
RAMP = 0.3  # s over which the base moves
FORCE_WINDOW = 0.05  # s: the sustained force is the force averaged over this window
END = {"air": INSERT_END + 0.02, "insert": INSERT_END + 0.08, "slide": HOLD_END + 0.01}

# Margins: a tenth of the 3 mm clearance; half a newton (the F/T noise floor of a Panda is
# about 0.3 N); any rate difference whose interval excludes 0.
AXES = (
    Axis("air_deviation", "mm", "lower",
         "largest horizontal TCP-to-target distance from the push until phase 0.20", 0.3),
    Axis("air_on_target", "rate", "higher",
         "after the push, the bolt reaches the wall top within half the clearance of the "
         "groove's centre line"),
    Axis("insert_impact", "N", "lower",
         "peak 1 kHz contact force from contact onset to +0.1 s, base shifted up to 3 mm",
         0.5),
    Axis("insert_success", "rate", "higher",
         "with the base shifted, the bolt goes down into the groove"),
    Axis("slide_force", "N", "lower",
         "sustained (50 ms) peak force after the base is displaced during sliding", 0.5),
    Axis("slide_jammed", "rate", "lower",
         "stuck: missed the fixation point with the target past the bolt (eq. 19)"),
    Axis("slide_success", "rate", "higher",
         "the bolt reaches the displaced fixation point"),
)


@dataclass(frozen=True)
class Trial:
    """One trial's three disturbances (all m or rad, world frame)."""

    push_phase: float  # cycles
    push_direction: float  # rad about world z
    insert_offset: np.ndarray  # (3,)
    slide_displacement: np.ndarray  # (3,)

    def as_dict(self) -> dict:
        """The trial as ``metrics.json`` stores it."""
        return {"push_phase": self.push_phase, "push_direction": self.push_direction,
                "insert_offset": self.insert_offset.tolist(),
                "slide_displacement": self.slide_displacement.tolist()}


def _horizontal(size: float, angle: float) -> np.ndarray:
    return np.array([size * np.cos(angle), size * np.sin(angle), 0.0])


def draw_trials(n: int, rng: np.random.Generator) -> list[Trial]:
    """``n`` trials: push phase and every direction uniform, sizes uniform in their ranges."""
    return [Trial(float(rng.uniform(*PUSH_PHASE)), float(rng.uniform(0.0, CYCLE)),
                  _horizontal(rng.uniform(*INSERT_OFFSET), rng.uniform(0.0, CYCLE)),
                  _horizontal(rng.uniform(*SLIDE_DISPLACEMENT), rng.uniform(0.0, CYCLE)))
            for _ in range(n)]


@dataclass(frozen=True)
class Motion:
    """The learned motion from phase 0, precomputed at 1 kHz (the same for every profile).

    Attributes
    ----------
    position : (n, 3) array
        Commanded TCP position, m.
    stiffness : (n, 3) array
        The learned stiffness, clipped to the range, N/m.
    phase : (n,) array
        Phase after each step, cycles.
    """

    position: np.ndarray
    stiffness: np.ndarray
    phase: np.ndarray


def learned_motion(dmp: PeriodicDMP, k_range: tuple[float, float], period: float,
                   dt: float = 0.001) -> Motion:
    """Step the learned skill from its phase-0 state to the end of the longest episode."""
    player = PeriodicSkillPlayer(dmp, TOOL_DOWN, k_range)
    player.reset()
    omega, pos, k, phase = CYCLE / period, [], [], []
    while player.phase < max(END.values()) * CYCLE:
        cmd = player.step(dt, omega)
        pos.append(cmd.position.copy())
        k.append(cmd.stiffness[:3].copy())
        phase.append(player.phase / CYCLE)
    return Motion(np.array(pos), np.array(k), np.array(phase))


def profile_stiffness(motion: Motion, law) -> np.ndarray:
    """The (n, 3) stiffness of a profile: learned (``law`` None) or ``law(phase rad)``."""
    if law is None:
        return motion.stiffness
    return np.array([law(p * CYCLE) for p in motion.phase])


def run_all(motion: Motion, profiles: dict[str, np.ndarray], seed: int, draws: list[Trial],
            workers: int = 1, on_done=None) -> dict[str, list[dict]]:
    """Every trial of ``draws`` for every profile (name → (n, 3) stiffness); outcomes by
    profile, in trial order (``workers``: see :func:`vistiff.experiments._parallel.run_jobs`).
    """
    jobs = {(name, i): (motion, k, seed, trial)
            for name, k in profiles.items() for i, trial in enumerate(draws)}
    results = run_jobs(run_trial, jobs, workers, on_done)
    return {name: [results[name, i] for i in range(len(draws))] for name in profiles}


def run_trial(motion: Motion, stiffness: np.ndarray, seed: int, trial: Trial,
              film=None) -> dict:
    """Play the trial's three episodes with the (n, 3) ``stiffness``; the outcome per axis.

    ``film``, if given, is ``task -> context manager`` that films the slide episode.
    """
    return {**_air(motion, stiffness, seed, trial), **_insert(motion, stiffness, seed, trial),
            **_slide(motion, stiffness, seed, trial, film)}


def _start(seed: int, motion: Motion):
    task = vistiff.make("groove", seed=seed)
    # Every profile reaches the waiting point the same way; the trial starts there, at rest.
    move_to(task, motion.position[0], TOOL_DOWN, np.array([2000.0] * 3 + [200.0] * 3),
            seconds=1.5)
    task.step(200)
    task.reset_metrics()
    return task


def _play(task, motion: Motion, stiffness: np.ndarray, end: float, on_step) -> None:
    """Command the motion step by step until phase ``end`` (cycles); ``on_step(task, i)``."""
    ctrl = task.controller
    k = np.empty(6)
    k[3:] = 200.0
    ctrl.set_target(motion.position[0], TOOL_DOWN)
    k[:3] = stiffness[0]
    ctrl.set_stiffness(k)
    for i in range(int(np.searchsorted(motion.phase, end))):
        ctrl.set_target(motion.position[i])
        if not np.array_equal(k[:3], stiffness[i]):  # a constant profile is set once
            k[:3] = stiffness[i]
            ctrl.set_stiffness(k)
        task.step(1)
        on_step(task, i)


def _air(motion: Motion, stiffness: np.ndarray, seed: int, trial: Trial) -> dict:
    task = _start(seed, motion)
    start = int(np.searchsorted(motion.phase, trial.push_phase))
    stop = int(np.searchsorted(motion.phase, DEVIATION_END))
    push = PUSH_FORCE * np.array([np.cos(trial.push_direction),
                                  np.sin(trial.push_direction), 0.0])
    base = task.base_pos()
    half = task.clearance / 2
    state = {"dev": 0.0, "lateral": np.inf}

    def on_step(t, i: int) -> None:
        if i == start:
            t.perturb("tool", force=push, duration=PUSH_TIME)
        tip = t.data.site_xpos[t.robot.tcp_id]
        if start <= i < stop:
            state["dev"] = max(state["dev"], float(np.linalg.norm((tip - motion.position[i])[:2])))
        # Where the bolt arrives at the walls' height: over the groove, or on a wall.
        if not np.isfinite(state["lateral"]) and tip[2] < WALL_TOP + ARRIVAL:
            inside = 0.0 <= tip[0] - base[0] <= LENGTH
            state["lateral"] = abs(tip[1] - base[1]) if inside else 1.0

    _play(task, motion, stiffness, END["air"], on_step)
    return {"air_deviation": 1000.0 * state["dev"],
            "air_on_target": float(state["lateral"] <= half)}


def _insert(motion: Motion, stiffness: np.ndarray, seed: int, trial: Trial) -> dict:
    task = _start(seed, motion)
    task.perturb("base", displacement=trial.insert_offset, duration=0.0)
    begin = int(np.searchsorted(motion.phase, AIR_END))
    n = int(round(IMPACT_WINDOW / task.timestep))
    state = {"onset": None, "peak": 0.0, "inserted": False, "speed": 0.0}

    def on_step(t, i: int) -> None:
        if i < begin:
            return
        f = float(np.linalg.norm(t.robot.wrench()[:3]))
        if state["onset"] is None and f > IMPACT_ONSET:
            state["onset"] = i
            state["speed"] = float(np.linalg.norm(t.robot.tcp_twist()[:3]))
        if state["onset"] is not None and i <= state["onset"] + n:
            state["peak"] = max(state["peak"], f)
        tip = t.data.site_xpos[t.robot.tcp_id]
        if t.in_groove() and tip[2] < FLOOR_TOP + INSERT_DEPTH:
            state["inserted"] = True

    _play(task, motion, stiffness, END["insert"], on_step)
    # The TCP's speed at contact onset: not an axis, the diagnostic of the impact.
    return {"insert_impact": state["peak"], "insert_success": float(state["inserted"]),
            "insert_contact_speed": state["speed"]}


def _slide(motion: Motion, stiffness: np.ndarray, seed: int, trial: Trial, film) -> dict:
    task = _start(seed, motion)
    at = int(np.searchsorted(motion.phase, DISPLACE_PHASE))
    log = {"force": [], "tip": [], "cmd": [], "ok": False}

    def on_step(t, i: int) -> None:
        if i == at:
            t.perturb("base", displacement=trial.slide_displacement, duration=RAMP)
        if i >= at:
            log["force"].append(float(np.linalg.norm(t.robot.wrench()[:3])))
            log["tip"].append(float(t.data.site_xpos[t.robot.tcp_id][0]))
            log["cmd"].append(float(motion.position[i][0]))
            log["ok"] = log["ok"] or t.success()

    with nullcontext() if film is None else film(task):
        _play(task, motion, stiffness, END["slide"], on_step)
    n = max(1, int(round(FORCE_WINDOW / task.timestep)))
    sustained = np.convolve(log["force"], np.full(n, 1.0 / n), mode="valid")
    # How far the target went on past where the bolt ended (eq. 19's failure: the robot's
    # force no longer overcomes the friction and the bolt stays behind).
    lead = max(log["cmd"]) - log["tip"][-1]
    return {"slide_force": float(sustained.max()),
            "slide_jammed": float(not log["ok"] and lead > task.tolerance),
            "slide_success": float(log["ok"]), "slide_lead": float(lead)}
