"""Disturbances applied through ``xfrc_applied`` (the controller never writes it)."""

from __future__ import annotations

import numpy as np

from vistiff._checks import finite_array
from vistiff.tasks.base import Task


def push_tcp(task: Task, force: np.ndarray, torque: np.ndarray | None = None) -> None:
    """Apply ``force`` (3,) N at the TCP point and ``torque`` (3,) Nm, world frame.

    MuJoCo applies ``xfrc_applied`` at the body's centre of mass, so the force's
    moment about the TCP is cancelled with the matching torque. The wrench
    stays until changed; re-apply it every step for an exact point of action
    while the arm moves, or call :func:`release` to remove it.
    """
    force = finite_array("force", force, ((3,),))
    torque = np.zeros(3) if torque is None else finite_array("torque", torque, ((3,),))
    d = task.data
    body = int(task.model.site_bodyid[task.robot.tcp_id])
    arm = d.site_xpos[task.robot.tcp_id] - d.xipos[body]
    d.xfrc_applied[body, :3] = force
    d.xfrc_applied[body, 3:] = torque + np.cross(arm, force)


def release(task: Task) -> None:
    """Remove every applied disturbance wrench."""
    task.data.xfrc_applied[:] = 0.0
