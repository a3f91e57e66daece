"""``groove``: insert a bolt into a groove and slide it to the fixation point (teleop §3.1)."""

from __future__ import annotations

import mujoco
import numpy as np

from vistiff._checks import finite_scalar
from vistiff.frames import TOOL_DOWN
from vistiff.tasks._util import stiffness
from vistiff.tasks.base import Task
from vistiff.tasks.expert import ScriptedExpert, Segment
from vistiff.tasks.registry import register
from vistiff.tasks.scene import ENV_CONAFFINITY, ENV_CONTYPE

PIN_RADIUS = 0.008
LENGTH = 0.12
FLOOR_TOP = 0.01
WALL_TOP = 0.03
ENTRY = 0.03  # the bolt must enter the groove within this distance of its open end, m


@register("groove")
class Groove(Task):
    """A base part with a straight groove along x, open at the near end; the bolt slides in it.

    The base part is a mocap body, so ``perturb("base", displacement=...)``
    shifts it kinematically (the paper's disturbance of the part).

    Options
    -------
    clearance : float, optional
        Groove width minus bolt diameter, m, in [0.0005, 0.01]; default 0.003.
    """

    description = "slide a bolt into a groove to its fixation point (teleoperation paper §3.1)"
    tool = "bolt"
    horizon = 10.0
    object_bodies = ("base",)
    stiffness_range = (0.0, 2000.0)  # the paper's positional range
    tolerance = 0.005

    def __init__(self, clearance: float | None = None, **kwargs) -> None:
        self._clearance = (0.003 if clearance is None
                           else finite_scalar("clearance", clearance, 0.0005, 0.01))
        super().__init__(**kwargs)

    def build_scene(self, spec: mujoco.MjSpec) -> None:
        half_w = PIN_RADIUS + self._clearance / 2
        base = spec.worldbody.add_body(name="base", mocap=True, pos=[0.4, 0.0, 0.0])
        box = mujoco.mjtGeom.mjGEOM_BOX
        col = {"contype": ENV_CONTYPE, "conaffinity": ENV_CONAFFINITY,
               "rgba": [0.55, 0.57, 0.62, 1.0], "friction": [0.3, 0.005, 0.0001]}
        base.add_geom(name="groove_floor", type=box, size=[LENGTH / 2 + 0.02, half_w + 0.02, 0.005],
                      pos=[LENGTH / 2, 0, FLOOR_TOP - 0.005], **col)
        wall_h = (WALL_TOP - FLOOR_TOP) / 2
        for side in (1, -1):
            base.add_geom(name=f"groove_wall_{'left' if side > 0 else 'right'}", type=box,
                          size=[LENGTH / 2, 0.01, wall_h],
                          pos=[LENGTH / 2, side * (half_w + 0.01), FLOOR_TOP + wall_h], **col)
        base.add_geom(name="groove_end", type=box, size=[0.01, half_w + 0.02, wall_h],
                      pos=[LENGTH + 0.01, 0, FLOOR_TOP + wall_h], **col)
        base.add_site(name="fixation", pos=[LENGTH - PIN_RADIUS, 0, FLOOR_TOP],
                      size=[0.004, 0, 0], rgba=[0.1, 0.8, 0.2, 1])

    def randomize(self, rng: np.random.Generator) -> None:
        x, y = rng.uniform([0.36, -0.08], [0.44, 0.08])
        self.data.mocap_pos[self.model.body("base").mocapid[0]] = [x, y, 0.0]
        self.entered = False

    def on_logic_tick(self) -> None:
        tip = self.data.site_xpos[self.robot.tcp_id]
        if self.in_groove() and tip[0] - self.base_pos()[0] < ENTRY:
            self.entered = True  # the bolt went in at the groove's open end

    @property
    def clearance(self) -> float:
        """Groove width minus bolt diameter, m."""
        return self._clearance

    def base_pos(self) -> np.ndarray:
        """Position of the base part's origin (groove entrance, floor level), m."""
        return self.data.mocap_pos[self.model.body("base").mocapid[0]].copy()

    def fixation_point(self) -> np.ndarray:
        """Where the bolt must end (3,), m."""
        return self.base_pos() + [LENGTH - PIN_RADIUS, 0.0, FLOOR_TOP]

    def in_groove(self) -> bool:
        """Bolt tip below the walls' top and between them."""
        tip, _ = self.robot.tcp_pose()
        b = self.base_pos()
        return bool(tip[2] < WALL_TOP and 0.0 <= tip[0] - b[0] <= LENGTH
                    and abs(tip[1] - b[1]) < PIN_RADIUS + self._clearance)

    def success(self) -> bool:
        """Inserted at the entrance, slid along the groove, now within 5 mm of the fixation
        point (dropping in from above next to the end wall does not count)."""
        tip = self.data.site_xpos[self.robot.tcp_id]
        return bool(self.entered and self.in_groove()
                    and np.linalg.norm((tip - self.fixation_point())[:2]) < self.tolerance)

    def task_metrics(self) -> dict[str, float]:
        tip, _ = self.robot.tcp_pose()
        return {"distance_to_fixation": float(np.linalg.norm((tip - self.fixation_point())[:2]))}

    def object_state(self) -> np.ndarray:
        """Groove entrance (3) and fixation point (3)."""
        return np.concatenate((self.base_pos(), self.fixation_point()))

    def progress(self) -> float:
        return float(np.clip(1.0 - self.task_metrics()["distance_to_fixation"] / 0.3, 0.0, 1.0))

    def expert(self, k_air: float = 2000.0, k_insert: float = 800.0,
               k_groove: float = 300.0) -> ScriptedExpert:
        """The paper's strategy: stiff in the air, softer to insert, compliant in the groove."""

        def plan(task: Groove) -> list[Segment]:
            b = task.base_pos()
            y = b[1]
            tip_z = FLOOR_TOP + 0.006
            end = task.fixation_point()
            return [
                Segment(pos=[b[0] + 0.015, y, WALL_TOP + 0.05], quat=TOOL_DOWN,
                        stiffness=stiffness(k_air), duration=1.5),
                Segment(pos=[b[0] + 0.015, y, tip_z], stiffness=stiffness(k_insert),
                        duration=1.5),
                # Aim slightly past the end wall so the bolt settles against it.
                Segment(pos=[end[0] + 0.004, y, tip_z],
                        stiffness=stiffness((k_groove, k_groove, k_insert)), duration=2.5),
                Segment(pos=[end[0] + 0.004, y, tip_z], duration=0.5,
                        until=lambda t: t.success(), timeout=2.0),
            ]

        return ScriptedExpert(plan)
