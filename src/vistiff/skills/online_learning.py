"""Learn a periodic DMP online, cycle by cycle, with recursive least squares (paper eqs. 6-8).

Samples arrive during the demonstration. When the demonstrator marks the end of
a cycle, that cycle's samples are normalised to phase (φ = 2π(t − t_start)/T_c
for the cycle's own duration T_c, so cycles of different tempo overlay), their
derivatives taken with a Savitzky-Golay filter (the tremor and motor noise are
not differentiated raw), and fed in order to :meth:`PeriodicDMP.update`.
"""

from __future__ import annotations

import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff.errors import InvalidArgumentError
from vistiff.skills.periodic_dmp import PeriodicDMP


class OnlineCycleLearner:
    """Feeds a :class:`PeriodicDMP` by RLS as the demonstration's cycles complete.

    Parameters
    ----------
    dmp : PeriodicDMP
        The DMP to learn (its weights are updated in place).
    period : float
        Nominal period, s: every cycle is learned at Ω = 2π/period after the
        phase normalisation, so Ω of the DMP is this rate.
    smoothing : float
        Savitzky-Golay window, s (> 0): well above the tremor's period.
    prior_variance : float
        Initial RLS covariance P₀ per kernel and channel (> 0). Large means an
        uninformative prior: the weights start at 0, and with P₀ = 1 the first
        cycles stay shrunk towards 0 by about 1/(1 + Σψ), several mm for an
        absolute position.
    """

    def __init__(self, dmp: PeriodicDMP, period: float, smoothing: float = 0.3,
                 prior_variance: float = 1e6) -> None:
        self.dmp = dmp
        dmp.P[:] = finite_scalar("prior_variance", prior_variance, 0.0, np.inf, low_open=True)
        self.period = finite_scalar("period", period, 0.0, np.inf, low_open=True)
        self.smoothing = finite_scalar("smoothing", smoothing, 0.0, np.inf, low_open=True)
        self._t: list[float] = []
        self._y: list[np.ndarray] = []
        self.cycles_learned = 0

    def add(self, t: float, y: np.ndarray) -> None:
        """Buffer one sample: time ``t`` s and value ``y`` (n_dims,)."""
        self._t.append(finite_scalar("t", t))
        self._y.append(finite_array("y", y, ((self.dmp.n_dims,),)))

    def end_cycle(self, start: float, end: float) -> None:
        """Learn the buffered samples in [``start``, ``end``) s as one cycle; drop older ones."""
        t, y = np.asarray(self._t), np.asarray(self._y)
        sel = (t >= start) & (t < end)
        if sel.sum() < 10:
            raise InvalidArgumentError(
                f"the cycle [{start:.3f}, {end:.3f}) s holds {int(sel.sum())} samples; "
                "at least 10 are needed")
        t, y = t[sel], y[sel]
        # Phase-normalised time: the cycle stretched onto the nominal period.
        tau = (t - start) * self.period / (end - start)
        step = float(np.median(np.diff(tau)))
        window = min(max(5, int(round(self.smoothing / step))), len(tau))
        window -= 1 - window % 2  # savgol needs an odd window
        from scipy.signal import savgol_filter  # about 1 s of `import vistiff` otherwise

        ys = savgol_filter(y, window, 3, axis=0, mode="interp")
        yd = savgol_filter(y, window, 3, deriv=1, delta=step, axis=0, mode="interp")
        ydd = savgol_filter(y, window, 3, deriv=2, delta=step, axis=0, mode="interp")
        omega = 2 * np.pi / self.period
        for i in range(len(tau)):
            self.dmp.update(omega * tau[i], ys[i], yd[i], ydd[i], omega)
        keep = np.asarray(self._t) >= end
        self._t = [v for v, k in zip(self._t, keep, strict=True) if k]
        self._y = [v for v, k in zip(self._y, keep, strict=True) if k]
        self.cycles_learned += 1
