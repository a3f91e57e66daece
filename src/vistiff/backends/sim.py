"""The MuJoCo core as a :class:`~vistiff.backends.Backend`."""

from __future__ import annotations

from typing import Any

import numpy as np

from vistiff.backends.base import Backend, Capabilities, RobotState
from vistiff.command import Command
from vistiff.errors import InvalidArgumentError
from vistiff.tasks import Task, make, names
from vistiff.tasks.mismatch import PlantMismatch


class SimBackend(Backend):
    """A vistiff :class:`~vistiff.tasks.Task` driven through the Backend interface.

    :meth:`send` hands the Command to ``task.controller.command``; nothing moves until
    :meth:`advance` steps the physics: one control period is one physics step
    (``task.timestep``, 1 ms by default, so the controller runs at 1 kHz like the real
    Panda's). :meth:`connect` and :meth:`close` change nothing in the simulation: the
    task stays inspectable after ``close``.

    Parameters
    ----------
    task : str or Task
        A task name for :func:`vistiff.make` (default ``"empty"``: the robot on a
        table) or a Task instance, used as it is (not reset).
    seed : int, optional
        Seed for :func:`vistiff.make` (only with a task name).
    plant : PlantMismatch, optional
        Run a perturbed plant under the nominal-model controller (only with a task
        name; see :mod:`vistiff.tasks.mismatch`): the reported wrench then carries
        the F/T noise and bias. None (default): plant = model.
    **options
        Task options for :func:`vistiff.make` (only with a task name), e.g.
        ``controller={...}`` or ``timestep``.
    """

    name = "sim"

    def __init__(self, task: str | Task = "empty", seed: int | None = None,
                 plant: PlantMismatch | None = None, **options: Any) -> None:
        super().__init__()
        if plant is not None:
            options["plant"] = plant
        if isinstance(task, Task):
            if seed is not None or options:
                raise InvalidArgumentError(
                    "seed and task options apply to a task name, not to a Task instance; "
                    f"got seed={seed!r}, options={sorted(options)}")
            self._task = task
        elif isinstance(task, str):
            self._task = make(task, seed=seed, **options)
        else:
            raise InvalidArgumentError(
                f"task must be a task name ({', '.join(names())}) or a "
                f"vistiff.tasks.Task, got {type(task).__name__}")
        robot = self._task.robot
        self._capabilities = Capabilities(
            max_stiffness=self._task.controller.max_stiffness, full_stiffness=True,
            wrench_feedforward=True, gripper=robot.has_gripper)
        self._ft_pos = self._task.data.site_xpos[robot.ft_site_id]  # a view: always current

    @property
    def task(self) -> Task:
        """The simulated task (model, data, robot, controller)."""
        return self._task

    @property
    def control_period(self) -> float:
        """One physics step, s."""
        return self._task.timestep

    @property
    def capabilities(self) -> Capabilities:
        """Everything a Command carries; stiffness up to the controller's ``max_stiffness``."""
        return self._capabilities

    def _open(self) -> None:
        """Nothing to open: the simulation exists from construction on."""

    def _shut(self) -> None:
        """Nothing to release; the task stays for inspection."""

    def _read_state(self) -> RobotState:
        robot = self._task.robot
        pos, quat = robot.tcp_pose()
        wrench = robot.wrench()
        # Robot.wrench() takes the torque about the F/T sensor; RobotState wants it about
        # the TCP, like libfranka: τ_tcp = τ_ft + (p_ft − p_tcp) × f.
        wrench[3:] += np.cross(self._ft_pos - pos, wrench[:3])
        return RobotState(q=robot.joint_positions(), dq=robot.joint_velocities(),
                          position=pos, orientation=quat, twist=robot.tcp_twist(),
                          wrench=wrench, stiffness=self._task.controller.stiffness,
                          time=self._task.time, tau=robot.joint_torques())

    def _read_time(self) -> float:
        return self._task.time

    def _read_gripper_width(self) -> float:
        robot = self._task.robot
        if not robot.has_gripper:
            return super()._read_gripper_width()
        return robot.gripper_width()

    def _apply(self, cmd: Command) -> None:
        self._task.controller.command(cmd)

    def _wait(self, ticks: int) -> None:
        self._task.step(ticks)
