"""The instructed teacher: a simulated human who teaches the strategy the paper's tutor was
instructed with, keyed to what a person perceives.

Peternel et al. (§3.1) designed the groove strategy first and then "instructed [a
trained tutor] to teach the robot … according to the designed strategy"; the
tutor saw the scene and felt the robot's force through the haptic device. This
teacher does the same:

* **What it perceives** (:class:`Percept`): the tool tip as seen, with visual
  noise (:attr:`HumanModelParams.visual_noise`, an Ornstein-Uhlenbeck error of
  a few millimetres: the precision of visual hand localisation, van Beers, Sittig
  & Denier van der Gon 1999, J. Neurophysiol. 81:1355-1364) and the reaction
  delay (:attr:`HumanModelParams.reaction_delay`); the force fed back to its hand;
  the scene's parts where they were when it looked (also with visual noise). It
  never reads friction, material properties or a disturbance still to come.
* **What it does**: a :data:`Strategy` maps the percept to an
  :class:`Instruction`, the level its finger sets on the stiffness channel
  (:data:`LEVELS`: high, medium, low as fractions of the channel's range, one set
  for every experiment) and whether it expects contact there. The finger moves
  to the level with the first-order lag :attr:`HumanModelParams.finger_time`.
* **Its own plan**: the teacher knows which segment of its intended cycle it is
  in (:attr:`Percept.segment`), and an instruction may ask it to wait there
  (:attr:`Instruction.hold`: its plan's clock stops, e.g. until it sees the tool
  seated); the waits are logged (:attr:`InstructedTeacher.holds`).
* **What stays human**: the arm, tremor, signal-dependent noise, tempo and delay
  of :class:`~vistiff.teach.ReactiveTeacher`, and its reactive co-contraction,
  as the involuntary response to *unexpected* error: added on top of the
  instructed level where the strategy expects no contact, off where it does
  (there the teacher knows why the robot lags) or where it expects the lag of a
  compliance it chose (:attr:`Instruction.lag_expected`), and off entirely with
  ``reactive=False``.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from vistiff.errors import InvalidArgumentError
from vistiff.teach.human_model import HUMAN, HumanModelParams, ReactiveTeacher
from vistiff.teach.stiffness_interface import StiffnessInterface
from vistiff.teach.virtual_tutor import TutorPhase

LEVELS = {"high": 0.9, "medium": 0.4, "low": 0.1, "off": 0.0}
"""The instructed levels, fractions of the channel's range (the same in every experiment);
"off" is the handle at its stop, the range's minimum."""


@dataclass(frozen=True)
class Percept:
    """What the teacher perceives, after its reaction delay.

    Attributes
    ----------
    time : float
        Teaching time, s.
    tip : (3,) array
        The tool tip as seen, m (world frame, visual noise included).
    felt : (3,) array
        The robot force rendered at the teacher's hand, N.
    segment : int
        Index of the phase of its intended cycle the teacher is executing.
    waited : float
        How long it has been waiting at the current hold, s (0 when not waiting).
    """

    time: float
    tip: np.ndarray
    felt: np.ndarray
    segment: int = 0
    waited: float = 0.0


@dataclass(frozen=True)
class Instruction:
    """What the strategy asks for now: a :data:`LEVELS` key, whether contact is expected
    here, the segment's name (for logs and figures), whether to wait where the plan is
    (``hold``), and whether the teacher expects the robot to lag its hand here
    (``lag_expected``: it chose a compliant level while moving the robot through free
    space, so the tracking error is its own choice's, not a surprise)."""

    level: str
    contact_expected: bool
    segment: str
    hold: bool = False
    lag_expected: bool = False

    def __post_init__(self) -> None:
        if self.level not in LEVELS:
            raise InvalidArgumentError(f"level must be one of {sorted(LEVELS)}, got "
                                       f"{self.level!r}")


Strategy = Callable[[Percept], Instruction]


class InstructedTeacher(ReactiveTeacher):
    """The simulated human teaching an instructed strategy; a :class:`~vistiff.teach.Device`.

    Parameters
    ----------
    path : sequence of TutorPhase
        One cycle of the intended motion; the phases' ``stiffness`` is ignored.
    interface : StiffnessInterface
        The stiffness handle.
    rng : numpy.random.Generator
        This demonstration's own noise source.
    strategy : Strategy
        Percept → instruction (e.g. :func:`groove_instructions`).
    params : HumanModelParams
        The human model; default :data:`~vistiff.teach.HUMAN`.
    reactive : bool
        Add the reactive co-contraction where no contact is expected.
    force_feedback : float
        K_FB, scale of the robot force rendered on the device.
    channel_axis : int
        The stiffness axis (0-5) the finger sets.

    Attributes
    ----------
    segment : str
        The segment the teacher believes it is in, at the last read.
    segment_log : list of (float, str)
        Time and segment at every change.
    holds : list of [float, float]
        Teaching time (s) at which each wait began and ended.
    """

    name = "instructed_teacher"

    def __init__(self, path: list[TutorPhase], interface: StiffnessInterface,
                 rng: np.random.Generator, strategy: Strategy,
                 params: HumanModelParams = HUMAN, reactive: bool = True,
                 force_feedback: float = 0.1, log: bool = False, channel_axis: int = 0) -> None:
        if not callable(strategy):
            raise InvalidArgumentError(f"strategy must be callable, got {strategy!r}")
        super().__init__(path, interface, rng, params, force_feedback, log, channel_axis)
        self.strategy, self.reactive = strategy, bool(reactive)
        ax = self.channel_axis
        self._lo = interface.k_min[ax] + interface.offset[ax]
        self._span = interface.k_max[ax] - interface.k_min[ax]

    def reset(self, start_pos: np.ndarray) -> None:
        super().reset(start_pos)
        self._tips: deque[tuple[float, np.ndarray]] = deque()
        self._seen_tip = np.asarray(start_pos, dtype=np.float64).copy()
        self._visual = np.zeros(3)
        self._k_level = self._lo
        self.segment, self.segment_log = "", []
        self._plan_t, self._holding, self.holds = 0.0, False, []

    @property
    def plan_time(self) -> float:
        """The plan's own clock, s: teaching time less the waits."""
        return self._plan_t

    def intended_state(self, t: float) -> tuple[np.ndarray, float, float]:
        """The plan at its own clock, which stops while the teacher waits."""
        return super().intended_state(self._plan_t)

    def read(self, t: float, dt: float):
        """As :meth:`ReactiveTeacher.read`; then the plan's clock advances unless waiting."""
        reading = super().read(t, dt)
        if not self._holding:
            self._plan_t += dt
        return reading

    def observe(self, tcp_pos: np.ndarray, target: np.ndarray,
                tcp_quat: np.ndarray | None = None, target_quat: np.ndarray | None = None) -> None:
        """See the TCP (with visual noise) and the error, as the reactive teacher does."""
        super().observe(tcp_pos, target, tcp_quat, target_quat)
        self._tips.append((self._now, np.asarray(tcp_pos, dtype=np.float64) + self._visual))

    def _percept(self, t: float) -> Percept:
        while self._tips and self._tips[0][0] <= t - self.params.reaction_delay:
            self._seen_tip = self._tips.popleft()[1]
        waited = t - self.holds[-1][0] if self._holding else 0.0
        return Percept(t, self._seen_tip.copy(), self.felt, self.segment_at(self._plan_t),
                       waited)

    def _adapted_command(self, error: np.ndarray, dt: float) -> float:
        p = self.params
        reactive = super()._adapted_command(error, dt)
        a = np.exp(-dt / p.visual_noise_time)
        self._visual = a * self._visual + p.visual_noise * np.sqrt(1 - a * a) * \
            self.rng.standard_normal(3)
        instr = self.strategy(self._percept(self._now))
        if instr.segment != self.segment:
            self.segment = instr.segment
            self.segment_log.append((self._now, instr.segment))
        if instr.hold and not self._holding:
            self.holds.append([self._now, self._now])
        if self._holding:
            self.holds[-1][1] = self._now
        self._holding = instr.hold
        target = self._lo + LEVELS[instr.level] * self._span
        self._k_level += min(dt / p.finger_time, 1.0) * (target - self._k_level)
        relaxed = p.k0 if self.channel_axis < 3 else p.lever ** 2 * p.k0
        surprised = not (instr.contact_expected or instr.lag_expected)
        extra = max(reactive - relaxed, 0.0) if self.reactive and surprised else 0.0
        return min(self._k_level + extra, self._lo + self._span)


def groove_instructions(task, rng: np.random.Generator,
                        params: HumanModelParams = HUMAN) -> Strategy:
    """Peternel's three groove segments (§3.1) as seen by the teacher.

    The teacher looks at the base part once (its position seen with
    ``params.visual_noise``) and then keys the level to where it sees the tip:

    * **air** (anywhere else): high, "to provide the high tracking precision in
      case of potential external disturbances"; no contact expected;
    * **insertion** (within 2 cm horizontally of the entrance, above the walls):
      medium, "to minimise the impact forces … but … high enough to maintain the
      tracking precision required for the insertion"; contact expected;
    * **groove** (over the groove and at or below the walls' top): low, since
      "the rigid environment itself … provided the necessary stabilisation" and
      against "unpredictable events" such as a moving base; contact expected.
    """
    from vistiff.tasks.groove import LENGTH, PIN_RADIUS, WALL_TOP

    base = task.base_pos() + np.append(params.visual_noise * rng.standard_normal(2), 0.0)
    entrance = base + [0.015, 0.0, 0.0]
    half_width = PIN_RADIUS + task.clearance / 2

    def strategy(p: Percept) -> Instruction:
        rel = p.tip - base
        over = -0.005 <= rel[0] <= LENGTH and abs(rel[1]) <= half_width + 0.005
        if over and p.tip[2] < WALL_TOP + 0.005:
            return Instruction("low", True, "groove")
        if np.linalg.norm((p.tip - entrance)[:2]) < 0.02 and p.tip[2] < WALL_TOP + 0.06:
            return Instruction("medium", True, "insertion")
        return Instruction("high", False, "air")

    return strategy


SEAT_TIMEOUT = 3.0
"""s: the longest the screw teacher waits for the blade to seat before turning anyway."""


def screw_instructions(task, rng: np.random.Generator,
                       params: HumanModelParams = HUMAN) -> Strategy:
    """Peternel's screw strategy (§3.2) as the teacher perceives it, on the ratchet cycle
    near → press → turn → withdraw → turn back (phases 0-4 of the screw experiment's cycle).

    * **seating** (near and press): off (the range's minimum, 0 Nm/rad in the paper),
      "to simplify the insertion … low rotational stiffness allows the screwdriver to
      align to the current orientation of the bolt head and fit in"; contact
      expected. At the end of the press the teacher waits until it sees the blade
      down in the slot (the seen tip more than 4 mm below the head's top, the head
      seen where it is now, with its visual error) or for :data:`SEAT_TIMEOUT` s;
    * **turning**: high, "to achieve a good rotational tracking"; contact expected;
    * **withdrawal**: off, "reduced to simplify the withdrawal of the screwdriver";
      contact expected;
    * **turning back** in the air: high, to track the rotation (the paper does not
      say; a tool with no stiffness does not follow the hand); no contact expected.
    """
    head_error = params.visual_noise * float(rng.standard_normal())  # seen height, m
    # Once per cycle: the wait ends for good when the blade is seen seated or time is up.
    state = {"segment": -1, "waiting": False}

    def strategy(p: Percept) -> Instruction:
        if p.segment != state["segment"]:
            state["segment"], state["waiting"] = p.segment, p.segment == 2
        if p.segment <= 1:
            return Instruction("off", True, "seating")
        if p.segment == 2:
            if state["waiting"]:
                seated = p.tip[2] < task.head_top()[2] + head_error - 0.004
                state["waiting"] = (not seated and p.waited < SEAT_TIMEOUT
                                    and p.felt[2] < 0.0)
            wait = state["waiting"]
            return Instruction("off" if wait else "high", True,
                               "seating" if wait else "turning", hold=wait)
        if p.segment == 3:
            return Instruction("off", True, "withdrawal")
        return Instruction("high", False, "turning back")

    return strategy


ON_THE_BAR = 0.003
"""m: the cut teacher takes the blade for on the bar when it sees it this close above the
bar's top (or lower)."""


def cut_instructions(task, rng: np.random.Generator, params: HumanModelParams = HUMAN) -> Strategy:
    """Xia's cutting (sEMG paper §3) as the teacher perceives it.

    The teacher looks at the bar once (its top seen with ``params.visual_noise``) and
    keys its co-contraction to where it sees the blade and to whether it sees the bar
    in two pieces (the severing, seen after ``params.reaction_delay``):

    * **free motion** (the blade seen above the bar): off, relaxed, as the paper's
      "relatively low constant stiffness for better compliance" in free motion; no
      contact expected, and the lag of the compliant robot behind the hand is expected
      (no reactive co-contraction on it);
    * **cutting** (from the moment the blade is seen within :data:`ON_THE_BAR` of the
      bar's top until the bar is seen severed): high, the demonstrators' activation
      "exhibited a progressive augmentation during the cutting process" and stayed
      high "throughout the penetration phase"; contact expected;
    * **through** (the bar seen in two pieces, the blade on the board): off, the
      activation's "abrupt decline to baseline levels … near task termination";
      contact expected.
    """
    from vistiff.tasks.cut import BOARD_TOP

    top = BOARD_TOP + task.thickness + params.visual_noise * float(rng.standard_normal())
    state = {"cutting": False}

    def strategy(p: Percept) -> Instruction:
        if task.severed_at <= p.time - params.reaction_delay:  # NaN (not severed): False
            return Instruction("off", True, "through")
        state["cutting"] = state["cutting"] or p.tip[2] <= top + ON_THE_BAR
        if state["cutting"]:
            return Instruction("high", True, "cutting")
        return Instruction("off", False, "free motion", lag_expected=True)

    return strategy
