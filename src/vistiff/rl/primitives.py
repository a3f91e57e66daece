"""Impedance primitives (HRL paper, Table I; MAPLE's library with VICES stiffness).

Each primitive is a closed-loop controller over *atomic steps* (one policy step of the
1 kHz impedance controller, 50 ms by default) with a step budget, and reports whether
it succeeded. Parameters arrive in [−1, 1]: positions map linearly into the task's
``primitive_workspace``, translational stiffness into its ``stiffness_range``; damping
is critical (``damping="inertia"`` with ζ = 1, built by :func:`make_task`) and the
orientation stiffness is fixed at 150 Nm/rad.

=========  =======================  ==========================================
primitive  parameters               behaviour
=========  =======================  ==========================================
reach      x y z (Kx Ky Kz)         move straight to (x, y, z)
grasp      x y z yaw (K…)           open above, descend, close the gripper
push       x y z dx dy dz (K…)      close, go above the start, descend, push by d
atomic     dx dy dz dyaw g (K…)     one VICES step from the measured pose
open       –                        open the gripper
close      –                        close the gripper
=========  =======================  ==========================================

In the static-stiffness mode (MAPLE) the same primitives run at one fixed stiffness and
the stiffness parameters are not part of the action.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

import vistiff
from vistiff._checks import finite_array, finite_scalar
from vistiff._quat import about, mul
from vistiff.command import Command
from vistiff.errors import InvalidArgumentError
from vistiff.rl import affordance
from vistiff.rl.adaptive import AdaptiveStiffness
from vistiff.tasks.base import Task

#: Primitive names in action-index order.
NAMES = ("reach", "grasp", "push", "atomic", "open", "close")
#: Motion parameters per primitive (stiffness comes on top for the variable mode).
MOTION_DIMS = {"reach": 3, "grasp": 4, "push": 6, "atomic": 5, "open": 0, "close": 0}
#: Primitives that carry three translational stiffness parameters.
STIFF = ("reach", "grasp", "push", "atomic")
#: Fixed orientation stiffness, Nm/rad (the authors' value).
ROT_STIFFNESS = 150.0
#: Approach height above grasp and push starts, m.
APPROACH = 0.08
#: Largest push displacement per axis, m.
MAX_PUSH = 0.15
#: Largest atomic translation (m) and yaw (rad).
MAX_ATOMIC = 0.05
MAX_ATOMIC_YAW = 0.3
#: Largest grasp yaw, rad (the gripper is symmetric under half turns).
MAX_YAW = np.pi / 2
#: Finger opening above which a closed gripper is taken to hold something, m.
HOLD_WIDTH = 0.005
#: Tool pointing straight down (w-x-y-z).
_DOWN = np.array([0.0, 1.0, 0.0, 0.0])

#: Atomic-step budgets of the stages of each primitive. MAPLE gives reach 15 steps of its
#: OSC; a 0.4 m reach of our impedance law needs 20 steps at 400 N/m and 33 at 100 N/m.
BUDGETS = {"reach": (30,), "grasp": (20, 15, 6), "push": (20, 12, 20), "atomic": (1,),
           "open": (6,), "close": (6,)}


@dataclass
class PrimitiveResult:
    """What one primitive call did.

    Attributes
    ----------
    name : str
    params : ndarray, shape (n,)
        The parameters as given, in [−1, 1].
    success : bool
        The primitive's own test: reach and push arrive within tolerance, grasp holds
        something, atomic/open/close always succeed.
    atomic_steps : int
        Atomic steps it used.
    affordance : float
        Score in [0, 1] at the time of the call.
    stiffness : ndarray, shape (atomic_steps, 3) or (0, 3)
        Translational stiffness (N/m) commanded in each atomic step; empty for open and
        close, which carry no stiffness.
    stopped : bool
        Cut short by the caller (episode budget spent).
    """

    name: str
    params: np.ndarray
    success: bool
    atomic_steps: int
    affordance: float
    stiffness: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    stopped: bool = False


def make_task(name: str, seed: int | None = None, **options) -> Task:
    """A task built for primitives: critical damping on the arm's own inertia (ζ = 1).

    Unit-mass damping 2√K under-damps the heavy arm at the HRL stiffness range
    (≤ 400 N/m): a reach overshot its target by 9 cm in our tests.
    """
    controller = dict(options.pop("controller", {}) or {})
    controller.setdefault("damping", "inertia")
    return vistiff.make(name, seed=seed, controller=controller, **options)


class ImpedancePrimitives:
    """The primitive library acting on one task.

    Parameters
    ----------
    task : Task
        A task with ``primitive_workspace`` set (``lift``, ``door``, ``push``, ``wipe``).
    variable_stiffness : bool
        True: stiffness is part of each primitive's parameters (the HRL paper). False:
        static stiffness ``static_stiffness`` (MAPLE).
    adaptive : bool
        Adapt the stiffness during a primitive (k̇ = β|e| − γE); needs variable stiffness.
    static_stiffness : float, optional
        N/m for the static mode; default the top of the task's range.
    atomic_dt : float
        Length of one atomic step, s (a multiple of 10 physics steps).
    tolerance : float
        Arrival tolerance of the final stage of reach, grasp and push, m.
    """

    def __init__(self, task: Task, variable_stiffness: bool = True, adaptive: bool = True,
                 static_stiffness: float | None = None, atomic_dt: float = 0.05,
                 tolerance: float = 0.015) -> None:
        if task.primitive_workspace is None:
            raise InvalidArgumentError(
                f"task {task.name!r} has no primitive_workspace; primitives support "
                "lift, door, push and wipe")
        if adaptive and not variable_stiffness:
            raise InvalidArgumentError("adaptive=True needs variable_stiffness=True: the static "
                                       "(MAPLE) mode keeps its stiffness fixed")
        self.task = task
        self.variable = bool(variable_stiffness)
        self.adaptive = bool(adaptive)
        self.k_min, self.k_max = (float(v) for v in task.stiffness_range)
        self.static_k = (self.k_max if static_stiffness is None else
                         finite_scalar("static_stiffness", static_stiffness, self.k_min,
                                       self.k_max))
        atomic_dt = finite_scalar("atomic_dt", atomic_dt, 0.0, 1.0, low_open=True)
        chunk = task.logic_every
        n = round(atomic_dt / task.timestep)
        if n < chunk or n % chunk or abs(n * task.timestep - atomic_dt) > 1e-9:
            raise InvalidArgumentError(f"atomic_dt must be a multiple of {chunk} physics steps "
                                       f"({chunk * task.timestep} s), got {atomic_dt}")
        self.physics_steps = n
        self.tolerance = finite_scalar("tolerance", tolerance, 0.0, 1.0, low_open=True)
        low, high = (np.asarray(v, dtype=np.float64) for v in task.primitive_workspace)
        self.low, self.high = low, high
        self._law = AdaptiveStiffness(self.k_min, self.k_max)
        # Without a gripper (wipe's pad) grasp, open and close would do nothing.
        self.names = NAMES if task.robot.has_gripper else ("reach", "push", "atomic")
        self.param_dims = {n: MOTION_DIMS[n] + (3 if self.variable and n in STIFF else 0)
                           for n in self.names}
        self.reset()

    # ------------------------------------------------------------ parameters
    def reset(self) -> None:
        """Forget the gripper state and orientation; call after ``task.reset``.

        The arm starts holding its pose at the top of the task's range (static mode: at
        the static stiffness); open and close keep whatever stiffness is active.
        """
        self._quat = self.task.robot.tcp_pose()[1]
        self._gripper = "open"
        k = self.static_k if not self.variable else self.k_max
        self.task.controller.set_stiffness(np.array([k, k, k] + [ROT_STIFFNESS] * 3))

    def _check(self, name: str, params: np.ndarray) -> np.ndarray:
        if name not in self.names:
            raise InvalidArgumentError(
                f"primitive must be one of {list(self.names)}, got {name!r}")
        p = finite_array("params", params, ((self.param_dims[name],),))
        return np.clip(p, -1.0, 1.0)

    def position(self, u: np.ndarray) -> np.ndarray:
        """Map (3,) in [−1, 1] into the workspace box, m."""
        return self.low + (np.clip(u, -1.0, 1.0) + 1.0) / 2.0 * (self.high - self.low)

    def stiffness_of(self, name: str, params: np.ndarray) -> np.ndarray | None:
        """Initial translational stiffness (3,) N/m a call asks for; None for open/close."""
        if name not in STIFF:
            return None
        if not self.variable:
            return np.full(3, self.static_k)
        u = np.clip(params[MOTION_DIMS[name]:MOTION_DIMS[name] + 3], -1.0, 1.0)
        return self.k_min + (u + 1.0) / 2.0 * (self.k_max - self.k_min)

    def affordance(self, name: str, params: np.ndarray) -> float:
        """Affordance score in [0, 1] of calling ``name`` with ``params`` now.

        Atomic, open and close score 1. The others score MAPLE's position affordance of
        their target (for push: its start) against the task's keypoints (0 where the task
        has none for them), coupled by the geometric mean with the stiffness affordance in
        the variable mode.
        """
        p = self._check(name, params)
        if name in ("atomic", "open", "close"):
            return 1.0
        kp = self.task.keypoints().get(name)
        # A primitive the task names no keypoints for has nothing to act on: afforded nowhere.
        a_pos = (0.0 if kp is None else
                 affordance.position(self.position(p[:3]), kp, self.task.affordance_threshold))
        if not self.variable:
            return a_pos
        a_stiff = affordance.stiffness(self.stiffness_of(name, p), self.k_min, self.k_max)
        return affordance.coupled(a_pos, a_stiff)

    # ------------------------------------------------------------ execution
    def execute(self, name: str, params: np.ndarray,
                on_step: Callable[[], bool] | None = None) -> PrimitiveResult:
        """Run one primitive to completion or budget.

        Parameters
        ----------
        name : str
            One of ``self.names`` (:data:`NAMES`, or reach/push/atomic without a gripper).
        params : ndarray, shape (param_dims[name],)
            In [−1, 1] (clipped).
        on_step : callable, optional
            Called after every atomic step; returning True stops the primitive (e.g. the
            episode budget is spent).
        """
        p = self._check(name, params)
        score = self.affordance(name, p)
        self._on_step = on_step
        self._stopped = False
        self._trace: list[np.ndarray] = []
        self._steps = 0
        k0 = self.stiffness_of(name, p)
        self._k = None if k0 is None else k0.copy()
        if self.adaptive and k0 is not None:
            self._law.reset(k0)
        success = getattr(self, f"_{name}")(p)
        trace = np.array(self._trace) if self._trace else np.zeros((0, 3))
        return PrimitiveResult(name, p.copy(), bool(success), self._steps, score, trace,
                               self._stopped)

    def _reach(self, p: np.ndarray) -> bool:
        return self._stage(self.position(p[:3]), self.tolerance, BUDGETS["reach"][0])

    def _grasp(self, p: np.ndarray) -> bool:
        goal = self.position(p[:3])
        self._quat = mul(about("z", MAX_YAW * float(p[3])), _DOWN)
        self._gripper = "open"
        b = BUDGETS["grasp"]
        self._stage(goal + [0.0, 0.0, APPROACH], 2 * self.tolerance, b[0])
        arrived = self._stage(goal, self.tolerance, b[1])
        self._gripper = "close"
        self._hold(b[2])
        return arrived and self.task.robot.gripper_width() > HOLD_WIDTH

    def _push(self, p: np.ndarray) -> bool:
        start = self.position(p[:3])
        end = np.clip(start + MAX_PUSH * p[3:6], self.low, self.high)
        self._gripper = "close"
        b = BUDGETS["push"]
        self._stage(start + [0.0, 0.0, APPROACH], 2 * self.tolerance, b[0])
        self._stage(start, self.tolerance, b[1])
        return self._stage(end, self.tolerance, b[2])

    def _atomic(self, p: np.ndarray) -> bool:
        pos, quat = self.task.robot.tcp_pose()
        self._quat = mul(about("z", MAX_ATOMIC_YAW * float(p[3])), quat)
        self._gripper = "close" if p[4] > 0.0 else "open"
        target = np.clip(pos + MAX_ATOMIC * p[:3], self.low, self.high + [0, 0, APPROACH])
        self._stage(target, 0.0, BUDGETS["atomic"][0])
        return True

    def _open(self, p: np.ndarray) -> bool:
        self._gripper = "open"
        self._hold(BUDGETS["open"][0])
        return True

    def _close(self, p: np.ndarray) -> bool:
        self._gripper = "close"
        self._hold(BUDGETS["close"][0])
        return True

    def _hold(self, budget: int) -> None:
        """Keep the present target while the gripper moves."""
        self._stage(self.task.controller.target[0], -1.0, budget)

    def _stage(self, target: np.ndarray, tol: float, budget: int) -> bool:
        """Atomic steps towards ``target`` until within ``tol`` m or ``budget`` steps."""
        task, robot = self.task, self.task.robot
        # Open and close keep the commanded stiffness; re-commanding the filtered one would
        # freeze the filter wherever it is.
        k = self._k if self._k is not None else np.diag(task.controller.stiffness)[:3]
        for _ in range(budget):
            if self._stopped:
                return False
            gripper = self._gripper if robot.has_gripper else None
            task.controller.command(Command(
                position=target, orientation=self._quat,
                stiffness=np.concatenate((k, [ROT_STIFFNESS] * 3)), gripper=gripper))
            power = self._atomic_step()
            self._steps += 1
            err = target - robot.tcp_pose()[0]
            if self._k is not None:
                self._trace.append(k.copy())
            if self.adaptive and self._k is not None:
                k = self._k = self._law.update(err, power)
            if self._on_step is not None and self._on_step():
                self._stopped = True
            if np.linalg.norm(err) <= tol:
                return True
        return False

    def _atomic_step(self) -> float:
        """One atomic step; returns the mean joint power Σ|τᵢq̇ᵢ| over it, W."""
        task, robot = self.task, self.task.robot
        chunk = task.logic_every
        power = 0.0
        for _ in range(self.physics_steps // chunk):
            task.step(chunk)
            power += float(np.abs(robot.joint_torques() * robot.joint_velocities()).sum())
        return power / (self.physics_steps // chunk)
