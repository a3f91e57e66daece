"""The compiled kernel's math against MuJoCo's and SciPy's reference functions."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
import scipy.linalg
from helpers import make_empty
from hypothesis import given, settings
from hypothesis import strategies as st

from vistiff.control import _linalg, double_diagonalization_damping, unit_mass_damping

quats = st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(
    lambda v: np.linalg.norm(v) > 0.1
).map(lambda v: np.asarray(v) / np.linalg.norm(v))


@settings(max_examples=200, deadline=None)
@given(quats)
def test_mat2quat_matches_mujoco(q: np.ndarray) -> None:
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, q)
    out = np.empty(4)
    _linalg.mat2quat(mat, out)
    ref = np.empty(4)
    mujoco.mju_mat2Quat(ref, mat)
    assert np.allclose(out, ref, atol=1e-9) or np.allclose(out, -ref, atol=1e-9)


@settings(max_examples=200, deadline=None)
@given(quats, quats)
def test_rotation_error_is_the_world_frame_log_map(q: np.ndarray, qd: np.ndarray) -> None:
    out = np.zeros(6)
    _linalg.rotation_error(q, qd, out, 3)
    r = out[3:]
    assert np.linalg.norm(r) <= np.pi + 1e-9  # short arc
    # Rotating qd by r about a world axis gives q (up to the quaternion's sign).
    turn = np.empty(4)
    mujoco.mju_axisAngle2Quat(turn, r / max(np.linalg.norm(r), 1e-300), np.linalg.norm(r))
    result = np.empty(4)
    mujoco.mju_mulQuat(result, turn, qd)
    assert np.allclose(result, q, atol=1e-7) or np.allclose(result, -q, atol=1e-7)
    local = np.empty(3)
    mujoco.mju_subQuat(local, q, qd)  # MuJoCo's version, in qd's frame
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, qd)
    if np.linalg.norm(local) < np.pi - 1e-6:  # away from the ±π ambiguity they agree exactly
        np.testing.assert_allclose(r, rot.reshape(3, 3) @ local, atol=1e-7)


def test_sqrtm_matches_scipy() -> None:
    rng = np.random.default_rng(0)
    a = rng.normal(size=(6, 6))
    spd = a @ a.T + 0.1 * np.eye(6)
    out = np.empty((6, 6))
    _linalg.sqrtm_spd(spd, out)
    np.testing.assert_allclose(out, scipy.linalg.sqrtm(spd).real, atol=1e-9)
    _linalg.sqrtm_spd(np.diag([4.0, 9, 16, 1, 0, 25]), out)
    np.testing.assert_allclose(out, np.diag([2.0, 3, 4, 1, 0, 5]))


def test_kernel_damping_equals_the_reference_designs() -> None:
    k = np.diag([800.0, 1200.0, 400.0, 40.0, 60.0, 20.0])
    task = make_empty(damping_ratio=0.7)
    task.controller.set_stiffness(k)
    task.step()
    np.testing.assert_allclose(task.controller.damping, unit_mass_damping(k, 0.7), rtol=1e-12)

    for kk in (k, np.diag([0.0, 0.0, 1000.0, 50.0, 50.0, 50.0])):  # also a singular K
        task = make_empty(damping="inertia")
        task.controller.set_stiffness(kk)
        task.step()
        lam = _task_inertia(task)
        damping = task.controller.damping
        # √ of a zero eigenvalue amplifies round-off to ~1e-5 N s/m: compare at 1e-4.
        np.testing.assert_allclose(damping, double_diagonalization_damping(kk, lam),
                                   rtol=1e-6, atol=1e-4)
        assert np.linalg.eigvalsh(damping).min() > -1e-9  # never injects energy
        # Critical damping of every mode: D Λ⁻¹ D = 4 K when ζ = 1.
        np.testing.assert_allclose(damping @ np.linalg.solve(lam, damping), 4 * kk,
                                   rtol=1e-6, atol=1e-3)


def _task_inertia(task) -> np.ndarray:
    jac = task.robot.jacobian()
    mass = np.zeros((task.model.nv, task.model.nv))
    mujoco.mj_fullM(task.model, task.data, mass)
    full_j = np.zeros((6, task.model.nv))
    full_j[:, task.robot.dof_slice] = jac
    return np.linalg.inv(full_j @ np.linalg.solve(mass, full_j.T) + 1e-6 * np.eye(6))


def test_rate_limited_stiffness_stays_spd_between_full_matrices() -> None:
    rng = np.random.default_rng(5)
    basis, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    k_a = basis @ np.diag([50.0, 60, 70, 80, 90, 100]) @ basis.T
    basis, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    k_b = basis @ np.diag([50.0, 60, 70, 80, 90, 100]) * 10 @ basis.T
    task = make_empty(stiffness_rate_limit=1000.0, max_stiffness=[5000.0] * 6)
    ctrl = task.controller
    ctrl.set_stiffness(k_a)
    ctrl.reset()
    ctrl.set_stiffness(k_b)
    lowest = np.inf
    for _ in range(300):
        task.step(5)
        active = ctrl.active_stiffness
        lowest = min(lowest, float(np.linalg.eigvalsh(active).min()))
        assert np.abs(active - k_a).max() <= 1.0 * task.time * 1000.0 + 1e-6  # rate bound
    assert lowest >= 50.0 - 1e-6
    np.testing.assert_allclose(ctrl.active_stiffness, k_b, atol=1e-6)


def test_stiffness_filter_and_rate_limit() -> None:
    task = make_empty(stiffness_filter=0.005, stiffness_rate_limit=1000.0)
    ctrl = task.controller
    ctrl.set_stiffness([1000.0] * 3)
    task.step()
    ctrl.set_stiffness([2000.0] * 3)
    task.step()
    # The filter asks for 0.005 * 1000 = 5 N/m this tick; the rate limit allows 1 N/m.
    assert ctrl.active_stiffness[0, 0] == 1001.0
    task = make_empty(stiffness_filter=0.005)
    task.controller.set_stiffness([2000.0] * 3)
    task.step(200)  # one time constant (0.2 s) of franka_ros' filter
    k = task.controller.active_stiffness[0, 0]
    assert 1000.0 + 0.60 * 1000.0 < k < 1000.0 + 0.66 * 1000.0


def test_target_filter_smooths_steps() -> None:
    task = make_empty(target_filter=0.005)
    ctrl = task.controller
    start, quat = ctrl.target
    ctrl.set_target(start + [0.05, 0, 0], quat)
    task.step(1)
    # After one tick the filtered target has moved by α = 0.5 % of the step only.
    assert ctrl.pose_error[0] == pytest.approx(-0.05 * 0.005, abs=1e-6)
    task.step(2000)
    assert abs(task.robot.tcp_pose()[0][0] - start[0] - 0.05) < 1e-3
