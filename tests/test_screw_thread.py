"""The screw's thread model: progress from axial force and alignment, the driving torque."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import vistiff
from vistiff._quat import about, mul
from vistiff.tasks.expert import run_policy
from vistiff.tasks.screw import Screw, drive_torque, thread_lead


def test_thread_lead_follows_its_law() -> None:
    p = 0.002
    full = p / (2 * np.pi)
    assert thread_lead(1.9, 0.0, p) == 0.0  # below the starting end load
    assert thread_lead(6.0, 0.0, p) == pytest.approx(full * (6.0 - 2.0) / 8.0)
    assert thread_lead(30.0, 0.0, p) == pytest.approx(full)
    assert thread_lead(30.0, np.deg2rad(3.0), p) == pytest.approx(full / 2)
    assert thread_lead(30.0, np.deg2rad(6.5), p) == 0.0  # jammed
    assert drive_torque(0.0, 0.0) == pytest.approx(0.3)
    assert drive_torque(0.005, 0.0) == pytest.approx(0.9)
    assert drive_torque(0.02, np.deg2rad(9.0)) == pytest.approx(1.5 * 3.0)


@pytest.mark.parametrize(("call", "name"), [
    (lambda: thread_lead(np.nan, 0.0, 0.002), "force"),
    (lambda: thread_lead(10.0, -0.1, 0.002), "tilt"),
    (lambda: thread_lead(10.0, 0.0, 0.0), "pitch"),
    (lambda: drive_torque(-0.001, 0.0), "depth"),
    (lambda: drive_torque(0.0, 0.0, engaged_length=np.inf), "engaged_length"),
])
def test_bad_thread_arguments_are_refused_by_name(call, name: str) -> None:
    with pytest.raises(ValueError, match=name):
        call()


def test_the_friction_torque_measured_in_the_sim_is_the_drive_torque() -> None:
    """A torque just below the driving torque leaves the free screw still; above it, the
    screw turns as (τ − τ_drive)/I with I from the mass matrix and its viscous damping."""
    task = vistiff.make("screw", seed=0)
    dof = int(task.model.jnt_dofadr[task.model.joint("screw_turn").id])
    tau = drive_torque(0.0, task.tilt())
    task.data.qfrc_applied[dof] = 0.9 * tau
    task.step(300)
    assert abs(task.turned) < 1e-4
    m = np.zeros((task.model.nv, task.model.nv))
    mujoco.mj_fullM(task.model, task.data, m)
    task.data.qfrc_applied[dof] = 1.5 * tau
    before = task.turned
    task.step(20)
    # I θ̈ = 0.5 τ − c θ̇ from rest: θ(t) = (0.5 τ / c)·(t − (I/c)(1 − exp(−c t / I))).
    inertia, c, t = m[dof, dof], task.model.dof_damping[dof], 0.02
    expected = 0.5 * tau / c * (t - inertia / c * (1 - np.exp(-c * t / inertia)))
    assert task.turned - before == pytest.approx(expected, rel=0.05)


def _ratchet(k_axial: float, tilt: float = 0.0) -> tuple[float, float]:
    """Ratchet with the expert for 12 s: the depth reached (m) and the depth that
    dz = (p/2π)·clip((F − 2 N)/8 N, 0, 1)·dθ predicts from the force and turn of every
    10 ms (the law written out here, not the task's function)."""
    task = vistiff.make("screw", seed=0)
    if tilt:
        body = task.model.body("screw").id
        task.model.body_quat[body] = mul(about("x", tilt), about("z", task.head_yaw))
        mujoco.mj_forward(task.model, task.data)
    state = {"n": 0, "turn": 0.0, "predicted": 0.0}

    def hook(t) -> None:
        state["n"] += 1
        if state["n"] % 10 == 0:
            eta = np.clip((t.axial_force() - 2.0) / 8.0, 0.0, 1.0)
            state["predicted"] += t.pitch / (2 * np.pi) * eta * (t.turned - state["turn"])
            state["turn"] = t.turned

    task.add_step_hook(hook)
    run_policy(task, task.expert(k_axial=k_axial), seconds=12.0, stop_on_success=False)
    return task.depth, state["predicted"]


def test_progress_follows_the_axial_force() -> None:
    """At 500 N/m × 2.4 cm ≈ 12 N the thread forms fully, at 250 N/m (≈ 6 N) half; at
    80 N/m (≈ 1.9 N, below the 2 N end load) the screw does not advance."""
    reached = {}
    for k in (250.0, 500.0):
        depth, predicted = _ratchet(k)
        assert depth == pytest.approx(predicted, rel=0.1, abs=5e-5)
        reached[k] = depth
    assert 0.0 < reached[250.0] < 0.8 * reached[500.0]
    assert _ratchet(80.0)[0] < 1e-4


def test_a_tool_tilted_past_the_jam_angle_makes_no_progress() -> None:
    depth, _ = _ratchet(500.0, tilt=Screw.jam_angle + np.deg2rad(2.0))
    assert depth < 5e-5
    assert _ratchet(500.0)[0] > 1e-3
