"""Per-step metric accumulation, compiled so it can run at every physics step."""

from __future__ import annotations

import numpy as np
from numba import njit

# Layout of the accumulator: peak |F|, Σ|F|, steps, Σ|e_pos|, peak |e_pos|, Σ|τ·q̇|·dt.
PEAK_F, SUM_F, STEPS, SUM_E, PEAK_E, ENERGY = 0, 1, 2, 3, 4, 5
ACC_SIZE = 6


@njit(cache=True)
def accumulate(cfrc_ext: np.ndarray, bodies: np.ndarray, err: np.ndarray, tau: np.ndarray,
               qdot: np.ndarray, dt: float, acc: np.ndarray) -> None:
    """Add one step to ``acc``: external force on the tool (N), position error (m), energy (J).

    ``cfrc_ext`` is MuJoCo's (nbody, 6) com-based external wrench (torque, force);
    the force part summed over ``bodies`` (the tool under the F/T sensor) is what
    a load-compensated sensor reads.
    """
    fx = fy = fz = 0.0
    for b in bodies:
        fx += cfrc_ext[b, 3]
        fy += cfrc_ext[b, 4]
        fz += cfrc_ext[b, 5]
    f = np.sqrt(fx * fx + fy * fy + fz * fz)
    acc[PEAK_F] = max(acc[PEAK_F], f)
    acc[SUM_F] += f
    acc[STEPS] += 1.0
    e = np.sqrt(err[0] * err[0] + err[1] * err[1] + err[2] * err[2])
    acc[SUM_E] += e
    acc[PEAK_E] = max(acc[PEAK_E], e)
    power = 0.0
    for i in range(tau.shape[0]):
        power += abs(tau[i] * qdot[i])
    acc[ENERGY] += power * dt
