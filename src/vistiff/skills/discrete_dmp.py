"""Point-to-point dynamic movement primitives (Ijspeert et al. 2013)."""

from __future__ import annotations

import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff.errors import InvalidArgumentError
from vistiff.skills import _validate
from vistiff.skills.dmp import DMP


class DiscreteDMP(DMP):
    """A discrete DMP: τż = α_z(β_z(g − y) − z) + f(x)·x·(g − y₀), τẏ = z, τẋ = −α_x x.

    Follows the :class:`~vistiff.skills.dmp.DMP` contract; its time constant τ is
    the demonstration's duration, s.

    Parameters
    ----------
    n_dims : int
        Number of channels.
    n_kernels : int
        Gaussian kernels per channel, ≥ 2.
    alpha_z, beta_z, alpha_x : float
        Gains; α_z = 4β_z gives a critically damped spring towards the goal.
    integration_step : float
        Largest Euler sub-step, s (> 0; default 0.001).

    Attributes
    ----------
    y0, goal : (n_dims,) arrays
        Start and goal of the demonstration: the defaults of :meth:`reset`.
    duration : float
        τ, the demonstration's duration, s.
    y, z : (n_dims,) arrays
        State: position and scaled velocity z = τẏ.
    x : float
        State: canonical phase, 1 at the start, decaying towards 0.
    """

    def __init__(self, n_dims: int, n_kernels: int = 50, alpha_z: float = 25.0,
                 beta_z: float = 6.25, alpha_x: float = 4.0,
                 integration_step: float = 0.001) -> None:
        super().__init__(n_dims, n_kernels, integration_step)
        n_dims, n_kernels = self.n_dims, self.n_kernels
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
        self.reset()

    def _psi(self, x: np.ndarray) -> np.ndarray:
        return np.exp(-self.widths * (x[..., None] - self.centers) ** 2)

    def _scale(self, y0: np.ndarray, goal: np.ndarray) -> np.ndarray:
        # Amplitude scaling (g − y₀); a channel that does not move keeps scale 1 so its
        # shape is still reproduced (Ijspeert et al. 2013, §2.1.4).
        s = goal - y0
        return np.where(np.abs(s) > 1e-9, s, 1.0)

    def fit(self, t: np.ndarray, y: np.ndarray) -> DiscreteDMP:
        """Learn the demonstration ``y`` (T, n_dims) over time stamps ``t`` (T,), s.

        Sets :attr:`y0`, :attr:`goal` and :attr:`duration`; the state is left as
        it was until the next :meth:`reset`.
        """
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

    def reset(self, start: np.ndarray | None = None,
              goal: np.ndarray | None = None) -> np.ndarray:
        """Start a movement from ``start`` to ``goal`` (n_dims,) each; defaults: the demo's.

        The state becomes y = ``start``, z = 0, x = 1.

        Returns
        -------
        (n_dims,) array
            The start position.
        """
        y0 = self.y0 if start is None else finite_array("start", start, ((self.n_dims,),))
        self._run_goal = self.goal if goal is None else finite_array(
            "goal", goal, ((self.n_dims,),))
        self._run_scale = self._scale(y0, self._run_goal)
        self.y, self.z, self.x = y0.copy(), np.zeros(self.n_dims), 1.0
        return self.y.copy()

    def step(self, dt: float) -> np.ndarray:
        """Integrate ``dt`` s (≥ 0) in sub-steps of at most ``integration_step`` s.

        Returns
        -------
        (n_dims,) array
            The new position.
        """
        dt = finite_scalar("dt", dt, 0.0)
        n_sub = max(1, int(np.ceil(dt / self.integration_step)))
        h = dt / n_sub
        tau, g, scale = self.duration, self._run_goal, self._run_scale
        y, z = self.y, self.z
        for _ in range(n_sub):
            psi = self._psi(np.asarray(self.x))
            f = (psi @ self.weights) / max(psi.sum(), 1e-12) * self.x * scale
            z += h / tau * (self.alpha_z * (self.beta_z * (g - y) - z) + f)
            y += h / tau * z
            self.x += h / tau * (-self.alpha_x * self.x)
        return y.copy()

    def rollout(self, t: np.ndarray, start: np.ndarray | None = None,
                goal: np.ndarray | None = None) -> np.ndarray:
        """:meth:`reset` to ``start``/``goal``, then :meth:`step` over ``t`` (T,), s; (T, n_dims).

        The time scale τ is the demonstration's duration; a ``t`` longer than
        it lets the system settle on the goal.
        """
        t = finite_array("t", t, (np.shape(t),))
        if t.ndim != 1 or t.size < 1 or np.any(np.diff(t) <= 0):
            raise InvalidArgumentError("t must be a non-empty, strictly increasing 1-D array")
        return self._play(t, self.reset(start, goal))
