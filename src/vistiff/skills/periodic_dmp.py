"""Periodic dynamic movement primitives with batch and recursive learning (Peternel et al. 2018).

Eqs. (1)-(9) of the teleoperation paper, per degree of freedom:

    ḃ = Ω(α(β(−a) − b) + f(φ)),   ȧ = Ω b,   φ̇ = Ω,
    f(φ) = Σ ψᵢ wᵢ / Σ ψᵢ,        ψᵢ = exp(h(cos(φ − cᵢ) − 1)).

Written in the phase φ the system does not depend on Ω: changing the speed
leaves the path unchanged, and Ω = 0 stops it where it is.
"""

from __future__ import annotations

import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff.errors import InvalidArgumentError
from vistiff.skills import _validate


class PeriodicDMP:
    """A periodic DMP over ``n_dims`` channels (positions, stiffness, …).

    Parameters
    ----------
    n_dims : int
        Number of channels.
    n_kernels : int
        Gaussian kernels N per channel (the paper uses 50).
    alpha, beta : float
        Gains of the transformation system (α = 8, β = 2 as in Gams et al. 2009,
        critically damped for α = 4β).
    width : float, optional
        Kernel width h; default 2.5 N (Petrič et al. 2011).
    forgetting : float
        Forgetting factor λ of the recursive least squares (paper: 0.99995).
    """

    def __init__(self, n_dims: int, n_kernels: int = 50, alpha: float = 8.0, beta: float = 2.0,
                 width: float | None = None, forgetting: float = 0.99995) -> None:
        if isinstance(n_dims, bool) or not isinstance(n_dims, int) or n_dims < 1:
            raise InvalidArgumentError(f"n_dims must be a positive integer, got {n_dims!r}")
        if isinstance(n_kernels, bool) or not isinstance(n_kernels, int) or n_kernels < 2:
            raise InvalidArgumentError(f"n_kernels must be an integer ≥ 2, got {n_kernels!r}")
        self.n_dims, self.n_kernels = n_dims, n_kernels
        self.alpha = finite_scalar("alpha", alpha, 0.0, np.inf, low_open=True)
        self.beta = finite_scalar("beta", beta, 0.0, np.inf, low_open=True)
        self.h = (2.5 * n_kernels if width is None
                  else finite_scalar("width", width, 0.0, np.inf, low_open=True))
        self.forgetting = finite_scalar("forgetting", forgetting, 0.0, 1.0, low_open=True)
        self.centers = np.linspace(0.0, 2 * np.pi, n_kernels, endpoint=False)
        self.weights = np.zeros((n_kernels, n_dims))
        self.P = np.ones((n_kernels, n_dims))
        self.phase = 0.0
        self.a = np.zeros(n_dims)
        self.b = np.zeros(n_dims)
        self._start: tuple[np.ndarray, np.ndarray] | None = None
        self._start_phase = 0.0

    # ------------------------------------------------------------------ model
    def kernels(self, phase: float | np.ndarray) -> np.ndarray:
        """Kernel activations ψ, shape (N,) for a scalar phase or (T, N) for (T,)."""
        phi = np.asarray(phase, dtype=np.float64)
        return np.exp(self.h * (np.cos(phi[..., None] - self.centers) - 1.0))

    def forcing(self, phase: float | np.ndarray) -> np.ndarray:
        """Shape function f(φ): (n_dims,) or (T, n_dims)."""
        psi = self.kernels(phase)
        return (psi @ self.weights) / psi.sum(axis=-1, keepdims=True)

    def _target(self, y: np.ndarray, yd: np.ndarray, ydd: np.ndarray, omega: float) -> np.ndarray:
        """Eq. (5): f_d = ÿ/Ω² − α(β(−y) − ẏ/Ω)."""
        return ydd / omega**2 - self.alpha * (self.beta * (-y) - yd / omega)

    # ------------------------------------------------------------------ learning
    def fit(self, t: np.ndarray, y: np.ndarray, period: float) -> PeriodicDMP:
        """Batch fit (locally weighted regression) to one or more periods of a demonstration.

        Parameters
        ----------
        t : (T,) array
            Time stamps, s, strictly increasing.
        y : (T, n_dims) array
            Samples (any unit; each channel independently).
        period : float
            Period of the demonstration, s (> 0); the phase is 2πt/period.
        """
        t, y = _validate.demo(t, y, self.n_dims)
        period = finite_scalar("period", period, 0.0, np.inf, low_open=True)
        omega = 2 * np.pi / period
        yd = np.gradient(y, t, axis=0)
        ydd = np.gradient(yd, t, axis=0)
        fd = self._target(y, yd, ydd, omega)
        psi = self.kernels(omega * (t - t[0]))  # (T, N)
        self.weights = (psi.T @ fd) / psi.sum(axis=0)[:, None]
        self._start = (y[0].copy(), yd[0] / omega)
        self._start_phase = 0.0
        return self

    def update(self, phase: float, y: np.ndarray, yd: np.ndarray, ydd: np.ndarray,
               omega: float) -> None:
        """One recursive-least-squares step with forgetting (eqs. 6-8), per kernel and channel.

        Parameters
        ----------
        phase : float
            Phase φ of the sample, rad.
        y, yd, ydd : (n_dims,) arrays
            Demonstrated value and its first and second time derivatives.
        omega : float
            Frequency Ω of the demonstration, rad/s (> 0).
        """
        omega = finite_scalar("omega", omega, 0.0, np.inf, low_open=True)
        phase = finite_scalar("phase", phase)
        y = finite_array("y", y, ((self.n_dims,),))
        yd = finite_array("yd", yd, ((self.n_dims,),))
        ydd = finite_array("ydd", ydd, ((self.n_dims,),))
        fd = self._target(y, yd, ydd, omega)
        psi = self.kernels(phase)[:, None]  # (N, 1)
        lam, r = self.forgetting, 1.0
        P = self.P
        P[:] = (P - (P * P * r * r) / (lam / np.maximum(psi, 1e-300) + P * r * r)) / lam
        self.weights += psi * P * r * (fd - self.weights * r)
        if self._start is None:
            self._start = (y.copy(), yd / omega)
            self._start_phase = phase % (2 * np.pi)

    # ------------------------------------------------------------------ execution
    def reset(self, y0: np.ndarray | None = None, yd0: np.ndarray | None = None,
              phase: float | None = None) -> None:
        """Set the state: value ``y0``, velocity ``yd0`` (per unit phase), phase φ.

        Defaults: the first learned sample and its phase (0 after :meth:`fit`).
        """
        if y0 is None:
            if self._start is None:
                raise InvalidArgumentError("reset needs y0 before the DMP has learned anything")
            self.a, self.b = self._start[0].copy(), self._start[1].copy()
            default_phase = self._start_phase
        else:
            self.a = finite_array("y0", y0, ((self.n_dims,),))
            self.b = (np.zeros(self.n_dims) if yd0 is None
                      else finite_array("yd0", yd0, ((self.n_dims,),)))
            default_phase = 0.0
        self.phase = default_phase if phase is None else finite_scalar("phase", phase)

    def step(self, dt: float, omega: float) -> np.ndarray:
        """Advance by ``dt`` s at frequency ``omega`` (rad/s, ≥ 0); return the value (n_dims,).

        Integrates in the phase (Δφ = Ω dt, sub-steps of at most 2 mrad), so
        the path does not depend on Ω, and Ω = 0 holds the current value.
        """
        if omega < 0.0 or not np.isfinite(omega) or not np.isfinite(dt) or dt < 0.0:
            raise InvalidArgumentError(
                f"dt and omega must be finite and non-negative, got dt={dt}, omega={omega}")
        dphi = omega * dt
        if dphi > 2 * np.pi:
            raise InvalidArgumentError(
                f"one step may advance at most one cycle (dt·omega ≤ 2π), got {dphi:.3g} rad")
        if dphi > 0.0:
            n = int(np.ceil(dphi / 0.002))
            sub = dphi / n
            for _ in range(n):
                f = self.forcing(self.phase)
                self.b += sub * (self.alpha * (self.beta * (-self.a) - self.b) + f)
                self.a += sub * self.b
                self.phase += sub
        return self.a.copy()

    def rollout(self, t: np.ndarray, period: float) -> np.ndarray:
        """Reset to the learned start and integrate over ``t`` (T,) at ``period``; (T, n_dims)."""
        t = finite_array("t", t, (np.shape(t),))
        period = finite_scalar("period", period, 0.0, np.inf, low_open=True)
        if t.ndim != 1 or t.size < 1:
            raise InvalidArgumentError("t must be a non-empty 1-D array")
        self.reset()
        omega = 2 * np.pi / period
        out = np.empty((t.size, self.n_dims))
        out[0] = self.a
        for i in range(1, t.size):
            out[i] = self.step(t[i] - t[i - 1], omega)
        return out
