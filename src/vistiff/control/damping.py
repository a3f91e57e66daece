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


def double_diagonalization_damping(stiffness: np.ndarray, inertia: np.ndarray,
                                   zeta: float = 1.0) -> np.ndarray:
    """Inertia-aware damping D (n, n) by double diagonalisation (Albu-Schäffer et al. 2003).

    With Λ = Q Qᵀ and K = Q diag(kᵢ) Qᵀ, D = Q diag(2ζ√kᵢ) Qᵀ: each mode of
    Λẍ + Dẋ + Kx = 0 gets damping ratio ζ, and D is PSD for any PSD K.

    Parameters
    ----------
    stiffness : (n, n) SPD (or PSD) matrix, N/m and Nm/rad.
    inertia : (n, n) SPD task-space inertia Λ, kg and kg m².
    zeta : float
        Damping ratio.
    """
    lam = 0.5 * (np.asarray(inertia, float) + np.asarray(inertia, float).T)
    chol = np.linalg.cholesky(lam)  # Λ = L Lᵀ
    inv = np.linalg.inv(chol)
    w, u = np.linalg.eigh(inv @ np.asarray(stiffness, float) @ inv.T)
    q = chol @ u
    return (q * (2.0 * zeta * np.sqrt(np.clip(w, 0.0, None)))) @ q.T
