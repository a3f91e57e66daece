"""Adaptive stiffness during a primitive (HRL paper): k̇ = β|e| − γE, clipped to the range."""

from __future__ import annotations

import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff.errors import InvalidArgumentError

#: The paper's gains: β in N/m per mm of error per step, γ in N/m per W per step.
BETA = 0.14
GAMMA = 9e-3
#: Millimetres per metre: the law reads the error in mm.
MM_PER_M = 1000.0


class AdaptiveStiffness:
    """Per-axis translational stiffness that grows with tracking error and shrinks with power.

    Per control (atomic) step, k ← clip(k + β|e| − γE, k_min, k_max), with e the position
    error per axis in mm and E = Σ|τᵢ q̇ᵢ| the joint power in W over that step. The
    units are our reading of the paper, which gives none: with e in m, β = 0.14 would move
    k by 0.007 N/m per step at 5 cm of error, i.e. never; with e in mm a primitive that
    stalls 5 cm short stiffens by 7 N/m per 50 ms step, 140 N/m per second.

    Parameters
    ----------
    k_min, k_max : float
        Range, N/m.
    beta, gamma : float
        Gains, N/m per mm of error and N/m per W of power, per step (the paper: 0.14 and
        9e-3).
    """

    def __init__(self, k_min: float, k_max: float, beta: float = BETA,
                 gamma: float = GAMMA) -> None:
        self.k_min = finite_scalar("k_min", k_min, 0.0)
        self.k_max = finite_scalar("k_max", k_max, 0.0)
        if self.k_min > self.k_max:
            raise InvalidArgumentError(f"k_min must not exceed k_max, got {k_min} > {k_max}")
        self.beta = finite_scalar("beta", beta, 0.0)
        self.gamma = finite_scalar("gamma", gamma, 0.0)
        self.k = np.full(3, self.k_min)

    def reset(self, k: np.ndarray) -> None:
        """Start from the policy's stiffness ``k`` (3,) N/m."""
        self.k = np.clip(finite_array("k", k, ((3,),)), self.k_min, self.k_max)

    def adapt(self, error: np.ndarray, power: float) -> np.ndarray:
        """Adapt k over one control step and return it.

        Parameters
        ----------
        error : ndarray, shape (3,)
            Position error to the target over the step, m.
        power : float
            Joint power Σ|τᵢ q̇ᵢ| over the step, W.

        Returns
        -------
        ndarray, shape (3,)
            The new stiffness, N/m (a copy).
        """
        e = np.abs(finite_array("error", error, ((3,),))) * MM_PER_M
        power = finite_scalar("power", power, 0.0)
        self.k = np.clip(self.k + self.beta * e - self.gamma * power, self.k_min, self.k_max)
        return self.k.copy()

    #: Old name of :meth:`adapt`.
    update = adapt
