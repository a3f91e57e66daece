"""``wipe``: wipe every marker off a surface with a pad, in a force band (robosuite Wipe)."""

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

GRID = (8, 7)
SPACING = 0.025
SURFACE_TOP = 0.01
PAD_HALF = 0.04
DIRTY, CLEAN = [0.35, 0.22, 0.1, 1.0], [0.9, 0.9, 0.9, 0.25]


@register("wipe")
class Wipe(Task):
    """56 markers on a plate; a marker is wiped when the pad passes over it pressing in a band.

    Options
    -------
    strict : bool
        Require every marker (default: 90 %).
    force_band : (float, float)
        Normal force range (N) that wipes, default (2, 60); above 60 N is excessive
        (robosuite's Wipe penalty).
    """

    description = "wipe 56 markers off a plate with a pad, pressing 2-60 N (robosuite Wipe)"
    tool = "pad"
    horizon = 16.0
    object_bodies = ("surface",)
    stiffness_range = (30.0, 200.0)  # the HRL paper's Wipe range
    excessive_force = 60.0

    def __init__(self, strict: bool = False, force_band: tuple[float, float] = (2.0, 60.0),
                 **kwargs) -> None:
        if not isinstance(strict, (bool, np.bool_)):
            raise ValueError(f"strict must be True or False, got {strict!r}")
        self.strict = bool(strict)
        try:
            low, high = (float(v) for v in force_band)
        except (TypeError, ValueError):
            raise ValueError(f"force_band must be two numbers (N), got {force_band!r}") from None
        low = finite_scalar("force_band", low, 0.0, 200.0)
        high = finite_scalar("force_band", high, low, 200.0, low_open=True)
        self.force_band = (low, high)
        super().__init__(**kwargs)

    def build_scene(self, spec: mujoco.MjSpec) -> None:
        surface = spec.worldbody.add_body(name="surface", mocap=True, pos=[0.5, 0.0, 0.0])
        surface.add_geom(name="surface", type=mujoco.mjtGeom.mjGEOM_BOX,
                         size=[0.16, 0.14, SURFACE_TOP / 2], pos=[0, 0, SURFACE_TOP / 2],
                         rgba=[0.85, 0.85, 0.8, 1], friction=[0.05, 0.005, 0.0001],
                         contype=ENV_CONTYPE, conaffinity=ENV_CONAFFINITY)
        nx, ny = GRID
        for i in range(nx):
            for j in range(ny):
                surface.add_site(name=f"marker_{i}_{j}",
                                 pos=[(i - (nx - 1) / 2) * SPACING, (j - (ny - 1) / 2) * SPACING,
                                      SURFACE_TOP + 0.0005],
                                 size=[0.006, 0.0005, 0], type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                                 rgba=DIRTY)

    def on_compiled(self) -> None:
        m = self.model
        self._markers = np.array([m.site(f"marker_{i}_{j}").id
                                  for i in range(GRID[0]) for j in range(GRID[1])])
        self._offsets = m.site_pos[self._markers, :2].copy()
        self._surface = self.data.mocap_pos[m.body("surface").mocapid[0]]  # a view

    def randomize(self, rng: np.random.Generator) -> None:
        x, y = rng.uniform([0.46, -0.06], [0.54, 0.06])
        self._surface[:] = [x, y, 0.0]
        self.wiped = np.zeros(len(self._markers), dtype=bool)
        self.model.site_rgba[self._markers] = DIRTY
        self._excessive_ticks = 0

    @property
    def n_markers(self) -> int:
        """Number of markers (≥ 50)."""
        return len(self._markers)

    def surface_pos(self) -> np.ndarray:
        """The plate's origin (3,): centre of the marker grid at table level, m."""
        return self._surface.copy()

    def on_logic_tick(self) -> None:
        force = float(self.robot.wrench()[2])
        if force > self.excessive_force:
            self._excessive_ticks += 1
        low, high = self.force_band
        if not low <= force <= high:
            return
        tcp = self.data.site_xpos[self.robot.tcp_id]
        rot = self.data.site_xmat[self.robot.tcp_id].reshape(3, 3)
        rel = self._surface[:2] + self._offsets - tcp[:2]
        local = rel @ rot[:2, :2]  # marker offsets in the pad's frame (pad face down)
        under = np.all(np.abs(local) <= PAD_HALF, axis=1)
        fresh = under & ~self.wiped
        if fresh.any():
            self.wiped |= fresh
            self.model.site_rgba[self._markers[fresh]] = CLEAN

    def wiped_fraction(self) -> float:
        """Share of markers wiped so far."""
        return float(self.wiped.mean())

    def success(self) -> bool:
        return self.wiped_fraction() >= (1.0 if self.strict else 0.9)

    def task_metrics(self) -> dict[str, float]:
        return {"wiped_fraction": self.wiped_fraction(),
                "excessive_force_time": self._excessive_ticks * self.logic_every * self.timestep}

    def object_state(self) -> np.ndarray:
        """Surface position (3) and wiped fraction (1)."""
        return np.concatenate((self.surface_pos(), [self.wiped_fraction()]))

    def marker_positions(self) -> np.ndarray:
        """World positions (N, 3) of the markers on the surface, m."""
        return self.data.site_xpos[self._markers].copy()

    def progress(self) -> float:
        return self.wiped_fraction()

    def expert(self, k_z: float = 300.0, force: float = 10.0) -> ScriptedExpert:
        """Raster the grid in three passes, the target ``force``/K_z below the surface."""

        def plan(task: Wipe) -> list[Segment]:
            c = task.surface_pos()
            half_x = (GRID[0] - 1) / 2 * SPACING + 0.005
            depth = SURFACE_TOP - force / k_z
            # Rotation stiff (robosuite: 150 Nm/rad) so friction cannot tip the flat pad.
            k_air, k_wipe = stiffness(1000.0, 150.0), stiffness((1000.0, 1000.0, k_z), 150.0)
            rows = [c[1] - 0.05, c[1], c[1] + 0.05]
            segs = [Segment(pos=[c[0] - half_x, rows[0], 0.08], quat=TOOL_DOWN, stiffness=k_air,
                            duration=1.5),
                    Segment(pos=[c[0] - half_x, rows[0], SURFACE_TOP + 0.005], duration=1.0),
                    Segment(pos=[c[0] - half_x, rows[0], depth], stiffness=k_wipe,
                            duration=1.0)]
            for i, y in enumerate(rows):
                x_end = c[0] + (half_x if i % 2 == 0 else -half_x)
                segs.append(Segment(pos=[x_end, y, depth], duration=2.0))
                if i + 1 < len(rows):
                    segs.append(Segment(pos=[x_end, rows[i + 1], depth], duration=0.8))
            segs.append(Segment(pos=[x_end, rows[-1], 0.08], stiffness=k_air, duration=1.0))
            return segs

        return ScriptedExpert(plan)
