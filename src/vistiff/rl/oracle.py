"""Scripted primitive policies from the privileged task state: what the primitives can do.

An oracle picks primitives and their parameters (targets, yaw, push vectors and, for the
impedance method, stiffness) from the true object state, and acts through the same
:class:`~vistiff.envs.PrimitiveEnv` the learner uses. Its success rate is the ceiling
that learning is measured against: where it falls short, the primitives (or their
budgets and workspaces) are what is broken, not the learner.

Each task's plan is a function ``plan(task, memory) -> Call`` that looks at the scene
and the episode's memory (a dict the oracle clears at every reset; ``steps_left`` holds
the atomic steps left in the budget) and returns the next
call in physical units; :class:`PrimitiveOracle` turns it into the action.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from vistiff._checks import finite_scalar
from vistiff._scaling import range_to_unit
from vistiff.envs.primitive_env import PrimitiveEnv
from vistiff.errors import UnknownTaskError
from vistiff.rl.evaluate import evaluate
from vistiff.rl.pamdp import make_env
from vistiff.rl.primitives import (
    MAX_ATOMIC,
    MAX_PUSH,
    MAX_YAW,
    MOTION_DIMS,
    STIFF,
    impedance_library,
)


@dataclass
class Call:
    """One primitive call in physical units.

    Attributes
    ----------
    name : str
        The primitive.
    target : (3,) array, optional
        Reach or grasp target, or push start, m (world frame).
    yaw : float
        Grasp yaw, rad.
    push : (3,) array, optional
        Push displacement, m (per axis at most ``MAX_PUSH``).
    stiffness : float, optional
        Translational stiffness, N/m (ignored by the static MAPLE method).
    close : bool
        Atomic steps: the gripper closed.
    """

    name: str
    target: np.ndarray | None = None
    yaw: float = 0.0
    push: np.ndarray | None = None
    stiffness: float | None = None
    close: bool = True


Plan = Callable[[object, dict], Call]


class PrimitiveOracle:
    """A policy ``obs -> (primitive index, params)`` that ignores ``obs`` and reads the task.

    Parameters
    ----------
    env : PrimitiveEnv
        The environment to act in (its task and primitive library).
    stiffness : float, optional
        Translational stiffness (N/m) of every stiffness-carrying call in the impedance
        method, within the task's range; default the top of the range (what MAPLE's
        static method uses). Ignored by the static method.
    noise : float, optional
        Standard deviation of Gaussian noise added to every call's motion parameters in
        [−1, 1] units (clipped to that box; the stiffness and the atomic gripper command
        are left as planned). The plan reads the scene after each noisy call and corrects
        it, so the episode also shows recoveries from the errors a learner makes (DART,
        Laskey et al. 2017). 0 (the default) plays the plan exactly.
    seed : int or sequence of int, optional
        Seed of the noise stream.
    """

    def __init__(self, env: PrimitiveEnv, stiffness: float | None = None,
                 noise: float = 0.0, seed: int | Sequence[int] | None = None) -> None:
        if env.task.name not in PLANS:
            raise UnknownTaskError(f"no primitive oracle for task {env.task.name!r}; there "
                                   f"are oracles for {sorted(PLANS)}")
        lib = impedance_library(env)
        self.stiffness = (lib.k_max if stiffness is None
                          else finite_scalar("stiffness", stiffness, lib.k_min, lib.k_max))
        self.noise = finite_scalar("noise", noise, 0.0)
        self._rng = np.random.default_rng(seed)
        self.env, self.plan = env, PLANS[env.task.name]
        self._episode, self.memory = -1, dict[str, object]()

    def __call__(self, obs: np.ndarray) -> tuple[int, np.ndarray]:
        task = self.env.task
        if task.episode != self._episode:
            self._episode, self.memory = task.episode, {}
        self.memory["steps_left"] = self.env.budget - self.env.steps
        index, params = self.encode(self.plan(task, self.memory))
        return index, self._perturbed(self.env.names[index], params)

    def _perturbed(self, name: str, params: np.ndarray) -> np.ndarray:
        """``params`` with noise on ``name``'s motion parameters (not atomic's gripper)."""
        # atomic's last motion parameter is its gripper command, open or close
        dims = MOTION_DIMS[name] - 1 if name == "atomic" else MOTION_DIMS[name]
        if self.noise == 0.0 or dims == 0:
            return params
        out = params.copy()
        out[:dims] = np.clip(out[:dims] + self._rng.normal(0.0, self.noise, dims), -1.0, 1.0)
        return out

    def encode(self, call: Call) -> tuple[int, np.ndarray]:
        """The action of ``call``: its index in the library and params in [−1, 1]."""
        lib = impedance_library(self.env)
        motion = np.zeros(MOTION_DIMS[call.name])
        if call.name in ("reach", "grasp", "push"):
            assert call.target is not None  # every plan gives these calls a target
            motion[:3] = range_to_unit(call.target, lib.low, lib.high)
        if call.name == "grasp":
            motion[3] = np.clip(call.yaw / MAX_YAW, -1.0, 1.0)
        if call.name == "push":
            assert call.push is not None  # and a push its displacement
            motion[3:6] = np.clip(call.push / MAX_PUSH, -1.0, 1.0)
        if call.name == "atomic":
            step = np.zeros(3) if call.push is None else call.push
            motion[:3] = np.clip(step / MAX_ATOMIC, -1.0, 1.0)
            motion[4] = 1.0 if call.close else -1.0
        params = motion
        if lib.variable and call.name in STIFF:
            k = self.stiffness if call.stiffness is None else call.stiffness
            params = np.concatenate((motion, np.full(3, range_to_unit(k, lib.k_min, lib.k_max))))
        out = np.zeros(self.env.max_params)
        out[:params.size] = params
        return self.env.names.index(call.name), out


def _yaw_of(quat: np.ndarray) -> float:
    """Yaw (rad) of a body turned about z, folded into [−π/4, π/4) for a 4-fold box."""
    yaw = 2.0 * np.arctan2(quat[3], quat[0])
    return float((yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4)


#: TCP height above the table the oracle lifts the cube to, m (success: the cube 4 cm
#: above its rest, i.e. its centre above 6.5 cm).
LIFT_TO = 0.10


def _lift_plan(task, memory: dict) -> Call:
    """Grasp the cube where it is, lift it to 10 cm and keep it there."""
    cube = task.cube_pos()
    if not task.grasped():
        return Call("grasp", target=cube + [0.0, 0.0, -0.005],
                    yaw=_yaw_of(task.data.body("cube").xquat))
    top = memory.setdefault("top", np.array([cube[0], cube[1], LIFT_TO]))
    return Call("reach", target=top)


#: Gap between the closed fingers and the block before a push, m.
PUSH_CLEARANCE = 0.035
#: Margin inside the 5 cm target radius at which the oracle stops pushing, and the
#: smallest leg it pushes, m.
PUSH_DONE = 0.02
#: Where a push stops short of putting the block centre on the target, m (the fingers'
#: half thickness: the block slides on a little).
PUSH_SHORT = 0.01


def _push_plan(task, memory: dict) -> Call:
    """Push the block towards the target along one of its own face normals at a time.

    A flat face is a stable contact for the two closed fingers; pushing along the line
    to the target hit a corner of the block on diagonal pushes, which turned it away.
    """
    block, goal = task.block_pos(), task.goal_pos()
    # Stop inside the target, or where a new push could not end before the budget does: a
    # block still sliding at the end is no success.
    inside = task.distance() < task.tolerance
    if task.distance() < task.tolerance - PUSH_DONE or inside and memory["steps_left"] < 60:
        return Call("atomic")
    rot = task.data.body("block").xmat.reshape(3, 3)
    half = task.block_half_extent()
    gap = goal - block
    along = [float(rot[:2, i] @ gap[:2]) for i in (0, 1)]
    # Sideways (the task's main direction) first: a first push towards the robot left
    # the block near the base, where the second push tipped it.
    sideways = int(np.argmax(np.abs(rot[1, :2])))
    i = sideways if abs(along[sideways]) > PUSH_DONE else 1 - sideways
    axis, c = np.array([*rot[:2, i], 0.0]), along[i]
    side = np.sign(c)
    start = block - side * axis * (half[i] + PUSH_CLEARANCE)
    end = block + axis * (c - side * (half[i] + PUSH_SHORT))
    start[2] = end[2] = half[2]
    return Call("push", target=start, push=np.clip(end - start, -MAX_PUSH, MAX_PUSH))


#: How far the door oracle presses below the lever's axis, m: deeper than the latch
#: needs, so that the hand keeps the lever down while it drags it forward.
LEVER_PRESS = 0.05
#: The drag that swings the door open: away from the robot, slightly towards the hinge, m.
DOOR_DRAG = (0.15, -0.03, 0.0)


def _door_plan(task, memory: dict) -> Call:
    """Press the lever end down until the latch frees, then drag it forward (the expert's
    strategy in two pushes)."""
    end = task.lever_point()
    if task.success():
        return Call("atomic")
    if task.latched:
        return Call("push", target=end + [0.0, 0.0, 0.01], push=np.array([0, 0, -LEVER_PRESS]))
    return Call("push", target=end + [0.0, 0.0, -0.02], push=np.array(DOOR_DRAG))


#: Rows of the wipe strokes, m across the plate from its centre: three passes of the
#: 8 cm pad cover the 7 marker rows (±7.5 cm) with 1.5 cm to spare at every edge (two
#: passes would leave the middle row and the edges on the pad's border).
WIPE_ROWS = (-0.05, 0.0, 0.05)
#: Stroke along the plate, m from its centre: the pad (±4 cm) covers the markers'
#: ±8.75 cm with the ~1.5 cm the pressed pad lags behind its target.
WIPE_STROKE = (-0.06, 0.08)
#: Target depth below the plate at the start and the end of a stroke, m. The push
#: approaches from 8 cm above its start, so a shallow start keeps the landing soft; the
#: deeper end presses harder as the pad goes (200 N/m × 0.1 m ≈ 20 N, inside the 2–60 N
#: band that wipes).
WIPE_DEPTH = (0.02, 0.10)


def _wipe_plan(task, memory: dict) -> Call:
    """Stroke the row of the plate nearest a dirty marker, pressing deeper as it goes."""
    centre = task.surface_pos()
    dirty = task.marker_positions()[~task.wiped]
    if task.success() or dirty.size == 0:
        return Call("reach", target=centre + [0.0, 0.0, 0.06])
    row = min(WIPE_ROWS, key=lambda r: np.abs(dirty[:, 1] - (centre[1] + r)).min())
    top = dirty[0, 2]
    start = np.array([centre[0] + WIPE_STROKE[0], centre[1] + row, top - WIPE_DEPTH[0]])
    stroke = [WIPE_STROKE[1] - WIPE_STROKE[0], 0.0, WIPE_DEPTH[0] - WIPE_DEPTH[1]]
    return Call("push", target=start, push=np.array(stroke))


PLANS: dict[str, Plan] = {"lift": _lift_plan, "push": _push_plan, "door": _door_plan,
                          "wipe": _wipe_plan}


def evaluate_oracle(task: str, method: str = "impedance", episodes: int = 50,
                    seed: int = 0, stiffness: float | None = None, noise: float = 0.0,
                    **env_options: object) -> dict:
    """The oracle's figures on ``episodes`` episodes from ``seed`` (see
    :func:`vistiff.rl.evaluate.evaluate`), without the per-episode list.

    ``stiffness`` (N/m) is the impedance oracle's fixed stiffness (default the top of
    the task's range); ``noise`` perturbs its motion parameters (:class:`PrimitiveOracle`;
    drawn from a stream seeded with ``seed``); ``env_options`` go to
    :func:`vistiff.rl.pamdp.make_env`.

    Raises
    ------
    UnknownTaskError
        For a task without an oracle (the message lists the ones there are).
    """
    if task not in PLANS:
        raise UnknownTaskError(f"no primitive oracle for task {task!r}; there are oracles "
                               f"for {sorted(PLANS)}")
    env = make_env(task, method=method, **env_options)  # type: ignore[arg-type]  # checked there
    oracle = PrimitiveOracle(env, stiffness, noise=noise, seed=seed)
    result = evaluate(env, oracle, episodes, seed=seed)
    lib = impedance_library(env)
    return {"task": task, "method": method, "episodes": episodes, "seed": seed, "noise": noise,
            "stiffness": oracle.stiffness if lib.variable else lib.static_k,
            **{k: v for k, v in result.items() if k != "episodes"}}
