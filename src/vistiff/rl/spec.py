"""What the impedance primitives need to know about a task: its RL metadata.

Tasks know nothing of learners (``tasks/`` lies below ``rl/``), so the box the
primitives' position parameters map into, where each primitive is afforded and how long
an episode lasts live here: one :class:`PrimitiveSpec` per task, its keypoints computed
from the task's public state. :data:`TASKS`, the tasks with primitives, is stated once,
here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from vistiff._checks import finite_array, finite_scalar, positive_int
from vistiff.envs.primitive_env import DEFAULT_BUDGET_ATOMIC_STEPS
from vistiff.errors import InvalidArgumentError, UnknownTaskError
from vistiff.tasks.base import Task
from vistiff.tasks.door import Door
from vistiff.tasks.lift import Lift
from vistiff.tasks.push import Push
from vistiff.tasks.registry import make
from vistiff.tasks.wipe import Wipe

#: Keypoints (K, 3) in m, world frame, per primitive name, from a task's current state.
Keypoints = Callable[[Any], dict[str, np.ndarray]]


@dataclass(frozen=True)
class PrimitiveSpec:
    """The RL metadata of one task.

    Attributes
    ----------
    workspace_low, workspace_high : tuple of float, shape (3,)
        Box in m, world frame, that the primitives' position parameters map into.
    affordance_threshold : float
        Per-axis tolerance τ of the position affordance around the keypoints, m.
    keypoints : callable
        ``keypoints(task) -> {primitive: (K, 3) array in m}``: where each primitive is
        afforded now. A primitive without an entry is afforded nowhere (position
        affordance 0); atomic, open and close need none (always 1).
    episode_budget : int
        Atomic steps per episode (MAPLE: 150, Wipe 300).
    """

    workspace_low: tuple[float, float, float]
    workspace_high: tuple[float, float, float]
    affordance_threshold: float
    keypoints: Keypoints
    episode_budget: int = DEFAULT_BUDGET_ATOMIC_STEPS

    def __post_init__(self) -> None:
        low = finite_array("workspace_low", self.workspace_low, ((3,),))
        high = finite_array("workspace_high", self.workspace_high, ((3,),))
        if not np.all(low < high):
            raise InvalidArgumentError(f"workspace_low must lie below workspace_high on every "
                                       f"axis, got {low} and {high}")
        finite_scalar("affordance_threshold", self.affordance_threshold, 0.0)
        if not callable(self.keypoints):
            raise InvalidArgumentError(f"keypoints must be a function of the task, got "
                                       f"{self.keypoints!r}")
        positive_int("episode_budget", self.episode_budget)


def _lift_keypoints(task: Lift) -> dict[str, np.ndarray]:
    """Reach and grasp are afforded at the cube."""
    c = task.cube_pos()[None, :]
    return {"reach": c, "grasp": c}


#: Points along the door's lever (m from its pivot) where reach, grasp and push are afforded.
LEVER_KEYPOINTS_M = (0.03, 0.07)


def _door_keypoints(task: Door) -> dict[str, np.ndarray]:
    """Reach, grasp and push are afforded along the lever."""
    lever = np.array([task.lever_point(a) for a in LEVER_KEYPOINTS_M])
    return {"reach": lever, "grasp": lever, "push": lever}


def _push_keypoints(task: Push) -> dict[str, np.ndarray]:
    """A push is afforded when it starts at the block (and a reach there)."""
    b = task.block_pos()[None, :]
    return {"reach": b, "push": b}


def _wipe_keypoints(task: Wipe) -> dict[str, np.ndarray]:
    """Reach and push are afforded at the markers still dirty (all once clean)."""
    pts = task.marker_positions()
    dirty = pts[~task.wiped] if not task.wiped.all() else pts
    return {"reach": dirty, "push": dirty}


#: Lowest wipe target, m: below the plate, so that a compliant pad (30–200 N/m) can press
#: into the 2–60 N band that wipes; with the floor at the table (0) it pressed ≤ 2 N.
WIPE_WORKSPACE_FLOOR = -0.15

#: The tasks with impedance primitives and their metadata (workspaces: what the arm
#: reaches above each scene; τ: MAPLE's 2 cm, 3 cm where the target is larger).
SPECS: dict[str, PrimitiveSpec] = {
    "lift": PrimitiveSpec((0.40, -0.15, 0.0), (0.65, 0.15, 0.25), 0.02, _lift_keypoints),
    "door": PrimitiveSpec((0.35, -0.30, 0.10), (0.75, 0.30, 0.45), 0.03, _door_keypoints),
    "push": PrimitiveSpec((0.30, -0.30, 0.0), (0.70, 0.30, 0.15), 0.03, _push_keypoints),
    "wipe": PrimitiveSpec((0.30, -0.20, WIPE_WORKSPACE_FLOOR), (0.70, 0.20, 0.15), 0.03,
                          _wipe_keypoints,
                          episode_budget=300),
}
#: Tasks with primitive workspaces and keypoints, in the order experiments run them.
TASKS: tuple[str, ...] = tuple(SPECS)


def spec_for(task: str) -> PrimitiveSpec:
    """The :class:`PrimitiveSpec` of ``task`` (one of :data:`TASKS`).

    Raises
    ------
    UnknownTaskError
        For a task without primitives (a ``KeyError`` naming the allowed tasks).
    """
    try:
        return SPECS[task]
    except (KeyError, TypeError):
        raise UnknownTaskError(f"task must be one of {list(TASKS)} for primitives, got "
                               f"{task!r}") from None


def make_task(name: str, seed: int | None = None, **options: Any) -> Task:
    """A task built for primitives: critical damping on the arm's own inertia (ζ = 1).

    Unit-mass damping 2√K under-damps the heavy arm at the HRL stiffness range
    (≤ 400 N/m): a reach overshot its target by 9 cm in our tests.

    Parameters
    ----------
    name : str
        A registered task (:func:`vistiff.tasks.names`).
    seed : int, optional
        Seed of the task.
    **options
        Passed to :func:`vistiff.make`; a ``controller`` dict keeps its own ``damping``.
    """
    controller = dict(options.pop("controller", {}) or {})
    controller.setdefault("damping", "inertia")
    return make(name, seed=seed, controller=controller, **options)
