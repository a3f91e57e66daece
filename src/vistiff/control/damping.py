"""Damping design from stiffness: the reference (NumPy) versions of the kernel's laws."""

from __future__ import annotations

import numpy as np


def sqrtm_spd(a: np.ndarray) -> np.ndarray:
    """Principal square root of a symmetric positive semi-definite matrix (n, n)."""
    w, v = np.linalg.eigh(0.5 * (a + a.T))
    return (v * np.sqrt(np.clip(w, 0.0, None))) @ v.T


def unit_mass_damping(stiffness: np.ndarray, zeta: float = 1.0) -> np.ndarray:
    """D = 2ζ√K (n, n): critical damping for ζ = 1 if the apparent mass were identity."""
    return 2.0 * zeta * sqrtm_spd(np.asarray(stiffness, dtype=float))


def factorization_damping(stiffness: np.ndarray, inertia: np.ndarray,
                          zeta: float = 1.0) -> np.ndarray:
    """D = ζ(Λ½K½ + K½Λ½) (n, n) (Albu-Schäffer et al., ICRA 2003).

    With the task-space inertia Λ = (J M⁻¹ Jᵀ)⁻¹ it gives damping ratio ζ along
    every axis whenever Λ and K commute, and close to it otherwise.
    """
    kh, lh = sqrtm_spd(np.asarray(stiffness, float)), sqrtm_spd(np.asarray(inertia, float))
    return zeta * (lh @ kh + kh @ lh)
