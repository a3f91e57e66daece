"""A reactive teacher that holds a force: it presses until the force it feels is the goal.

The teacher is :class:`~vistiff.teach.ReactiveTeacher` (tremor, signal-dependent
motor noise, reaction delay and tempo from :data:`~vistiff.teach.human_model.HUMAN`)
with one more loop: once it perceives contact (the rendered robot force F_r pushes
its hand up by more than :data:`CONTACT` and, given the ``surface`` it looks at, it
sees the tool there), it corrects the error between the
pressing force it feels, −F_r,z, and its goal, moving its intended hand position
along z. It reads neither the task phase nor the plate's position.

A person corrects a felt force in force terms: pressing harder on a stiff contact
takes a smaller hand motion than on a soft one, and the hand adapts to the
stiffness it feels. So by default the hand moves (F − F_goal)/(K̂·τ_c) per
second: the force error decays with the time constant
:attr:`~vistiff.teach.HumanModelParams.force_correction_time` whatever the
stiffness, with K̂ the commanded stiffness as the teacher perceives it (off by a
factor drawn once per teacher, :attr:`~vistiff.teach.HumanModelParams.stiffness_perception_cv`).
A fixed gain in m/(N s) (``correction``) stays as an option: its loop is K times
faster on a stiff contact than on a soft one.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from vistiff._checks import finite_scalar
from vistiff.teach.human_model import HUMAN, HumanModelParams, ReactiveTeacher
from vistiff.teach.stiffness_interface import StiffnessInterface
from vistiff.teach.virtual_tutor import TutorPhase

CONTACT = 1.0  # N: felt pressing force from which the teacher seeks its goal
NEAR = 0.005  # m: the seen tool within this of the seen surface counts as on it


class ForceSeekingTeacher(ReactiveTeacher):
    """The reactive teacher, pressing to a goal force once it feels contact.

    Parameters
    ----------
    path, interface, rng, params, force_feedback
        As in :class:`~vistiff.teach.ReactiveTeacher`.
    goal_force : float
        Pressing force to hold, N (> 0).
    correction : float, optional
        A fixed integral gain from felt force error to hand position, m/(N s); None
        (default): the force loop of time constant ``params.force_correction_time``
        on the perceived stiffness.
    surface : float, optional
        Height of the surface the teacher presses on, m, as it sees it (its visual
        error is added once). Given, contact also needs the tool seen within
        :data:`NEAR` of it: the spring force of a lagging arm in free air is felt as
        well, and a person does not take it for contact.

    Attributes
    ----------
    perceived_factor : float
        K̂ / K, the teacher's misjudgement of the stiffness (drawn once).
    """

    name = "force_seeking_teacher"

    def __init__(self, path: list[TutorPhase], interface: StiffnessInterface,
                 rng: np.random.Generator, goal_force: float, correction: float | None = None,
                 params: HumanModelParams = HUMAN, force_feedback: float = 0.1,
                 surface: float | None = None) -> None:
        super().__init__(path, interface, rng, params=params, force_feedback=force_feedback)
        self.surface = (None if surface is None else finite_scalar("surface", surface)
                        + params.visual_noise * float(rng.standard_normal()))
        self.goal_force = finite_scalar("goal_force", goal_force, 0.0, np.inf, low_open=True)
        self.correction = None if correction is None else finite_scalar("correction",
                                                                        correction, 0.0)
        self.perceived_factor = float(np.exp(params.stiffness_perception_cv
                                             * rng.standard_normal()))

    def reset(self, start_pos: np.ndarray) -> None:
        super().reset(start_pos)
        self.offset, self.in_contact = 0.0, False
        self._channel = self.interface.voltage_for(self.params.k0, self.channel_axis)
        self._tips: deque[tuple[float, float]] = deque()
        self._seen_z = float(start_pos[2])

    def observe(self, tcp_pos: np.ndarray, target: np.ndarray,
                tcp_quat: np.ndarray | None = None, target_quat: np.ndarray | None = None) -> None:
        """See the TCP's height too (it reaches the teacher after its reaction delay)."""
        super().observe(tcp_pos, target, tcp_quat, target_quat)
        self._tips.append((self._now, float(tcp_pos[2])))

    def _sees_contact(self, t: float) -> bool:
        while self._tips and self._tips[0][0] <= t - self.params.reaction_delay:
            self._seen_z = self._tips.popleft()[1]
        return self.surface is None or self._seen_z < self.surface + NEAR

    def gain(self) -> float:
        """The hand's correction per felt force error now, m/(N s)."""
        if self.correction is not None:
            return self.correction
        k = max(float(self.interface(self._channel)[2]), 1e-6)
        return 1.0 / (self.perceived_factor * k * self.params.force_correction_time)

    def intended_state(self, t: float) -> tuple[np.ndarray, float, float]:
        pos, k, yaw = super().intended_state(t)
        return pos + [0.0, 0.0, self.offset], k, yaw

    def read(self, t: float, dt: float):
        pressing = -float(self.felt[2])  # F_r points down into the surface while pressing
        self.in_contact = self.in_contact or (pressing >= CONTACT and self._sees_contact(t))
        if self.in_contact:
            self.offset += dt * self.gain() * (pressing - self.goal_force)
        reading = super().read(t, dt)
        self._channel = reading.channel
        return reading
