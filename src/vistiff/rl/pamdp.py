"""Build the primitive (PAMDP) environment of a task for one of the two methods."""

from __future__ import annotations

from typing import Any

from vistiff.envs.primitive_env import PrimitiveEnv
from vistiff.errors import InvalidArgumentError, UnknownTaskError
from vistiff.rl.primitives import ImpedancePrimitives, make_task

#: "impedance": stiffness in the action and coupled affordance (HRL paper);
#: "maple": static stiffness, position affordance only (MAPLE).
METHODS = ("impedance", "maple")
#: Tasks with primitive workspaces and keypoints.
TASKS = ("lift", "door", "push", "wipe")


def resolve_adaptive(method: str, adaptive: bool | None) -> bool:
    """Default adaptive stiffness: on for impedance primitives, off (and not allowed) for MAPLE."""
    if method not in METHODS:
        raise InvalidArgumentError(f"method must be one of {list(METHODS)}, got {method!r}")
    if adaptive is None:
        return method == "impedance"
    if adaptive and method == "maple":
        raise InvalidArgumentError("adaptive stiffness needs method='impedance': MAPLE keeps "
                                   "its stiffness fixed")
    return bool(adaptive)


def make_env(task: str, method: str = "impedance", adaptive: bool | None = None,
             seed: int | None = None, budget: int | None = None, aff_penalty: float = 15.0,
             static_stiffness: float | None = None, **task_options: Any) -> PrimitiveEnv:
    """The PAMDP environment of ``task`` (one of :data:`TASKS`) for ``method``.

    Parameters
    ----------
    task : str
        "lift", "door", "push" or "wipe".
    method : {"impedance", "maple"}
    adaptive : bool, optional
        Adaptive stiffness during primitives (default: on for "impedance").
    seed : int, optional
        Seed of the first reset.
    budget : int, optional
        Atomic steps per episode (default 150; wipe 300).
    aff_penalty : float
        Affordance penalty weight (15).
    static_stiffness : float, optional
        N/m of the MAPLE mode (default: the top of the task's range).
    **task_options
        Passed to :func:`vistiff.make`.
    """
    if task not in TASKS:
        raise UnknownTaskError(f"task must be one of {list(TASKS)} for primitives, got {task!r}")
    adaptive = resolve_adaptive(method, adaptive)
    t = make_task(task, seed=seed, **task_options)
    library = ImpedancePrimitives(t, variable_stiffness=method == "impedance",
                                  adaptive=adaptive, static_stiffness=static_stiffness)
    return PrimitiveEnv(t, library, budget=budget, aff_penalty=aff_penalty, seed=seed)
