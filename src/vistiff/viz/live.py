"""Stream a running loop to Rerun (``--rerun`` on ``teach``, ``play`` and ``eval``) at a
lower rate than the 1 kHz control loop: :data:`RATE` Hz of simulated time by default.

Attached to a task (:meth:`LiveRerun.attach`), it is a step hook called after every
physics step that logs every ``round(1 / (rate · timestep))``-th one; attached to a
primitive environment (:meth:`LiveRerun.attach_env`), it logs after every atomic step (the
environment's own rate) and the compiled physics loop stays compiled. Each log holds the
bodies' poses, the commanded and actual TCP, the stiffness ellipsoid of the full
commanded K, the wrench arrows and the plots of :mod:`vistiff.viz.episode`.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from vistiff._checks import finite_scalar
from vistiff.viz import geometry, maps, require_rerun

RATE = 30.0  # Hz of simulated time


class LiveRerun:
    """A live Rerun recording of ``task``.

    Parameters
    ----------
    task : vistiff.tasks.Task
        The task whose loop is logged; for a robot backend (:meth:`log_state`), a task
        whose first 7 joints are the Panda's (e.g. ``vistiff.make("empty")``) to draw it.
    target : str or Path
        ``"spawn"`` (open a viewer) or a ``.rrd`` file to write.
    rate : float
        Logging rate, Hz of simulated time (≤ the control rate).
    emg : LiveEMG, optional
        Also log the live sEMG activation and the stiffness it sets.
    """

    def __init__(self, task, target: str | Path, rate: float = RATE, emg=None) -> None:
        rr = require_rerun()
        self.rr, self.task, self.emg = rr, task, emg
        rate = finite_scalar("rate", rate, 0.0, 1.0 / task.timestep, low_open=True)
        self.every = max(1, round(1.0 / (rate * task.timestep)))
        self.rec = rr.RecordingStream("vistiff", recording_id=f"live:{task.name}")
        if str(target) == "spawn":
            self.rec.spawn()
        else:
            self.rec.save(str(target))
        geometry.log_geometry(self.rec, task.model)
        self.bodies = geometry.moving_bodies(task.model)
        self._kin = mujoco.MjData(task.model)  # for drawing a backend's arm from its joints
        self._poses: np.ndarray | None = None  # the bodies' poses at the last log
        self.logged, self._count, self._hooked, self._env = 0, 0, False, None

    def attach(self) -> LiveRerun:
        """Log from now on, every :attr:`every` physics steps (a step hook)."""
        if not self._hooked:
            self.task.add_step_hook(self)
            self._hooked = True
        return self

    def attach_env(self, env) -> LiveRerun:
        """Log after every atomic step of the primitive environment ``env``."""
        env.observers.append(self)
        self._env = env
        return self

    def __call__(self, task) -> None:
        self._count += 1
        if self._count % self.every == 0:
            self.log_now()

    # The primitive environment's observer interface.
    def on_reset(self, env) -> None:
        """A new episode: the ``episode`` timeline advances, ``sim_time`` starts again."""
        self._episode = getattr(self, "_episode", -1) + 1
        self.rec.set_time("episode", sequence=self._episode)

    def on_atomic_step(self, env, step) -> None:
        """Log the state after the atomic step."""
        self.log_now()

    def on_call(self, env, info) -> None:
        """One text event per primitive call."""
        self.rec.set_time("sim_time", duration=float(env.task.time))
        self.rec.log("events", self.rr.TextLog(
            f"{info['primitive']}({np.round(info['params'], 3).tolist()}), affordance "
            f"{info['affordance']:.2f}, success {bool(info['primitive_success'])}"))

    def log_now(self) -> None:
        """Log the task's current state at its simulated time."""
        task = self.task
        self.rec.set_time("sim_time", duration=float(task.time))
        self._poses = geometry.log_body_poses_now(self.rec, task.model, task.data, self.bodies,
                                                  self._poses)
        tcp, _ = task.robot.tcp_pose()
        self._log_robot(tcp, task.controller.target[0], task.controller.stiffness[:3, :3],
                        task.robot.wrench(), float(task.robot.gripper_width()))
        if task.controller.energy_tank:  # the passivity tank's level, where one is on
            self.rec.log("plots/energy_tank_J",
                         self.rr.Scalars(float(task.controller.tank_energy)))

    def log_state(self, state, cmd=None) -> None:
        """Log a backend's measured state (:class:`~vistiff.backends.RobotState`) and the
        Command sent at it: the arm drawn from its joint positions, every :attr:`every`
        calls. Any backend: the simulation, franky, panda-py."""
        self._count += 1
        if self._count % self.every:
            return
        model, data = self.task.model, self._kin
        data.qpos[:7] = state.q
        mujoco.mj_kinematics(model, data)
        self.rec.set_time("sim_time", duration=float(state.time))
        self._poses = geometry.log_body_poses_now(self.rec, model, data, self.bodies,
                                                  self._poses)
        target = state.position if cmd is None else cmd.position
        self._log_robot(state.position, target, state.stiffness[:3, :3], state.wrench, None)

    def _log_robot(self, tcp: np.ndarray, target: np.ndarray, k: np.ndarray,
                   wrench: np.ndarray, gripper: float | None) -> None:
        rr, rec = self.rr, self.rec
        half, quat = maps.ellipsoid(k)
        rec.log("world/tcp/actual", rr.Points3D([tcp], radii=0.006, colors=[(40, 120, 255)]))
        rec.log("world/tcp/commanded", rr.Points3D([target], radii=0.006,
                                                   colors=[(255, 140, 0)]))
        rec.log("world/stiffness", rr.Ellipsoids3D(centers=[tcp], half_sizes=[half],
                                                   quaternions=[quat],
                                                   colors=[(0, 200, 120, 90)]))
        rec.log("world/wrench/force", rr.Arrows3D(origins=[tcp],
                                                  vectors=[maps.FORCE_SCALE * wrench[:3]]))
        rec.log("world/wrench/torque", rr.Arrows3D(origins=[tcp],
                                                   vectors=[maps.TORQUE_SCALE * wrench[3:]]))
        # Series batched per entity: one log call each (a call costs about 0.1 ms).
        rec.log("plots/stiffness", rr.Scalars(np.diag(k)))
        rec.log("plots/force", rr.Scalars([*wrench[:3], float(np.linalg.norm(wrench[:3]))]))
        tracking = 1000 * float(np.linalg.norm(np.asarray(target) - tcp))
        rec.log("plots/tracking_gripper_mm",
                rr.Scalars([tracking, 1000 * (gripper if gripper is not None else np.nan)]))
        if self.emg is not None:
            rec.log("plots/emg/activation", rr.Scalars(float(self.emg.channel)))
        self.logged += 1

    def close(self) -> None:
        """Stop logging and finish the recording."""
        if self._hooked:
            self.task.remove_step_hook(self)
            self._hooked = False
        if self._env is not None and self in self._env.observers:
            self._env.observers.remove(self)
        self.rec.flush()
        self.rec.disconnect()

    def __enter__(self) -> LiveRerun:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
