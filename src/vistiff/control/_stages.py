"""The stages of one impedance tick, each a small compiled function with explicit inputs.

In the order :func:`vistiff.control._kernel.impedance_tick` calls them, as in franka_ros'
``cartesian_impedance_example_controller.cpp``:

1. :func:`filter_targets` and :func:`filter_stiffness`: first-order filters per tick;
2. :func:`task_inertia` (inertia-aware modes) and :func:`design_damping`;
3. :func:`pose_error` and :func:`impedance_wrench`: F = −K e − D ė + F_ff (+ Λ ẍ_d);
4. :func:`variable_spring_power` and :func:`tank_step`: passivity of the varying K;
5. :func:`nullspace_torque`: the posture torque and its task-space component;
6. :func:`joint_torque`, :func:`saturate_torque_rate`, :func:`limit_torque`.

Each one has a NumPy reference in ``tests/test_control_stages.py``. Vectors are float64
arrays; (6,) vectors are linear then angular, in the world frame; ``d0`` is the arm's
first column in the (6, nv) Jacobians.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from vistiff.control._cache import CACHE
from vistiff.control._linalg import (
    cholesky_solve,
    double_diagonalization,
    mat2quat,
    rotation_error,
    sqrtm_spd,
)

#: Regularisation added to J M⁻¹ Jᵀ and J Jᵀ before inverting them near singularities.
SINGULAR_EPS = 1e-6
#: Relative stiffness gap below which the filtered K snaps to the command, so that the
#: damping stops being redesigned once the filter has converged.
SNAP_TOLERANCE = 1e-9


@njit(cache=CACHE, inline="always")
def filter_targets(alpha: float, x_cmd: np.ndarray, q_cmd: np.ndarray, x_d: np.ndarray,
                   q_d: np.ndarray) -> None:
    """x_d ← x_d + α(x_cmd − x_d); q_d ← normalised lerp towards q_cmd on the short arc."""
    for i in range(3):
        x_d[i] += alpha * (x_cmd[i] - x_d[i])
    dot = 0.0
    for i in range(4):
        dot += q_d[i] * q_cmd[i]
    sign = 1.0 if dot >= 0.0 else -1.0
    norm = 0.0
    for i in range(4):
        q_d[i] = (1.0 - alpha) * q_d[i] + alpha * sign * q_cmd[i]
        norm += q_d[i] * q_d[i]
    norm = np.sqrt(norm)
    for i in range(4):
        q_d[i] /= norm


@njit(cache=CACHE, inline="always")
def filter_stiffness(alpha: float, max_step: float, k_cmd: np.ndarray, k: np.ndarray) -> bool:
    """Move the active stiffness ``k`` (6, 6) towards ``k_cmd``; True if it changed.

    The step is α of the gap, scaled down as a whole so that no entry moves by more
    than ``max_step`` (N/m per tick): K stays on the segment between two SPD matrices
    and therefore SPD, which entry-wise clipping would not guarantee.
    """
    gap, size = 0.0, 1.0
    for i in range(6):
        for j in range(6):
            gap = max(gap, abs(k_cmd[i, j] - k[i, j]))
            size = max(size, abs(k_cmd[i, j]))
    if gap > 0.0:
        if gap < SNAP_TOLERANCE * size:
            for i in range(6):
                for j in range(6):
                    k[i, j] = k_cmd[i, j]
        else:
            scale = alpha if alpha * gap <= max_step else max_step / gap
            for i in range(6):
                for j in range(6):
                    k[i, j] += scale * (k_cmd[i, j] - k[i, j])
    return gap > 0.0


@njit(cache=CACHE)
def task_inertia(jac: np.ndarray, jminv: np.ndarray, d0: int, lam_inv: np.ndarray,
                 lam: np.ndarray) -> None:
    """Λ⁻¹ = J M⁻¹ Jᵀ (regularised, symmetrised) into ``lam_inv`` and Λ into ``lam``."""
    arm_gram(jminv, jac, d0, lam_inv)
    lam_inv[:, :] = 0.5 * (lam_inv + lam_inv.T)
    lam[:, :] = np.linalg.inv(lam_inv)


@njit(cache=CACHE, inline="always")
def design_damping(k: np.ndarray, lam_inv: np.ndarray, zeta: float, inertia_aware: bool,
                   k_changed: bool, k_sqrt: np.ndarray, damping: np.ndarray) -> None:
    """Damping D (6, 6) for stiffness K and ratio ζ.

    Inertia-aware: double diagonalisation of Λ and K, every tick (Λ moves with q).
    Unit mass: D = 2ζ√K, only when K or ζ changed (√K is cached in ``k_sqrt``).
    """
    if inertia_aware:
        double_diagonalization(lam_inv, k, zeta, damping)
    elif k_changed:
        sqrtm_spd(k, k_sqrt)
        for i in range(6):
            for j in range(6):
                damping[i, j] = 2.0 * zeta * k_sqrt[i, j]


@njit(cache=CACHE, inline="always")
def pose_error(p: np.ndarray, rmat: np.ndarray, x_d: np.ndarray, q_d: np.ndarray,
               jac: np.ndarray, qdot: np.ndarray, d0: int, v_d: np.ndarray,
               q_tcp: np.ndarray, e: np.ndarray, e_dot: np.ndarray) -> None:
    """e = x − x_d (m, then rotation vector rad) and ė = J q̇ − ẋ_d, from the TCP pose.

    ``p`` (3,) and ``rmat`` (9,, row-major) are the measured TCP position and rotation;
    ``q_tcp`` (4,) receives its quaternion.
    """
    mat2quat(rmat, q_tcp)
    for i in range(3):
        e[i] = p[i] - x_d[i]
    rotation_error(q_tcp, q_d, e, 3)
    for i in range(6):
        acc = 0.0
        for c in range(7):
            acc += jac[i, d0 + c] * qdot[c]
        e_dot[i] = acc - v_d[i]


@njit(cache=CACHE, inline="always")
def impedance_wrench(k: np.ndarray, damping: np.ndarray, e: np.ndarray, e_dot: np.ndarray,
                     w_ff: np.ndarray, shaping: bool, lam: np.ndarray, a_d: np.ndarray,
                     f: np.ndarray) -> None:
    """F = −K e − D ė + F_ff, plus Λ ẍ_d with ``shaping`` (sEMG paper, eq. 30); N and Nm."""
    for i in range(6):
        acc = w_ff[i]
        for j in range(6):
            acc -= k[i, j] * e[j] + damping[i, j] * e_dot[j]
        if shaping:
            for j in range(6):
                acc += lam[i, j] * a_d[j]
        f[i] = acc


@njit(cache=CACHE, inline="always")
def variable_spring_power(k: np.ndarray, k_base: np.ndarray, damping: np.ndarray,
                          e: np.ndarray, e_dot: np.ndarray,
                          f_var: np.ndarray) -> tuple[float, float]:
    """Power (W) the variable spring K − K_base delivers and the damper dissipates.

    Writes the variable spring's wrench −(K − K_base) e into ``f_var``; returns
    (ėᵀ f_var, ėᵀ D ė).
    """
    p_var = 0.0
    p_dis = 0.0
    for i in range(6):
        fv = 0.0
        dd = 0.0
        for j in range(6):
            fv -= (k[i, j] - k_base[i, j]) * e[j]
            dd += damping[i, j] * e_dot[j]
        f_var[i] = fv
        p_var += e_dot[i] * fv
        p_dis += e_dot[i] * dd
    return p_var, p_dis


@njit(cache=CACHE, inline="always")
def tank_step(level: float, p_var: float, p_dis: float, dt: float, capacity: float,
              threshold: float) -> tuple[float, bool, float, float]:
    """One tick of the energy tank (Ferraguti et al. 2013).

    The variable spring draws ``p_var`` (W) from a tank of ``capacity`` J; where that
    would leave less than ``threshold`` J it is switched off for this tick. Energy the
    spring gives back beyond the capacity is dissipated, never stored; the damper's
    dissipation ``p_dis`` (W) refills the tank.

    Returns
    -------
    level : float
        The new tank level, J.
    spring_on : bool
        Whether the variable spring acts this tick.
    injected, recovered : float
        Energy the spring delivered and the damper returned this tick, J.
    """
    injected = 0.0
    spring_on = level - p_var * dt >= threshold
    if spring_on:
        level = min(level - p_var * dt, capacity)
        injected = p_var * dt
    recovered = 0.0
    if level < capacity:
        recovered = min(max(p_dis, 0.0) * dt, capacity - level)
        level += recovered
    return level, spring_on, injected, recovered


@njit(cache=CACHE, inline="always")
def arm_product(m: np.ndarray, d0: int, v: np.ndarray, out: np.ndarray) -> None:
    """out (6,) = m[:, d0:d0 + 7] @ v (7,): a (6, nv) Jacobian-like matrix on the arm's joints."""
    for i in range(6):
        acc = 0.0
        for c in range(7):
            acc += m[i, d0 + c] * v[c]
        out[i] = acc


@njit(cache=CACHE, inline="always")
def arm_gram(a: np.ndarray, b: np.ndarray, d0: int, out: np.ndarray) -> None:
    """out (6, 6) = a[:, arm] b[:, arm]ᵀ + ε I: J M⁻¹ Jᵀ or J Jᵀ, regularised near
    singularities (``a``, ``b`` (6, nv), the arm's 7 columns from ``d0``)."""
    for i in range(6):
        for j in range(6):
            acc = 0.0
            for c in range(7):
                acc += a[i, d0 + c] * b[j, d0 + c]
            out[i, j] = acc + (SINGULAR_EPS if i == j else 0.0)


@njit(cache=CACHE, inline="always")
def nullspace_torque(k_ns: float, d_ns: float, q_ns: np.ndarray, q: np.ndarray,
                     qdot: np.ndarray, jac: np.ndarray, jminv: np.ndarray, d0: int,
                     dynamic: bool, lam: np.ndarray, jjt: np.ndarray, jt: np.ndarray,
                     tau_ns: np.ndarray, y: np.ndarray) -> None:
    """Posture torque τ₀ = k(q_ns − q) − d q̇ (7,) and its task-space part y (6,).

    The projected torque N τ₀ = τ₀ − Jᵀ y produces no TCP wrench. ``dynamic``: the
    dynamically consistent N = I − Jᵀ Λ J M⁻¹ (y = Λ J M⁻¹ τ₀); otherwise franka_ros'
    N = I − Jᵀ (J Jᵀ)⁻¹ J (y solves J Jᵀ y = J τ₀; ``jjt`` is overwritten).
    """
    for c in range(7):
        tau_ns[c] = k_ns * (q_ns[c] - q[c]) - d_ns * qdot[c]
    if dynamic:
        arm_product(jminv, d0, tau_ns, jt)
        for i in range(6):
            acc = 0.0
            for j in range(6):
                acc += lam[i, j] * jt[j]
            y[i] = acc
    else:
        arm_product(jac, d0, tau_ns, jt)
        arm_gram(jac, jac, d0, jjt)
        cholesky_solve(jjt, jt, y)


@njit(cache=CACHE, inline="always")
def joint_torque(bias: np.ndarray, tau_ns: np.ndarray, jac: np.ndarray, d0: int,
                 f: np.ndarray, y: np.ndarray, tau: np.ndarray) -> None:
    """τ = c(q, q̇) + g(q) + τ₀ + Jᵀ(F − y): the law before any limit, (7,) Nm."""
    for c in range(7):
        acc = bias[c] + tau_ns[c]
        for i in range(6):
            acc += jac[i, d0 + c] * (f[i] - y[i])
        tau[c] = acc


@njit(cache=CACHE, inline="always")
def saturate_torque_rate(tau: np.ndarray, tau_prev: np.ndarray, max_step: float) -> None:
    """Clip every τᵢ to within ``max_step`` Nm of the last tick's value.

    franka_ros' ``saturateTorqueRate``: the Panda rejects torque steps above 1 Nm/ms.
    """
    for c in range(tau.shape[0]):
        tau[c] = min(max(tau[c], tau_prev[c] - max_step), tau_prev[c] + max_step)


@njit(cache=CACHE, inline="always")
def limit_torque(tau: np.ndarray, tau_max: np.ndarray) -> None:
    """Clip every τᵢ to ±``tau_max[i]`` Nm, the motors' limits."""
    for c in range(tau.shape[0]):
        tau[c] = min(max(tau[c], -tau_max[c]), tau_max[c])
