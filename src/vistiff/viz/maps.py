"""How physical quantities become pictures in a recording (documented, tested).

* stiffness K (3×3 translational block, SPD, N/m) → an ellipsoid at the TCP whose
  half-axes lie along K's eigenvectors, of length :data:`ELLIPSOID_SCALE`·√λᵢ (1 mm per
  √(N/m): 2500 N/m → 5 cm, 300 N/m → 1.7 cm). A diagonal K gives world-aligned axes;
* force F (N) → an arrow from the TCP of F·:data:`FORCE_SCALE` (1 cm per N);
* torque τ (Nm) → an arrow of τ·:data:`TORQUE_SCALE` (10 cm per Nm).
"""

from __future__ import annotations

import numpy as np

from vistiff.errors import InvalidArgumentError

ELLIPSOID_SCALE = 1e-3  # m per √(N/m)
FORCE_SCALE = 0.01  # m per N
TORQUE_SCALE = 0.1  # m per Nm


def ellipsoid(k: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Half-axes (3,) m and orientation quaternion (x, y, z, w) of stiffness ``k``:
    a diagonal (3,) or a full SPD (3, 3) translational stiffness, N/m."""
    k = np.asarray(k, dtype=np.float64)
    if k.shape == (3,):
        if np.any(k < 0) or not np.all(np.isfinite(k)):
            raise InvalidArgumentError(f"stiffness must be finite and ≥ 0, got {k}")
        return ELLIPSOID_SCALE * np.sqrt(k), np.array([0.0, 0.0, 0.0, 1.0])
    if k.shape != (3, 3) or not np.all(np.isfinite(k)):
        raise InvalidArgumentError(f"stiffness must be (3,) or (3, 3) and finite, got {k.shape}")
    lam, v = np.linalg.eigh(0.5 * (k + k.T))
    if lam[0] < -1e-9 * max(1.0, lam[-1]):
        raise InvalidArgumentError(f"stiffness must be positive semi-definite, eigenvalues {lam}")
    if np.linalg.det(v) < 0:
        v[:, 0] = -v[:, 0]
    return ELLIPSOID_SCALE * np.sqrt(np.maximum(lam, 0.0)), quat_xyzw(v)


def quat_xyzw(r: np.ndarray) -> np.ndarray:
    """Rotation matrix (3, 3) → quaternion (x, y, z, w)."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(r, dtype=np.float64).ravel())
    return np.array([q[1], q[2], q[3], q[0]])


def wxyz_to_xyzw(q: np.ndarray) -> np.ndarray:
    """MuJoCo's (w, x, y, z) quaternions (…, 4) in Rerun's (x, y, z, w) order."""
    q = np.asarray(q, dtype=np.float64)
    return np.concatenate((q[..., 1:], q[..., :1]), axis=-1)
