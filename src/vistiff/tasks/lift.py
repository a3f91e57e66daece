"""``lift``: grasp a cube and lift it (robosuite Lift, HRL paper)."""

from __future__ import annotations

import math

import mujoco
import numpy as np

from vistiff._quat import down_yaw
from vistiff.tasks._util import stiffness
from vistiff.tasks.base import Task
from vistiff.tasks.expert import ScriptedExpert, Segment
from vistiff.tasks.registry import register
from vistiff.tasks.scene import ENV_CONAFFINITY, ENV_CONTYPE

CUBE_HALF = 0.025


@register("lift")
class Lift(Task):
    """A 5 cm, 0.2 kg cube on the table; success when it is 4 cm above its rest height.

    Randomisation: cube position x ∈ [0.45, 0.60] m, y ∈ [−0.1, 0.1] m, yaw ∈ [−π/4, π/4].
    """

    description = "grasp a cube and lift it 4 cm (robosuite Lift)"
    tool = "gripper"
    horizon = 8.0
    object_bodies = ("cube",)
    stiffness_range = (0.0, 400.0)  # the HRL paper's Lift range
    lift_height = 0.04

    def build_scene(self, spec: mujoco.MjSpec) -> None:
        cube = spec.worldbody.add_body(name="cube", pos=[0.5, 0.0, CUBE_HALF])
        cube.add_freejoint(name="cube")
        cube.add_geom(name="cube", type=mujoco.mjtGeom.mjGEOM_BOX, size=[CUBE_HALF] * 3,
                      mass=0.2, rgba=[0.8, 0.2, 0.2, 1], friction=[1.0, 0.01, 0.001],
                      condim=4, solref=[0.005, 1.0], contype=ENV_CONTYPE,
                      conaffinity=ENV_CONAFFINITY)

    def randomize(self, rng: np.random.Generator) -> None:
        x, y = rng.uniform([0.45, -0.1], [0.60, 0.1])
        self.cube_yaw = float(rng.uniform(-np.pi / 4, np.pi / 4))
        adr = self.model.jnt_qposadr[self.model.joint("cube").id]
        self.data.qpos[adr:adr + 3] = [x, y, CUBE_HALF]
        self.data.qpos[adr + 3:adr + 7] = [np.cos(self.cube_yaw / 2), 0, 0,
                                           np.sin(self.cube_yaw / 2)]

    def cube_pos(self) -> np.ndarray:
        """Cube centre (3,), m."""
        return self.data.xpos[self._cube_body].copy()

    def success(self) -> bool:
        return bool(self.cube_pos()[2] > CUBE_HALF + self.lift_height)

    def task_metrics(self) -> dict[str, float]:
        return {"cube_height": float(self.cube_pos()[2] - CUBE_HALF)}

    tracked = {"cube": "cube"}

    def object_state(self) -> np.ndarray:
        """Cube position (3) and quaternion (4)."""
        return np.concatenate((self.cube_pos(), self.data.xquat[self._cube_body]))

    def object_state_from(self, poses: dict) -> np.ndarray:
        """The tracked cube's position (3) and quaternion (4)."""
        return np.concatenate((poses["cube"].position, poses["cube"].quaternion))

    def on_compiled(self) -> None:
        m = self.model
        # Ids, not names: a named view costs more than the rest of a reward evaluation.
        self._cube_body = m.body("cube").id
        self._cube_geom = m.geom("cube").id
        self._pads = {m.geom(f"{f}_pad").id for f in ("finger_left", "finger_right")}

    def grasped(self) -> bool:
        """Both finger pads touch the cube."""
        cube, touching = self._cube_geom, set()
        # A loop over the few contacts costs less than masking their (ncon, 2) array.
        for g1, g2 in self.data.contact.geom[:self.data.ncon].tolist():
            if g1 == cube:
                touching.add(g2)
            elif g2 == cube:
                touching.add(g1)
        return self._pads <= touching

    def progress(self) -> float:
        """robosuite Lift's staged reward: (reach + 0.25 grasped + lift share) / 2.25, 1 on
        success; reach = 1 − tanh(10 · TCP-to-cube distance)."""
        if self.success():
            return 1.0
        cube = self.cube_pos()
        # np.linalg.norm's formula for one vector, without its wrapper: same value.
        gap = self.data.site_xpos[self.robot.tcp_id] - cube
        reach = 1.0 - np.tanh(10.0 * math.sqrt(gap.dot(gap)))
        lift = min(max((cube[2] - CUBE_HALF) / self.lift_height, 0.0), 1.0)
        return float((reach + 0.25 * self.grasped() + lift) / 2.25)

    def expert(self, k_lift: float = 1000.0, lift: float = 0.12) -> ScriptedExpert:
        """Above the cube, down, close, lift by ``lift`` m with stiffness ``k_lift``."""

        def plan(task: Lift) -> list[Segment]:
            c = task.cube_pos()
            quat = down_yaw(task.cube_yaw)
            k = stiffness(1000.0, 50.0)
            return [
                Segment(pos=c + [0, 0, 0.12], quat=quat, stiffness=k, duration=1.5,
                        gripper="open"),
                Segment(pos=c + [0, 0, 0.005], duration=1.2),
                Segment(pos=c + [0, 0, 0.005], duration=0.6, gripper="close"),
                Segment(pos=c + [0, 0, lift], stiffness=stiffness(k_lift, 50.0),
                        duration=1.5, gripper="close"),
                Segment(pos=c + [0, 0, lift], duration=1.0, gripper="close",
                        until=lambda t: t.success(), timeout=1.0),
            ]

        return ScriptedExpert(plan)
