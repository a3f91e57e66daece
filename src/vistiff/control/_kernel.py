"""The 1 kHz impedance law, compiled with numba.

One call per physics step does everything between "MuJoCo has computed the
kinematics" and "the torques are in ``data.ctrl``": target and stiffness
filtering, damping design, pose error, the wrench, the energy tank, nullspace
projection, torque-rate and torque limits. The Python wrapper
(:class:`vistiff.control.CartesianImpedance`) only calls ``mj_jacSite`` (and
``mj_solveM`` for inertia-aware modes) before it, so the controller costs a
small fraction of a physics step. All state lives in preallocated arrays owned
by the wrapper, with a scratch vector for the per-tick temporaries: in the
default mode a tick allocates nothing (the inertia-aware modes allocate in
LAPACK's eigen-solver and inverse).
"""

from __future__ import annotations

import numpy as np
from numba import njit

# Layout of the state vector ``s``.
X_CMD, Q_CMD, X_D, Q_D = 0, 3, 7, 10
V_D, A_D, W_FF, TAU_PREV, Q_NS = 14, 20, 26, 32, 39
TANK, E_INJ, E_REC, TANK_ON_NOW, DIRTY = 46, 47, 48, 49, 50
ERR, FORCE = 51, 57
STATE_SIZE = 63

# Layout of the parameter vector ``prm``.
A_TARGET, A_STIFF, K_RATE, ZETA, DAMP_INERTIA, SHAPING = 0, 1, 2, 3, 4, 5
K_NS, D_NS, TAU_RATE, TANK_ON, TANK_MAX, TANK_EPS, DT = 6, 7, 8, 9, 10, 11, 12
PARAM_SIZE = 13

# Layers of the (7, 6, 6) matrix stack ``mats``.
K_CMD, K_ACT, DAMP, K_HALF, K_BASE, WORK, LAM = 0, 1, 2, 3, 4, 5, 6
MAT_LAYERS = 7

# Offsets in the scratch vector ``tmp`` (per-tick temporaries, so the tick allocates nothing).
T_QCUR, T_E, T_EDOT, T_F, T_T0, T_Y, T_JT0, T_FV = 0, 4, 10, 16, 22, 29, 35, 41
TMP_SIZE = 47


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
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


@njit(cache=True)
def impedance_tick(
    p: np.ndarray, rmat: np.ndarray, jac: np.ndarray, jminv: np.ndarray, d0: int,
    q: np.ndarray, qdot: np.ndarray, bias: np.ndarray, tau_out: np.ndarray,
    s: np.ndarray, prm: np.ndarray, mats: np.ndarray, tau_max: np.ndarray, tmp: np.ndarray,
) -> None:
    """Run one control tick and write the arm torques (7,) into ``tau_out``.

    Parameters
    ----------
    p, rmat : (3,), (9,)
        TCP position (m) and rotation matrix (row-major), world frame.
    jac : (6, nv)
        TCP Jacobian, rows linear then angular; the arm occupies columns d0..d0+6.
    jminv : (6, nv)
        J M⁻¹ (only read in inertia-aware modes).
    q, qdot, bias : (7,)
        Arm joint positions, velocities and bias forces c(q, q̇) + g(q).
    s, prm : state and parameters, layouts given by the module constants.
    mats : (7, 6, 6)
        Commanded and active (filtered) stiffness, damping, √K cache, the tank's
        passive stiffness, scratch (Λ⁻¹) and Λ, in the order of the layer constants.
    tau_max : (7,)
        Joint torque limits, Nm.
    tmp : (TMP_SIZE,)
        Scratch for the per-tick vectors.
    """
    kcmd, k, dmat = mats[K_CMD], mats[K_ACT], mats[DAMP]
    khalf, kbase, work = mats[K_HALF], mats[K_BASE], mats[WORK]
    lam = mats[LAM]
    qcur, e, edot, f = tmp[T_QCUR:T_E], tmp[T_E:T_EDOT], tmp[T_EDOT:T_F], tmp[T_F:T_T0]
    t0, y, jt0, fvar = tmp[T_T0:T_Y], tmp[T_Y:T_JT0], tmp[T_JT0:T_FV], tmp[T_FV:TMP_SIZE]
    dt = prm[DT]
    # Targets: first-order filter (franka_ros style); the orientation by normalised lerp.
    a = prm[A_TARGET]
    for i in range(3):
        s[X_D + i] += a * (s[X_CMD + i] - s[X_D + i])
    dot = 0.0
    for i in range(4):
        dot += s[Q_D + i] * s[Q_CMD + i]
    sign = 1.0 if dot >= 0.0 else -1.0
    norm = 0.0
    for i in range(4):
        s[Q_D + i] = (1.0 - a) * s[Q_D + i] + a * sign * s[Q_CMD + i]
        norm += s[Q_D + i] * s[Q_D + i]
    norm = np.sqrt(norm)
    for i in range(4):
        s[Q_D + i] /= norm

    # Stiffness: first-order filter; the rate limit scales the whole step, so K stays on
    # the segment between two SPD matrices and therefore SPD (entry-wise clipping would not).
    ak, rate = prm[A_STIFF], prm[K_RATE]
    changed = s[DIRTY] != 0.0
    gap, size = 0.0, 1.0
    for i in range(6):
        for j in range(6):
            gap = max(gap, abs(kcmd[i, j] - k[i, j]))
            size = max(size, abs(kcmd[i, j]))
    if gap > 0.0:
        changed = True
        if gap < 1e-9 * size:  # converged: snap, so the damping stops being redesigned
            k[:, :] = kcmd
        else:
            scale = ak if ak * gap <= rate else rate / gap
            for i in range(6):
                for j in range(6):
                    k[i, j] += scale * (kcmd[i, j] - k[i, j])
    s[DIRTY] = 0.0

    inertial = prm[DAMP_INERTIA] != 0.0 or prm[SHAPING] != 0.0
    if inertial:
        # Λ = (J M⁻¹ Jᵀ)⁻¹, lightly regularised near singularities.
        for i in range(6):
            for j in range(6):
                acc = 0.0
                for c in range(7):
                    acc += jminv[i, d0 + c] * jac[j, d0 + c]
                work[i, j] = acc + (1e-6 if i == j else 0.0)
        work[:, :] = 0.5 * (work + work.T)
        lam[:, :] = np.linalg.inv(work)
    zeta = prm[ZETA]
    if prm[DAMP_INERTIA] != 0.0:
        double_diagonalization(work, k, zeta, dmat)
    elif changed:
        # Unit-mass design: D = 2ζ√K.
        sqrtm_spd(k, khalf)
        for i in range(6):
            for j in range(6):
                dmat[i, j] = 2.0 * zeta * khalf[i, j]

    # Pose error e = x − x_d (position, then rotation vector) and its rate ė = J q̇ − ẋ_d.
    mat2quat(rmat, qcur)
    for i in range(3):
        e[i] = p[i] - s[X_D + i]
    rotation_error(qcur, s[Q_D:Q_D + 4], e, 3)
    for i in range(6):
        acc = 0.0
        for c in range(7):
            acc += jac[i, d0 + c] * qdot[c]
        edot[i] = acc - s[V_D + i]

    # Wrench: F = −K e − D ė + F_ff (+ Λ ẍ_d when shaping the inertia, paper 2 eq. 30).
    for i in range(6):
        acc = s[W_FF + i]
        for j in range(6):
            acc -= k[i, j] * e[j] + dmat[i, j] * edot[j]
        if prm[SHAPING] != 0.0:
            for j in range(6):
                acc += lam[i, j] * s[A_D + j]
        f[i] = acc

    # Power the variable spring K − K_base delivers to the arm, tracked in every mode so
    # that runs with and without the tank compare.
    p_var = 0.0
    p_dis = 0.0
    for i in range(6):
        fv = 0.0
        dd = 0.0
        for j in range(6):
            fv -= (k[i, j] - kbase[i, j]) * e[j]
            dd += dmat[i, j] * edot[j]
        fvar[i] = fv
        p_var += edot[i] * fv
        p_dis += edot[i] * dd
    if prm[TANK_ON] != 0.0:
        # Energy tank (Ferraguti et al. 2013): the variable spring exchanges power with a
        # bounded tank and dissipation refills it; when it would run dry the variable spring
        # is switched off, so the controlled system stays passive.
        level = s[TANK]
        if level - p_var * dt < prm[TANK_EPS]:
            for i in range(6):
                f[i] -= fvar[i]
            s[TANK_ON_NOW] = 0.0
        else:
            # Energy the spring gives back beyond T̄ is dissipated, never stored.
            level = min(level - p_var * dt, prm[TANK_MAX])
            s[E_INJ] += p_var * dt
            s[TANK_ON_NOW] = 1.0
        if level < prm[TANK_MAX]:
            gain = min(max(p_dis, 0.0) * dt, prm[TANK_MAX] - level)
            level += gain
            s[E_REC] += gain
        s[TANK] = level
    else:
        s[E_INJ] += p_var * dt
    for i in range(6):
        s[ERR + i] = e[i]
        s[FORCE + i] = f[i]

    # Nullspace posture torque, projected so it produces no TCP wrench.
    for c in range(7):
        t0[c] = prm[K_NS] * (s[Q_NS + c] - q[c]) - prm[D_NS] * qdot[c]
    if inertial:
        # Dynamically consistent: N = I − Jᵀ Λ J M⁻¹.
        for i in range(6):
            acc = 0.0
            for c in range(7):
                acc += jminv[i, d0 + c] * t0[c]
            jt0[i] = acc
        for i in range(6):
            acc = 0.0
            for j in range(6):
                acc += lam[i, j] * jt0[j]
            y[i] = acc
    else:
        # franka_ros: N = I − Jᵀ (J Jᵀ)⁻¹ J.
        jjt = work
        for i in range(6):
            acc = 0.0
            for c in range(7):
                acc += jac[i, d0 + c] * t0[c]
            jt0[i] = acc
            for j in range(6):
                acc = 0.0
                for c in range(7):
                    acc += jac[i, d0 + c] * jac[j, d0 + c]
                jjt[i, j] = acc + (1e-6 if i == j else 0.0)
        cholesky_solve(jjt, jt0, y)

    r = prm[TAU_RATE]
    for c in range(7):
        tau = bias[c] + t0[c]
        for i in range(6):
            tau += jac[i, d0 + c] * (f[i] - y[i])
        prev = s[TAU_PREV + c]
        tau = min(max(tau, prev - r), prev + r)
        tau = min(max(tau, -tau_max[c]), tau_max[c])
        tau_out[c] = tau
        s[TAU_PREV + c] = tau
