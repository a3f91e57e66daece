"""Videos: a filmed rollout decodes to the expected frames, size and motion."""

from __future__ import annotations

import numpy as np
import pytest

import vistiff
from vistiff.errors import InvalidArgumentError
from vistiff.tasks.expert import run_policy

av = pytest.importorskip("av")
video = pytest.importorskip("vistiff.video")


def _decode(path) -> list[np.ndarray]:
    with av.open(str(path)) as container:
        return [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]


def test_filmed_rollout_decodes_to_every_frame(tmp_path) -> None:
    task = vistiff.make("lift", seed=0)
    rec = video.VideoRecorder(task, fps=25.0, width=320, height=240)
    with rec:
        run_policy(task, task.expert(), seconds=2.0, stop_on_success=False)
    info = rec.write(tmp_path / "lift.mp4", progress=False)
    frames = _decode(info.path)
    # One frame at attach, then one every 40 physics steps of the 2000.
    assert len(frames) == info.frames == 51
    assert frames[0].shape == (240, 320, 3)
    assert info.fps == 25.0
    # The arm moves: the first and the last frame differ in many pixels.
    changed = np.abs(frames[0].astype(int) - frames[-1].astype(int)).max(axis=2) > 30
    assert changed.mean() > 0.01
    # The stiffness bars are drawn: the panel's red x bar is there, bottom left.
    panel = frames[-1][150:240, :90].reshape(-1, 3).astype(int)
    assert np.any((panel[:, 0] > 150) & (panel[:, 1] < 90) & (panel[:, 2] < 90))
    assert not list(tmp_path.glob(".*.part"))


def test_recorder_adds_no_hook_until_attached_and_removes_it() -> None:
    task = vistiff.make("empty", seed=0)
    rec = video.VideoRecorder(task, fps=10.0, width=64, height=48)
    task.step(100)
    assert rec.snapshots == []
    with rec:
        task.step(250)
    task.step(250)
    assert len(rec.snapshots) == 1 + 2  # attach, then steps 100 and 200


def test_bad_video_arguments_are_refused() -> None:
    task = vistiff.make("empty", seed=0)
    with pytest.raises(InvalidArgumentError, match="width"):
        video.VideoRecorder(task, width=321)
    with pytest.raises(InvalidArgumentError, match="fps"):
        video.VideoRecorder(task, fps=float("nan"))
    with pytest.raises(InvalidArgumentError, match="no frames"):
        video.VideoRecorder(task).write("never.mp4")
