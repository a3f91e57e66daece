"""The compiled physics + control loop behind :meth:`vistiff.tasks.Task.step`."""

from __future__ import annotations

import numpy as np
from numba import njit

from vistiff import _mjlib
from vistiff.control import _kernel as kn
from vistiff.tasks import metrics as M

AVAILABLE = _mjlib.AVAILABLE

if AVAILABLE:
    _step1, _step2 = _mjlib.mj_step1, _mjlib.mj_step2
    _jac_site, _solve_m = _mjlib.mj_jacSite, _mjlib.mj_solveM

    # Not cached on disk: numba cannot cache functions that call ctypes pointers.
    @njit(cache=False)
    def run_steps(
        n: int, model: int, data: int, site: int, inertial: bool, p: np.ndarray,
        rmat: np.ndarray, jac: np.ndarray, jminv: np.ndarray, d0: int, q: np.ndarray,
        qdot: np.ndarray, bias: np.ndarray, tau: np.ndarray, s: np.ndarray, prm: np.ndarray,
        mats: np.ndarray, tau_max: np.ndarray, tmp: np.ndarray, cfrc_ext: np.ndarray,
        bodies: np.ndarray, dt: float, acc: np.ndarray,
    ) -> None:
        """``n`` × (mj_step1, Jacobian, impedance tick, mj_step2, metrics), no Python in between.

        ``model``/``data`` are the MjModel/MjData addresses; ``p`` … ``tmp`` are the
        controller's tick arguments in their order (``CartesianImpedance._tick_args``).
        """
        jacp = jac.ctypes.data
        jacr = jacp + 3 * jac.shape[1] * 8
        jm = jminv.ctypes.data
        err = s[kn.ERR:kn.ERR + 3]
        for _ in range(n):
            _step1(model, data)
            _jac_site(model, data, jacp, jacr, site)
            if inertial:
                _solve_m(model, data, jm, jacp, 6)
            kn.impedance_tick(p, rmat, jac, jminv, d0, q, qdot, bias, tau, s, prm, mats,
                              tau_max, tmp)
            _step2(model, data)
            M.accumulate(cfrc_ext, bodies, err, tau, qdot, dt, acc)
