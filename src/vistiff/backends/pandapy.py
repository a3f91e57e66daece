"""A real Panda through panda-py (PyPI ``panda-python``), as a :class:`Backend`.

``pip install 'vistiff[pandapy]'``. The Commands go to panda-py's Cartesian impedance
controller, ``panda_py.controllers.CartesianImpedance`` (its ``set_control``,
``set_impedance`` and ``set_damping_ratio``), which panda-py runs in its own 1 kHz
libfranka torque loop (``Panda.start_controller``).

Conventions (vistiff ↔ panda-py), as in :class:`~vistiff.backends.franky.FrankyBackend`:

- quaternions: vistiff w-x-y-z, panda-py x-y-z-w (Eigen's coefficient order);
- frames: libfranka's end-effector frame ``EE`` is made vistiff's TCP. On connecting the
  backend sets ``NE_T_EE`` (``libfranka.Robot.set_ee``) so that ``F_T_EE`` = ``tcp``
  (default :data:`~vistiff.backends.franky.HAND_TCP`), so panda-py's pose, Jacobian and
  stiffness all refer to the TCP;
- stiffness: base frame, **diagonal only**. panda-py computes its damping element-wise,
  ``D_ii = 2 ζ √K_ii``, which is the matrix square root only for a diagonal K: a
  non-diagonal stiffness would be paired with a damping of other principal axes, so it
  is refused (:class:`~vistiff.errors.UnsupportedCommandError`), never diagonalised;
- ``damping_ratio``: ``set_damping_ratio`` (for a diagonal K, vistiff's unit-mass
  design ``D = 2ζ√K``);
- wrench: ``O_F_ext_hat_K``, its torque moved from the stiffness frame K to the TCP.

Refused, never dropped: a non-diagonal stiffness, a non-zero feed-forward
``Command.wrench`` (the controller has no wrench input), a non-zero
``Command.velocity`` (``set_control`` takes a pose only) and ``Command.gripper``
(the backend does not drive the gripper).

The pip wheel of panda-py bundles libfranka 0.9.2 (research-interface protocol 5, a
Panda/FER with system version ≥ 4.2.1); an FR3, or franky-sim (protocol 10), needs the
panda-py wheel built for its protocol (panda-py's release archives, see
:data:`PANDA_PY_PROTOCOLS`).
"""

from __future__ import annotations

import logging
import re
from collections.abc import Sequence
from importlib import metadata
from typing import Any

import numpy as np

from vistiff._checks import finite_scalar, stiffness_matrix
from vistiff.backends._libfranka import LibfrankaBackend, to_xyzw, wrench_at_tcp
from vistiff.backends.base import Capabilities, RobotState
from vistiff.backends.franky import (
    FRANKY_MAX_STIFFNESS,
    HAND_TCP,
    START_STIFFNESS,
    column_major,
    transform,
    with_timeout,
)
from vistiff.command import Command
from vistiff.errors import BackendError, InvalidArgumentError, UnsupportedCommandError

logger = logging.getLogger(__name__)

_INSTALL = "pip install 'vistiff[pandapy]'"

#: Research-interface (libfranka network) protocol of each libfranka that panda-py ships
#: a wheel for (panda-py's README): the robot (or simulator) must speak the same one.
PANDA_PY_PROTOCOLS = {"0.7.1": 3, "0.8.0": 4, "0.9.2": 5, "0.13.2": 6, "0.13.6": 7,
                      "0.14.2": 8, "0.17.0": 9, "0.21.3": 10}

#: Substrings of libfranka's errors when client and server protocols differ.
_MISMATCH = ("incorrect object size", "incompatible library version")


def import_panda_py() -> Any:
    """Import panda_py, or raise an ImportError that names the extra to install."""
    try:
        import panda_py
        import panda_py.controllers
        import panda_py.libfranka
    except ImportError as exc:
        raise ImportError(f"the panda-py backend needs panda-py (PyPI panda-python): "
                          f"{_INSTALL}") from exc
    return panda_py


def bundled_libfranka() -> tuple[str | None, int | None]:
    """The libfranka version bundled with the installed panda-py, and its protocol.

    Returns
    -------
    (str or None, int or None)
        E.g. ``("0.9.2", 5)``; None where panda-py or its libfranka is not found, or
        the version is not one of :data:`PANDA_PY_PROTOCOLS`.
    """
    try:
        files = metadata.files("panda-python") or []
    except metadata.PackageNotFoundError:
        return None, None
    for f in files:
        match = re.search(r"libfranka[^/]*\.so\.(\d+\.\d+\.\d+)$", str(f))
        if match:
            return match.group(1), PANDA_PY_PROTOCOLS.get(match.group(1))
    return None, None


def _explain(exc: BaseException, host: str) -> BackendError:
    """A BackendError for a failed connect; a protocol mismatch is spelled out."""
    text = str(exc)
    if any(m in text.lower() for m in _MISMATCH):
        version, protocol = bundled_libfranka()
        return BackendError(
            f"panda-py's bundled libfranka {version} speaks research-interface protocol "
            f"{protocol}; the robot at {host} speaks another ({text.strip()}). Install the "
            "panda-py wheel built for the robot's system version (panda-py's README: "
            "FER ≥ 4.2.1 → libfranka 0.9.2, FR3 ≥ 5.9.0 → 0.21.3), or use --backend franky")
    return BackendError(f"connecting to {host} through panda-py failed: "
                        f"{type(exc).__name__}: {text}")


def pose_of(o_t_ee: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """Position (3,) m and w-x-y-z quaternion (4,) of libfranka's column-major (16,) pose."""
    import mujoco

    mat = np.asarray(o_t_ee, dtype=float).reshape(4, 4, order="F")
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, mat[:3, :3].flatten())
    return mat[:3, 3].copy(), quat


def diagonal_stiffness(k: np.ndarray, current: np.ndarray) -> np.ndarray:
    """(6, 6) diagonal stiffness of a Command's (3,), (6,) or diagonal (6, 6) field.

    A (3,) field keeps the rotational stiffness of ``current`` (6, 6). Raises
    :class:`UnsupportedCommandError` for off-diagonal terms (the base class refuses them
    first; this guards direct use), InvalidArgumentError for negative entries.
    """
    k = np.asarray(k, dtype=float)
    if k.ndim == 2:
        if np.count_nonzero(k - np.diag(np.diag(k))):
            raise UnsupportedCommandError(_NON_DIAGONAL + f": {np.round(k, 3).tolist()}")
        k = np.diag(k)
    return stiffness_matrix("cmd.stiffness", k, current)


_NON_DIAGONAL = ("the panda-py backend realises only a diagonal stiffness: panda-py damps "
                 "element-wise, D_ii = 2ζ√K_ii, which is the damping of K only when K is "
                 "diagonal; cmd.stiffness has off-diagonal terms")


class PandaPyBackend(LibfrankaBackend):
    """A Panda through panda-py's Cartesian impedance controller (see the module doc).

    :meth:`connect` connects (within ``timeout``), makes libfranka's EE frame the TCP,
    and starts ``CartesianImpedance`` holding the present pose at ``START_STIFFNESS``
    (200 N/m, 20 Nm/rad); :meth:`close` stops the controller (libfranka's own
    controller then holds the arm where it is) and releases the connection.
    :meth:`advance` waits on the robot's clock (``RobotState.time``).

    Parameters
    ----------
    host : str
        The robot's FCI address.
    tcp : (array_like (3,), array_like (4,)), optional
        Flange-to-TCP transform, position m and quaternion w-x-y-z (default
        :data:`~vistiff.backends.franky.HAND_TCP`).
    realtime : bool, optional
        Require a real-time kernel (libfranka's ``RealtimeConfig.kEnforce``); default
        yes unless ``host`` is a loopback address 127.x.y.z.
    timeout : float
        s allowed for connecting, and for the robot clock to move in :meth:`advance`.
    nullspace_stiffness : float
        Gain of panda-py's nullspace term (towards the joint posture at connect).
    filter_coeff : float
        panda-py's first-order filter on its inputs, in (0, 1]; 1 = none (the safety
        layer already rate-limits).
    """

    name = "panda-py"

    def __init__(self, host: str, *, tcp: tuple[Sequence[float], Sequence[float]] = HAND_TCP,
                 realtime: bool | None = None, timeout: float = 8.0,
                 nullspace_stiffness: float = 0.5, filter_coeff: float = 1.0) -> None:
        super().__init__()
        if not isinstance(host, str) or not host:
            raise InvalidArgumentError(f"host must be the robot's address, got {host!r}")
        self.host = host
        self._f_t_tcp = transform(*tcp)
        if realtime is None:
            realtime = not (host.startswith("127.") or host == "localhost")
        self._realtime = bool(realtime)
        self._timeout = finite_scalar("timeout", timeout, 0.0, np.inf, low_open=True)
        self._nullspace = finite_scalar("nullspace_stiffness", nullspace_stiffness, 0.0, np.inf)
        self._filter = finite_scalar("filter_coeff", filter_coeff, 0.0, 1.0, low_open=True)
        self._capabilities = Capabilities(
            max_stiffness=np.array(FRANKY_MAX_STIFFNESS), full_stiffness=False,
            wrench_feedforward=False, gripper=False)
        self._pp: Any = None
        self._panda: Any = None
        self._ctrl: Any = None
        self._k = np.diag(START_STIFFNESS).astype(float)
        self._zeta = 1.0
        self._q0 = np.zeros(7)
        self._due = 0.0

    @property
    def capabilities(self) -> Capabilities:
        """Diagonal stiffness up to libfranka's ranges; no wrench, velocity or gripper."""
        return self._capabilities

    @property
    def panda(self) -> Any:
        """The ``panda_py.Panda`` (None before :meth:`connect` and after :meth:`close`)."""
        return self._panda

    def send(self, cmd: Command) -> None:
        """As :meth:`Backend.send`; a non-diagonal stiffness is refused saying why.

        Raises
        ------
        UnsupportedCommandError
            A non-diagonal stiffness (panda-py damps element-wise, 2ζ√K_ii), a non-zero
            wrench or velocity, a gripper width.
        """
        k = getattr(cmd, "stiffness", None)
        if isinstance(cmd, Command) and k is not None and np.ndim(k) == 2 and np.all(
                np.isfinite(k)) and np.count_nonzero(k - np.diag(np.diag(k))):
            self._require("send()")
            raise UnsupportedCommandError(f"{_NON_DIAGONAL}: {np.round(k, 3).tolist()}")
        super().send(cmd)

    # ------------------------------------------------------------- hooks
    def _open(self) -> None:
        self._pp = pp = import_panda_py()
        config = pp.libfranka.RealtimeConfig
        mode = config.kEnforce if self._realtime else config.kIgnore

        def connect() -> Any:
            try:
                return pp.Panda(self.host, realtime_config=mode)
            except RuntimeError as exc:
                raise _explain(exc, self.host) from exc

        self._panda = with_timeout(connect, self._timeout, f"connecting to the robot at "
                                   f"{self.host} (panda-py)")
        try:
            self._check_ready()
            self._set_tcp()
            state = self._panda.get_state()
            self._q0 = np.asarray(state.q, dtype=float)
            self._ctrl = pp.controllers.CartesianImpedance(
                impedance=self._k, damping_ratio=self._zeta,
                nullspace_stiffness=self._nullspace, filter_coeff=self._filter)
            pos, quat = pose_of(state.O_T_EE)
            self._ctrl.set_control(pos, to_xyzw(quat), self._q0)
            self._panda.start_controller(self._ctrl)
            self._due = self._clock()
        except BaseException:
            self._panda = self._ctrl = None
            raise

    def _check_ready(self) -> None:
        """Refuse a robot that reports errors: recover in Desk (or ``Panda.recover``)."""
        errors = self._panda.get_state().current_errors
        if bool(errors):
            raise BackendError(f"the robot at {self.host} reports errors {errors}; clear "
                               "them (Desk, or panda_py.Panda.recover()) before connecting")

    def _set_tcp(self) -> None:
        """Set ``NE_T_EE`` so that ``F_T_EE`` is the TCP, and verify it.

        libfranka's RobotState in panda-py exposes ``F_T_EE`` but not ``F_T_NE``:
        ``NE_T_EE`` = identity first gives ``F_T_NE`` = ``F_T_EE``.
        """
        robot = self._panda.get_robot()
        f_t_ee = _matrix(robot.read_once().F_T_EE)
        if np.allclose(f_t_ee, self._f_t_tcp, atol=1e-6):
            return
        robot.set_ee(column_major(np.eye(4)))
        f_t_ne = _matrix(robot.read_once().F_T_EE)
        robot.set_ee(column_major(np.linalg.solve(f_t_ne, self._f_t_tcp)))
        f_t_ee = _matrix(robot.read_once().F_T_EE)
        if not np.allclose(f_t_ee, self._f_t_tcp, atol=1e-6):
            raise BackendError(
                f"the robot's EE frame F_T_EE = {np.round(f_t_ee, 5).tolist()} is not the TCP "
                f"{np.round(self._f_t_tcp, 5).tolist()} after set_ee")
        self._panda.refresh_state()

    def _shut(self) -> None:
        panda, self._panda, self._ctrl = self._panda, None, None
        if panda is not None and panda.is_moving():
            with_timeout(panda.stop_controller, max(self._timeout, 2.0),
                         "stopping panda-py's controller")

    def _read_state(self) -> RobotState:
        s = self._panda.get_state()
        pos, quat = pose_of(s.O_T_EE)
        dq = np.asarray(s.dq, dtype=float)
        jac = np.asarray(self._panda.get_model().zero_jacobian(
            self._pp.libfranka.Frame.kEndEffector, s), dtype=float).reshape(6, 7, order="F")
        wrench = wrench_at_tcp(s.O_F_ext_hat_K, _matrix(s.O_T_EE) @ _matrix(s.EE_T_K), pos)
        return RobotState(q=np.asarray(s.q, dtype=float), dq=dq, position=pos,
                          orientation=quat, twist=jac @ dq, wrench=wrench,
                          stiffness=self._k, time=s.time.to_sec())

    def _apply(self, cmd: Command) -> None:
        self._raise_if_stopped()
        if cmd.velocity is not None and np.any(cmd.velocity):
            raise UnsupportedCommandError(
                "the panda-py backend cannot follow a velocity feed-forward (CartesianImpedance"
                f".set_control takes a pose only); cmd.velocity = {cmd.velocity.tolist()}")
        if cmd.stiffness is not None:
            k = diagonal_stiffness(cmd.stiffness, self._k)
            if not np.array_equal(k, self._k):
                self._ctrl.set_impedance(k)
                self._k = k
        if cmd.damping_ratio is not None and float(cmd.damping_ratio) != self._zeta:
            self._zeta = float(cmd.damping_ratio)
            self._ctrl.set_damping_ratio(self._zeta)
        self._ctrl.set_control(np.asarray(cmd.position, dtype=float),
                               to_xyzw(cmd.orientation), self._q0)

    def _clock(self) -> float:
        return float(self._panda.get_state().time.to_sec())

    def _raise_if_stopped(self) -> None:
        """Raise if panda-py's control loop ended (a reflex, an error, a lost connection)."""
        if self._ctrl is not None and not self._panda.is_moving():
            mode = self._panda.get_state().robot_mode
            raise BackendError(f"panda-py's control loop on {self.host} stopped (robot mode "
                               f"{mode}); see panda_py.Panda.raise_error()")


def _matrix(column_major_16: Sequence[float]) -> np.ndarray:
    """(4, 4) transform of libfranka's 16 column-major numbers."""
    return np.asarray(column_major_16, dtype=float).reshape(4, 4, order="F")


def check(host: str, tcp: tuple[Sequence[float], Sequence[float]] = HAND_TCP,
          timeout: float = 8.0) -> dict[str, Any]:
    """Read a robot's state through panda-py without taking control (``robot check``).

    Returns
    -------
    dict
        As :func:`vistiff.backends.franky.check`, plus ``libfranka``: panda-py's bundled
        libfranka version and its protocol.

    Raises
    ------
    BackendError
        If the robot cannot be reached or read within ``timeout`` s (a protocol
        mismatch is named).
    """
    pp = import_panda_py()
    f_t_tcp = transform(*tcp)
    version, protocol = bundled_libfranka()

    def read() -> dict[str, Any]:
        try:
            robot = pp.libfranka.Robot(host, pp.libfranka.RealtimeConfig.kIgnore)
            s = robot.read_once()
        except RuntimeError as exc:
            raise _explain(exc, host) from exc
        o_t_f = _matrix(s.O_T_EE) @ np.linalg.inv(_matrix(s.F_T_EE))
        pos, quat = pose_of(column_major(o_t_f @ f_t_tcp))
        return {"connection": f"connected to {host}", "robot_mode": str(s.robot_mode),
                "control_signal": "panda-py (libfranka torque control when playing)",
                "errors": str(s.current_errors), "position": pos.tolist(),
                "orientation": quat.tolist(), "q": np.asarray(s.q).tolist(),
                "dq": np.asarray(s.dq).tolist(), "F_T_EE": list(s.F_T_EE),
                "time": float(s.time.to_sec()),
                "libfranka": f"{version} (protocol {protocol})"}

    return with_timeout(read, timeout, f"reading the robot at {host} (panda-py)")
