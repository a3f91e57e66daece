"""Cut trials: every benefit the sEMG paper names for its profile, scored on every trial bar.

Xia et al. give the reasons for their stiffness modulation (§3-4): the profile
"completes the cutting and avoids generating cutting forces that are too great",
ends with a low contact force in "terminal positioning" (660 N/m, −2 N), and keeps
"the same flexibility in the free motion stage" as the compliant constant, where a
rigid setting risks "excessive contact forces" in "unexpected collisions". A trial
is one seed of ``cut``, its own bar (thickness, threshold, viscosity, position) on
a solid board, and every profile plays the learned motion on it twice:

* **cut** — the bar alone: whether it is cut through and the depth left uncut; the
  peak force while cutting (until the bar is severed); the plunge, the peak force
  from severing to +:data:`PLUNGE_WINDOW` s, as the blade lands on the board (0 if
  the bar was never severed); the terminal contact force, averaged over the last
  :data:`TERMINAL_WINDOW` s;
* **obstacle** — a rigid box (:meth:`vistiff.tasks.cut.Cut.place_obstacle`) in the
  free-motion path, centred on the learned target at a random time in
  :data:`OBSTACLE_TIME`: the peak contact force on it from the first touch to
  +:data:`OBSTACLE_WINDOW` s.

The learned dual-stage skill lives in the frame of the bar's cut point on the board
(:func:`origin`), so one skill plays on every bar; a constant profile plays the same
learned motion with the stiffness replaced. Commands are issued at 100 Hz (the
impedance controller runs at 1 kHz and filters target and stiffness); forces are
read at 1 kHz. The axes (:data:`AXES`) are fixed here, before any run.
"""

from __future__ import annotations

from contextlib import nullcontext

import numpy as np

import vistiff
from vistiff._checks import finite_scalar
from vistiff.command import Command
from vistiff.experiments._parallel import run_jobs
from vistiff.experiments.verdicts import Axis
from vistiff.skills import DualStageSkill
from vistiff.tasks.cut import BOARD_TOP

K_ROT = 30.0  # constant rotational stiffness, Nm/rad (paper)
DURATION = 8.0  # s
EVERY = 10  # physics steps per Command (100 Hz)
PLUNGE_WINDOW = 0.1  # s after severing
TERMINAL_WINDOW = 0.5  # s at the end of the trial
OBSTACLE_TIME = (0.6, 1.4)  # s: when the learned target passes the obstacle's centre
# s: a person watching reacts in 0.2 s (HUMAN.reaction_delay) and needs about 0.1 s more
# to stop the robot; the force until then is what the robot's stiffness alone decides.
OBSTACLE_WINDOW = 0.3
OBSTACLE_ONSET = 1.0  # N: the first touch
OBSTACLE_END = 2.5  # s: the obstacle episode ends here (free motion lasts about 3.5 s)

# Margins: half a newton (the F/T noise floor of a Panda is about 0.3 N); half a
# millimetre of depth (the severing tolerance); any rate difference whose interval
# excludes 0.
AXES = (
    Axis("obstacle_force", "N", "lower",
         "peak contact force on a rigid box in the free-motion path, first touch to +0.3 s",
         0.5),
    Axis("cut_success", "rate", "higher", "the bar is cut through (the material's depth)"),
    Axis("remaining_depth", "mm", "lower", "depth of the bar left uncut at the end", 0.5),
    Axis("cut_force", "N", "lower",
         "peak 1 kHz force at the F/T sensor while cutting (until the bar is severed)", 0.5),
    Axis("plunge_force", "N", "lower",
         "peak 1 kHz force from severing to +0.1 s, the blade landing on the board "
         "(0 if never severed)", 0.5),
    Axis("terminal_force", "N", "lower",
         "mean force at the F/T sensor over the last 0.5 s (terminal positioning)", 0.5),
)


def origin(task) -> np.ndarray:
    """The frame of the skill (3,): the cut point on the board's surface, m."""
    return np.array([*task.cut_xy, BOARD_TOP])


def draw_obstacles(n: int, rng: np.random.Generator) -> list[float]:
    """``n`` obstacle times (s), uniform in :data:`OBSTACLE_TIME`."""
    return [float(t) for t in rng.uniform(*OBSTACLE_TIME, size=n)]


def run_all(skill: DualStageSkill, profiles: dict[str, float | None], seeds: list[int],
            obstacles: list[float], workers: int = 1, on_done=None) -> dict[str, list[dict]]:
    """Every trial bar for every profile (name → constant N/m, None for the learned one);
    outcomes by profile, in trial order (``workers``: see
    :func:`vistiff.experiments._parallel.run_jobs`)."""
    jobs = {(name, j): (skill, s, k, obstacles[j])
            for name, k in profiles.items() for j, s in enumerate(seeds)}
    results = run_jobs(run_trial, jobs, workers, on_done)
    return {name: [results[name, j] for j in range(len(seeds))] for name in profiles}


def run_trial(skill: DualStageSkill, seed: int, k_const: float | None, obstacle_time: float,
              film=None) -> dict:
    """Play the skill on the bar of ``seed`` (cut episode) and into the obstacle (obstacle
    episode); ``k_const`` (N/m) replaces its stiffness (None: the learned one). ``film``
    is None or ``task -> context manager`` (films the cut episode).

    Returns
    -------
    dict
        Every axis of :data:`AXES`; ``seed``, the bar's ``thickness`` (m), ``toughness``
        (J/m²), ``threshold`` (N) and ``viscosity`` (N s/m); ``severed_at`` (s, NaN if
        not); ``severing_stiffness``, ``max_stiffness``, ``final_stiffness`` (N/m);
        ``obstacle_time`` (s); ``obstacle_speed`` (m/s, the TCP at the first touch); and
        ``log`` (100 Hz ``time``, ``z`` of the edge, ``force``, ``error``, ``k`` of the
        cut episode).
    """
    if k_const is not None:
        k_const = finite_scalar("k_const", k_const, 0.0, np.inf, low_open=True)
    return {**_cut(skill, seed, k_const, film), **_obstacle(skill, seed, k_const, obstacle_time),
            "obstacle_time": obstacle_time}


def _play(task, skill: DualStageSkill, k_const: float | None, seconds: float, on_step) -> None:
    """The skill's Command every 10 ms for ``seconds``; ``on_step(task, cmd)`` every 1 ms."""
    o = origin(task)
    skill.reset()
    dt, tcp = task.timestep, task.robot.tcp_id
    for i in range(int(round(seconds / dt))):
        if i % EVERY == 0:
            pos = task.data.site_xpos[tcp].copy()
            cmd = skill.command(i * dt, pos - o, task.robot.wrench()[:3])
            k = cmd.stiffness if k_const is None else np.array([k_const] * 3 + [K_ROT] * 3)
            cmd = Command(position=cmd.position + o, orientation=cmd.orientation, stiffness=k)
            task.controller.command(cmd)
        task.step(1)
        on_step(task, cmd)


def _cut(skill: DualStageSkill, seed: int, k_const: float | None, film) -> dict:
    task = vistiff.make("cut", seed=seed)
    n_plunge = int(round(PLUNGE_WINDOW / task.timestep))
    n_end = int(round(TERMINAL_WINDOW / task.timestep))
    forces: list[float] = []
    log = {k: [] for k in ("time", "z", "force", "error", "k")}
    tcp = task.robot.tcp_id

    def on_step(t, cmd: Command) -> None:
        forces.append(float(np.linalg.norm(t.robot.wrench()[:3])))
        if len(forces) % EVERY == 0:
            log["time"].append(t.time)
            log["z"].append(float(t.data.site_xpos[tcp][2]))
            log["force"].append(forces[-1])
            log["error"].append(float(np.linalg.norm(cmd.position - t.data.site_xpos[tcp])))
            log["k"].append(float(cmd.stiffness[2]))

    with nullcontext() if film is None else film(task):
        _play(task, skill, k_const, DURATION, on_step)
    f = np.asarray(forces)
    # Step i ends at time (i + 1)·dt; severing is found at a logic tick (every 10 ms).
    cut_steps = len(f) if np.isnan(task.severed_at) else int(round(task.severed_at /
                                                                   task.timestep))
    plunge = f[cut_steps:cut_steps + n_plunge]
    log = {k: np.asarray(v) for k, v in log.items()}
    # Not an axis: the diagnostic of the plunge (the force the stiffness held in the lag).
    k_sever = (float(np.interp(task.severed_at, log["time"], log["k"]))
               if np.isfinite(task.severed_at) else float("nan"))
    return {"seed": int(task.seed), "thickness": task.thickness, "toughness": task.toughness,
            "threshold": task.threshold, "viscosity": task.viscosity,
            "cut_success": float(task.success()),
            "remaining_depth": 1000.0 * max(task.thickness - task.depth, 0.0),
            "cut_force": float(f[:cut_steps].max()),
            "plunge_force": float(plunge.max()) if plunge.size else 0.0,
            "terminal_force": float(f[-n_end:].mean()), "severed_at": float(task.severed_at),
            "severing_stiffness": k_sever,
            "max_stiffness": float(log["k"].max()), "final_stiffness": float(log["k"][-1]),
            "log": log}


def _obstacle(skill: DualStageSkill, seed: int, k_const: float | None, when: float) -> dict:
    task = vistiff.make("cut", seed=seed)
    s = min(when / skill.duration, 1.0)
    centre = skill.motion.predict(np.array([[s]]))[0][0] + origin(task)
    task.place_obstacle(centre)
    n = int(round(OBSTACLE_WINDOW / task.timestep))
    force: list[float] = []
    speed: list[float] = []

    def on_step(t, cmd: Command) -> None:
        force.append(t.obstacle_force())
        speed.append(float(np.linalg.norm(t.robot.tcp_twist()[:3])))

    _play(task, skill, k_const, OBSTACLE_END, on_step)
    f = np.asarray(force)
    touched = np.flatnonzero(f > OBSTACLE_ONSET)
    peak = float(f[touched[0]:touched[0] + n].max()) if touched.size else 0.0
    # Not an axis: the diagnostic of the impact (the speed the arm brings into the box).
    at_touch = speed[touched[0] - 1] if touched.size else float("nan")
    return {"obstacle_force": peak, "obstacle_touched": bool(touched.size),
            "obstacle_speed": at_touch, "obstacle_centre": centre.tolist()}
