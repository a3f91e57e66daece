"""Affordance scores of MAPLE and the HRL paper's stiffness coupling.

- position: 1 − tanh(10 · min_k Σ_axes max(|x − k| − τ, 0)) (MAPLE);
- stiffness: 1 − mean over axes of (K − K_min)/(K_max − K_min) (compliance is afforded);
- coupled: √(a_pos · a_stiff); atomic and open primitives always score 1;
- the reward after a primitive includes −15 · (1 − affordance).
"""

from __future__ import annotations

import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff.envs.primitive_env import AFFORDANCE_PENALTY
from vistiff.errors import InvalidArgumentError

#: Weight of the affordance penalty, reward units per call (the environment applies it).
PENALTY = AFFORDANCE_PENALTY
#: Sharpness of MAPLE's position affordance, 1/m: 1 − tanh(10 · excess distance).
POSITION_SHARPNESS = 10.0


def position(x: np.ndarray, keypoints: np.ndarray, threshold: float | np.ndarray) -> float:
    """MAPLE's position affordance of a target ``x`` (3,) given task keypoints (K, 3), m."""
    x = finite_array("x", x, ((3,),))
    kp = np.asarray(keypoints, dtype=np.float64)
    if kp.ndim != 2 or kp.shape[1] != 3 or kp.shape[0] < 1 or not np.all(np.isfinite(kp)):
        raise InvalidArgumentError(f"keypoints must be a finite (K ≥ 1, 3) array, got {kp.shape}")
    tau = np.broadcast_to(np.asarray(threshold, dtype=np.float64), (3,))
    if np.any(tau < 0) or not np.all(np.isfinite(tau)):
        raise InvalidArgumentError(f"threshold must be finite and non-negative, got {threshold}")
    excess = np.maximum(np.abs(x - kp) - tau, 0.0).sum(axis=1)
    return float(1.0 - np.tanh(POSITION_SHARPNESS * excess.min()))


def stiffness(k: np.ndarray, k_min: float, k_max: float) -> float:
    """Stiffness affordance: 1 − mean normalised stiffness over the axes of ``k`` (N/m)."""
    k = np.atleast_1d(finite_array("k", k, (np.shape(k),)))
    k_min = finite_scalar("k_min", k_min, 0.0)
    k_max = finite_scalar("k_max", k_max, 0.0)
    if k_max <= k_min:
        raise InvalidArgumentError(f"k_max must exceed k_min, got [{k_min}, {k_max}]")
    return float(1.0 - np.clip((k - k_min) / (k_max - k_min), 0.0, 1.0).mean())


def coupled(a_pos: float, a_stiff: float) -> float:
    """Geometric mean √(a_pos · a_stiff) of two affordances in [0, 1]."""
    a = finite_scalar("a_pos", a_pos, 0.0, 1.0)
    b = finite_scalar("a_stiff", a_stiff, 0.0, 1.0)
    return float(np.sqrt(a * b))


def penalty(score: float) -> float:
    """The reward term −15 · (1 − affordance)."""
    return -PENALTY * (1.0 - finite_scalar("score", score, 0.0, 1.0))
