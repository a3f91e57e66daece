"""Impedance primitives (HRL paper, Table I; MAPLE's library with VICES stiffness).

Each primitive is a closed-loop controller over *atomic steps* (one policy step of the
1 kHz impedance controller, 50 ms by default) with a step budget, and reports whether
it succeeded. Parameters arrive in [−1, 1]: positions map linearly into the workspace
box of the task's :class:`~vistiff.rl.spec.PrimitiveSpec`, translational stiffness into
the task's ``stiffness_range``; damping is critical (``damping="inertia"`` with ζ = 1,
built by :func:`vistiff.rl.spec.make_task`) and the orientation stiffness is fixed at
150 Nm/rad.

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
from typing import Any, ClassVar, Literal, Protocol

import numpy as np

from vistiff._checks import finite_array, finite_scalar
from vistiff._quat import about, mul
from vistiff._scaling import unit_to_range
from vistiff.command import Command
from vistiff.envs.task_env import MAX_STEP_ROTATION_RAD, MAX_STEP_TRANSLATION_M
from vistiff.errors import InvalidArgumentError
from vistiff.frames import TOOL_DOWN
from vistiff.rl import affordance
from vistiff.rl.adaptive import AdaptiveStiffness
from vistiff.rl.spec import SPECS, TASKS, PrimitiveSpec
from vistiff.rl.spec import make_task as make_task  # its old home; now in vistiff.rl.spec
from vistiff.tasks.base import Task

#: Primitive names in action-index order.
NAMES = ("reach", "grasp", "push", "atomic", "open", "close")
#: Motion parameters per primitive (stiffness comes on top for the variable mode).
MOTION_DIMS = {"reach": 3, "grasp": 4, "push": 6, "atomic": 5, "open": 0, "close": 0}
#: Primitives that carry three translational stiffness parameters.
STIFF = ("reach", "grasp", "push", "atomic")
#: Fixed orientation stiffness of every primitive, Nm/rad (the authors' value).
ORIENTATION_STIFFNESS = 150.0
#: Old name of :data:`ORIENTATION_STIFFNESS`.
ROT_STIFFNESS = ORIENTATION_STIFFNESS
#: Approach height above grasp and push starts, m.
APPROACH = 0.08
#: Largest push displacement per axis, m.
MAX_PUSH = 0.15
#: Old names of the atomic primitive's step limits: translation per axis (m) and yaw
#: (rad), the VICES step of :mod:`vistiff.envs.task_env`.
MAX_ATOMIC, MAX_ATOMIC_YAW = MAX_STEP_TRANSLATION_M, MAX_STEP_ROTATION_RAD
#: Largest grasp yaw, rad (the gripper is symmetric under half turns).
MAX_YAW = np.pi / 2
#: Arrival tolerance of the descents of grasp and push, m: the pads are 4.5 cm long, and
#: at the general tolerance (1.5 cm) a grasp closed on a cube's top edge and a push rode
#: over a 4 cm block.
CONTACT_TOLERANCE = 0.005
#: Orientation error, rad, within which grasp starts its descent: the fingers must be
#: turned to the commanded yaw before they reach the object.
GRASP_TURN_TOLERANCE = 0.1
#: Finger opening above which a closed gripper is taken to hold something, m.
HOLD_WIDTH = 0.005

#: Atomic steps at most of the retreat upwards before grasp and push approach from low.
RETRACT_BUDGET = 10
#: Atomic-step budgets of the stages of each primitive. MAPLE gives reach 15 steps of its
#: OSC; a 0.4 m reach of our impedance law needs 20 steps at 400 N/m and 33 at 100 N/m.
BUDGETS = {"reach": (30,), "grasp": (20, 20, 6), "push": (20, 20, 20), "atomic": (1,),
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


@dataclass
class _Call:
    """The state of one primitive call, shared by its stages.

    Attributes
    ----------
    k : ndarray, shape (3,), or None
        Translational stiffness commanded now, N/m (adapted during the call); None for
        open and close, which keep whatever stiffness is commanded.
    on_step : callable or None
        The caller's per-atomic-step callback; returning True stops the call.
    trace : list of ndarray, shape (3,)
        ``k`` as commanded in each atomic step, N/m.
    steps : int
        Atomic steps done.
    stopped : bool
        Whether ``on_step`` asked to stop.
    """

    k: np.ndarray | None
    on_step: Callable[[], bool] | None
    trace: list[np.ndarray] = field(default_factory=list)
    steps: int = 0
    stopped: bool = False


class Drive(Protocol):
    """Where the primitives' Commands go and how time advances.

    :class:`TaskDrive` (the default) commands the task's controller directly; a
    backend drive (:class:`vistiff.backends.policy.SafetyDrive`) sends every Command
    through the safety layer, as ``vistiff play`` does.
    """

    def reset(self) -> None:
        """The task was reset: start again from its present state."""

    def command(self, cmd: Command) -> None:
        """Ask for ``cmd`` from now on."""

    def step(self, n: int) -> None:
        """Advance ``n`` physics steps (1 ms each by default)."""

    @property
    def target(self) -> np.ndarray:
        """The position (3,) m last asked for."""

    @property
    def stiffness(self) -> np.ndarray:
        """The stiffness (6, 6) last asked for, N/m and Nm/rad."""


class TaskDrive:
    """The default :class:`Drive`: the task's own controller and physics."""

    def __init__(self, task: Task) -> None:
        self.task = task

    def reset(self) -> None:
        """Nothing to do: the controller was reset with the task."""

    def command(self, cmd: Command) -> None:
        """Hand ``cmd`` to the controller."""
        self.task.controller.command(cmd)

    def step(self, n: int) -> None:
        """Step the task's physics (the compiled loop)."""
        self.task.step(n)

    @property
    def target(self) -> np.ndarray:
        """The controller's target position (3,), m."""
        return self.task.controller.target[0]

    @property
    def stiffness(self) -> np.ndarray:
        """The controller's commanded stiffness (6, 6)."""
        return self.task.controller.stiffness


class ImpedancePrimitives:
    """The primitive library acting on one task.

    Parameters
    ----------
    task : Task
        A task with a :class:`~vistiff.rl.spec.PrimitiveSpec` (``lift``, ``door``,
        ``push``, ``wipe``).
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
    spec : PrimitiveSpec, optional
        Workspace, affordance threshold and keypoints; default ``SPECS[task.name]``.
    coupled_affordance : bool
        Couple the stiffness affordance to the position affordance (the HRL paper); False
        scores position only, as MAPLE does (an ablation of the variable mode).
    """

    def __init__(self, task: Task, variable_stiffness: bool = True, adaptive: bool = True,
                 static_stiffness: float | None = None, atomic_dt: float = 0.05,
                 tolerance: float = 0.015, spec: PrimitiveSpec | None = None,
                 coupled_affordance: bool = True) -> None:
        if spec is None and task.name not in SPECS:
            raise InvalidArgumentError(
                f"task {task.name!r} has no primitive spec (workspace, keypoints) in "
                f"vistiff.rl.spec; primitives support {', '.join(TASKS)}")
        if spec is not None and not isinstance(spec, PrimitiveSpec):
            raise InvalidArgumentError(f"spec must be a PrimitiveSpec, got {spec!r}")
        if adaptive and not variable_stiffness:
            raise InvalidArgumentError("adaptive=True needs variable_stiffness=True: the static "
                                       "(MAPLE) mode keeps its stiffness fixed")
        self.task = task
        #: Where Commands go (:class:`Drive`); replace it to play through a backend.
        self.drive: Drive = TaskDrive(task)
        self.spec = SPECS[task.name] if spec is None else spec
        self.variable = bool(variable_stiffness)
        self.adaptive = bool(adaptive)
        self.coupled = bool(coupled_affordance)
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
        self.low = np.asarray(self.spec.workspace_low, dtype=np.float64)
        self.high = np.asarray(self.spec.workspace_high, dtype=np.float64)
        self._law = AdaptiveStiffness(self.k_min, self.k_max)
        # Without a gripper (wipe's pad) grasp, open and close would do nothing.
        self.names: tuple[str, ...] = (NAMES if task.robot.has_gripper
                                       else ("reach", "push", "atomic"))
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
        self._gripper: Literal["open", "close"] = "open"
        k = self.static_k if not self.variable else self.k_max
        self.task.controller.set_stiffness(np.array([k, k, k] + [ORIENTATION_STIFFNESS] * 3))
        self.drive.reset()

    def _check(self, name: str, params: np.ndarray) -> np.ndarray:
        if name not in self.names:
            raise InvalidArgumentError(
                f"primitive must be one of {list(self.names)}, got {name!r}")
        p = finite_array("params", params, ((self.param_dims[name],),))
        return np.clip(p, -1.0, 1.0)

    def position(self, u: np.ndarray) -> np.ndarray:
        """Map (3,) in [−1, 1] into the workspace box, m."""
        return unit_to_range(np.clip(u, -1.0, 1.0), self.low, self.high)

    def stiffness_of(self, name: str, params: np.ndarray) -> np.ndarray | None:
        """Initial translational stiffness (3,) N/m a call asks for; None for open/close."""
        if name not in STIFF:
            return None
        if not self.variable:
            return np.full(3, self.static_k)
        u = np.clip(params[MOTION_DIMS[name]:MOTION_DIMS[name] + 3], -1.0, 1.0)
        return unit_to_range(u, self.k_min, self.k_max)

    def affordance(self, name: str, params: np.ndarray) -> float:
        """Affordance score in [0, 1] of calling ``name`` with ``params`` now.

        Atomic, open and close score 1. The others score MAPLE's position affordance of
        their target (for push: its start) against the spec's keypoints (0 where it names
        none for them), coupled by the geometric mean with the stiffness affordance in
        the variable mode (unless ``coupled_affordance`` is off).
        """
        p = self._check(name, params)
        if name in ("atomic", "open", "close"):
            return 1.0
        kp = self.spec.keypoints(self.task).get(name)
        # A primitive the task names no keypoints for has nothing to act on: afforded nowhere.
        a_pos = (0.0 if kp is None else
                 affordance.position(self.position(p[:3]), kp, self.spec.affordance_threshold))
        if not (self.variable and self.coupled):
            return a_pos
        k = self.stiffness_of(name, p)
        assert k is not None  # reach, grasp and push, the calls left here, carry a stiffness
        a_stiff = affordance.stiffness(k, self.k_min, self.k_max)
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
        k0 = self.stiffness_of(name, p)
        call = _Call(k=None if k0 is None else k0.copy(), on_step=on_step)
        if self.adaptive and k0 is not None:
            self._law.reset(k0)
        success = self._RUNNERS[name](self, call, p)
        trace = np.array(call.trace) if call.trace else np.zeros((0, 3))
        return PrimitiveResult(name, p.copy(), bool(success), call.steps, score, trace,
                               call.stopped)

    def _reach(self, call: _Call, p: np.ndarray) -> bool:
        return self._stage(call, self.position(p[:3]), self.tolerance, BUDGETS["reach"][0])

    def _grasp(self, call: _Call, p: np.ndarray) -> bool:
        goal = self.position(p[:3])
        self._quat = mul(about("z", MAX_YAW * float(p[3])), TOOL_DOWN)
        self._gripper = "open"
        b = BUDGETS["grasp"]
        # Straight above first, then down to within a few mm: fingers that close 1 cm
        # high pinch the object's top edge instead of its sides.
        self._retract(call, goal[2] + APPROACH)
        self._stage(call, goal + [0.0, 0.0, APPROACH], self.tolerance, b[0],
                    turn_tol=GRASP_TURN_TOLERANCE)
        lateral = np.linalg.norm((goal - self.task.robot.tcp_pose()[0])[:2])
        if lateral > 2 * self.tolerance or self._turn_error() > GRASP_TURN_TOLERANCE:
            # Not above the object, or not yet turned: descending from there drove the
            # fingers into it (through the safety layer, whose speed limit slows the move
            # above: peak object force 29 -> 153 N on lift).
            return False
        arrived = self._stage(call, goal, CONTACT_TOLERANCE, b[1])
        self._gripper = "close"
        self._hold(call, b[2])
        return arrived and self.task.robot.gripper_width() > HOLD_WIDTH

    def _push(self, call: _Call, p: np.ndarray) -> bool:
        start = self.position(p[:3])
        end = np.clip(start + MAX_PUSH * p[3:6], self.low, self.high)
        self._gripper = "close"
        b = BUDGETS["push"]
        self._retract(call, start[2] + APPROACH)
        # Above the start within the general tolerance: 3 cm off, a descent behind a block
        # landed on its edge.
        self._stage(call, start + [0.0, 0.0, APPROACH], self.tolerance, b[0])
        self._stage(call, start, CONTACT_TOLERANCE, b[1])
        return self._stage(call, end, self.tolerance, b[2])

    def _atomic(self, call: _Call, p: np.ndarray) -> bool:
        pos, quat = self.task.robot.tcp_pose()
        self._quat = mul(about("z", MAX_STEP_ROTATION_RAD * float(p[3])), quat)
        self._gripper = "close" if p[4] > 0.0 else "open"
        target = np.clip(pos + MAX_STEP_TRANSLATION_M * p[:3], self.low,
                         self.high + [0, 0, APPROACH])
        self._stage(call, target, 0.0, BUDGETS["atomic"][0])
        return True

    def _open(self, call: _Call, p: np.ndarray) -> bool:
        self._gripper = "open"
        self._hold(call, BUDGETS["open"][0])
        return True

    def _close(self, call: _Call, p: np.ndarray) -> bool:
        self._gripper = "close"
        self._hold(call, BUDGETS["close"][0])
        return True

    #: The function that runs each primitive, by name.
    _RUNNERS: ClassVar[dict[str, Callable[[ImpedancePrimitives, _Call, np.ndarray], bool]]] = {
        "reach": _reach, "grasp": _grasp, "push": _push, "atomic": _atomic, "open": _open,
        "close": _close,
    }

    def _retract(self, call: _Call, height: float) -> None:
        """Straight up to ``height`` (m) first when below it: going over diagonally from
        low down swept the hand through the object it had just pushed."""
        pos = self.task.robot.tcp_pose()[0]
        if pos[2] < height - self.tolerance:
            self._stage(call, np.array([pos[0], pos[1], height]), self.tolerance,
                        RETRACT_BUDGET)

    def _hold(self, call: _Call, budget: int) -> None:
        """Keep the present target while the gripper moves."""
        self._stage(call, self.drive.target, -1.0, budget)

    def _stage(self, call: _Call, target: np.ndarray, tol: float, budget: int,
               turn_tol: float | None = None) -> bool:
        """Atomic steps towards ``target`` until within ``tol`` m (and, with ``turn_tol``,
        within that many rad of the commanded orientation) or ``budget`` steps."""
        robot = self.task.robot
        # Open and close keep the commanded stiffness; re-commanding the filtered one would
        # freeze the filter wherever it is.
        k = call.k if call.k is not None else np.diag(self.drive.stiffness)[:3]
        for _ in range(budget):
            if call.stopped:
                return False
            gripper = self._gripper if robot.has_gripper else None
            self.drive.command(Command(
                position=target, orientation=self._quat,
                stiffness=np.concatenate((k, [ORIENTATION_STIFFNESS] * 3)), gripper=gripper))
            power = self._atomic_step()
            call.steps += 1
            err = target - robot.tcp_pose()[0]
            if call.k is not None:
                call.trace.append(k.copy())
            if self.adaptive and call.k is not None:
                k = call.k = self._law.adapt(err, power)
            if call.on_step is not None and call.on_step():
                call.stopped = True
            if np.linalg.norm(err) <= tol and (turn_tol is None
                                               or self._turn_error() <= turn_tol):
                return True
        return False

    def _turn_error(self) -> float:
        """Angle between the TCP's orientation and the commanded one, rad."""
        q = self.task.robot.tcp_pose()[1]
        return float(2.0 * np.arccos(min(1.0, abs(float(q @ self._quat)))))

    def _atomic_step(self) -> float:
        """One atomic step; returns the mean joint power Σ|τᵢq̇ᵢ| over it, W."""
        task, robot = self.task, self.task.robot
        chunk = task.logic_every
        power = 0.0
        for _ in range(self.physics_steps // chunk):
            self.drive.step(chunk)
            power += float(np.abs(robot.joint_torques() * robot.joint_velocities()).sum())
        return power / (self.physics_steps // chunk)


def impedance_library(env: Any) -> ImpedancePrimitives:
    """The primitive library of ``env`` (a :class:`~vistiff.envs.PrimitiveEnv`), which the
    oracle, training's demonstrations and the watcher need to be this module's."""
    lib = env.library
    if not isinstance(lib, ImpedancePrimitives):
        raise InvalidArgumentError(f"env.library must be an ImpedancePrimitives, got "
                                   f"{type(lib).__name__}")
    return lib
