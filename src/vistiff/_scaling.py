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
