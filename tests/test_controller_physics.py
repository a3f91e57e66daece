"""The controller's physical behaviour: the arm is the spring-damper we command."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import make_empty, measure_deflection, push_tcp

AXES = "xyz"


@pytest.mark.parametrize("k", [100.0, 500.0, 2000.0])
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_translational_stiffness_matches_command(k: float, axis: int) -> None:
    task = make_empty()
    task.controller.set_stiffness([k, k, k])
    force = np.zeros(3)
    force[axis] = 0.015 * k  # 1.5 cm expected deflection
    dpos, _ = measure_deflection(task, force)
    k_eff = force[axis] / dpos[axis]
    assert k_eff == pytest.approx(k, rel=0.05), f"{AXES[axis]}: {k_eff:.1f} vs {k}"
    off = np.delete(dpos, axis)
    assert np.all(np.abs(off) < 0.02 * abs(dpos[axis]))


@pytest.mark.parametrize("k_rot", [10.0, 50.0, 200.0])
@pytest.mark.parametrize("axis", [0, 1, 2])
def test_rotational_stiffness_matches_command(k_rot: float, axis: int) -> None:
    task = make_empty()
    task.controller.set_stiffness([1000.0] * 3 + [k_rot] * 3)
    torque = np.zeros(3)
    torque[axis] = 0.02 * k_rot  # 0.02 rad; stays clear of the 12 Nm wrist limits
    _, drot = measure_deflection(task, np.zeros(3), torque)
    k_eff = torque[axis] / drot[axis]
    assert k_eff == pytest.approx(k_rot, rel=0.05), f"r{AXES[axis]}: {k_eff:.2f} vs {k_rot}"


def test_full_spd_stiffness_deflects_along_k_inverse_f() -> None:
    rng = np.random.default_rng(3)
    basis, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    k = basis @ np.diag([300.0, 900.0, 2000.0]) @ basis.T
    task = make_empty()
    task.controller.set_stiffness(k)
    force = np.array([6.0, -4.0, 5.0])
    dpos, _ = measure_deflection(task, force)
    expected = np.linalg.solve(k, force)
    assert np.linalg.norm(dpos - expected) < 0.05 * np.linalg.norm(expected)
    k6 = np.eye(6) * 50.0
    k6[:3, :3] = k
    task.controller.set_stiffness(k6)
    assert np.allclose(task.controller.stiffness, k6)


def _step_response(zeta: float, damping: str, axis: int = 0, size: float = 0.05) -> np.ndarray:
    task = make_empty(damping_ratio=zeta, damping=damping)
    task.controller.set_stiffness([1000.0] * 3 + [100.0] * 3)
    start, quat = task.controller.target
    goal = start.copy()
    goal[axis] += size
    task.controller.set_target(goal, quat)
    trace = []
    for _ in range(1500):
        task.step()
        trace.append(task.robot.tcp_pose()[0][axis] - start[axis])
    return np.asarray(trace) / size


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_critical_damping_does_not_overshoot(axis: int) -> None:
    response = _step_response(1.0, "inertia", axis)
    assert response.max() < 1.02
    assert abs(response[-1] - 1.0) < 0.01  # and it does arrive


def test_low_damping_ratio_overshoots() -> None:
    response = _step_response(0.3, "inertia")
    assert response.max() > 1.1


def test_unit_mass_design_is_underdamped_on_the_real_inertia() -> None:
    # D = 2ζ√K is critical only for unit apparent mass; the Panda's is several kg.
    assert _step_response(1.0, "unit").max() > _step_response(1.0, "inertia").max()


def test_zero_stiffness_holds_pose_against_gravity() -> None:
    task = make_empty()
    task.controller.set_stiffness(np.zeros(6))
    start, _ = task.robot.tcp_pose()
    task.step(2000)
    drift = np.linalg.norm(task.robot.tcp_pose()[0] - start)
    assert drift < 1e-3


def test_fast_joint_motion_feels_only_its_own_inertia() -> None:
    """With K = 0 and no posture term, c(q, q̇) + g(q) compensation leaves M q̈ = −B q̇.

    B is the joint damping; any error in the compensation would show up as extra
    acceleration, i.e. a spurious force at the TCP.
    """
    import mujoco

    task = make_empty(tool="none", nullspace_stiffness=0.0)  # no fingers: only the arm moves
    ctrl, m, d = task.controller, task.model, task.data
    ctrl.set_stiffness(np.zeros(6))
    d.qvel[task.robot.dof_slice] = [1.5, -1.2, 1.5, 1.5, -2.0, 2.0, 2.0]
    mujoco.mj_forward(m, d)
    ctrl.reset()  # start from the bias torques at this velocity
    worst = 0.0
    for _ in range(300):  # 0.3 s of motion at up to 2 rad/s
        qvel = d.qvel.copy()
        task.step()
        mass = np.zeros((m.nv, m.nv))  # d.M and d.qacc belong to the state before the step
        mujoco.mj_fullM(m, d, mass)
        expected = np.linalg.solve(mass, -m.dof_damping * qvel)
        arm = task.robot.dof_slice
        worst = max(worst, float(np.max(np.abs(d.qacc[arm] - expected[arm]))))
        assert np.allclose(ctrl.wrench_command, 0.0)
        assert np.allclose(task.robot.wrench(), 0.0, atol=1e-9)
    assert worst < 1e-6  # rad/s²: the compensation is exact
    speed = np.linalg.norm(task.robot.tcp_twist()[:3])
    assert speed > 0.3  # the motion was indeed fast


def test_stiffness_switching_is_stable_and_tank_bounds_injected_energy() -> None:
    def run(tank: bool) -> tuple[float, float]:
        task = make_empty(energy_tank=tank)
        ctrl, robot = task.controller, task.robot
        center, quat = ctrl.target
        tau_prev = robot.joint_torques()
        worst_net = 0.0
        for i in range(10_000):
            t = i * task.timestep
            ctrl.set_stiffness([2000.0 if (i // 50) % 2 else 0.0] * 3)
            offset = 0.1 * np.array([np.cos(np.pi * t) - 1.0, np.sin(np.pi * t), 0.0])
            ctrl.set_target(center + offset, quat)
            task.step()
            q, qd, tau = robot.joint_positions(), robot.joint_velocities(), robot.joint_torques()
            assert np.all(np.isfinite(q)) and np.all(np.isfinite(qd))
            assert np.all(np.abs(qd) <= robot.qd_max)
            assert np.all(np.abs(tau) <= robot.tau_max + 1e-9)
            assert np.all(np.abs(tau - tau_prev) <= 1.0 + 1e-9)  # 1000 Nm/s at 1 kHz
            tau_prev = tau
            if tank:
                assert -1e-9 <= ctrl.tank_energy <= ctrl.tank_capacity + 1e-9
            worst_net = max(worst_net, ctrl.energy_injected - ctrl.energy_recovered)
        return worst_net, ctrl.tank_capacity

    net_with_tank, capacity = run(tank=True)
    assert net_with_tank <= capacity
    net_without, _ = run(tank=False)
    assert net_without > capacity  # without the tank the switching injects more than T̄


def test_energy_tank_caps_what_a_stiffness_jump_can_inject() -> None:
    """Switching on 3000 N/m 15 cm from the target would release 34 J; the tank allows 10 J."""

    def run(tank: bool) -> tuple[float, float, bool]:
        task = make_empty(energy_tank=tank, damping_ratio=0.3)
        ctrl = task.controller
        start, quat = ctrl.target
        ctrl.set_stiffness([0.0, 0.0, 0.0, 50.0, 50.0, 50.0])
        ctrl.set_target(start + [0.0, 0.15, 0.0], quat)
        task.step(10)
        ctrl.set_stiffness([3000.0, 3000.0, 3000.0])
        switched_off, worst_net, reach = False, 0.0, 0.0
        for _ in range(2000):
            task.step()
            switched_off |= not ctrl.variable_stiffness_active
            worst_net = max(worst_net, ctrl.energy_injected - ctrl.energy_recovered)
            reach = max(reach, task.robot.tcp_pose()[0][1] - start[1])
        assert task.robot.tcp_pose()[0][1] - start[1] == pytest.approx(0.15, abs=0.002)
        return worst_net, reach, switched_off

    net, reach, switched_off = run(tank=True)
    assert switched_off
    assert net <= 10.0
    net_free, reach_free, _ = run(tank=False)
    assert net_free > 30.0
    assert reach - 0.15 < 0.8 * (reach_free - 0.15)  # less energy in, less overshoot


def test_energy_returned_to_a_full_tank_is_not_stored() -> None:
    task = make_empty(energy_tank=True)
    ctrl = task.controller
    top = 0.0
    for _ in range(3):  # stretch the spring with a push, let it spring back
        push_tcp(task, np.array([0.0, 40.0, 0.0]))
        task.step(800)
        push_tcp(task, np.zeros(3))
        for _ in range(80):
            task.step(10)
            top = max(top, ctrl.tank_energy)
    assert top <= ctrl.tank_capacity + 1e-12


def test_tcp_twist_is_the_pose_derivative() -> None:
    task = make_empty()
    pos, quat = task.controller.target
    task.controller.set_target(pos + [0.05, -0.04, 0.03], quat)
    task.step(50)
    p0, _ = task.robot.tcp_pose()
    twist = task.robot.tcp_twist()
    task.step(1)
    p1, _ = task.robot.tcp_pose()
    np.testing.assert_allclose((p1 - p0) / task.timestep, twist[:3], rtol=0.02, atol=1e-3)
