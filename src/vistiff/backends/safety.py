"""The one safety layer between every Command producer and every backend.

The same code runs in simulation and on hardware: a producer (teleoperation, a DMP,
a GMR skill, an RL policy) hands its Command to :meth:`SafetyLayer.send`, which
limits it and passes the result to the backend. :class:`SafetyLimits` holds the
limits (SI units, the Panda's defaults, loadable from JSON).

What acts, in order, on each Command (each is counted under its name in
:attr:`SafetyLayer.counts` and logged on the ``vistiff.backends.safety`` logger,
the first time at WARNING, then at DEBUG):

==================  =====================================================================
``workspace``       target position clipped onto the workspace box
``stiffness``       stiffness clipped to ``max_stiffness`` (and the backend's range); a full
                    SPD matrix is clipped in the metric of the limit (xᵀKx ≤ xᵀK_max x)
``force``           feed-forward force scaled down to the norm ``max_force`` (direction kept)
``torque``          feed-forward torque scaled down to the norm ``max_torque``
``velocity``        velocity feed-forward scaled down to ``max_speed``/``max_angular_speed``
``speed``           the target moves at most ``max_speed``·dt from the last one sent
``angular_speed``   the target turns at most ``max_angular_speed``·dt from the last one sent
``stiffness_rate``  the stiffness moves towards the requested one at most at the rate
                    limits (the whole step is scaled, so K stays SPD)
``watchdog``        no Command for ``watchdog_timeout``: compliant hold of the measured pose
``stop``            an exception or Ctrl-C in :meth:`SafetyLayer.run` (or inside the
                    layer's ``with`` block): compliant hold, then the error propagates
==================  =====================================================================

``speed``, ``angular_speed`` and ``stiffness_rate`` are rate limits, per control period
(a backend jumps to what it is sent, so a Command after a silence may still move only
one period's worth): when a Command asks for more, the layer keeps moving towards it on
later periods (:meth:`SafetyLayer.tick`) until it is reached or a new Command replaces
it. Non-finite values never reach the backend:
every Command is validated again on entry (its arrays can be tampered with after
construction) and once more at the backend's door.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from types import TracebackType
from typing import Any

import mujoco
import numpy as np

from vistiff._checks import finite_array, finite_scalar, known_keys, spd_matrix
from vistiff.backends.base import Backend, RobotState
from vistiff.command import Command, GripperCommand
from vistiff.errors import BackendError, InvalidArgumentError

logger = logging.getLogger(__name__)

#: Names of the limits that :attr:`SafetyLayer.counts` counts.
LIMIT_NAMES = ("workspace", "stiffness", "force", "torque", "velocity", "speed",
               "angular_speed", "stiffness_rate", "watchdog", "stop")

#: A producer maps the measured state to a Command, or None for "nothing new this tick".
Producer = Callable[[RobotState], Command | None]

_EPS_TIME = 1e-9  # s: sums of 1 ms steps are not exact; a timeout of 0.1 s means 100 ticks


@dataclass(frozen=True, eq=False)
class SafetyLimits:
    """Limits the :class:`SafetyLayer` enforces; the defaults suit a Panda on a table.

    Parameters
    ----------
    workspace_min, workspace_max : array_like, shape (3,)
        Corners of the box (m, robot base frame) the target TCP position must stay in.
        Default x ∈ [0.2, 0.8], y ∈ [−0.5, 0.5], z ∈ [0.0, 0.8]: in front of the robot,
        within its reach (855 mm), never behind or over the base, never below the
        table top it stands on.
    max_stiffness : array_like, shape (6,)
        Largest stiffness per axis (N/m for x, y, z; Nm/rad for the rotations).
        Default 3000 N/m and 300 Nm/rad: the upper ends of the ranges libfranka
        documents for ``Robot::setCartesianImpedance`` ([10, 3000] N/m, [1, 300] Nm/rad).
    max_stiffness_rate : float
        Largest change of a translational stiffness entry, N/m/s. Default 10000:
        0 → 3000 N/m in 0.3 s, about franka_ros' stiffness filter (0.2 s time constant).
    max_rotational_stiffness_rate : float
        Largest change of a rotational stiffness entry, Nm/rad/s (default 1000,
        the same 0.3 s for the full range). Coupling entries use the geometric mean.
    max_speed : float
        Largest TCP speed implied by consecutive targets, m/s. Default 0.5, well below
        the Panda's 1.7 m/s; 0.25 m/s (ISO 10218's reduced speed) is a good first run.
    max_angular_speed : float
        Largest TCP turning rate implied by consecutive targets, rad/s (default 1.0;
        the Panda allows 2.5).
    max_force, max_torque : float
        Largest feed-forward force (N) and torque (Nm) norm. Defaults 40 N and 10 Nm:
        twice the 20 N the force experiments command, far below what hurts the arm,
        0 forbids any feed-forward wrench.
    watchdog_timeout : float
        Longest time without a Command before the compliant hold, s (default 0.1).
    hold_stiffness : array_like, shape (6,)
        Stiffness of the compliant hold (N/m, Nm/rad), at most ``max_stiffness``.
        Default 200 N/m and 20 Nm/rad: a hand moves the TCP 5 cm with 10 N, while
        gravity compensation keeps the arm in place (the stiffness only has to reject
        model error).
    hold_damping_ratio : float
        Damping ratio ζ > 0 of the hold (default 1.0, critical).
    """

    workspace_min: Sequence[float] | np.ndarray = (0.2, -0.5, 0.0)
    workspace_max: Sequence[float] | np.ndarray = (0.8, 0.5, 0.8)
    max_stiffness: Sequence[float] | np.ndarray = (3000.0, 3000.0, 3000.0, 300.0, 300.0, 300.0)
    max_stiffness_rate: float = 10000.0
    max_rotational_stiffness_rate: float = 1000.0
    max_speed: float = 0.5
    max_angular_speed: float = 1.0
    max_force: float = 40.0
    max_torque: float = 10.0
    watchdog_timeout: float = 0.1
    hold_stiffness: Sequence[float] | np.ndarray = (200.0, 200.0, 200.0, 20.0, 20.0, 20.0)
    hold_damping_ratio: float = 1.0

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        lo = finite_array("workspace_min", self.workspace_min, ((3,),))
        hi = finite_array("workspace_max", self.workspace_max, ((3,),))
        if np.any(lo >= hi):
            raise InvalidArgumentError(f"workspace_min must be below workspace_max on every "
                                       f"axis, got workspace_min={lo}, workspace_max={hi}")
        kmax = finite_array("max_stiffness", self.max_stiffness, ((6,),))
        if np.any(kmax <= 0):
            raise InvalidArgumentError(f"max_stiffness must be positive, got {kmax}")
        hold = finite_array("hold_stiffness", self.hold_stiffness, ((6,),))
        if np.any(hold < 0) or np.any(hold > kmax):
            raise InvalidArgumentError(f"hold_stiffness must lie in [0, max_stiffness={kmax}], "
                                       f"got {hold}")
        for name, arr in (("workspace_min", lo), ("workspace_max", hi),
                          ("max_stiffness", kmax), ("hold_stiffness", hold)):
            arr.flags.writeable = False
            set_(self, name, arr)
        for name in ("max_stiffness_rate", "max_rotational_stiffness_rate", "max_speed",
                     "max_angular_speed", "watchdog_timeout", "hold_damping_ratio"):
            set_(self, name, finite_scalar(name, getattr(self, name), 0.0, np.inf, low_open=True))
        for name in ("max_force", "max_torque"):
            set_(self, name, finite_scalar(name, getattr(self, name), 0.0))

    @classmethod
    def from_dict(cls, config: dict[str, Any]) -> SafetyLimits:
        """Limits from a dict of field names (see the class); missing ones keep their defaults.

        Raises
        ------
        InvalidArgumentError
            For a key that is no field (the message lists the valid ones) or a bad value.
        """
        if not isinstance(config, dict):
            raise InvalidArgumentError(
                f"config must be a dict of safety limits, got {type(config).__name__}")
        return cls(**known_keys("safety limit", config, {f.name for f in fields(cls)}))

    @classmethod
    def from_json(cls, path: str | Path) -> SafetyLimits:
        """Limits from a JSON file holding one object (see :meth:`from_dict`)."""
        try:
            config = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise InvalidArgumentError(f"path {str(path)!r} is not a readable JSON file of "
                                       f"safety limits: {exc}") from exc
        return cls.from_dict(config)

    def to_dict(self) -> dict[str, Any]:
        """The limits as plain floats and lists (JSON-ready; :meth:`from_dict` reads it back)."""
        out: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            out[f.name] = value.tolist() if isinstance(value, np.ndarray) else float(value)
        return out


@dataclass(frozen=True, eq=False)
class _Goal:
    """The last requested Command after the per-Command limits; stiffness as (6, 6)."""

    position: np.ndarray
    orientation: np.ndarray
    stiffness: np.ndarray
    damping_ratio: float | None = None
    wrench: np.ndarray | None = None
    velocity: np.ndarray | None = None
    gripper: GripperCommand = None


class SafetyLayer:
    """Limits every Command on its way to ``backend``; holds compliantly when in doubt.

    Drive it with :meth:`run` (a producer called once per control period), or by hand:
    :meth:`send` each new Command and :meth:`tick` every control period in which none
    arrived (the watchdog and the rate limits live there), then ``backend.advance()``.

    Parameters
    ----------
    backend : Backend
        A connected backend.
    limits : SafetyLimits, optional
        The limits (default: :class:`SafetyLimits` ()). Stiffness and wrench limits are
        further lowered to what ``backend.capabilities`` can realise.
    """

    def __init__(self, backend: Backend, limits: SafetyLimits | None = None) -> None:
        if not isinstance(backend, Backend):
            raise InvalidArgumentError(
                f"backend must be a vistiff.backends.Backend, got {type(backend).__name__}")
        if limits is None:
            limits = SafetyLimits()
        elif not isinstance(limits, SafetyLimits):
            raise InvalidArgumentError(
                f"limits must be a SafetyLimits (see SafetyLimits.from_dict), "
                f"got {type(limits).__name__}")
        self._backend, self._limits = backend, limits
        caps = backend.capabilities
        self._kmax = np.minimum(limits.max_stiffness, caps.max_stiffness)
        self._fmax = min(limits.max_force, caps.max_force)
        self._tmax = min(limits.max_torque, caps.max_torque)
        rates = np.repeat([limits.max_stiffness_rate, limits.max_rotational_stiffness_rate], 3)
        # Coupling entries K_ij (N/rad) get the geometric mean of their two axes' rates.
        self._k_rate = np.sqrt(np.outer(rates, rates))
        self._counts = dict.fromkeys(LIMIT_NAMES, 0)
        self._started = False
        self._holding = False
        self._sent: _Goal | None = None
        self._goal: _Goal | None = None
        self._t_prev = self._t_cmd = 0.0
        self._local = np.empty(3)

    # ------------------------------------------------------------ properties
    @property
    def backend(self) -> Backend:
        """The backend the limited Commands go to."""
        return self._backend

    @property
    def limits(self) -> SafetyLimits:
        """The limits as configured (before lowering to the backend's capabilities)."""
        return self._limits

    @property
    def counts(self) -> dict[str, int]:
        """How many Commands (or ticks) each limit acted on since construction."""
        return dict(self._counts)

    @property
    def holding(self) -> bool:
        """Whether the compliant hold is on (until the next Command)."""
        return self._holding

    # ------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Take the robot's present pose and stiffness as the reference of the rate limits.

        Called by :meth:`run`, on entering the ``with`` block, and by the first
        :meth:`filter`, :meth:`send` or :meth:`tick` otherwise.

        Raises
        ------
        BackendError
            If the TCP is outside the workspace box: move it inside first (the layer
            would otherwise have to jump the target onto the box).
        """
        state = self._backend.state()
        lo, hi = self._limits.workspace_min, self._limits.workspace_max
        if np.any(state.position < lo) or np.any(state.position > hi):
            raise BackendError(
                f"the TCP at {np.round(state.position, 4).tolist()} m is outside the workspace "
                f"box [{np.asarray(lo).tolist()}, {np.asarray(hi).tolist()}]; move the robot "
                "inside before starting")
        self._sent = self._goal = _Goal(state.position.copy(), state.orientation.copy(),
                                        state.stiffness.copy())
        # A robot already stiffer than the limits is ramped down by the first ticks.
        self._goal = _Goal(self._sent.position, self._sent.orientation,
                           self._bounded_stiffness(state.stiffness))
        # As if the present pose had been commanded one period ago: the first Command may
        # then move one period's worth, like every later one.
        self._t_prev = state.time - self._backend.control_period
        self._t_cmd = state.time
        self._holding = False
        self._started = True

    def __enter__(self) -> SafetyLayer:
        self.start()
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if exc is not None:
            self._stop(exc)
        elif not self._holding and self._backend.connected:
            # Leaving the block without a producer: what the watchdog would do 0.1 s later.
            self._hold(None)

    # ------------------------------------------------------------ commands
    def filter(self, cmd: Command, now: float) -> Command:
        """The Command that the limits let through at time ``now`` (s, the backend's clock).

        The layer remembers the result as sent (use it for dry runs, or send it
        yourself); :meth:`send` is ``filter`` plus ``backend.send``.

        Raises
        ------
        InvalidArgumentError
            If ``cmd`` is not a valid Command (non-finite after tampering, a stiffness
            that is not SPD or is negative), or ``now`` is before the last Command.
        """
        out, goal, now = self._plan(cmd, now)
        self._commit(out, goal, now)
        return out

    def send(self, cmd: Command, now: float) -> Command:
        """Limit ``cmd`` (see :meth:`filter`) and send the result; returns what was sent."""
        out, goal, now = self._plan(cmd, now)
        self._backend.send(out)
        self._commit(out, goal, now)
        return out

    def tick(self, now: float) -> Command | None:
        """Call once per control period in which no Command arrived.

        Engages the compliant hold once ``watchdog_timeout`` passed since the last
        Command; otherwise moves on towards a Command the rate limits have not let
        through in full yet. Returns what was sent, or None.
        """
        now = self._checked_time(now)
        if self._holding:
            return None
        if now - self._t_cmd >= self._limits.watchdog_timeout - _EPS_TIME:
            self._count("watchdog", "no Command for %.3f s: holding compliantly",
                        now - self._t_cmd)
            return self._hold("watchdog")
        if self._reached():
            return None
        out = self._toward(self._targets()[0], self._interval(now))
        self._backend.send(out)
        self._sent, self._t_prev = _as_goal(out), now
        return out

    def hold(self) -> Command:
        """Hold the measured pose compliantly now (``hold_stiffness``, no wrench)."""
        self._ensure_started()
        return self._hold(None)

    def run(self, producer: Producer, duration: float) -> dict[str, int]:
        """Call ``producer(state)`` every control period for ``duration`` s and send its
        Commands through the limits (None = nothing new: the watchdog counts).

        On any exception, Ctrl-C (KeyboardInterrupt) included, the robot is left holding
        its measured pose compliantly and the exception propagates.

        Returns
        -------
        dict
            :attr:`counts` at the end.
        """
        if not callable(producer):
            raise InvalidArgumentError(f"producer must be callable, got {producer!r}")
        duration = finite_scalar("duration", duration, 0.0, np.inf, low_open=True)
        ticks = max(1, round(duration / self._backend.control_period))
        self.start()
        try:
            for _ in range(ticks):
                state = self._backend.state()
                cmd = producer(state)
                if cmd is None:
                    self.tick(state.time)
                else:
                    self.send(cmd, state.time)
                self._backend.advance()
        except BaseException as exc:
            self._stop(exc)
            raise
        logger.info("safety layer ran %d ticks; limits acted: %s", ticks,
                    {k: v for k, v in self._counts.items() if v})
        return self.counts

    # ------------------------------------------------------------ internals
    def _ensure_started(self) -> None:
        if not self._started:
            self.start()

    def _targets(self) -> tuple[_Goal, _Goal]:
        """The requested goal and the last sent one (both set by :meth:`start`)."""
        assert self._goal is not None and self._sent is not None, "start() sets both"
        return self._goal, self._sent

    def _checked_time(self, now: float) -> float:
        self._ensure_started()
        now = finite_scalar("now", now)
        if now < self._t_prev - _EPS_TIME:
            raise InvalidArgumentError(
                f"now must not go back in time: got {now} s after a Command at {self._t_prev} "
                "s (after a simulation reset, call start() again)")
        return now

    def _reached(self) -> bool:
        """Whether the last sent target and stiffness are the requested ones (to round-off:
        a Command normalises its quaternion again, and q and −q are one rotation)."""
        goal, sent = self._targets()
        mujoco.mju_subQuat(self._local, goal.orientation, sent.orientation)
        return bool(np.linalg.norm(goal.position - sent.position) <= 1e-12
                    and np.linalg.norm(self._local) <= 1e-12
                    and np.max(np.abs(goal.stiffness - sent.stiffness)) <= 1e-9)

    def _plan(self, cmd: Command, now: float) -> tuple[Command, _Goal, float]:
        now = self._checked_time(now)
        goal = self._bounded(_revalidated(cmd))
        return self._toward(goal, self._interval(now)), goal, now

    def _interval(self, now: float) -> float:
        """Time the next step may cover: since the last send, but at most one period. The
        backend jumps to what it is sent, so a long silence must not allow a long jump."""
        return min(max(now - self._t_prev, 0.0), self._backend.control_period)

    def _commit(self, out: Command, goal: _Goal, now: float) -> None:
        self._sent, self._goal = _as_goal(out), goal
        self._t_prev = self._t_cmd = now
        self._holding = False

    def _count(self, name: str, message: str, *args: object) -> None:
        self._counts[name] += 1
        if self._counts[name] == 1:
            logger.warning("safety limit %r acts: " + message
                           + " (logged at DEBUG from now on)", name, *args)
        else:
            logger.debug("safety limit %r acts: " + message, name, *args)

    def _bounded(self, cmd: Command) -> _Goal:
        """The per-Command limits: workspace, stiffness, wrench, velocity feed-forward."""
        lim = self._limits
        pos = np.clip(cmd.position, lim.workspace_min, lim.workspace_max)
        if not np.array_equal(pos, cmd.position):
            self._count("workspace", "target %s m clipped to %s", cmd.position, pos)
        wrench = cmd.wrench
        if wrench is not None:
            wrench = np.concatenate((self._norm_clip("force", wrench[:3], self._fmax),
                                     self._norm_clip("torque", wrench[3:], self._tmax)))
        velocity = cmd.velocity
        if velocity is not None:
            lin = _scaled(velocity[:3], lim.max_speed)
            ang = _scaled(velocity[3:], lim.max_angular_speed)
            if lin is not None or ang is not None:
                self._count("velocity", "velocity feed-forward %s scaled down", velocity)
                velocity = np.concatenate((velocity[:3] if lin is None else lin,
                                           velocity[3:] if ang is None else ang))
        return _Goal(pos, cmd.orientation, self._bounded_stiffness(cmd.stiffness),
                     cmd.damping_ratio, wrench, velocity, cmd.gripper)

    def _norm_clip(self, name: str, vec: np.ndarray, limit: float) -> np.ndarray:
        out = _scaled(vec, limit)
        if out is None:
            return vec
        self._count(name, "feed-forward %s %s scaled to norm %g", name, vec, limit)
        return out

    def _bounded_stiffness(self, k: np.ndarray | None) -> np.ndarray:
        """(6, 6) stiffness requested by a Command's (3,), (6,) or (6, 6) field, clipped."""
        if k is None:
            return self._targets()[0].stiffness
        if k.ndim == 1:
            if np.any(k < 0):
                raise InvalidArgumentError(f"cmd.stiffness must be non-negative, got {k}")
            # A (3,) stiffness keeps the rotational block (the Command's contract).
            mat = self._targets()[0].stiffness.copy()
            n = k.shape[0]
            mat[:n, :] = 0.0
            mat[:, :n] = 0.0
            mat[np.arange(n), np.arange(n)] = k
        else:
            mat = spd_matrix("cmd.stiffness", k)
        diag = np.diag(mat)
        if not np.count_nonzero(mat - np.diag(diag)):
            if np.all(diag <= self._kmax):
                return mat
            clipped = np.diag(np.minimum(diag, self._kmax))
        else:
            # Clip in the metric of the limit: xᵀKx ≤ xᵀK_max x for every x; keeps directions.
            s = np.sqrt(self._kmax)
            w, v = np.linalg.eigh(mat / np.outer(s, s))
            if w[-1] <= 1.0:
                return mat
            clipped = (v * np.minimum(w, 1.0)) @ v.T * np.outer(s, s)
            clipped = 0.5 * (clipped + clipped.T)
        self._count("stiffness", "stiffness diagonal %s clipped to %s", diag, np.diag(clipped))
        return clipped

    def _toward(self, goal: _Goal, dt: float) -> Command:
        """Move the last sent target and stiffness towards ``goal`` within dt's rate limits."""
        sent, lim = self._targets()[1], self._limits
        pos = goal.position
        step = goal.position - sent.position
        dist, reach = float(np.linalg.norm(step)), lim.max_speed * dt
        if dist > reach:
            pos = sent.position + step * (reach / dist)
            self._count("speed", "target moves %.4g m in %.4g s; limited to %.4g m",
                        dist, dt, reach)
        quat = goal.orientation
        mujoco.mju_subQuat(self._local, goal.orientation, sent.orientation)
        angle, turn = float(np.linalg.norm(self._local)), lim.max_angular_speed * dt
        if angle > turn:
            quat = sent.orientation.copy()
            mujoco.mju_quatIntegrate(quat, self._local, turn / angle)
            self._count("angular_speed", "target turns %.4g rad in %.4g s; limited to %.4g rad",
                        angle, dt, turn)
        k = goal.stiffness
        dk = goal.stiffness - sent.stiffness
        need = float(np.max(np.abs(dk) / self._k_rate))  # s the full change takes at the limit
        if need > dt:
            k = sent.stiffness + dk * (dt / need)
            self._count("stiffness_rate", "stiffness change needs %.4g s, %.4g s allowed",
                        need, dt)
        return Command(pos, quat, stiffness=_compact(k), damping_ratio=goal.damping_ratio,
                       wrench=goal.wrench, velocity=goal.velocity, gripper=goal.gripper)

    def _hold(self, reason: str | None) -> Command:
        """Send a compliant hold of the measured pose; bypasses the rate limits, since it
        moves the target to where the robot is (the spring force drops to ~0)."""
        state = self._backend.state()
        lim = self._limits
        pos = np.clip(state.position, lim.workspace_min, lim.workspace_max)
        if not np.array_equal(pos, state.position):
            self._count("workspace", "hold position %s m clipped to %s", state.position, pos)
        k = np.minimum(lim.hold_stiffness, self._kmax)
        cmd = Command(pos, state.orientation, stiffness=k, damping_ratio=lim.hold_damping_ratio)
        self._backend.send(cmd)
        self._sent = self._goal = _as_goal(cmd)
        self._t_prev = max(self._t_prev, state.time)
        self._holding = True
        logger.warning("compliant hold at %s m, stiffness %s (%s)", np.round(pos, 4),
                       k, reason or "requested")
        return cmd

    def _stop(self, exc: BaseException) -> None:
        """The clean stop: hold compliantly; if even that fails, say so on the exception."""
        self._counts["stop"] += 1
        logger.error("stopping on %s: %s; holding compliantly", type(exc).__name__, exc)
        try:
            self._hold("stop")
        except Exception as hold_exc:
            logger.critical("the safety layer could not hold the robot: %r", hold_exc)
            exc.add_note(f"the safety layer could not hold the robot: {hold_exc!r}")


def _revalidated(cmd: Command) -> Command:
    """``cmd`` built again: every check of :class:`Command` runs on its present fields."""
    if not isinstance(cmd, Command):
        raise InvalidArgumentError(f"cmd must be a vistiff.Command, got {type(cmd).__name__}")
    return Command(cmd.position, cmd.orientation, stiffness=cmd.stiffness,
                   damping_ratio=cmd.damping_ratio, wrench=cmd.wrench, velocity=cmd.velocity,
                   gripper=cmd.gripper)


def _as_goal(cmd: Command) -> _Goal:
    """What a sent Command asks for, stiffness as (6, 6) (a sent one is always (6,)/(6, 6))."""
    k = cmd.stiffness
    assert k is not None, "a sent Command carries its stiffness"
    return _Goal(cmd.position.copy(), cmd.orientation.copy(),
                 np.diag(k) if k.ndim == 1 else k.copy(), cmd.damping_ratio,
                 cmd.wrench, cmd.velocity, cmd.gripper)


def _compact(k: np.ndarray) -> np.ndarray:
    """A (6, 6) stiffness as its (6,) diagonal when it is diagonal (what every backend takes)."""
    diag = np.diag(k)
    return diag.copy() if not np.count_nonzero(k - np.diag(diag)) else k


def _scaled(vec: np.ndarray, limit: float) -> np.ndarray | None:
    """``vec`` scaled down to the norm ``limit``, or None if it is within it."""
    norm = float(np.linalg.norm(vec))
    return None if norm <= limit else vec * (limit / norm)  # norm > limit ≥ 0
