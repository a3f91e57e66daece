"""A reactive simulated teacher: it sets the stiffness from what it senses, not from a script.

The teacher holds the master device with the arm model of
:class:`~vistiff.teach.VirtualTutor` and follows an intended *path* (positions
only). Its stiffness command comes from a model of human co-contraction:

* **Adaptation** (Franklin, Burdet, Tee et al. 2008, "CNS learns stable,
  accurate, and efficient movements using a simple algorithm", J. Neurosci.
  28(44):11165-11173): co-contraction rises with the magnitude of the motion
  error and decays without it. Franklin et al. state the rule trial by trial;
  here it runs in continuous time, as in its robotic form (Yang, Ganesh, Burdet
  et al. 2011, IEEE T-RO 27(5)), per Cartesian axis i::

      k̇ᵢ = α |eᵢ(t − τ)| − γ (kᵢ − k₀)

  so a constant error e gives the steady state kᵢ = k₀ + α|e|/γ.
* **What it senses**: the tracking error e = x_d − x_a between where its hand
  puts the robot's target x_d and the TCP x_a it sees. With force feedback the
  same error is what it feels (F_r = K e, paper eq. 17); contact that stops the
  robot shows up as error. Every sensed sample reaches the adaptation after the
  reaction delay τ (a delay line). It never reads the task phase or the true
  object state.
* **Rotation** (a stiffness channel on a rotational axis, e.g. the screw's
  rotation about the tool axis): the same law with the same numbers, on the
  rotation error θ (rad) the teacher sees between where its hand turns the
  target and the tool, felt at the handle as the displacement r·θ, where r is
  :attr:`HumanModelParams.lever`. The adapted k (N/m) is then commanded about
  that axis as the rotational stiffness r²·k (Nm/rad) a translational
  stiffness k gives at radius r.
* **Signal-dependent noise** (Harris & Wolpert 1998, Nature 394:780-784): the
  noise on a motor command has a standard deviation proportional to the command,
  on the stiffness command and on the arm's force command alike.
* **Physiological tremor** at 8-12 Hz: a narrow-band oscillation of the hand,
  white noise through a resonator at a frequency drawn per demonstration.
* **Tempo** varies from cycle to cycle (:attr:`HumanModelParams.tempo_cv`), and
  every demonstration draws its noise from its own seeded generator.

One parameter set, :data:`HUMAN`, serves every experiment.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import mujoco
import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff.teach.devices import DeviceReading
from vistiff.teach.stiffness_interface import StiffnessInterface
from vistiff.teach.virtual_tutor import TutorPhase, VirtualTutor


@dataclass(frozen=True)
class HumanModelParams:
    """The reactive teacher's parameters (one set for all experiments).

    The laws are from the papers cited in the module docstring; the numbers are
    chosen here, within physiological ranges where one is known, and are not
    fitted to any task.

    Attributes
    ----------
    k0 : float
        Relaxed stiffness the co-contraction decays to, N/m.
    alpha : float
        Growth of stiffness per unit error, N/m per (m s): 1 mm of error held
        for 1 s adds ``alpha / 1000`` N/m.
    gamma : float
        Decay rate of co-contraction, 1/s (time constant 1/γ).
    reaction_delay : float
        Delay from sensing to the stiffness response, s (human visuo-motor and
        long-latency reactions: 150-250 ms).
    command_noise_cv : float
        Signal-dependent noise: standard deviation / command, for the stiffness
        command and the arm's force command.
    noise_time : float
        Correlation time of the motor noise, s.
    tremor_band : (float, float)
        Range the tremor frequency is drawn from, Hz (physiological tremor).
    tremor_rms : float
        RMS hand displacement of the tremor, m.
    tremor_q : float
        Quality factor of the tremor resonator (sharpness of its spectral peak).
    tempo_cv : float
        Relative standard deviation of each segment's duration, per cycle.
    lever : float
        Radius at which rotation of the handle is felt and stiffened, m: a
        rotation error θ is felt as the displacement lever·θ, and a stiffness k
        (N/m) acts about the axis as lever²·k (Nm/rad). 0.1 m is the order of the
        hand's grip about a gimbal handle; chosen once, not fitted to a task.
    visual_noise : float
        Standard deviation of where the teacher sees the tool and the parts, m per
        axis: visual localisation of the hand is precise to a few millimetres (van
        Beers, Sittig & Denier van der Gon 1999, J. Neurophysiol. 81:1355-1364).
    visual_noise_time : float
        Correlation time of that error, s (it drifts, it does not flicker).
    finger_time : float
        Time constant of the finger moving the stiffness handle to a new level, s
        (an instructed change, after the reaction delay).
    force_correction_time : float
        Time constant of the teacher's correction of a felt force error, s. An
        integral loop behind the 0.2 s reaction delay keeps a 70° phase margin at
        this crossover (1/0.6 rad/s): chosen for stability, not fitted.
    stiffness_perception_cv : float
        Relative error of the stiffness the teacher feels (lognormal σ): the
        just-noticeable difference of stiffness is about 23 % (Jones & Hunter
        1990, Exp. Brain Res. 79:150-156).
    """

    k0: float = 100.0
    alpha: float = 4.0e5
    gamma: float = 1.0
    reaction_delay: float = 0.2
    command_noise_cv: float = 0.1
    noise_time: float = 0.1
    tremor_band: tuple[float, float] = (8.0, 12.0)
    tremor_rms: float = 1.0e-4
    tremor_q: float = 5.0
    tempo_cv: float = 0.08
    lever: float = 0.1
    visual_noise: float = 0.002
    visual_noise_time: float = 0.5
    finger_time: float = 0.25
    force_correction_time: float = 0.6
    stiffness_perception_cv: float = 0.2

    def __post_init__(self) -> None:
        finite_scalar("k0", self.k0, 0.0)
        finite_scalar("alpha", self.alpha, 0.0)
        finite_scalar("gamma", self.gamma, 0.0, np.inf, low_open=True)
        finite_scalar("reaction_delay", self.reaction_delay, 0.0)
        finite_scalar("command_noise_cv", self.command_noise_cv, 0.0, 1.0)
        finite_scalar("noise_time", self.noise_time, 0.0, np.inf, low_open=True)
        lo, hi = finite_array("tremor_band", self.tremor_band, ((2,),))
        if not 0.0 < lo <= hi:
            raise ValueError(f"tremor_band must be (low, high) Hz with 0 < low ≤ high, "
                             f"got {self.tremor_band}")
        finite_scalar("tremor_rms", self.tremor_rms, 0.0)
        finite_scalar("tremor_q", self.tremor_q, 0.5, np.inf)
        finite_scalar("tempo_cv", self.tempo_cv, 0.0, 0.3)
        finite_scalar("lever", self.lever, 0.0, np.inf, low_open=True)
        finite_scalar("visual_noise", self.visual_noise, 0.0)
        finite_scalar("visual_noise_time", self.visual_noise_time, 0.0, np.inf, low_open=True)
        finite_scalar("finger_time", self.finger_time, 0.0, np.inf, low_open=True)
        finite_scalar("force_correction_time", self.force_correction_time, 0.0, np.inf,
                      low_open=True)
        finite_scalar("stiffness_perception_cv", self.stiffness_perception_cv, 0.0, 1.0)


HUMAN = HumanModelParams()
"""The parameter set every experiment uses."""


def adapt_stiffness(k: np.ndarray, error: np.ndarray, dt: float,
                    p: HumanModelParams = HUMAN) -> np.ndarray:
    """One Euler step of k̇ = α|e| − γ(k − k₀), per axis.

    Parameters
    ----------
    k : (3,) array
        Current stiffness per axis, N/m.
    error : (3,) array
        Sensed (already delayed) tracking error, m.
    dt : float
        Step, s.

    Returns
    -------
    (3,) array
        The new stiffness, N/m (never below 0).
    """
    k = k + dt * (p.alpha * np.abs(error) - p.gamma * (k - p.k0))
    return np.maximum(k, 0.0)


def rotation_error(target_quat: np.ndarray, quat: np.ndarray) -> np.ndarray:
    """The rotation vector (3,) rad, world frame, that turns ``quat`` onto ``target_quat``
    (both (4,) w-x-y-z)."""
    q_inv, q_err, vel = np.empty(4), np.empty(4), np.empty(3)
    mujoco.mju_negQuat(q_inv, np.asarray(quat, dtype=np.float64))
    mujoco.mju_mulQuat(q_err, np.asarray(target_quat, dtype=np.float64), q_inv)
    if q_err[0] < 0.0:  # the shorter way round
        q_err *= -1.0
    mujoco.mju_quat2Vel(vel, q_err, 1.0)
    return vel


class Tremor:
    """Narrow-band tremor: white noise through a resonator (3 axes), unit-normalised.

    Parameters
    ----------
    freq : float
        Centre frequency, Hz.
    q : float
        Quality factor.
    rms : float
        Stationary RMS displacement per axis, m.
    rng : numpy.random.Generator
        Noise source.
    """

    def __init__(self, freq: float, q: float, rms: float, rng: np.random.Generator) -> None:
        self.w = 2 * np.pi * finite_scalar("freq", freq, 0.0, np.inf, low_open=True)
        self.zeta = 1.0 / (2 * finite_scalar("q", q, 0.5, np.inf))
        self.rms, self.rng = finite_scalar("rms", rms, 0.0), rng
        self.x, self.v = np.zeros(3), np.zeros(3)

    def step(self, dt: float) -> np.ndarray:
        """Advance by ``dt`` s; the tremor displacement (3,), m."""
        # ẍ + 2ζω ẋ + ω² x = ω² σ_u ξ: with white ξ of unit intensity, the stationary
        # variance of x is ω σ_u² / (4ζ); σ_u is chosen so that it equals rms².
        sigma_u = self.rms * np.sqrt(4 * self.zeta / self.w)
        force = self.w**2 * sigma_u * self.rng.standard_normal(3) / np.sqrt(dt)
        self.v += dt * (force - 2 * self.zeta * self.w * self.v - self.w**2 * self.x)
        self.x += dt * self.v
        return self.x.copy()


class ReactiveTeacher(VirtualTutor):
    """The simulated human teacher; implements :class:`~vistiff.teach.Device`.

    Parameters
    ----------
    path : sequence of TutorPhase
        One cycle of the intended motion; the phases' ``stiffness`` is ignored.
    interface : StiffnessInterface
        The stiffness handle (one channel for the positional axes).
    rng : numpy.random.Generator
        This demonstration's own noise source.
    params : HumanModelParams
        The model; default :data:`HUMAN`.
    force_feedback : float
        K_FB, scale of the robot force rendered on the device.
    channel_axis : int
        The stiffness axis (0-5) the teacher's finger sets; on 3-5 it commands the
        rotational stiffness from the rotation error.

    Attributes
    ----------
    k_axes : (3,) array
        Adapted stiffness per translational axis, N/m.
    k_rot_axes : (3,) array
        Adapted stiffness per rotational axis, as felt at :attr:`HumanModelParams.lever`,
        N/m (commanded as lever²·k Nm/rad).
    sensed_log : list of (float, (6,) array, (6,) array)
        Time, delayed error (m, rad) and adapted stiffness per axis (N/m) at every
        read (only with ``log=True``).
    effort : (3,) array
        The arm's net force command at the last read, N (what its muscles produce).
    stiffness_command : float
        The stiffness it meant to command at the last read, N/m (before the interface).
    """

    name = "reactive_teacher"

    def __init__(self, path: list[TutorPhase], interface: StiffnessInterface,
                 rng: np.random.Generator, params: HumanModelParams = HUMAN,
                 force_feedback: float = 0.1, log: bool = False, channel_axis: int = 0) -> None:
        super().__init__(path, interface, rng, force_feedback=force_feedback,
                         position_noise=0.0, channel_noise=0.0,
                         noise_time=params.noise_time, tempo_noise=params.tempo_cv,
                         channel_axis=channel_axis)
        self.params = params
        self.tremor_freq = float(rng.uniform(*params.tremor_band))
        self._log = log

    def reset(self, start_pos: np.ndarray) -> None:
        super().reset(start_pos)
        p = self.params
        self.k_axes, self.k_rot_axes = np.full(3, p.k0), np.full(3, p.k0)
        self._seen: deque[tuple[float, np.ndarray]] = deque()
        self._error = np.zeros(6)
        self._noise_u, self._noise_k = np.zeros(3), 0.0
        self.tremor = Tremor(self.tremor_freq, p.tremor_q, p.tremor_rms, self.rng)
        self.sensed_log: list[tuple[float, np.ndarray, np.ndarray]] = []
        self.effort, self.stiffness_command = np.zeros(3), p.k0

    def observe(self, tcp_pos: np.ndarray, target: np.ndarray,
                tcp_quat: np.ndarray | None = None, target_quat: np.ndarray | None = None) -> None:
        """See the robot's TCP ``tcp_pos`` (3,) and the target ``target`` (3,) its hand
        commands, m, after a tick, and their orientations (4,) w-x-y-z if given; the
        error reaches the adaptation after the reaction delay."""
        error = np.zeros(6)
        error[:3] = np.asarray(target, dtype=np.float64) - np.asarray(tcp_pos, dtype=np.float64)
        if tcp_quat is not None and target_quat is not None:
            error[3:] = rotation_error(target_quat, tcp_quat)
        self._seen.append((self._now, error))

    def sensed_error(self, t: float) -> np.ndarray:
        """The latest error (6,) (m, rad: translation, rotation vector in the world frame)
        that is at least :attr:`params.reaction_delay` s old."""
        while self._seen and self._seen[0][0] <= t - self.params.reaction_delay:
            self._error = self._seen.popleft()[1]
        return self._error

    def _adapted_command(self, error: np.ndarray, dt: float) -> float:
        """Adapt both sets of axes on ``error`` (6,); the stiffness for the channel's axis
        (N/m, or Nm/rad on a rotational axis) before motor noise."""
        p = self.params
        self.k_axes = adapt_stiffness(self.k_axes, error[:3], dt, p)
        self.k_rot_axes = adapt_stiffness(self.k_rot_axes, p.lever * error[3:], dt, p)
        # One finger sets the channel: it guards the axis with the most error among
        # those the channel sets (translational, or rotational).
        if self.channel_axis < 3:
            return float(self.k_axes.max())
        return p.lever ** 2 * float(self.k_rot_axes.max())

    def read(self, t: float, dt: float) -> DeviceReading:
        """Integrate arm and co-contraction by ``dt``; the position step and the channel."""
        self._now = t
        p = self.params
        x_ff, _, yaw = self.intended_state(t)
        x_ff = x_ff + self.tremor.step(dt)
        while self._forces and self._forces[0][0] <= t - self.delay:
            self._felt = self._forces.popleft()[1]
        u = self.k * (x_ff - self.x) - self.d * self.v
        self._noise_u = self._ou(self._noise_u, 1.0, dt)
        u = u * (1.0 + p.command_noise_cv * self._noise_u)  # std ∝ |command|
        self.effort = u
        self.v += dt * (u - self.k_fb * self._felt) / self.m
        step = dt * self.v
        self.x += step
        error = self.sensed_error(t)
        k_cmd = self._adapted_command(error, dt)
        self._noise_k = float(self._ou(self._noise_k, 1.0, dt))
        k_cmd *= 1.0 + p.command_noise_cv * self._noise_k
        self.stiffness_command = max(k_cmd, 0.0)
        if self._log:
            self.sensed_log.append((t, error.copy(),
                                    np.concatenate((self.k_axes, self.k_rot_axes))))
        d_yaw, self._yaw = yaw - self._yaw, yaw
        channel = self.interface.voltage_for(self.stiffness_command, self.channel_axis)
        return DeviceReading(delta_pos=step, delta_rot=np.array([0.0, 0.0, d_yaw]),
                             channel=channel)
