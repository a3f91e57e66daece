"""``press``: hold a reference normal force on a flat rigid surface (teleoperation paper §2.3)."""

from __future__ import annotations

from collections import deque

import mujoco
import numpy as np

from vistiff._checks import finite_scalar
from vistiff.frames import TOOL_DOWN
from vistiff.tasks._util import option, stiffness
from vistiff.tasks.base import Task
from vistiff.tasks.expert import ScriptedExpert, Segment
from vistiff.tasks.registry import register
from vistiff.tasks.scene import ENV_CONAFFINITY, ENV_CONTYPE


@register("press")
class Press(Task):
    """A rigid plate under the bolt tool; hold the reference force for :attr:`hold` s.

    Options
    -------
    force : float, optional
        Reference normal force in N, in [1, 40]; default: one of 10, 15, 20 N
        drawn from the seed (the paper's three levels).
    plate_height : float, optional
        Height of the plate's top above the table, m, in [0.05, 0.25];
        default uniform in [0.10, 0.15].
    """

    description = "hold 10/15/20 N on a rigid plate (teleoperation paper §2.3)"
    tool = "bolt"
    horizon = 10.0
    hold = 2.0
    tolerance = 1.0
    object_bodies = ("plate",)
    stiffness_range = (100.0, 2000.0)

    def __init__(self, force: float | None = None, plate_height: float | None = None,
                 **kwargs) -> None:
        self._force_opt = None if force is None else finite_scalar("force", force, 1.0, 40.0)
        self._height_opt = (None if plate_height is None
                            else finite_scalar("plate_height", plate_height, 0.05, 0.25))
        self._samples: deque[float] = deque()
        super().__init__(**kwargs)

    def build_scene(self, spec: mujoco.MjSpec) -> None:
        plate = spec.worldbody.add_body(name="plate", mocap=True, pos=[0.45, 0.0, 0.1])
        plate.add_geom(name="plate", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.01],
                       pos=[0, 0, -0.01], rgba=[0.45, 0.5, 0.55, 1], solref=[0.004, 1.0],
                       contype=ENV_CONTYPE, conaffinity=ENV_CONAFFINITY)
        spec.worldbody.add_geom(name="pillar", type=mujoco.mjtGeom.mjGEOM_BOX,
                                size=[0.05, 0.05, 0.05], pos=[0.45, 0.0, 0.04],
                                rgba=[0.3, 0.3, 0.3, 1], contype=0, conaffinity=0)

    def randomize(self, rng: np.random.Generator) -> None:
        self.reference_force = (self._force_opt if self._force_opt is not None
                                else float(rng.choice([10.0, 15.0, 20.0])))
        height = option("plate_height", self._height_opt, 0.05, 0.25, rng, (0.10, 0.15))
        xy = rng.uniform([0.40, -0.08], [0.52, 0.08])
        self.data.mocap_pos[0] = [xy[0], xy[1], height]
        self._samples.clear()

    @property
    def surface_z(self) -> float:
        """Height of the plate's top surface, m (world)."""
        return float(self.data.mocap_pos[0, 2])

    def normal_force(self) -> float:
        """Force the plate exerts on the tool along +z (world), N."""
        return float(self.robot.wrench()[2])

    def on_logic_tick(self) -> None:
        force = self.normal_force()
        if not self._samples and force < 1.0:
            return  # the hold window starts at first contact
        self._samples.append(force)
        while len(self._samples) > round(self.hold / (self.logic_every * self.timestep)):
            self._samples.popleft()

    def _window(self) -> np.ndarray | None:
        n = round(self.hold / (self.logic_every * self.timestep))
        return np.asarray(self._samples) if len(self._samples) >= n else None

    def window_mean_force(self) -> float:
        """Mean normal force over the last :attr:`hold` s of contact (NaN until filled), N."""
        w = self._window()
        return float("nan") if w is None else float(w.mean())

    def window_std_force(self) -> float:
        """Standard deviation of the normal force over the hold window (NaN until filled), N."""
        w = self._window()
        return float("nan") if w is None else float(w.std())

    def success(self) -> bool:
        """The force was *held*: over the last 2 s of contact its mean is within 1 N of the
        reference and it fluctuated by less than 1 N (std), so overshooting or hammering
        through the reference does not count."""
        mean, std = self.window_mean_force(), self.window_std_force()
        return bool(np.isfinite(mean) and abs(mean - self.reference_force) <= self.tolerance
                    and std <= self.tolerance)

    def task_metrics(self) -> dict[str, float]:
        return {"reference_force": self.reference_force,
                "window_mean_force": self.window_mean_force(),
                "window_std_force": self.window_std_force()}

    def object_state(self) -> np.ndarray:
        """Plate position (3) and reference force (1)."""
        return np.concatenate((self.data.mocap_pos[0], [self.reference_force]))

    def progress(self) -> float:
        error = abs(self.normal_force() - self.reference_force)
        return float(np.clip(1.0 - error / self.reference_force, 0.0, 1.0))

    def expert(self, k_z: float = 300.0, force: float | None = None) -> ScriptedExpert:
        """Stiff above the plate, then a target F/K_z below the surface with K_z.

        At equilibrium K_z·Δz = F: the impedance itself regulates the force. ``F``
        is the reference force unless ``force`` (N) is given.
        """

        def plan(task: Press) -> list[Segment]:
            xy = task.data.mocap_pos[0, :2]
            top = task.surface_z
            depth = (task.reference_force if force is None else force) / k_z
            return [
                Segment(pos=[*xy, top + 0.08], quat=TOOL_DOWN, stiffness=stiffness(1500.0),
                        duration=1.2),
                Segment(pos=[*xy, top + 0.003], duration=1.0),
                # Slow enough that the tool meets the rigid plate at ~1.5 cm/s.
                Segment(pos=[*xy, top - depth], stiffness=stiffness((1500.0, 1500.0, k_z)),
                        duration=3.0, until=lambda t: t.success(), timeout=30.0),
            ]

        return ScriptedExpert(plan)
