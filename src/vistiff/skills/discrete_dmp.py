"""Point-to-point dynamic movement primitives (Ijspeert et al. 2013)."""

from __future__ import annotations

import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff.errors import InvalidArgumentError
from vistiff.skills import _validate


class DiscreteDMP:
    """A discrete DMP: τż = α_z(β_z(g − y) − z) + f(x)·x·(g − y₀), τẏ = z, τẋ = −α_x x.

    Parameters
    ----------
    n_dims : int
        Number of channels.
    n_kernels : int
        Gaussian kernels per channel.
    alpha_z, beta_z, alpha_x : float
        Gains; α_z = 4β_z gives a critically damped spring towards the goal.
    """

    def __init__(self, n_dims: int, n_kernels: int = 50, alpha_z: float = 25.0,
                 beta_z: float = 6.25, alpha_x: float = 4.0) -> None:
        if isinstance(n_dims, bool) or not isinstance(n_dims, int) or n_dims < 1:
            raise InvalidArgumentError(f"n_dims must be a positive integer, got {n_dims!r}")
        if isinstance(n_kernels, bool) or not isinstance(n_kernels, int) or n_kernels < 2:
            raise InvalidArgumentError(f"n_kernels must be an integer ≥ 2, got {n_kernels!r}")
        self.n_dims, self.n_kernels = n_dims, n_kernels
        self.alpha_z = finite_scalar("alpha_z", alpha_z, 0.0, np.inf, low_open=True)
        self.beta_z = finite_scalar("beta_z", beta_z, 0.0, np.inf, low_open=True)
        self.alpha_x = finite_scalar("alpha_x", alpha_x, 0.0, np.inf, low_open=True)
        self.centers = np.exp(-self.alpha_x * np.linspace(0.0, 1.0, n_kernels))
        spacing = np.diff(self.centers)
        self.widths = 1.0 / np.concatenate((spacing, spacing[-1:])) ** 2
        self.weights = np.zeros((n_kernels, n_dims))
        self.y0 = np.zeros(n_dims)
        self.goal = np.zeros(n_dims)
        self.duration = 1.0

    def _psi(self, x: np.ndarray) -> np.ndarray:
        return np.exp(-self.widths * (x[..., None] - self.centers) ** 2)

    def _scale(self, y0: np.ndarray, goal: np.ndarray) -> np.ndarray:
        # Amplitude scaling (g − y₀); a channel that does not move keeps scale 1 so its
        # shape is still reproduced (Ijspeert et al. 2013, §2.1.4).
        s = goal - y0
        return np.where(np.abs(s) > 1e-9, s, 1.0)

    def fit(self, t: np.ndarray, y: np.ndarray) -> DiscreteDMP:
        """Learn the demonstration ``y`` (T, n_dims) over time stamps ``t`` (T,), s."""
        t, y = _validate.demo(t, y, self.n_dims)
        tau = t[-1] - t[0]
        s = (t - t[0]) / tau
        yd = np.gradient(y, t, axis=0) * tau
        ydd = np.gradient(yd, t, axis=0) * tau
        self.y0, self.goal, self.duration = y[0].copy(), y[-1].copy(), float(tau)
        x = np.exp(-self.alpha_x * s)
        scale = self._scale(self.y0, self.goal)
        fd = (ydd - self.alpha_z * (self.beta_z * (self.goal - y) - yd)) / scale
        psi = self._psi(x)  # (T, N)
        xs = x[:, None]
        num = (psi * xs).T @ fd
        den = (psi * xs * xs).sum(axis=0)[:, None]
        self.weights = num / np.maximum(den, 1e-12)
        return self

    def rollout(self, t: np.ndarray, start: np.ndarray | None = None,
                goal: np.ndarray | None = None) -> np.ndarray:
        """Integrate over ``t`` (T,) from ``start`` to ``goal`` (defaults: the demo's); (T, n_dims).

        The time scale τ is the demonstration's duration; a ``t`` longer than
        it lets the system settle on the goal.
        """
        t = finite_array("t", t, (np.shape(t),))
        if t.ndim != 1 or t.size < 1 or np.any(np.diff(t) <= 0):
            raise InvalidArgumentError("t must be a non-empty, strictly increasing 1-D array")
        y0 = self.y0 if start is None else finite_array("start", start, ((self.n_dims,),))
        g = self.goal if goal is None else finite_array("goal", goal, ((self.n_dims,),))
        tau = self.duration
        scale = self._scale(y0, g)
        y, z, x = y0.copy(), np.zeros(self.n_dims), 1.0
        out = np.empty((t.size, self.n_dims))
        out[0] = y
        for i in range(1, t.size):
            dt = t[i] - t[i - 1]
            n_sub = max(1, int(np.ceil(dt / 0.001)))
            h = dt / n_sub
            for _ in range(n_sub):
                psi = self._psi(np.asarray(x))
                f = (psi @ self.weights) / max(psi.sum(), 1e-12) * x * scale
                z += h / tau * (self.alpha_z * (self.beta_z * (g - y) - z) + f)
                y += h / tau * z
                x += h / tau * (-self.alpha_x * x)
            out[i] = y
        return out
