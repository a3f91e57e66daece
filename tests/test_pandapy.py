"""PandaPyBackend without a robot: a fake ``panda_py`` records what would reach it.

The end-to-end run against franky-sim is in ``tests/test_franky_sim.py``; it is
skipped while panda-py's bundled libfranka speaks another protocol than franky-sim.
"""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

from vistiff import Command
from vistiff.backends import PandaPyBackend, SafetyLayer
from vistiff.backends.factory import make_backend
from vistiff.backends.franky import HAND_TCP, column_major, transform
from vistiff.backends.pandapy import bundled_libfranka, pose_of
from vistiff.errors import UnsupportedCommandError

#: The fake robot's flange pose in the base frame: 0.5 m ahead, 0.4 m up, pointing down.
O_T_F = transform((0.5, 0.0, 0.4), (0.0, 1.0, 0.0, 0.0))
#: The fake robot's NE_T_EE before connecting (the identity: no hand set in Desk).
F_T_NE = transform((0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))


class _Time:
    def __init__(self, t: float) -> None:
        self.t = t

    def to_sec(self) -> float:
        return self.t


class _FakeRobot:
    """libfranka.Robot: ``set_ee`` and ``read_once``; the clock advances 1 ms a read."""

    def __init__(self) -> None:
        self.ne_t_ee = np.eye(4)
        self.t = 0.0

    def set_ee(self, ne_t_ee: list[float]) -> None:
        self.ne_t_ee = np.asarray(ne_t_ee).reshape(4, 4, order="F")

    def read_once(self) -> types.SimpleNamespace:
        self.t += 0.001
        f_t_ee = F_T_NE @ self.ne_t_ee
        return types.SimpleNamespace(
            q=[0.0] * 7, dq=[0.0] * 7, O_T_EE=column_major(O_T_F @ f_t_ee),
            F_T_EE=column_major(f_t_ee), EE_T_K=column_major(np.eye(4)),
            O_F_ext_hat_K=[0.0] * 6, time=_Time(self.t), current_errors=[],
            robot_mode="kMove")


class _FakeController:
    """controllers.CartesianImpedance: records every call."""

    def __init__(self, impedance, damping_ratio, nullspace_stiffness, filter_coeff) -> None:
        self.calls = [("init", np.array(impedance), damping_ratio)]

    def set_control(self, position, orientation, q_nullspace) -> None:
        self.calls.append(("set_control", np.array(position), np.array(orientation)))

    def set_impedance(self, impedance) -> None:
        self.calls.append(("set_impedance", np.array(impedance)))

    def set_damping_ratio(self, zeta) -> None:
        self.calls.append(("set_damping_ratio", zeta))


class _FakePanda:
    def __init__(self, host, realtime_config=None) -> None:
        self.robot, self.moving, self.controller = _FakeRobot(), False, None

    def get_robot(self) -> _FakeRobot:
        return self.robot

    def get_state(self) -> types.SimpleNamespace:
        return self.robot.read_once()

    def refresh_state(self) -> None:
        pass

    def get_model(self) -> types.SimpleNamespace:
        return types.SimpleNamespace(zero_jacobian=lambda frame, s: [0.0] * 42)

    def start_controller(self, controller) -> None:
        self.controller, self.moving = controller, True

    def stop_controller(self) -> None:
        self.moving = False

    def is_moving(self) -> bool:
        return self.moving


@pytest.fixture
def fake_panda_py(monkeypatch):
    """Install a fake ``panda_py`` (with ``controllers`` and ``libfranka``)."""
    pp = types.ModuleType("panda_py")
    pp.Panda = _FakePanda
    pp.controllers = types.ModuleType("panda_py.controllers")
    pp.controllers.CartesianImpedance = _FakeController
    pp.libfranka = types.ModuleType("panda_py.libfranka")
    pp.libfranka.RealtimeConfig = types.SimpleNamespace(kEnforce=0, kIgnore=1)
    pp.libfranka.Frame = types.SimpleNamespace(kEndEffector=8)
    for name, module in (("panda_py", pp), ("panda_py.controllers", pp.controllers),
                         ("panda_py.libfranka", pp.libfranka)):
        monkeypatch.setitem(sys.modules, name, module)
    return pp


def test_missing_panda_py_names_the_extra(monkeypatch) -> None:
    monkeypatch.setitem(sys.modules, "panda_py", None)
    robot = make_backend("panda-py", "172.16.0.2")
    assert isinstance(robot, PandaPyBackend)
    with pytest.raises(ImportError, match=r"pip install 'vistiff\[pandapy\]'"):
        robot.connect()


def test_non_diagonal_stiffness_is_refused_before_anything_is_sent(fake_panda_py) -> None:
    with PandaPyBackend("127.0.0.1") as robot:
        calls = robot.panda.controller.calls
        sent = len(calls)
        state = robot.state()
        k = np.diag([1000.0, 1000.0, 1000.0, 100.0, 100.0, 100.0])
        k[0, 1] = k[1, 0] = 200.0
        with pytest.raises(UnsupportedCommandError, match="element-wise.*2ζ√K_ii"):
            robot.send(Command(state.position, state.orientation, stiffness=k))
        assert len(calls) == sent  # nothing reached panda-py
        for bad in ({"wrench": [1.0, 0, 0, 0, 0, 0]}, {"velocity": [0.01, 0, 0, 0, 0, 0]},
                    {"gripper": 0.04}):
            with pytest.raises(UnsupportedCommandError):
                robot.send(Command(state.position, state.orientation, **bad))
        assert len(calls) == sent


def test_tcp_frame_quaternion_order_and_gains(fake_panda_py) -> None:
    with PandaPyBackend("127.0.0.1") as robot:
        # NE_T_EE was set so that the EE frame is the Franka Hand's TCP.
        f_t_ee = np.asarray(robot.panda.robot.read_once().F_T_EE).reshape(4, 4, order="F")
        np.testing.assert_allclose(f_t_ee, transform(*HAND_TCP), atol=1e-12)
        state = robot.state()
        expected_pos, expected_quat = pose_of(column_major(O_T_F @ transform(*HAND_TCP)))
        np.testing.assert_allclose(state.position, expected_pos, atol=1e-12)
        np.testing.assert_allclose(state.orientation, expected_quat, atol=1e-12)
        np.testing.assert_allclose(state.position, [0.5, 0.0, 0.4 - 0.1034], atol=1e-12)
        calls = robot.panda.controller.calls
        # The controller started at the hold stiffness, holding the present pose.
        np.testing.assert_allclose(np.diag(calls[0][1]), [200.0] * 3 + [20.0] * 3)
        quat = np.array([0.0, 0.6, 0.8, 0.0])  # w-x-y-z
        robot.send(Command(state.position + [0.01, 0, 0], quat, stiffness=[800.0] * 3,
                           damping_ratio=0.7))
        kinds = [c[0] for c in calls[-3:]]
        assert kinds == ["set_impedance", "set_damping_ratio", "set_control"]
        np.testing.assert_allclose(np.diag(calls[-3][1]), [800.0] * 3 + [20.0] * 3)
        assert calls[-2][1] == 0.7
        np.testing.assert_allclose(calls[-1][2], [0.6, 0.8, 0.0, 0.0])  # x-y-z-w
        robot.send(Command(state.position, quat, stiffness=np.diag([900.0] * 3 + [50.0] * 3)))
        np.testing.assert_allclose(np.diag(calls[-2][1]), [900.0] * 3 + [50.0] * 3)
    assert not robot.connected


def test_safety_layer_drives_panda_py(fake_panda_py) -> None:
    with PandaPyBackend("127.0.0.1") as robot:
        start = robot.state()
        target = Command(start.position + [0.0, 0.02, 0.0], start.orientation,
                         stiffness=[1000.0] * 3 + [100.0] * 3)
        counts = SafetyLayer(robot).run(lambda state: target, duration=0.05)
        last = [c for c in robot.panda.controller.calls if c[0] == "set_control"][-1]
    assert counts["speed"] > 0  # the 2 cm step is paced
    assert 0.0 < last[1][1] - start.position[1] <= 0.5 * 0.05 + 1e-9


def test_bundled_libfranka_protocol() -> None:
    pytest.importorskip("panda_py", reason="panda-python is not installed")
    version, protocol = bundled_libfranka()
    print(f"\npanda-py bundles libfranka {version} (research-interface protocol {protocol})")
    assert version is not None and protocol is not None
