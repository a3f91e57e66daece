"""Bad input fails loudly, names the argument and leaves the controller unchanged."""

from __future__ import annotations

import copy
import warnings

import numpy as np
import pytest
from helpers import make_empty

import vistiff
from vistiff.control import CartesianImpedance
from vistiff.errors import InvalidArgumentError, NotSPDError, StiffnessLimitWarning


def _snapshot(ctrl: CartesianImpedance) -> dict[str, np.ndarray]:
    return {
        "state": ctrl._s.copy(), "mats": ctrl._mats.copy(), "prm": ctrl._prm.copy(),
        "ctrl": ctrl.data.ctrl.copy(),
    }


@pytest.fixture(scope="module")
def task():
    return make_empty()


BAD_CALLS = [
    ("set_target", ([np.nan, 0, 0.5],), "pos"),
    ("set_target", ([0.3, np.inf, 0.5],), "pos"),
    ("set_target", ([0.3, 0.0],), "pos"),
    ("set_target", ([0.3, 0.0, 0.5], [0, 0, 0, 0]), "quat"),
    ("set_target", ([0.3, 0.0, 0.5], [1, 0, np.nan, 0]), "quat"),
    ("set_target", ([0.3, 0.0, 0.5], [1, 0, 0]), "quat"),
    ("set_target", ([0.3, 0.0, 0.5], None, [0, 0, np.nan, 0, 0, 0]), "velocity"),
    ("set_stiffness", ([100, np.nan, 100],), "stiffness"),
    ("set_stiffness", ([100, 100, -1],), "stiffness"),
    ("set_stiffness", ([100, 100, 100, 10],), "stiffness"),
    ("set_stiffness", (np.array([[100, 20, 0], [0, 100, 0], [0, 0, 100.0]]),), "symmetric"),
    ("set_stiffness", (np.diag([100.0, -5.0, 100.0]),), "semi-definite"),
    ("set_stiffness", (np.ones((6, 5)),), "stiffness"),
    ("set_stiffness", ("stiff",), "stiffness"),
    ("set_wrench", ([0, 0, np.inf, 0, 0, 0],), "wrench"),
    ("set_wrench", ([0, 0, 1.0],), "wrench"),
    ("set_damping_ratio", (0.0,), "damping_ratio"),
    ("set_damping_ratio", (np.nan,), "damping_ratio"),
]


@pytest.mark.parametrize(("method", "args", "needle"), BAD_CALLS)
def test_bad_input_raises_and_changes_nothing(task, method: str, args: tuple, needle: str) -> None:
    ctrl = task.controller
    before = _snapshot(ctrl)
    with pytest.raises(ValueError, match=needle):
        getattr(ctrl, method)(*copy.deepcopy(args))
    after = _snapshot(ctrl)
    for key, value in before.items():
        np.testing.assert_array_equal(after[key], value, err_msg=key)


def test_non_spd_raises_the_spd_error(task) -> None:
    with pytest.raises(NotSPDError):
        task.controller.set_stiffness(np.diag([100.0, -5.0, 100.0, 1.0, 1.0, 1.0]))


def test_command_is_atomic(task) -> None:
    ctrl = task.controller
    before = _snapshot(ctrl)
    cmd = vistiff.Command(position=[0.4, 0.0, 0.4], orientation=[0, 1, 0, 0],
                          stiffness=np.diag([100.0, -1.0, 100.0, 1.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match="stiffness"):
        ctrl.command(cmd)
    for key, value in before.items():
        np.testing.assert_array_equal(_snapshot(ctrl)[key], value, err_msg=key)
    with pytest.raises(ValueError, match="Command"):
        ctrl.command({"position": [0, 0, 0]})


@pytest.mark.parametrize(
    ("field", "value"),
    [("position", [np.nan, 0, 0]), ("orientation", [0, 0, 0, 0]), ("stiffness", [1, 2]),
     ("wrench", [0, 0, 0, 0, 0, np.inf]), ("damping_ratio", -1.0), ("gripper", "half"),
     ("gripper", 0.2), ("velocity", [0.0] * 5)],
)
def test_command_validates_on_creation(field: str, value: object) -> None:
    kwargs = {"position": [0.3, 0, 0.5], "orientation": [0, 1, 0, 0], field: value}
    with pytest.raises(ValueError, match=field):
        vistiff.Command(**kwargs)


def test_command_normalises_and_freezes() -> None:
    cmd = vistiff.Command(position=[0.3, 0, 0.5], orientation=[0, 2, 0, 0], gripper="open")
    np.testing.assert_allclose(cmd.orientation, [0, 1, 0, 0])
    assert cmd.gripper == pytest.approx(0.08)
    with pytest.raises(ValueError):
        cmd.position[0] = 1.0


def test_stiffness_above_maximum_is_clipped_with_warning(task) -> None:
    ctrl = task.controller
    with pytest.warns(StiffnessLimitWarning, match="clipped"):
        ctrl.set_stiffness([8000.0, 100.0, 100.0])
    assert ctrl.stiffness[0, 0] == pytest.approx(ctrl.max_stiffness[0])
    assert ctrl.stiffness[1, 1] == pytest.approx(100.0)
    rng = np.random.default_rng(0)
    basis, _ = np.linalg.qr(rng.normal(size=(6, 6)))
    k = basis @ np.diag([9000.0, 400, 300, 200, 100, 50]) @ basis.T
    with pytest.warns(StiffnessLimitWarning):
        ctrl.set_stiffness(k)
    # Clipped in the metric of max_stiffness: no direction exceeds its bound.
    s = np.sqrt(ctrl.max_stiffness)
    assert np.linalg.eigvalsh(ctrl.stiffness / np.outer(s, s)).max() <= 1.0 + 1e-9
    ctrl.set_stiffness([500.0, 500.0, 500.0])


def test_strict_controller_rejects_excess_stiffness() -> None:
    task = make_empty(strict=True)
    before = task.controller.stiffness
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(ValueError, match="strict"):
            task.controller.set_stiffness([100.0, 100.0, 6000.0])
    np.testing.assert_array_equal(task.controller.stiffness, before)


@pytest.mark.parametrize("k_x", [500.0, 8000.0])
def test_the_envs_trusted_setter_leaves_the_state_the_checked_setters_do(k_x: float) -> None:
    """``_set_checked`` (the Gymnasium env's per-step path) against ``set_stiffness``,
    ``set_target`` and ``set_wrench(None)``: the same controller state, a stiffness above
    the maximum clipped with the same warning; a strict controller refuses it."""
    pos, quat = np.array([0.45, 0.05, 0.3]), np.array([0.0, 1.0, 0.0, 0.0])
    k = np.array([k_x, 300.0, 200.0, 30.0, 20.0, 10.0])
    states = []
    for trusted in (False, True):
        task = make_empty()
        ctrl = task.controller
        ctrl.set_wrench([1.0, 2, 3, 0, 0, 0])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            if trusted:
                ctrl._set_checked(pos, quat, k)
            else:
                ctrl.set_stiffness(k)
                ctrl.set_target(pos, quat)
                ctrl.set_wrench(None)
        states.append((_snapshot(ctrl), [str(w.message) for w in caught]))
    (a, warned_a), (b, warned_b) = states
    for key in a:
        np.testing.assert_array_equal(a[key], b[key], err_msg=key)
    assert warned_a == warned_b and len(warned_a) == (k_x > 7000)
    if k_x > 7000:
        with pytest.raises(ValueError, match="strict"):
            make_empty(strict=True).controller._set_checked(pos, quat, k)


@pytest.mark.parametrize(
    ("option", "value"),
    [("damping", "critical"), ("law", "osc"), ("target_filter", 0.0), ("stiffness_filter", 2.0),
     ("max_stiffness", [1.0] * 5), ("torque_rate_limit", -1.0), ("tank_capacity", np.nan),
     ("nullspace_target", [0.0] * 6), ("nullspace_target", [0.0] * 7),
     ("damping_ratio", 0.0), ("strict", "no"), ("energy_tank", "off")],
)
def test_bad_controller_options_are_rejected(option: str, value: object) -> None:
    with pytest.raises(ValueError, match=option):
        make_empty(**{option: value})


def test_stiffness_shapes_set_the_right_blocks(task) -> None:
    ctrl = task.controller
    ctrl.set_stiffness([100.0, 200.0, 300.0, 10.0, 20.0, 30.0])
    ctrl.set_stiffness([400.0, 500.0, 600.0])
    np.testing.assert_allclose(np.diag(ctrl.stiffness), [400, 500, 600, 10, 20, 30])
    block = np.array([[500.0, 50, 0], [50, 500, 0], [0, 0, 800]])
    ctrl.set_stiffness(block)
    np.testing.assert_allclose(ctrl.stiffness[:3, :3], block)
    np.testing.assert_allclose(np.diag(ctrl.stiffness)[3:], [10, 20, 30])
    assert isinstance(InvalidArgumentError("x"), ValueError)


def test_nullspace_target_must_respect_joint_limits(task) -> None:
    with pytest.raises(ValueError, match="limits"):
        task.controller.set_nullspace_target(np.zeros(7))


def test_translational_stiffness_in_the_constructor_keeps_default_rotation() -> None:
    task = make_empty(stiffness=[500.0, 500.0, 500.0])
    np.testing.assert_allclose(np.diag(task.controller.stiffness), [500] * 3 + [50] * 3)
