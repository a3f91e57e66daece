"""Stiffness and motion calibration (sEMG paper §2.1.2-2.1.3)."""

from __future__ import annotations

import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff.errors import InvalidArgumentError


def antagonist_activation(a: np.ndarray, baseline: np.ndarray | None = None) -> np.ndarray:
    """Co-contraction a(t) = ½ Σᵢ max(aᵢ(t) − aᵢ(0), 0) of an antagonist pair (or more).

    Parameters
    ----------
    a : (T, n) array
        Normalised activations of the muscles (1 = MVC).
    baseline : (n,) array, optional
        Pre-contact activations aᵢ(0); default the first sample.
    """
    a = np.asarray(a, dtype=np.float64)
    if a.ndim != 2 or a.shape[0] < 1 or a.shape[1] < 2:
        raise InvalidArgumentError(f"a must be (T, n ≥ 2) muscle activations, got {a.shape}")
    base = a[0] if baseline is None else finite_array("baseline", baseline, ((a.shape[1],),))
    if not np.all(np.isfinite(a)):
        raise InvalidArgumentError("a holds NaN or inf")
    return 0.5 * np.maximum(a - base, 0.0).sum(axis=1)


def stiffness_from_activation(a: np.ndarray, k_min: float, k_max: float) -> np.ndarray:
    """k = k_min + a·(k_max − k_min), a clipped to [0, 1] (N/m)."""
    k_min = finite_scalar("k_min", k_min, 0.0)
    k_max = finite_scalar("k_max", k_max, 0.0)
    if k_min > k_max:
        raise InvalidArgumentError(f"k_min must not exceed k_max, got {k_min} > {k_max}")
    return k_min + np.clip(np.asarray(a, dtype=np.float64), 0.0, 1.0) * (k_max - k_min)


def stiffness_matrix(k: np.ndarray, eigenvectors: np.ndarray | None = None) -> np.ndarray:
    """K = V diag(k) Vᵀ (3, 3) from principal stiffnesses k (3,) and orthonormal V (3, 3)."""
    k = finite_array("k", k, ((3,),))
    v = np.eye(3) if eigenvectors is None else finite_array("eigenvectors", eigenvectors,
                                                            ((3, 3),))
    if not np.allclose(v.T @ v, np.eye(3), atol=1e-8):
        raise InvalidArgumentError("eigenvectors must be orthonormal (a rotation)")
    return v @ np.diag(k) @ v.T


class MotionCalibration:
    """SE(3) map from the tutor's frame to the robot's, fitted from corresponding points.

    ``fit`` solves the rotation R and translation p minimising Σ‖R·hᵢ + p − rᵢ‖²
    (Kabsch); ``apply`` maps tutor positions; ``relative`` maps motion relative
    to the initial poses (the paper's teleoperation mapping).
    """

    def __init__(self) -> None:
        self.R, self.p = np.eye(3), np.zeros(3)

    def fit(self, tutor: np.ndarray, robot: np.ndarray) -> MotionCalibration:
        """Fit from (n ≥ 3, 3) corresponding, non-collinear points in both frames (m)."""
        h = np.asarray(tutor, dtype=np.float64)
        r = np.asarray(robot, dtype=np.float64)
        if h.shape != r.shape or h.ndim != 2 or h.shape[1] != 3 or h.shape[0] < 3:
            raise InvalidArgumentError(
                f"tutor and robot must both be (n ≥ 3, 3) points, got {h.shape}, {r.shape}")
        if not (np.all(np.isfinite(h)) and np.all(np.isfinite(r))):
            raise InvalidArgumentError("calibration points must be finite")
        hc, rc = h - h.mean(axis=0), r - r.mean(axis=0)
        if np.linalg.matrix_rank(hc, tol=1e-9) < 2:
            raise InvalidArgumentError("calibration points must not be collinear")
        u, _, vt = np.linalg.svd(hc.T @ rc)
        d = np.sign(np.linalg.det(vt.T @ u.T))
        self.R = vt.T @ np.diag([1.0, 1.0, d]) @ u.T
        self.p = r.mean(axis=0) - self.R @ h.mean(axis=0)
        return self

    def apply(self, points: np.ndarray) -> np.ndarray:
        """Tutor-frame points (…, 3) in the robot frame."""
        return np.asarray(points, dtype=np.float64) @ self.R.T + self.p

    def relative(self, tutor_now: np.ndarray, tutor_start: np.ndarray,
                 robot_start: np.ndarray) -> np.ndarray:
        """Robot target for a tutor motion since ``tutor_start``, from ``robot_start`` (3,)."""
        return robot_start + (np.asarray(tutor_now) - np.asarray(tutor_start)) @ self.R.T
