"""Short sensor dropouts (NaN gaps) in real recordings: bridge the short ones, refuse the rest.

Wireless sEMG systems lose packets: a recording then holds runs of NaN of a few tens of
milliseconds. A run of at most ``max_gap`` seconds is bridged by linear interpolation
between the finite samples around it (a run at the start or end holds the nearest finite
sample); a longer run is refused with a :class:`vistiff.errors.DropoutError` that says
where it is, because an activation made up over that long is not a measurement.
"""

from __future__ import annotations

import warnings

import numpy as np

from vistiff._checks import finite_scalar
from vistiff.errors import DropoutError, DropoutWarning, InvalidArgumentError

MAX_GAP = 0.1  # s: the longest dropout bridged


def nan_runs(column: np.ndarray) -> list[tuple[int, int]]:
    """``(start, stop)`` of each run of NaN in a (T,) array, ``stop`` exclusive."""
    nan = np.isnan(column).astype(np.int8)
    edges = np.diff(np.concatenate(([0], nan, [0])))
    return list(zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(),
                    strict=True))


def max_gap_samples(fs: float, max_gap: float) -> int:
    """Longest bridged run in samples: ``⌊max_gap · fs⌋`` (a 100 ms limit at 2 kHz is 200)."""
    fs = finite_scalar("fs", fs, 0.0, np.inf, low_open=True)
    max_gap = finite_scalar("max_gap", max_gap, 0.0, np.inf)
    return int(np.floor(max_gap * fs + 1e-9))


def refuse_gap(channel: int, start: int, length: int, fs: float, limit: int) -> DropoutError:
    """The error for a run of ``length`` NaN samples starting at sample ``start``."""
    return DropoutError(
        f"channel {channel} has a dropout of {length} samples ({length / fs * 1e3:.1f} ms) "
        f"starting at sample {start} (t = {start / fs:.4f} s); at most {limit} samples "
        f"({limit / fs * 1e3:.1f} ms) are bridged", channel, start, start / fs, length)


def bridge_dropouts(raw: np.ndarray, fs: float, max_gap: float = MAX_GAP,
                    start: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Fill NaN gaps of at most ``max_gap`` seconds by linear interpolation, per channel.

    Parameters
    ----------
    raw : (T,) or (T, channels) array
        Samples; NaN marks a dropout. Infinite values are refused.
    fs : float
        Sampling rate, Hz.
    max_gap : float
        Longest gap bridged, s (default 0.1).
    start : int
        Index of ``raw[0]`` in the whole recording, for the messages (a stream's offset).

    Returns
    -------
    bridged : ndarray, same shape as ``raw``
        ``raw`` with the gaps filled.
    mask : bool ndarray, same shape as ``raw``
        True where a sample was bridged.

    Raises
    ------
    DropoutError
        If a gap is longer than ``max_gap`` (the message and attributes say where).

    Warns
    -----
    DropoutWarning
        If any sample was bridged.
    """
    x = np.array(raw, dtype=np.float64)
    if np.any(np.isinf(x)):
        raise InvalidArgumentError("raw holds infinite samples; only NaN dropouts are bridged")
    limit = max_gap_samples(fs, max_gap)
    mask = np.isnan(x)
    if not mask.any():
        return x, mask
    cols = x.reshape(x.shape[0], -1)  # a view: filling it fills x
    idx = np.arange(x.shape[0])
    n_runs = 0
    for c in range(cols.shape[1]):
        runs = nan_runs(cols[:, c])
        for a, b in runs:
            if b - a > limit or b - a == x.shape[0]:
                raise refuse_gap(c, start + a, b - a, fs, limit)
        good = ~np.isnan(cols[:, c])
        # np.interp holds the end values: the rule for a gap at the start or the end
        cols[~good, c] = np.interp(idx[~good], idx[good], cols[good, c])
        n_runs += len(runs)
    warnings.warn(f"bridged {n_runs} dropout(s), {int(mask.sum())} sample(s) in all, by "
                  f"linear interpolation (gaps ≤ {limit} samples)", DropoutWarning, stacklevel=2)
    return x, mask
