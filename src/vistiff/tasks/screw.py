"""``screw``: drive a self-tapping screw with a cross head (teleoperation paper §3.2)."""

from __future__ import annotations

import mujoco
import numpy as np

from vistiff._checks import finite_scalar
from vistiff._quat import about, mul
from vistiff.command import Command
from vistiff.tasks._util import down_yaw, option
from vistiff.tasks.base import Task
from vistiff.tasks.registry import register
from vistiff.tasks.scene import ENV_CONAFFINITY, ENV_CONTYPE

HEAD_R = 0.011  # half width of the (square) head, m
SLOT_W = 0.0044  # cross-slot width, m (the 2.8 mm blade has 0.8 mm play per side)
SLOT_DEPTH = 0.006  # depth of the slot below the head's top, m
CHAMFER = 0.0025  # width of the 45° chamfers along the slot edges, m
CHAMFER_ANGLE = np.deg2rad(45.0)
MATERIAL_TOP = 0.05


@register("screw")
class Screw(Task):
    """A self-tapping screw with a cross head; the screwdriver must seat in it and drive it.

    The head is four blocks around a cross slot with 45° chamfers along its
    edges; turning transmits torque through the slot walls. The thread is an equality coupling
    depth = pitch/(2π)·turn that bites only while the tool presses the head
    with at least :attr:`bite_force` (5 N); without it the screw spins in
    place. The material resists with a friction torque growing with depth
    (τ = τ₀ + c·depth).

    Options
    -------
    pitch : float, optional
        Thread pitch, m, in [0.0005, 0.005]; default uniform in [0.0015, 0.0025].
    target_depth : float, optional
        Depth to reach, m, in [0.001, 0.015]; default 0.003.
    head_yaw : float, optional
        Orientation of the slot relative to the tool at home, rad, in [−π/4, π/4];
        default uniform in that range.
    """

    description = "seat a cross-tip screwdriver and drive a self-tapping screw (teleop §3.2)"
    tool = "screwdriver"
    horizon = 30.0
    object_bodies = ("screw",)
    stiffness_range = (0.0, 2000.0)
    torque0, torque_per_m = 0.03, 20.0  # material friction torque τ₀ (Nm) and its growth (Nm/m)
    bite_force = 5.0  # axial force the thread needs to bite, N

    def __init__(self, pitch: float | None = None, target_depth: float | None = None,
                 head_yaw: float | None = None, **kwargs) -> None:
        self._pitch = None if pitch is None else finite_scalar("pitch", pitch, 0.0005, 0.005)
        self.target_depth = (0.003 if target_depth is None
                             else finite_scalar("target_depth", target_depth, 0.001, 0.015))
        self._yaw = (None if head_yaw is None
                     else finite_scalar("head_yaw", head_yaw, -np.pi / 4, np.pi / 4))
        super().__init__(**kwargs)

    def build_scene(self, spec: mujoco.MjSpec) -> None:
        box = mujoco.mjtGeom.mjGEOM_BOX
        col = {"contype": ENV_CONTYPE, "conaffinity": ENV_CONAFFINITY,
               "friction": [0.1, 0.005, 0.0001], "rgba": [0.72, 0.72, 0.75, 1.0]}
        spec.worldbody.add_geom(name="material", type=box, size=[0.08, 0.08, MATERIAL_TOP / 2],
                                pos=[0.5, 0.0, MATERIAL_TOP / 2], rgba=[0.6, 0.45, 0.3, 1],
                                contype=ENV_CONTYPE, conaffinity=ENV_CONAFFINITY)
        top = MATERIAL_TOP + 0.02 + 0.012  # head top, 2 cm of shank above the material
        screw = spec.worldbody.add_body(name="screw", pos=[0.5, 0.0, top])
        screw.add_joint(name="screw_depth", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, -1],
                        range=[0.0, 0.018], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                        armature=0.5, solref_friction=[0.002, 1.0],
                        solimp_friction=[0.9999, 0.9999, 0.001, 0.5, 2])
        screw.add_joint(name="screw_turn", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, -1],
                        armature=2e-4, damping=0.005, solref_friction=[0.002, 1.0],
                        solimp_friction=[0.9999, 0.9999, 0.001, 0.5, 2])
        # Four quadrant blocks, set back from the slot by the chamfer width ...
        inner = SLOT_W / 2 + CHAMFER
        half = (HEAD_R - inner) / 2
        for sx in (1, -1):
            for sy in (1, -1):
                screw.add_geom(name=f"head_block_{sx}{sy}", type=box,
                               size=[half, half, SLOT_DEPTH / 2],
                               pos=[sx * (inner + half), sy * (inner + half), -SLOT_DEPTH / 2],
                               mass=0.002, **col)
        screw.add_geom(name="head_core", type=box, size=[HEAD_R, HEAD_R, 0.003],
                       pos=[0, 0, -SLOT_DEPTH - 0.003], mass=0.004, **col)
        screw.add_geom(name="shank", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                       size=[0.003, 0.02, 0], pos=[0, 0, -SLOT_DEPTH - 0.026], mass=0.003,
                       rgba=[0.6, 0.6, 0.6, 1], contype=0, conaffinity=0)
        # ... and along each of the 8 slot edges a 45° ramp down into the slot with a wall
        # below it, built for the +x arm's +y edge and turned/mirrored to the others.
        hz, a = 0.0008, CHAMFER_ANGLE
        drop = CHAMFER * np.tan(a)
        # Ramps start past the corner squares next to the cross's centre: there two ramps
        # would overlap and the higher one would block the other arm's slot.
        length = (HEAD_R - inner) / 2
        radial = inner + length
        for sx in (1, -1):
            for sy in (1, -1):
                corner = SLOT_W / 2 + CHAMFER / 2
                screw.add_geom(name=f"corner_{sx}{sy}", type=box,
                               size=[CHAMFER / 2, CHAMFER / 2, (SLOT_DEPTH - drop) / 2],
                               pos=[sx * corner, sy * corner, -(SLOT_DEPTH + drop) / 2],
                               mass=0.0005, **col)
        for k in range(4):
            c, s = np.cos(k * np.pi / 2), np.sin(k * np.pi / 2)
            turn = about("z", k * np.pi / 2)
            for side in (1, -1):
                tag = f"{k}{'p' if side > 0 else 'm'}"
                ramp = np.array([radial, side * (SLOT_W / 2 + CHAMFER / 2 + hz * np.sin(a)),
                                 -drop / 2 - hz * np.cos(a)])
                wall = np.array([radial, side * (SLOT_W / 2 + CHAMFER / 2),
                                 -(SLOT_DEPTH + drop) / 2])
                for name, local, quat, size in (
                    (f"ramp_{tag}", ramp, mul(turn, about("x", side * a)),
                     [length, CHAMFER / (2 * np.cos(a)), hz]),
                    (f"wall_{tag}", wall, turn, [length, CHAMFER / 2, (SLOT_DEPTH - drop) / 2]),
                ):
                    pos = [c * local[0] - s * local[1], s * local[0] + c * local[1], local[2]]
                    screw.add_geom(name=name, type=box, size=size, pos=pos, quat=quat,
                                   mass=0.0005, **col)
        spec.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name="thread", name1="screw_depth",
                          name2="screw_turn", objtype=mujoco.mjtObj.mjOBJ_JOINT,
                          data=[0.0] * 12, solref=[0.002, 1.0],
                          solimp=[0.9999, 0.9999, 0.001, 0.5, 2.0])
        self._head_top0 = top

    def on_compiled(self) -> None:
        m = self.model
        self._eq = m.equality("thread").id
        self._turn_dof = int(m.jnt_dofadr[m.joint("screw_turn").id])
        self._slide_dof = int(m.jnt_dofadr[m.joint("screw_depth").id])
        self._depth_q = self.data.qpos[m.jnt_qposadr[m.joint("screw_depth").id]:][:1]
        self._turn_q = self.data.qpos[m.jnt_qposadr[m.joint("screw_turn").id]:][:1]

    def randomize(self, rng: np.random.Generator) -> None:
        m = self.model
        self.pitch = option("pitch", self._pitch, 0.0005, 0.005, rng, (0.0015, 0.0025))
        self.head_yaw = option("head_yaw", self._yaw, -np.pi / 4, np.pi / 4, rng,
                               (-np.pi / 4, np.pi / 4))
        x, y = rng.uniform([0.46, -0.05], [0.54, 0.05])
        body = m.body("screw").id
        m.body_pos[body] = [x, y, self._head_top0]
        m.body_quat[body] = about("z", self.head_yaw)
        eq = m.equality("thread").id
        m.eq_data[eq, :5] = [0.0, self.pitch / (2 * np.pi), 0.0, 0.0, 0.0]
        self.data.eq_active[eq] = False
        self.on_logic_tick()

    @property
    def depth(self) -> float:
        """How far the screw has been driven in, m."""
        return float(self._depth_q[0])

    @property
    def turned(self) -> float:
        """Screw rotation (clockwise from above), rad."""
        return float(self._turn_q[0])

    def head_top(self) -> np.ndarray:
        """Centre of the head's top face (3,), m."""
        return self.data.body("screw").xpos.copy()

    def slot_yaw(self) -> float:
        """Current orientation of the cross slot about z, rad."""
        return float(self.head_yaw - self.turned)

    def axial_force(self) -> float:
        """Downward force of the tool on the screw head, N (the head pushes the tool up)."""
        return float(self.robot.wrench()[2])

    def on_logic_tick(self) -> None:
        m, eq = self.model, self._eq
        m.dof_frictionloss[self._turn_dof] = self.torque0 + self.torque_per_m * self.depth
        # A self-tapping thread bites only while pressed: below the bite force the screw
        # spins in place, above it turning drives it in (depth = pitch/2π · turn).
        biting = self.axial_force() >= self.bite_force
        if biting and not self.data.eq_active[eq]:
            # Re-anchor the thread at the current depth and angle.
            m.eq_data[eq, 0] = self.depth - self.pitch / (2 * np.pi) * self.turned
        self.data.eq_active[eq] = biting
        # Not biting, the screw sits fast in its hole: it neither sinks nor is pushed in.
        m.dof_frictionloss[self._slide_dof] = 0.0 if biting else 1000.0

    def seated(self) -> bool:
        """Tool tip down in the slot (below the chamfers), near the head's centre."""
        # (Chamfer depth plus 0.5 mm: the blade is between the slot walls.)
        tip, _ = self.robot.tcp_pose()
        top = self.head_top()
        return bool(np.linalg.norm((tip - top)[:2]) < 0.004
                    and tip[2] < top[2] - CHAMFER * np.tan(CHAMFER_ANGLE) - 0.0005)

    def success(self) -> bool:
        return self.depth >= self.target_depth

    def task_metrics(self) -> dict[str, float]:
        return {"screw_depth": self.depth, "screw_turn": self.turned, "pitch": self.pitch}

    def object_state(self) -> np.ndarray:
        """Head top (3), slot yaw, depth."""
        return np.array([*self.head_top(), self.slot_yaw(), self.depth])

    def progress(self) -> float:
        return float(np.clip(self.depth / self.target_depth, 0.0, 1.0))

    def expert(self, k_engage: float = 0.0, k_turn: float = 50.0, k_axial: float = 500.0,
               misalign: float = 0.0) -> ScrewExpert:
        """The paper's strategy: rotational stiffness low to engage, high to turn.

        The target sits :attr:`ScrewExpert.offset` below the slot floor, so the
        axial stiffness ``k_axial`` sets the pressing force (12 N at the paper's
        500 N/m). ``misalign`` (rad) offsets the first approach from the slot.
        """
        return ScrewExpert(k_engage=k_engage, k_turn=k_turn, k_axial=k_axial,
                           misalign=misalign)


def _nearest_arm(slot_yaw: float, near: float) -> float:
    """The slot arm direction (slot_yaw + k·π/2) closest to ``near``, rad."""
    k = np.round((near - slot_yaw) / (np.pi / 2))
    return float(slot_yaw + k * np.pi / 2)


class ScrewExpert:
    """Ratcheting screwdriver: seat (compliant about z), turn 85° (stiff), lift, return, repeat.

    Phases: approach → descend → seat → turn → lift → return → descend → …

    Parameters
    ----------
    k_engage : float
        Rotational stiffness about the tool axis while seating, Nm/rad.
    k_turn : float
        Rotational stiffness about the tool axis while turning, Nm/rad.
    k_axial : float
        Axial stiffness (N/m); the target lies :attr:`offset` below the slot floor,
        so the tool presses the head with k_axial·offset.
    misalign : float
        Offset of the first approach from the slot, rad.
    """

    offset = 0.024  # target below the slot floor, m: 12 N at the paper's 500 N/m
    stroke = np.deg2rad(85.0)

    def __init__(self, k_engage: float = 0.0, k_turn: float = 50.0, k_axial: float = 500.0,
                 misalign: float = 0.0) -> None:
        self.k_engage, self.k_turn, self.k_z = k_engage, k_turn, k_axial
        self.misalign = misalign
        self._episode: tuple[int, int] | None = None
        self.phase = "approach"

    def _stiffness(self, k_rz: float) -> np.ndarray:
        return np.array([2000.0, 2000.0, self.k_z, 200.0, 200.0, k_rz])

    @staticmethod
    def tool_yaw(task: Screw) -> float:
        """The tool's orientation about the vertical, rad."""
        x_axis = task.data.site_xmat[task.robot.tcp_id].reshape(3, 3)[:, 0]
        return float(np.arctan2(x_axis[1], x_axis[0]))

    def _begin(self, task: Screw, now: float) -> None:
        """A new episode: approach from wherever the arm holds, lined up with the slot."""
        self._episode = (id(task), task.episode)
        self.phase, self._t0 = "approach", now
        self._start = task.controller.target[0]
        self._yaw = _nearest_arm(task.slot_yaw(), 0.0) + self.misalign
        self._from = self._yaw

    def _go(self, phase: str, now: float) -> None:
        self.phase, self._t0 = phase, now

    def __call__(self, task: Screw) -> Command:
        now = task.time
        if self._episode != (id(task), task.episode):
            self._begin(task, now)
        top = task.head_top()
        above = top + [0.0, 0.0, 0.02]
        clear = top + [0.0, 0.0, 0.004]  # blades out of the slot
        pressing = top + [0.0, 0.0, -SLOT_DEPTH - self.offset]
        elapsed = now - self._t0
        pos, yaw, k_rz = above, self._yaw, self.k_turn
        if self.phase == "approach":
            s = min(elapsed / 1.5, 1.0)
            pos = self._start + s * (above - self._start)
            if s >= 1.0:
                self._start = above
                self._go("descend", now)
        elif self.phase == "descend":  # down to just above the head, slowly from high up
            s = min(elapsed / (0.6 if self._start[2] > clear[2] + 1e-6 else 0.25), 1.0)
            pos = self._start + s * (top + [0.0, 0.0, 0.002] - self._start)
            if s >= 1.0:
                self._go("seat", now)
        elif self.phase == "seat":
            # Compliant about z while the tip finds its way into the slot.
            pos, k_rz = pressing, self.k_engage
            if task.seated() and elapsed > 0.15:
                self._yaw = self.tool_yaw(task)
                self._go("turn", now)
            elif elapsed > 3.0:  # not seated: lift and line up again
                self._yaw += self.stroke  # the lift phase turns by −stroke from here
                self._go("lift", now)
        else:
            pos, yaw = self._after_seat(task, now, elapsed, above, clear, pressing)
        return Command(position=pos, orientation=down_yaw(yaw), stiffness=self._stiffness(k_rz))

    def _after_seat(self, task: Screw, now: float, elapsed: float, above: np.ndarray,
                    clear: np.ndarray, pressing: np.ndarray) -> tuple[np.ndarray, float]:
        """Target position (3,) m and yaw (rad) of the turn, lift, return and done phases."""
        if self.phase == "turn":
            s = min(elapsed / 0.7, 1.0)
            pos, yaw = pressing, self._yaw - self.stroke * s  # clockwise from above tightens
            if s >= 1.0 or task.success():
                self._go("lift", now)
        elif self.phase == "lift":
            pos, yaw = clear, self._yaw - self.stroke
            if elapsed > 0.3:
                self._from = self.tool_yaw(task)
                self._go("done" if task.success() else "return", now)
        elif self.phase == "return":
            s = min(elapsed / 0.4, 1.0)
            goal = _nearest_arm(task.slot_yaw(), 0.0)
            pos, yaw = clear, self._from + s * (goal - self._from)
            if s >= 1.0:
                self._yaw, self._start = goal, clear
                self._go("descend", now)
        else:  # done: back off
            pos, yaw = above + [0.0, 0.0, 0.03], self._yaw
        return pos, yaw
