"""``push``: push a block with the closed gripper into a target region (HRL paper)."""

from __future__ import annotations

import mujoco
import numpy as np

from vistiff._quat import down_yaw
from vistiff.tasks._util import stiffness
from vistiff.tasks.base import Task
from vistiff.tasks.expert import ScriptedExpert, Segment
from vistiff.tasks.registry import register
from vistiff.tasks.scene import ENV_CONAFFINITY, ENV_CONTYPE

HALF = (0.03, 0.03, 0.02)


@register("push")
class Push(Task):
    """A 0.3 kg block on the table and a target 12–18 cm away; success within 5 cm of it.

    Randomisation: block x ∈ [0.45, 0.55], y ∈ [−0.08, 0.08] m; push direction
    within ±60° of ±y, distance 0.12–0.18 m.
    """

    description = "push a block into a target region with the closed gripper"
    tool = "gripper"
    horizon = 10.0
    object_bodies = ("block",)
    stiffness_range = (0.0, 400.0)
    tolerance = 0.05

    def build_scene(self, spec: mujoco.MjSpec) -> None:
        block = spec.worldbody.add_body(name="block", pos=[0.5, 0.0, HALF[2]])
        block.add_freejoint(name="block")
        block.add_geom(name="block", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(HALF), mass=0.3,
                       rgba=[0.2, 0.4, 0.85, 1], friction=[0.4, 0.005, 0.0001],
                       contype=ENV_CONTYPE, conaffinity=ENV_CONAFFINITY)
        goal = spec.worldbody.add_body(name="goal", mocap=True, pos=[0.5, 0.15, 0.0005])
        goal.add_geom(name="goal", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                      size=[self.tolerance, 0.0005, 0], rgba=[0.2, 0.8, 0.3, 0.5],
                      contype=0, conaffinity=0)

    def randomize(self, rng: np.random.Generator) -> None:
        x, y = rng.uniform([0.45, -0.08], [0.55, 0.08])
        adr = self.model.jnt_qposadr[self.model.joint("block").id]
        self.data.qpos[adr:adr + 7] = [x, y, HALF[2], 1, 0, 0, 0]
        side = 1.0 if y < 0 else -1.0  # push towards the middle so the target stays in reach
        angle = side * np.pi / 2 + rng.uniform(-np.pi / 3, np.pi / 3)
        dist = rng.uniform(0.12, 0.18)
        goal = np.array([x, y]) + dist * np.array([np.cos(angle), np.sin(angle)])
        self.data.mocap_pos[self.model.body("goal").mocapid[0], :2] = goal

    def on_compiled(self) -> None:
        m = self.model
        # Ids, not names: a named view costs more than the rest of a reward evaluation.
        self._block_body = m.body("block").id
        self._block_dof = int(m.jnt_dofadr[m.joint("block").id])
        self._goal_mocap = int(m.body("goal").mocapid[0])

    def block_pos(self) -> np.ndarray:
        """Block centre (3,), m."""
        return self.data.xpos[self._block_body].copy()

    def block_half_extent(self) -> np.ndarray:
        """Half sizes (3,) of the block along its own axes, m."""
        return np.array(HALF)

    def goal_pos(self) -> np.ndarray:
        """Target centre on the table (3,), m."""
        return self.data.mocap_pos[self._goal_mocap].copy()

    def distance(self) -> float:
        """Block-to-target distance in the table plane, m."""
        return float(np.linalg.norm((self.block_pos() - self.goal_pos())[:2]))

    def success(self) -> bool:
        """The block rests (< 2 cm/s) within 5 cm of the target: sliding through it is no
        success."""
        adr = self._block_dof
        speed = float(np.linalg.norm(self.data.qvel[adr:adr + 3]))
        return self.distance() < self.tolerance and speed < 0.02

    def task_metrics(self) -> dict[str, float]:
        return {"distance_to_goal": self.distance()}

    tracked = {"block": "block"}

    def object_state(self) -> np.ndarray:
        """Block position (3), block quaternion (4), target position (3)."""
        return np.concatenate((self.block_pos(), self.data.xquat[self._block_body],
                               self.goal_pos()))

    def object_state_from(self, poses: dict) -> np.ndarray:
        """The tracked block's position (3) and quaternion (4), and the target (3), which
        the experimenter sets (the scene's own)."""
        return np.concatenate((poses["block"].position, poses["block"].quaternion,
                               self.goal_pos()))

    def progress(self) -> float:
        # min/max: np.clip's cost on one float, same value.
        return float(min(max(1.0 - (self.distance() - self.tolerance) / 0.2, 0.0), 1.0))

    def expert(self, k_push: float = 1000.0) -> ScriptedExpert:
        """Closed gripper behind the block, down to its mid-height, push through to the target."""

        def plan(task: Push) -> list[Segment]:
            b, g = task.block_pos(), task.goal_pos()
            d = (g - b)[:2] / np.linalg.norm((g - b)[:2])
            quat = down_yaw(float(np.arctan2(d[1], d[0])))
            back = 0.055
            start = np.array([*(b[:2] - back * d), 0.018])
            end = np.array([*(g[:2] - (back - 0.01) * d), 0.018])
            k = stiffness(k_push, 50.0)
            travel = float(np.linalg.norm(end - start))
            return [
                Segment(pos=start + [0, 0, 0.1], quat=quat, stiffness=k, duration=1.5,
                        gripper="close"),
                Segment(pos=start, duration=1.0, gripper="close"),
                Segment(pos=end, duration=max(1.5, travel / 0.06), gripper="close"),
                Segment(pos=end, duration=0.5, gripper="close",
                        until=lambda t: t.success(), timeout=1.0),
            ]

        return ScriptedExpert(plan)
