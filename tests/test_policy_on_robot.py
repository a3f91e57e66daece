"""A policy on a robot: its task mirrored from the robot's measured state and a tracker's
object poses (vistiff.backends.mirror), played here on vistiff's simulation as the robot
(SimBackend), so that every mirrored quantity has an exact reference."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from vistiff import Command
from vistiff.backends import SafetyLayer, SafetyLimits, SimBackend
from vistiff.backends.mirror import Mirror, MirrorDrive, copy_objects
from vistiff.backends.objects import SimObjectSource, object_source
from vistiff.backends.policy import check_robot_for, go_home
from vistiff.envs.primitive_env import FORCE_SCALE_N
from vistiff.errors import InvalidArgumentError, StalePoseError, UnsupportedCommandError
from vistiff.rl.oracle import PrimitiveOracle
from vistiff.rl.pamdp import make_env
from vistiff.rl.spec import make_task


class _Silent:
    """A tracker that falls silent (no new poses) while ``mute(now)`` is True."""

    def __init__(self, inner: SimObjectSource, mute) -> None:
        self.inner, self.mute = inner, mute
        self._last: dict = {}

    def now(self) -> float:
        return self.inner.now()

    def latest(self) -> dict:
        if not self.mute(self.now()):
            self._last = self.inner.latest()
        return self._last


def _rig(task: str, source_of=lambda plant: SimObjectSource(plant, plant.tracked)):
    """An environment whose task mirrors ``plant`` (the robot) through a tracker on it."""
    env, plant = make_env(task), make_task(task)
    robot = SimBackend(plant).connect()
    layer = SafetyLayer(robot)
    source = source_of(plant)
    drive = MirrorDrive(robot, layer, Mirror(env.task, source))
    env.library.drive = drive
    return env, plant, robot, drive


def _place_like(plant, seed: int) -> None:
    """Put ``plant``'s objects where the task puts them for ``seed``, robot untouched."""
    scratch = make_task(plant.name)
    scratch.reset(seed=seed)
    copy_objects(scratch, plant.model, plant.data)


@pytest.mark.parametrize("task", ["lift", "push"])
def test_the_mirror_observes_what_the_robot_and_a_perfect_tracker_measure(task) -> None:
    env, plant, robot, _ = _rig(task)
    _place_like(plant, 20_000)
    obs, _ = env.reset(seed=20_000)
    oracle = PrimitiveOracle(env)
    for _ in range(4):
        # The plant's own reading, independently: TCP, fingers, F/T force, objects. Its
        # TCP from its present joints (after a step MuJoCo's site poses are one step old;
        # the mirror computes them from the joints the robot reports).
        fresh = mujoco.MjData(plant.model)
        fresh.qpos[:], fresh.mocap_pos[:] = plant.data.qpos, plant.data.mocap_pos
        mujoco.mj_kinematics(plant.model, fresh)
        np.testing.assert_allclose(obs[:3], fresh.site_xpos[plant.robot.tcp_id], atol=1e-12)
        assert obs[3] == pytest.approx(plant.robot.gripper_width(), abs=1e-12)
        np.testing.assert_allclose(obs[4:7], plant.robot.wrench()[:3] / FORCE_SCALE_N,
                                   atol=1e-9)
        np.testing.assert_allclose(obs[7:-1], plant.object_state(), atol=1e-12)
        obs, *_ = env.step(oracle(obs))


def test_the_oracle_lifts_the_cube_of_the_robot_through_the_mirror() -> None:
    env, plant, robot, drive = _rig("lift")
    _place_like(plant, 20_001)
    obs, _ = env.reset(seed=20_001)
    oracle, done = PrimitiveOracle(env), False
    while not done:
        obs, _, terminated, truncated, _ = env.step(oracle(obs))
        done = terminated or truncated or plant.success()
    # The plant's cube, not the mirror's belief, is up.
    assert plant.success() and plant.cube_pos()[2] > 0.06
    assert drive.holds == []


def test_stale_poses_hold_the_robot_then_the_episode_goes_on() -> None:
    window = (0.5, 0.9)  # the tracker falls silent for 0.4 s of the plant's clock
    env, plant, robot, drive = _rig("lift", lambda p: _Silent(
        SimObjectSource(p, p.tracked), lambda t: window[0] <= t < window[1]))
    sent: list[tuple[float, np.ndarray, np.ndarray]] = []
    send = robot.send
    robot.send = lambda cmd: (sent.append((plant.time, cmd.position.copy(),
                                           np.asarray(cmd.stiffness).copy())), send(cmd))[1]
    obs, _ = env.reset(seed=20_000)
    oracle = PrimitiveOracle(env)
    while plant.time < 1.5:
        obs, *_ = env.step(oracle(obs))
    assert len(drive.holds) == 1 and "beyond the 100 ms allowed" in drive.holds[0]
    # From the moment a pose is 100 ms old until poses return, only the hold is sent:
    # one Command, at the measured pose, with the compliant hold stiffness.
    held = [s for s in sent if window[0] + 0.11 <= s[0] < window[1]]
    during = [s for s in sent if window[0] + 0.1 < s[0] < window[1]]
    assert len(during) <= 1 and held == []
    hold = [s for s in sent if window[0] + 0.09 <= s[0] <= window[0] + 0.12]
    assert hold and np.allclose(np.diag(np.atleast_2d(hold[-1][2]))[:3]
                                if hold[-1][2].ndim == 2 else hold[-1][2][:3],
                                SafetyLimits().hold_stiffness[:3])
    # Then the policy acts again: Commands after the window.
    assert any(s[0] > window[1] for s in sent)


def test_poses_that_never_return_end_the_episode_with_the_robot_holding() -> None:
    env, plant, robot, drive = _rig("lift", lambda p: _Silent(
        SimObjectSource(p, p.tracked), lambda t: t >= 0.3))
    drive.hold_timeout = 0.5
    obs, _ = env.reset(seed=20_000)
    oracle = PrimitiveOracle(env)
    with pytest.raises(StalePoseError, match="held 0.5 s on stale object poses"):
        for _ in range(50):
            obs, *_ = env.step(oracle(obs))
    assert drive._layer.holding
    # The last pose is from the last 10 ms sync before 0.3 s; 100 ms later the hold starts,
    # and it lasts the 0.5 s allowed.
    assert 0.29 + 0.1 + 0.5 - 1e-9 <= plant.time < 0.3 + 0.1 + 0.5 + 0.02


def test_going_home_ends_at_the_start_pose_stiffness_and_open_fingers() -> None:
    plant = make_task("lift")
    robot = SimBackend(plant).connect()
    layer = SafetyLayer(robot)
    home = plant.robot.tcp_pose()
    # Somewhere else, fingers closed, stiff.
    plant.controller.command(Command(position=home[0] + [0.05, -0.05, -0.1],
                                     orientation=home[1], gripper="close"))
    plant.step(1500)
    k = np.diag([300.0, 300.0, 300.0, 30.0, 30.0, 30.0])
    left = go_home(robot, layer, home, k)
    assert left <= 0.005
    np.testing.assert_allclose(plant.controller.stiffness, k, atol=1e-6)
    assert plant.robot.gripper_width() >= 0.079


def test_backends_that_cannot_play_the_task_are_refused() -> None:
    lift = {"task": "lift"}
    wipe_robot = SimBackend("wipe").connect()  # a pad, no gripper
    with pytest.raises(UnsupportedCommandError, match="does not drive the gripper"):
        check_robot_for(lift, wipe_robot)
    with pytest.raises(UnsupportedCommandError, match="no tracked form"):
        check_robot_for({"task": "wipe"}, wipe_robot)


@pytest.mark.parametrize("spec", ["udp:0", "udp:70000", "tcp:5000", "file:", "udp:x"])
def test_an_object_source_spec_names_the_forms_it_allows(spec) -> None:
    with pytest.raises(InvalidArgumentError, match="udp:PORT"):
        object_source(spec)


def test_a_tracker_of_another_tasks_scene_is_refused_before_anything_moves(tmp_path) -> None:
    from vistiff.backends.policy import check_scene

    env, plant = make_env("push"), make_task("lift")  # a push policy, the lift scene
    robot = SimBackend(plant).connect()
    mirror = Mirror(env.task, SimObjectSource(plant, plant.tracked))
    with pytest.raises(UnsupportedCommandError, match=r"poses of \['cube'\].*needs \['block'\]"):
        check_scene(mirror, robot, timeout=0.05)
    assert plant.time == pytest.approx(0.051, abs=0.002)  # it waited, holding, then refused


def test_the_door_mirror_follows_an_expert_opening_hinge_handle_and_latch() -> None:
    env, plant, robot, drive = _rig("door")
    _place_like(plant, 20_000)
    obs, _ = env.reset(seed=20_000)
    oracle, done = PrimitiveOracle(env), False
    # The tracker sees the bodies' poses, which after a MuJoCo step are one step (1 ms)
    # behind the joints the plant's own state reads: 3e-4 rad seen, the lever turning fast.
    while not done:
        np.testing.assert_allclose(obs[7:10], plant.object_state()[:3], atol=1e-3)
        obs, _, terminated, truncated, _ = env.step(oracle(obs))
        done = terminated or truncated or plant.hinge_angle() > 0.1
    assert plant.hinge_angle() > 0.1 and not plant.latched  # it did open, unlatched
    np.testing.assert_allclose(obs[7:10], plant.object_state()[:3], atol=1e-3)


def test_a_link_lost_mid_episode_ends_the_play_with_the_backends_reason(monkeypatch) -> None:
    from vistiff.backends.policy import play_on_robot
    from vistiff.errors import BackendError
    from vistiff.rl.pretrained import pretrained_policy

    plant = make_task("lift")
    robot = SimBackend(plant).connect()
    advance = robot.advance

    def lossy(seconds=None):
        if plant.time > 1.0:
            raise BackendError("the link to the robot is lost (test)")
        advance(seconds)

    monkeypatch.setattr(robot, "advance", lossy)
    with pytest.raises(BackendError, match="lost \\(test\\)"):
        play_on_robot(pretrained_policy("lift"), robot, SimObjectSource(plant, plant.tracked),
                      episodes=1, seed=20_000)
    assert 1.0 < plant.time < 1.01  # it stopped at once, not after the episode


def test_the_cli_refuses_a_robot_play_without_a_usable_object_source() -> None:
    from typer.testing import CliRunner

    from vistiff.cli import app
    from vistiff.rl.pretrained import pretrained_policy

    runner = CliRunner()
    policy = str(pretrained_policy("lift"))
    res = runner.invoke(app, ["play", policy, "--backend", "franky", "--host", "127.0.0.250"])
    assert res.exit_code == 2 and "--objects udp:PORT" in res.output
    res = runner.invoke(app, ["play", policy, "--backend", "franky", "--host", "127.0.0.250",
                              "--objects", "tcp:9870"])
    assert res.exit_code == 2 and "got 'tcp:9870'" in res.output


def test_a_backends_clock_is_the_time_of_its_state() -> None:
    robot = SimBackend(make_task("lift")).connect()
    robot.advance(0.037)
    assert robot.now() == robot.state().time == pytest.approx(0.037)
