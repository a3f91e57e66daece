"""Small helpers shared by the task scenes and their experts."""

from __future__ import annotations

import numpy as np

from vistiff._checks import finite_scalar


def option(name: str, value: float | None, low: float, high: float,
           rng: np.random.Generator, default: tuple[float, float]) -> float:
    """A task option: ``value`` checked against [low, high], or drawn from ``default``."""
    if value is None:
        return float(rng.uniform(*default))
    return finite_scalar(name, value, low, high)


def stiffness(k_trans: float | tuple[float, float, float], k_rot: float = 50.0) -> np.ndarray:
    """A (6,) diagonal stiffness from translational (N/m) and rotational (Nm/rad) values."""
    kt = np.broadcast_to(np.asarray(k_trans, float), (3,))
    return np.concatenate((kt, [k_rot] * 3))
