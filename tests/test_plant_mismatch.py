"""The plant is not the model: a perturbed plant under the nominal-model controller."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import vistiff
from vistiff.backends.sim import SimBackend
from vistiff.tasks.mismatch import DEFAULT, PlantMismatch


def _gravity(model: mujoco.MjModel, q: np.ndarray) -> np.ndarray:
    """Gravity torques (nv,) at ``q`` from ``model`` alone (mj_rne, q̇ = 0)."""
    data = mujoco.MjData(model)
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    out = np.zeros(model.nv)
    mujoco.mj_rne(model, data, 0, out)
    return out


def _settle(plant: PlantMismatch | None, seconds: float = 3.0) -> vistiff.tasks.Task:
    task = vistiff.make("empty", seed=0, plant=plant)
    task.step(int(round(seconds / task.timestep)))
    return task


def test_no_mismatch_no_sag() -> None:
    for plant in (None, PlantMismatch()):
        task = _settle(plant, 0.5)
        assert np.abs(task.controller.pose_error).max() < 1e-9


def test_mass_sag_matches_gravity_error() -> None:
    task = _settle(PlantMismatch(mass_scale=1.1))
    coupling = task.physics.coupling
    robot, arm = task.robot, task.robot.dof_slice
    q = task.data.qpos.copy()
    dg = (_gravity(task.model, q) - _gravity(coupling.model, q))[arm]
    # Equilibrium: Jᵀ(−K x̃) + N τ_ns = Δg with the static projector N, so
    # K x̃ = −(J Jᵀ)⁻¹ J Δg (J from the nominal model at the plant's state).
    jac = np.zeros((6, coupling.model.nv))
    mujoco.mj_jacSite(coupling.model, coupling.data, jac[:3], jac[3:], robot.tcp_id)
    j = jac[:, arm]
    k = task.controller.stiffness
    predicted = -np.linalg.solve(k, np.linalg.solve(j @ j.T, j @ dg))
    measured = task.controller.pose_error
    assert np.linalg.norm(predicted[:3]) > 3e-3  # a visible sag, several mm
    np.testing.assert_allclose(measured[:3], predicted[:3], atol=0.01 * np.abs(predicted[:3]).max())
    np.testing.assert_allclose(measured[3:], predicted[3:], atol=0.01 * np.abs(predicted[3:]).max())


@pytest.mark.parametrize("k", [0, 1, 2])
def test_latency_shifts_torques(k: int) -> None:
    task = vistiff.make("empty", seed=0, plant=PlantMismatch(latency_steps=k))
    pos, quat = task.controller.target
    task.controller.set_target(pos + [0.02, 0.0, -0.01], quat)
    computed, applied = [], []
    arm = task.robot.ctrl_slice
    nominal = task.physics.coupling.data

    def record(_: object) -> None:
        computed.append(nominal.ctrl[arm].copy())
        applied.append(task.data.ctrl[arm].copy())

    task.add_step_hook(record)
    task.step(60)
    computed, applied = np.array(computed), np.array(applied)
    assert np.ptp(computed, axis=0).max() > 0.1  # the torques do change
    np.testing.assert_array_equal(applied[k:], computed[:len(computed) - k])


def test_ft_bias_and_noise() -> None:
    task = vistiff.make("empty", seed=0, plant=PlantMismatch(ft_bias_n=(1.0, -2.0, 3.0)))
    task.step(5)
    np.testing.assert_allclose(task.robot.wrench()[:3], [1.0, -2.0, 3.0], atol=1e-9)
    backend = SimBackend("empty", seed=0, plant=PlantMismatch(ft_noise_n=0.5, ft_bias_n=1.0))
    backend.task.step(5)
    reads = np.array([backend.task.robot.wrench()[:3] for _ in range(2000)])
    np.testing.assert_allclose(reads.mean(axis=0), 1.0, atol=0.05)
    np.testing.assert_allclose(reads.std(axis=0), 0.5, rtol=0.1)
    backend.task.reset()
    again = np.array([backend.task.robot.wrench()[:3] for _ in range(5)])
    backend.task.reset()
    np.testing.assert_array_equal(again, [backend.task.robot.wrench()[:3] for _ in range(5)])


def test_default_set_holds_and_perturbs_model() -> None:
    task = _settle(DEFAULT, 1.0)
    nominal = task.physics.coupling.model
    assert task.model.body("link3").mass == pytest.approx(1.1 * nominal.body("link3").mass)
    flange = task.model.body("ft_sensor").id
    assert task.model.body_mass[flange] == pytest.approx(nominal.body_mass[flange] + 0.5)
    assert task.model.dof_frictionloss[task.robot.dof_slice] == pytest.approx(0.3)
    assert np.linalg.norm(task.controller.pose_error[:3]) < 0.02


@pytest.mark.parametrize(("arg", "value"), [
    ("mass_scale", 0.0), ("mass_scale", (1.0, 1.1)), ("payload_kg", -1.0),
    ("joint_friction_nm", float("nan")), ("ft_noise_n", -0.1), ("ft_bias_n", (1.0, 2.0)),
    ("latency_steps", 3), ("latency_steps", 1.0), ("seed", -1),
])
def test_bad_inputs(arg: str, value: object) -> None:
    with pytest.raises(ValueError, match=arg):
        PlantMismatch(**{arg: value})


def test_bad_plant_argument() -> None:
    with pytest.raises(ValueError, match="plant"):
        vistiff.make("empty", plant="default")
    task = vistiff.make("empty")
    with pytest.raises(ValueError, match="plant"):
        SimBackend(task, plant=DEFAULT)
