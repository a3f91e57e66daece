"""An experiment's videos: film chosen rollouts, encode them once the run is done, link them
from ``report.md``."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from vistiff.experiments import output
from vistiff.video.recorder import VideoInfo, VideoRecorder


class Films:
    """Videos of an experiment's key rollouts, written as ``out/<name>.mp4``.

    Parameters
    ----------
    out : Path
        The experiment's output folder.
    enabled : bool
        False (the default of every experiment): :meth:`film` does nothing, runs stay
        on the compiled loop and no video is written.
    """

    def __init__(self, out: Path, enabled: bool) -> None:
        self.out = Path(out)
        self.enabled = bool(enabled)
        self._pending: list[tuple[str, str, VideoRecorder]] = []
        self.written: dict[str, VideoInfo] = {}
        self._captions: dict[str, str] = {}

    @contextmanager
    def film(self, task, name: str, caption: str) -> Iterator[None]:
        """Film ``task`` for the duration of the ``with`` block as ``name``.mp4."""
        if not self.enabled:
            yield
            return
        rec = VideoRecorder(task)
        with rec:
            yield
        self._pending.append((name, caption, rec))

    def write(self, show_progress: bool = True) -> dict[str, VideoInfo]:
        """Render and encode every filmed rollout (a progress bar each)."""
        for name, caption, rec in self._pending:
            self.written[name] = rec.write(self.out / f"{name}.mp4", progress=show_progress,
                                           label=caption)
            self._captions[name] = caption
        self._pending.clear()
        return self.written

    def metrics(self) -> dict[str, dict]:
        """Per video: file, frames, fps, seconds, bytes, encode_s (for ``metrics.json``)."""
        return {n: {"file": i.path.name, "frames": i.frames, "fps": i.fps,
                    "seconds": i.seconds, "bytes": i.bytes, "encode_s": i.encode_s}
                for n, i in self.written.items()}

    def report(self) -> str:
        """Markdown lines linking the videos ('' when none was written)."""
        if not self.written:
            return ""
        lines = ["", "", "## Videos", ""]
        for name, info in self.written.items():
            lines.append(f"- [{self._captions[name]}]({info.path.name}) ({info.seconds:.1f} s, "
                         f"{info.frames} frames at {info.fps:.0f} fps)")
        return "\n".join(lines)

    def publish(self, metrics: dict, report: str, show_progress: bool = True) -> dict:
        """Encode the filmed rollouts, then write ``metrics.json`` (with ``videos`` when
        any was filmed) and ``report.md`` (``report``, then the video links).

        Returns
        -------
        dict
            ``metrics``, as written.
        """
        if self.write(show_progress):
            metrics["videos"] = self.metrics()
        output.write_metrics(self.out, metrics)
        output.write_report(self.out, report + self.report())
        return metrics
