"""A real Panda (or FR3) through franky (PyPI ``franky-control``), as a :class:`Backend`.

``pip install 'vistiff[franky]'``. The Commands go to franky's client-side Cartesian
impedance controller, :class:`franky.CartesianImpedanceTracker` (its ``set_target`` and
``set_gains``): franky computes the joint torques from libfranka's model at 1 kHz and
sends them through the FCI's torque interface.

Conventions (vistiff ↔ franky):

- quaternions: vistiff w-x-y-z, franky (``Affine``) x-y-z-w;
- frames: libfranka's end-effector frame ``EE`` is made vistiff's TCP. The TCP is given
  as the flange-to-TCP transform ``tcp`` (default :data:`HAND_TCP`, the Franka Hand's
  finger-tip centre: 0.1034 m along the flange's z axis, turned −45° about it, vistiff's
  ``tcp`` site of the gripper tool). On connecting, the backend sets ``NE_T_EE`` so that
  ``F_T_EE`` = ``tcp`` (with the Franka Hand configured in Desk, ``NE_T_EE`` stays the
  identity and nothing changes), so franky's pose, Jacobian and stiffness all refer to
  vistiff's TCP;
- stiffness: world (base) frame, (6, 6) SPD or diagonal, as franky's
  ``CartesianImpedanceGains.stiffness``; damping pinned explicitly (never franky's own
  default): vistiff's unit-mass design ``D = 2ζ√K`` (matrix square root), or with
  ``damping="inertia"`` the arm's Cartesian inertia Λ(q) critically damped per mode;
- wrench: ``O_F_ext_hat_K``, its torque moved from the stiffness frame K to the TCP.

What franky cannot realise is refused, never dropped (:attr:`FrankyBackend.capabilities`):
a non-zero feed-forward ``Command.wrench`` (the tracker has no wrench input) raises
:class:`~vistiff.errors.UnsupportedCommandError`. ``Command.velocity`` becomes the
tracker's target twist; ``Command.gripper`` goes to :class:`franky.Gripper`.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable, Sequence
from typing import Any, TypeVar

import numpy as np

from vistiff._checks import finite_array, finite_scalar, stiffness_matrix
from vistiff._quat import about
from vistiff.backends._libfranka import LibfrankaBackend, to_xyzw, wrench_at_tcp
from vistiff.backends.base import Capabilities, RobotState
from vistiff.command import Command
from vistiff.control.damping import double_diagonalization_damping, unit_mass_damping
from vistiff.errors import BackendError, InvalidArgumentError
from vistiff.robot import panda_params

logger = logging.getLogger(__name__)

_T = TypeVar("_T")

#: Flange-to-TCP transform of the Franka Hand, (position (3,) m, quaternion (4,) w-x-y-z):
#: the finger-tip centre, 0.1034 m along the flange z axis, hand turned −45° about z.
HAND_TCP = ((0.0, 0.0, panda_params.HAND_TCP_OFFSET), tuple(about("z", -np.pi / 4)))

#: libfranka's documented Cartesian stiffness ranges (upper ends), N/m ×3 and Nm/rad ×3.
FRANKY_MAX_STIFFNESS = (3000.0, 3000.0, 3000.0, 300.0, 300.0, 300.0)

#: Stiffness the tracker starts with: the safety layer's compliant hold (N/m, Nm/rad).
START_STIFFNESS = (200.0, 200.0, 200.0, 20.0, 20.0, 20.0)

_INSTALL = "pip install 'vistiff[franky]'"


def import_franky() -> Any:
    """Import franky, or raise an ImportError that names the extra to install."""
    try:
        import franky
    except ImportError as exc:
        raise ImportError(f"the franky backend needs franky (PyPI franky-control): "
                          f"{_INSTALL}") from exc
    return franky


def with_timeout(fn: Callable[[], _T], timeout: float, what: str) -> _T:
    """Run ``fn()`` in a daemon thread; raise :class:`BackendError` after ``timeout`` s.

    libfranka's connect blocks for about 60 s on an unreachable address; the thread
    is abandoned (it ends with the process) rather than waited for.
    """
    box: dict[str, Any] = {}

    def target() -> None:
        try:
            box["value"] = fn()
        except BaseException as exc:  # handed to the caller's thread
            box["error"] = exc

    thread = threading.Thread(target=target, name=f"vistiff-{what}", daemon=True)
    thread.start()
    thread.join(timeout)
    if thread.is_alive():
        raise BackendError(f"{what}: no answer within {timeout:g} s (is the robot on, "
                           "FCI enabled in Desk, and the address right?)")
    if "error" in box:
        exc = box["error"]
        if isinstance(exc, BackendError | ImportError):
            raise exc
        raise BackendError(f"{what} failed: {type(exc).__name__}: {exc}") from exc
    return box["value"]


def connect_robot(host: str, timeout: float = 8.0, realtime: bool = True) -> Any:
    """A :class:`franky.Robot` connected to ``host`` within ``timeout`` s.

    Parameters
    ----------
    host : str
        The robot's FCI address (hostname or IP).
    timeout : float
        s to wait for the connection.
    realtime : bool
        Enforce a real-time kernel (libfranka's ``RealtimeConfig.Enforce``); False for a
        simulator such as franky-sim, or to read the state only.

    Raises
    ------
    ImportError
        If franky is not installed (the message names ``vistiff[franky]``).
    BackendError
        If the robot refuses, does not answer in time, or the kernel is not real-time.
    """
    franky = import_franky()
    host = str(host)
    config = franky.RealtimeConfig.Enforce if realtime else franky.RealtimeConfig.Ignore
    return with_timeout(lambda: franky.Robot(host, realtime_config=config), timeout,
                        f"connecting to the robot at {host}")


# ------------------------------------------------------------------ conversions
def to_affine(franky: Any, position: np.ndarray, quat_wxyz: np.ndarray) -> Any:
    """A franky ``Affine`` from a position (3,) m and a w-x-y-z quaternion (4,)."""
    return franky.Affine(np.asarray(position, dtype=float), to_xyzw(quat_wxyz))


def from_affine(affine: Any) -> tuple[np.ndarray, np.ndarray]:
    """Position (3,) m and w-x-y-z quaternion (4,) of a franky ``Affine``."""
    x, y, z, w = np.asarray(affine.quaternion, dtype=float).ravel()
    return np.asarray(affine.translation, dtype=float).ravel(), np.array([w, x, y, z])


def transform(position: Sequence[float] | np.ndarray,
              quat_wxyz: Sequence[float] | np.ndarray) -> np.ndarray:
    """Homogeneous transform (4, 4) of a position (3,) m and a w-x-y-z quaternion (4,)."""
    import mujoco

    mat = np.eye(4)
    rot = np.empty(9)
    q = np.asarray(quat_wxyz, dtype=float)
    mujoco.mju_quat2Mat(rot, q / np.linalg.norm(q))
    mat[:3, :3] = rot.reshape(3, 3)
    mat[:3, 3] = position
    return mat


def column_major(mat: np.ndarray) -> list[float]:
    """A (4, 4) transform as libfranka's 16 column-major numbers."""
    return [float(v) for v in np.asarray(mat).flatten(order="F")]


class FrankyBackend(LibfrankaBackend):
    """A Franka robot through franky's Cartesian impedance tracker (see the module doc).

    :meth:`connect` connects (within ``timeout``), makes libfranka's EE frame the TCP,
    and starts the tracker holding the present pose at ``START_STIFFNESS``;
    :meth:`close` stops it with franky's ``TorqueStopMotion`` (the torque ramps into
    damping, the arm comes to rest, libfranka holds it) and releases the connection.
    :meth:`advance` waits on the robot's own clock (``RobotState.time``).

    Parameters
    ----------
    host : str
        The robot's FCI address (for franky-sim: the loopback address it prints).
    tcp : (array_like (3,), array_like (4,)), optional
        Flange-to-TCP transform, position m and quaternion w-x-y-z (default
        :data:`HAND_TCP`, the Franka Hand's finger-tip centre).
    gripper : bool
        Connect :class:`franky.Gripper` (a Franka Hand); False for another tool.
    realtime : bool, optional
        Require a real-time kernel (libfranka's ``RealtimeConfig.Enforce``). Default: yes,
        unless ``host`` is a loopback address 127.x.y.z (a simulator such as franky-sim
        on this machine; a real robot is never there).
    timeout : float
        s allowed for connecting, and for the robot clock to move in :meth:`advance`.
    gains_time_constant : float
        s, franky's exponential smoothing of gain changes (its default is 0.1; the
        safety layer already rate-limits stiffness, so a short one keeps the lag small).
    gripper_speed, gripper_force : float
        m/s of gripper moves, N of a ``"close"`` (a grasp that holds whatever it meets).
    damping : {"unit", "inertia"}
        ``"unit"``: D = 2ζ√K, as franka_ros. ``"inertia"``: each mode of the arm's
        Cartesian inertia Λ(q) critically damped (double diagonalisation, vistiff's
        controller with ``damping="inertia"``, the one HRL policies train with),
        recomputed from libfranka's model at most every ``inertia_period`` s.
    inertia_period : float
        s between two updates of the inertia-shaped damping.
    """

    name = "franky"

    def __init__(self, host: str, *, tcp: tuple[Sequence[float], Sequence[float]] = HAND_TCP,
                 gripper: bool = True, realtime: bool | None = None, timeout: float = 8.0,
                 gains_time_constant: float = 0.02, gripper_speed: float = 0.05,
                 gripper_force: float = panda_params.HAND_FORCE, damping: str = "unit",
                 inertia_period: float = 0.01) -> None:
        super().__init__()
        if damping not in ("unit", "inertia"):
            raise InvalidArgumentError(f"damping must be 'unit' or 'inertia', got {damping!r}")
        self._damping = damping
        self._inertia_period = finite_scalar("inertia_period", inertia_period, 0.0)
        self._damped_at = -np.inf
        if not isinstance(host, str) or not host:
            raise InvalidArgumentError(f"host must be the robot's address, got {host!r}")
        self.host = host
        pos = finite_array("tcp position", tcp[0], ((3,),))
        quat = finite_array("tcp quaternion", tcp[1], ((4,),))
        self._f_t_tcp = transform(pos, quat)
        if realtime is None:
            realtime = not (host.startswith("127.") or host == "localhost")
        self._use_gripper, self._realtime = bool(gripper), bool(realtime)
        self._timeout = finite_scalar("timeout", timeout, 0.0, np.inf, low_open=True)
        self._tau = finite_scalar("gains_time_constant", gains_time_constant, 0.0, np.inf,
                                  low_open=True)
        self._grip_speed = finite_scalar("gripper_speed", gripper_speed, 0.0, 0.1, low_open=True)
        self._grip_force = finite_scalar("gripper_force", gripper_force, 0.0, 140.0,
                                         low_open=True)
        self._capabilities = Capabilities(
            max_stiffness=np.array(FRANKY_MAX_STIFFNESS), full_stiffness=True,
            wrench_feedforward=False, gripper=self._use_gripper)
        self._franky: Any = None
        self._robot: Any = None
        self._tracker: Any = None
        self._gripper: Any = None
        self._k = np.diag(START_STIFFNESS).astype(float)
        self._zeta = 1.0
        self._width: float | None = None
        self._grip_wanted = threading.Condition()
        self._grip_next: float | None = None
        self._grip_worker: threading.Thread | None = None
        self._due = 0.0

    # ------------------------------------------------------------- properties
    @property
    def capabilities(self) -> Capabilities:
        """Full SPD stiffness up to libfranka's ranges; no feed-forward wrench."""
        return self._capabilities

    @property
    def robot(self) -> Any:
        """The :class:`franky.Robot` (None before :meth:`connect`)."""
        return self._robot

    # ------------------------------------------------------------- hooks
    def _open(self) -> None:
        self._franky = franky = import_franky()
        self._robot = connect_robot(self.host, self._timeout, self._realtime)
        try:
            self._check_ready()
            self._set_tcp()
            if self._use_gripper:
                self._gripper = with_timeout(lambda: franky.Gripper(self.host), self._timeout,
                                             f"connecting to the gripper at {self.host}")
            gains = self._gains()
            self._tracker = with_timeout(
                lambda: franky.CartesianImpedanceTracker(
                    self._robot, gains=gains, gains_time_constant=self._tau),
                self._timeout, "starting franky's Cartesian impedance tracker")
            self._due = self._clock()
        except BaseException:
            self._robot = self._gripper = None
            raise

    def _check_ready(self) -> None:
        """Refuse a robot in a reflex or with errors: recover in Desk (or franky) first."""
        state = self._robot.state
        if self._robot.has_errors:
            raise BackendError(f"the robot at {self.host} reports errors "
                               f"{state.current_errors}; clear them (Desk, or "
                               "franky.Robot.recover_from_errors()) before connecting")

    def _set_tcp(self) -> None:
        """Set ``NE_T_EE`` so that libfranka's EE frame (``F_T_EE``) is the TCP; verify it."""
        state = self._robot.state
        f_t_ne = np.asarray(state.F_T_NE.matrix)
        ne_t_ee = np.linalg.solve(f_t_ne, self._f_t_tcp)
        if not np.allclose(ne_t_ee, np.asarray(state.NE_T_EE.matrix), atol=1e-7):
            logger.info("setting NE_T_EE so that the EE frame is the TCP: %s",
                        np.round(ne_t_ee, 6).tolist())
            self._robot.set_ee(column_major(ne_t_ee))
        f_t_ee = np.asarray(self._robot.state.F_T_EE.matrix)
        if not np.allclose(f_t_ee, self._f_t_tcp, atol=1e-6):
            raise BackendError(
                f"the robot's EE frame F_T_EE = {np.round(f_t_ee, 5).tolist()} is not the TCP "
                f"{np.round(self._f_t_tcp, 5).tolist()} after set_ee")

    def _shut(self) -> None:
        tracker, self._tracker = self._tracker, None
        try:
            if tracker is not None:
                with_timeout(tracker.stop, max(self._timeout, 2.0), "stopping the tracker")
        finally:
            self._robot = self._gripper = None

    def _read_state(self) -> RobotState:
        s = self._robot.state
        pos, quat = from_affine(s.O_T_EE)
        dq = np.asarray(s.dq, dtype=float)
        jac = np.asarray(self._robot.model.zero_jacobian(self._franky.Frame.EndEffector, s))
        o_t_k = np.asarray(s.O_T_EE.matrix) @ np.asarray(s.EE_T_K.matrix)
        wrench = wrench_at_tcp(s.O_F_ext_hat_K, o_t_k, pos)
        return RobotState(q=np.asarray(s.q, dtype=float), dq=dq, position=pos,
                          orientation=quat, twist=jac @ dq, wrench=wrench,
                          stiffness=self._k, time=s.time.to_sec(),
                          tau=np.asarray(s.tau_J, dtype=float))

    def _read_gripper_width(self) -> float:
        if self._gripper is None:
            return super()._read_gripper_width()
        return float(self._gripper.width)

    def _apply(self, cmd: Command) -> None:
        self._raise_if_stopped()
        franky = self._franky
        k = self._k if cmd.stiffness is None else stiffness_matrix(
            "cmd.stiffness", np.asarray(cmd.stiffness, dtype=float), self._k)
        zeta = self._zeta if cmd.damping_ratio is None else float(cmd.damping_ratio)
        # Inertia-shaped damping follows the arm's pose, so it is renewed as it moves too.
        due = (self._damping == "inertia"
               and self._clock() - self._damped_at >= self._inertia_period)
        if due or zeta != self._zeta or not np.array_equal(k, self._k):
            self._k, self._zeta = k, zeta
            self._tracker.set_gains(gains=self._gains())
        twist = None
        if cmd.velocity is not None:
            twist = franky.Twist(np.asarray(cmd.velocity[:3], dtype=float),
                                 np.asarray(cmd.velocity[3:], dtype=float))
        self._tracker.set_target(to_affine(franky, cmd.position, cmd.orientation), twist)
        if cmd.gripper is not None and cmd.gripper != self._width:
            self._grip(float(cmd.gripper))

    # ------------------------------------------------------------- helpers
    def _clock(self) -> float:
        return float(self._robot.state.time.to_sec())

    def _gains(self) -> Any:
        """franky gains of the present stiffness, damping pinned (:meth:`_damping_matrix`)."""
        gains = self._franky.CartesianImpedanceGains.diagonal(np.diag(self._k).copy())
        gains.stiffness = self._k
        gains.damping = self._damping_matrix()
        return gains

    def _damping_matrix(self) -> np.ndarray:
        """D (6, 6) for the present stiffness: unit-mass, or shaped by Λ(q) at this pose."""
        if self._damping == "unit":
            return unit_mass_damping(self._k, self._zeta)
        state = self._robot.state
        jac = np.asarray(self._robot.model.zero_jacobian(self._franky.Frame.EndEffector, state))
        mass = np.asarray(self._robot.model.mass(state))
        inertia = np.linalg.inv(jac @ np.linalg.solve(mass, jac.T))
        self._damped_at = float(state.time.to_sec())
        return double_diagonalization_damping(self._k, inertia, self._zeta)

    def _grip(self, width: float) -> None:
        """Ask for a gripper opening (a grasp for ``"close"``, width 0); never waits.

        The Franka Hand runs one move at a time, and a second call blocks until the first
        has settled (seconds at 0.05 m/s): the control loop must not wait on it. A worker
        thread runs the moves in order, skipping to the latest width asked for.
        """
        self._width = width
        with self._grip_wanted:
            self._grip_next = width
            self._grip_wanted.notify()
        if self._grip_worker is None or not self._grip_worker.is_alive():
            self._grip_worker = threading.Thread(target=self._grip_loop, name="vistiff-gripper",
                                                 daemon=True)
            self._grip_worker.start()

    def _grip_loop(self) -> None:
        """Run the latest asked-for gripper move until the backend closes."""
        while True:
            with self._grip_wanted:
                while self._grip_next is None and self._gripper is not None:
                    self._grip_wanted.wait(0.1)
                gripper, width, self._grip_next = self._gripper, self._grip_next, None
            if gripper is None or width is None:  # the backend closed
                return
            try:
                if width <= 0.0:
                    # A grasp succeeds at any width in [0, 0.08] m and holds with the force.
                    gripper.grasp(0.0, self._grip_speed, self._grip_force,
                                  epsilon_inner=0.0, epsilon_outer=0.08)
                else:
                    gripper.move(width, self._grip_speed)
            except Exception as exc:  # franky's CommandException is no RuntimeError
                # A grasp the Hand reports failed (it closed on nothing, or was cut short):
                # logged; the next width asked for is tried as usual.
                logger.warning("gripper move to %.3f m failed: %s", width, exc)

    def _raise_if_stopped(self) -> None:
        """Raise if franky's control loop ended (a reflex, an error, a lost connection)."""
        if self._tracker is not None and not self._tracker.is_running:
            errors = self._robot.state.last_motion_errors
            raise BackendError(f"franky's control loop on {self.host} stopped "
                               f"(robot mode {self._robot.state.robot_mode}, errors {errors})")


def check(host: str, tcp: tuple[Sequence[float], Sequence[float]] = HAND_TCP,
          timeout: float = 8.0) -> dict[str, Any]:
    """Read a robot's state without taking control: what ``vistiff robot check`` prints.

    Returns
    -------
    dict
        ``connection``, ``robot_mode``, ``control_signal``, ``errors``, TCP ``position``
        (3,) m and ``orientation`` (4,) w-x-y-z (through ``tcp`` from the flange),
        ``q`` (7,) rad, ``dq`` (7,) rad/s, ``F_T_EE`` (16,) column-major, ``time`` s.

    Raises
    ------
    BackendError
        If the robot cannot be reached or read within ``timeout`` s.
    """
    f_t_tcp = transform(*tcp)

    def read() -> dict[str, Any]:
        robot = connect_robot(host, timeout, realtime=False)
        s = robot.state
        o_t_f = np.asarray(s.O_T_EE.matrix) @ np.linalg.inv(np.asarray(s.F_T_EE.matrix))
        pos, quat = from_affine(import_franky().Affine(o_t_f @ f_t_tcp))
        return {"connection": f"connected to {host}", "robot_mode": str(s.robot_mode),
                "control_signal": str(robot.current_control_signal_type),
                "errors": str(s.current_errors), "position": pos.tolist(),
                "orientation": quat.tolist(), "q": np.asarray(s.q).tolist(),
                "dq": np.asarray(s.dq).tolist(),
                "F_T_EE": column_major(np.asarray(s.F_T_EE.matrix)),
                "time": float(s.time.to_sec())}

    return with_timeout(read, timeout, f"reading the robot at {host}")
