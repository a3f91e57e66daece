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
from numba import typeof

from vistiff._checks import (
    finite_array,
    finite_scalar,
    stiffness_matrix,
    unit_quaternion,
)
from vistiff.command import Command
from vistiff.control._arrays import MATRICES, PARAMS, PRM, SCRATCH, STATE
from vistiff.control._kernel import KernelArgs, impedance_tick
from vistiff.errors import InvalidArgumentError, StiffnessLimitWarning
from vistiff.robot import panda_params
from vistiff.robot.robot import Robot

#: Default stiffness: 1000 N/m translational, 50 Nm/rad rotational.
DEFAULT_STIFFNESS = (1000.0, 1000.0, 1000.0, 50.0, 50.0, 50.0)
#: Default upper bound on stiffness (N/m, Nm/rad), about what a real Panda sustains.
DEFAULT_MAX_STIFFNESS = (5000.0, 5000.0, 5000.0, 500.0, 500.0, 500.0)


class CartesianImpedance:
    """Variable Cartesian impedance controller writing joint torques to ``data.ctrl``.

    Call :meth:`tick` once per physics step between ``mj_step1`` and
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
        torque_rate_limit: float = panda_params.TAU_RATE_MAX,
        energy_tank: bool = False,
        tank_capacity: float = 10.0,
        tank_threshold: float = 0.1,
        tank_base_stiffness: Sequence[float] | np.ndarray | None = None,
    ) -> None:
        _check_modes(damping, law, strict, energy_tank)
        self.robot = robot
        self.model, self.data = robot.model, robot.data
        self.strict = bool(strict)
        self.max_stiffness = finite_array("max_stiffness", max_stiffness, ((6,),))
        if np.any(self.max_stiffness <= 0):
            raise InvalidArgumentError(
                f"max_stiffness must be positive, got {self.max_stiffness}"
            )
        self._prm = _params(
            float(self.model.opt.timestep), damping=damping, law=law,
            target_filter=target_filter, stiffness_filter=stiffness_filter,
            stiffness_rate_limit=stiffness_rate_limit, damping_ratio=damping_ratio,
            nullspace_stiffness=nullspace_stiffness, torque_rate_limit=torque_rate_limit,
            energy_tank=energy_tank, tank_capacity=tank_capacity, tank_threshold=tank_threshold)
        self._ns_target = (
            None if nullspace_target is None
            else self._within_joint_limits("nullspace_target", nullspace_target)
        )
        kbase = (
            np.zeros((6, 6)) if tank_base_stiffness is None
            else self._as_matrix("tank_base_stiffness", tank_base_stiffness, np.zeros((6, 6)))
        )
        self._allocate(inertial=damping == "inertia" or law == "inertia_shaping")
        self._mat.k_base[:] = kbase
        self._kcmd[:] = np.diag(DEFAULT_STIFFNESS)  # what a (3,) stiffness leaves in place
        self._kcmd[:] = self._prepare_stiffness(stiffness)
        self._initial = (self._kcmd.copy(), float(self._prm[PRM.zeta]))
        self.reset()

    def _allocate(self, inertial: bool) -> None:
        """The controller's arrays, their named views, and the tuple the compiled tick takes."""
        robot, d = self.robot, self.data
        nv = self.model.nv
        self._s = np.zeros(STATE.size)
        self._mats = np.zeros((MATRICES.size, 6, 6))
        self._st, self._mat = STATE.views(self._s), MATRICES.views(self._mats)
        self._kcmd, self._k, self._d = self._mat.k_cmd, self._mat.k, self._mat.damping
        self._jac = np.zeros((6, nv))
        self._jminv = np.zeros((6, nv))
        self._inertial = inertial
        # Views into MjData: they stay valid for the data's lifetime and cost nothing per tick.
        self._bias = d.qfrc_bias[robot.dof_slice]
        self._ctrl = d.ctrl[robot.ctrl_slice]
        self._q = d.qpos[robot.qpos_slice]
        self._kernel = KernelArgs(
            tcp_pos=d.site_xpos[robot.tcp_id], tcp_rot=d.site_xmat[robot.tcp_id],
            jac=self._jac, jminv=self._jminv, d0=int(robot.dof_slice.start), q=self._q,
            qdot=d.qvel[robot.dof_slice], bias=self._bias, tau=self._ctrl,
            tau_max=robot.tau_max.copy(), state=self._s, params=self._prm,
            matrices=self._mats, scratch=np.zeros(SCRATCH.size), tcp_site=int(robot.tcp_id),
            inertial=inertial)
        # Prebuilt argument tuples: attribute lookups would cost more than the law itself.
        self._jac_args = (self.model, d, self._jac[:3], self._jac[3:], robot.tcp_id)
        self._solve_args = (self.model, d, self._jminv, self._jac)
        # The compiled entry point for this tuple's types: skips numba's per-call dispatch.
        self._tick_entry = impedance_tick.compile((typeof(self._kernel),))
        error = self._st.error.view()
        error.flags.writeable = False
        self._error_view = error

    def _within_joint_limits(self, name: str, q: Sequence[float]) -> np.ndarray:
        arr = finite_array(name, q, ((7,),))
        if np.any(arr < self.robot.q_min) or np.any(arr > self.robot.q_max):
            raise InvalidArgumentError(f"{name} must lie within the joint limits, got {arr}")
        return arr

    # ------------------------------------------------------------------ inputs
    def _as_matrix(self, name: str, k: Sequence[float] | np.ndarray,
                   current: np.ndarray) -> np.ndarray:
        """Turn a (3,), (6,), (3,3) or (6,6) stiffness into a (6,6) SPD matrix."""
        return stiffness_matrix(name, finite_array(name, k, ((3,), (6,), (3, 3), (6, 6))),
                               current)

    def _prepare_stiffness(self, k: Sequence[float] | np.ndarray) -> np.ndarray:
        arr = finite_array("stiffness", k, ((3,), (6,), (3, 3), (6, 6)))
        if arr.shape == (6,):  # the common case, fast: a diagonal (array methods, not np.*)
            if (arr < 0).any():
                raise InvalidArgumentError(f"stiffness must be non-negative, got {arr}")
            if (arr <= self.max_stiffness).all():
                return np.diag(arr)
        mat = stiffness_matrix("stiffness", arr, self._kcmd)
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
        st = self._st
        st.x_cmd[:] = p
        if qt is not None:
            st.q_cmd[:] = qt
        st.v_d[:] = 0.0 if v is None else v
        st.a_d[:] = 0.0 if a is None else a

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

    def _set_checked(self, pos: np.ndarray, quat: np.ndarray, k: np.ndarray) -> None:
        """Target pose and diagonal stiffness from a caller whose values are valid by
        construction (the Gymnasium env's action mapping: ``pos`` (3,) finite m, ``quat``
        (4,) unit, ``k`` (6,) finite and non-negative): what :meth:`set_stiffness`,
        :meth:`set_target` and ``set_wrench(None)`` do, without checking again, every
        20 Hz step. A ``k`` above ``max_stiffness`` takes :meth:`set_stiffness`'s path."""
        if (k <= self.max_stiffness).all():
            kcmd = self._kcmd
            kcmd.fill(0.0)
            kcmd.flat[::7] = k
        else:
            self.set_stiffness(k)
        st = self._st
        st.x_cmd[:] = pos
        st.q_cmd[:] = quat
        st.v_d.fill(0.0)
        st.a_d.fill(0.0)
        st.w_ff.fill(0.0)

    def set_damping_ratio(self, zeta: float) -> None:
        """Set the damping ratio ζ > 0 used by the damping design."""
        self._prm[PRM.zeta] = finite_scalar("damping_ratio", zeta, 0.0, np.inf, low_open=True)
        self._st.redesign[0] = 1.0

    def set_wrench(self, wrench: Sequence[float] | None) -> None:
        """Set the feed-forward wrench (6,) (N, Nm, world frame) the TCP applies; None = 0."""
        w = np.zeros(6) if wrench is None else finite_array("wrench", wrench, ((6,),))
        self._st.w_ff[:] = w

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
            self._prm[PRM.zeta] = cmd.damping_ratio
            self._st.redesign[0] = 1.0
        self._st.w_ff[:] = 0.0 if cmd.wrench is None else cmd.wrench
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
        return float(self._prm[PRM.zeta])

    @property
    def target(self) -> tuple[np.ndarray, np.ndarray]:
        """Commanded target: position (3,) m and quaternion (4,) w-x-y-z."""
        return self._st.x_cmd.copy(), self._st.q_cmd.copy()

    @property
    def pose_error(self) -> np.ndarray:
        """Last pose error x − x_d (6,): m, then rotation vector rad (world)."""
        return self._st.error.copy()

    @property
    def pose_error_view(self) -> np.ndarray:
        """Read-only view (6,) of the last pose error, updated in place by every tick.

        For per-step meters (``Task.step``'s compiled loop): no copy, no call.
        """
        return self._error_view

    @property
    def wrench_command(self) -> np.ndarray:
        """Last Cartesian wrench the law asked for (6,), N and Nm, before torque limits."""
        return self._st.wrench.copy()

    @property
    def energy_tank(self) -> bool:
        """Whether the energy tank is on."""
        return bool(self._prm[PRM.tank_on])

    @property
    def tank_capacity(self) -> float:
        """T̄, the tank's capacity in J."""
        return float(self._prm[PRM.tank_capacity])

    @property
    def tank_energy(self) -> float:
        """Energy left in the tank, J."""
        return float(self._st.tank[0])

    @property
    def energy_injected(self) -> float:
        """Net energy the variable stiffness has delivered to the arm since reset, J.

        Tracked whether or not the tank is on, so runs with and without it compare.
        """
        return float(self._st.e_injected[0])

    @property
    def energy_recovered(self) -> float:
        """Dissipated energy returned to the tank since reset, J."""
        return float(self._st.e_recovered[0])

    @property
    def variable_stiffness_active(self) -> bool:
        """False while the tank is empty and only the base stiffness acts."""
        return not self.energy_tank or bool(self._st.tank_open[0])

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
            self._prm[PRM.zeta] = self._initial[1]
        st = self._st
        self._s[:] = 0.0
        pos, quat = self.robot.tcp_pose()
        st.x_cmd[:] = pos
        st.x_d[:] = pos
        st.q_cmd[:] = quat
        st.q_d[:] = quat
        st.tau_prev[:] = self._bias
        self._ctrl[:] = self._bias  # start from gravity compensation, within the rate limit
        st.q_ns[:] = self._q if self._ns_target is None else self._ns_target
        st.tank[0] = self._prm[PRM.tank_capacity]
        st.tank_open[0] = 1.0
        st.redesign[0] = 1.0
        self._k[:] = self._kcmd

    def set_nullspace_target(self, q: Sequence[float]) -> None:
        """Set the posture (7,) rad, within the joint limits, the nullspace term pulls towards."""
        self._st.q_ns[:] = self._within_joint_limits("q", q)

    @property
    def kernel_args(self) -> KernelArgs:
        """The one tuple the compiled tick reads and writes (for compiled simulation loops).

        Pass it to :func:`vistiff.control.impedance_tick` from numba code, after ``mj_jacSite`` into
        ``kernel_args.jac`` (and ``mj_solveM`` into ``kernel_args.jminv`` when
        ``kernel_args.inertial``): what :meth:`tick` does through the Python bindings.
        """
        return self._kernel

    def tick(self) -> None:
        """Compute this tick's torques and write them to ``data.ctrl`` (arm actuators).

        Expects MuJoCo's position and velocity stages to be current (after
        ``mj_step1`` or ``mj_forward``).
        """
        mujoco.mj_jacSite(*self._jac_args)
        if self._inertial:
            mujoco.mj_solveM(*self._solve_args)
        self._tick_entry(self._kernel)

    #: Former name of :meth:`tick`, kept for existing callers.
    update = tick


def _check_modes(damping: str, law: str, strict: object, energy_tank: object) -> None:
    if damping not in ("unit", "inertia"):
        raise InvalidArgumentError(f"damping must be 'unit' or 'inertia', got {damping!r}")
    if law not in ("impedance", "inertia_shaping"):
        raise InvalidArgumentError(f"law must be 'impedance' or 'inertia_shaping', got {law!r}")
    for name, flag in (("strict", strict), ("energy_tank", energy_tank)):
        if not isinstance(flag, (bool, np.bool_)):
            raise InvalidArgumentError(f"{name} must be True or False, got {flag!r}")


def _params(dt: float, *, damping: str, law: str, target_filter: float,
            stiffness_filter: float, stiffness_rate_limit: float | None, damping_ratio: float,
            nullspace_stiffness: float, torque_rate_limit: float, energy_tank: bool,
            tank_capacity: float, tank_threshold: float) -> np.ndarray:
    """The checked parameter array (layout ``PARAMS``); rates become per-tick steps."""
    prm = np.zeros(PARAMS.size)
    prm[PRM.target_alpha] = finite_scalar("target_filter", target_filter, 0.0, 1.0, True)
    prm[PRM.stiffness_alpha] = finite_scalar("stiffness_filter", stiffness_filter, 0.0, 1.0,
                                             True)
    prm[PRM.stiffness_step] = (
        np.inf if stiffness_rate_limit is None
        else finite_scalar("stiffness_rate_limit", stiffness_rate_limit, 0.0, np.inf,
                           True) * dt
    )
    prm[PRM.zeta] = finite_scalar("damping_ratio", damping_ratio, 0.0, np.inf, True)
    prm[PRM.inertia_damping] = float(damping == "inertia")
    prm[PRM.shaping] = float(law == "inertia_shaping")
    k_ns = finite_scalar("nullspace_stiffness", nullspace_stiffness, 0.0)
    prm[PRM.k_ns], prm[PRM.d_ns] = k_ns, 2.0 * np.sqrt(k_ns)
    prm[PRM.tau_step] = finite_scalar("torque_rate_limit", torque_rate_limit, 0.0, np.inf,
                                      True) * dt
    prm[PRM.tank_on] = float(bool(energy_tank))
    prm[PRM.tank_capacity] = finite_scalar("tank_capacity", tank_capacity, 0.0, np.inf, True)
    prm[PRM.tank_threshold] = finite_scalar("tank_threshold", tank_threshold, 0.0,
                                            prm[PRM.tank_capacity])
    prm[PRM.dt] = dt
    return prm
