"""A shipped HRL policy through franky against franky-sim's FR3, the lift scene added to
it and the cube tracked over UDP (vistiff.backends.franky_scene): the transfer test of
bench/franky_transfer.py on a few episodes (slow; franky-sim runs in real time)."""

from __future__ import annotations

import time

import numpy as np
import pytest
from helpers import free_loopback_hosts

pytest.importorskip("franky")
pytest.importorskip("franky_sim")
pytest.importorskip("torch")

from vistiff.backends.franky import FrankyBackend  # noqa: E402
from vistiff.backends.franky_scene import SceneProcess  # noqa: E402
from vistiff.backends.policy import dry_run_on_robot, play_on_robot  # noqa: E402
from vistiff.rl.pretrained import pretrained_policy  # noqa: E402
from vistiff.signals.poses import UDPObjectSource  # noqa: E402

pytestmark = pytest.mark.slow

#: Episodes of the transfer check. In bench/franky_transfer.py's runs the shipped lift policy
#: touched the cube in every episode and lifted it in 1 of 10; from seed 50000 its peak
#: force on the cube was 53-167 N in all four runs. What is asserted is that it perceives
#: the cube through the tracker and goes for it (one episode: CI's time).
SEEDS = (50_000,)


def test_the_lift_policy_goes_for_the_tracked_cube_in_franky_sim() -> None:
    source = UDPObjectSource(port=0)
    scene = SceneProcess("lift", source.port, free_loopback_hosts("127.0.1", 1, 30))
    with scene, FrankyBackend(scene.host, gripper_speed=0.1, damping="inertia") as robot:
        scene.reset(SEEDS[0])
        cube = np.array(scene.truth()["objects"]["cube"])
        deadline = time.monotonic() + 5.0  # until the tracker's datagrams show the new scene
        while ("cube" not in source.latest()
               or np.linalg.norm(source.latest()["cube"].position - cube) > 0.005):
            assert time.monotonic() < deadline, "the tracker never showed the placed cube"
            time.sleep(0.01)
        dry = dry_run_on_robot(pretrained_policy("lift"), robot, source, seed=SEEDS[0])
        res = play_on_robot(pretrained_policy("lift"), robot, source, len(SEEDS), SEEDS[0],
                            before_episode=scene.reset, after_episode=lambda s: scene.truth())
    source.close()
    # The first call grasps the cube the tracker shows: its first target is above it.
    assert dry["primitive"] == "grasp"
    assert np.linalg.norm(dry["requested"].position[:2] - cube[:2]) < 0.03
    # In franky-sim's own physics the fingers reach the cube and press on it.
    forces = [e["scene"]["object_force_peak"] for e in res["episodes"]]
    assert max(forces) > 5.0, forces
    for e in res["episodes"]:
        assert e["held"] is None and e["holds"] == [] and e["atomic_steps"] > 0
        # What the robot believed (its mirror, from the tracked cube) is the plant's truth.
        assert e["success"] == e["scene"]["success"]
