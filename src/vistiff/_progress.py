"""Progress for long runs: rich's live bar in a terminal, plain lines when the output is
piped (a log file or CI shows nothing of a live bar until the end)."""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

from rich.console import Console
from rich.progress import Progress


class PlainProgress:
    """The part of :class:`rich.progress.Progress` the experiments use (``add_task``,
    ``update``, ``advance``), writing one line when a task's description changes and
    each time it passes another tenth of its total."""

    def __init__(self, stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stdout
        self._tasks: dict[int, dict[str, Any]] = {}
        self._start = time.monotonic()

    def __enter__(self) -> PlainProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        return None

    def add_task(self, description: str, total: float | None = None, **_: Any) -> int:
        """A new task; its id."""
        task_id = len(self._tasks)
        self._tasks[task_id] = {"description": description, "total": total,
                                "completed": 0.0, "tenth": 0}
        self._line(task_id)
        return task_id

    def update(self, task_id: int, description: str | None = None,
               advance: float | None = None, **_: Any) -> None:
        """Change a task's description and/or advance it."""
        task = self._tasks[task_id]
        if description is not None and description != task["description"]:
            task["description"] = description
            self._line(task_id)
        if advance:
            self.advance(task_id, advance)

    def advance(self, task_id: int, advance: float = 1.0) -> None:
        """Advance a task by ``advance`` steps."""
        task = self._tasks[task_id]
        task["completed"] += advance
        if task["total"]:
            tenth = int(10 * task["completed"] / task["total"])
            if tenth > task["tenth"]:
                task["tenth"] = tenth
                self._line(task_id)

    def _line(self, task_id: int) -> None:
        t = self._tasks[task_id]
        done = (f" {t['completed']:.0f}/{t['total']:.0f}" if t["total"] else "")
        print(f"{t['description']}{done} ({time.monotonic() - self._start:.0f} s)",
              file=self.stream, flush=True)


def progress(show: bool = True) -> Progress | PlainProgress:
    """A live bar in a terminal, :class:`PlainProgress` when stdout is piped, and a
    disabled bar when ``show`` is False."""
    if not show:
        return Progress(disable=True)
    if Console().is_terminal:
        return Progress(transient=True)
    return PlainProgress()
