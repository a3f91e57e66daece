"""Record a rollout at a fixed video rate, then render and encode it to MP4.

During the rollout the recorder, a step hook of the task, only copies the
simulation state (and what the overlay shows) every N-th physics step; rendering
and encoding happen afterwards, on a copy of the model, with a progress bar.
Runs without a recorder are untouched (no hook, the compiled loop).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from vistiff._checks import finite_scalar, positive_int
from vistiff.errors import InvalidArgumentError
from vistiff.video.encode import write_mp4
from vistiff.video.frames import FrameRenderer, Snapshot

_STATE = mujoco.mjtState.mjSTATE_INTEGRATION


@dataclass
class VideoInfo:
    """What :meth:`VideoRecorder.write` wrote: ``path``, ``frames``, ``fps``, ``seconds``
    of video, file ``bytes`` and ``encode_s`` (wall-clock s to render and encode)."""

    path: Path
    frames: int
    fps: float
    seconds: float
    bytes: int
    encode_s: float


class VideoRecorder:
    """Snapshot ``task`` at ``fps`` while attached (a step hook), then :meth:`write` an MP4.

    Parameters
    ----------
    task : vistiff.tasks.Task
        The task whose rollout is filmed.
    fps : float
        Video rate, frames/s; a frame every ``round(1 / (fps · timestep))`` physics steps
        (the effective rate is :attr:`fps`).
    width, height : int
        Frame size, pixels (even numbers).
    """

    def __init__(self, task, fps: float = 25.0, width: int = 480, height: int = 360) -> None:
        fps = finite_scalar("fps", fps, 0.0, 1.0 / task.timestep, low_open=True)
        for name, value in (("width", width), ("height", height)):
            if positive_int(name, value, minimum=16) % 2:
                raise InvalidArgumentError(f"{name} must be even (H.264 4:2:0), got {value}")
        self.task = task
        self.every = max(1, round(1.0 / (fps * task.timestep)))
        self.fps = 1.0 / (self.every * task.timestep)
        self.width, self.height = int(width), int(height)
        self.snapshots: list[Snapshot] = []
        self._count = 0
        self._attached = False

    def attach(self) -> VideoRecorder:
        """Start filming: a frame after every :attr:`every` physics steps from now on."""
        if not self._attached:
            self.task.add_step_hook(self)
            self._attached = True
        return self

    def detach(self) -> None:
        """Stop filming; the snapshots stay for :meth:`write`."""
        if self._attached:
            self.task.remove_step_hook(self)
            self._attached = False

    def __enter__(self) -> VideoRecorder:
        return self.attach()

    def __exit__(self, *exc: object) -> None:
        self.detach()

    def __call__(self, task) -> None:
        self._count += 1
        if self._count % self.every == 0:
            self._snap(task)

    def _snap(self, task) -> None:
        state = np.empty(mujoco.mj_stateSize(task.model, _STATE))
        mujoco.mj_getState(task.model, task.data, state, _STATE)
        self.snapshots.append(Snapshot(
            state=state, time=task.time, tcp=task.robot.tcp_pose()[0].copy(),
            stiffness=task.controller.stiffness.copy(), wrench=task.robot.wrench(),
            site_rgba=task.model.site_rgba.copy()))

    def write(self, path: str | Path, progress: bool = True, label: str | None = None,
              console=None) -> VideoInfo:
        """Render and encode the snapshots to ``path`` (MP4), with a progress bar.

        Raises
        ------
        InvalidArgumentError
            When nothing was recorded.
        RenderError
            When no offscreen GL platform or video encoder is available.
        """
        from rich.progress import Progress

        if not self.snapshots:
            raise InvalidArgumentError("no frames recorded: attach() the recorder before "
                                       "the rollout")
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        start = time.perf_counter()
        renderer = FrameRenderer(self.task.model, self.width, self.height,
                                 lookat=self.snapshots[0].tcp + np.array([0.0, 0.0, -0.15]))
        try:
            with Progress(disable=not progress, transient=True, console=console) as bar:
                job = bar.add_task(f"video: {label or path.name}", total=len(self.snapshots))
                frames = write_mp4(path, (renderer.render(s) for s in self.snapshots), self.fps,
                                   on_frame=lambda: bar.advance(job))
        finally:
            renderer.close()
        return VideoInfo(path=path, frames=frames, fps=self.fps, seconds=frames / self.fps,
                         bytes=path.stat().st_size, encode_s=time.perf_counter() - start)
