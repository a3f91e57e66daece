"""Small helpers shared by the task scenes and their experts."""

from __future__ import annotations

import numpy as np

from vistiff._checks import finite_scalar

#: TCP orientation pointing straight down, tool x along world x (w-x-y-z).
DOWN = np.array([0.0, 1.0, 0.0, 0.0])


def down_yaw(yaw: float) -> np.ndarray:
    """TCP pointing down, turned by ``yaw`` (rad) about the world z axis."""
    half = 0.5 * yaw
    rz = np.array([np.cos(half), 0.0, 0.0, np.sin(half)])
    w1, x1, y1, z1 = rz
    w2, x2, y2, z2 = DOWN
    return np.array([
        w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
        w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
        w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
        w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
    ])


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
