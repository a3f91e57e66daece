"""Experiment ``force``: how well a teacher holds a force through the robot's impedance
(teleoperation paper §2.3, Fig. 3).

A :class:`~vistiff.teach.ForceSeekingTeacher` presses the rigid plate of
``press`` through the robot at a fixed commanded stiffness K of 100, 300 or
1000 N/m, aiming at 10, 15 or 20 N; it feels the robot force through the device
(K_FB) and corrects its hand slowly, as a person does. Its physiological tremor
(8-12 Hz) and signal-dependent motor noise are the reactive teacher's model
(:data:`~vistiff.teach.human_model.HUMAN`), drawn independently for every trial
of every cell. With the TCP stopped by the plate the robot force is
K·(x_d − x_a): if the hand's fluctuation were the same at every K, the force
error would grow in proportion to K (a log-log slope of 1). The experiment
measures the slope, with its spread over trials, rather than assuming it, both for
the whole error and for its fluctuation above 0.5 Hz (the teacher's force-seeking
correction is slow at low stiffness, so the whole error also holds its drift).
"""

from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path

import numpy as np
from rich.progress import Progress
from scipy import signal

import vistiff
from vistiff.experiments import _output
from vistiff.experiments._films import Films
from vistiff.experiments._force_report import figure, report, trend
from vistiff.teach import ForceSeekingTeacher, StiffnessInterface, TeleopLoop, TutorPhase

STIFFNESS = (100.0, 300.0, 1000.0)
FORCES = (10.0, 15.0, 20.0)
QUICK_FORCES = (15.0,)
TRIALS, QUICK_TRIALS = 6, 5
#                  approach, press, settle, hold (s)
TIMING = {False: (1.5, 2.0, 1.0, 6.0), True: (1.0, 1.0, 0.5, 1.5)}
FLUCTUATION_HZ = 0.5  # high-pass corner separating fluctuation from drift, Hz


def hold_trial(k: float, f: float, rng: np.random.Generator, quick: bool = False,
               seed: int = 0, film=None) -> dict[str, np.ndarray]:
    """One hold of ``f`` N on the plate at ``k`` N/m by a teacher drawing from ``rng``.

    Returns
    -------
    dict
        Sampled every 10 ms: ``time`` (n,) s, ``force`` (n,) N (normal force at the F/T
        sensor), ``target`` (n, 3) m (the teacher's commanded TCP position), ``pose_error``
        (n, 3) m (x_a − x_d, against the controller's filtered target) and ``hold`` (n,)
        bool, the samples of the scored hold (the last ``hold`` s).
    """
    approach, press, settle, hold = TIMING[quick]
    task = vistiff.make("press", seed=seed, force=f)
    plate = task.data.mocap_pos[0].copy()
    iface = StiffnessInterface(k_min=(k, k, k, 0, 0, 0), k_max=(k, k, k, 0, 0, 0),
                               offset=(0, 0, 0, 200.0, 200.0, 200.0))
    # The last phase outlasts the run however the teacher's tempo stretches it.
    path = [TutorPhase(plate + [0.0, 0.0, 0.03], approach, k),
            TutorPhase(plate - [0.0, 0.0, f / k], press, k),
            TutorPhase(plate - [0.0, 0.0, f / k], 2 * (settle + hold), k)]
    teacher = ForceSeekingTeacher(path, iface, rng, goal_force=f)
    log: dict[str, list] = {"time": [], "force": [], "target": [], "pose_error": []}

    def on_tick(t) -> None:
        if int(round(t.time / t.timestep)) % 10 == 0:
            log["time"].append(t.time)
            log["force"].append(t.robot.wrench()[2])
            log["target"].append(t.controller.target[0])
            log["pose_error"].append(t.controller.pose_error[:3])

    with film(task) if film is not None else nullcontext():
        TeleopLoop(task, teacher, iface).run(approach + press + settle + hold, on_tick=on_tick)
    out = {key: np.asarray(v) for key, v in log.items()}
    out["hold"] = out["time"] > out["time"][-1] - hold
    return out


def trial_errors(trace: dict[str, np.ndarray], f: float) -> dict[str, float]:
    """Force error over the hold, N: mean (bias), standard deviation, RMS, and the standard
    deviation above :data:`FLUCTUATION_HZ` (tremor and motor noise without the slow
    force-seeking drift, which at low stiffness has not settled within the hold)."""
    err = trace["force"][trace["hold"]] - f
    fs = 1.0 / float(np.median(np.diff(trace["time"])))
    sos = signal.butter(2, FLUCTUATION_HZ, "highpass", fs=fs, output="sos")
    return {"error_mean_N": float(err.mean()), "error_std_N": float(err.std()),
            "error_rms_N": float(np.sqrt(np.mean(err ** 2))),
            "fluctuation_std_N": float(signal.sosfiltfilt(sos, err).std())}


def cell_summary(k: float, f: float, trials: list[dict[str, float]]) -> dict:
    """Per cell: every trial's errors and their mean and standard deviation over trials."""
    cell = {"stiffness": k, "force": f, "n_trials": len(trials), "trials": trials}
    for key in trials[0]:
        values = np.array([t[key] for t in trials])
        cell[key] = {"mean": float(values.mean()), "std": float(values.std(ddof=1))}
    return cell


def run(out: Path | str, quick: bool = False, seed: int = 0, show_progress: bool = True,
        video: bool = False) -> dict:
    """Run the stiffness × force study over independent trials; write ``force.png``,
    ``metrics.json`` and ``report.md`` (``video``: an MP4 of one hold at each stiffness)."""
    out = _output.prepare(out)
    films = Films(out, video)
    forces, n = (QUICK_FORCES, QUICK_TRIALS) if quick else (FORCES, TRIALS)
    cells, traces = [], {}
    with Progress(disable=not show_progress, transient=True) as progress:
        bar = progress.add_task("force: holding", total=len(STIFFNESS) * len(forces) * n)
        for i, k in enumerate(STIFFNESS):
            for j, f in enumerate(forces):
                trials = []
                for trial in range(n):
                    # Its own generator per (stiffness, force, trial): independent noise.
                    rng = np.random.default_rng([seed, i, j, trial])
                    filmed = trial == 0 and f == forces[len(forces) // 2]
                    film = (lambda task, k=k, f=f: films.film(
                        task, f"hold_{f:.0f}N_{k:.0f}N_per_m",
                        f"holding {f:.0f} N at {k:.0f} N/m")) if filmed else None
                    trace = hold_trial(k, f, rng, quick, seed, film)
                    trials.append(trial_errors(trace, f))
                    if filmed:
                        traces[k] = trace
                    progress.advance(bar)
                cells.append(cell_summary(k, f, trials))
    metrics = {"cells": cells, "trend": trend(cells), "trials_per_cell": n,
               "hold_s": TIMING[quick][3], "seed": seed, "quick": quick}
    figure(out / "force.png", cells, traces)
    return films.publish(metrics, report(metrics), show_progress)
