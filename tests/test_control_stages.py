"""Each stage of the compiled impedance tick against an independent NumPy computation."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from vistiff.control import _stages, double_diagonalization_damping, unit_mass_damping

RNG = np.random.default_rng(7)
NV, D0 = 9, 1  # a Jacobian with the arm's 7 columns starting at column 1


def _spd(scale: float = 1.0) -> np.ndarray:
    a = RNG.normal(size=(6, 6))
    return scale * (a @ a.T + 0.5 * np.eye(6))


def _jacobians() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A (6, NV) Jacobian J, a mass matrix M (7, 7) of the arm and J M⁻¹ (6, NV)."""
    jac = np.zeros((6, NV))
    jac[:, D0:D0 + 7] = RNG.normal(size=(6, 7))
    a = RNG.normal(size=(7, 7))
    mass = a @ a.T + np.eye(7)
    jminv = np.zeros((6, NV))
    jminv[:, D0:D0 + 7] = np.linalg.solve(mass, jac[:, D0:D0 + 7].T).T
    return jac, mass, jminv


def _unit(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q)


def test_filter_targets_is_a_first_order_step_and_a_normalised_lerp() -> None:
    x_cmd, x_d = RNG.normal(size=3), RNG.normal(size=3)
    q_cmd, q_d = _unit(RNG.normal(size=4)), _unit(RNG.normal(size=4))
    q_cmd *= -np.sign(q_cmd @ q_d)  # the far hemisphere: the filter must take the short arc
    x_ref = x_d + 0.2 * (x_cmd - x_d)
    q_ref = _unit(0.8 * q_d + 0.2 * (-q_cmd))
    _stages.filter_targets(0.2, x_cmd, q_cmd, x_d, q_d)
    np.testing.assert_allclose(x_d, x_ref, rtol=1e-14)
    np.testing.assert_allclose(q_d, q_ref, rtol=1e-14)


def test_filter_stiffness_scales_the_whole_step_to_the_rate_limit() -> None:
    k, k_cmd = _spd(100.0), _spd(300.0)
    gap = np.abs(k_cmd - k).max()
    expected = k + (2.0 / gap) * (k_cmd - k)  # α·gap ≫ 2 N/m: the limit decides
    assert _stages.filter_stiffness(0.5, 2.0, k_cmd, k)
    np.testing.assert_allclose(k, expected, rtol=1e-12)
    assert np.abs(k - expected).max() < 1e-9 and np.linalg.eigvalsh(k).min() > 0.0
    k2 = _spd(100.0)
    ref = k2 + 0.01 * (k_cmd - k2)  # small α: the filter decides
    _stages.filter_stiffness(0.01, np.inf, k_cmd, k2)
    np.testing.assert_allclose(k2, ref, rtol=1e-12)
    same = k_cmd.copy()
    assert not _stages.filter_stiffness(0.5, np.inf, k_cmd, same)
    nearly = k_cmd * (1.0 + 1e-12)
    assert _stages.filter_stiffness(0.5, np.inf, k_cmd, nearly)
    np.testing.assert_array_equal(nearly, k_cmd)  # converged: snapped


def test_task_inertia_inverts_j_minv_jt() -> None:
    jac, mass, jminv = _jacobians()
    lam_inv, lam = np.zeros((6, 6)), np.zeros((6, 6))
    _stages.task_inertia(jac, jminv, D0, lam_inv, lam)
    j = jac[:, D0:D0 + 7]
    ref = j @ np.linalg.solve(mass, j.T) + _stages.SINGULAR_EPS * np.eye(6)
    np.testing.assert_allclose(lam_inv, ref, rtol=1e-10)
    np.testing.assert_allclose(lam @ ref, np.eye(6), atol=1e-8)


@pytest.mark.parametrize("inertia_aware", [False, True])
def test_design_damping_matches_the_reference_designs(inertia_aware: bool) -> None:
    k, lam = _spd(500.0), _spd(2.0)
    lam_inv = np.linalg.inv(lam)
    k_sqrt, damping = np.zeros((6, 6)), np.zeros((6, 6))
    _stages.design_damping(k, lam_inv.copy(), 0.7, inertia_aware, True, k_sqrt, damping)
    ref = (double_diagonalization_damping(k, lam, 0.7) if inertia_aware
           else unit_mass_damping(k, 0.7))
    np.testing.assert_allclose(damping, ref, rtol=1e-7, atol=1e-9)
    before = damping.copy()
    if not inertia_aware:  # unchanged K: the cached design stays
        _stages.design_damping(2 * k, lam_inv, 0.7, False, False, k_sqrt, damping)
        np.testing.assert_array_equal(damping, before)


def test_pose_error_is_position_difference_and_rotation_vector() -> None:
    jac, _, _ = _jacobians()
    p, x_d = RNG.normal(size=3), RNG.normal(size=3)
    rot = Rotation.from_rotvec(RNG.normal(size=3) * 0.7)
    q_d = _unit(RNG.normal(size=4))
    qdot, v_d = RNG.normal(size=7), RNG.normal(size=6)
    q_tcp, e, e_dot = np.zeros(4), np.zeros(6), np.zeros(6)
    _stages.pose_error(p, rot.as_matrix().ravel(), x_d, q_d, jac, qdot, D0, v_d, q_tcp, e,
                       e_dot)
    target = Rotation.from_quat(np.roll(q_d, -1))  # scipy is x-y-z-w
    np.testing.assert_allclose(e[:3], p - x_d, rtol=1e-14)
    np.testing.assert_allclose(e[3:], (rot * target.inv()).as_rotvec(), atol=1e-10)
    np.testing.assert_allclose(e_dot, jac[:, D0:D0 + 7] @ qdot - v_d, rtol=1e-12)


@pytest.mark.parametrize("shaping", [False, True])
def test_impedance_wrench_is_the_spring_damper_law(shaping: bool) -> None:
    k, damping, lam = _spd(400.0), _spd(40.0), _spd(3.0)
    e, e_dot, w_ff, a_d = (RNG.normal(size=6) for _ in range(4))
    f = np.zeros(6)
    _stages.impedance_wrench(k, damping, e, e_dot, w_ff, shaping, lam, a_d, f)
    ref = -k @ e - damping @ e_dot + w_ff + (lam @ a_d if shaping else 0.0)
    np.testing.assert_allclose(f, ref, rtol=1e-10, atol=1e-10)


def test_variable_spring_power() -> None:
    k, k_base, damping = _spd(400.0), _spd(50.0), _spd(40.0)
    e, e_dot = RNG.normal(size=6), RNG.normal(size=6)
    f_var = np.zeros(6)
    p_var, p_dis = _stages.variable_spring_power(k, k_base, damping, e, e_dot, f_var)
    np.testing.assert_allclose(f_var, -(k - k_base) @ e, rtol=1e-12)
    assert p_var == pytest.approx(e_dot @ (-(k - k_base) @ e), rel=1e-12)
    assert p_dis == pytest.approx(e_dot @ damping @ e_dot, rel=1e-12)


@pytest.mark.parametrize("level, p_var, p_dis, expected", [
    # (level J, spring power W, dissipation W) -> (level, spring on, injected, recovered)
    (5.0, 1000.0, 0.0, (4.0, True, 1.0, 0.0)),      # draws 1 J over 1 ms
    (1.05, 1000.0, 0.0, (1.05, False, 0.0, 0.0)),   # would fall below ε = 0.1: off
    (9.9, -1000.0, 0.0, (10.0, True, -1.0, 0.0)),   # gives 1 J back: capped at T̄
    (5.0, 0.0, 2000.0, (7.0, True, 0.0, 2.0)),      # dissipation refills
    (9.5, 0.0, 2000.0, (10.0, True, 0.0, 0.5)),     # ... up to T̄
    (5.0, 0.0, -2000.0, (5.0, True, 0.0, 0.0)),     # negative dissipation adds nothing
])
def test_tank_step_by_hand(level, p_var, p_dis, expected) -> None:
    out = _stages.tank_step(level, p_var, p_dis, 1e-3, 10.0, 0.1)
    assert out[1] is expected[1]
    np.testing.assert_allclose([out[0], out[2], out[3]],
                               [expected[0], expected[2], expected[3]], atol=1e-12)


@pytest.mark.parametrize("dynamic", [False, True])
def test_nullspace_torque_produces_no_tcp_wrench(dynamic: bool) -> None:
    jac, mass, jminv = _jacobians()
    lam = np.zeros((6, 6))
    _stages.task_inertia(jac, jminv, D0, np.zeros((6, 6)), lam)
    q_ns, q, qdot = RNG.normal(size=7), RNG.normal(size=7), RNG.normal(size=7)
    jt, tau_ns, y = np.zeros(6), np.zeros(7), np.zeros(6)
    _stages.nullspace_torque(10.0, 2.0, q_ns, q, qdot, jac, jminv, D0, dynamic, lam,
                             np.zeros((6, 6)), jt, tau_ns, y)
    np.testing.assert_allclose(tau_ns, 10.0 * (q_ns - q) - 2.0 * qdot, rtol=1e-14)
    j = jac[:, D0:D0 + 7]
    eps = _stages.SINGULAR_EPS
    if dynamic:  # y = Λ J M⁻¹ τ₀, so the projected torque does not accelerate the TCP
        accel = j @ np.linalg.solve(mass, j.T)
        np.testing.assert_allclose(y, lam @ j @ np.linalg.solve(mass, tau_ns), rtol=1e-9)
        residual = j @ np.linalg.solve(mass, tau_ns - j.T @ y)
        # J M⁻¹ N τ₀ = ε Λ J M⁻¹ τ₀ with the regularised Λ: zero but for ε.
        np.testing.assert_allclose(residual, eps * np.linalg.solve(accel + eps * np.eye(6),
                                                                   j @ np.linalg.solve(
                                                                       mass, tau_ns)),
                                   atol=1e-12)
    else:  # y solves (J Jᵀ + ε I) y = J τ₀, so J N τ₀ = ε y
        np.testing.assert_allclose(y, np.linalg.solve(j @ j.T + eps * np.eye(6), j @ tau_ns),
                                   rtol=1e-9)
        np.testing.assert_allclose(j @ (tau_ns - j.T @ y), eps * y, atol=1e-10)


def test_joint_torque_and_its_limits() -> None:
    jac, _, _ = _jacobians()
    bias, tau_ns = RNG.normal(size=7), RNG.normal(size=7)
    f, y = RNG.normal(size=6) * 20, RNG.normal(size=6)
    tau = np.zeros(7)
    _stages.joint_torque(bias, tau_ns, jac, D0, f, y, tau)
    ref = bias + tau_ns + jac[:, D0:D0 + 7].T @ (f - y)
    np.testing.assert_allclose(tau, ref, rtol=1e-12)
    prev = ref + RNG.uniform(-3, 3, size=7)
    _stages.saturate_torque_rate(tau, prev, 1.0)
    np.testing.assert_array_equal(tau, np.clip(ref, prev - 1.0, prev + 1.0))
    limits = np.full(7, 0.5)
    before = tau.copy()
    _stages.limit_torque(tau, limits)
    np.testing.assert_array_equal(tau, np.clip(before, -0.5, 0.5))


def test_mat2quat_in_pose_error_agrees_with_mujoco() -> None:
    q = _unit(RNG.normal(size=4))
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, q)
    q_tcp, e, e_dot = np.zeros(4), np.zeros(6), np.zeros(6)
    _stages.pose_error(np.zeros(3), mat, np.zeros(3), q, np.zeros((6, NV)), np.zeros(7), D0,
                       np.zeros(6), q_tcp, e, e_dot)
    assert np.allclose(q_tcp, q, atol=1e-12) or np.allclose(q_tcp, -q, atol=1e-12)
    np.testing.assert_allclose(e[3:], 0.0, atol=1e-12)
