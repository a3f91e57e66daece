"""Skill players: turn a learned skill into Commands at the control rate."""

from __future__ import annotations

import numpy as np

from vistiff.command import Command
from vistiff.skills.periodic_dmp import PeriodicDMP


class PeriodicSkillPlayer:
    """Plays a :class:`PeriodicDMP` whose channels are position (3) and stiffness (3).

    Parameters
    ----------
    dmp : PeriodicDMP
        Six channels: x, y, z (m) and k_x, k_y, k_z (N/m).
    orientation : (4,) array
        Fixed TCP orientation w-x-y-z.
    k_range : (float, float)
        Learned stiffness is kept inside this range, N/m.
    k_rot : float
        Rotational stiffness, Nm/rad.
    stiffness : callable, optional
        ``stiffness(phase) -> (3,)`` overriding the learned stiffness channels
        (e.g. constant, or variability-based), N/m.
    """

    def __init__(self, dmp: PeriodicDMP, orientation: np.ndarray,
                 k_range: tuple[float, float] = (0.0, 2000.0), k_rot: float = 200.0,
                 stiffness=None) -> None:
        if dmp.n_dims != 6:
            raise ValueError(
                f"the DMP must have 6 channels (x, y, z, kx, ky, kz), got {dmp.n_dims}")
        if not 0.0 <= k_range[0] <= k_range[1]:
            raise ValueError(f"k_range must be (low, high) with 0 ≤ low ≤ high, got {k_range}")
        self.dmp, self.orientation = dmp, np.asarray(orientation, dtype=np.float64)
        self.k_range, self.k_rot, self.stiffness = k_range, float(k_rot), stiffness
        self._k = np.empty(6)
        self._k[3:] = self.k_rot

    def reset(self) -> np.ndarray:
        """Reset the DMP to its learned start; return the start position (3,)."""
        return self.dmp.reset()[:3]

    @property
    def phase(self) -> float:
        """Current phase φ, rad (growing; ``phase % 2π`` within the cycle)."""
        return self.dmp.phase

    def step(self, dt: float, omega: float | None = None) -> Command:
        """Advance the skill by ``dt`` s at ``omega`` rad/s and return the Command.

        ``omega`` (≥ 0; 0 holds the pose) defaults to the DMP's learned rate.
        """
        y = self.dmp.step(dt, omega)
        if self.stiffness is None:
            self._k[:3] = np.clip(y[3:], *self.k_range)
        else:
            self._k[:3] = self.stiffness(self.dmp.phase)
        return Command(position=y[:3], orientation=self.orientation, stiffness=self._k)
