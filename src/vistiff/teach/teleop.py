"""The teleoperation loop: device → Command at the control rate → controller → task.

The robot force F_r = K(K_FF·x_d − x_a) (paper eq. 17) is fed back to the
device after every tick; a :class:`~vistiff.data.DemoRecorder` can log every
sample.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from vistiff._checks import finite_scalar, positive_int
from vistiff._quat import from_rotvec, mul
from vistiff.command import Command
from vistiff.data import DemoRecorder
from vistiff.tasks.base import Task
from vistiff.teach.devices import Device
from vistiff.teach.stiffness_interface import StiffnessInterface


class TeleopLoop:
    """Teleoperate ``task`` with ``device`` and its stiffness channel.

    Parameters
    ----------
    task : Task
        The scene (reset it first).
    device : Device
        Hardware device or :class:`~vistiff.teach.VirtualTutor`.
    interface : StiffnessInterface
        Maps the device's channel to the (6,) stiffness.
    k_ff : float
        K_FF, scale from device motion to robot motion.
    recorder : DemoRecorder, optional
        Log every ``record_every``-th tick.
    record_every : int
        Recording decimation (1 = every control tick).
    """

    def __init__(self, task: Task, device: Device, interface: StiffnessInterface | None = None,
                 k_ff: float = 1.0, recorder: DemoRecorder | None = None,
                 record_every: int = 1) -> None:
        self.task, self.device = task, device
        self.interface = interface or StiffnessInterface()
        self.k_ff = finite_scalar("k_ff", k_ff, 0.0, np.inf, low_open=True)
        self.recorder = recorder
        self.record_every = positive_int("record_every", record_every)

    def run(self, seconds: float, on_tick: Callable[[Task], None] | None = None,
            until: Callable[[float], bool] | None = None) -> None:
        """Teleoperate for ``seconds`` s of simulated time, one Command per physics step.

        ``until(t)``, if given, is asked after every tick with the teaching time ``t``
        (s); True ends the demonstration there, as complete.
        """
        seconds = finite_scalar("seconds", seconds, 0.0)
        task, dev = self.task, self.device
        dt = task.timestep
        pos, quat = task.robot.tcp_pose()
        dev.reset(pos)
        target, orient = pos.copy(), quat.copy()
        gripper = None
        rec = self.recorder
        observe = getattr(dev, "observe", None)  # a device that also watches the robot
        if rec is not None:  # a device with side streams (live sEMG) declares and writes them
            streams, attrs = dev.record_spec() if hasattr(dev, "record_spec") else ({}, {})
            streams = {"sim": {"time": (), "qpos": (task.model.nq,)}, **streams}
            rec.start(task.name, task.seed, dev.name, 1.0 / dt, 1.0 / (dt * self.record_every),
                      streams=streams, attrs=attrs)
            if hasattr(dev, "record_to"):
                dev.record_to(rec)
        t0 = task.time
        n = int(round(seconds / dt))
        ok = False
        try:
            for i in range(n):
                t = task.time - t0
                reading = dev.read(t, dt)
                target = target + self.k_ff * reading.delta_pos
                if np.any(reading.delta_rot):
                    orient = mul(from_rotvec(self.k_ff * reading.delta_rot), orient)
                if reading.gripper is not None:
                    gripper = reading.gripper
                k = self.interface(reading.channel)
                task.controller.command(Command(position=target, orientation=orient,
                                                stiffness=k, gripper=gripper))
                task.step(1)
                actual = task.data.site_xpos[task.robot.tcp_id]
                dev.feedback(k[:3] * (target - actual))  # eq. 17 (K_FF folded into target)
                if observe is not None:
                    observe(actual, target, task.robot.tcp_pose()[1], orient)
                if on_tick is not None:
                    on_tick(task)
                if rec is not None and i % self.record_every == 0:
                    tcp_pos, tcp_quat = task.robot.tcp_pose()
                    rec.append(time=task.time - t0, cmd_pos=target, cmd_quat=orient,
                               cmd_stiffness=k, tcp_pos=tcp_pos, tcp_quat=tcp_quat,
                               tcp_twist=task.robot.tcp_twist(), wrench=task.robot.wrench(),
                               gripper=task.robot.gripper_width())
                    # The whole state, so that a viewer can redraw the scene (vistiff.viz).
                    rec.append_stream("sim", time=[task.time - t0], qpos=task.data.qpos[None])
                if until is not None and until(task.time - t0):
                    break
            ok = True
        finally:
            if rec is not None:  # an interrupted demonstration stays marked incomplete
                end = {"outcome_success": int(bool(task.success()))}
                if hasattr(dev, "record_end"):
                    end |= dev.record_end()
                rec.stop(complete=ok, attrs=end)
