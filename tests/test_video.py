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
    # One frame every 40 physics steps of the 2000.
    assert len(frames) == info.frames == 50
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
    assert len(rec.snapshots) == 2  # after steps 100 and 200


def test_bad_video_arguments_are_refused() -> None:
    task = vistiff.make("empty", seed=0)
    with pytest.raises(InvalidArgumentError, match="width"):
        video.VideoRecorder(task, width=321)
    with pytest.raises(InvalidArgumentError, match="fps"):
        video.VideoRecorder(task, fps=float("nan"))
    with pytest.raises(InvalidArgumentError, match="no frames"):
        video.VideoRecorder(task).write("never.mp4")


def test_expert_cli_writes_a_video_of_its_first_episode(tmp_path) -> None:
    from typer.testing import CliRunner

    from vistiff.cli import app

    path = tmp_path / "push.mp4"
    result = CliRunner().invoke(app, ["expert", "push", "--episodes", "1", "--video", str(path)])
    assert result.exit_code == 0, result.output
    frames = _decode(path)
    # The episode runs to success or the horizon; either way at 25 fps on the 1 kHz clock.
    task = vistiff.make("push", seed=0)
    metrics = run_policy(task, task.expert())
    assert len(frames) == int(round(metrics["sim_time"] * 1000)) // 40
    assert frames[0].shape == (360, 480, 3)
    assert not np.array_equal(frames[0], frames[-1])


def test_experiment_films_are_linked_from_the_report(tmp_path) -> None:
    from vistiff.experiments._films import Films

    films = Films(tmp_path, enabled=True)
    task = vistiff.make("press", seed=0)
    with films.film(task, "hold", "holding the plate"):
        run_policy(task, task.expert(), seconds=0.6, stop_on_success=False)
    films.write(show_progress=False)
    assert len(_decode(tmp_path / "hold.mp4")) == 15 == films.metrics()["hold"]["frames"]
    assert "[holding the plate](hold.mp4)" in films.report()
    off = Films(tmp_path / "off", enabled=False)
    with off.film(task, "none", "not filmed"):
        task.step(100)
    assert off.write() == {} and off.report() == ""
