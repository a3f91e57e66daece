"""Helpers for physical tests: apply disturbances at the TCP, settle, read deflections."""

from __future__ import annotations

import mujoco
import numpy as np

import vistiff
from vistiff.tasks import Task

#: Controller options for identification tests: no filtering, so the commanded
#: stiffness acts from the first tick.
UNFILTERED = {"stiffness_filter": 1.0, "target_filter": 1.0}


def make_empty(tool: str = "gripper", **controller: object) -> Task:
    """The empty task with ``tool`` and an unfiltered controller plus ``controller`` options."""
    return vistiff.make("empty", seed=0, tool=tool, controller={**UNFILTERED, **controller})


def apply_tcp_wrench(task: Task, force: np.ndarray, torque: np.ndarray | None = None) -> None:
    """Apply ``force`` (N) at the TCP point and ``torque`` (Nm) through ``xfrc_applied``.

    MuJoCo applies ``xfrc_applied`` at the body's centre of mass, so the force's
    moment about the TCP is cancelled with the matching torque.
    """
    m, d = task.model, task.data
    body = int(m.site_bodyid[task.robot.tcp_id])
    torque = np.zeros(3) if torque is None else np.asarray(torque, float)
    arm = d.site_xpos[task.robot.tcp_id] - d.xipos[body]
    d.xfrc_applied[body, :3] = force
    d.xfrc_applied[body, 3:] = torque + np.cross(arm, force)


def hold_with_wrench(task: Task, force: np.ndarray, torque: np.ndarray | None = None,
                     seconds: float = 3.0, average: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Push the TCP with a constant wrench; return the mean steady (Δpos (3,), Δrot (3,))."""
    steps = int(seconds / task.timestep)
    tail = int(average / task.timestep)
    target_pos, target_quat = task.controller.target
    dpos, drot = np.zeros(3), np.zeros(3)
    q_err = np.zeros(3)
    for i in range(steps):
        apply_tcp_wrench(task, force, torque)
        task.step()
        if i >= steps - tail:
            pos, quat = task.robot.tcp_pose()
            mujoco.mju_subQuat(q_err, quat, target_quat)  # in the target frame
            rot = np.empty(9)
            mujoco.mju_quat2Mat(rot, target_quat)
            dpos += pos - target_pos
            drot += rot.reshape(3, 3) @ q_err
    return dpos / tail, drot / tail
