"""Object-pose sources (vistiff.backends.objects): the simulation as a tracker, the UDP
stream and a recording; stale or missing poses refused; the velocity filter."""

from __future__ import annotations

import json
import socket
import time

import mujoco
import numpy as np
import pytest

import vistiff
from vistiff.backends.objects import (
    PoseFilter,
    RecordedObjectSource,
    SimObjectSource,
    UDPObjectSource,
    fresh_poses,
    message,
)
from vistiff.errors import InvalidArgumentError, StalePoseError


@pytest.mark.parametrize("name", ["lift", "push"])
def test_the_simulation_as_a_perfect_tracker_gives_the_policys_observation(name):
    task = vistiff.make(name, seed=4)
    task.step(200)
    src = SimObjectSource(task, task.tracked)
    poses = fresh_poses(src, tuple(task.tracked), max_age=0.0)
    np.testing.assert_array_equal(task.object_state_from(poses), task.object_state())


def test_a_late_tracker_delivers_what_it_saw_latency_ago():
    task = vistiff.make("lift", seed=0)
    body = task.model.body("cube").id
    adr = task.model.jnt_qposadr[task.model.body("cube").jntadr[0]]
    task.data.qpos[adr + 2] += 0.3  # lift the cube's free joint: it falls
    src = SimObjectSource(task, task.tracked, period=0.01, latency=0.05)
    truth = {}
    for _ in range(300):
        task.step(1)
        src.capture()
        truth[round(task.time, 6)] = task.data.xpos[body].copy()
    pose = src.latest()["cube"]
    assert task.time - 0.06 <= pose.stamp <= task.time - 0.05 + 1e-9
    np.testing.assert_allclose(pose.position, truth[round(pose.stamp, 6)], atol=1e-12)
    assert task.data.xpos[body][2] < pose.position[2]  # it has fallen since
    with pytest.raises(StalePoseError, match=r"'cube' is \d+ ms old, beyond the 20 ms"):
        fresh_poses(src, ("cube",), max_age=0.02)


def _send(port: int, payload: bytes) -> None:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.sendto(payload, ("127.0.0.1", port))


def _wait(pred, timeout: float = 2.0) -> None:
    end = time.monotonic() + timeout
    while not pred() and time.monotonic() < end:
        time.sleep(0.005)


def test_the_udp_stream_takes_good_poses_and_drops_bad_ones():
    src = UDPObjectSource()
    try:
        p, q = np.array([0.5, 0.01, 0.025]), np.array([1.0, 0.0, 0.0, 0.0])
        _send(src.port, message(1.0, {"cube": (p, q)}))
        _wait(lambda: src.received == 1)
        pose = fresh_poses(src, ("cube",), max_age=0.5)["cube"]
        np.testing.assert_array_equal(pose.position, p)
        bad = [b"not json", b'{"t": 1, "objects": {"cube": {"p": [NaN, 0, 0], "q": [1,0,0,0]}}}',
               json.dumps({"t": 1, "objects": {"cube": {"p": [0, 0, 0], "q": [2, 0, 0, 0]}}})
               .encode(), json.dumps({"t": 1, "objects": {"cube": {"p": [0, 0]}}}).encode(),
               json.dumps({"objects": {}}).encode()]
        for b in bad:
            _send(src.port, b)
        _wait(lambda: src.rejected == len(bad))
        assert src.rejected == len(bad) and src.received == 1
        np.testing.assert_array_equal(src.latest()["cube"].position, p)  # kept, not replaced
        time.sleep(0.12)
        with pytest.raises(StalePoseError, match="beyond the 100 ms"):
            fresh_poses(src, ("cube",), max_age=0.1)
        with pytest.raises(StalePoseError, match=r"no pose of 'block'.*\['cube'\]"):
            fresh_poses(src, ("block",), max_age=1.0)
    finally:
        src.close()


def test_a_recording_replays_by_its_times(tmp_path):
    rows = [message(10.0 + 0.05 * i, {"cube": (np.array([0.5, 0, 0.02 + 0.01 * i]),
                                               np.array([1.0, 0, 0, 0]))}).decode()
            for i in range(4)]
    (tmp_path / "poses.jsonl").write_text("\n".join(rows) + "\n")
    src = RecordedObjectSource(tmp_path / "poses.jsonl")
    assert src.latest()["cube"].position[2] == pytest.approx(0.02)
    time.sleep(0.11)
    assert src.latest()["cube"].position[2] >= 0.04 - 1e-12
    (tmp_path / "bad.jsonl").write_text(rows[0] + "\n{\"t\": 1}\n")
    with pytest.raises(InvalidArgumentError, match=r"bad.jsonl:2: a message is"):
        RecordedObjectSource(tmp_path / "bad.jsonl")


def test_the_velocity_filter_tracks_a_constant_velocity_and_ignores_repeats():
    f = PoseFilter(tau=0.05)
    v = np.array([0.1, -0.2, 0.05])
    dt = 0.01
    first = None
    for i in range(200):
        out = f.update(v * i * dt, i * dt)
        if i == 1:
            first = out
    # The first difference enters through the low-pass: α = dt / (τ + dt).
    np.testing.assert_allclose(first, v * dt / (0.05 + dt), rtol=1e-9)
    np.testing.assert_allclose(out, v, rtol=1e-9)
    np.testing.assert_array_equal(f.update(np.zeros(3), 199 * dt), out)  # a repeated stamp


@pytest.mark.slow
def test_the_door_seen_by_a_perfect_tracker_is_the_door():
    task = vistiff.make("door", seed=2)
    expert = task.expert()
    src = SimObjectSource(task, task.tracked)
    agree, n = 0, 0
    for i in range(6000):
        if i % task.logic_every == 0:
            task.controller.command(expert(task))
        task.step()
        if i % task.logic_every == task.logic_every - 1:
            # After a step, MuJoCo's body poses are those before its integration, its qpos
            # after: bring the poses up to the joints, as a tracker at this instant sees.
            mujoco.mj_kinematics(task.model, task.data)
            seen = task.object_state_from(fresh_poses(src, tuple(task.tracked), 0.0))
            truth = task.object_state()
            np.testing.assert_allclose(seen[[0, 1, 3, 4, 5]], truth[[0, 1, 3, 4, 5]],
                                       atol=1e-9)
            agree += seen[2] == truth[2]
            n += 1
    assert task.success() and agree == n  # the latch inferred tick by tick, the door opened
