"""Replay a saved skill on any backend, through the safety layer (``vistiff play``).

A skill file (``docs/skills.md``) becomes a :data:`~vistiff.backends.safety.Producer`:
the robot is first brought to the skill's start pose (the safety layer's speed limit
paces the move), then the skill runs at the backend's control period. A dry run
computes the first Commands and what the safety layer would make of them, and moves
nothing.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from vistiff._checks import finite_scalar, positive_int
from vistiff.backends.base import Backend, RobotState
from vistiff.backends.safety import Producer, SafetyLayer, SafetyLimits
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
        near = np.linalg.norm(state.position - self.start.position) <= APPROACH_TOLERANCE
        self.done = self.done or near or state.time >= self.until
        return self.done


def producer(skill: Any, control_period: float) -> Producer:
    """A producer ``state -> Command`` that plays ``skill`` from its start pose.

    Parameters
    ----------
    skill : PeriodicSkillPlayer or DualStageSkill
        A loaded skill (see :data:`PLAYABLE`).
    control_period : float
        The backend's period, s: how far the skill advances per call.
    """
    dt = finite_scalar("control_period", control_period, 0.0, 1.0, low_open=True)
    if isinstance(skill, PeriodicSkillPlayer):
        start = skill.reset()
        first = skill.step(0.0)
        approach = _Approach(Command(position=start, orientation=first.orientation,
                                     stiffness=first.stiffness))
        return lambda state: skill.step(dt) if approach(state) else approach.start
    if isinstance(skill, DualStageSkill):
        skill.reset()
        clock: dict[str, float] = {}
        first = skill.command(0.0, np.full(3, np.inf), np.zeros(3))
        skill.reset()
        approach = _Approach(first)

        def act(state: RobotState) -> Command:
            if not approach(state):
                return approach.start
            t0 = clock.setdefault("t0", state.time)
            return skill.command(state.time - t0, state.position, state.wrench[:3])

        return act
    raise InvalidArgumentError(f"cannot play a {type(skill).__name__}: playable skill kinds "
                               f"are {list(PLAYABLE)}")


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
         limits: SafetyLimits | None = None) -> dict:
    """Run the skill file ``path`` on a connected ``backend`` for ``duration`` s.

    Returns
    -------
    dict
        ``ticks`` run, ``limits`` (how often each safety limit acted) and the final
        ``tcp_position`` (3,) m.
    """
    skill = load_skill(path)
    layer = SafetyLayer(backend, limits)
    counts = layer.run(producer(skill, backend.control_period), duration)
    return {"ticks": max(1, round(duration / backend.control_period)), "limits": counts,
            "tcp_position": backend.state().position.tolist()}
