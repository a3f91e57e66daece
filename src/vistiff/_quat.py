"""Quaternion helpers (w-x-y-z) on MuJoCo's own ``mju_*`` functions."""

from __future__ import annotations

import mujoco
import numpy as np

from vistiff.frames import TOOL_DOWN


def about(axis: str | np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` rad about ``axis`` ("x", "y", "z" or a (3,) vector), (4,)."""
    if isinstance(axis, str):
        axis = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}[axis]
    vec = np.asarray(axis, dtype=np.float64)
    q = np.empty(4)
    mujoco.mju_axisAngle2Quat(q, vec, float(angle))
    return q


def from_rotvec(r: np.ndarray) -> np.ndarray:
    """Quaternion (4,) of the rotation vector ``r`` (3,) rad."""
    r = np.asarray(r, dtype=np.float64)
    angle = float(np.linalg.norm(r))
    return about(r / angle, angle) if angle > 1e-12 else np.array([1.0, 0.0, 0.0, 0.0])


def mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Product a ⊗ b (4,)."""
    q = np.empty(4)
    mujoco.mju_mulQuat(q, np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64))
    return q


def down_yaw(yaw: float) -> np.ndarray:
    """TCP pointing down (:data:`vistiff.frames.TOOL_DOWN`), turned by ``yaw`` (rad) about
    the world z axis: a (4,) w-x-y-z quaternion."""
    return mul(about("z", yaw), TOOL_DOWN)
