"""A policy trained in vistiff, acting on a robot: its task kept where the robot and a
tracker say the world is.

The primitives and the environment read their task's state: the TCP, the fingers, the
objects. On a robot, :class:`Mirror` keeps that state current without stepping its
physics. After every logic tick (10 ms) it takes:

- the arm's joints and velocities from the robot's measured state;
- the fingers from its gripper;
- the objects from tracked poses (:func:`~vistiff.signals.poses.fresh_poses`), with
  velocities from :class:`~vistiff.signals.poses.PoseFilter`, the filter used in
  simulation too.

Then it runs ``mj_forward``. Its F/T reading and joint torques are the robot's measured
ones (``RobotState.wrench`` and ``tau``), never the mirror's own contacts.

:class:`MirrorDrive` is the :class:`~vistiff.rl.primitives.Drive` that sends the
primitives' Commands through the :class:`~vistiff.backends.SafetyLayer` to the robot
and syncs the mirror. A pose that is missing or older than ``max_pose_age`` puts the
robot on the safety layer's compliant hold (logged with the reason) until poses are
fresh again. After ``hold_timeout`` of that, :class:`~vistiff.errors.StalePoseError`
ends the episode. The policy never takes a step on a stale pose.
"""

from __future__ import annotations

import logging

import mujoco
import numpy as np

from vistiff._checks import finite_scalar, stiffness_matrix
from vistiff.backends.base import Backend, RobotState
from vistiff.backends.safety import SafetyLayer
from vistiff.command import Command
from vistiff.errors import StalePoseError, UnsupportedCommandError
from vistiff.signals.poses import ObjectSource, PoseFilter, fresh_poses

logger = logging.getLogger(__name__)

#: Poses older than this (s) hold the robot (a 100 Hz tracker misses 10 frames).
MAX_POSE_AGE = 0.1
#: Holding on stale poses longer than this (s) ends the episode.
HOLD_TIMEOUT = 2.0


class Mirror:
    """A :class:`~vistiff.tasks.Task` whose state follows a robot and an object tracker.

    Parameters
    ----------
    task : Task
        The policy's task (its objects named in ``task.tracked``).
    source : ObjectSource
        Where the objects' poses come from.
    max_pose_age : float
        s; an older (or missing) pose raises :class:`StalePoseError` in :meth:`sync`.
    filter_tau : float
        Time constant of the velocity filter, s.
    """

    def __init__(self, task, source: ObjectSource, max_pose_age: float = MAX_POSE_AGE,
                 filter_tau: float = 0.05) -> None:
        if not task.tracked:
            raise UnsupportedCommandError(
                f"{task.name}: no tracked objects (Task.tracked), so a policy for it cannot "
                "take its objects from a tracker (lift, push and door can)")
        self.task, self.source = task, source
        self.names = tuple(task.tracked)
        self.max_pose_age = finite_scalar("max_pose_age", max_pose_age, 0.0, low_open=True)
        self.filters = {n: PoseFilter(filter_tau) for n in self.names}
        self._wrench = np.zeros(6)
        self._tau = np.zeros(7)
        robot = task.robot
        self._ft_pos = task.data.site_xpos[robot.ft_site_id]  # a view: always current
        # The mirror's own contacts are not the robot's: it reports what the robot measures.
        robot.wrench = lambda: self._wrench.copy()
        robot.joint_torques = lambda: self._tau.copy()

    def reset(self) -> None:
        """Forget the velocity filters' history (a new episode)."""
        for f in self.filters.values():
            f.reset()

    def sync(self, state: RobotState, gripper_width: float | None) -> None:
        """Take the robot's ``state``, its finger opening (m) and fresh object poses.

        Raises
        ------
        StalePoseError
            A tracked object's pose is missing or older than ``max_pose_age``; the
            mirror is left as it was.
        """
        poses = fresh_poses(self.source, self.names, self.max_pose_age)
        velocities = {n: self.filters[n].update(p.position, p.stamp) for n, p in poses.items()}
        task, robot = self.task, self.task.robot
        task.data.qpos[robot.qpos_slice] = state.q
        task.data.qvel[robot.dof_slice] = state.dq
        if gripper_width is not None and robot.has_gripper:
            robot.place_fingers(gripper_width)
        task.place_tracked(poses, velocities)
        mujoco.mj_forward(task.model, task.data)
        self._wrench[:3] = state.wrench[:3]
        # RobotState's torque is about the TCP, the mirror's F/T reading about the sensor.
        self._wrench[3:] = state.wrench[3:] + np.cross(state.position - self._ft_pos,
                                                       state.wrench[:3])
        self._tau[:] = 0.0 if state.tau is None else state.tau


class MirrorDrive:
    """A :class:`~vistiff.rl.primitives.Drive` to a robot through ``layer``, syncing
    ``mirror`` after every ``n`` control periods the primitives ask for.

    ``holds`` lists the reason of every hold on stale poses (the episode went on after
    each, except the last if it raised).
    """

    def __init__(self, backend: Backend, layer: SafetyLayer, mirror: Mirror,
                 hold_timeout: float = HOLD_TIMEOUT) -> None:
        self._backend, self._layer, self.mirror = backend, layer, mirror
        self.hold_timeout = finite_scalar("hold_timeout", hold_timeout, 0.0)
        self._gripper = mirror.task.robot.has_gripper
        self._goal: Command | None = None
        self._pending = False
        self.holds: list[str] = []

    def reset(self) -> None:
        """Restart the layer's limits from the robot's state and sync the mirror to it."""
        self._goal, self._pending = None, False
        self._layer.start()
        self.mirror.reset()
        self._sync()

    def command(self, cmd: Command) -> None:
        """Make ``cmd`` the goal from the next control period on."""
        self._goal, self._pending = cmd, True

    def step(self, n: int) -> None:
        """``n`` control periods on the robot, each through the layer; then sync."""
        backend = self._backend
        for _ in range(n):
            now = backend.now()
            if self._pending:
                assert self._goal is not None, "command() sets the goal it marks pending"
                self._layer.send(self._goal, now)
                self._pending = False
            else:
                self._layer.tick(now)
            backend.advance()
        self._sync()

    def _sync(self) -> None:
        """Sync the mirror; on stale poses hold until fresh ones come, or raise."""
        backend = self._backend
        width = backend.gripper_width() if self._gripper else None
        try:
            self.mirror.sync(backend.state(), width)
            return
        except StalePoseError as exc:
            reason = str(exc)
        self.holds.append(reason)
        logger.warning("object poses stale, holding: %s", reason)
        self._layer.hold()
        t0 = backend.now()
        while True:
            backend.advance()
            try:
                self.mirror.sync(backend.state(), width)
            except StalePoseError as exc:
                if backend.now() - t0 >= self.hold_timeout:
                    raise StalePoseError(
                        f"held {self.hold_timeout:g} s on stale object poses ({exc}); the "
                        "episode ends with the robot holding", exc.name, exc.age) from None
                continue
            logger.info("object poses fresh again after %.3f s of hold",
                        backend.now() - t0)
            self._pending = self._goal is not None  # resume towards the last goal
            return

    @property
    def target(self) -> np.ndarray:
        """The position (3,) m the primitive asked for (the measured TCP before any)."""
        if self._goal is None:
            return self.mirror.task.robot.tcp_pose()[0]
        return self._goal.position

    @property
    def stiffness(self) -> np.ndarray:
        """The stiffness (6, 6) the primitive asked for (the robot's present before any)."""
        current = self._backend.state().stiffness
        if self._goal is None or self._goal.stiffness is None:
            return current
        return stiffness_matrix("stiffness", self._goal.stiffness, current)


def copy_objects(task, model: mujoco.MjModel, data: mujoco.MjData) -> None:
    """Copy ``task``'s scene (every body and joint that is not the robot's: body poses,
    joint positions, friction and damping; the mocap markers; the equality switches; by
    name) into another ``model`` and its ``data``, at rest, and run ``mj_forward``: a
    scene reset on a plant (a vistiff task used as the robot, or franky-sim's scene), the
    robot left where it is.

    ``task`` is typically a scratch copy just reset with an episode's seed.
    """
    src_m, src_d = task.model, task.data
    # Randomisation may move bodies and change joint friction in the model (door's frame).
    for b in range(1, src_m.nbody):
        if not task.robot.owns_body(b):
            dst = model.body(src_m.body(b).name).id
            model.body_pos[dst], model.body_quat[dst] = src_m.body_pos[b], src_m.body_quat[b]
    sizes = {int(mujoco.mjtJoint.mjJNT_FREE): (7, 6), int(mujoco.mjtJoint.mjJNT_BALL): (4, 3)}
    for j in range(src_m.njnt):
        if task.robot.owns_body(int(src_m.jnt_bodyid[j])):
            continue
        src, dst = src_m.joint(j), model.joint(src_m.joint(j).name)
        nq, nv = sizes.get(int(src.type[0]), (1, 1))
        q, v = int(dst.qposadr[0]), int(dst.dofadr[0])
        data.qpos[q:q + nq] = src_d.qpos[src.qposadr[0]:src.qposadr[0] + nq]
        data.qvel[v:v + nv] = 0.0
        sv = int(src.dofadr[0])
        model.dof_frictionloss[v:v + nv] = src_m.dof_frictionloss[sv:sv + nv]
        model.dof_damping[v:v + nv] = src_m.dof_damping[sv:sv + nv]
    for b in range(src_m.nbody):
        mocap = int(src_m.body_mocapid[b])
        if mocap >= 0:
            dst = int(model.body(src_m.body(b).name).mocapid[0])
            data.mocap_pos[dst] = src_d.mocap_pos[mocap]
            data.mocap_quat[dst] = src_d.mocap_quat[mocap]
    for e in range(src_m.neq):
        name = src_m.eq(e).name
        if name:
            data.eq_active[model.eq(name).id] = src_d.eq_active[e]
    mujoco.mj_forward(model, data)
