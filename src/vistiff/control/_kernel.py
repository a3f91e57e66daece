"""The 1 kHz impedance law, compiled with numba: one call per physics step.

:func:`impedance_tick` does everything between "MuJoCo has computed the kinematics"
and "the torques are in ``data.ctrl``", as a sequence of the named stages of
:mod:`vistiff.control._stages`. Its only argument is the :class:`KernelArgs` tuple that
:class:`~vistiff.control.CartesianImpedance` builds once: views into MjData and the
controller's preallocated arrays (layout declared in :mod:`vistiff.control._arrays`).
The wrapper only calls ``mj_jacSite`` (and ``mj_solveM`` for inertia-aware modes)
before it. In the default mode a tick allocates nothing (the inertia-aware modes
allocate in LAPACK's eigen-solver and inverse).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from vistiff._layout import field
from vistiff.control._arrays import MAT, PRM, ST, STS, TMP
from vistiff.control._cache import CACHE
from vistiff.control._stages import (
    design_damping,
    filter_stiffness,
    filter_targets,
    impedance_wrench,
    joint_torque,
    limit_torque,
    nullspace_torque,
    pose_error,
    saturate_torque_rate,
    tank_step,
    task_inertia,
    variable_spring_power,
)


class KernelArgs(NamedTuple):
    """Everything one tick reads and writes; built once per controller.

    Attributes
    ----------
    tcp_pos, tcp_rot : (3,), (9,)
        Views of the TCP site's position (m) and rotation matrix (row-major) in MjData.
    jac, jminv : (6, nv)
        TCP Jacobian (rows linear then angular) and J M⁻¹, filled before each tick.
    d0 : int
        First arm column in ``jac``.
    q, qdot, bias : (7,)
        Views of the arm's joint positions, velocities and bias forces c(q, q̇) + g(q).
    tau : (7,)
        View of the arm's motor controls: the output, Nm.
    tau_max : (7,)
        Joint torque limits, Nm.
    state, params, scratch : 1-D arrays
        Laid out by ``STATE``, ``PARAMS`` and ``SCRATCH`` of :mod:`vistiff.control._arrays`.
    matrices : (7, 6, 6)
        Laid out by ``MATRICES``.
    tcp_site : int
        Site id of the TCP, for ``mj_jacSite``.
    inertial : bool
        Whether the tick needs J M⁻¹ and Λ (inertia-aware damping or inertia shaping).
    """

    tcp_pos: np.ndarray
    tcp_rot: np.ndarray
    jac: np.ndarray
    jminv: np.ndarray
    d0: int
    q: np.ndarray
    qdot: np.ndarray
    bias: np.ndarray
    tau: np.ndarray
    tau_max: np.ndarray
    state: np.ndarray
    params: np.ndarray
    matrices: np.ndarray
    scratch: np.ndarray
    tcp_site: int
    inertial: bool


@njit(cache=CACHE)
def impedance_tick(a: KernelArgs) -> None:
    """τ = Jᵀ(−K e − D ė + F_ff) + c + g + N τ₀, filtered, passive and saturated, into ``tau``."""
    (tcp_pos, tcp_rot, jac, jminv, d0, q, qdot, bias, tau, tau_max, s, prm, mats, tmp, _site,
     inertial) = a
    k_cmd, k, damping = mats[MAT.k_cmd], mats[MAT.k], mats[MAT.damping]
    lam_inv, lam = mats[MAT.work], mats[MAT.inertia]
    x_d, q_d = field(s, STS.x_d), field(s, STS.q_d)
    e, e_dot, f = field(tmp, TMP.e), field(tmp, TMP.e_dot), field(tmp, TMP.f)

    filter_targets(prm[PRM.target_alpha], field(s, STS.x_cmd), field(s, STS.q_cmd), x_d, q_d)
    k_changed = filter_stiffness(prm[PRM.stiffness_alpha], prm[PRM.stiffness_step], k_cmd, k)
    k_changed = k_changed or s[ST.redesign] != 0.0
    s[ST.redesign] = 0.0
    if inertial:
        task_inertia(jac, jminv, d0, lam_inv, lam)
    design_damping(k, lam_inv, prm[PRM.zeta], prm[PRM.inertia_damping] != 0.0, k_changed,
                   mats[MAT.k_sqrt], damping)

    pose_error(tcp_pos, tcp_rot, x_d, q_d, jac, qdot, d0, field(s, STS.v_d),
               field(tmp, TMP.q_tcp), e, e_dot)
    impedance_wrench(k, damping, e, e_dot, field(s, STS.w_ff), prm[PRM.shaping] != 0.0, lam,
                     field(s, STS.a_d), f)
    _passivity(s, prm, k, mats[MAT.k_base], damping, e, e_dot, f, field(tmp, TMP.f_var))
    error, wrench = field(s, STS.error), field(s, STS.wrench)
    for i in range(6):
        error[i] = e[i]
        wrench[i] = f[i]

    tau_ns, y = field(tmp, TMP.tau_ns), field(tmp, TMP.y)
    nullspace_torque(prm[PRM.k_ns], prm[PRM.d_ns], field(s, STS.q_ns), q, qdot, jac,
                     jminv, d0, inertial, lam, lam_inv, field(tmp, TMP.jt), tau_ns, y)
    joint_torque(bias, tau_ns, jac, d0, f, y, tau)
    tau_prev = field(s, STS.tau_prev)
    saturate_torque_rate(tau, tau_prev, prm[PRM.tau_step])
    limit_torque(tau, tau_max)
    for c in range(7):
        tau_prev[c] = tau[c]


@njit(cache=CACHE, inline="always")
def _passivity(s: np.ndarray, prm: np.ndarray, k: np.ndarray, k_base: np.ndarray,
               damping: np.ndarray, e: np.ndarray, e_dot: np.ndarray, f: np.ndarray,
               f_var: np.ndarray) -> None:
    """Book the variable spring's energy; with the tank on, drop it from ``f`` when dry.

    The injected energy is tracked in every mode, so that runs with and without the
    tank compare.
    """
    dt = prm[PRM.dt]
    p_var, p_dis = variable_spring_power(k, k_base, damping, e, e_dot, f_var)
    if prm[PRM.tank_on] == 0.0:
        s[ST.e_injected] += p_var * dt
        return
    level, spring_on, injected, recovered = tank_step(
        s[ST.tank], p_var, p_dis, dt, prm[PRM.tank_capacity], prm[PRM.tank_threshold])
    if not spring_on:
        for i in range(6):
            f[i] -= f_var[i]
    s[ST.tank] = level
    s[ST.tank_open] = 1.0 if spring_on else 0.0
    s[ST.e_injected] += injected
    s[ST.e_recovered] += recovered
