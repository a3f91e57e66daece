"""A virtual tutor: a model of the human in the teleoperation loop.

The tutor follows an intended strategy (a cycle of waypoints, each with the
stiffness the tutor means to command), with the dynamics of a human arm holding
the master device: a mass-spring-damper around the intended position that the
fed-back robot force pushes, after a reaction delay (the paper's eqs. 15-16:
x_d = x_FF + x_FB, x_FB = D(−K_FB·F_r)). Motor noise (Ornstein-Uhlenbeck) acts
on the intended position and on the stiffness channel. It drives the same
teleoperation loop a human would, reproducibly from a seed.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff.errors import InvalidArgumentError
from vistiff.tasks.expert import min_jerk
from vistiff.teach.devices import DeviceReading
from vistiff.teach.stiffness_interface import StiffnessInterface


@dataclass
class TutorPhase:
    """Move (min-jerk) to ``pos`` (and ``yaw``, rad about world z) in ``duration`` s,
    meaning stiffness ``stiffness`` on the interface's channel axis."""

    pos: np.ndarray
    duration: float
    stiffness: float
    yaw: float | None = None


class VirtualTutor:
    """A simulated human teacher; implements :class:`~vistiff.teach.Device`.

    Parameters
    ----------
    phases : sequence of TutorPhase
        One cycle of the intended strategy; repeated while teaching.
    interface : StiffnessInterface
        The stiffness handle the tutor's finger operates (stiffness → voltage).
    rng : numpy.random.Generator
        Source of motor noise.
    arm_mass, arm_stiffness, arm_damping_ratio : float
        The tutor's arm at the device: kg, N/m, damping ratio.
    force_feedback : float
        K_FB, the scale of the robot force rendered on the device (0 = none).
    delay : float
        Reaction and transmission delay of the fed-back force, s.
    position_noise, channel_noise : float
        Standard deviations of the motor noise on position (m) and on the
        stiffness channel (V), with correlation time ``noise_time`` s.
    tempo_noise : float
        Relative standard deviation of each phase's duration, drawn anew every
        cycle (a human never repeats the timing exactly); 0 = metronomic.
    channel_axis : int
        The stiffness axis (0-5) the tutor's finger sets on the interface.
    """

    name = "virtual_tutor"

    def __init__(self, phases: list[TutorPhase], interface: StiffnessInterface,
                 rng: np.random.Generator, arm_mass: float = 2.0, arm_stiffness: float = 400.0,
                 arm_damping_ratio: float = 0.8, force_feedback: float = 0.1,
                 delay: float = 0.05, position_noise: float = 0.002,
                 channel_noise: float = 0.1, noise_time: float = 0.2,
                 tempo_noise: float = 0.0, channel_axis: int = 0) -> None:
        if not phases:
            raise InvalidArgumentError("phases must hold at least one TutorPhase")
        self.phases = [TutorPhase(finite_array("pos", p.pos, ((3,),)),
                                  finite_scalar("duration", p.duration, 0.0, np.inf, True),
                                  finite_scalar("stiffness", p.stiffness, 0.0),
                                  None if p.yaw is None else finite_scalar("yaw", p.yaw))
                       for p in phases]
        if isinstance(channel_axis, bool) or channel_axis not in range(6):
            raise InvalidArgumentError(f"channel_axis must be in 0..5, got {channel_axis!r}")
        self.channel_axis = channel_axis
        self.interface, self.rng = interface, rng
        self.m = finite_scalar("arm_mass", arm_mass, 0.0, np.inf, low_open=True)
        self.k = finite_scalar("arm_stiffness", arm_stiffness, 0.0, np.inf, low_open=True)
        zeta = finite_scalar("arm_damping_ratio", arm_damping_ratio, 0.0)
        self.d = 2.0 * zeta * np.sqrt(self.k * self.m)
        self.k_fb = finite_scalar("force_feedback", force_feedback, 0.0)
        self.delay = finite_scalar("delay", delay, 0.0)
        self.sigma_x = finite_scalar("position_noise", position_noise, 0.0)
        self.sigma_v = finite_scalar("channel_noise", channel_noise, 0.0)
        self.tau_n = finite_scalar("noise_time", noise_time, 0.0, np.inf, low_open=True)
        self.tempo_noise = finite_scalar("tempo_noise", tempo_noise, 0.0, 0.3)
        self.cycle = float(sum(p.duration for p in self.phases))
        self._start = np.zeros(3)

    def reset(self, start_pos: np.ndarray) -> None:
        """Start at the robot's TCP position (3,), m, at rest."""
        self._start = np.asarray(start_pos, dtype=np.float64).copy()
        self.x = self._start.copy()
        self.v = np.zeros(3)
        self._noise_x = np.zeros(3)
        self._noise_v = 0.0
        self._forces: deque[tuple[float, np.ndarray]] = deque()
        self._felt = np.zeros(3)
        self._now = 0.0
        self._durations: list[np.ndarray] = []
        self.cycle_starts = [0.0]  # start time of every cycle drawn so far, s
        self._yaw = 0.0

    def _cycle_durations(self, index: int) -> np.ndarray:
        base = np.array([p.duration for p in self.phases])
        while len(self._durations) <= index:
            scale = np.clip(1.0 + self.tempo_noise * self.rng.standard_normal(base.size),
                            0.7, 1.3)
            self._durations.append(base * scale)
            self.cycle_starts.append(self.cycle_starts[-1] + float(self._durations[-1].sum()))
        return self._durations[index]

    def intended(self, t: float) -> tuple[np.ndarray, float]:
        """Intended position (3,) m and stiffness at time ``t`` of the strategy.

        The first cycle starts from the robot's start position; later cycles
        from the last waypoint, which closes the loop.
        """
        pos, k, _ = self.intended_state(t)
        return pos, k

    def intended_yaw(self, t: float) -> float:
        """Intended rotation about world z relative to the start, rad."""
        return self.intended_state(t)[2]

    def intended_state(self, t: float) -> tuple[np.ndarray, float, float]:
        """Intended position (3,) m, stiffness and yaw (rad) at ``t``; what :meth:`read`
        follows, so subclasses adapting the intention override this one."""
        index, durations, cycle_t = self._locate(t)
        prev = self._start if index == 0 else self.phases[-1].pos
        prev_yaw = 0.0 if index == 0 else self._last_yaw()
        for p, duration in zip(self.phases, durations, strict=True):
            yaw = prev_yaw if p.yaw is None else p.yaw
            if cycle_t < duration:
                s = min_jerk(cycle_t / duration)
                return prev + s * (p.pos - prev), p.stiffness, prev_yaw + s * (yaw - prev_yaw)
            cycle_t -= duration
            prev, prev_yaw = p.pos, yaw
        return self.phases[-1].pos.copy(), self.phases[-1].stiffness, prev_yaw

    def _locate(self, t: float) -> tuple[int, np.ndarray, float]:
        """The cycle that ``t`` s falls in, its phases' durations (s) and the time into it."""
        index = 0
        durations = self._cycle_durations(0)
        while t >= self.cycle_starts[index + 1]:
            index += 1
            durations = self._cycle_durations(index)
        return index, durations, t - self.cycle_starts[index]

    def segment_at(self, t: float) -> int:
        """Index of the phase of :attr:`phases` the strategy is in at ``t`` s."""
        _, durations, cycle_t = self._locate(t)
        for i, duration in enumerate(durations):
            if cycle_t < duration:
                return i
            cycle_t -= duration
        return len(self.phases) - 1

    def _last_yaw(self) -> float:
        yaw = 0.0
        for p in self.phases:
            if p.yaw is not None:
                yaw = p.yaw
        return yaw

    def _ou(self, state: np.ndarray | float, sigma: float, dt: float) -> np.ndarray | float:
        a = np.exp(-dt / self.tau_n)
        shape = np.shape(state)
        return a * state + sigma * np.sqrt(1 - a * a) * self.rng.standard_normal(shape)

    def read(self, t: float, dt: float) -> DeviceReading:
        """Integrate the arm by ``dt`` and return the position increment and channel."""
        self._now = t
        x_ff, k, yaw = self.intended_state(t)
        self._noise_x = self._ou(self._noise_x, self.sigma_x, dt)
        self._noise_v = float(self._ou(self._noise_v, self.sigma_v, dt))
        while self._forces and self._forces[0][0] <= t - self.delay:
            self._felt = self._forces.popleft()[1]
        acc = (self.k * (x_ff + self._noise_x - self.x) - self.d * self.v
               - self.k_fb * self._felt) / self.m
        self.v += dt * acc
        step = dt * self.v
        self.x += step
        channel = self.interface.voltage_for(k, self.channel_axis) + self._noise_v
        d_yaw, self._yaw = yaw - self._yaw, yaw
        return DeviceReading(delta_pos=step, delta_rot=np.array([0.0, 0.0, d_yaw]),
                             channel=float(np.clip(channel, 0.0, self.interface.v_max)))

    @property
    def plan_time(self) -> float:
        """Where the tutor is in its strategy, s (its last read's time)."""
        return self._now

    @property
    def felt(self) -> np.ndarray:
        """The robot force F_r (3,) N the arm feels now (delayed by :attr:`delay`)."""
        return self._felt.copy()

    def feedback(self, force: np.ndarray) -> None:
        """Receive the robot force F_r (3,) N; the arm feels it after :attr:`delay`."""
        self._forces.append((self._now, np.asarray(force, dtype=np.float64).copy()))


def groove_strategy(task, period: float = 10.0, k_air: float = 2000.0,
                    k_insert: float = 800.0, k_groove: float = 300.0,
                    side: float = 0.06, depth: float = 0.004) -> list[TutorPhase]:
    """The *scripted* groove schedule: the paper's strategy (§3.1) with its stiffness
    keyed to the segment, as one cycle of ``period`` s.

    From a waiting point ``side`` m to the side, above the entrance stiff
    (``k_air``), down into the entrance less stiff (``k_insert``), along the
    groove to the fixation point and back compliant (``k_groove``), out again
    at ``k_insert`` and back to the side. In the groove the hand aims the bolt tip
    ``depth`` m above the groove's floor (negative: pressed onto it). Its stiffness is
    set by the script, not
    found by a teacher: :func:`groove_path` with a
    :class:`~vistiff.teach.ReactiveTeacher` is what the experiment uses.
    """
    from vistiff.tasks.groove import FLOOR_TOP, WALL_TOP

    b = task.base_pos()
    end = task.fixation_point()
    depth = finite_scalar("depth", depth, -0.005, 0.01)
    above = np.array([b[0] + 0.015, b[1], WALL_TOP + 0.04])
    entrance = np.array([b[0] + 0.015, b[1], FLOOR_TOP + depth])
    fixation = np.array([end[0] + 0.003, b[1], FLOOR_TOP + depth])
    waiting = above + [0.0, side, 0.02]
    T = finite_scalar("period", period, 0.0, np.inf, low_open=True)
    return [
        TutorPhase(above, 0.12 * T, k_air),
        TutorPhase(entrance, 0.16 * T, k_insert),
        TutorPhase(fixation, 0.22 * T, k_groove),
        TutorPhase(fixation, 0.05 * T, k_groove),
        TutorPhase(entrance, 0.18 * T, k_groove),
        TutorPhase(above, 0.12 * T, k_insert),
        TutorPhase(waiting, 0.15 * T, k_air),
    ]


def groove_path(task, period: float = 10.0) -> list[TutorPhase]:
    """The groove cycle of the paper (§3.1, Fig. 4) as an intended path of ``period`` s.

    Above the entrance, down into it, along the groove to the fixation point, a
    short hold there, back to the entrance and up again: no other waypoint. The
    phases' ``stiffness`` is 0: a :class:`~vistiff.teach.ReactiveTeacher` chooses
    the stiffness itself. The waypoints come from where the part is at the start
    (as the teacher sees it then), not from its state later.
    """
    from vistiff.tasks.groove import FLOOR_TOP, WALL_TOP

    b = task.base_pos()
    end = task.fixation_point()
    above = np.array([b[0] + 0.015, b[1], WALL_TOP + 0.04])
    entrance = np.array([b[0] + 0.015, b[1], FLOOR_TOP + 0.004])
    fixation = np.array([end[0] + 0.003, b[1], FLOOR_TOP + 0.004])
    T = finite_scalar("period", period, 0.0, np.inf, low_open=True)
    return [TutorPhase(above, 0.15 * T, 0.0), TutorPhase(entrance, 0.2 * T, 0.0),
            TutorPhase(fixation, 0.25 * T, 0.0), TutorPhase(fixation, 0.05 * T, 0.0),
            TutorPhase(entrance, 0.2 * T, 0.0), TutorPhase(above, 0.15 * T, 0.0)]
