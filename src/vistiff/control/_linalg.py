"""Compiled 6-D linear algebra and rotations for the 1 kHz tick (no allocation on the fast path).

Each function has an independent reference that the tests compare it with: MuJoCo's
``mju_mat2Quat`` and ``mju_subQuat``, ``scipy.linalg.sqrtm``, the NumPy designs in
:mod:`vistiff.control.damping` and ``numpy.linalg.solve``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vistiff.control._cache import CACHE


@njit(cache=CACHE, inline="always")
def mat2quat(r: np.ndarray, q: np.ndarray) -> None:
    """Rotation matrix (9,) row-major -> unit quaternion (4,) w-x-y-z (Shepperd)."""
    tr = r[0] + r[4] + r[8]
    if tr > 0.0:
        t = np.sqrt(tr + 1.0) * 2.0
        q[0] = 0.25 * t
        q[1] = (r[7] - r[5]) / t
        q[2] = (r[2] - r[6]) / t
        q[3] = (r[3] - r[1]) / t
    elif r[0] > r[4] and r[0] > r[8]:
        t = np.sqrt(1.0 + r[0] - r[4] - r[8]) * 2.0
        q[0] = (r[7] - r[5]) / t
        q[1] = 0.25 * t
        q[2] = (r[1] + r[3]) / t
        q[3] = (r[2] + r[6]) / t
    elif r[4] > r[8]:
        t = np.sqrt(1.0 + r[4] - r[0] - r[8]) * 2.0
        q[0] = (r[2] - r[6]) / t
        q[1] = (r[1] + r[3]) / t
        q[2] = 0.25 * t
        q[3] = (r[5] + r[7]) / t
    else:
        t = np.sqrt(1.0 + r[8] - r[0] - r[4]) * 2.0
        q[0] = (r[3] - r[1]) / t
        q[1] = (r[2] + r[6]) / t
        q[2] = (r[5] + r[7]) / t
        q[3] = 0.25 * t


@njit(cache=CACHE, inline="always")
def rotation_error(q: np.ndarray, qd: np.ndarray, out: np.ndarray, o: int) -> None:
    """Rotation vector (world frame, rad) taking orientation ``qd`` to ``q``, into out[o:o+3].

    It is the log map of q ⊗ qd⁻¹, taken on the short arc, so the restoring
    torque −K·e is exact for any angle below π, not only for small ones.
    """
    w = q[0] * qd[0] + q[1] * qd[1] + q[2] * qd[2] + q[3] * qd[3]
    x = -q[0] * qd[1] + q[1] * qd[0] - q[2] * qd[3] + q[3] * qd[2]
    y = -q[0] * qd[2] + q[2] * qd[0] - q[3] * qd[1] + q[1] * qd[3]
    z = -q[0] * qd[3] + q[3] * qd[0] - q[1] * qd[2] + q[2] * qd[1]
    if w < 0.0:
        w, x, y, z = -w, -x, -y, -z
    n = np.sqrt(x * x + y * y + z * z)
    scale = 2.0 * np.arctan2(n, w) / n if n > 1e-12 else 2.0
    out[o], out[o + 1], out[o + 2] = scale * x, scale * y, scale * z


@njit(cache=CACHE)
def sqrtm_spd(a: np.ndarray, out: np.ndarray) -> None:
    """Principal square root of a symmetric PSD (6, 6) matrix; diagonal fast path."""
    diagonal = True
    for i in range(6):
        for j in range(6):
            if i != j and a[i, j] != 0.0:
                diagonal = False
    if diagonal:
        out[:, :] = 0.0
        for i in range(6):
            out[i, i] = np.sqrt(max(a[i, i], 0.0))
        return
    w, v = np.linalg.eigh(a)
    for i in range(6):
        for j in range(6):
            acc = 0.0
            for k in range(6):
                acc += v[i, k] * np.sqrt(max(w[k], 0.0)) * v[j, k]
            out[i, j] = acc


@njit(cache=CACHE)
def double_diagonalization(lam_inv: np.ndarray, k: np.ndarray, zeta: float,
                           out: np.ndarray) -> None:
    """Inertia-aware damping (Albu-Schäffer et al. 2003), written into ``out`` (6, 6).

    With Λ = Q Qᵀ and K = Q diag(kᵢ) Qᵀ, D = Q diag(2ζ√kᵢ) Qᵀ: every modal
    direction of the mass-spring system gets damping ratio ζ, and D is PSD for
    any PSD K (zero-stiffness axes included). Computed from Λ⁻¹ = R Rᵀ:
    Q = R⁻ᵀU where Rᵀ K R = U diag(kᵢ) Uᵀ.
    """
    r = np.linalg.cholesky(lam_inv)
    rt = np.ascontiguousarray(r.T)
    w, u = np.linalg.eigh(rt @ k @ r)
    q = np.linalg.solve(rt, u)
    for i in range(6):
        for j in range(6):
            acc = 0.0
            for c in range(6):
                acc += q[i, c] * 2.0 * zeta * np.sqrt(max(w[c], 0.0)) * q[j, c]
            out[i, j] = acc


@njit(cache=CACHE, inline="always")
def cholesky_solve(a: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:
    """Solve a x = b for SPD a (6, 6), overwriting a with its Cholesky factor."""
    n = 6
    for j in range(n):
        acc = a[j, j]
        for k in range(j):
            acc -= a[j, k] * a[j, k]
        a[j, j] = np.sqrt(acc)
        for i in range(j + 1, n):
            acc = a[i, j]
            for k in range(j):
                acc -= a[i, k] * a[j, k]
            a[i, j] = acc / a[j, j]
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= a[i, k] * x[k]
        x[i] = acc / a[i, i]
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, n):
            acc -= a[k, i] * x[k]
        x[i] = acc / a[i, i]
