"""Synthetic sEMG for tests, demos and the virtual tutor's "worn" sensors."""

from __future__ import annotations

import numpy as np
from scipy import signal

from vistiff._checks import finite_scalar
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
