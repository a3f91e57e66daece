"""Checks for demonstrations: time stamps and samples."""

from __future__ import annotations

import numpy as np

from vistiff._checks import finite_array
from vistiff.errors import InvalidArgumentError


def demo(t: np.ndarray, y: np.ndarray, n_dims: int) -> tuple[np.ndarray, np.ndarray]:
    """Validate a demonstration: ``t`` (T,) strictly increasing, ``y`` (T, n_dims), T ≥ 3."""
    t = np.asarray(t, dtype=np.float64)
    y = np.asarray(y, dtype=np.float64)
    if y.ndim == 1 and n_dims == 1:
        y = y[:, None]
    if t.ndim != 1 or t.shape[0] < 3:
        raise InvalidArgumentError(
            f"t must be a 1-D array of at least 3 samples, got shape {t.shape}")
    if y.shape != (t.shape[0], n_dims):
        raise InvalidArgumentError(
            f"y must have shape (len(t), n_dims) = ({t.shape[0]}, {n_dims}), got {y.shape}")
    t = finite_array("t", t, (t.shape,))
    y = finite_array("y", y, (y.shape,))
    if np.any(np.diff(t) <= 0):
        raise InvalidArgumentError("t must be strictly increasing")
    return t, y
