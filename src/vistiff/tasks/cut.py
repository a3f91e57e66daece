"""``cut``: cut through a soft cylinder with a knife (sEMG paper's cutting task)."""

from __future__ import annotations

import mujoco
import numpy as np

from vistiff._checks import finite_scalar
from vistiff.frames import TOOL_DOWN
from vistiff.robot.panda import TOOL_ONLY_CONAFFINITY
from vistiff.tasks._util import option, stiffness
from vistiff.tasks.base import Task
from vistiff.tasks.expert import ScriptedExpert, Segment
from vistiff.tasks.registry import register
from vistiff.tasks.scene import ENV_CONAFFINITY, ENV_CONTYPE

BOARD_TOP = 0.02


@register("cut")
class Cut(Task):
    """A cucumber-like cylinder on a board; the blade must pass through its thickness.

    The material is a joint-based proxy: a cutting front under the blade on a
    vertical slide joint whose friction loss is the material's threshold force
    (the blade advances only when it presses harder) and whose damping is its
    viscous resistance. The front collides with the tool only.

    Options
    -------
    thickness : float, optional
        Object thickness in m, in [0.005, 0.08]; default uniform in [0.025, 0.035].
    threshold : float, optional
        Force the blade needs to advance, N, in [1, 100]; default uniform in [15, 25].
    viscosity : float, optional
        Viscous resistance of the material, N s/m, in [0, 5000]; default uniform in [200, 400].
    """

    description = "cut through a cucumber-like object with a knife (sEMG paper)"
    tool = "knife"
    horizon = 10.0
    object_bodies = ("material",)
    stiffness_range = (300.0, 2500.0)  # the sEMG paper's kmin/kmax

    def __init__(self, thickness: float | None = None, threshold: float | None = None,
                 viscosity: float | None = None, **kwargs) -> None:
        self._opts = {
            "thickness": None if thickness is None
            else finite_scalar("thickness", thickness, 0.005, 0.08),
            "threshold": None if threshold is None
            else finite_scalar("threshold", threshold, 1.0, 100.0),
            "viscosity": None if viscosity is None
            else finite_scalar("viscosity", viscosity, 0.0, 5000.0),
        }
        super().__init__(**kwargs)

    def build_scene(self, spec: mujoco.MjSpec) -> None:
        board = spec.worldbody.add_body(name="board", pos=[0.5, 0.0, 0.0])
        board.add_geom(name="board", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.15, 0.12, 0.01],
                       pos=[0, 0, BOARD_TOP - 0.01], rgba=[0.75, 0.6, 0.4, 1],
                       contype=ENV_CONTYPE, conaffinity=ENV_CONAFFINITY)
        # Sizes are set per episode in randomize(); the cucumber is for the eye only.
        veg = spec.worldbody.add_body(name="cucumber", mocap=True, pos=[0.5, 0.0, 0.05])
        veg.add_geom(name="cucumber", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                     size=[0.015, 0.08, 0], quat=[np.cos(np.pi / 4), np.sin(np.pi / 4), 0, 0],
                     rgba=[0.25, 0.55, 0.2, 0.6], contype=0, conaffinity=0)
        front = spec.worldbody.add_body(name="material", pos=[0.5, 0.0, 0.05], gravcomp=1.0)
        front.add_joint(name="cut_depth", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1],
                        range=[-0.03, 0.0], limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                        # MuJoCo's friction and limit constraints act through the joint's
                        # inertia and are soft: armature and a hard impedance make them
                        # firm (no creep under the threshold, tested).
                        armature=2.0, solref_friction=[0.002, 1.0],
                        solimp_friction=[0.9999, 0.9999, 0.001, 0.5, 2])
        front.add_geom(name="cut_front", type=mujoco.mjtGeom.mjGEOM_BOX,
                       size=[0.04, 0.015, 0.002], pos=[0, 0, -0.002], mass=0.01,
                       rgba=[0.9, 0.95, 0.7, 0.8], contype=0, conaffinity=TOOL_ONLY_CONAFFINITY)

    def randomize(self, rng: np.random.Generator) -> None:
        o = self._opts
        self.thickness = option("thickness", o["thickness"], 0.005, 0.08, rng, (0.025, 0.035))
        self.threshold = option("threshold", o["threshold"], 1.0, 100.0, rng, (15.0, 25.0))
        self.viscosity = option("viscosity", o["viscosity"], 0.0, 5000.0, rng, (200.0, 400.0))
        x, y = rng.uniform([0.45, -0.05], [0.55, 0.05])
        m = self.model
        body, jnt = m.body("material").id, m.joint("cut_depth").id
        top = BOARD_TOP + self.thickness
        m.body_pos[body] = [x, y, top]
        m.jnt_range[jnt] = [-self.thickness, 0.0]
        dof = m.jnt_dofadr[jnt]
        m.dof_frictionloss[dof] = self.threshold
        m.dof_damping[dof] = self.viscosity
        self.data.qpos[m.jnt_qposadr[jnt]] = 0.0
        veg = m.body("cucumber").mocapid[0]
        self.data.mocap_pos[veg] = [x, y, BOARD_TOP + self.thickness / 2]
        m.geom_size[m.geom("cucumber").id, 0] = self.thickness / 2
        self.cut_xy = np.array([x, y])

    @property
    def depth(self) -> float:
        """How far the blade has cut, m (0 … thickness)."""
        return float(-self.data.joint("cut_depth").qpos[0])

    def success(self) -> bool:
        return self.depth >= self.thickness - 5e-4

    def task_metrics(self) -> dict[str, float]:
        return {"cut_depth": self.depth, "thickness": self.thickness,
                "threshold": self.threshold, "cut_fraction": self.depth / self.thickness}

    def object_state(self) -> np.ndarray:
        """Cut position (2), object top height (1), cut depth (1)."""
        return np.array([*self.cut_xy, BOARD_TOP + self.thickness, self.depth])

    def progress(self) -> float:
        return float(np.clip(self.depth / self.thickness, 0.0, 1.0))

    def expert(self, k_press: float = 2000.0) -> ScriptedExpert:
        """Approach stiff, then press the blade towards a point 1.5 cm under the board with K_z.

        The force K_z·Δz must exceed the material's threshold for the blade to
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
