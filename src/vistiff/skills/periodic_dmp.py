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
from vistiff.skills.dmp import DMP


class PeriodicDMP(DMP):
    """A periodic DMP over ``n_dims`` channels (positions, stiffness, …).

    Follows the :class:`~vistiff.skills.dmp.DMP` contract; its rate is always the
    angular frequency Ω in rad/s (``omega``). ``fit`` and ``rollout`` also take
    the older spelling ``period`` (s, Ω = 2π/period), positionally as before.

    Parameters
    ----------
    n_dims : int
        Number of channels.
    n_kernels : int
        Gaussian kernels N per channel (the paper uses 50), ≥ 2.
    alpha, beta : float
        Gains of the transformation system (α = 8, β = 2 as in Gams et al. 2009,
        critically damped for α = 4β).
    width : float, optional
        Kernel width h; default 2.5 N (Petrič et al. 2011).
    forgetting : float
        Forgetting factor λ of the recursive least squares (paper: 0.99995).
    integration_step : float
        Largest Euler sub-step in phase, rad (> 0; default 0.002). The system is
        integrated in φ, so the path does not depend on Ω.

    Attributes
    ----------
    a, b : (n_dims,) arrays
        State: value and velocity per unit phase (dy/dφ).
    phase : float
        Phase φ, rad (growing; ``phase % 2π`` within the cycle).
    omega : float or None
        Frequency Ω of the latest demonstration learned (``fit`` or ``update``),
        rad/s: the default rate of ``step`` and ``rollout``; None before learning.
    """

    def __init__(self, n_dims: int, n_kernels: int = 50, alpha: float = 8.0, beta: float = 2.0,
                 width: float | None = None, forgetting: float = 0.99995,
                 integration_step: float = 0.002) -> None:
        super().__init__(n_dims, n_kernels, integration_step)
        n_dims, n_kernels = self.n_dims, self.n_kernels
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
        self.omega: float | None = None
        self._start: tuple[np.ndarray, np.ndarray] | None = None
        self._start_phase = 0.0

    def _rate(self, what: str, period: float | None, omega: float | None) -> float:
        """Ω in rad/s from ``omega`` or its alias ``period`` (s); the learned Ω if neither."""
        if period is not None and omega is not None:
            raise InvalidArgumentError(
                f"{what} takes omega (rad/s) or period (s), not both: "
                f"got omega={omega!r}, period={period!r}")
        if omega is not None:
            return finite_scalar("omega", omega, 0.0, np.inf, low_open=True)
        if period is not None:
            return 2 * np.pi / finite_scalar("period", period, 0.0, np.inf, low_open=True)
        if self.omega is None:
            raise InvalidArgumentError(
                f"{what} needs omega (rad/s, > 0) before the DMP has learned a rate, got None")
        return self.omega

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
    def fit(self, t: np.ndarray, y: np.ndarray, period: float | None = None, *,
            omega: float | None = None) -> PeriodicDMP:
        """Batch fit (locally weighted regression) to one or more periods of a demonstration.

        Parameters
        ----------
        t : (T,) array
            Time stamps, s, strictly increasing.
        y : (T, n_dims) array
            Samples (any unit; each channel independently).
        period : float, optional
            Alias of ``omega`` kept for older callers: the period, s (> 0), Ω = 2π/period.
        omega : float, optional
            Frequency Ω of the demonstration, rad/s (> 0); the phase is Ω(t − t₀).
            Exactly one of ``omega`` and ``period`` is given.

        Returns
        -------
        PeriodicDMP
            ``self``, with :attr:`omega` set to the demonstration's Ω.
        """
        t, y = _validate.demo(t, y, self.n_dims)
        if period is None and omega is None:
            raise InvalidArgumentError(
                "fit needs the demonstration's rate: omega (rad/s, > 0) or period (s, > 0), "
                "got neither")
        omega = self._rate("fit", period, omega)
        yd = np.gradient(y, t, axis=0)
        ydd = np.gradient(yd, t, axis=0)
        fd = self._target(y, yd, ydd, omega)
        psi = self.kernels(omega * (t - t[0]))  # (T, N)
        self.weights = (psi.T @ fd) / psi.sum(axis=0)[:, None]
        self._start = (y[0].copy(), yd[0] / omega)
        self._start_phase = 0.0
        self.omega = omega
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
            Frequency Ω of the demonstration, rad/s (> 0); becomes :attr:`omega`.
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
        self.omega = omega
        if self._start is None:
            self._start = (y.copy(), yd / omega)
            self._start_phase = phase % (2 * np.pi)

    @property
    def learned_start(self) -> tuple[np.ndarray, np.ndarray, float] | None:
        """Where :meth:`reset` starts by default: value (n_dims,), velocity per unit phase
        dy/dφ (n_dims,) and phase (rad, in [0, 2π)); None before anything was learned."""
        if self._start is None:
            return None
        return self._start[0].copy(), self._start[1].copy(), self._start_phase

    def set_learned_start(self, value: np.ndarray, velocity: np.ndarray, phase: float) -> None:
        """Set :attr:`learned_start` (e.g. when a skill file is read back)."""
        value = finite_array("value", value, ((self.n_dims,),))
        velocity = finite_array("velocity", velocity, ((self.n_dims,),))
        phase = finite_scalar("phase", phase, 0.0, 2 * np.pi)
        if phase == 2 * np.pi:
            raise InvalidArgumentError("phase must be in [0, 2π), got 2π")
        self._start, self._start_phase = (value, velocity), phase

    # ------------------------------------------------------------------ execution
    def reset(self, y0: np.ndarray | None = None, yd0: np.ndarray | None = None,
              phase: float | None = None) -> np.ndarray:
        """Set the state: value ``y0`` (n_dims,), velocity ``yd0`` (n_dims,) per rad, phase φ.

        Defaults: the first learned sample and its phase (0 after :meth:`fit`).

        Returns
        -------
        (n_dims,) array
            The start value.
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
        return self.a.copy()

    def step(self, dt: float, omega: float | None = None) -> np.ndarray:
        """Advance by ``dt`` s at frequency ``omega``.

        Integrates in the phase (Δφ = Ω dt, equal sub-steps of at most
        ``integration_step`` rad), so the path does not depend on Ω.

        Parameters
        ----------
        dt : float
            Time step, s (≥ 0); Ω·dt may not exceed one cycle (2π).
        omega : float, optional
            Frequency Ω, rad/s (≥ 0; 0 holds the current value). Default: the
            learned :attr:`omega`.

        Returns
        -------
        (n_dims,) array
            The new value.
        """
        dt = finite_scalar("dt", dt, 0.0)
        omega = self._rate("step", None, None) if omega is None else finite_scalar(
            "omega", omega, 0.0)
        dphi = omega * dt
        if dphi > 2 * np.pi:
            raise InvalidArgumentError(
                f"one step may advance at most one cycle (dt·omega ≤ 2π), got {dphi:.3g} rad")
        if dphi > 0.0:
            n = int(np.ceil(dphi / self.integration_step))
            sub = dphi / n
            for _ in range(n):
                f = self.forcing(self.phase)
                self.b += sub * (self.alpha * (self.beta * (-self.a) - self.b) + f)
                self.a += sub * self.b
                self.phase += sub
        return self.a.copy()

    def rollout(self, t: np.ndarray, period: float | None = None, *,
                omega: float | None = None) -> np.ndarray:
        """Reset to the learned start and integrate over ``t`` at Ω.

        Parameters
        ----------
        t : (T,) array
            Time stamps, s, non-decreasing.
        period : float, optional
            Alias of ``omega`` kept for older callers: the period, s (> 0).
        omega : float, optional
            Frequency Ω, rad/s (> 0). Default (neither given): the learned :attr:`omega`.

        Returns
        -------
        (T, n_dims) array
            The values at ``t``: the start, then one :meth:`step` per interval.
        """
        t = finite_array("t", t, (np.shape(t),))
        omega = self._rate("rollout", period, omega)
        if t.ndim != 1 or t.size < 1:
            raise InvalidArgumentError("t must be a non-empty 1-D array")
        return self._play(t, self.reset(), omega=omega)
