"""Cartesian impedance control of the Panda at the physics rate (1 kHz by default).

τ = Jᵀ(−K x̃ − D ẋ̃ + F_ff) + c(q, q̇) + g(q) + N τ_ns

with x̃ = x − x_d (position and rotation vector), ẋ̃ = ẋ − ẋ_d, D designed from K
(unit-mass D = 2ζ√K, or inertia-aware from Λ = (J M⁻¹ Jᵀ)⁻¹), the inertia-shaping
law F = Λẍ_d − Dẋ̃ − Kx̃ of Xia et al. 2025 (eq. 30) as an option, franka_ros-style
per-tick filters on target and stiffness, a stiffness rate limit, the Panda's
torque and torque-rate limits, and an optional energy tank.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from typing import Literal

import mujoco
import numpy as np

from vistiff._checks import finite_array, finite_scalar, spd_matrix, unit_quaternion
from vistiff.command import Command
from vistiff.control import _kernel as kn
from vistiff.errors import InvalidArgumentError, StiffnessLimitWarning
from vistiff.robot import panda_params as P
from vistiff.robot.robot import Robot

#: Default stiffness: 1000 N/m translational, 50 Nm/rad rotational.
DEFAULT_STIFFNESS = (1000.0, 1000.0, 1000.0, 50.0, 50.0, 50.0)
#: Default upper bound on stiffness (N/m, Nm/rad), about what a real Panda sustains.
DEFAULT_MAX_STIFFNESS = (5000.0, 5000.0, 5000.0, 500.0, 500.0, 500.0)


class CartesianImpedance:
    """Variable Cartesian impedance controller writing joint torques to ``data.ctrl``.

    Call :meth:`update` once per physics step between ``mj_step1`` and
    ``mj_step2`` (``Task.step`` does this). It never touches ``qfrc_applied`` or
    ``xfrc_applied``.

    Parameters
    ----------
    robot : Robot
        The Panda to drive.
    stiffness : array_like, shape (3,), (6,), (3, 3) or (6, 6)
        Initial stiffness (N/m, Nm/rad), see :meth:`set_stiffness`.
    damping_ratio : float
        ζ > 0 of the damping design (1 = critical).
    damping : {"unit", "inertia"}
        "unit": D = 2ζ√K (franka_ros); "inertia": double diagonalisation of Λ
        and K, critically damped (ζ = 1) for the arm's real task-space inertia
        Λ = (J M⁻¹ Jᵀ)⁻¹ in every modal direction.
    law : {"impedance", "inertia_shaping"}
        "inertia_shaping" adds Λẍ_d (target acceleration feed-forward, eq. 30
        of the sEMG paper) and implies the dynamically consistent nullspace.
    target_filter, stiffness_filter : float in (0, 1]
        Per-tick first-order filter coefficient α in x ← αx_cmd + (1−α)x
        (franka_ros uses 0.005 at 1 kHz, a 0.2 s time constant). Defaults: the
        target is not filtered (producers stream it at 1 kHz), the stiffness is
        filtered like franka_ros, since a stiffness step is what excites the arm.
    stiffness_rate_limit : float or None
        Largest change of any stiffness entry per second (N/m/s); None = no limit.
    max_stiffness : array_like, shape (6,)
        Upper bound per axis; larger commands are clipped with a
        :class:`~vistiff.errors.StiffnessLimitWarning`, or rejected if ``strict``.
    strict : bool
        Reject (ValueError) instead of clip stiffness above ``max_stiffness``.
    nullspace_stiffness : float
        Joint stiffness (Nm/rad) of the posture task in the nullspace; damping 2√k.
    nullspace_target : array_like, shape (7,), optional
        Posture the nullspace pulls to (rad); defaults to the joint angles at
        :meth:`reset`.
    torque_rate_limit : float
        Largest torque change per second (Nm/s), 1000 for the Panda.
    energy_tank : bool
        Keep passivity while the stiffness varies: the variable part of K draws
        energy from a tank of ``tank_capacity`` J and is switched off while the
        tank would fall below ``tank_threshold`` J.
    tank_capacity, tank_threshold : float
        T̄ and ε of the tank (J); defaults 10 and 0.1 (Ferraguti et al.).
    tank_base_stiffness : array_like, shape (6,) or (6, 6), optional
        The constant, always-passive part of K that needs no tank (default 0).
    """

    def __init__(
        self,
        robot: Robot,
        *,
        stiffness: Sequence[float] | np.ndarray = DEFAULT_STIFFNESS,
        damping_ratio: float = 1.0,
        damping: Literal["unit", "inertia"] = "unit",
        law: Literal["impedance", "inertia_shaping"] = "impedance",
        target_filter: float = 1.0,
        stiffness_filter: float = 0.005,
        stiffness_rate_limit: float | None = None,
        max_stiffness: Sequence[float] = DEFAULT_MAX_STIFFNESS,
        strict: bool = False,
        nullspace_stiffness: float = 10.0,
        nullspace_target: Sequence[float] | None = None,
        torque_rate_limit: float = P.TAU_RATE_MAX,
        energy_tank: bool = False,
        tank_capacity: float = 10.0,
        tank_threshold: float = 0.1,
        tank_base_stiffness: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        if damping not in ("unit", "inertia"):
            raise InvalidArgumentError(f"damping must be 'unit' or 'inertia', got {damping!r}")
        if law not in ("impedance", "inertia_shaping"):
            raise InvalidArgumentError(
                f"law must be 'impedance' or 'inertia_shaping', got {law!r}"
            )
        for name, flag in (("strict", strict), ("energy_tank", energy_tank)):
            if not isinstance(flag, (bool, np.bool_)):
                raise InvalidArgumentError(f"{name} must be True or False, got {flag!r}")
        self.robot = robot
        self.model, self.data = robot.model, robot.data
        dt = float(self.model.opt.timestep)
        self.strict = bool(strict)
        self.max_stiffness = finite_array("max_stiffness", max_stiffness, ((6,),))
        if np.any(self.max_stiffness <= 0):
            raise InvalidArgumentError(
                f"max_stiffness must be positive, got {self.max_stiffness}"
            )
        prm = np.zeros(kn.PARAM_SIZE)
        prm[kn.A_TARGET] = finite_scalar("target_filter", target_filter, 0.0, 1.0, True)
        prm[kn.A_STIFF] = finite_scalar("stiffness_filter", stiffness_filter, 0.0, 1.0, True)
        prm[kn.K_RATE] = (
            np.inf if stiffness_rate_limit is None
            else finite_scalar("stiffness_rate_limit", stiffness_rate_limit, 0.0, np.inf,
                               True) * dt
        )
        prm[kn.ZETA] = finite_scalar("damping_ratio", damping_ratio, 0.0, np.inf, True)
        prm[kn.DAMP_INERTIA] = float(damping == "inertia")
        prm[kn.SHAPING] = float(law == "inertia_shaping")
        k_ns = finite_scalar("nullspace_stiffness", nullspace_stiffness, 0.0)
        prm[kn.K_NS], prm[kn.D_NS] = k_ns, 2.0 * np.sqrt(k_ns)
        prm[kn.TAU_RATE] = finite_scalar("torque_rate_limit", torque_rate_limit, 0.0, np.inf,
                                         True) * dt
        prm[kn.TANK_ON] = float(bool(energy_tank))
        prm[kn.TANK_MAX] = finite_scalar("tank_capacity", tank_capacity, 0.0, np.inf, True)
        prm[kn.TANK_EPS] = finite_scalar("tank_threshold", tank_threshold, 0.0,
                                         prm[kn.TANK_MAX])
        prm[kn.DT] = dt
        self._prm = prm
        self._ns_target = (
            None if nullspace_target is None
            else finite_array("nullspace_target", nullspace_target, ((7,),))
        )
        if self._ns_target is not None and (
            np.any(self._ns_target < robot.q_min) or np.any(self._ns_target > robot.q_max)
        ):
            raise InvalidArgumentError(
                f"nullspace_target must lie within the joint limits, got {self._ns_target}")
        kbase = (
            np.zeros((6, 6)) if tank_base_stiffness is None
            else self._as_matrix("tank_base_stiffness", tank_base_stiffness, np.zeros((6, 6)))
        )
        self._inertial = damping == "inertia" or law == "inertia_shaping"

        nv = self.model.nv
        self._s = np.zeros(kn.STATE_SIZE)
        self._mats = np.zeros((kn.MAT_LAYERS, 6, 6))
        self._tmp = np.zeros(kn.TMP_SIZE)
        self._kcmd, self._k, self._d = (self._mats[i] for i in (kn.K_CMD, kn.K_ACT, kn.DAMP))
        self._mats[kn.K_BASE] = kbase
        self._jac = np.zeros((6, nv))
        self._jacp, self._jacr = self._jac[:3], self._jac[3:]
        self._jminv = np.zeros((6, nv))
        self._tau_max = robot.tau_max.copy()
        self._d0 = int(robot.dof_slice.start)
        d = self.data
        # Views into MjData: they stay valid for the data's lifetime and cost nothing per tick.
        self._p = d.site_xpos[robot.tcp_id]
        self._r = d.site_xmat[robot.tcp_id]
        self._q = d.qpos[robot.qpos_slice]
        self._qd = d.qvel[robot.dof_slice]
        self._bias = d.qfrc_bias[robot.dof_slice]
        self._ctrl = d.ctrl[robot.ctrl_slice]
        # Prebuilt argument tuples: attribute lookups would cost more than the law itself.
        self._jac_args = (self.model, d, self._jacp, self._jacr, robot.tcp_id)
        self._solve_args = (self.model, d, self._jminv, self._jac)
        self._tick_args = (
            self._p, self._r, self._jac, self._jminv, self._d0, self._q, self._qd, self._bias,
            self._ctrl, self._s, self._prm, self._mats, self._tau_max, self._tmp,
        )
        self._kcmd[:] = np.diag(DEFAULT_STIFFNESS)  # what a (3,) stiffness leaves in place
        self._kcmd[:] = self._prepare_stiffness(stiffness)
        self._initial = (self._kcmd.copy(), float(prm[kn.ZETA]))
        self.reset()

    # ------------------------------------------------------------------ inputs
    def _as_matrix(self, name: str, k: Sequence[float] | np.ndarray,
                   current: np.ndarray) -> np.ndarray:
        """Turn a (3,), (6,), (3,3) or (6,6) stiffness into a (6,6) SPD matrix."""
        return self._to_matrix(name, finite_array(name, k, ((3,), (6,), (3, 3), (6, 6))),
                               current)

    @staticmethod
    def _to_matrix(name: str, arr: np.ndarray, current: np.ndarray) -> np.ndarray:
        """:meth:`_as_matrix` for an array already checked for shape and finiteness."""
        if arr.ndim == 1:
            if np.any(arr < 0):
                raise InvalidArgumentError(f"{name} must be non-negative, got {arr}")
            out = current.copy()
            n = arr.shape[0]
            out[:n, :] = 0.0
            out[:, :n] = 0.0
            out[np.arange(n), np.arange(n)] = arr
            return out
        arr = spd_matrix(name, arr)
        if arr.shape == (6, 6):
            return arr
        out = current.copy()
        out[:3, :] = 0.0
        out[:, :3] = 0.0
        out[:3, :3] = arr
        return out

    def _prepare_stiffness(self, k: Sequence[float] | np.ndarray) -> np.ndarray:
        arr = finite_array("stiffness", k, ((3,), (6,), (3, 3), (6, 6)))
        if arr.shape == (6,):  # the common case, fast: a diagonal
            if np.any(arr < 0):
                raise InvalidArgumentError(f"stiffness must be non-negative, got {arr}")
            if np.all(arr <= self.max_stiffness):
                return np.diag(arr)
        mat = self._to_matrix("stiffness", arr, self._kcmd)
        diag = np.diag(mat)
        if np.count_nonzero(mat - np.diag(diag)) == 0:
            if np.all(diag <= self.max_stiffness):
                return mat
            self._warn_or_reject(mat)
            return np.diag(np.minimum(diag, self.max_stiffness))
        # Clip in the metric of max_stiffness: xᵀKx ≤ xᵀK_max x for all x, which keeps
        # the directions of a full SPD matrix and is exact per axis for a diagonal one.
        s = np.sqrt(self.max_stiffness)
        w, v = np.linalg.eigh(mat / np.outer(s, s))
        if w[-1] <= 1.0 + 1e-9:
            return mat
        self._warn_or_reject(mat)
        mat = (v * np.minimum(w, 1.0)) @ v.T * np.outer(s, s)
        return 0.5 * (mat + mat.T)

    def _warn_or_reject(self, mat: np.ndarray) -> None:
        if self.strict:
            raise InvalidArgumentError(
                f"stiffness exceeds max_stiffness {self.max_stiffness.tolist()} "
                f"(strict=True): {np.round(mat, 3).tolist()}"
            )
        warnings.warn(
            f"stiffness {np.round(np.diag(mat), 3).tolist()} exceeds max_stiffness "
            f"{self.max_stiffness.tolist()}; clipped", StiffnessLimitWarning, stacklevel=4,
        )

    def set_target(self, pos: Sequence[float], quat: Sequence[float] | None = None,
                   velocity: Sequence[float] | None = None,
                   acceleration: Sequence[float] | None = None) -> None:
        """Set the target TCP pose (world frame).

        Parameters
        ----------
        pos : array_like, shape (3,)
            Target position, m.
        quat : array_like, shape (4,), optional
            Target orientation w-x-y-z (normalised); None keeps the current one.
        velocity : array_like, shape (6,), optional
            Target twist feed-forward (m/s, rad/s); None = zero.
        acceleration : array_like, shape (6,), optional
            Target acceleration (m/s², rad/s²), used by ``law="inertia_shaping"``.
        """
        p = finite_array("pos", pos, ((3,),))
        qt = None if quat is None else unit_quaternion("quat", quat)
        v = None if velocity is None else finite_array("velocity", velocity, ((6,),))
        a = (None if acceleration is None
             else finite_array("acceleration", acceleration, ((6,),)))
        self._write_target(p, qt, v, a)

    def _write_target(self, p: np.ndarray, qt: np.ndarray | None, v: np.ndarray | None,
                      a: np.ndarray | None) -> None:
        s = self._s
        s[kn.X_CMD:kn.X_CMD + 3] = p
        if qt is not None:
            s[kn.Q_CMD:kn.Q_CMD + 4] = qt
        s[kn.V_D:kn.V_D + 6] = 0.0 if v is None else v
        s[kn.A_D:kn.A_D + 6] = 0.0 if a is None else a

    def set_stiffness(self, k: Sequence[float] | np.ndarray) -> None:
        """Set the commanded stiffness.

        Parameters
        ----------
        k : array_like
            (3,) translational diagonal N/m (rotation unchanged); (6,) full
            diagonal N/m and Nm/rad; (3, 3) SPD translational block (rotation
            unchanged); (6, 6) SPD matrix. World frame.
        """
        self._kcmd[:] = self._prepare_stiffness(k)

    def set_damping_ratio(self, zeta: float) -> None:
        """Set the damping ratio ζ > 0 used by the damping design."""
        self._prm[kn.ZETA] = finite_scalar("damping_ratio", zeta, 0.0, np.inf, low_open=True)
        self._s[kn.DIRTY] = 1.0

    def set_wrench(self, wrench: Sequence[float] | None) -> None:
        """Set the feed-forward wrench (6,) (N, Nm, world frame) the TCP applies; None = 0."""
        w = np.zeros(6) if wrench is None else finite_array("wrench", wrench, ((6,),))
        self._s[kn.W_FF:kn.W_FF + 6] = w

    def command(self, cmd: Command) -> None:
        """Apply everything a :class:`~vistiff.Command` carries, atomically."""
        if not isinstance(cmd, Command):
            raise InvalidArgumentError(f"cmd must be a vistiff.Command, got {type(cmd).__name__}")
        k = None if cmd.stiffness is None else self._prepare_stiffness(cmd.stiffness)
        if cmd.gripper is not None and not self.robot.has_gripper:
            raise InvalidArgumentError("cmd.gripper is set but the robot has no gripper")
        # A Command's fields are validated on creation: write them directly.
        self._write_target(cmd.position, cmd.orientation, cmd.velocity, None)
        if k is not None:
            self._kcmd[:] = k
        if cmd.damping_ratio is not None:
            self._prm[kn.ZETA] = cmd.damping_ratio
            self._s[kn.DIRTY] = 1.0
        self._s[kn.W_FF:kn.W_FF + 6] = 0.0 if cmd.wrench is None else cmd.wrench
        if cmd.gripper is not None:
            self.robot.set_gripper(cmd.gripper)

    # ------------------------------------------------------------------ state
    @property
    def stiffness(self) -> np.ndarray:
        """Commanded stiffness (6, 6), after clipping (N/m, Nm/rad)."""
        return self._kcmd.copy()

    @property
    def active_stiffness(self) -> np.ndarray:
        """Stiffness in use this tick (6, 6), after filtering and rate limiting."""
        return self._k.copy()

    @property
    def damping(self) -> np.ndarray:
        """Damping in use (6, 6) (N s/m, Nm s/rad)."""
        return self._d.copy()

    @property
    def damping_ratio(self) -> float:
        """The damping ratio ζ of the design."""
        return float(self._prm[kn.ZETA])

    @property
    def target(self) -> tuple[np.ndarray, np.ndarray]:
        """Commanded target: position (3,) m and quaternion (4,) w-x-y-z."""
        s = self._s
        return s[kn.X_CMD:kn.X_CMD + 3].copy(), s[kn.Q_CMD:kn.Q_CMD + 4].copy()

    @property
    def pose_error(self) -> np.ndarray:
        """Last pose error x − x_d (6,): m, then rotation vector rad (world)."""
        return self._s[kn.ERR:kn.ERR + 6].copy()

    @property
    def wrench_command(self) -> np.ndarray:
        """Last Cartesian wrench the law asked for (6,), N and Nm, before torque limits."""
        return self._s[kn.FORCE:kn.FORCE + 6].copy()

    @property
    def energy_tank(self) -> bool:
        """Whether the energy tank is on."""
        return bool(self._prm[kn.TANK_ON])

    @property
    def tank_capacity(self) -> float:
        """T̄, the tank's capacity in J."""
        return float(self._prm[kn.TANK_MAX])

    @property
    def tank_energy(self) -> float:
        """Energy left in the tank, J."""
        return float(self._s[kn.TANK])

    @property
    def energy_injected(self) -> float:
        """Net energy the variable stiffness has delivered to the arm since reset, J.

        Tracked whether or not the tank is on, so runs with and without it compare.
        """
        return float(self._s[kn.E_INJ])

    @property
    def energy_recovered(self) -> float:
        """Dissipated energy returned to the tank since reset, J."""
        return float(self._s[kn.E_REC])

    @property
    def variable_stiffness_active(self) -> bool:
        """False while the tank is empty and only the base stiffness acts."""
        return not self.energy_tank or bool(self._s[kn.TANK_ON_NOW])

    # ------------------------------------------------------------------ loop
    def reset(self, defaults: bool = False) -> None:
        """Hold the current TCP pose: target = pose, filters settled, tank full.

        Call after the robot was placed (``mj_forward`` done).

        Parameters
        ----------
        defaults : bool
            Also restore the stiffness and damping ratio given at construction
            (``Task.reset`` does, so every episode starts alike).
        """
        if defaults:
            self._kcmd[:] = self._initial[0]
            self._prm[kn.ZETA] = self._initial[1]
        s = self._s
        s[:] = 0.0
        pos, quat = self.robot.tcp_pose()
        s[kn.X_CMD:kn.X_CMD + 3] = pos
        s[kn.X_D:kn.X_D + 3] = pos
        s[kn.Q_CMD:kn.Q_CMD + 4] = quat
        s[kn.Q_D:kn.Q_D + 4] = quat
        s[kn.TAU_PREV:kn.TAU_PREV + 7] = self._bias
        self._ctrl[:] = self._bias  # start from gravity compensation, within the rate limit
        q_ns = self._q if self._ns_target is None else self._ns_target
        s[kn.Q_NS:kn.Q_NS + 7] = q_ns
        s[kn.TANK] = self._prm[kn.TANK_MAX]
        s[kn.TANK_ON_NOW] = 1.0
        s[kn.DIRTY] = 1.0
        self._k[:] = self._kcmd

    def set_nullspace_target(self, q: Sequence[float]) -> None:
        """Set the posture (7,) rad, within the joint limits, the nullspace term pulls towards."""
        q = finite_array("q", q, ((7,),))
        if np.any(q < self.robot.q_min) or np.any(q > self.robot.q_max):
            raise InvalidArgumentError(f"q must lie within the Panda's joint limits, got {q}")
        self._s[kn.Q_NS:kn.Q_NS + 7] = q

    def update(self) -> None:
        """Compute this tick's torques and write them to ``data.ctrl`` (arm actuators).

        Expects MuJoCo's position and velocity stages to be current (after
        ``mj_step1`` or ``mj_forward``).
        """
        mujoco.mj_jacSite(*self._jac_args)
        if self._inertial:
            mujoco.mj_solveM(*self._solve_args)
        kn.impedance_tick(*self._tick_args)
