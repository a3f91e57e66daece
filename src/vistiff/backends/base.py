"""The :class:`Backend` interface: where Commands go (the simulation or a real Panda).

A backend is used as a context manager::

    with SimBackend() as robot:
        state = robot.state()
        robot.send(vistiff.Command(state.position, state.orientation, stiffness=[800.0] * 3))
        robot.advance(0.5)

Producers should not call :meth:`Backend.send` themselves: every Command goes through
:class:`vistiff.backends.SafetyLayer`, the same code in simulation and on hardware.

Writing a backend for another robot interface (franky, panda-py) means subclassing
:class:`Backend` and implementing the five hooks :meth:`Backend._open`,
:meth:`Backend._shut`, :meth:`Backend._read_state`, :meth:`Backend._apply` and
:meth:`Backend._wait`, plus the :attr:`Backend.control_period` and
:attr:`Backend.capabilities` properties. The lifecycle checks (nothing before
``connect`` or after ``close``), the finiteness check and the refusal of what the
capabilities exclude live here, once for all backends.
"""

from __future__ import annotations

import logging
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Literal, Self, TypeVar

import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff.command import Command
from vistiff.errors import BackendError, InvalidArgumentError, UnsupportedCommandError

logger = logging.getLogger(__name__)

_Phase = Literal["new", "connected", "closed"]
_T = TypeVar("_T")


@dataclass(frozen=True, eq=False)
class RobotState:
    """What a backend measures at one control tick (world = robot base frame).

    Parameters
    ----------
    q : array_like, shape (7,)
        Joint positions, rad.
    dq : array_like, shape (7,)
        Joint velocities, rad/s.
    position : array_like, shape (3,)
        TCP position, m.
    orientation : array_like, shape (4,)
        TCP orientation, unit quaternion w-x-y-z.
    twist : array_like, shape (6,)
        TCP twist: linear m/s, then angular rad/s.
    wrench : array_like, shape (6,)
        Estimated external wrench the environment exerts on the robot: force N, then
        torque Nm about the TCP (libfranka's ``O_F_ext_hat_K`` convention).
    stiffness : array_like, shape (6, 6)
        Stiffness the backend is commanding now (N/m, Nm/rad); the safety layer's
        stiffness rate limit starts from it.
    time : float
        Timestamp, s, on a monotonic clock of the backend (simulated time for the
        simulation); the safety layer measures command intervals on it.
    tau : array_like, shape (7,), optional
        Measured joint torques, Nm (libfranka's ``tau_J``; the simulation's commanded
        ones); None where a backend does not measure them.
    """

    q: np.ndarray
    dq: np.ndarray
    position: np.ndarray
    orientation: np.ndarray
    twist: np.ndarray
    wrench: np.ndarray
    stiffness: np.ndarray
    time: float
    tau: np.ndarray | None = None

    def __post_init__(self) -> None:
        shapes = {"q": (7,), "dq": (7,), "position": (3,), "orientation": (4,),
                  "twist": (6,), "wrench": (6,), "stiffness": (6, 6)}
        if self.tau is not None:
            shapes["tau"] = (7,)
        for name, shape in shapes.items():
            arr = finite_array(name, getattr(self, name), (shape,))
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "time", finite_scalar("time", self.time))


@dataclass(frozen=True, eq=False)
class Capabilities:
    """What of a Command a backend can realise.

    Parameters
    ----------
    max_stiffness : array_like, shape (6,)
        Largest stiffness per axis (N/m for x, y, z; Nm/rad for the rotations).
    max_force, max_torque : float
        Largest feed-forward force (N) and torque (Nm) norm; ``inf`` = no own limit.
    full_stiffness : bool
        Whether a non-diagonal (6, 6) SPD stiffness is realised.
    wrench_feedforward : bool
        Whether ``Command.wrench`` is realised.
    gripper : bool
        Whether ``Command.gripper`` (a width) is realised.
    """

    max_stiffness: np.ndarray
    max_force: float = np.inf
    max_torque: float = np.inf
    full_stiffness: bool = True
    wrench_feedforward: bool = True
    gripper: bool = True

    def __post_init__(self) -> None:
        k = finite_array("max_stiffness", self.max_stiffness, ((6,),))
        if np.any(k <= 0):
            raise InvalidArgumentError(f"max_stiffness must be positive, got {k}")
        k.flags.writeable = False
        object.__setattr__(self, "max_stiffness", k)
        for name in ("max_force", "max_torque"):
            value = float(getattr(self, name))
            if not value > 0:  # inf allowed, NaN not
                raise InvalidArgumentError(f"{name} must be > 0 (inf allowed), got {value}")
            object.__setattr__(self, name, value)


class Backend(ABC):
    """A robot that consumes :class:`~vistiff.Command` s at its control period.

    Lifecycle: ``new`` → :meth:`connect` → ``connected`` → :meth:`close` → ``closed``;
    a closed backend does not reconnect (make a new one). :meth:`state`, :meth:`send`
    and :meth:`advance` need a connected backend and raise
    :class:`~vistiff.errors.BackendError` otherwise.
    """

    #: Name used in messages and on the command line (``--backend``).
    name = "backend"
    #: Exceptions of the robot's library that mean the link to the robot broke; state(),
    #: send() and advance() raise them as :class:`~vistiff.errors.BackendError`.
    _link_errors: tuple[type[Exception], ...] = ()

    def __init__(self) -> None:
        self._phase: _Phase = "new"

    # ------------------------------------------------------------- lifecycle
    @property
    def connected(self) -> bool:
        """Whether :meth:`connect` succeeded and :meth:`close` has not been called."""
        return self._phase == "connected"

    def connect(self) -> Self:
        """Open the connection to the robot; returns ``self``.

        Raises
        ------
        BackendError
            If already connected, or closed.
        """
        if self._phase != "new":
            raise BackendError(f"{self.name} backend is already {self._phase}; "
                               "a backend connects once (make a new one to reconnect)")
        self._open()
        self._phase = "connected"
        logger.info("%s backend connected", self.name)
        return self

    def close(self) -> None:
        """Release the robot; closing twice, or closing an unconnected backend, is harmless."""
        if self._phase == "connected":
            try:
                self._shut()
            finally:
                logger.info("%s backend closed", self.name)
        self._phase = "closed"

    def __enter__(self) -> Self:
        return self.connect()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc is None:
            self.close()
            return
        # An error is already on its way up: a failing close must not replace it.
        try:
            self.close()
        except Exception:
            logger.exception("closing the %s backend failed while handling %r", self.name, exc)

    def _require(self, action: str) -> None:
        if self._phase == "new":
            raise BackendError(f"{action} needs a connected {self.name} backend: call "
                               "connect() first or use the backend as a context manager")
        if self._phase == "closed":
            raise BackendError(f"{action} on a closed {self.name} backend; make a new one")

    # ------------------------------------------------------------- interface
    def state(self) -> RobotState:
        """The robot's state now (see :class:`RobotState`)."""
        self._require("state()")
        return self._linked("state()", self._read_state)

    def send(self, cmd: Command) -> None:
        """Hand ``cmd`` to the robot; it acts from the next control tick on.

        Raises
        ------
        InvalidArgumentError
            If ``cmd`` is not a Command or holds a non-finite value (after tampering).
        UnsupportedCommandError
            If ``cmd`` asks for what :attr:`capabilities` excludes.
        """
        self._require("send()")
        check_realisable(cmd, self.capabilities, self.name)
        self._linked("send()", self._apply, cmd)

    def advance(self, seconds: float | None = None) -> None:
        """Let ``seconds`` (default one :attr:`control_period`) pass.

        The simulation steps its physics; a hardware backend waits on its clock.
        """
        self._require("advance()")
        period = self.control_period
        seconds = period if seconds is None else finite_scalar(
            "seconds", seconds, 0.0, np.inf, low_open=True)
        ticks = round(seconds / period)
        if ticks < 1 or abs(ticks * period - seconds) > 1e-9 * max(1.0, seconds):
            raise InvalidArgumentError(
                f"seconds must be a positive multiple of the control period {period} s, "
                f"got {seconds}")
        self._linked("advance()", self._wait, ticks)

    def now(self) -> float:
        """The backend's clock, s: ``state().time`` without measuring the rest (franky's
        state also computes the Jacobian), for loops that only need the time."""
        self._require("now()")
        return float(self._linked("now()", self._read_time))

    def _read_time(self) -> float:
        return self._read_state().time

    def gripper_width(self) -> float:
        """The measured finger opening, m (a policy's mirror reads it every 10 ms).

        Raises
        ------
        UnsupportedCommandError
            If the backend does not measure a gripper.
        """
        self._require("gripper_width()")
        return float(self._linked("gripper_width()", self._read_gripper_width))

    def _read_gripper_width(self) -> float:
        raise UnsupportedCommandError(f"the {self.name} backend does not measure a gripper")

    def _linked(self, action: str, fn: Callable[..., _T], *args: Any) -> _T:
        """``fn(*args)``, with the library's link errors raised as BackendError."""
        try:
            return fn(*args)
        except BackendError:
            raise
        except self._link_errors as exc:
            raise BackendError(
                f"{action} on the {self.name} backend failed, the link to the robot is lost "
                f"({type(exc).__name__}: {exc}); the robot's own reflex stops it") from exc

    @property
    @abstractmethod
    def control_period(self) -> float:
        """Control period, s (0.001 for the Panda's 1 kHz)."""

    @property
    @abstractmethod
    def capabilities(self) -> Capabilities:
        """What of a Command this backend realises (see :class:`Capabilities`)."""

    # ------------------------------------------------------------- hooks
    @abstractmethod
    def _open(self) -> None:
        """Connect to the robot (or build the simulation)."""

    @abstractmethod
    def _shut(self) -> None:
        """Disconnect; leave a real robot stopped or holding compliantly."""

    @abstractmethod
    def _read_state(self) -> RobotState:
        """Measure the :class:`RobotState`."""

    @abstractmethod
    def _apply(self, cmd: Command) -> None:
        """Realise a checked Command."""

    @abstractmethod
    def _wait(self, ticks: int) -> None:
        """Let ``ticks`` control periods pass."""


def check_realisable(cmd: Command, caps: Capabilities, name: str = "backend") -> None:
    """Raise unless every field of ``cmd`` is finite and realisable under ``caps``.

    A Command is validated when it is made, but its arrays can be tampered with
    afterwards (``object.__setattr__``, ``flags.writeable``): this check runs again
    at the backend's door so that NaN/inf never reach a robot.

    Raises
    ------
    InvalidArgumentError
        If ``cmd`` is not a Command, or a field is non-finite.
    UnsupportedCommandError
        If ``cmd`` asks for what ``caps`` excludes.
    """
    if not isinstance(cmd, Command):
        raise InvalidArgumentError(f"cmd must be a vistiff.Command, got {type(cmd).__name__}")
    for field in ("position", "orientation", "stiffness", "wrench", "velocity",
                  "damping_ratio", "gripper"):
        value = getattr(cmd, field)
        if value is not None and not np.all(np.isfinite(np.asarray(value, dtype=float))):
            raise InvalidArgumentError(f"cmd.{field} must be finite, got {value!r}")
    if cmd.wrench is not None and np.any(cmd.wrench) and not caps.wrench_feedforward:
        raise UnsupportedCommandError(f"the {name} backend cannot apply a feed-forward wrench; "
                                      f"cmd.wrench = {cmd.wrench.tolist()}")
    if cmd.gripper is not None and not caps.gripper:
        raise UnsupportedCommandError(f"the {name} backend has no gripper; "
                                      f"cmd.gripper = {cmd.gripper}")
    if cmd.stiffness is not None:
        _check_stiffness(np.asarray(cmd.stiffness), caps, name)


def _check_stiffness(k: np.ndarray, caps: Capabilities, name: str) -> None:
    if k.ndim == 2 and not caps.full_stiffness and np.count_nonzero(k - np.diag(np.diag(k))):
        raise UnsupportedCommandError(
            f"the {name} backend realises only a diagonal stiffness; cmd.stiffness has "
            f"off-diagonal terms: {np.round(k, 3).tolist()}")
    diag = np.diag(k) if k.ndim == 2 else k
    limit = caps.max_stiffness[:diag.shape[0]]
    # 1e-9 relative: a stiffness clipped exactly onto the limit must pass.
    if np.any(diag > limit * (1.0 + 1e-9)):
        raise UnsupportedCommandError(
            f"cmd.stiffness {np.round(diag, 3).tolist()} exceeds the {name} backend's "
            f"range {caps.max_stiffness.tolist()} (N/m, Nm/rad)")
