"""Stiffness from demonstration variability: the comparison method of the teleoperation paper.

Where demonstrations agree the motion matters and the robot should be stiff;
where they vary it may be compliant (Calinon et al. 2010; Kronander & Billard).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from vistiff._checks import finite_scalar
from vistiff.errors import InvalidArgumentError


def phase_align(demos: Sequence[np.ndarray], n_samples: int = 200) -> np.ndarray:
    """Resample demonstrations (each (T_i, d), one cycle or one motion) to a common phase.

    Returns
    -------
    ndarray, shape (n_demos, n_samples, d)
    """
    if len(demos) < 2:
        raise InvalidArgumentError(f"demos must hold at least 2 demonstrations, got {len(demos)}")
    arrays = []
    for i, d in enumerate(demos):
        a = np.asarray(d, dtype=np.float64)
        if a.ndim == 1:
            a = a[:, None]
        if a.ndim != 2 or a.shape[0] < 2:
            raise InvalidArgumentError(
                f"demos[{i}] must be a (T, d) array with T ≥ 2, got shape {a.shape}")
        if not np.all(np.isfinite(a)):
            raise InvalidArgumentError(f"demos[{i}] holds NaN or inf")
        arrays.append(a)
    dims = {a.shape[1] for a in arrays}
    if len(dims) != 1:
        raise InvalidArgumentError(f"demos must all have the same width d, got {sorted(dims)}")
    grid = np.linspace(0.0, 1.0, n_samples)
    return np.stack([
        np.column_stack([np.interp(grid, np.linspace(0.0, 1.0, a.shape[0]), a[:, j])
                         for j in range(a.shape[1])])
        for a in arrays
    ])


def variability_stiffness(demos: Sequence[np.ndarray], k_min: float, k_max: float,
                          n_samples: int = 200, eps: float = 1e-8) -> np.ndarray:
    """Stiffness (n_samples, d) from the inverse across-demonstration variance.

    Per channel, k = k_min + (k_max − k_min)·σ²_ref/σ² (Calinon et al. 2010's
    K ∝ Σ⁻¹, scaled into the range): where the demonstrations agree most the
    stiffness is k_max, twice that variance gives half the span. σ² is floored
    at its 10th percentile along the phase (plus ``eps``), so a few
    near-identical samples (e.g. at a contact) do not squash the rest to k_min.

    Parameters
    ----------
    demos : sequence of (T_i, d) arrays
        Phase-alignable demonstrations (each spans the same cycle).
    k_min, k_max : float
        Stiffness range, N/m (0 ≤ k_min ≤ k_max).
    n_samples : int
        Phase samples of the result.
    """
    k_min = finite_scalar("k_min", k_min, 0.0)
    k_max = finite_scalar("k_max", k_max, 0.0)
    if k_min > k_max:
        raise InvalidArgumentError(f"k_min must not exceed k_max, got {k_min} > {k_max}")
    aligned = phase_align(demos, n_samples)
    var = aligned.var(axis=0)
    floor = np.percentile(var, 10, axis=0) + eps
    ratio = floor / np.maximum(var, floor)  # σ²_ref/σ² in (0, 1]
    return k_min + ratio * (k_max - k_min)
