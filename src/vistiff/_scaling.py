"""Normalised actions in [−1, 1] onto physical ranges: the one mapping every learner uses."""

from __future__ import annotations

import numpy as np


def unit_to_range(u: np.ndarray | float, low: np.ndarray | float,
                  high: np.ndarray | float) -> np.ndarray:
    """Map ``u`` in [−1, 1] linearly onto [low, high]: low + (u + 1)/2 · (high − low).

    Parameters
    ----------
    u : array_like
        Normalised values (not clipped here; callers clip where the action space may be
        exceeded).
    low, high : array_like
        Range ends, broadcast against ``u``, in the physical unit (m, N/m, Nm/rad, …).

    Returns
    -------
    ndarray
        The mapped values, shape of the broadcast.
    """
    return low + (np.asarray(u, dtype=np.float64) + 1.0) / 2.0 * (np.asarray(high) - low)


def range_to_unit(x: np.ndarray | float, low: np.ndarray | float,
                  high: np.ndarray | float) -> np.ndarray:
    """The inverse of :func:`unit_to_range`: 2(x − low)/(high − low) − 1, clipped to [−1, 1].

    Parameters
    ----------
    x : array_like
        Physical values (m, N/m, …).
    low, high : array_like
        Range ends, broadcast against ``x``; high > low.

    Returns
    -------
    ndarray
        Normalised values in [−1, 1].
    """
    u = 2.0 * (np.asarray(x, dtype=np.float64) - low) / (np.asarray(high) - low) - 1.0
    return np.clip(u, -1.0, 1.0)
