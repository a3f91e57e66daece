"""Synthetic sEMG for tests, demos and the virtual tutor's "worn" sensors."""

from __future__ import annotations

import numpy as np
from scipy import signal

from vistiff._checks import finite_scalar, positive_int
from vistiff.errors import InvalidArgumentError


def synthetic_emg(envelope: np.ndarray, rng: np.random.Generator, fs: float = 2000.0,
                  gain: float = 1.0, mains: float = 50.0, mains_amplitude: float = 0.2,
                  baseline_noise: float = 0.01, artefacts: float = 0.0) -> np.ndarray:
    """Raw sEMG whose band-limited (20–450 Hz) noise carrier follows ``envelope``.

    Parameters
    ----------
    envelope : (T,) or (T, channels) array
        Activation envelope per sample (≥ 0; 1 = MVC gives an RMS of ``gain``).
    rng : numpy.random.Generator
        Noise source.
    fs : float
        Sampling rate, Hz.
    gain : float
        RMS of the conditioned signal at full activation.
    mains, mains_amplitude : float
        Power-line interference frequency (Hz) and amplitude.
    baseline_noise : float
        White sensor noise (standard deviation).
    artefacts : float
        Rate of motion artefacts (low-frequency bumps) per second.

    Returns
    -------
    ndarray, same shape as ``envelope``
    """
    env = np.asarray(envelope, dtype=np.float64)
    if env.ndim not in (1, 2) or env.shape[0] < 2 or np.any(env < 0) or not np.all(
            np.isfinite(env)):
        raise InvalidArgumentError("envelope must be a finite, non-negative (T,) or (T, C) array")
    fs = finite_scalar("fs", fs, 1000.0, np.inf, low_open=True)
    shape = env.shape
    sos = signal.butter(4, [20.0, 450.0], "bandpass", fs=fs, output="sos")
    carrier = signal.sosfilt(sos, rng.standard_normal(shape), axis=0)
    carrier /= max(float(np.std(carrier)), 1e-12)
    t = np.arange(shape[0]) / fs
    t = t[:, None] if env.ndim == 2 else t
    phase = rng.uniform(0, 2 * np.pi, size=shape[1:] or None)
    raw = gain * env * carrier + mains_amplitude * np.sin(2 * np.pi * mains * t + phase)
    raw = raw + baseline_noise * rng.standard_normal(shape)
    if artefacts > 0:
        n = rng.poisson(artefacts * shape[0] / fs)
        for _ in range(n):
            c = rng.integers(0, shape[0])
            width = int(0.1 * fs)
            bump = np.exp(-0.5 * ((np.arange(shape[0]) - c) / (width / 4)) ** 2)
            raw = raw + (bump[:, None] if env.ndim == 2 else bump) * rng.normal(0, 0.5)
    return raw


class SyntheticEMGStream:
    """Raw sEMG generated chunk by chunk, as a live amplifier delivers it.

    The same signal model as :func:`synthetic_emg` (a 20–450 Hz noise carrier
    scaled by the envelope, mains hum, white sensor noise), with the carrier
    filter's state and the hum's phase carried across chunks: any chunking of
    the envelope gives the same samples as one call (same generator state).

    Parameters
    ----------
    channels : int
        Number of electrodes.
    rng : numpy.random.Generator
        Noise source (the hum's phase is drawn from it at construction).
    fs, gain, mains, mains_amplitude, baseline_noise
        As in :func:`synthetic_emg`.
    """

    def __init__(self, channels: int, rng: np.random.Generator, fs: float = 2000.0,
                 gain: float = 1.0, mains: float = 50.0, mains_amplitude: float = 0.2,
                 baseline_noise: float = 0.01) -> None:
        self.channels = positive_int("channels", channels)
        self.fs = finite_scalar("fs", fs, 1000.0, np.inf, low_open=True)
        self.gain = finite_scalar("gain", gain, 0.0)
        self.mains = finite_scalar("mains", mains, 0.0)
        self.mains_amplitude = finite_scalar("mains_amplitude", mains_amplitude, 0.0)
        self.baseline_noise = finite_scalar("baseline_noise", baseline_noise, 0.0)
        self.rng = rng
        self.sos = signal.butter(4, [20.0, 450.0], "bandpass", fs=self.fs, output="sos")
        # Unit-variance carrier from unit white noise: divide by the filter's noise gain
        # √Σh² (its impulse response over 1 s, long after it has decayed).
        impulse = np.zeros(int(self.fs))
        impulse[0] = 1.0
        self._scale = 1.0 / float(np.sqrt(np.sum(signal.sosfilt(self.sos, impulse) ** 2)))
        self._zi = np.zeros((self.sos.shape[0], 2, self.channels))
        self._phase = rng.uniform(0.0, 2 * np.pi, self.channels)
        self._n = 0

    def generate(self, envelope: np.ndarray) -> np.ndarray:
        """Raw samples (n, channels) for the activation ``envelope`` (n, channels), ≥ 0."""
        env = np.asarray(envelope, dtype=np.float64)
        if env.ndim != 2 or env.shape[1] != self.channels:
            raise InvalidArgumentError(
                f"envelope must have shape (n, {self.channels}), got {np.shape(envelope)}")
        if not np.all(np.isfinite(env)) or np.any(env < 0):
            raise InvalidArgumentError("envelope must be finite and non-negative")
        n = env.shape[0]
        # One draw per sample for carrier and sensor noise: chunking keeps the sequence.
        z = self.rng.standard_normal((n, 2, self.channels))
        carrier, self._zi = signal.sosfilt(self.sos, z[:, 0], axis=0, zi=self._zi)
        t = (self._n + np.arange(n))[:, None] / self.fs
        self._n += n
        return (self.gain * env * self._scale * carrier
                + self.mains_amplitude * np.sin(2 * np.pi * self.mains * t + self._phase)
                + self.baseline_noise * z[:, 1])
