"""The compiled physics + control loop behind :meth:`vistiff.tasks.Physics.step`.

The loop calls MuJoCo's C functions through their entry addresses, passed in as
integers (:data:`vistiff._mjlib.ENTRIES`) and called by the two intrinsics below. A
loop calling the ctypes functions themselves would carry this process's addresses as
constants, which numba refuses to cache on disk; then every process compiled it anew,
about 3 s before its first step.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import partial

from llvmlite import ir
from numba import njit, typeof, types
from numba.extending import intrinsic

from vistiff import _mjlib
from vistiff.control import KernelArgs, impedance_tick
from vistiff.control._cache import CACHE
from vistiff.tasks.metrics import MeterArgs, accumulate

AVAILABLE = _mjlib.AVAILABLE
_I64, _I32 = ir.IntType(64), ir.IntType(32)


@intrinsic
def _call_md(typingctx, entry, model, data):
    """``void f(const mjModel*, mjData*)`` at address ``entry`` (mj_step1, mj_step2)."""
    def codegen(context, builder, signature, args):
        fn = builder.inttoptr(args[0], ir.FunctionType(ir.VoidType(), [_I64, _I64]).as_pointer())
        builder.call(fn, list(args[1:]))
        return context.get_dummy_value()
    return types.void(types.int64, types.int64, types.int64), codegen


@intrinsic
def _call_mdxyn(typingctx, entry, model, data, x, y, n):
    """``void f(const mjModel*, mjData*, mjtNum*, mjtNum*, int)`` at address ``entry``
    (mj_jacSite, mj_solveM)."""
    def codegen(context, builder, signature, args):
        fnty = ir.FunctionType(ir.VoidType(), [_I64, _I64, _I64, _I64, _I32])
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        builder.call(fn, [*args[1:5], builder.trunc(args[5], _I32)])
        return context.get_dummy_value()
    return types.void(*(types.int64,) * 6), codegen


@njit(cache=CACHE)
def run_steps(entries: tuple, model: int, data: int, ctrl: KernelArgs, meter: MeterArgs,
              n: int) -> None:
    """``n`` × (mj_step1, Jacobian, impedance tick, mj_step2, meter), no Python in between.

    ``entries`` are the addresses of mj_step1, mj_step2, mj_jacSite and mj_solveM;
    ``model`` and ``data`` the MjModel and MjData addresses; ``ctrl`` is the
    controller's :attr:`~vistiff.control.CartesianImpedance.kernel_args`.
    """
    step1, step2, jac_site, solve_m = entries
    jacp = ctrl.jac.ctypes.data
    jacr = jacp + 3 * ctrl.jac.shape[1] * 8
    jm = ctrl.jminv.ctypes.data
    for _ in range(n):
        _call_md(step1, model, data)
        _call_mdxyn(jac_site, model, data, jacp, jacr, ctrl.tcp_site)
        if ctrl.inertial:
            _call_mdxyn(solve_m, model, data, jm, jacp, 6)
        impedance_tick(ctrl)
        _call_md(step2, model, data)
        accumulate(meter)


def bind(model: int, data: int, ctrl: KernelArgs, meter: MeterArgs) -> Callable[[int], None]:
    """:func:`run_steps` compiled for these arguments, as a function of ``n`` alone.

    Calling the compiled entry point directly skips numba's per-call type dispatch,
    which for tuple arguments costs more (~2.5 µs) than the unboxing itself.
    """
    args = (_mjlib.ENTRIES, model, data, ctrl, meter)
    entry = run_steps.compile((*(typeof(a) for a in args), types.int64))
    return partial(entry, *args)
