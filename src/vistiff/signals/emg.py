"""sEMG conditioning (sEMG paper §2.1.1): notch, band limits, rectification, MVC, windowed RMS.

The chain at sampling rate ``fs``: a notch at the mains frequency (50 Hz, or
60), a 4th-order Butterworth high-pass at 30 Hz and low-pass at 500 Hz,
full-wave rectification, normalisation by the maximum voluntary contraction
(MVC), and an RMS over windows of ``window`` samples advanced by ``shift``
(l_a = ⌊(l_p − l_w)/l_s⌋ + 1 values). Offline the filters run forwards and
backwards (zero phase); causal and streaming use the same filters forwards
only, with the state carried across chunks.

The notch (Q = 30) rings for τ = Q/(π f_mains) ≈ 0.19 s. scipy's default
padding (a few tens of samples, odd reflection) is far shorter, and no reflection
continues a hum of arbitrary phase: the notch's transient then leaks hum into
the first and last ~0.5 s of an offline activation (with hum at half the signal's
peak, up to 56 % of the maximum activation in the first 0.3 s). Offline filtering
therefore pads each end with ≥ 5 τ of copies of the edge's first (last) whole
number of mains periods, which continues the hum in phase, so the notch has
settled before the recording starts (leak at the level without hum, ≈ 3 %).

NaN dropouts up to 100 ms are bridged first (:mod:`vistiff.signals.dropouts`).
"""

from __future__ import annotations

import numpy as np
from scipy import signal

from vistiff._checks import finite_scalar, positive_int
from vistiff.errors import InvalidArgumentError
from vistiff.signals.dropouts import (
    MAX_GAP,
    bridge_dropouts,
    max_gap_samples,
    nan_runs,
    refuse_gap,
)

HIGH_PASS, LOW_PASS = 30.0, 500.0
NOTCH_Q = 30.0
PAD_TAUS = 5.0  # padding in notch time constants: the transient decays to e⁻⁵ < 1 %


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
    b, a = signal.iirnotch(mains, Q=NOTCH_Q, fs=fs)
    notch = signal.tf2sos(b, a)
    high = signal.butter(4, HIGH_PASS, "highpass", fs=fs, output="sos")
    low = signal.butter(4, LOW_PASS, "lowpass", fs=fs, output="sos")
    return np.vstack((notch, high, low))


def _check_raw(raw: np.ndarray) -> np.ndarray:
    x = np.asarray(raw, dtype=np.float64)
    if x.ndim not in (1, 2) or x.shape[0] < 2:
        raise InvalidArgumentError(f"raw must be (T,) or (T, channels) with T ≥ 2, got {x.shape}")
    return x


def _check_flat(x: np.ndarray) -> None:
    flat = np.ptp(x.reshape(x.shape[0], -1), axis=0) == 0
    if np.any(flat):
        raise InvalidArgumentError(
            f"raw channel(s) {np.flatnonzero(flat).tolist()} are flat lines: a disconnected "
            "electrode?")


def mains_period(fs: float, mains: float) -> int:
    """Samples in the fewest whole mains periods lasting ≥ 0.1 s that are (nearest to) a
    whole number of samples: 200 at 2 kHz for both 50 Hz (5 periods) and 60 Hz (6)."""
    per = fs / mains
    p = np.arange(int(np.ceil(0.1 * mains)), int(np.ceil(0.5 * mains)) + 1)
    err = np.round(np.abs(p * per - np.round(p * per)), 9)
    return int(round(p[int(np.argmin(err))] * per))


def zero_phase(sos: np.ndarray, x: np.ndarray, fs: float, mains: float) -> np.ndarray:
    """Forward-backward filtering of ``x`` (T, ...) along axis 0, padded so the notch settles.

    Each end is padded with ≥ ``PAD_TAUS`` notch time constants of copies of the edge's
    first (last) :func:`mains_period` samples: a periodic continuation that keeps the hum
    in phase. A recording shorter than one such period falls back to scipy's padding.
    """
    period = mains_period(fs, mains)
    if x.shape[0] < period:
        return signal.sosfiltfilt(sos, x, axis=0)
    pad = int(np.ceil(PAD_TAUS * NOTCH_Q / (np.pi * mains) * fs))
    reps = -(-pad // period)
    left = np.concatenate([x[:period]] * reps)[-pad:]
    right = np.concatenate([x[-period:]] * reps)[:pad]
    y = signal.sosfiltfilt(sos, np.concatenate((left, x, right)), axis=0, padlen=0)
    return y[pad:pad + x.shape[0]]


def _check_mvc(mvc: float | np.ndarray, channels: int) -> np.ndarray:
    m = np.broadcast_to(np.asarray(mvc, dtype=np.float64), (channels,)).copy()
    if not np.all(np.isfinite(m)) or np.any(m <= 0):
        raise InvalidArgumentError(f"mvc must be positive and finite per channel, got {mvc!r}")
    return m


def emg_activation(raw: np.ndarray, fs: float, mvc: float | np.ndarray, window: int,
                   shift: int, causal: bool = False, mains: float = 50.0,
                   max_gap: float = MAX_GAP, return_mask: bool = False,
                   ) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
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
    max_gap : float
        Longest NaN dropout bridged by interpolation, s (default 0.1).
    return_mask : bool
        Also return which raw samples were bridged.

    Returns
    -------
    activation : ndarray, shape (l_a,) or (l_a, channels)
        Activation (1 = MVC), l_a = ⌊(T − l_w)/l_s⌋ + 1.
    mask : bool ndarray, shape of ``raw``
        Only with ``return_mask``: True where a raw sample was bridged.

    Raises
    ------
    DropoutError
        A NaN gap longer than ``max_gap`` (its channel, sample index and time are given).

    Warns
    -----
    DropoutWarning
        When NaN gaps were bridged.
    """
    x = _check_raw(raw)
    window, shift = _check_window(window, shift)
    rms_length(x.shape[0], window, shift)
    sos = design_filters(fs, mains)
    channels = 1 if x.ndim == 1 else x.shape[1]
    m = _check_mvc(mvc, channels)
    x, mask = bridge_dropouts(x, fs, max_gap)
    _check_flat(x)
    y = signal.sosfilt(sos, x, axis=0) if causal else zero_phase(sos, x, fs, mains)
    y = np.abs(y) / (m if x.ndim == 2 else m[0])
    a = windowed_rms(y, window, shift)
    return (a, mask) if return_mask else a


class EMGStream:
    """Causal, chunked sEMG conditioning: chunk by chunk the same output as
    ``emg_activation`` with ``causal=True`` on the whole recording.

    A NaN dropout is bridged as offline, which needs the first sample after it: samples
    from the start of an open gap on are held back until the gap closes (at most
    ``max_gap`` s of delay), and :meth:`flush` releases a gap left open at the end.

    Parameters
    ----------
    channels : int
        Number of channels.
    fs, mvc, window, shift, mains, max_gap
        As in :func:`emg_activation`.
    """

    def __init__(self, channels: int, fs: float, mvc: float | np.ndarray, window: int,
                 shift: int, mains: float = 50.0, max_gap: float = MAX_GAP) -> None:
        self.channels = positive_int("channels", channels)
        self.window, self.shift = _check_window(window, shift)
        self.sos = design_filters(fs, mains)
        self.fs = float(fs)
        self.max_gap, self.limit = float(max_gap), max_gap_samples(fs, max_gap)
        self.mvc = _check_mvc(mvc, channels)
        self.reset()

    def reset(self) -> None:
        """Forget the filter state and buffered samples."""
        self._zi = np.zeros((self.sos.shape[0], 2, self.channels))
        self._tail = np.zeros((0, self.channels))
        self._next = 0  # index (within the tail) where the next window starts
        self._held = np.zeros((0, self.channels))  # raw samples waiting for a gap to close
        self._last: np.ndarray | None = None  # last released raw sample (all finite)
        self._released = 0  # raw samples released into the filters so far

    def process(self, chunk: np.ndarray) -> np.ndarray:
        """Feed raw samples (n, channels); return the RMS values completed by them (m, channels)."""
        x = np.asarray(chunk, dtype=np.float64)
        if x.ndim == 1 and self.channels == 1:
            x = x[:, None]
        if x.ndim != 2 or x.shape[1] != self.channels:
            raise InvalidArgumentError(
                f"chunk must have shape (n, {self.channels}), got {np.shape(chunk)}")
        if np.any(np.isinf(x)):
            raise InvalidArgumentError("chunk holds infinite samples")
        buf = np.vstack((self._held, x)) if self._held.shape[0] else x
        cut = self._closed(buf)
        self._held = buf[cut:]
        return self._release(buf[:cut])

    def flush(self) -> np.ndarray:
        """End of the recording: release held samples (a final gap holds the last value)."""
        held, self._held = self._held, np.zeros((0, self.channels))
        return self._release(held)

    def _closed(self, buf: np.ndarray) -> int:
        """Rows of ``buf`` that can be bridged now: up to the last row finite in every channel
        (an open gap longer than the limit is refused at once)."""
        nan = np.isnan(buf).any(axis=1)
        if not nan.any():  # the common case, kept cheap: nothing to hold
            return buf.shape[0]
        finite = np.flatnonzero(~nan)
        cut = int(finite[-1]) + 1 if finite.size else 0
        for c in range(self.channels):
            for a, b in nan_runs(buf[cut:, c]):
                if b - a > self.limit:
                    raise refuse_gap(c, self._released + cut + a, b - a, self.fs, self.limit)
        return cut

    def _release(self, raw: np.ndarray) -> np.ndarray:
        """Bridge, filter and window released raw rows (the last released row anchors a gap
        at their start, as the whole recording would)."""
        if raw.shape[0] == 0:
            return np.zeros((0, self.channels))
        if np.isnan(raw).any():
            anchored = raw if self._last is None else np.vstack((self._last, raw))
            offset = self._released - (anchored.shape[0] - raw.shape[0])
            bridged, _ = bridge_dropouts(anchored, self.fs, self.max_gap, start=offset)
            raw = bridged[anchored.shape[0] - raw.shape[0]:]
        self._last, self._released = raw[-1:].copy(), self._released + raw.shape[0]
        y, self._zi = signal.sosfilt(self.sos, raw, axis=0, zi=self._zi)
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
