"""The one contract every DMP in vistiff follows: ``fit`` / ``reset`` / ``step`` / ``rollout``.

Modelled on the ``movement_primitives`` library (``imitate`` / ``reset`` /
``step`` / ``open_loop``):

* ``fit(t, y, ...)`` learns a demonstration (T samples of ``n_dims`` channels at
  time stamps ``t`` in s) and returns the DMP itself;
* ``reset(...)`` puts the state at a start and returns its value (n_dims,);
* ``step(dt, ...)`` integrates ``dt`` s and returns the new value (n_dims,): what a
  player calls once per control tick;
* ``rollout(t, ...)`` is exactly ``reset`` followed by one ``step`` per interval
  of ``t``, so an open-loop rollout and a closed-loop player see the same numbers.

Rates: a periodic DMP's speed is always its angular frequency Ω in rad/s
(``omega``): Ω = 0 is a stop, and the phase φ (rad) advances by Ω·dt. Where an
older call spelled the rate as a period T in s (``PeriodicDMP.fit`` and
``rollout``), ``period`` still works as an alias, Ω = 2π/T. A discrete DMP's
speed is fixed by its time constant τ, the demonstration's duration in s.

Integration: each DMP integrates with explicit (semi-implicit) Euler in equal
sub-steps no larger than its ``integration_step``, set at construction: rad of
phase for the periodic DMP (so the path does not depend on Ω), s of time for the
discrete one.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any, Self

import numpy as np

from vistiff._checks import finite_scalar, positive_int


class DMP(ABC):
    """Abstract base of every vistiff DMP (periodic and discrete): the contract above.

    Parameters
    ----------
    n_dims : int
        Number of channels (≥ 1).
    n_kernels : int
        Basis functions per channel (≥ 2).
    integration_step : float
        Largest Euler sub-step (> 0); its unit is the subclass's (rad or s).
    """

    def __init__(self, n_dims: int, n_kernels: int, integration_step: float) -> None:
        self.n_dims = positive_int("n_dims", n_dims)
        self.n_kernels = positive_int("n_kernels", n_kernels, minimum=2)
        self.integration_step = finite_scalar("integration_step", integration_step, 0.0,
                                              np.inf, low_open=True)

    @abstractmethod
    def fit(self, t: np.ndarray, y: np.ndarray, *args: Any, **kwargs: Any) -> Self:
        """Learn the demonstration ``y`` (T, n_dims) at time stamps ``t`` (T,), s; return self."""

    @abstractmethod
    def reset(self, *args: Any, **kwargs: Any) -> np.ndarray:
        """Put the state at its start; return the start value (n_dims,)."""

    @abstractmethod
    def step(self, dt: float, *args: Any, **kwargs: Any) -> np.ndarray:
        """Integrate ``dt`` s (≥ 0) from the current state; return the new value (n_dims,)."""

    @abstractmethod
    def rollout(self, t: np.ndarray, *args: Any, **kwargs: Any) -> np.ndarray:
        """``reset`` then one ``step`` per interval of ``t`` (T,), s; the values (T, n_dims)."""

    def _play(self, t: np.ndarray, start: np.ndarray, **step_args: Any) -> np.ndarray:
        """Values at ``t`` (T,): ``start`` (n_dims,) at ``t[0]``, then one :meth:`step` each.

        The caller has validated ``t`` and reset the state to ``start``.
        """
        out = np.empty((t.size, self.n_dims))
        out[0] = start
        for i in range(1, t.size):
            out[i] = self.step(t[i] - t[i - 1], **step_args)
        return out
