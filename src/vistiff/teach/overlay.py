"""On-screen help of ``vistiff view`` and ``vistiff teach``: the keys and the live state.

Each ``*_overlay`` function returns the two text columns (labels, values) of one MuJoCo
viewer overlay; :class:`LiveOverlay` puts them on screen.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from vistiff.tasks.base import Task
from vistiff.teach.devices import KeyboardDevice

#: Keys of MuJoCo's own viewer that stay useful.
VIEWER_KEYS = (("mouse L / R drag", "rotate / move the view"), ("Tab / Shift+Tab", "panels"),
               ("Ctrl+Q", "close"))


def _state_rows(task: Task) -> list[tuple[str, str]]:
    k = np.diag(task.controller.stiffness)
    force = float(np.linalg.norm(task.robot.wrench()[:3]))
    return [("time", f"{task.time:6.2f} s"),
            ("stiffness", f"{k[0]:.0f} {k[1]:.0f} {k[2]:.0f} N/m, "
                          f"{k[3]:.0f} {k[4]:.0f} {k[5]:.0f} Nm/rad"),
            ("contact force", f"{force:5.1f} N")]


def _columns(rows: list[tuple[str, str]]) -> tuple[str, str]:
    return "\n".join(r[0] for r in rows), "\n".join(r[1] for r in rows)


def view_overlay(task: Task, acting: str) -> tuple[str, str]:
    """``vistiff view``: who acts (``acting``, e.g. "scripted expert acting"), time,
    commanded stiffness, contact force, viewer keys."""
    rows = [(f"vistiff view {task.name}", acting)]
    return _columns(rows + _state_rows(task) + list(VIEWER_KEYS))


def teach_overlay(task: Task, device: object, elapsed: float,
                  seconds: float) -> tuple[str, str]:
    """``vistiff teach``: the device's keys, recording progress, stiffness and force.

    ``device`` is any :class:`~vistiff.teach.Device`; a :class:`KeyboardDevice` adds its
    keys and its stiffness channel (V); a device with live sEMG
    (:class:`~vistiff.teach.emg_live.EMGStiffnessDevice`) adds the activation, the
    commanded stiffness and the stream's health.
    """
    name = getattr(device, "name", "device")
    rows = [(f"vistiff teach {task.name} ({name})",
             f"recording {elapsed:5.1f} / {seconds:g} s")]
    emg = getattr(device, "emg", None)
    inner = getattr(device, "device", device)
    if isinstance(inner, KeyboardDevice):
        rows += [r for r in KeyboardDevice.HELP if emg is None or "stiffness" not in r[1]]
        if emg is None:
            rows.append(("stiffness channel", f"{inner.channel:.2f} V"))
    if emg is not None:
        rows.append(("sEMG", emg.status_line()))
    return _columns(rows + _state_rows(task) + list(VIEWER_KEYS[:1]))


class LiveOverlay:
    """Keeps a MuJoCo passive viewer's text overlay up to date, at most every ``period`` s.

    ``handle.set_texts`` first waits until the viewer has taken the previous texts, i.e.
    drawn a frame: a third of a second on a software renderer (Mesa llvmpipe under Xvfb),
    which would stall a simulation that called it at every frame. Called rarely, the
    previous texts are long taken and it returns at once. (Calling it from a helper thread
    instead crashed the viewer as it closed: the call then waits on a freed viewer.)

    Parameters
    ----------
    viewer : mujoco.viewer.Handle
        The passive viewer.
    period : float
        Shortest wall-clock time between two updates, s.
    clock : callable
        The wall clock, s (a parameter for tests).
    """

    def __init__(self, viewer: object, period: float = 0.5,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.viewer, self.period, self.clock = viewer, float(period), clock
        self._shown: tuple[str, str] | None = None
        self._last = -np.inf

    def show(self, columns: tuple[str, str]) -> None:
        """Display ``columns`` (labels, values) unless the last update is too recent."""
        now = self.clock()
        if columns == self._shown or now - self._last < self.period:
            return
        if not self.viewer.is_running():  # the user closed it: nothing to draw on
            return
        import mujoco

        self.viewer.set_texts((mujoco.mjtFontScale.mjFONTSCALE_150,
                               mujoco.mjtGridPos.mjGRID_TOPLEFT, *columns))
        self._shown, self._last = columns, now
