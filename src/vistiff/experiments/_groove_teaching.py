"""The groove experiment's teaching: the simulated teacher demonstrates the paper's cycle by
teleoperation, and a periodic DMP learns its motion and stiffness, online (RLS, as each
cycle ends) or in a batch (LWR) afterwards.
"""

from __future__ import annotations

from contextlib import nullcontext
from pathlib import Path

import numpy as np

import vistiff
from vistiff.data import DemoRecorder, load_demos
from vistiff.errors import InvalidArgumentError
from vistiff.experiments._films import Films
from vistiff.skills import OnlineCycleLearner, PeriodicDMP
from vistiff.teach import (
    HUMAN,
    InstructedTeacher,
    ReactiveTeacher,
    StiffnessInterface,
    TeleopLoop,
    VirtualTutor,
    groove_instructions,
    groove_strategy,
)

DEMO_PERIOD = 10.0
TEACHERS = ("instructed", "reactive", "scripted")
PRESS_DEPTH = -0.002  # m: in the groove the hand presses the bolt onto the floor it feels


def _teacher(task, iface: StiffnessInterface, rng: np.random.Generator, teacher: str):
    """The demonstrator on the paper's cycle (from a waiting point in the air, into the
    entrance, along the groove and back): the instructed human, the reactive one, or the
    scripted schedule."""
    path = groove_strategy(task, DEMO_PERIOD, depth=PRESS_DEPTH)
    if teacher == "instructed":
        return InstructedTeacher(path, iface, rng, groove_instructions(task, rng))
    if teacher == "reactive":
        return ReactiveTeacher(path, iface, rng)
    if teacher == "scripted":
        return VirtualTutor(path, iface, rng, tempo_noise=HUMAN.tempo_cv)
    raise InvalidArgumentError(f"teacher must be one of {TEACHERS}, got {teacher!r}")


def teach(out: Path, n_demos: int, cycles: int, seed: int, progress, bar, films: Films,
          teacher: str) -> tuple[list, PeriodicDMP]:
    """Record ``n_demos`` demonstrations; the first one's cycles 2.. are learned online
    (RLS, as each cycle ends). Returns the demos and that DMP."""
    path = out / "demos.h5"
    if path.exists():
        path.unlink()
    rec = DemoRecorder(path)
    iface = StiffnessInterface()
    starts, dmp = [], PeriodicDMP(6)
    learner = OnlineCycleLearner(dmp, DEMO_PERIOD)
    for i in range(n_demos):
        task = vistiff.make("groove", seed=seed)
        # Every demonstration has its own generator: independent noise, tremor and tempo.
        tutor = _teacher(task, iface, np.random.default_rng([seed, i]), teacher)
        # The longest the cycles can take (each segment at most 1.3 × nominal); the
        # demonstration ends once its last cycle is complete (plus one recorded sample).
        n_cycles = cycles if i == 0 else 2
        with (films.film(task, "demonstration", "demonstration by the simulated teacher")
              if i == 0 else nullcontext()):
            TeleopLoop(task, tutor, iface, recorder=rec, record_every=10).run(
                n_cycles * DEMO_PERIOD * 1.3,
                on_tick=_online(learner, tutor, cycles) if i == 0 else None,
                until=_cycles_done(tutor, n_cycles))
        starts.append(tutor.cycle_starts)
        progress.advance(bar)
    demos = load_demos(path)
    for demo, s in zip(demos, starts, strict=True):
        demo.attrs["cycle_starts"] = s
    return demos, dmp


def _cycles_done(tutor, n_cycles: int):
    """``until(t)`` for :meth:`TeleopLoop.run`: true once ``n_cycles`` cycles are over."""
    return lambda t: (len(tutor.cycle_starts) > n_cycles
                      and t >= tutor.cycle_starts[n_cycles] + 0.02)


def _online(learner: OnlineCycleLearner, tutor, cycles: int):
    """The teleoperation tick that feeds ``learner`` during the demonstration.

    The first cycle starts from the robot's home, not from the cycle's end: it is
    left out. A cycle is learned when the teacher's next cycle begins.
    """
    state = {"n": 0, "t0": 0.0}

    def on_tick(task) -> None:
        if state["n"] == 0:
            state["t0"] = task.time - task.timestep  # the loop's clock starts before the tick
        state["n"] += 1
        if state["n"] % 10:
            return
        t = task.time - state["t0"]
        starts = tutor.cycle_starts
        done = 1 + learner.cycles_learned  # the cycle being demonstrated, if learned next
        if done < cycles and t >= starts[1]:
            target, _ = task.controller.target
            learner.add(t, np.concatenate((target, np.diag(task.controller.stiffness)[:3])))
            if len(starts) > done + 1 and t >= starts[done + 1]:
                learner.end_cycle(starts[done], starts[done + 1])

    return on_tick


def cycle_slice(demo, index: int) -> slice:
    """The samples of ``demo``'s cycle ``index`` (cycle 0 starts from the robot's home)."""
    t, starts = demo["time"], demo.attrs["cycle_starts"]
    return slice(int(np.searchsorted(t, starts[index])), int(np.searchsorted(t, starts[index + 1])))


def learn_batch(demo, cycles: int) -> PeriodicDMP:
    """Batch LWR over cycles 2.. of ``demo``, each cycle stretched onto ``DEMO_PERIOD``
    (the option the paper's online RLS replaces)."""
    t, y = [], []
    for c in range(1, cycles):
        sel = cycle_slice(demo, c)
        tc = demo["time"][sel]
        span = demo.attrs["cycle_starts"][c + 1] - demo.attrs["cycle_starts"][c]
        t.append((c - 1) * DEMO_PERIOD + (tc - tc[0]) * DEMO_PERIOD / span)
        y.append(np.column_stack([demo["cmd_pos"][sel], demo["cmd_stiffness"][sel][:, :3]]))
    return PeriodicDMP(6).fit(np.concatenate(t), np.concatenate(y),
                              omega=2 * np.pi / DEMO_PERIOD)


def demo_phase(demo, cycle: int) -> np.ndarray:
    """The phase (rad, 0 to 2π) of the samples of ``demo``'s ``cycle``, from its own span."""
    t, starts = demo["time"][cycle_slice(demo, cycle)], demo.attrs["cycle_starts"]
    return 2 * np.pi * (t - starts[cycle]) / (starts[cycle + 1] - starts[cycle])
