"""The stiffness channel: potentiometer voltage → Cartesian stiffness (paper eqs. 10-12)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff.errors import InvalidArgumentError


def potentiometer_stiffness(v: float | np.ndarray, v_max: float, k_min: float | np.ndarray,
                            k_max: float | np.ndarray, offset: float | np.ndarray = 0.0,
                            mapping: Literal["quadratic", "linear"] = "quadratic") -> np.ndarray:
    """Stiffness k = c + o with c = (V/V_max)²·(k_max − k_min) + k_min (eqs. 10-11).

    Vectorised per axis: ``k_min``, ``k_max`` and ``offset`` broadcast against each
    other (e.g. (6,) vectors with k_min = k_max = 0 for the axes the interface
    leaves alone, which then keep their ``offset``), ``v`` against the result.

    Parameters
    ----------
    v : float or array
        Potentiometer voltage, V, in [0, v_max] (clipped there).
    v_max : float
        Full-scale voltage, V (> 0).
    k_min, k_max : float or array
        Controllable stiffness range per axis, N/m or Nm/rad (k_min ≤ k_max).
    offset : float or array
        Constant stiffness o added per axis.
    mapping : {"quadratic", "linear"}
        The paper's quadratic law (more resolution at low stiffness) or linear.

    Returns
    -------
    ndarray
        Stiffness, broadcast shape of the inputs.
    """
    v_max = finite_scalar("v_max", v_max, 0.0, np.inf, low_open=True)
    v = np.asarray(finite_array("v", v, (np.shape(v),)))
    k_min = finite_array("k_min", k_min, (np.shape(k_min),))
    k_max = finite_array("k_max", k_max, (np.shape(k_max),))
    offset = finite_array("offset", offset, (np.shape(offset),))
    if np.any(k_min > k_max):
        raise InvalidArgumentError(f"k_min must not exceed k_max, got {k_min} > {k_max}")
    if np.any(k_min < 0) or np.any(offset < 0):
        raise InvalidArgumentError("k_min and offset must be non-negative")
    if mapping not in ("quadratic", "linear"):
        raise InvalidArgumentError(f"mapping must be 'quadratic' or 'linear', got {mapping!r}")
    u = np.clip(v / v_max, 0.0, 1.0)
    shape = u * u if mapping == "quadratic" else u
    return shape * (k_max - k_min) + k_min + offset


@dataclass
class StiffnessInterface:
    """A configured potentiometer handle: voltage → (6,) stiffness for the controller.

    Defaults are the paper's groove task: positional stiffness 0–2000 N/m from
    the finger, rotation held at 200 Nm/rad.
    """

    v_max: float = 5.0
    k_min: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    k_max: tuple[float, ...] = (2000.0, 2000.0, 2000.0, 0.0, 0.0, 0.0)
    offset: tuple[float, ...] = (0.0, 0.0, 0.0, 200.0, 200.0, 200.0)
    mapping: Literal["quadratic", "linear"] = "quadratic"

    def __post_init__(self) -> None:
        # Validate the configuration once (it is called at every control tick), and keep
        # the range and offset as arrays.
        potentiometer_stiffness(0.0, self.v_max, np.asarray(self.k_min),
                                np.asarray(self.k_max), np.asarray(self.offset), self.mapping)
        self._lo = np.asarray(self.k_min, dtype=np.float64)
        self._span = np.asarray(self.k_max, dtype=np.float64) - self._lo
        self._base = self._lo + np.asarray(self.offset, dtype=np.float64)

    def __call__(self, v: float) -> np.ndarray:
        """Stiffness (6,) for voltage ``v`` (eqs. 10-11, as :func:`potentiometer_stiffness`)."""
        v = finite_scalar("v", v)
        u = min(max(v / self.v_max, 0.0), 1.0)
        return (u * u if self.mapping == "quadratic" else u) * self._span + self._base

    def voltage_for(self, k: float, axis: int = 0) -> float:
        """The voltage that commands stiffness ``k`` on ``axis`` (inverse of the mapping).

        For an axis with k_min = k_max every voltage gives the same stiffness: 0 V.
        """
        k = finite_scalar("k", k, 0.0)
        if isinstance(axis, bool) or axis not in range(6):
            raise InvalidArgumentError(f"axis must be an integer in 0..5, got {axis!r}")
        lo, hi = self.k_min[axis], self.k_max[axis]
        if hi <= lo:
            return 0.0
        u = np.clip((k - self.offset[axis] - lo) / (hi - lo), 0.0, 1.0)
        return float(self.v_max * (np.sqrt(u) if self.mapping == "quadratic" else u))
