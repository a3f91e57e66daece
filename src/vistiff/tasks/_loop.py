"""The compiled physics + control loop behind :meth:`vistiff.tasks.Physics.step`."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from numba import njit, typeof, types

from vistiff import _mjlib
from vistiff.control import KernelArgs, impedance_tick
from vistiff.tasks.metrics import MeterArgs, accumulate

AVAILABLE = _mjlib.AVAILABLE

if AVAILABLE:
    _step1, _step2 = _mjlib.mj_step1, _mjlib.mj_step2
    _jac_site, _solve_m = _mjlib.mj_jacSite, _mjlib.mj_solveM

    # Not cached on disk: numba cannot cache functions that call ctypes pointers.
    @njit(cache=False)
    def run_steps(model: int, data: int, ctrl: KernelArgs, meter: MeterArgs, n: int) -> None:
        """``n`` × (mj_step1, Jacobian, impedance tick, mj_step2, meter), no Python in between.

        ``model`` and ``data`` are the MjModel and MjData addresses; ``ctrl`` is the
        controller's :attr:`~vistiff.control.CartesianImpedance.kernel_args`.
        """
        jacp = ctrl.jac.ctypes.data
        jacr = jacp + 3 * ctrl.jac.shape[1] * 8
        jm = ctrl.jminv.ctypes.data
        for _ in range(n):
            _step1(model, data)
            _jac_site(model, data, jacp, jacr, ctrl.tcp_site)
            if ctrl.inertial:
                _solve_m(model, data, jm, jacp, 6)
            impedance_tick(ctrl)
            _step2(model, data)
            accumulate(meter)


def bind(model: int, data: int, ctrl: KernelArgs, meter: MeterArgs) -> Callable[[int], None]:
    """:func:`run_steps` compiled for these arguments, as a function of ``n`` alone.

    Calling the compiled entry point directly skips numba's per-call type dispatch,
    which for tuple arguments costs more (~2.5 µs) than the unboxing itself.
    """
    args = (model, data, ctrl, meter)
    entry = run_steps.compile((*(typeof(a) for a in args), types.int64))
    return partial(entry, *args)
