"""The task interface: registry, seeding, stepping and metrics."""

from __future__ import annotations

import numpy as np
import pytest
from helpers import push_tcp

import vistiff
from vistiff.errors import UnknownTaskError
from vistiff.tasks import Task, names


def test_registry_lists_and_builds_empty() -> None:
    assert "empty" in names()
    task = vistiff.make("empty", seed=1)
    assert isinstance(task, Task)
    assert task.timestep == 0.001
    tcp = task.model.site("tcp").id  # a KeyError if the site is missing
    hand = task.data.body("hand")
    # Franka Hand: the TCP lies 0.1034 m along the flange's z-axis (franka docs, "F_T_EE")
    np.testing.assert_allclose(task.data.site_xpos[tcp], hand.xpos + 0.1034 * hand.xmat[2::3],
                               atol=1e-12)
    np.testing.assert_allclose(task.robot.tcp_pose()[0], task.data.site_xpos[tcp], atol=1e-12)
    assert task.controller.robot is task.robot


def test_unknown_task_names_the_choices() -> None:
    with pytest.raises(UnknownTaskError, match="empty"):
        vistiff.make("teleport")
    with pytest.raises(KeyError):
        vistiff.make("teleport")


def test_bad_options_are_rejected() -> None:
    with pytest.raises(ValueError, match="timestep"):
        vistiff.make("empty", timestep=0.0)
    with pytest.raises(ValueError, match="tool"):
        vistiff.make("empty", tool="hammer")
    task = vistiff.make("empty")
    with pytest.raises(ValueError, match="n must"):
        task.step(-1)


def test_same_seed_same_episode() -> None:
    def run(seed: int) -> np.ndarray:
        task = vistiff.make("lift", seed=seed)
        pos, quat = task.controller.target
        task.controller.set_target(pos + [0.05, -0.05, 0.02], quat)
        task.step(300)
        return task.data.qpos.copy()

    np.testing.assert_array_equal(run(7), run(7))
    assert not np.array_equal(run(7), run(8))


def test_reset_restores_the_initial_state() -> None:
    task = vistiff.make("empty", seed=0)
    q0 = task.data.qpos.copy()
    pos, quat = task.controller.target
    task.controller.set_target(pos + [0.1, 0, 0], quat)
    task.step(500)
    task.reset()
    np.testing.assert_array_equal(task.data.qpos, q0)
    assert task.time == 0.0
    assert task.metrics()["peak_force"] == 0.0
    assert task.success()


def test_metrics_measure_the_force_at_the_sensor() -> None:
    task = vistiff.make("empty", seed=0)
    for i in range(1000):
        push_tcp(task, np.array([0.0, 0.0, 10.0 if i < 500 else 0.0]))
        task.step()
    m = task.metrics()
    assert m["peak_force"] == pytest.approx(10.0, rel=1e-9)
    assert m["mean_force"] == pytest.approx(5.0, rel=1e-2)
    assert m["sim_time"] == pytest.approx(1.0)
    assert m["peak_tracking_error"] > 0.005  # 10 N on 1000 N/m moved it ~1 cm
    assert m["controller_energy"] > 0.0
    assert set(m) >= {"peak_force", "mean_force", "success"}


def test_step_hooks_run_every_physics_step() -> None:
    task = vistiff.make("empty")
    calls = []
    task.add_step_hook(lambda t: calls.append(t.time))
    task.step(5)
    np.testing.assert_allclose(calls, [0.001, 0.002, 0.003, 0.004, 0.005])


def test_controller_writes_only_ctrl() -> None:
    task = vistiff.make("empty")
    pos, quat = task.controller.target
    task.controller.set_target(pos + [0.05, 0, 0], quat)
    task.step(100)
    assert not np.any(task.data.qfrc_applied)
    assert not np.any(task.data.xfrc_applied)


def test_compiled_loop_equals_the_python_loop() -> None:
    """Task.step's compiled loop and the bindings loop (taken when hooks exist) agree."""
    def run(with_hook: bool) -> tuple[np.ndarray, dict]:
        task = vistiff.make("empty", seed=0, controller={"damping": "inertia"})
        if with_hook:
            task.add_step_hook(lambda t: None)
        pos, quat = task.controller.target
        task.controller.set_target(pos + [0.05, 0.03, -0.04], quat)
        task.controller.set_stiffness([300.0, 800.0, 1500.0])
        push_tcp(task, np.array([2.0, 0.0, -3.0]))
        task.step(400)
        return task.data.qpos.copy(), task.metrics()

    q_fast, m_fast = run(False)
    q_slow, m_slow = run(True)
    np.testing.assert_allclose(q_fast, q_slow, rtol=0, atol=1e-12)
    for key in m_fast:
        assert m_fast[key] == pytest.approx(m_slow[key], rel=1e-9, abs=1e-12, nan_ok=True)


def test_instability_raises_instead_of_silently_resetting() -> None:
    task = vistiff.make("empty")
    hand = task.model.body("hand").id
    task.data.xfrc_applied[hand, 2] = np.nan
    with pytest.raises(vistiff.errors.SimulationError, match="invalid"):
        task.step(10)


def test_task_parts_are_read_only() -> None:
    task = vistiff.make("empty")
    for name in ("controller", "model", "data", "robot"):
        with pytest.raises(AttributeError):
            setattr(task, name, None)


@pytest.mark.parametrize("seed", [-1, 1.5, "a", True])
def test_bad_seeds_are_rejected(seed: object) -> None:
    with pytest.raises(ValueError, match="seed"):
        vistiff.make("empty", seed=seed)
    task = vistiff.make("empty", seed=3)
    with pytest.raises(ValueError, match="seed"):
        task.reset(seed=seed)
    assert task.seed == 3


def test_step_rejects_booleans_and_floats() -> None:
    task = vistiff.make("empty")
    for n in (True, 2.0):
        with pytest.raises(ValueError, match="n must"):
            task.step(n)


def test_pushes_are_additive_and_end_on_time() -> None:
    task = vistiff.make("lift", seed=0)
    cube = task.model.body("cube").id
    task.perturb("cube", force=[1.0, 0.0, 0.0], duration=0.5)
    task.perturb("cube", force=[0.0, 2.0, 0.0], duration=0.1)
    task.step(50)
    np.testing.assert_allclose(task.data.xfrc_applied[cube, :3], [1.0, 2.0, 0.0])
    task.step(100)  # the short push is over, the long one goes on
    np.testing.assert_allclose(task.data.xfrc_applied[cube, :3], [1.0, 0.0, 0.0])
    task.step(400)
    np.testing.assert_allclose(task.data.xfrc_applied[cube, :3], 0.0)
    with pytest.raises(ValueError, match="body"):
        task.perturb("world", force=[1.0, 0, 0])
