"""``screw``: drive a self-tapping screw with a cross head (teleoperation paper §3.2)."""

from __future__ import annotations

import mujoco
import numpy as np

from vistiff._checks import finite_scalar
from vistiff._quat import about, down_yaw, mul
from vistiff.command import Command
from vistiff.errors import InvalidArgumentError
from vistiff.tasks.base import Task
from vistiff.tasks.registry import register
from vistiff.tasks.scene import ENV_CONAFFINITY, ENV_CONTYPE

HEAD_R = 0.011  # half width of the (square) head, m
SLOT_W = 0.0044  # cross-slot width, m (the 2.8 mm blade has 0.8 mm play per side)
SLOT_DEPTH = 0.006  # depth of the slot below the head's top, m
CHAMFER = 0.0025  # width of the 45° chamfers along the slot edges, m
CHAMFER_ANGLE = np.deg2rad(45.0)
MATERIAL_TOP = 0.05
START_FORCE, FULL_FORCE = 2.0, 10.0  # axial force from which the thread cuts / fully, N
JAM_ANGLE = np.deg2rad(6.0)  # tool-to-screw-axis angle from which the thread jams, rad
TORQUE_START, TORQUE_ENGAGED = 0.3, 1.5  # driving torque at depth 0 / when engaged, Nm
ENGAGED_LENGTH = 0.01  # depth at which the whole thread is engaged, m
BINDING = 2.0  # extra driving torque at the jam angle, × the driving torque


def thread_lead(force: float, tilt: float, pitch: float, start_force: float = START_FORCE,
                full_force: float = FULL_FORCE, jam_angle: float = JAM_ANGLE) -> float:
    """Axial advance of the screw per radian of turn, dz/dθ = (pitch/2π)·η, m/rad.

    Parameters
    ----------
    force : float
        Axial force of the tool on the head, N (negative: pulling, no advance).
    tilt : float
        Angle between the tool axis and the screw axis, rad (≥ 0).
    pitch : float
        Thread pitch, m (> 0).
    start_force, full_force : float
        Axial force from which the thread cuts and at which it is fully formed, N.
    jam_angle : float
        Tilt from which the thread jams and makes no progress, rad (> 0).

    Returns
    -------
    float
        (pitch/2π)·clip((F − F_start)/(F_full − F_start), 0, 1)·max(1 − φ/φ_jam, 0).
    """
    finite_scalar("force", force)
    finite_scalar("tilt", tilt, 0.0)
    finite_scalar("pitch", pitch, 0.0, np.inf, low_open=True)
    if not 0.0 <= start_force < full_force or not np.isfinite(full_force):
        raise InvalidArgumentError(f"start_force and full_force must be finite with 0 ≤ "
                                   f"start_force < full_force, got {start_force}, {full_force}")
    finite_scalar("jam_angle", jam_angle, 0.0, np.pi / 2, low_open=True)
    return _lead(force, tilt, pitch, start_force, full_force, jam_angle)


def _lead(force: float, tilt: float, pitch: float, start_force: float, full_force: float,
          jam_angle: float) -> float:
    """:func:`thread_lead` on checked arguments (the screw's logic tick calls it)."""
    by_force = min(max((force - start_force) / (full_force - start_force), 0.0), 1.0)
    return pitch / (2 * np.pi) * by_force * max(1.0 - tilt / jam_angle, 0.0)


def drive_torque(depth: float, tilt: float, torque_start: float = TORQUE_START,
                 torque_engaged: float = TORQUE_ENGAGED, engaged_length: float = ENGAGED_LENGTH,
                 jam_angle: float = JAM_ANGLE, binding: float = BINDING) -> float:
    """The material's friction torque against turning the screw, Nm.

    τ = (τ_start + (τ_engaged − τ_start)·min(depth/L, 1))·(1 + binding·min(φ/φ_jam, 1)):
    more engaged thread cuts more material; a tilted thread binds.

    Parameters
    ----------
    depth : float
        How far the screw is in, m (≥ 0).
    tilt : float
        Angle between the tool axis and the screw axis, rad (≥ 0).
    torque_start, torque_engaged : float
        Driving torque at depth 0 and once ``engaged_length`` of thread is in, Nm.
    engaged_length : float
        L, m (> 0).
    jam_angle, binding : float
        φ_jam (rad) and the extra torque at and beyond it (× the driving torque).
    """
    depth = finite_scalar("depth", depth, 0.0)
    tilt = finite_scalar("tilt", tilt, 0.0)
    t0 = finite_scalar("torque_start", torque_start, 0.0)
    t1 = finite_scalar("torque_engaged", torque_engaged, 0.0)
    length = finite_scalar("engaged_length", engaged_length, 0.0, np.inf, low_open=True)
    jam = finite_scalar("jam_angle", jam_angle, 0.0, np.pi / 2, low_open=True)
    bind = finite_scalar("binding", binding, 0.0)
    return _torque(depth, tilt, t0, t1, length, jam, bind)


def _torque(depth: float, tilt: float, t0: float, t1: float, length: float, jam: float,
            bind: float) -> float:
    """:func:`drive_torque` on checked arguments (the screw's logic tick calls it)."""
    return (t0 + (t1 - t0) * min(depth / length, 1.0)) * (1.0 + bind * min(tilt / jam, 1.0))


@register("screw")
class Screw(Task):
    """A self-tapping screw with a cross head; the screwdriver must seat in it and drive it.

    The head is four blocks around a cross slot with 45° chamfers along its
    edges; turning transmits torque through the slot walls, and torque
    transmitted through the chamfers pushes the tool up out of the slot
    (cam-out), as the ramps of a real cross recess do.

    The thread (:func:`thread_lead`, :func:`drive_torque`) is a joint equality
    between the screw's turn θ and its depth z that is re-linearised at every
    logic tick (100 Hz), so that dz/dθ = (pitch/2π)·η(F, φ):

    * η rises linearly with the axial force F of the tool on the head from 0 at
      :attr:`start_force` (below it the tip does not cut: the screw spins in its
      hole) to 1 at :attr:`full_force` (a fully formed thread advances one pitch
      per turn); a self-tapping screw needs an end load to form its thread;
    * η falls linearly with the angle φ between the tool axis and the screw axis
      and is 0 from :attr:`jam_angle` on: a tilted thread binds on its flank and
      forms no new thread (jamming);
    * the material resists turning with a friction torque (the driving torque)
      growing from :attr:`torque_start` at depth 0 to :attr:`torque_engaged` at
      :attr:`engaged_length`, multiplied by 1 + :attr:`binding`·min(φ/φ_jam, 1).

    Driving torques of small self-tapping screws (≈ 3 mm, into wood, plastics
    or thin sheet) are of order 0.3-1.5 Nm; ISO 2702 requires a minimum
    torsional (breaking) strength of a few Nm for tapping screws of these sizes,
    which the driving torque must stay well below. These are order-of-magnitude
    figures, not a datasheet value for one screw; the force and angle constants
    are chosen here (a hand presses a small screwdriver with about 10 N; a cross
    recess tolerates a few degrees of wobble) and are not measured. :attr:`lead`
    holds the current dz/dθ, m/rad.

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
    torque_start, torque_engaged, engaged_length = TORQUE_START, TORQUE_ENGAGED, ENGAGED_LENGTH
    start_force, full_force, jam_angle, binding = START_FORCE, FULL_FORCE, JAM_ANGLE, BINDING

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
        m.dof_frictionloss[self._slide_dof] = 0.0  # the thread alone holds the depth
        self._turn_q = self.data.qpos[m.jnt_qposadr[m.joint("screw_turn").id]:][:1]

    def randomize(self, rng: np.random.Generator) -> None:
        m = self.model
        # Every draw is taken whether or not its option is given: an option changes only
        # its own quantity, the rest of the seed's scene stays as it is.
        pitch, yaw, x, y = rng.uniform([0.0015, -np.pi / 4, 0.46, -0.05],
                                       [0.0025, np.pi / 4, 0.54, 0.05])
        self.pitch = pitch if self._pitch is None else self._pitch
        self.head_yaw = yaw if self._yaw is None else self._yaw
        body = m.body("screw").id
        m.body_pos[body] = [x, y, self._head_top0]
        m.body_quat[body] = about("z", self.head_yaw)
        m.eq_data[self._eq, :5] = 0.0  # the thread holds the screw where it is
        self.data.eq_active[self._eq] = True
        self.lead = 0.0
        # Check the thread's constants once here; the logic tick uses the bare formulas.
        self._law = self._torque_law()
        thread_lead(0.0, 0.0, self.pitch, self.start_force, self.full_force, self.jam_angle)
        m.dof_frictionloss[self._turn_dof] = _torque(0.0, 0.0, *self._law)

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

    def tilt(self) -> float:
        """Angle between the tool axis and the screw axis, rad (0 when coaxial)."""
        tool = self.data.site_xmat[self.robot.tcp_id].reshape(3, 3)[:, 2]
        axis = self.data.xmat[self.model.body("screw").id].reshape(3, 3)[:, 2]
        return float(np.arccos(np.clip(abs(tool @ axis), 0.0, 1.0)))

    def _torque_law(self) -> tuple[float, ...]:
        """The driving-torque constants, checked once per episode (they are class
        attributes a subclass or a test may change)."""
        return tuple(finite_scalar(name, getattr(self, name), 0.0, hi, low_open=open_)
                     for name, hi, open_ in (("torque_start", np.inf, False),
                                             ("torque_engaged", np.inf, False),
                                             ("engaged_length", np.inf, True),
                                             ("jam_angle", np.pi / 2, True),
                                             ("binding", np.inf, False)))

    def on_logic_tick(self) -> None:
        m, eq = self.model, self._eq
        tilt = self.tilt()
        # (The joint limit at depth 0 is soft: the depth may read a few µm below it.)
        m.dof_frictionloss[self._turn_dof] = _torque(max(self.depth, 0.0), tilt, *self._law)
        lead = _lead(self.axial_force(), tilt, self.pitch, self.start_force, self.full_force,
                     self.jam_angle)
        # depth = c0 + lead·turn, re-linearised about the current turn so that the
        # thread's target depth stays continuous (no creep from re-anchoring at the
        # measured depth, which the soft constraint lets sag).
        m.eq_data[eq, 0] += (self.lead - lead) * self.turned
        m.eq_data[eq, 1] = self.lead = lead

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


def nearest_arm(slot_yaw: float, near: float) -> float:
    """The slot arm direction (slot_yaw + k·π/2, rad) closest to ``near`` (rad)."""
    k = np.round((near - slot_yaw) / (np.pi / 2))
    return float(slot_yaw + k * np.pi / 2)


class ScrewExpert:
    """Ratcheting screwdriver: seat (compliant about z), turn 115° (stiff), lift, return, repeat.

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
    stroke = np.deg2rad(115.0)  # a quarter plus the blade's play and the wrist's lag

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
        self._yaw = nearest_arm(task.slot_yaw(), 0.0) + self.misalign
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
            goal = nearest_arm(task.slot_yaw(), 0.0)
            pos, yaw = clear, self._from + s * (goal - self._from)
            if s >= 1.0:
                self._yaw, self._start = goal, clear
                self._go("descend", now)
        else:  # done: back off
            pos, yaw = above + [0.0, 0.0, 0.03], self._yaw
        return pos, yaw
