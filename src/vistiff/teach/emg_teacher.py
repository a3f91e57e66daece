"""Simulated teachers whose stiffness channel is their own sEMG (sEMG paper §2.1).

Two teachers wear the electrodes: :class:`EMGTeacher`, the reactive teacher of
:class:`~vistiff.teach.ReactiveTeacher`, and :class:`InstructedEMGTeacher`, the
instructed one of :class:`~vistiff.teach.InstructedTeacher` (e.g. with
:func:`~vistiff.teach.cut_instructions`). Both have the arm, tremor, noise and
reaction delay of :data:`~vistiff.teach.HUMAN`; what differs is where their
co-contraction comes from. Their muscles and electrodes are modelled as follows,
and the robot's stiffness comes out of the real sEMG chain:

* **Co-contraction.** The reactive teacher's stiffness intention k obeys
  k̇ = α|e(t − τ)| − γ(k − k₀) (Franklin et al. 2008), e the tracking error it
  senses (the robot force it feels is F_r = K e, paper eq. 17): k rises while
  the material holds the blade back and decays once the blade breaks through.
  The instructed teacher's k is the level its strategy asks for. Endpoint
  stiffness rises linearly with co-contraction (Osu & Gomi 1999, "Multijoint
  muscle regulation mechanisms examined by measured human arm stiffness and EMG
  signals", J. Neurophysiol. 81:1458-1468), so the co-contraction is
  c = (k − k_lo)/(k_hi − k_lo), clipped to [0, 1], over the range of the handle.
* **Effort.** The arm's net force u_z (N) against the resistance is made by
  the agonist: pressing down adds |u_z|/F_MVC to the flexor, pulling up to the
  extensor (reciprocal activation on top of co-contraction).
* **Activation dynamics.** Excitation tone + c + effort reaches activation
  through a first-order lag, faster rising than falling (Zajac 1989, Crit.
  Rev. Biomed. Eng. 17:359-411; time constants from Thelen 2003).
* **Electrodes.** The two activations modulate raw sEMG
  (:class:`~vistiff.signals.SyntheticEMGStream`: 20-450 Hz carrier, 50 Hz
  mains hum, sensor noise) at 2 kHz, conditioned live by
  :class:`~vistiff.signals.EMGStream` (notch, high/low-pass, rectification,
  MVC, RMS) and calibrated with :func:`~vistiff.signals.antagonist_activation`
  against the resting baseline: that activation is the channel.

Before the demonstration the teacher records a maximum voluntary contraction
(the MVC of each channel, offline through the same chain) and rests for
:data:`REST` s while the live filters settle and the baseline is taken.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff.signals import EMGStream, SyntheticEMGStream, antagonist_activation, emg_activation
from vistiff.teach.devices import DeviceReading
from vistiff.teach.human_model import HUMAN, HumanModelParams, ReactiveTeacher
from vistiff.teach.instructed import InstructedTeacher, Strategy
from vistiff.teach.stiffness_interface import StiffnessInterface
from vistiff.teach.virtual_tutor import TutorPhase

REST = 1.0  # s of rest before the demonstration (filters settle, baseline taken)
MVC_TRIAL = 2.0  # s of maximum voluntary contraction recorded for the normalisation


@dataclass(frozen=True)
class MuscleParams:
    """The muscle and electrode model (one set; the numbers are chosen, not fitted).

    Attributes
    ----------
    tone : (float, float)
        Resting activation of flexor and extensor, fraction of MVC.
    tau_act, tau_deact : float
        Activation and deactivation time constants, s.
    force_mvc : float
        Net hand force one muscle makes at MVC, N.
    fs : float
        sEMG sampling rate, Hz (the paper's 2 kHz).
    window, shift : int
        RMS window and shift, samples (50 ms every 10 ms).
    mains_amplitude, baseline_noise : float
        Mains hum and sensor noise, in units of the MVC RMS.
    """

    tone: tuple[float, float] = (0.08, 0.06)
    tau_act: float = 0.015
    tau_deact: float = 0.05
    force_mvc: float = 100.0
    fs: float = 2000.0
    window: int = 100
    shift: int = 20
    mains_amplitude: float = 0.3
    baseline_noise: float = 0.01

    def __post_init__(self) -> None:
        finite_array("tone", self.tone, ((2,),))
        for name in ("tau_act", "tau_deact", "force_mvc"):
            finite_scalar(name, getattr(self, name), 0.0, np.inf, low_open=True)
        finite_scalar("fs", self.fs, 1000.0, np.inf, low_open=True)
        finite_scalar("mains_amplitude", self.mains_amplitude, 0.0)
        finite_scalar("baseline_noise", self.baseline_noise, 0.0)


MUSCLES = MuscleParams()
"""The muscle model every sEMG demonstration uses."""


def excitation(co: float, effort_z: float, p: MuscleParams = MUSCLES) -> np.ndarray:
    """Neural excitation (2,) of flexor and extensor, fraction of MVC, in [0, 1].

    Parameters
    ----------
    co : float
        Co-contraction in [0, 1] (both muscles).
    effort_z : float
        Net vertical hand force, N (negative = pressing down, the flexor's job).
    """
    co = finite_scalar("co", co, 0.0, 1.0)
    effort_z = finite_scalar("effort_z", effort_z)
    press = max(-effort_z, 0.0) / p.force_mvc
    pull = max(effort_z, 0.0) / p.force_mvc
    return np.clip(np.asarray(p.tone) + co + np.array([press, pull]), 0.0, 1.0)


def activation_step(a: np.ndarray, u: np.ndarray, dt: float,
                    p: MuscleParams = MUSCLES) -> np.ndarray:
    """One step of ȧ = (u − a)/τ, τ = τ_act while rising, τ_deact while falling (2,)."""
    dt = finite_scalar("dt", dt, 0.0, np.inf, low_open=True)
    tau = np.where(u > a, p.tau_act, p.tau_deact)
    return a + (u - a) * (1.0 - np.exp(-dt / tau))


class _Electrodes:
    """The sEMG half of a teacher (a mixin before a :class:`ReactiveTeacher` subclass): its
    muscles' activation from the co-contraction the arm chose and its effort, the raw
    sEMG, the live chain and the calibrated channel.

    Attributes
    ----------
    log : dict of lists
        Per RMS value (every ``shift`` samples): ``time`` (s), ``co_contraction``,
        ``activation_true`` (2,) (the muscles' activation), ``rms`` (2,) (the
        conditioned sEMG, MVC units), ``activation`` (the calibrated channel),
        ``sensed_error`` (m, the delayed error it reacts to).
    raw : list of (n, 2) arrays
        The raw sEMG chunks of the demonstration.
    mvc, baseline : (2,) arrays
        The MVC RMS per channel and the resting baseline aᵢ(0) (MVC units).
    """

    def _wear(self, muscles: MuscleParams) -> None:
        self.muscles = muscles
        self.electrodes = SyntheticEMGStream(2, self.rng, muscles.fs,
                                             mains_amplitude=muscles.mains_amplitude,
                                             baseline_noise=muscles.baseline_noise)
        self.mvc = self._record_mvc()

    def _record_mvc(self) -> np.ndarray:
        """MVC of each channel: the mean RMS of a maximal contraction, offline chain."""
        p = self.muscles
        raw = self.electrodes.generate(np.ones((int(MVC_TRIAL * p.fs), 2)))
        rms = emg_activation(raw, p.fs, mvc=1.0, window=p.window, shift=p.shift)
        return rms[rms.shape[0] // 4:].mean(axis=0)  # past the contraction's onset

    def reset(self, start_pos: np.ndarray) -> None:
        super().reset(start_pos)
        p = self.muscles
        self.stream = EMGStream(2, p.fs, self.mvc, p.window, p.shift)
        self.a = np.asarray(p.tone, dtype=np.float64)
        rest = self.stream.process(self.electrodes.generate(np.tile(self.a, (int(REST * p.fs), 1))))
        self.baseline = rest[rest.shape[0] // 2:].mean(axis=0)
        self.channel = 0.0
        self._pending: list[np.ndarray] = []
        self._due = 0.0  # sEMG samples owed for the time simulated so far
        self.log = {k: [] for k in ("time", "co_contraction", "activation_true", "rms",
                                    "activation", "sensed_error")}
        self.raw: list[np.ndarray] = []

    def read(self, t: float, dt: float) -> DeviceReading:
        """Arm, co-contraction and muscles by ``dt``; the channel is the latest sEMG activation."""
        reading = super().read(t, dt)
        p = self.muscles
        co = reading.channel / self.interface.v_max  # the co-contraction the arm just chose
        self.a = activation_step(self.a, excitation(co, float(self.effort[2]), p), dt, p)
        self._due += dt * p.fs
        n = int(self._due)
        self._due -= n
        self._pending.extend([self.a] * n)
        if len(self._pending) >= p.shift:
            self._condition(t, co)
        reading.channel = self.channel
        return reading

    def _condition(self, t: float, co: float) -> None:
        """Generate the pending raw samples, run them through the live chain, calibrate."""
        raw = self.electrodes.generate(np.array(self._pending))
        self._pending = []
        self.raw.append(raw)
        rms = self.stream.process(raw)
        if rms.shape[0] == 0:
            return
        a = float(antagonist_activation(rms[-1:], self.baseline)[0])
        self.channel = min(a, 1.0)
        for key, value in (("time", t), ("co_contraction", co),
                           ("activation_true", self.a.copy()), ("rms", rms[-1].copy()),
                           ("activation", self.channel),
                           ("sensed_error", float(np.linalg.norm(self.sensed_error(t)[:3])))):
            self.log[key].append(value)


class EMGTeacher(_Electrodes, ReactiveTeacher):
    """The reactive teacher wearing two antagonist sEMG electrodes; a
    :class:`~vistiff.teach.Device`. Its channel is the calibrated activation in [0, 1];
    its logs are those of the electrodes (``log``, ``raw``, ``mvc``, ``baseline``).

    Parameters
    ----------
    path, interface, rng, params, force_feedback
        As in :class:`~vistiff.teach.ReactiveTeacher`; ``interface`` should map
        the channel linearly (v_max 1) onto the robot's stiffness range.
    muscles : MuscleParams
        The muscle and electrode model; default :data:`MUSCLES`.
    """

    name = "emg_teacher"

    def __init__(self, path: list[TutorPhase], interface: StiffnessInterface,
                 rng: np.random.Generator, params: HumanModelParams = HUMAN,
                 force_feedback: float = 0.1, muscles: MuscleParams = MUSCLES) -> None:
        super().__init__(path, interface, rng, params=params, force_feedback=force_feedback)
        self._wear(muscles)


class InstructedEMGTeacher(_Electrodes, InstructedTeacher):
    """The instructed teacher (:class:`~vistiff.teach.InstructedTeacher`) wearing the same
    electrodes: the strategy sets its co-contraction, and the robot's stiffness comes out
    of the sEMG chain as for :class:`EMGTeacher`.

    Parameters
    ----------
    path, interface, rng, strategy, params, reactive, force_feedback
        As in :class:`~vistiff.teach.InstructedTeacher`; ``interface`` should map the
        channel linearly (v_max 1) onto the robot's stiffness range.
    muscles : MuscleParams
        The muscle and electrode model; default :data:`MUSCLES`.
    """

    name = "instructed_emg_teacher"

    def __init__(self, path: list[TutorPhase], interface: StiffnessInterface,
                 rng: np.random.Generator, strategy: Strategy, params: HumanModelParams = HUMAN,
                 reactive: bool = True, force_feedback: float = 0.1,
                 muscles: MuscleParams = MUSCLES) -> None:
        super().__init__(path, interface, rng, strategy, params=params, reactive=reactive,
                         force_feedback=force_feedback)
        self._wear(muscles)
