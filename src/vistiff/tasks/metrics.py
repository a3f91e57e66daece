"""Per-step metric accumulation, compiled so that it can run at every physics step."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from vistiff._layout import Layout

METER = Layout("meter", (
    ("peak_force", 1, "largest external force magnitude at the F/T sensor, N"),
    ("sum_force", 1, "Σ external force magnitude over steps, N"),
    ("steps", 1, "physics steps accumulated"),
    ("sum_error", 1, "Σ TCP position error magnitude over steps, m"),
    ("peak_error", 1, "largest TCP position error magnitude, m"),
    ("energy", 1, "controller energy ∫ Σ|τᵢ q̇ᵢ| dt, J"),
))
_AT = METER.at


class MeterArgs(NamedTuple):
    """What :func:`accumulate` reads each step, built once per simulation.

    Attributes
    ----------
    cfrc_ext : (nbody, 6)
        MuJoCo's com-based external wrench per body (torque, force).
    load_bodies : (n,) int
        Bodies at and below the F/T sensor.
    error : (6,)
        The controller's last pose error (read-only view), m then rad.
    tau, qdot : (7,)
        Views of the arm's commanded torques (Nm) and joint velocities (rad/s).
    dt : float
        Physics step, s.
    acc : (METER.size,)
        The accumulator, laid out by :data:`METER`.
    """

    cfrc_ext: np.ndarray
    load_bodies: np.ndarray
    error: np.ndarray
    tau: np.ndarray
    qdot: np.ndarray
    dt: float
    acc: np.ndarray


@njit(cache=True)
def accumulate(m: MeterArgs) -> None:
    """Add one step to ``m.acc``: external force on the tool (N), position error (m), energy (J).

    The force part of ``cfrc_ext`` summed over the load bodies (the tool under the F/T
    sensor) is what a load-compensated sensor reads.
    """
    acc, cfrc_ext, err = m.acc, m.cfrc_ext, m.error
    fx = fy = fz = 0.0
    for b in m.load_bodies:
        fx += cfrc_ext[b, 3]
        fy += cfrc_ext[b, 4]
        fz += cfrc_ext[b, 5]
    f = np.sqrt(fx * fx + fy * fy + fz * fz)
    acc[_AT.peak_force] = max(acc[_AT.peak_force], f)
    acc[_AT.sum_force] += f
    acc[_AT.steps] += 1.0
    e = np.sqrt(err[0] * err[0] + err[1] * err[1] + err[2] * err[2])
    acc[_AT.sum_error] += e
    acc[_AT.peak_error] = max(acc[_AT.peak_error], e)
    power = 0.0
    for i in range(m.tau.shape[0]):
        power += abs(m.tau[i] * m.qdot[i])
    acc[_AT.energy] += power * m.dt


def summary(acc: np.ndarray, dt: float, peak_object_force: float) -> dict[str, float]:
    """The meter's metrics: peak and mean force (N), impulse (N s), tracking error (m), energy (J).

    ``peak_object_force`` (N), sampled elsewhere at the logic rate, is passed through.
    """
    n = max(acc[_AT.steps], 1.0)
    return {
        "peak_force": float(acc[_AT.peak_force]),
        "mean_force": float(acc[_AT.sum_force] / n),
        "impulse": float(acc[_AT.sum_force] * dt),
        "peak_object_force": float(peak_object_force),
        "peak_tracking_error": float(acc[_AT.peak_error]),
        "mean_tracking_error": float(acc[_AT.sum_error] / n),
        "controller_energy": float(acc[_AT.energy]),
    }
