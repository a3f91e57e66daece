"""Experiment ``force``: how well a teacher holds a force through the robot's impedance
(teleoperation paper §2.3, Fig. 3).

A :class:`~vistiff.teach.ForceSeekingTeacher` presses the rigid plate of
``press`` through the robot at a fixed commanded stiffness K of 100, 300 or
1000 N/m, aiming at 10, 15 or 20 N; it feels the robot force through the device
(K_FB) and corrects the force it feels with a human time constant, whatever K.
It starts correcting once it feels the press and sees the tool on the plate.
Its physiological tremor (8-12 Hz) and signal-dependent motor noise are the
reactive teacher's model (:data:`~vistiff.teach.human_model.HUMAN`), drawn
independently for every trial. With the TCP stopped by the plate the robot force is
K·(x_d − x_a): if the hand's fluctuation were the same at every K, the force
error would grow in proportion to K (a log-log slope of 1). The experiment
measures the slope, with its spread over trials, rather than assuming it, both for
the whole error and for its fluctuation above 0.5 Hz.

Every stiffness runs the same trials (the same teacher noise stream per force and
trial), so the paper's claim — a lower stiffness makes a force easier to hold — is
tested with paired intervals (:mod:`vistiff.experiments.verdicts`): each stiffness
against 100 N/m on the RMS error, the bias and the fluctuation.
"""

from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path

import numpy as np
from scipy import signal

import vistiff
from vistiff._checks import positive_int
from vistiff._progress import progress as progress_bar
from vistiff.experiments import output, verdicts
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
# The axes of the paired comparison; a margin of 0.1 N, 1 % of the smallest goal force.
AXES = (verdicts.Axis("error_rms_N", "N", "lower", "RMS force error over the hold", 0.1),
        verdicts.Axis("abs_bias_N", "N", "lower", "magnitude of the mean force error", 0.1),
        verdicts.Axis("fluctuation_std_N", "N", "lower",
                      "standard deviation of the force error above 0.5 Hz", 0.1))
REFERENCE = STIFFNESS[0]  # the paper's recommendation: the lowest stiffness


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
    teacher = ForceSeekingTeacher(path, iface, rng, goal_force=f, surface=float(plate[2]))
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
    return {"error_mean_N": float(err.mean()), "abs_bias_N": float(abs(err.mean())),
            "error_std_N": float(err.std()),
            "error_rms_N": float(np.sqrt(np.mean(err ** 2))),
            "fluctuation_std_N": float(signal.sosfiltfilt(sos, err).std())}


def cell_summary(k: float, f: float, trials: list[dict[str, float]]) -> dict:
    """Per cell: every trial's errors and their mean and standard deviation over trials."""
    cell = {"stiffness": k, "force": f, "n_trials": len(trials), "trials": trials}
    for key in trials[0]:
        values = np.array([t[key] for t in trials])
        cell[key] = {"mean": float(values.mean()), "std": float(values.std(ddof=1))}
    return cell


def comparison(cells: list[dict], seed: int) -> dict:
    """The verdict keys: every stiffness on the same (force, trial) pairs, against
    :data:`REFERENCE` (stored as ``learned``, the paper's recommended profile), with the
    paper's claim as ``paper_baseline`` (1000 against 100 N/m)."""
    outcomes = {f"constant_{k:.0f}": [t for c in cells if c["stiffness"] == k
                                      for t in c["trials"]] for k in STIFFNESS}
    ref = f"constant_{REFERENCE:.0f}"
    others = {name: float(k) for name, k in zip(outcomes, STIFFNESS, strict=True)
              if name != ref}
    paper = {f"constant {STIFFNESS[-1]:.0f} N/m against {REFERENCE:.0f} N/m":
             f"constant_{STIFFNESS[-1]:.0f}"}
    rows = {"learned": outcomes[ref], **{name: outcomes[name] for name in others}}
    v = verdicts.compare(rows, AXES, others, paper, seed)
    return {**v, "reference": ref}


@output.staged_output
def run(out: Path | str, quick: bool = False, seed: int = 0, show_progress: bool = True,
        video: bool = False) -> dict:
    """Run the stiffness × force study over independent trials; write ``force.png``,
    ``metrics.json`` and ``report.md`` (``video``: an MP4 of one hold at each stiffness)
    to ``out``, staged and renamed when done (``force=True`` replaces an existing one)."""
    positive_int("seed", seed, zero=True)
    films = Films(out, video)
    forces, n = (QUICK_FORCES, QUICK_TRIALS) if quick else (FORCES, TRIALS)
    cells, traces = [], {}
    with progress_bar(show_progress) as progress:
        bar = progress.add_task("force: holding", total=len(STIFFNESS) * len(forces) * n)
        for k in STIFFNESS:
            for j, f in enumerate(forces):
                trials = []
                for trial in range(n):
                    # One generator per (force, trial), the same at every stiffness: the
                    # stiffnesses are compared on the same teacher, trial by trial.
                    rng = np.random.default_rng([seed, j, trial])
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
               "hold_s": TIMING[quick][3], "seed": seed, "quick": quick,
               **comparison(cells, seed)}
    figure(out / "force.png", cells, traces)
    return films.publish(metrics, report(metrics), show_progress)
