"""The frame-by-frame policy player behind ``vistiff view TASK --policy``."""

from __future__ import annotations

import numpy as np

from vistiff.rl.evaluate import run_episode
from vistiff.rl.oracle import PrimitiveOracle
from vistiff.rl.pamdp import make_env
from vistiff.rl.primitives import TaskDrive
from vistiff.rl.watch import Watch

FRAME = 17  # physics steps per frame: 1 ms each, about 60 frames/s


def test_an_episode_played_frame_by_frame_is_the_episode_played_at_once() -> None:
    env = make_env("lift")
    times: list[float] = []
    watch = Watch(env, PrimitiveOracle(env), FRAME, lambda t: times.append(t.time),
                  lambda: True)
    first = next(watch.episodes(seed=20_000))
    ref_env = make_env("lift")
    ref = run_episode(ref_env, PrimitiveOracle(ref_env), seed=20_000)
    assert first["seed"] == 20_000 and first["success"] == ref["success"] is True
    assert first["calls"] == ref["sequence"]
    assert first["return"] == ref["return"]
    steps = np.round(np.array(times) / env.task.timestep).astype(int)
    assert np.all(steps % FRAME == 0) and np.all(np.diff(steps) == FRAME)
    assert steps[-1] + FRAME > round(env.task.time / env.task.timestep)  # none skipped


def test_closing_the_view_stops_inside_a_primitive_and_gives_the_drive_back() -> None:
    env = make_env("lift")
    frames: list[np.ndarray] = []
    acting: list[str] = []

    def on_frame(task) -> None:
        frames.append(task.robot.tcp_pose()[0])
        acting.append(watch.acting)

    watch = Watch(env, PrimitiveOracle(env), FRAME, on_frame, lambda: len(frames) < 40)
    assert list(watch.episodes(seed=20_000)) == []  # closed before the episode ended
    assert len(frames) == 40
    assert round(env.task.time / env.task.timestep) == 41 * FRAME  # stopped at frame 41
    assert np.linalg.norm(frames[-1] - frames[0]) > 0.01  # the oracle moved the arm
    ref = make_env("lift")
    first = ref.split_action(PrimitiveOracle(ref)(ref.reset(seed=20_000)[0]))[0]
    assert acting[0] == f"{first} (episode seed 20000, call 1)"
    assert isinstance(env.library.drive, TaskDrive) and env.library.drive is not watch.drive
