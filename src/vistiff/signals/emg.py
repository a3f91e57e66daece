"""sEMG conditioning (sEMG paper §2.1.1): notch, band limits, rectification, MVC, windowed RMS.

The chain at sampling rate ``fs``: a notch at the mains frequency (50 Hz, or
60), a 4th-order Butterworth high-pass at 30 Hz and low-pass at 500 Hz,
full-wave rectification, normalisation by the maximum voluntary contraction
(MVC), and an RMS over windows of ``window`` samples advanced by ``shift``
(l_a = ⌊(l_p − l_w)/l_s⌋ + 1 values). Offline the filters run forwards and
backwards (zero phase); causal and streaming use the same filters forwards
only, with the state carried across chunks.
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from vistiff._checks import finite_scalar, positive_int
from vistiff.errors import InvalidArgumentError

HIGH_PASS, LOW_PASS = 30.0, 500.0


def rms_length(n_samples: int, window: int, shift: int) -> int:
    """Number of RMS values ⌊(l_p − l_w)/l_s⌋ + 1 of a signal of ``n_samples``."""
    if window > n_samples:
        raise InvalidArgumentError(
            f"window ({window} samples) must not be longer than the signal ({n_samples})")
    return (n_samples - window) // shift + 1


def _check_window(window: int, shift: int) -> tuple[int, int]:
    return positive_int("window", window), positive_int("shift", shift)


def windowed_rms(x: np.ndarray, window: int, shift: int) -> np.ndarray:
    """RMS of ``x`` (T,) or (T, C) over windows of ``window`` samples every ``shift``."""
    window, shift = _check_window(window, shift)
    x = np.asarray(x, dtype=np.float64)
    n = rms_length(x.shape[0], window, shift)
    c = np.concatenate((np.zeros((1, *x.shape[1:])), np.cumsum(x * x, axis=0)))
    starts = np.arange(n) * shift
    return np.sqrt(np.maximum(c[starts + window] - c[starts], 0.0) / window)


def design_filters(fs: float, mains: float = 50.0) -> np.ndarray:
    """Second-order sections of the notch + high-pass + low-pass chain at ``fs`` Hz."""
    fs = finite_scalar("fs", fs, 0.0, np.inf, low_open=True)
    if fs <= 2 * LOW_PASS:
        raise InvalidArgumentError(
            f"fs = {fs} Hz is too low: the {LOW_PASS:.0f} Hz low-pass needs a Nyquist "
            f"frequency above it, i.e. fs > {2 * LOW_PASS:.0f} Hz (the paper uses 2000 Hz)")
    if mains not in (50.0, 60.0):
        raise InvalidArgumentError(f"mains must be 50 or 60 Hz, got {mains!r}")
    b, a = signal.iirnotch(mains, Q=30.0, fs=fs)
    notch = signal.tf2sos(b, a)
    high = signal.butter(4, HIGH_PASS, "highpass", fs=fs, output="sos")
    low = signal.butter(4, LOW_PASS, "lowpass", fs=fs, output="sos")
    return np.vstack((notch, high, low))


def _check_raw(raw: np.ndarray) -> np.ndarray:
    x = np.asarray(raw, dtype=np.float64)
    if x.ndim not in (1, 2) or x.shape[0] < 2:
        raise InvalidArgumentError(f"raw must be (T,) or (T, channels) with T ≥ 2, got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise InvalidArgumentError("raw holds NaN or inf samples")
    flat = np.ptp(x.reshape(x.shape[0], -1), axis=0) == 0
    if np.any(flat):
        raise InvalidArgumentError(
            f"raw channel(s) {np.flatnonzero(flat).tolist()} are flat lines: a disconnected "
            "electrode?")
    return x


def _check_mvc(mvc: float | np.ndarray, channels: int) -> np.ndarray:
    m = np.broadcast_to(np.asarray(mvc, dtype=np.float64), (channels,)).copy()
    if not np.all(np.isfinite(m)) or np.any(m <= 0):
        raise InvalidArgumentError(f"mvc must be positive and finite per channel, got {mvc!r}")
    return m


def emg_activation(raw: np.ndarray, fs: float, mvc: float | np.ndarray, window: int,
                   shift: int, causal: bool = False, mains: float = 50.0) -> np.ndarray:
    """Muscle activation from raw sEMG.

    Parameters
    ----------
    raw : (T,) or (T, channels) array
        Raw sEMG (any unit, e.g. mV).
    fs : float
        Sampling rate, Hz (> 1000 for the 500 Hz low-pass; the paper uses 2000).
    mvc : float or (channels,) array
        Maximum voluntary contraction per channel, in the unit of the rectified,
        filtered signal (> 0).
    window, shift : int
        RMS window l_w and shift l_s, samples.
    causal : bool
        Forward filtering only (what a live stream sees) instead of zero phase.
    mains : {50, 60}
        Power-line frequency to notch out, Hz.

    Returns
    -------
    ndarray, shape (l_a,) or (l_a, channels)
        Activation (1 = MVC), l_a = ⌊(T − l_w)/l_s⌋ + 1.
    """
    x = _check_raw(raw)
    window, shift = _check_window(window, shift)
    rms_length(x.shape[0], window, shift)
    sos = design_filters(fs, mains)
    channels = 1 if x.ndim == 1 else x.shape[1]
    m = _check_mvc(mvc, channels)
    y = signal.sosfilt(sos, x, axis=0) if causal else signal.sosfiltfilt(sos, x, axis=0)
    y = np.abs(y) / (m if x.ndim == 2 else m[0])
    return windowed_rms(y, window, shift)


class EMGStream:
    """Causal, chunked sEMG conditioning: same output chunk by chunk as ``emg_activation``
    with ``causal=True`` on the whole recording.

    Parameters
    ----------
    channels : int
        Number of channels.
    fs, mvc, window, shift, mains
        As in :func:`emg_activation`.
    """

    def __init__(self, channels: int, fs: float, mvc: float | np.ndarray, window: int,
                 shift: int, mains: float = 50.0) -> None:
        self.channels = positive_int("channels", channels)
        self.window, self.shift = _check_window(window, shift)
        self.sos = design_filters(fs, mains)
        self.mvc = _check_mvc(mvc, channels)
        self.reset()

    def reset(self) -> None:
        """Forget the filter state and buffered samples."""
        self._zi = np.zeros((self.sos.shape[0], 2, self.channels))
        self._tail = np.zeros((0, self.channels))
        self._next = 0  # index (within the tail) where the next window starts

    def process(self, chunk: np.ndarray) -> np.ndarray:
        """Feed raw samples (n, channels); return the RMS values completed by them (m, channels)."""
        x = np.asarray(chunk, dtype=np.float64)
        if x.ndim == 1 and self.channels == 1:
            x = x[:, None]
        if x.ndim != 2 or x.shape[1] != self.channels:
            raise InvalidArgumentError(
                f"chunk must have shape (n, {self.channels}), got {np.shape(chunk)}")
        if not np.all(np.isfinite(x)):
            raise InvalidArgumentError("chunk holds NaN or inf samples")
        y, self._zi = signal.sosfilt(self.sos, x, axis=0, zi=self._zi)
        buf = np.vstack((self._tail, np.abs(y) / self.mvc))
        out = []
        start = self._next
        while start + self.window <= buf.shape[0]:
            seg = buf[start:start + self.window]
            out.append(np.sqrt((seg * seg).mean(axis=0)))
            start += self.shift
        keep = min(start, buf.shape[0])
        self._tail = buf[keep:]
        self._next = start - keep
        return np.asarray(out).reshape(-1, self.channels)
