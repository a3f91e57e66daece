"""Replay a saved skill on any backend, through the safety layer (``vistiff play``).

A skill file (``docs/skills.md``) becomes a :data:`~vistiff.backends.safety.Producer`:
the robot is first brought to the skill's start pose (the safety layer's speed limit
paces the move), optionally measures the static load its model does not know
(:mod:`vistiff.backends.calibration`), then the skill runs at the backend's control
period. A dry run
computes the first Commands and what the safety layer would make of them, and moves
nothing.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vistiff._checks import finite_scalar, positive_int
from vistiff.backends.base import Backend, RobotState
from vistiff.backends.calibration import LoadOffset, LoadProbe
from vistiff.backends.safety import SafetyLayer, SafetyLimits
from vistiff.command import Command
from vistiff.errors import InvalidArgumentError
from vistiff.skills import DualStageSkill, PeriodicSkillPlayer, load_skill

#: Skill kinds ``play`` can run: they turn the robot's state into Commands by themselves.
PLAYABLE = ("periodic-skill", "dual-stage-gmr")
#: The approach to the start pose ends within this distance, m, or after ``APPROACH_S``.
APPROACH_TOLERANCE = 0.005
APPROACH_S = 5.0


@dataclass
class _Approach:
    """Bring the TCP to ``start`` (position (3,) m, orientation (4,)) before the skill."""

    start: Command
    until: float | None = None
    done: bool = False

    def __call__(self, state: RobotState) -> bool:
        """True once arrived (or timed out); meanwhile the caller sends :attr:`start`."""
        if self.until is None:
            self.until = state.time + APPROACH_S
        near = bool(np.linalg.norm(state.position - self.start.position) <= APPROACH_TOLERANCE)
        self.done = self.done or near or state.time >= self.until
        return self.done


def _skill_steps(skill: Any, dt: float) -> tuple[Command, Callable[[RobotState], Command]]:
    """The skill's start Command and its ``state -> Command`` step, from its start."""
    if isinstance(skill, PeriodicSkillPlayer):
        start = skill.reset()
        first = skill.step(0.0)
        return (Command(position=start, orientation=first.orientation,
                        stiffness=first.stiffness), lambda state: skill.step(dt))
    if isinstance(skill, DualStageSkill):
        skill.reset()
        first = skill.command(0.0, np.full(3, np.inf), np.zeros(3))
        skill.reset()
        clock: dict[str, float] = {}

        def step(state: RobotState) -> Command:
            t0 = clock.setdefault("t0", state.time)
            return skill.command(state.time - t0, state.position, state.wrench[:3])

        return first, step
    raise InvalidArgumentError(f"cannot play a {type(skill).__name__}: playable skill kinds "
                               f"are {list(PLAYABLE)}")


class SkillProducer:
    """A producer ``state -> Command`` that plays a skill from its start pose.

    It brings the TCP to the skill's start pose (:class:`_Approach`), optionally holds
    it to measure the unmodelled static load (:class:`~vistiff.backends.calibration.
    LoadProbe`), then steps the skill, shifting its targets by the measured
    :attr:`offset` when there is one.

    Parameters
    ----------
    skill : PeriodicSkillPlayer or DualStageSkill
        A loaded skill (see :data:`PLAYABLE`).
    control_period : float
        The backend's period, s: how far the skill advances per call.
    calibrate : bool
        Measure and compensate the static load before the skill starts (3 s
        circling 1 cm around the start pose; ``docs/robot.md``).
    """

    def __init__(self, skill: Any, control_period: float, calibrate: bool = False) -> None:
        dt = finite_scalar("control_period", control_period, 0.0, 1.0, low_open=True)
        start, self._step = _skill_steps(skill, dt)
        self._approach = _Approach(start)
        self._probe = LoadProbe(start) if calibrate else None
        self.offset: LoadOffset | None = None

    def __call__(self, state: RobotState) -> Command:
        """The next Command for the robot in ``state``."""
        if not self._approach(state):
            return self._approach.start
        if self._probe is not None and self.offset is None:
            hold = self._probe.step(state)
            if hold is not None:
                return hold
            self.offset = self._probe.offset
        cmd = self._step(state)
        return cmd if self.offset is None else self.offset.apply(cmd, state.stiffness)


def producer(skill: Any, control_period: float, calibrate: bool = False) -> SkillProducer:
    """A :class:`SkillProducer` for ``skill`` (see there for the parameters)."""
    return SkillProducer(skill, control_period, calibrate)


def dry_run(skill: Any, backend: Backend, n: int = 5,
            limits: SafetyLimits | None = None) -> list[tuple[Command, Command]]:
    """The first ``n`` Commands of ``skill`` and their safety-limited versions.

    Nothing is sent: the backend is only read (its state, period and capabilities).
    The producer sees the robot's present state at every step, as if it did not move.
    """
    n = positive_int("n", n)
    layer = SafetyLayer(backend, limits)
    make = producer(skill, backend.control_period)
    state = backend.state()
    pairs = []
    for i in range(n):
        cmd = make(state)
        pairs.append((cmd, layer.filter(cmd, state.time + i * backend.control_period)))
    return pairs


def play(path: Path | str, backend: Backend, duration: float,
         limits: SafetyLimits | None = None, calibrate: bool = False,
         observe: Callable[[RobotState, Command | None], None] | None = None) -> dict:
    """Run the skill file ``path`` on a connected ``backend`` for ``duration`` s.

    ``calibrate`` first measures the static load the model does not know and shifts
    the skill's targets for it (:class:`SkillProducer`); ``duration`` includes it.
    ``observe(state, cmd)``, if given, sees every tick's measured state and the Command
    produced at it (e.g. :meth:`vistiff.viz.live.LiveRerun.log_state`).

    Returns
    -------
    dict
        ``ticks`` run, ``limits`` (how often each safety limit acted), the final
        ``tcp_position`` (3,) m and ``load_offset_n``, the measured load (3,) N
        (``None`` without ``calibrate``, or if the skill never started).
    """
    skill = load_skill(path)
    layer = SafetyLayer(backend, limits)
    make = producer(skill, backend.control_period, calibrate)

    def watched(state: RobotState) -> Command | None:
        cmd = make(state)
        observe(state, cmd)  # type: ignore[misc]  # only installed with an observer
        return cmd

    counts = layer.run(make if observe is None else watched, duration)
    return {"ticks": max(1, round(duration / backend.control_period)), "limits": counts,
            "tcp_position": backend.state().position.tolist(),
            "load_offset_n": None if make.offset is None else make.offset.force.tolist()}
