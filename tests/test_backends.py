"""Backends and the safety layer, in simulation: every limit acts before the robot sees it.

Expected values are hand arithmetic from the limits (rate × period, F/K), never
quantities the layer computed about itself. A spy backend records what reached it.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable

import numpy as np
import pytest
from helpers import UNFILTERED, measure_deflection

import vistiff
from vistiff.backends import (
    LIMIT_NAMES,
    Backend,
    Capabilities,
    RobotState,
    SafetyLayer,
    SafetyLimits,
    SimBackend,
)
from vistiff.errors import (
    BackendError,
    InvalidArgumentError,
    NotSPDError,
    UnsupportedCommandError,
)
from vistiff.tasks.perturb import push_tcp

T = 0.001  # control period of the simulation, s


class Spy(SimBackend):
    """The simulation, recording (sim time, Command) for everything that reaches it."""

    def __init__(self, **controller: object) -> None:
        super().__init__("empty", seed=0, controller={**UNFILTERED, **controller})
        self.received: list[tuple[float, vistiff.Command]] = []

    def _apply(self, cmd: vistiff.Command) -> None:
        self.received.append((self.task.time, cmd))
        super()._apply(cmd)


class Limited(Spy):
    """A robot interface that realises less: no wrench, diagonal stiffness, no gripper."""

    @property
    def capabilities(self) -> Capabilities:
        return Capabilities(max_stiffness=[1000.0] * 3 + [100.0] * 3, full_stiffness=False,
                            wrench_feedforward=False, gripper=False)


@pytest.fixture
def spy() -> Spy:
    with Spy() as backend:
        yield backend


def constant(position: np.ndarray, quat: np.ndarray,
             **fields: object) -> Callable[[RobotState], vistiff.Command]:
    """A producer sending the same Command every tick."""
    cmd = vistiff.Command(position, quat, **fields)
    return lambda state: cmd


def start_pose(backend: SimBackend) -> tuple[np.ndarray, np.ndarray]:
    state = backend.state()
    return state.position.copy(), state.orientation.copy()


def angle(q1: np.ndarray, q2: np.ndarray) -> float:
    """Rotation angle between two unit quaternions, rad (independent of MuJoCo)."""
    return 2.0 * float(np.arccos(min(1.0, abs(float(np.dot(q1, q2))))))


# ---------------------------------------------------------------- the backend
def test_sim_state_reads_the_robot_and_takes_the_wrench_about_the_tcp(spy: Spy) -> None:
    task = spy.task
    force = np.array([3.0, -2.0, 4.0])
    task.add_step_hook(lambda t: push_tcp(t, force))
    spy.advance(0.05)
    state = spy.state()
    pos, quat = task.robot.tcp_pose()
    assert np.allclose(state.q, task.robot.joint_positions())
    assert np.allclose(state.dq, task.robot.joint_velocities())
    assert np.allclose(state.position, pos) and np.allclose(state.orientation, quat)
    assert np.allclose(state.twist, task.robot.tcp_twist())
    assert np.allclose(state.stiffness, task.controller.stiffness)
    assert state.time == pytest.approx(0.05)
    # A pure force applied at the TCP: the torque about the TCP is zero, about the
    # F/T sensor it is (p_tcp − p_ft) × f (what Robot.wrench reports).
    assert np.allclose(state.wrench[:3], force, atol=1e-6)
    # (1e-4 Nm: the hook places the push after the step, the reading is of before it.)
    assert np.allclose(state.wrench[3:], 0.0, atol=1e-4)
    lever = pos - task.data.site_xpos[task.robot.ft_site_id]
    assert np.linalg.norm(np.cross(lever, force)) > 0.1
    assert np.allclose(task.robot.wrench()[3:], np.cross(lever, force), atol=1e-4)
    assert spy.control_period == T
    assert not state.q.flags.writeable


def test_lifecycle_errors_and_context_manager_closes_on_errors() -> None:
    backend = SimBackend()
    cmd = vistiff.Command(*backend.task.robot.tcp_pose())
    for call in (backend.state, lambda: backend.send(cmd), backend.advance):
        with pytest.raises(BackendError, match="connect"):
            call()
    with pytest.raises(RuntimeError, match="inside"), backend:
        assert backend.connected
        raise RuntimeError("inside")
    assert not backend.connected
    with pytest.raises(BackendError, match="closed"):
        backend.state()
    backend.close()  # closing twice is harmless
    with pytest.raises(BackendError, match="already closed"):
        backend.connect()
    with SimBackend() as fresh, pytest.raises(BackendError, match="already connected"):
        fresh.connect()


def test_advance_steps_the_physics_in_whole_periods(spy: Spy) -> None:
    spy.advance(0.25)
    assert spy.task.time == pytest.approx(0.25)
    spy.advance()
    assert spy.task.time == pytest.approx(0.251)
    with pytest.raises(InvalidArgumentError, match="seconds"):
        spy.advance(0.0005)
    with pytest.raises(InvalidArgumentError, match="seconds"):
        spy.advance(-1.0)


def test_backend_refuses_what_it_cannot_realise_never_drops_it() -> None:
    with Limited() as robot:
        pos, quat = start_pose(robot)
        full = np.diag([800.0] * 3 + [50.0] * 3)
        full[0, 1] = full[1, 0] = 100.0
        bad = {"wrench": dict(wrench=[5.0, 0, 0, 0, 0, 0]), "diagonal": dict(stiffness=full),
               "gripper": dict(gripper="open"), "range": dict(stiffness=[2000.0] * 3)}
        for match, fields in bad.items():
            with pytest.raises(UnsupportedCommandError, match=match):
                robot.send(vistiff.Command(pos, quat, **fields))
        assert robot.received == []
        # Through the layer, stiffness is clipped to the backend's range, not refused.
        layer = SafetyLayer(robot, SafetyLimits(max_stiffness_rate=1e9))
        sent = layer.send(vistiff.Command(pos, quat, stiffness=[2000.0] * 3), 0.0)
        assert np.allclose(sent.stiffness[:3], 1000.0)  # min(3000 limit, 1000 range)
        with pytest.raises(UnsupportedCommandError, match="wrench"):
            layer.send(vistiff.Command(pos, quat, wrench=[5.0, 0, 0, 0, 0, 0]), 0.001)


# ---------------------------------------------------------------- per-Command limits
def test_workspace_clips_targets_onto_the_box_and_the_tcp_stays_inside() -> None:
    lo, hi = np.array([0.2, -0.1, 0.3]), np.array([0.35, 0.1, 0.6])
    # Critically damped on the arm's inertia: the TCP does not overshoot the stopped
    # target (the unit-mass design overshoots by up to 12 mm at 0.5 m/s, see docs/robot.md).
    spy = Spy(damping="inertia").connect()
    layer = SafetyLayer(spy, SafetyLimits(workspace_min=lo, workspace_max=hi))
    _, quat = start_pose(spy)
    far = np.array([0.9, -0.5, 0.1])  # outside on every axis
    tcp = []
    spy.task.add_step_hook(lambda t: tcp.append(t.robot.tcp_pose()[0]))
    counts = layer.run(constant(far, quat), duration=1.5)
    targets = np.array([c.position for _, c in spy.received])
    assert np.all(targets >= lo - 1e-12) and np.all(targets <= hi + 1e-12)
    assert np.allclose(targets[-1], [0.35, -0.1, 0.3])  # the box corner nearest to `far`
    tcp = np.array(tcp)
    assert np.all(tcp >= lo - 0.0005) and np.all(tcp <= hi + 0.0005)
    assert np.allclose(tcp[-1], [0.35, -0.1, 0.3], atol=0.002)
    assert counts["workspace"] == 1500  # every Command was outside


def test_stiffness_above_the_limit_is_clipped_and_counted(spy: Spy,
                                                          caplog: pytest.LogCaptureFixture) -> None:
    layer = SafetyLayer(spy, SafetyLimits(max_stiffness_rate=1e9))
    pos, quat = start_pose(spy)
    with caplog.at_level(logging.WARNING, logger="vistiff.backends.safety"):
        counts = layer.run(constant(pos, quat, stiffness=[5000.0, 2000.0, 2000.0]), 0.2)
    assert counts["stiffness"] == 200
    assert any("'stiffness' acts" in r.getMessage() for r in caplog.records)
    assert all(c.stiffness[0] <= 3000.0 for _, c in spy.received)
    # The robot really is 3000 N/m along x: 30 N deflect it 30/3000 = 10 mm (5000: 6 mm).
    dpos, _ = measure_deflection(spy.task, np.array([30.0, 0.0, 0.0]), seconds=2.0)
    assert dpos[0] == pytest.approx(0.010, rel=0.05)


def test_full_stiffness_is_clipped_in_the_limits_metric_keeping_directions(spy: Spy) -> None:
    layer = SafetyLayer(spy, SafetyLimits(max_stiffness_rate=1e9,
                                          max_rotational_stiffness_rate=1e9))
    pos, quat = start_pose(spy)
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    rot = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    k = np.eye(6) * 50.0
    k[:3, :3] = rot @ np.diag([5000.0, 1000.0, 1000.0]) @ rot.T
    sent = layer.send(vistiff.Command(pos, quat, stiffness=k), 0.0)
    expected = np.eye(6) * 50.0
    expected[:3, :3] = rot @ np.diag([3000.0, 1000.0, 1000.0]) @ rot.T
    assert np.allclose(sent.stiffness, expected)
    with pytest.raises(NotSPDError, match="cmd.stiffness"):
        layer.send(vistiff.Command(pos, quat, stiffness=-np.eye(6)), 0.001)


def test_feed_forward_wrench_is_scaled_to_the_limits_and_realised(spy: Spy) -> None:
    layer = SafetyLayer(spy)  # 40 N, 10 Nm
    pos, quat = start_pose(spy)
    k = [2000.0] * 3 + [300.0] * 3
    layer.run(constant(pos, quat, stiffness=k), 0.5)  # rate limit: 1000 → 2000 in 0.1 s
    counts = layer.run(constant(pos, quat, stiffness=k, wrench=[60.0, 0, 80.0, 0, 0, 20.0]),
                       2.0)
    last = spy.received[-1][1]
    assert np.allclose(last.wrench, [24.0, 0.0, 32.0, 0.0, 0.0, 10.0])  # 100 N → 40 N, 20 → 10
    assert counts["force"] == counts["torque"] == 2000
    # In free space the TCP settles where the spring balances the force: f/K.
    tcp = spy.state().position
    assert tcp - pos == pytest.approx([24.0 / 2000, 0.0, 32.0 / 2000], abs=0.0015)


def test_velocity_feed_forward_is_scaled_to_the_speed_limits(spy: Spy) -> None:
    layer = SafetyLayer(spy)
    pos, quat = start_pose(spy)
    sent = layer.send(vistiff.Command(pos, quat, velocity=[0.0, 3.0, 4.0, 0.0, 0.0, -2.0]), 0.0)
    assert np.allclose(sent.velocity, [0.0, 0.3, 0.4, 0.0, 0.0, -1.0])  # 5 → 0.5 m/s, 2 → 1
    assert np.allclose(spy.received[-1][1].velocity, sent.velocity)
    assert layer.counts["velocity"] == 1


# ---------------------------------------------------------------- rate limits
def test_a_stiffness_step_is_rate_limited_along_one_segment(spy: Spy) -> None:
    layer = SafetyLayer(spy)  # 10000 N/m/s, 1000 Nm/rad/s: 10 N/m and 1 Nm/rad per tick
    pos, quat = start_pose(spy)
    layer.run(constant(pos, quat, stiffness=[3000.0] * 3 + [150.0] * 3), 0.3)
    kx = np.array([c.stiffness[0] for _, c in spy.received])
    kr = np.array([c.stiffness[3] for _, c in spy.received])
    i = np.arange(1, kx.size + 1)
    # 1000 → 3000 N/m takes 0.2 s; the rotational 50 → 150 (0.1 s alone) is slowed to
    # the same 200 ticks, so K moves on the segment between the two matrices.
    assert np.allclose(kx, np.minimum(1000.0 + 10.0 * i, 3000.0))
    assert np.allclose(kr, np.minimum(50.0 + 0.5 * i, 150.0))
    assert np.allclose(np.diag(spy.task.controller.stiffness), [3000.0] * 3 + [150.0] * 3)
    assert layer.counts["stiffness_rate"] == 199


def test_a_robot_stiffer_than_the_limit_is_ramped_down_from_the_start(spy: Spy) -> None:
    spy.task.controller.set_stiffness([4000.0] * 3)
    layer = SafetyLayer(spy)
    layer.run(lambda state: None, 0.05)  # no producer: 50 ticks, before the watchdog
    kx = [c.stiffness[0] for _, c in spy.received]
    assert np.allclose(kx, 4000.0 - 10.0 * np.arange(1, 51))  # 10 N/m per tick towards 3000


def test_consecutive_targets_move_at_most_the_speed_limit(spy: Spy) -> None:
    layer = SafetyLayer(spy)  # 0.5 m/s, 1 rad/s
    pos, quat = start_pose(spy)
    goal = pos + [0.0, 0.08, 0.0]
    # Turned 0.3 rad about world z: the Hamilton product (cos 0.15, 0, 0, sin 0.15) ⊗ q0.
    w = np.array([np.cos(0.15), 0.0, 0.0, np.sin(0.15)])
    turned = np.concatenate(([w[0] * quat[0] - np.dot(w[1:], quat[1:])],
                             w[0] * quat[1:] + quat[0] * w[1:] + np.cross(w[1:], quat[1:])))
    speeds = []
    spy.task.add_step_hook(lambda t: speeds.append(np.linalg.norm(t.robot.tcp_twist()[:3])))
    layer.run(constant(goal, turned, stiffness=[2000.0] * 3 + [100.0] * 3), 0.6)
    targets = np.array([c.position for _, c in spy.received])
    i = np.arange(1, len(targets) + 1)
    assert np.allclose(targets[:, 1] - pos[1], np.minimum(0.0005 * i, 0.08))  # v·dt = 0.5 mm
    steps = [angle(a.orientation, b.orientation)
             for (_, a), (_, b) in zip(spy.received, spy.received[1:], strict=False)]
    assert max(steps) <= 1e-3 + 1e-9  # ω·dt = 1 mrad
    assert angle(spy.received[299][1].orientation, turned) < 1e-6  # 0.3 rad in 300 ticks
    assert angle(spy.received[150][1].orientation, turned) == pytest.approx(0.149, abs=1e-6)
    assert max(speeds) < 0.5 * 1.2  # the TCP follows at about the target's speed


# ---------------------------------------------------------------- watchdog and stops
def test_watchdog_holds_compliantly_after_100_ms_without_commands(spy: Spy) -> None:
    layer = SafetyLayer(spy)
    pos, quat = start_pose(spy)

    def producer(state: RobotState) -> vistiff.Command | None:
        if state.time >= 0.3 - 1e-9:
            return None  # the producer went silent
        return vistiff.Command(pos + [0.0, 0.1 * state.time, 0.0], quat,
                               stiffness=[2000.0] * 3)

    layer.run(producer, 0.6)
    times = [t for t, _ in spy.received]
    assert len(times) == 301  # 300 Commands, then one hold
    assert times[-1] - times[-2] == pytest.approx(0.1, abs=1.5 * T)
    hold = spy.received[-1][1]
    assert np.allclose(hold.stiffness, [200.0] * 3 + [20.0] * 3)
    assert hold.wrench is None and hold.damping_ratio == 1.0
    assert layer.holding and layer.counts["watchdog"] == 1
    held = hold.position.copy()
    layer.run(lambda state: None, 1.0)
    drift = np.linalg.norm(spy.state().position - held)
    assert drift < 0.002  # 2 mm under gravity at 200 N/m
    # A new Command resumes from the hold: 200 → 2000 N/m at 10 N/m per tick.
    sent = layer.send(vistiff.Command(held, quat, stiffness=[2000.0] * 3), spy.state().time)
    assert sent.stiffness[0] == pytest.approx(210.0) and not layer.holding


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_a_producer_raising_leaves_the_robot_holding_compliantly(
        spy: Spy, error: type[BaseException]) -> None:
    layer = SafetyLayer(spy)
    pos, quat = start_pose(spy)

    def producer(state: RobotState) -> vistiff.Command:
        if state.time >= 0.2 - 1e-9:
            raise error("producer failed")
        return vistiff.Command(pos + [0.0, 0.2 * state.time, 0.0], quat, stiffness=[2000.0] * 3)

    with pytest.raises(error, match="producer failed"):
        layer.run(producer, 1.0)
    hold = spy.received[-1][1]
    assert np.allclose(hold.stiffness, [200.0] * 3 + [20.0] * 3)
    assert np.allclose(hold.position, spy.task.robot.tcp_pose()[0])  # the measured pose
    assert layer.counts["stop"] == 1 and layer.holding
    # Compliant: 2 N deflect the held arm by 2/200 = 10 mm.
    dpos, _ = measure_deflection(spy.task, np.array([2.0, 0.0, 0.0]), seconds=3.0)
    assert dpos[0] == pytest.approx(0.010, rel=0.1)


def test_the_layer_as_context_manager_holds_on_errors_and_on_exit(spy: Spy) -> None:
    pos, quat = start_pose(spy)
    with pytest.raises(ValueError, match="oops"), SafetyLayer(spy) as layer:
        layer.send(vistiff.Command(pos, quat, stiffness=[2000.0] * 3), spy.state().time)
        raise ValueError("oops")
    assert layer.holding and layer.counts["stop"] == 1
    with SafetyLayer(spy) as quiet:
        quiet.send(vistiff.Command(pos, quat, stiffness=[800.0] * 3), spy.state().time)
    assert quiet.holding and quiet.counts["stop"] == 0
    assert np.allclose(spy.received[-1][1].stiffness, [200.0] * 3 + [20.0] * 3)


def test_non_finite_values_never_reach_the_backend(spy: Spy) -> None:
    layer = SafetyLayer(spy)
    pos, quat = start_pose(spy)
    with pytest.raises(InvalidArgumentError, match="position"):
        vistiff.Command([np.nan, 0.0, 0.5], quat)
    tampered = vistiff.Command(pos, quat)
    object.__setattr__(tampered, "position", np.array([np.nan, 0.0, 0.5]))
    rewritten = vistiff.Command(pos, quat, stiffness=[500.0] * 6)
    rewritten.stiffness.flags.writeable = True  # an owner may unlock its array
    rewritten.stiffness[0] = np.inf
    for cmd, field in ((tampered, "position"), (rewritten, "stiffness")):
        with pytest.raises(InvalidArgumentError, match=field):
            layer.send(cmd, 0.0)
        with pytest.raises(InvalidArgumentError, match=field):
            spy.send(cmd)  # nor directly, bypassing the layer
    assert spy.received == []
    with pytest.raises(InvalidArgumentError, match="position"):
        layer.run(lambda state: tampered, 0.1)
    assert len(spy.received) == 1  # only the compliant hold of the clean stop
    assert all(np.all(np.isfinite(c.position)) for _, c in spy.received)


def test_filter_limits_without_sending_for_dry_runs(spy: Spy) -> None:
    layer = SafetyLayer(spy)
    pos, quat = start_pose(spy)
    out = layer.filter(vistiff.Command(pos + [0.0, 0.1, 0.0], quat), 0.0)
    assert out.position[1] - pos[1] == pytest.approx(0.0005)  # one period at 0.5 m/s
    assert spy.received == []


# ---------------------------------------------------------------- configuration, bad input
def test_limits_defaults_json_round_trip_and_unknown_keys(tmp_path: object) -> None:
    limits = SafetyLimits()
    assert limits.max_stiffness.tolist() == [3000.0] * 3 + [300.0] * 3
    assert limits.watchdog_timeout == 0.1
    path = tmp_path / "limits.json"
    path.write_text(json.dumps({**limits.to_dict(), "max_speed": 0.25}))
    loaded = SafetyLimits.from_json(path)
    assert loaded.max_speed == 0.25 and np.allclose(loaded.workspace_max, limits.workspace_max)
    with pytest.raises(InvalidArgumentError, match="max_sped"):
        SafetyLimits.from_dict({"max_sped": 0.25})
    with pytest.raises(InvalidArgumentError, match="path"):
        SafetyLimits.from_json(tmp_path / "missing.json")
    assert set(SafetyLayer(SimBackend()).counts) == set(LIMIT_NAMES)


@pytest.mark.parametrize(("options", "name"), [
    ({"max_speed": -1.0}, "max_speed"),
    ({"max_force": np.nan}, "max_force"),
    ({"watchdog_timeout": 0.0}, "watchdog_timeout"),
    ({"workspace_min": [0.5, 0.0, 0.0], "workspace_max": [0.4, 1.0, 1.0]}, "workspace_min"),
    ({"max_stiffness": [3000.0] * 3}, "max_stiffness"),
    ({"hold_stiffness": [4000.0] * 6}, "hold_stiffness"),
    ({"hold_damping_ratio": "high"}, "hold_damping_ratio"),
])
def test_bad_limits_name_the_argument(options: dict, name: str) -> None:
    with pytest.raises(InvalidArgumentError, match=name):
        SafetyLimits(**options)


def test_bad_arguments_name_themselves(spy: Spy) -> None:
    pos, quat = start_pose(spy)
    with pytest.raises(InvalidArgumentError, match="backend"):
        SafetyLayer("sim")
    with pytest.raises(InvalidArgumentError, match="limits"):
        SafetyLayer(spy, {"max_speed": 0.1})
    layer = SafetyLayer(spy)
    with pytest.raises(InvalidArgumentError, match="producer"):
        layer.run(3, 1.0)
    with pytest.raises(InvalidArgumentError, match="duration"):
        layer.run(lambda state: None, 0.0)
    with pytest.raises(InvalidArgumentError, match="cmd"):
        layer.send("go", 0.0)
    with pytest.raises(InvalidArgumentError, match="cmd.stiffness"):
        layer.send(vistiff.Command(pos, quat, stiffness=[-1.0, 0.0, 0.0]), 0.0)
    layer.send(vistiff.Command(pos, quat), 0.5)
    with pytest.raises(InvalidArgumentError, match="now"):
        layer.send(vistiff.Command(pos, quat), 0.2)
    with pytest.raises(InvalidArgumentError, match="task"):
        SimBackend(task=3)
    with pytest.raises(InvalidArgumentError, match="seed"):
        SimBackend(spy.task, seed=1)
    assert isinstance(spy, Backend)


def test_the_layer_refuses_to_start_outside_the_workspace(spy: Spy) -> None:
    layer = SafetyLayer(spy, SafetyLimits(workspace_min=[0.4, -0.5, 0.0]))  # TCP at x = 0.31
    with pytest.raises(BackendError, match="outside the workspace"):
        layer.run(lambda state: None, 0.1)
    assert spy.received == []
