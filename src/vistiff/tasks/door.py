"""``door``: press the latch lever down, then push the door open (robosuite Door, HRL paper)."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from vistiff._checks import finite_scalar
from vistiff._quat import down_yaw
from vistiff.tasks._util import option, stiffness
from vistiff.tasks.base import Task
from vistiff.tasks.expert import ScriptedExpert, Segment
from vistiff.tasks.registry import register
from vistiff.tasks.scene import ENV_CONAFFINITY, ENV_CONTYPE

PANEL_X = 0.62  # door plane (robot-side face at PANEL_X - 0.01)
WIDTH = 0.4
STANDOFF = 0.075  # lever pivot in front of the panel: room for the wrist above the hand
LEVER = 0.09
LATCH_ANGLE = 0.35  # handle rotation that frees the latch, rad
OPEN_ANGLE = 0.3


@register("door")
class Door(Task):
    """A door on a vertical hinge, latched until its lever handle is pressed down.

    The latch is an equality constraint holding the hinge at 0; it releases when
    the handle turns past 0.35 rad and re-engages only when the door is back in
    its frame with the handle up. The door opens away from the robot.

    Options
    -------
    friction : float, optional
        Hinge friction torque, Nm, in [0, 5]; default uniform in [0.2, 1.0].
    """

    description = "press a latch lever down, then push a hinged door open (robosuite Door)"
    tool = "gripper"
    horizon = 10.0
    object_bodies = ("door", "handle")
    stiffness_range = (0.0, 400.0)

    def __init__(self, friction: float | None = None, **kwargs) -> None:
        self._friction = None if friction is None else finite_scalar("friction", friction,
                                                                      0.0, 5.0)
        super().__init__(**kwargs)

    def build_scene(self, spec: mujoco.MjSpec) -> None:
        box, cap = mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CAPSULE
        col = {"contype": ENV_CONTYPE, "conaffinity": ENV_CONAFFINITY}
        hinge_y = 0.25
        frame = spec.worldbody.add_body(name="door_frame", pos=[PANEL_X, hinge_y, 0.0])
        frame.add_geom(name="door_post", type=box, size=[0.02, 0.02, 0.3], pos=[0.0, 0.03, 0.3],
                       rgba=[0.4, 0.3, 0.2, 1], **col)
        door = frame.add_body(name="door", pos=[0, 0, 0])
        door.add_joint(name="door_hinge", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1],
                       range=[0.0, 1.5], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                       damping=1.0, frictionloss=0.5, armature=0.05)
        # The panel tops out at 0.45 m: a taller one meets the wrist (link 6) on approach.
        door.add_geom(name="door_panel", type=box, size=[0.01, WIDTH / 2, 0.2],
                      pos=[0, -WIDTH / 2, 0.25], mass=2.0, rgba=[0.65, 0.5, 0.35, 1], **col)
        pivot = np.array([-0.01 - STANDOFF, -WIDTH + 0.06, 0.27])
        door.add_geom(name="handle_stem", type=cap, size=[0.008, 0, 0],
                      fromto=[-0.01, pivot[1], pivot[2], pivot[0], pivot[1], pivot[2]],
                      mass=0.05, rgba=[0.7, 0.7, 0.72, 1], **col)
        handle = door.add_body(name="handle", pos=pivot.tolist())
        handle.add_joint(name="handle_hinge", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[-1, 0, 0],
                         range=[0.0, 0.9], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                         stiffness=[1.0, 0, 0], damping=0.05, armature=0.002)
        handle.add_geom(name="handle_lever", type=cap, size=[0.011, 0, 0],
                        fromto=[0, 0, 0, 0, LEVER, 0], mass=0.1, rgba=[0.75, 0.75, 0.78, 1],
                        friction=[1.2, 0.01, 0.001], **col)
        spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name="latch", name1="door_hinge",
                          objtype=mujoco.mjtObj.mjOBJ_JOINT, data=[0.0] * 12)

    def randomize(self, rng: np.random.Generator) -> None:
        m = self.model
        fr = option("friction", self._friction, 0.0, 5.0, rng, (0.2, 1.0))
        m.dof_frictionloss[m.joint("door_hinge").dofadr[0]] = fr
        m.body_pos[m.body("door_frame").id, 1] = 0.25 + rng.uniform(-0.05, 0.05)
        self.friction = fr
        self.data.eq_active[m.equality("latch").id] = 1
        self._was_open = False
        self._seen_latched, self._seen_open = True, False  # the latch as tracking sees it

    def on_compiled(self) -> None:
        m = self.model
        # Ids, not names: a named view costs more than the rest of a reward evaluation.
        self._hinge_qadr = int(m.jnt_qposadr[m.joint("door_hinge").id])
        self._handle_qadr = int(m.jnt_qposadr[m.joint("handle_hinge").id])
        self._latch = m.equality("latch").id
        self._handle_body = m.body("handle").id

    def hinge_angle(self) -> float:
        """Door opening, rad."""
        return float(self.data.qpos[self._hinge_qadr])

    def handle_angle(self) -> float:
        """Lever rotation (positive = pressed down), rad."""
        return float(self.data.qpos[self._handle_qadr])

    @property
    def latched(self) -> bool:
        """Whether the latch holds the door shut."""
        return bool(self.data.eq_active[self._latch])

    def lever_point(self, along: float = 0.07) -> np.ndarray:
        """World position of the lever axis ``along`` m from its pivot (3,)."""
        d, body = self.data, self._handle_body
        return d.xpos[body] + d.xmat[body].reshape(3, 3) @ np.array([0.0, along, 0.0])

    def on_logic_tick(self) -> None:
        eq = self._latch
        if self.latched and self.handle_angle() > LATCH_ANGLE:
            self.data.eq_active[eq] = 0
        elif not self.latched:
            if self.hinge_angle() > 0.05:
                self._was_open = True
            elif self._was_open and self.hinge_angle() < 0.01 and self.handle_angle() < 0.1:
                self.data.qpos[self._hinge_qadr] = 0.0
                self.data.eq_active[eq] = 1
                self._was_open = False

    def success(self) -> bool:
        return self.hinge_angle() > OPEN_ANGLE

    def task_metrics(self) -> dict[str, float]:
        return {"hinge_angle": self.hinge_angle(), "handle_angle": self.handle_angle()}

    def object_state(self) -> np.ndarray:
        """Hinge angle, handle angle, latched flag, lever point (3)."""
        return np.array([self.hinge_angle(), self.handle_angle(), float(self.latched),
                         *self.lever_point()])

    tracked = {"door": "door", "handle": "handle"}

    def object_state_from(self, poses: dict) -> np.ndarray:
        """:meth:`object_state` from the tracked door panel and lever (their body frames):
        the hinge angle is the panel's turn about the frame's vertical axis, the handle's
        its lever's turn about the panel's −x, the lever point 7 cm along the lever, and
        the latch is inferred from those angles with the latch's own rule (released past
        :data:`LATCH_ANGLE`, re-engaged once the door is back and the handle up): call it
        once per logic tick, as the task's own latch updates."""
        door, handle = poses["door"], poses["handle"]
        hinge = 2.0 * np.arctan2(door.quaternion[3], door.quaternion[0])  # about world z
        rel = np.empty(4)
        mujoco.mju_negQuat(rel, door.quaternion)
        mujoco.mju_mulQuat(rel, rel, handle.quaternion)
        turn = 2.0 * np.arctan2(-rel[1], rel[0])  # about the panel's −x
        if self._seen_latched and turn > LATCH_ANGLE:
            self._seen_latched = False
        elif not self._seen_latched:
            if hinge > 0.05:
                self._seen_open = True
            elif self._seen_open and hinge < 0.01 and turn < 0.1:
                self._seen_latched, self._seen_open = True, False
        r = np.empty(9)
        mujoco.mju_quat2Mat(r, handle.quaternion)
        lever = handle.position + r.reshape(3, 3) @ np.array([0.0, 0.07, 0.0])
        return np.array([hinge, turn, float(self._seen_latched), *lever])

    def place_tracked(self, poses: dict, velocities: dict | None = None) -> None:
        """The hinge and handle at the tracked panel's and lever's angles, at rest, and the
        latch as :meth:`object_state_from` infers it (call it once per logic tick)."""
        hinge, turn, latched = self.object_state_from(poses)[:3]
        m, d = self.model, self.data
        d.qpos[self._hinge_qadr], d.qpos[self._handle_qadr] = hinge, turn
        for joint in ("door_hinge", "handle_hinge"):
            d.qvel[m.jnt_dofadr[m.joint(joint).id]] = 0.0
        d.eq_active[self._latch] = int(latched)

    def progress(self) -> float:
        """robosuite Door-like staged reward: 0.25 reach (1 − tanh(10 · distance to the lever
        end)) + 0.25 handle turned (share of the latch angle) + 0.5 hinge share; 1 on
        success."""
        if self.success():
            return 1.0
        # np.linalg.norm's and np.clip's formulas on one vector and one float, without
        # their wrappers (which cost more than the reward): same values.
        gap = self.data.site_xpos[self.robot.tcp_id] - self.lever_point()
        d = math.sqrt(gap.dot(gap))
        turned = min(self.handle_angle() / LATCH_ANGLE, 1.0) if self.latched else 1.0
        return float(0.25 * (1.0 - np.tanh(10.0 * d)) + 0.25 * turned
                     + 0.5 * min(max(self.hinge_angle() / OPEN_ANGLE, 0.0), 1.0))

    def expert(self, k_press: float = 600.0, k_follow: float = 150.0) -> ScriptedExpert:
        """Press the lever end down until the latch frees, then drag it forward by friction.

        Stiff along the push (x) and pressing (z); compliant sideways (``k_follow``)
        so the hand follows the door's arc instead of fighting the hinge.
        """

        def plan(task: Door) -> list[Segment]:
            end = task.lever_point()
            quat = down_yaw(0.0)  # the hand long side along the door, clear of the panel
            k_air = stiffness(1000.0, 80.0)
            press = end + [0.0, 0.0, -0.05]
            return [
                Segment(pos=end + [0, 0, 0.08], quat=quat, stiffness=k_air, duration=1.5,
                        gripper="close"),
                Segment(pos=end + [0, 0, 0.02], duration=0.8, gripper="close"),
                Segment(pos=press, stiffness=stiffness((1000.0, 1000.0, k_press), 80.0),
                        duration=1.0, gripper="close",
                        until=lambda t: not t.latched, timeout=2.0),
                Segment(pos=press + [0.16, -0.03, 0.0],
                        stiffness=stiffness((1000.0, k_follow, k_press), 80.0),
                        duration=2.5, gripper="close"),
                Segment(pos=press + [0.16, -0.03, 0.0], duration=0.5, gripper="close",
                        until=lambda t: t.success(), timeout=1.0),
            ]

        return ScriptedExpert(plan)
