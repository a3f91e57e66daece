"""What the libfranka-based backends (franky, panda-py) share: the 1 kHz robot clock,
the quaternion order and the external wrench moved to the TCP."""

from __future__ import annotations

import time

import numpy as np

from vistiff.backends.base import Backend
from vistiff.errors import BackendError


def to_xyzw(quat_wxyz: np.ndarray) -> np.ndarray:
    """x-y-z-w quaternion (4,) (libfranka, Eigen) of a w-x-y-z one (vistiff, MuJoCo)."""
    q = np.asarray(quat_wxyz, dtype=float)
    return np.array([q[1], q[2], q[3], q[0]])


def wrench_at_tcp(o_f_ext_hat_k: np.ndarray, o_t_k: np.ndarray,
                  tcp_position: np.ndarray) -> np.ndarray:
    """libfranka's external wrench estimate (6,) with its torque moved from the stiffness
    frame K (pose ``o_t_k`` (4, 4)) to the TCP at ``tcp_position`` (3,) m; N and Nm."""
    wrench = np.asarray(o_f_ext_hat_k, dtype=float).copy()
    wrench[3:] += np.cross(o_t_k[:3, 3] - tcp_position, wrench[:3])
    return wrench


class LibfrankaBackend(Backend):
    """A backend on libfranka's 1 kHz loop; subclasses give ``_clock``,
    ``_raise_if_stopped`` and set ``_timeout`` (s), ``host`` and ``_due``."""

    host: str
    _timeout: float
    _due: float
    #: franky and panda-py raise libfranka's network and control errors as RuntimeError.
    _link_errors = (RuntimeError,)

    @property
    def control_period(self) -> float:
        """libfranka's 1 ms."""
        return 0.001

    def _clock(self) -> float:
        """The robot's own clock, s."""
        raise NotImplementedError

    def _read_time(self) -> float:
        return self._clock()

    def _raise_if_stopped(self) -> None:
        """Raise if the client's control loop ended (a reflex, an error, a lost link)."""
        raise NotImplementedError

    def _wait(self, ticks: int) -> None:
        """Wait until the robot clock reaches the next due time (no catch-up bursts)."""
        now = self._clock()
        self._due = max(self._due + ticks * self.control_period, now - self.control_period)
        deadline = time.monotonic() + self._timeout + ticks * self.control_period
        while now < self._due - 1e-9:
            if time.monotonic() > deadline:
                raise BackendError(f"the robot clock stopped at {now:.3f} s: connection to "
                                   f"{self.host} lost?")
            time.sleep(1e-4)
            now = self._clock()
        self._raise_if_stopped()
