"""``cut``: cut through a soft object with a knife on a board (sEMG paper's cutting task).

Material model. Only the knife's edge cuts: a blade advances through a soft
solid when the force on its edge exceeds the fracture toughness G_c times the
length of edge in the material (Atkins 2009, *The Science and Engineering of
Cutting*, ch. 1: F = G_c·w for a sharp blade, plus friction and plastic work,
here a viscous term). Under a blunt indenter (a pad, the flat of the blade, a
finger) the same solid must be crushed over the whole contact area, which
needs far more force than the arm applies here, so it is treated as rigid.

The proxy: a square-section bar of side ``thickness`` lying on a solid board
(a chopping board: once through, the blade lands on it). The uncut bar is
rigid stock with a kerf as wide as :data:`KERF` along the cut plane; in the
kerf sits the cutting front, on a vertical slide joint whose friction loss is
the threshold G_c·thickness (the edge advances only when it presses harder)
and whose damping is the viscous resistance. The front collides with the
edge's collision bit only (:data:`vistiff.robot.panda.EDGE_CONAFFINITY`); the
stock with every other robot geom. When the front reaches the bottom the bar
is severed: the front stops colliding and the blade rests on the board.

By default the threshold is drawn in :data:`THRESHOLD` (N): the cutting force
the sEMG paper measured was 5-14 N (Xia et al. 2025, Fig. 7), threshold plus
the viscous part. A rigid :meth:`Cut.place_obstacle` box, parked out of the
scene until placed, is the unexpected collision of the paper's §4.
"""

from __future__ import annotations

import mujoco
import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff.frames import TOOL_DOWN
from vistiff.robot.panda import EDGE_CONAFFINITY, TOOL_ONLY_CONAFFINITY
from vistiff.tasks._util import option, stiffness
from vistiff.tasks.base import Task
from vistiff.tasks.expert import ScriptedExpert, Segment
from vistiff.tasks.registry import register
from vistiff.tasks.scene import ENV_CONAFFINITY, ENV_CONTYPE

BOARD_TOP = 0.02  # board surface, m (the table top is at 0; the board is 2 cm thick)
KERF = 0.01  # width of the kerf in the stock, m
STOCK_LENGTH = 0.05  # length of the bar on each side of the cut, m
MAX_THICKNESS = 0.06  # m
THRESHOLD = (4.0, 10.0)  # default range of the cutting threshold G_c·w, N
VISCOSITY = (100.0, 300.0)  # default range of the viscous resistance, N s/m
OBSTACLE_HALF = 0.02  # half-side of the obstacle box, m
PARKED = np.array([0.0, 2.0, -1.0])  # where the obstacle waits, out of the scene, m
_BOX = mujoco.mjtGeom.mjGEOM_BOX


def _resize_box(m: mujoco.MjModel, gid: int, half: np.ndarray) -> None:
    """Set a box geom's half-sizes (3,), m, with the bounds the collision broadphase reads."""
    m.geom_size[gid] = half
    m.geom_aabb[gid] = [0.0, 0.0, 0.0, *half]
    m.geom_rbound[gid] = float(np.linalg.norm(half))


@register("cut")
class Cut(Task):
    """A bar of soft material on a solid board; the knife's edge must cut through it.

    Options
    -------
    thickness : float, optional
        Side of the bar's square section, m, in [0.005, 0.06]; default uniform in
        [0.02, 0.04].
    toughness : float, optional
        Fracture toughness G_c, J/m² (N/m of edge), in [50, 5000]; default: the
        threshold force G_c·thickness uniform in :data:`THRESHOLD`. The edge advances
        above the threshold.
    viscosity : float, optional
        Viscous resistance of the material, N s/m, in [0, 5000]; default uniform in
        :data:`VISCOSITY`.
    """

    description = "cut through a bar of soft material with a knife's edge (sEMG paper)"
    tool = "knife"
    horizon = 10.0
    object_bodies = ("material",)
    stiffness_range = (300.0, 2500.0)  # the sEMG paper's kmin/kmax

    def __init__(self, thickness: float | None = None, toughness: float | None = None,
                 viscosity: float | None = None, **kwargs) -> None:
        self._opts = {
            "thickness": None if thickness is None
            else finite_scalar("thickness", thickness, 0.005, MAX_THICKNESS),
            "toughness": None if toughness is None
            else finite_scalar("toughness", toughness, 50.0, 5000.0),
            "viscosity": None if viscosity is None
            else finite_scalar("viscosity", viscosity, 0.0, 5000.0),
        }
        super().__init__(**kwargs)

    def build_scene(self, spec: mujoco.MjSpec) -> None:
        env = {"contype": ENV_CONTYPE, "conaffinity": ENV_CONAFFINITY}
        # The board and the bar follow the cut point (set per episode in randomize()).
        board = spec.worldbody.add_body(name="board", pos=[0.5, 0.0, 0.0])
        board.add_geom(name="board", type=_BOX, size=[0.15, 0.12, 0.01],
                       pos=[0, 0, BOARD_TOP - 0.01], rgba=[0.75, 0.6, 0.4, 1], **env)
        obstacle = spec.worldbody.add_body(name="obstacle", pos=PARKED)
        obstacle.add_geom(name="obstacle", type=_BOX, size=[OBSTACLE_HALF] * 3,
                          rgba=[0.8, 0.2, 0.2, 1], **env)
        for side in (-1, 1):
            # The stock is rigid for everything but the edge. Resized per episode, it and
            # the front are compiled at their largest: MuJoCo's collision tests keep the
            # compiled bounding volumes, which must contain the geom.
            stock = spec.worldbody.add_body(name=f"stock_{side:+d}")
            stock.add_geom(name=f"stock_{side:+d}", type=_BOX,
                           size=[MAX_THICKNESS / 2, STOCK_LENGTH / 2, MAX_THICKNESS / 2],
                           rgba=[0.25, 0.55, 0.2, 0.7], contype=0,
                           conaffinity=TOOL_ONLY_CONAFFINITY)
        front = spec.worldbody.add_body(name="material", pos=[0.5, 0.0, 0.05], gravcomp=1.0)
        front.add_joint(name="cut_depth", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1],
                        range=[-0.03, 0.0], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                        # MuJoCo's friction and limit constraints act through the joint's
                        # inertia and are soft: armature and a hard impedance make them
                        # firm (no creep under the threshold, tested).
                        armature=2.0, solref_friction=[0.002, 1.0],
                        solimp_friction=[0.9999, 0.9999, 0.001, 0.5, 2])
        front.add_geom(name="cut_front", type=_BOX,
                       size=[MAX_THICKNESS / 2, KERF / 2 - 0.0005, 0.002],
                       pos=[0, 0, -0.002], mass=0.01, rgba=[0.9, 0.95, 0.7, 0.9],
                       contype=0, conaffinity=EDGE_CONAFFINITY)

    def on_compiled(self) -> None:
        m = self.model
        self._stock = [m.geom(f"stock_{s:+d}").id for s in (-1, 1)]
        self._front = m.geom("cut_front").id
        self._jnt = m.joint("cut_depth").id
        self._obstacle = m.geom("obstacle").id

    def randomize(self, rng: np.random.Generator) -> None:
        o = self._opts
        self.thickness = option("thickness", o["thickness"], 0.005, MAX_THICKNESS, rng,
                                (0.02, 0.04))
        self.toughness = (float(rng.uniform(*THRESHOLD)) / self.thickness
                          if o["toughness"] is None else o["toughness"])
        self.viscosity = option("viscosity", o["viscosity"], 0.0, 5000.0, rng, VISCOSITY)
        self.threshold = self.toughness * self.thickness  # F = G_c·w (Atkins)
        x, y = rng.uniform([0.45, -0.05], [0.55, 0.05])
        m, h = self.model, self.thickness
        m.body_pos[m.body("board").id] = [x, y, 0.0]
        for gid, side in zip(self._stock, (-1, 1), strict=True):
            _resize_box(m, gid, np.array([h / 2, STOCK_LENGTH / 2, h / 2]))
            m.body_pos[m.geom_bodyid[gid]] = [x, y + side * (KERF / 2 + STOCK_LENGTH / 2),
                                              BOARD_TOP + h / 2]
        _resize_box(m, self._front, np.array([h / 2, KERF / 2 - 0.0005, 0.002]))
        m.geom_conaffinity[self._front] = EDGE_CONAFFINITY
        m.body_pos[m.body("material").id] = [x, y, BOARD_TOP + h]
        m.jnt_range[self._jnt] = [-h, 0.0]
        dof = m.jnt_dofadr[self._jnt]
        m.dof_frictionloss[dof] = self.threshold
        m.dof_damping[dof] = self.viscosity
        self.data.qpos[m.jnt_qposadr[self._jnt]] = 0.0
        self.cut_xy = np.array([x, y])
        self.severed_at = float("nan")
        self.place_obstacle(None)

    def place_obstacle(self, center: np.ndarray | None) -> None:
        """Put the rigid obstacle box (side 2·:data:`OBSTACLE_HALF`) with its centre at
        ``center`` (3,), m, world frame; None parks it out of the scene (every reset does)."""
        pos = PARKED if center is None else finite_array("center", center, ((3,),))
        self.model.body_pos[self.model.geom_bodyid[self._obstacle]] = pos

    def obstacle_force(self) -> float:
        """Magnitude of the net contact force on the obstacle, N (what a force sensor under
        it would read; only the robot reaches it, static geoms are never tested against
        each other)."""
        m, d, f, net = self.model, self.data, np.zeros(6), np.zeros(3)
        for i in range(d.ncon):
            c = d.contact[i]
            if self._obstacle in (c.geom1, c.geom2):
                mujoco.mj_contactForce(m, d, i, f)
                # The contact force acts on geom2; rows of the frame are the contact axes.
                sign = 1.0 if c.geom2 == self._obstacle else -1.0
                net += sign * c.frame.reshape(3, 3).T @ f[:3]
        return float(np.linalg.norm(net))

    def on_logic_tick(self) -> None:
        # Through the bottom the bar is in two pieces: nothing is left under the edge.
        if np.isnan(self.severed_at) and self.success():
            self.severed_at = self.time
            self.model.geom_conaffinity[self._front] = 0

    @property
    def depth(self) -> float:
        """How far the edge has cut, m (0 … thickness)."""
        return float(-self.data.joint("cut_depth").qpos[0])

    def success(self) -> bool:
        return self.depth >= self.thickness - 5e-4

    def task_metrics(self) -> dict[str, float]:
        return {"cut_depth": self.depth, "thickness": self.thickness,
                "toughness": self.toughness, "threshold": self.threshold,
                "cut_fraction": self.depth / self.thickness}

    def object_state(self) -> np.ndarray:
        """Cut position (2), object top height (1), cut depth (1)."""
        return np.array([*self.cut_xy, BOARD_TOP + self.thickness, self.depth])

    def progress(self) -> float:
        return float(np.clip(self.depth / self.thickness, 0.0, 1.0))

    def expert(self, k_press: float = 2000.0) -> ScriptedExpert:
        """Approach stiff, then press the edge towards a point 1.5 cm under the board's
        surface with K_z (it ends pressed onto the board).

        The force K_z·Δz must exceed the material's threshold for the edge to
        advance: high stiffness cuts, low stiffness stalls on the surface.
        """

        def plan(task: Cut) -> list[Segment]:
            x, y = task.cut_xy
            top = BOARD_TOP + task.thickness
            return [
                Segment(pos=[x, y, top + 0.06], quat=TOOL_DOWN, stiffness=stiffness(1000.0),
                        duration=1.5),
                Segment(pos=[x, y, top + 0.003], duration=1.0),
                Segment(pos=[x, y, BOARD_TOP - 0.015],
                        stiffness=stiffness((1000.0, 1000.0, k_press)), duration=2.0,
                        until=lambda t: t.success(), timeout=20.0),
            ]

        return ScriptedExpert(plan)
