"""MuJoCo's passive viewer for `teach` and `view`: opening it, pacing it."""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager

import typer
from rich.markup import escape

from vistiff.cli._app import console


class _ViewerClosed(Exception):
    """The user closed the viewer while teaching; carries the simulated time, s."""


def _require_display(command: str) -> None:
    """Exit with a clear message when MuJoCo's viewer has no screen to open on."""
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        console.print("[red]no display available[/red] (DISPLAY/WAYLAND_DISPLAY unset): the "
                      "viewer needs a screen. Use a desktop session, X forwarding (ssh -X) "
                      f"or a virtual display (xvfb-run vistiff {command} ...).")
        raise typer.Exit(1)


#: Frames per second the viewer is redrawn at.
FPS = 60.0


@contextmanager
def _open_viewer(task, key_callback=None) -> Iterator:
    """MuJoCo's passive viewer on ``task``, its panels hidden (Tab shows them); exit 1 with
    the reason when no window opens. On leaving, close it and wait for its thread."""
    import threading

    import mujoco.viewer

    before = set(threading.enumerate())
    try:
        handle = mujoco.viewer.launch_passive(task.model, task.data, key_callback=key_callback,
                                              show_left_ui=False, show_right_ui=False)
    except Exception as exc:  # the GL context can fail even with DISPLAY set
        console.print(f"[red]could not open the viewer:[/red] {escape(str(exc))} (set "
                      "MUJOCO_GL=glfw; on a virtual display start Xvfb with +extension GLX)")
        raise typer.Exit(1) from exc
    try:
        yield handle
    finally:
        handle.close()
        # The viewer's (daemon) thread still draws a frame after close(): a process that
        # exits under it crashes in GLX (GLXBadDrawable, segfaults, hangs). Wait for it.
        for thread in set(threading.enumerate()) - before:
            thread.join(timeout=10.0)


def _paced(viewer, draw, started=None):
    """A per-physics-step callback: redraw and sync the viewer at :data:`FPS` and hold the
    simulation to real time (it never runs ahead of the wall clock)."""
    import time

    start: float | None = None
    last = 0.0

    def tick(task) -> None:
        nonlocal start, last
        if start is None and started is not None:
            started()
        if start is None or task.time < last:  # the first step, or a reset
            start = time.perf_counter() - task.time
        last = task.time
        if int(round(task.time / task.timestep)) % max(1, round(1 / (FPS * task.timestep))):
            return
        draw(task)
        viewer.sync()
        lag = task.time - (time.perf_counter() - start)
        if lag > 0:
            time.sleep(lag)

    return tick
